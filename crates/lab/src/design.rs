//! Design questions (docs/model.md §12): what each air-supply strategy needs for n channels
//! (Table S2 of Supplementary Note 15, [`components`], [`guidance`]), and, answered by
//! simulation (EXTENSION), how much IEAR gains for n channels on the same supply
//! ([`bellows_ring`]).

use airloop_config::{ControllerSpec, System};
use airloop_control::{ChamberPorts, Layout, Link};
use airloop_model::volume::{Bundle, DoubleBellows};
use airloop_model::{Actuator, Node, NodeKind, Passage, Port, Reverse, VolumeModel};
use serde::Serialize;

/// Components one strategy needs for n channels (a row of Table S2).
#[derive(Serialize, Debug, Clone, PartialEq)]
pub struct Components {
    /// `DIDO`, `EEAR` or `IEAR`.
    pub strategy: &'static str,
    /// One 2/2 inlet valve per channel.
    pub inlet_valves: u64,
    /// One 2/2 outlet valve per channel.
    pub outlet_valves: u64,
    /// One-one connected valves between channels (IEAR): C(n, 2).
    pub link_valves: u64,
    /// All valves.
    pub valves: u64,
    /// Exhaust buffers (EEAR: one per channel).
    pub buffers: u64,
    /// Valves plus two per buffer (the seed's size equivalence: a buffer is two valves in size).
    pub valve_equivalents: u64,
    /// The seed's ranking of pumps needed for equal performance.
    pub pump: &'static str,
    /// The seed's ranking of air tanks needed for equal performance.
    pub tank: &'static str,
}

/// Table S2 for `n` channels, rows DIDO, EEAR, IEAR: DIDO 2n valves, EEAR 2n valves and n
/// buffers, IEAR C(n,2) + 2n valves. With `directivity` every valve is counted twice (the seed's
/// footnote 1: a valve per flow direction); buffers are not valves and stay. `n` is a `u16`
/// so that no count can overflow (65 535 channels give 2.1e9 IEAR valves).
pub fn components(n: u16, directivity: bool) -> [Components; 3] {
    let n = u64::from(n);
    let k = if directivity { 2 } else { 1 };
    let pairs = n * n.saturating_sub(1) / 2;
    let make = |strategy, links: u64, buffers: u64, pump, tank| {
        let valves = k * (2 * n + links);
        Components {
            strategy,
            inlet_valves: k * n,
            outlet_valves: k * n,
            link_valves: k * links,
            valves,
            buffers,
            valve_equivalents: valves + 2 * buffers,
            pump,
            tank,
        }
    };
    [
        make("DIDO", 0, 0, "≥ 1 (most)", "≥ 0 (most)"),
        make("EEAR", 0, n, "≥ 1 (moderate)", "≥ 0 (moderate)"),
        make("IEAR", pairs, 0, "≥ 1 (least)", "≥ 0 (least)"),
    ]
}

/// The seed's guidance for n channels (Supplementary Note 15), verbatim where it is explicit.
pub fn guidance(n: u16) -> &'static str {
    match n {
        0 | 1 => "N = 1: DIDO and EEAR are optional for actuation (IEAR needs a second channel to recirculate into).",
        2..=4 => "1 <= N < 5: The portability and actuation performance of IEAR are better than DIDO and EEAR.",
        5 => {
            "5 <= N < 6: Compared with DIDO, the complication of IEAR is larger than DIDO but with better \
             performance. The portability and actuation performance of IEAR are better than EEAR."
        }
        _ => {
            "N >= 6: The complication of IEAR is larger than DIDO and EEAR but with better performance. \
             Soft valves integrated into soft circuits can compose a compact valve island, which might \
             further widen the application of IEAR under complicated conditions."
        }
    }
}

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
        // A ring of bellows on a bench does not walk.
        gait: None,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Table S2's formulas, row by row, for 1 to 12 channels: DIDO 2n; EEAR 2n and n buffers
    /// (2n + 2n valve equivalents); IEAR C(n,2) + 2n. Written from the table, not from the code:
    /// C(n,2) is counted here as the number of unordered pairs.
    #[test]
    fn counts_follow_table_s2() {
        for n in 1u16..=12 {
            let nn = u64::from(n);
            let pairs = (0..nn).flat_map(|i| (i + 1..nn).map(move |j| (i, j))).count() as u64;
            let [dido, eear, iear] = components(n, false);
            assert_eq!((dido.strategy, eear.strategy, iear.strategy), ("DIDO", "EEAR", "IEAR"));
            assert_eq!((dido.valves, dido.buffers, dido.link_valves), (2 * nn, 0, 0), "n = {n}");
            assert_eq!((eear.valves, eear.buffers), (2 * nn, nn), "n = {n}");
            assert_eq!(eear.valve_equivalents, 4 * nn, "n = {n}");
            assert_eq!(
                (iear.valves, iear.link_valves, iear.buffers),
                (pairs + 2 * nn, pairs, 0),
                "n = {n}"
            );
            for c in [&dido, &eear, &iear] {
                assert_eq!((c.inlet_valves, c.outlet_valves), (nn, nn));
                assert_eq!(c.valves, c.inlet_valves + c.outlet_valves + c.link_valves);
            }
        }
        // The worked case of the seed: three channels.
        let [dido, eear, iear] = components(3, false);
        assert_eq!((dido.valves, eear.valve_equivalents, iear.valves), (6, 12, 9));
    }

    #[test]
    fn directivity_doubles_every_valve_but_not_the_buffers() {
        let [dido, eear, iear] = components(4, true);
        assert_eq!(dido.valves, 16);
        assert_eq!((eear.valves, eear.buffers), (16, 4));
        assert_eq!(iear.valves, 2 * (6 + 8));
        let [.., iear] = components(u16::MAX, true);
        assert_eq!(iear.valves, 2 * (65_535 * 65_534 / 2 + 2 * 65_535));
    }

    #[test]
    fn the_guidance_follows_the_seed_bands() {
        assert_eq!(components(1, false)[2].link_valves, 0);
        assert!(guidance(1).starts_with("N = 1"));
        assert!(guidance(4).starts_with("1 <= N < 5"));
        assert!(guidance(5).starts_with("5 <= N < 6"));
        assert!(guidance(12).starts_with("N >= 6"));
    }
}
