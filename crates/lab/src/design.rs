//! Design questions answered by simulation (docs/model.md §12, EXTENSION): how much does IEAR gain
//! for n channels, on the same supply?

use airloop_config::{ControllerSpec, System};
use airloop_control::{ChamberPorts, Layout, Link};
use airloop_model::volume::{Bundle, DoubleBellows};
use airloop_model::{Actuator, Node, NodeKind, Passage, Port, Reverse, VolumeModel};

/// An `n`-channel bellows actuator on the supply of `template` (its tank, pump, valves and
/// flow law): a Double Bellows for n = 2, an n-tube bundle of the same tubes for n ≥ 3, with an
/// inlet and an outlet per chamber and one link valve from each chamber to the next in the
/// rhythm (the links IEAR uses; Table S2 counts C(n,2) for arbitrary orders).
///
/// `template` must be a Double Bellows system such as the shipped `double_bellows`.
pub fn bellows_ring(n: usize, template: &System) -> Result<System, String> {
    if !(2..=16).contains(&n) {
        return Err(format!("channels = {n}: a simulated design needs 2 to 16 channels"));
    }
    let net = &template.network;
    let Some(VolumeModel::DoubleBellows(db)) = net.actuators.first().map(|a| &a.model) else {
        return Err(format!(
            "system {}: the template must be a Double Bellows",
            template.name
        ));
    };
    let tank = template.layout.tank;
    let inlet = template
        .layout
        .chambers
        .first()
        .map(|c| c.inlet)
        .ok_or("the template has no chambers")?;
    let valve_passage = net
        .passages
        .iter()
        .find(|p| p.valve == Some(inlet))
        .ok_or("the template's inlet has no passage")?;
    let law = valve_passage.forward.clone();
    let valve = net.valves[inlet].clone();
    let DoubleBellows {
        r_m,
        s_m,
        l_m,
        k_n_per_m,
    } = *db;

    let mut nodes = vec![Node {
        name: "tank".into(),
        ..net.nodes[tank].clone()
    }];
    let chamber = |k: usize| 1 + k;
    for k in 0..n {
        nodes.push(Node {
            name: format!("c{}", k + 1),
            kind: NodeKind::Chamber,
            p0_abs_pa: net.air.p_atm_pa,
        });
    }
    let model = if n == 2 {
        VolumeModel::DoubleBellows(*db)
    } else {
        VolumeModel::Bundle(Bundle {
            n,
            r_m,
            s_m,
            l_m,
            k_n_per_m,
        })
    };
    let actuators = vec![Actuator {
        name: format!("bellows{n}"),
        chambers: (0..n).map(chamber).collect(),
        model,
    }];
    let mut passages = Vec::new();
    let mut valves = Vec::new();
    let mut add = |name: String, from: Port, to: Port| -> usize {
        let v = valves.len();
        valves.push(airloop_model::Valve {
            name: name.clone(),
            ..valve.clone()
        });
        passages.push(Passage {
            name,
            from,
            to,
            valve: Some(v),
            forward: law.clone(),
            reverse: Reverse::Same,
        });
        v
    };
    let mut ports = Vec::new();
    for k in 0..n {
        let i = add(format!("inlet{}", k + 1), Port::Node(0), Port::Node(chamber(k)));
        let o = add(format!("outlet{}", k + 1), Port::Node(chamber(k)), Port::Atmosphere);
        ports.push(ChamberPorts {
            sensor: chamber(k),
            inlet: i,
            outlet: o,
            buffer_outlet: None,
        });
    }
    let mut links = Vec::new();
    for k in 0..n {
        let from = (k + n - 1) % n;
        let v = add(
            format!("link{}{}", from + 1, k + 1),
            Port::Node(chamber(from)),
            Port::Node(chamber(k)),
        );
        links.push(Link { from, to: k, valve: v });
    }
    let mut pumps = net.pumps.clone();
    for p in &mut pumps {
        p.outlet = 0;
    }
    let network = airloop_model::Network {
        air: net.air,
        nodes,
        actuators,
        passages,
        valves,
        pumps,
    };
    network.validate().map_err(|e| e.to_string())?;
    let layout = Layout {
        chambers: ports,
        links,
        tank: 0,
        ..Layout::default()
    };
    let controller = ControllerSpec {
        pump: template.controller.pump.as_ref().map(|p| {
            airloop_control::PumpHysteresis::new(0, p.p_tank_low_pa(), p.p_tank_high_pa())
                .expect("thresholds taken from a valid hysteresis")
        }),
        phases: None,
        ..template.controller.clone()
    };
    Ok(System {
        name: format!("bellows_ring_{n}"),
        description: format!("{n}-channel bellows on the supply of {}", template.name),
        network,
        layout,
        controller,
        simulation: template.simulation.clone(),
    })
}
