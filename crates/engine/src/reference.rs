//! Reference cases used by the tests, the benchmarks and the integrator decision.
//!
//! [`double_bellows_s14`] is the plausible default Double Bellows of docs/model.md §14 (not the
//! authors' hardware data), built directly in Rust so that the engine can be measured without
//! the configuration layer; the shipped system files describe the same network.

use airloop_control::{ChamberPorts, Layout, Link, Mechanism, PhaseController, Thresholds};
use airloop_model::flow::Iso6358;
use airloop_model::volume::DoubleBellows;
use airloop_model::{
    Actuator, Air, Curve, FlowLaw, InletModel, Network, Node, NodeKind, Passage, Port, Pump, Reverse, Valve,
    ValveTiming, VolumeModel,
};

/// Node indices of [`double_bellows_s14`].
pub const TANK: usize = 0;
pub const C1: usize = 1;
pub const C2: usize = 2;
/// Valve indices of [`double_bellows_s14`].
pub const INLET1: usize = 0;
pub const INLET2: usize = 1;
pub const OUTLET1: usize = 2;
pub const OUTLET2: usize = 3;
pub const LINK21: usize = 4;
pub const LINK12: usize = 5;

/// docs/model.md §14: r = 7.35 mm, s = 10 mm, L = 150 mm, k = 400 N/m, tank 1 L at 125 kPa, six
/// ISO 6358 valves (C = 0.15 dm³/(s·bar), b = 0.3, τ_ON = τ_OFF = 0.2 s), pump 3 L/min (ANR)
/// free flow falling linearly to zero at 200 kPa. Valve and pump powers are placeholders
/// (2 W per valve, a pump of 6 W + 2 W per 100 kPa) for benchmarks; the shipped system carries calibrated ones.
pub fn double_bellows_s14() -> Network {
    let air = Air::default();
    let atm = air.p_atm_pa;
    let valve_law = FlowLaw::Iso6358(Iso6358::new(0.15e-8, 0.3));
    let timing = ValveTiming::Linear {
        tau_on_s: 0.2,
        tau_off_s: 0.2,
    };
    let valve = |name: &str| Valve {
        name: name.into(),
        timing,
        power_w: 2.0,
    };
    let passage = |name: &str, from: Port, to: Port, v: usize| Passage {
        name: name.into(),
        from,
        to,
        valve: Some(v),
        forward: valve_law.clone(),
        reverse: Reverse::Same,
    };
    let free_flow_kg_s = air.rho_normal() * 3.0e-3 / 60.0;
    Network {
        air,
        nodes: vec![
            Node {
                name: "tank".into(),
                kind: NodeKind::Rigid { volume_m3: 1e-3 },
                p0_abs_pa: atm + 125e3,
            },
            Node {
                name: "c1".into(),
                kind: NodeKind::Chamber,
                p0_abs_pa: atm,
            },
            Node {
                name: "c2".into(),
                kind: NodeKind::Chamber,
                p0_abs_pa: atm,
            },
        ],
        actuators: vec![Actuator {
            name: "double_bellows".into(),
            chambers: vec![C1, C2],
            model: VolumeModel::DoubleBellows(DoubleBellows {
                r_m: 7.35e-3,
                s_m: 10e-3,
                l_m: 0.150,
                k_n_per_m: 400.0,
            }),
        }],
        passages: vec![
            passage("inlet1", Port::Node(TANK), Port::Node(C1), INLET1),
            passage("inlet2", Port::Node(TANK), Port::Node(C2), INLET2),
            passage("outlet1", Port::Node(C1), Port::Atmosphere, OUTLET1),
            passage("outlet2", Port::Node(C2), Port::Atmosphere, OUTLET2),
            passage("link21", Port::Node(C2), Port::Node(C1), LINK21),
            passage("link12", Port::Node(C1), Port::Node(C2), LINK12),
        ],
        valves: ["inlet1", "inlet2", "outlet1", "outlet2", "link21", "link12"]
            .map(valve)
            .to_vec(),
        pumps: vec![Pump {
            name: "pump".into(),
            inlet: Port::Atmosphere,
            outlet: TANK,
            flow: Curve::Linear {
                at_zero: free_flow_kg_s,
                zero_at_pa: 200e3,
            },
            power: Curve::Polynomial {
                coefficients: vec![6.0, 2.0e-5],
            },
            inlet_model: InletModel::DensityAndRise,
        }],
    }
}

/// The valve layout of [`double_bellows_s14`] for the mechanism templates.
pub fn double_bellows_layout() -> Layout {
    Layout {
        chambers: vec![
            ChamberPorts {
                sensor: C1,
                inlet: INLET1,
                outlet: OUTLET1,
                buffer_outlet: None,
            },
            ChamberPorts {
                sensor: C2,
                inlet: INLET2,
                outlet: OUTLET2,
                buffer_outlet: None,
            },
        ],
        links: vec![
            Link {
                from: 1,
                to: 0,
                valve: LINK21,
            },
            Link {
                from: 0,
                to: 1,
                valve: LINK12,
            },
        ],
        tank: TANK,
        ..Layout::default()
    }
}

/// The hand-made controller of the reference case: `mechanism` at 75 / 10 kPa, Δp = 10 kPa,
/// pump hysteresis 120 / 125 kPa.
pub fn controller(mechanism: Mechanism) -> PhaseController {
    PhaseController::from_template(
        mechanism,
        &double_bellows_layout(),
        &Thresholds::from_gauge_kpa(75.0, 10.0, 10.0),
    )
    .expect("the reference layout has every valve a template needs")
}
