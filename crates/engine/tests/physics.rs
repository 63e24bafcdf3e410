//! Physical laws the engine must reproduce: analytic solutions, conservation, exact events.
mod common;

use airloop_control::{Commands, Condition, Controller, Status};
use airloop_engine::reference::{C1, C2, double_bellows_s14};
use airloop_engine::{IntegratorKind, Mode, Options, SimError, simulate};
use airloop_model::volume::LinearCompliance;
use airloop_model::{Actuator, Air, ModelError, Network, Node, NodeKind, Port, ValveTiming, VolumeModel};
use common::*;

fn tight(duration_s: f64, record_hz: Option<f64>) -> Options {
    let mut o = Options {
        duration_s,
        record_hz,
        atol_pa: 1e-6,
        ..Options::default()
    };
    o.tolerances.rtol = 1e-11;
    o
}

#[test]
fn rigid_tank_venting_through_a_choked_orifice_decays_exponentially() {
    // Choked while p ≥ p_a/b: dp/dt = −R T C ρ_n p / V, so p = p0·exp(−t/τ), τ = V/(R T C ρ_n).
    let (v, c, b) = (1e-3, 0.15, 0.3);
    let p0 = 900e3;
    let net = venting_tank(v, p0, iso(c, b), ValveTiming::Ideal);
    let air = Air::default();
    let tau = v / (air.xi() * c * 1e-8 * air.rho_normal());
    let t_choked = tau * (p0 / (ATM / b)).ln(); // leaves the choked regime here
    let opts = tight(0.95 * t_choked, Some(100.0));
    let out = simulate(&net, &mut Hold(vec![true]), &opts).unwrap();
    let tr = out.trace.unwrap();
    assert!(tr.len() > 50);
    for (k, t) in tr.t_s.iter().enumerate() {
        let exact = p0 * (-t / tau).exp();
        let got = tr.p_abs_pa[0][k];
        assert!((got - exact).abs() <= 1e-7 * exact, "t = {t}: {got} vs {exact}");
    }
}

#[test]
fn two_rigid_tanks_equalize_to_volume_weighted_mean() {
    let (v1, v2, p1, p2) = (1e-3, 3e-3, 500e3, 120e3);
    let net = Network {
        air: Air::default(),
        nodes: vec![rigid("a", v1, p1), rigid("b", v2, p2)],
        actuators: vec![],
        passages: vec![valved("link", Port::Node(0), Port::Node(1), 0, iso(0.5, 0.3))],
        valves: vec![valve(
            "link",
            ValveTiming::Linear {
                tau_on_s: 0.2,
                tau_off_s: 0.2,
            },
        )],
        pumps: vec![],
    };
    let out = simulate(&net, &mut Hold(vec![true]), &tight(30.0, None)).unwrap();
    let mean = (p1 * v1 + p2 * v2) / (v1 + v2);
    for p in &out.final_p_abs_pa {
        assert!((p - mean).abs() < 1e-3, "{p} vs {mean}");
    }
}

#[test]
fn double_bellows_total_volume_stays_constant_along_a_run() {
    let net = double_bellows_s14();
    let mut ctl = airloop_engine::reference::controller(airloop_control::Mechanism::Iear);
    let out = simulate(
        &net,
        &mut ctl,
        &Options {
            duration_s: 10.0,
            record_hz: Some(200.0),
            ..Options::default()
        },
    )
    .unwrap();
    let tr = out.trace.unwrap();
    let v0 = tr.volume_m3[C1][0] + tr.volume_m3[C2][0];
    let mut moved = 0.0f64;
    for k in 0..tr.len() {
        let total = tr.volume_m3[C1][k] + tr.volume_m3[C2][k];
        assert!((total - v0).abs() <= 1e-15, "sample {k}");
        moved = moved.max((tr.volume_m3[C1][k] - tr.volume_m3[C2][k]).abs());
        assert!((0.0..=1.0).contains(&tr.gamma[0][k]));
    }
    assert!(moved > 1e-6, "the chambers must actually deform ({moved} m³)");
}

