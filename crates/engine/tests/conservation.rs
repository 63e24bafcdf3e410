//! Mass conservation over randomized networks: the air in all nodes changes only by what the
//! pumps take in and what flows to the atmosphere (docs/model.md §3).
mod common;

use airloop_engine::{Options, simulate};
use airloop_model::volume::DoubleBellows;
use airloop_model::{Actuator, Air, Curve, InletModel, Network, Node, NodeKind, Port, Pump, ValveTiming, VolumeModel};
use common::*;
use proptest::prelude::*;

#[derive(Debug, Clone)]
struct Case {
    tanks: Vec<(f64, f64)>,
    bellows: bool,
    links: Vec<(usize, usize, f64, f64, f64)>,
    switches: Vec<(f64, usize, bool)>,
    pump: bool,
}

fn case() -> impl Strategy<Value = Case> {
    (1usize..4, any::<bool>()).prop_flat_map(|(n_tanks, bellows)| {
        let n_nodes = n_tanks + if bellows { 2 } else { 0 };
        (
            prop::collection::vec((1e-4f64..5e-3, 101e3f64..400e3), n_tanks),
            Just(bellows),
            // from, to (n_nodes = atmosphere), C in dm³/(s·bar), b, τ
            prop::collection::vec(
                (0..=n_nodes, 0..=n_nodes, 0.05f64..0.5, 0.1f64..0.5, 0.01f64..0.3),
                1..6,
            ),
            prop::collection::vec((0.0f64..1.5, 0usize..6, any::<bool>()), 0..10),
            any::<bool>(),
        )
            .prop_map(|(tanks, bellows, links, switches, pump)| Case {
                tanks,
                bellows,
                links,
                switches,
                pump,
            })
    })
}

fn build(c: &Case) -> Option<Network> {
    let mut nodes: Vec<Node> = c
        .tanks
        .iter()
        .enumerate()
        .map(|(i, (v, p))| rigid(&format!("t{i}"), *v, *p))
        .collect();
    let mut actuators = vec![];
    if c.bellows {
        let k = nodes.len();
        for (i, p) in [(0, 150e3), (1, 110e3)] {
            nodes.push(Node {
                name: format!("c{i}"),
                kind: NodeKind::Chamber,
                p0_abs_pa: p,
            });
        }
        actuators.push(Actuator {
            name: "bellows".into(),
            chambers: vec![k, k + 1],
            model: VolumeModel::DoubleBellows(DoubleBellows {
                r_m: 7.35e-3,
                s_m: 10e-3,
                l_m: 0.15,
                k_n_per_m: 400.0,
            }),
        });
    }
    let n = nodes.len();
    let port = |i: usize| if i == n { Port::Atmosphere } else { Port::Node(i) };
    let mut passages = vec![];
    let mut valves = vec![];
    for (k, (a, b, cc, bb, tau)) in c.links.iter().enumerate() {
        if a == b {
            continue;
        }
        let v = valves.len();
        valves.push(valve(
            &format!("v{k}"),
            ValveTiming::Linear {
                tau_on_s: *tau,
                tau_off_s: *tau,
            },
        ));
        passages.push(valved(&format!("p{k}"), port(*a), port(*b), v, iso(*cc, *bb)));
    }
    if valves.is_empty() {
        return None;
    }
    let air = Air::default();
    Some(Network {
        air,
        nodes,
        actuators,
        passages,
        valves,
        pumps: vec![Pump {
            name: "pump".into(),
            inlet: Port::Atmosphere,
            outlet: 0,
            flow: Curve::Linear {
                at_zero: air.rho_normal() * 5e-5,
                zero_at_pa: 300e3,
            },
            power: Curve::Polynomial {
                coefficients: vec![5.0],
            },
            inlet_model: InletModel::DensityAndRise,
        }],
    })
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 48, ..ProptestConfig::default() })]
    #[test]
    fn mass_is_conserved_over_randomized_networks(c in case()) {
        let Some(net) = build(&c) else { return Ok(()) };
        let nv = net.valves.len();
        let mut events: Vec<(f64, usize, bool)> = (0..nv).map(|v| (0.0, v, true)).collect();
        events.extend(c.switches.iter().map(|(t, v, on)| (*t, v % nv, *on)));
        events.sort_by(|a, b| a.0.total_cmp(&b.0));
        let mut ctl = Script::new(nv, events, c.pump);
        let mut opts = Options { duration_s: 2.0, atol_pa: 1e-4, ..Options::default() };
        opts.tolerances.rtol = 1e-11;
        let out = simulate(&net, &mut ctl, &opts).unwrap();
        let rel = out.mass.relative_imbalance().abs();
        prop_assert!(rel <= 1e-9, "relative mass imbalance {rel:e}");
    }
}
