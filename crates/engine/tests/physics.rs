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
fn double_bellows_chambers_hold_the_air_their_passages_deliver_and_follow_s27_s28() {
    // Two independent checks on the trace of a tight IEAR run, each sample at 1 kHz:
    // 1. The air mass p·V/ξ of each chamber changes by the time integral of the signed flows
    //    of the passages that join it (S11 is mass conservation; a wrong ∂V/∂p coupling, sign
    //    or passage end would move 1e-5 kg). The trapezoid rule on 1 ms samples of a flow
    //    that is continuous (Γ ramps, S40) errs by ~2e-9 kg here: tolerance 1e-5 of the air
    //    that passed through the chamber (8e-4 kg, so ~8e-9 kg).
    // 2. The recorded volumes are S27/S28, V1,2 = π r² L ± c2 (p1 − p2) with
    //    c2 = π² r⁴ s² / (2 k (s² + r²)), written out here from the reference geometry.
    let net = double_bellows_s14();
    let mut ctl = airloop_engine::reference::controller(airloop_control::Mechanism::Iear);
    let out = simulate(&net, &mut ctl, &tight(10.0, Some(1000.0))).unwrap();
    let tr = out.trace.unwrap();
    let xi = net.air.xi();
    let (r, s, l, k): (f64, f64, f64, f64) = (7.35e-3, 10e-3, 0.150, 400.0);
    let pi = std::f64::consts::PI;
    let c2 = pi * pi * r.powi(4) * s * s / (2.0 * k * (s * s + r * r));
    for (c, sign) in [(C1, 1.0), (C2, -1.0)] {
        let mass = |j: usize| tr.p_abs_pa[c][j] * tr.volume_m3[c][j] / xi;
        let inflow = |j: usize| -> f64 {
            net.passages
                .iter()
                .enumerate()
                .map(|(q, pas)| {
                    let f = tr.passage_flow_kg_s[q][j];
                    f * (f64::from(u8::from(pas.to == Port::Node(c))) - f64::from(u8::from(pas.from == Port::Node(c))))
                })
                .sum()
        };
        let (mut delivered, mut through, mut worst) = (0.0, 0.0, 0.0f64);
        for j in 1..tr.len() {
            let h = tr.t_s[j] - tr.t_s[j - 1];
            delivered += 0.5 * h * (inflow(j) + inflow(j - 1));
            through += 0.5 * h * (inflow(j).abs() + inflow(j - 1).abs());
            worst = worst.max((mass(j) - mass(0) - delivered).abs());
        }
        assert!(through > 1e-4, "the chamber must exchange air ({through} kg)");
        assert!(
            worst <= 1e-5 * through,
            "chamber {c}: {worst:.3e} kg off, {through:.3e} kg through"
        );
        for j in 0..tr.len() {
            let v = pi * r * r * l + sign * c2 * (tr.p_abs_pa[C1][j] - tr.p_abs_pa[C2][j]);
            assert!(
                (tr.volume_m3[c][j] - v).abs() <= 1e-12 * v,
                "chamber {c}, t = {}",
                tr.t_s[j]
            );
            assert!((0.0..=1.0).contains(&tr.gamma[0][j]));
        }
    }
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

/// DIDO on the reference case, 20 s sampled at 1 kHz, traced at 100 Hz.
fn dido_with(integrator: IntegratorKind, rtol: f64, atol_pa: f64) -> airloop_engine::Outcome {
    let net = double_bellows_s14();
    let mut ctl = airloop_engine::reference::controller(airloop_control::Mechanism::Dido);
    let mut o = Options {
        duration_s: 20.0,
        integrator,
        atol_pa,
        record_hz: Some(100.0),
        ..Options::default()
    };
    o.tolerances.rtol = rtol;
    simulate(&net, &mut ctl, &o).unwrap()
}

/// Largest pressure difference of any node at the common trace times, Pa.
fn max_pressure_gap(a: &airloop_engine::Outcome, b: &airloop_engine::Outcome) -> f64 {
    let (ta, tb) = (a.trace.as_ref().unwrap(), b.trace.as_ref().unwrap());
    assert_eq!(ta.t_s, tb.t_s);
    let mut gap = 0.0f64;
    for (pa, pb) in ta.p_abs_pa.iter().zip(&tb.p_abs_pa) {
        for (x, y) in pa.iter().zip(pb) {
            gap = gap.max((x - y).abs());
        }
    }
    gap
}

#[test]
fn all_integrators_converge_to_a_tight_reference_at_common_times() {
    // Reference: dopri5 at rtol 1e-11, atol 1e-6 Pa (error ≪ 0.01 Pa). Each method, tight
    // enough that it switches on the same 1 kHz samples, must then follow the same pressures
    // (all three nodes, every 10 ms over 16 cycles) to its own integration error. Measured:
    // rk4 at 1 ms 0.09 Pa, dopri5 at 1e-9 0.16 Pa, bs23 at 1e-9 0.01 Pa; tolerance 1 Pa
    // (5e-6 of the 200 kPa swing), which a wrong stage, dense output or kink would exceed.
    let reference = dido_with(IntegratorKind::Dopri5, 1e-11, 1e-6);
    assert!(reference.cycles >= 15);
    for (name, out) in [
        ("dopri5", dido_with(IntegratorKind::Dopri5, 1e-9, 1e-3)),
        ("bs23", dido_with(IntegratorKind::Bs23, 1e-9, 1e-3)),
        (
            "rk4 at 1 ms",
            dido_with(IntegratorKind::Rk4Fixed { h_s: 1e-3 }, 1e-6, 1.0),
        ),
    ] {
        let gap = max_pressure_gap(&out, &reference);
        assert!(gap < 1.0, "{name}: {gap} Pa from the reference");
        assert_eq!(out.cycle_ends_s, reference.cycle_ends_s, "{name}");
    }
    // rk4 is fourth order: halving the step must shrink its error (measured 0.09 → 0.03 Pa;
    // the sampled switches, not the order, limit the ratio).
    let h1 = max_pressure_gap(
        &dido_with(IntegratorKind::Rk4Fixed { h_s: 1e-3 }, 1e-6, 1.0),
        &reference,
    );
    let h2 = max_pressure_gap(
        &dido_with(IntegratorKind::Rk4Fixed { h_s: 5e-4 }, 1e-6, 1.0),
        &reference,
    );
    assert!(h2 < 0.5 * h1, "rk4: {h1} Pa at 1 ms, {h2} Pa at 0.5 ms");
}

#[test]
fn at_default_tolerances_the_integrators_give_the_reference_indicators() {
    // At rtol 1e-6, atol 1 Pa, a global error of a few pascals moves a threshold crossing of
    // the tank (~5 kPa/s while the pump fills) by a few 1 kHz samples: measured up to 5 ms
    // on a cycle end, so pointwise pressures are not comparable, but the indicators are.
    // Tolerances: cycle ends within 10 samples (10 ms of a 1.25 s cycle), energized valve
    // time within 20 samples of 27.7 s (measured 4), pump energy within 1e-5 (measured 3e-6).
    let reference = dido_with(IntegratorKind::Dopri5, 1e-11, 1e-6);
    for (name, out) in [
        ("dopri5", dido_with(IntegratorKind::Dopri5, 1e-6, 1.0)),
        ("bs23", dido_with(IntegratorKind::Bs23, 1e-6, 1.0)),
    ] {
        assert_eq!(out.cycles, reference.cycles, "{name}");
        for (a, b) in out.cycle_ends_s.iter().zip(&reference.cycle_ends_s) {
            assert!((a - b).abs() <= 10e-3 + 1e-9, "{name}: cycle end {a} vs {b}");
        }
        let on = |o: &airloop_engine::Outcome| o.energy.valve_on_s.iter().sum::<f64>();
        assert!(
            (on(&out) - on(&reference)).abs() <= 20e-3,
            "{name}: valves on {} vs {} s",
            on(&out),
            on(&reference)
        );
        let (e, e0) = (out.energy.pump_energy_j, reference.energy.pump_energy_j);
        assert!((e - e0).abs() <= 1e-5 * e0, "{name}: pump energy {e} vs {e0} J");
    }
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