#[test]
fn valve_open_degree_in_a_run_follows_s40_for_a_partial_pulse() {
    // Command ON at 0.1 s for Δt = 0.1 s with τ = 0.2 s: Γ rises to 0.5, holds 0.1 s, falls.
    let timing = ValveTiming::Linear {
        tau_on_s: 0.2,
        tau_off_s: 0.2,
    };
    let net = venting_tank(1e-3, 160e3, iso(0.15, 0.3), timing);
    let mut ctl = Script::new(1, vec![(0.1, 0, true), (0.2, 0, false)], false);
    let out = simulate(&net, &mut ctl, &tight(0.6, Some(1000.0))).unwrap();
    let tr = out.trace.unwrap();
    let expect = |t: f64| -> f64 {
        if t < 0.1 {
            0.0
        } else if t < 0.2 {
            (t - 0.1) / 0.2
        } else if t < 0.3 {
            0.5
        } else {
            (0.5 - (t - 0.3) / 0.2).max(0.0)
        }
    };
    for (k, t) in tr.t_s.iter().enumerate() {
        assert!(
            (tr.gamma[0][k] - expect(*t)).abs() < 1e-9,
            "t = {t}: Γ = {}",
            tr.gamma[0][k]
        );
    }
    // No flow before the valve opens, flow while it is (partly) open, none after it closes.
    assert_eq!(tr.p_abs_pa[0][50], 160e3);
    assert!(tr.p_abs_pa[0][450] < tr.p_abs_pa[0][150]);
    assert_eq!(tr.p_abs_pa[0][500], tr.p_abs_pa[0][599]);
}

/// Closes the vent when the tank pressure falls to a threshold, and remembers when.
struct CloseAt {
    p_pa: f64,
    closed_at: Option<f64>,
}

impl Controller for CloseAt {
    fn update(&mut self, t: f64, p: &[f64], cmd: &mut Commands) {
        if self.closed_at.is_none() && p[0] <= self.p_pa {
            self.closed_at = Some(t);
        }
        cmd.valves[0] = self.closed_at.is_none();
    }
    fn watch(&self, out: &mut Vec<Condition>) {
        if self.closed_at.is_none() {
            out.push(Condition::AtMost {
                node: 0,
                p_pa: self.p_pa,
            });
        }
    }
    fn status(&self) -> Status {
        Status::default()
    }
}

#[test]
fn event_mode_locates_a_threshold_crossing_within_a_microsecond() {
    let (v, p0, px) = (1e-3, 900e3, 500e3);
    let net = venting_tank(v, p0, iso(0.15, 0.3), ValveTiming::Ideal);
    let air = Air::default();
    let tau = v / (air.xi() * 0.15e-8 * air.rho_normal());
    let exact = tau * (p0 / px).ln();
    let mut ctl = CloseAt {
        p_pa: px,
        closed_at: None,
    };
    let opts = Options {
        mode: Mode::EventLocated,
        ..tight(2.0 * exact, None)
    };
    let out = simulate(&net, &mut ctl, &opts).unwrap();
    let t = ctl.closed_at.expect("the threshold is crossed");
    assert!((t - exact).abs() < 1e-6, "located {t}, analytic {exact}");
    // Sampled at 1 kHz the same controller acts up to one sample late, never early.
    let mut ctl = CloseAt {
        p_pa: px,
        closed_at: None,
    };
    simulate(&net, &mut ctl, &tight(2.0 * exact, None)).unwrap();
    let ts = ctl.closed_at.unwrap();
    assert!(
        ts >= exact && ts - exact <= 1e-3 + 1e-9,
        "sampled {ts}, analytic {exact}"
    );
    assert_eq!(out.events, 1);
}

#[test]
fn singular_pressure_matrix_is_an_error_naming_the_chamber_and_time() {
    // M = diag(V) + diag(p)·C with C = [[0, V0/p_a], [V0/p_a, 0]] is singular at p = p_a.
    let v0 = 1e-5;
    let cross = v0 / ATM;
    let net = Network {
        air: Air::default(),
        nodes: vec![
            Node {
                name: "left".into(),
                kind: NodeKind::Chamber,
                p0_abs_pa: ATM,
            },
            Node {
                name: "right".into(),
                kind: NodeKind::Chamber,
                p0_abs_pa: ATM,
            },
        ],
        actuators: vec![Actuator {
            name: "squeezer".into(),
            chambers: vec![0, 1],
            model: VolumeModel::Linear(LinearCompliance {
                v0_m3: vec![v0, v0],
                compliance_m3_per_pa: vec![0.0, cross, cross, 0.0],
            }),
        }],
        passages: vec![],
        valves: vec![],
        pumps: vec![],
    };
    let err = simulate(&net, &mut Hold(vec![]), &Options::default()).unwrap_err();
    match err {
        SimError::Model(ModelError::Singular {
            actuator, node, t_s, ..
        }) => {
            assert_eq!(actuator, "squeezer");
            assert!(node == "left" || node == "right");
            assert_eq!(t_s, 0.0);
        }
        other => panic!("expected a singular-matrix error, got {other}"),
    }
}

#[test]
fn all_integrators_agree_on_the_reference_case() {
    let net = double_bellows_s14();
    let run = |integrator| {
        let mut ctl = airloop_engine::reference::controller(airloop_control::Mechanism::Dido);
        let o = Options {
            duration_s: 20.0,
            integrator,
            ..Options::default()
        };
        simulate(&net, &mut ctl, &o).unwrap()
    };
    let a = run(IntegratorKind::Dopri5);
    let b = run(IntegratorKind::Bs23);
    let c = run(IntegratorKind::Rk4Fixed { h_s: 1e-3 });
    assert_eq!(a.cycles, b.cycles);
    assert_eq!(a.cycles, c.cycles);
    assert!(a.cycles >= 8);
}

#[test]
fn a_chamber_volume_reaching_zero_is_an_error_naming_the_chamber() {
    // V = 10 mL + 1 mL/kPa·(p − p_a): at 30 kPa below atmosphere the chamber would vanish.
    let net = Network {
        air: Air::default(),
        nodes: vec![
            Node {
                name: "pouch".into(),
                kind: NodeKind::Chamber,
                p0_abs_pa: ATM,
            },
            rigid("vacuum", 10.0, ATM - 60e3),
        ],
        actuators: vec![Actuator {
            name: "soft".into(),
            chambers: vec![0],
            model: VolumeModel::Linear(LinearCompliance::single(1e-5, 1e-9)),
        }],
        passages: vec![valved("suck", Port::Node(0), Port::Node(1), 0, iso(0.5, 0.3))],
        valves: vec![valve("suck", ValveTiming::Ideal)],
        pumps: vec![],
    };
    let err = simulate(&net, &mut Hold(vec![true]), &Options::default()).unwrap_err();
    match err {
        SimError::Model(ModelError::NonPositiveVolume { node, t_s, .. }) => {
            assert_eq!(node, "pouch");
            assert!(t_s > 0.0 && t_s < 60.0);
        }
        other => panic!("expected a vanishing-volume error, got {other}"),
    }
}

#[test]
fn a_controller_built_for_a_bigger_plant_is_refused_before_the_run() {
    // The reference controller drives six valves; a one-valve tank cannot host it.
    let net = venting_tank(1e-3, 200e3, iso(0.15, 0.3), ValveTiming::Ideal);
    let mut ctl = airloop_engine::reference::controller(airloop_control::Mechanism::Iear);
    let err = simulate(&net, &mut ctl, &Options::default()).unwrap_err();
    assert!(
        matches!(
            err,
            SimError::Mismatch {
                controller: 6,
                valves: 1,
                ..
            }
        ),
        "{err}"
    );
}
