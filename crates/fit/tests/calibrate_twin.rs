//! Twin experiment of the trace calibration: a Double Bellows run under DIDO is the
//! "measurement"; from a network whose inlet valve C is 30 % high and whose pump free flow is
//! 20 % low, calibration must find the truth again.

use airloop_control::Mechanism;
use airloop_engine::reference::{controller, double_bellows_s14};
use airloop_engine::{Mode, Options, simulate};
use airloop_fit::rig::SensorNoise;
use airloop_fit::{
    CalibrateError, CalibrateOptions, DEFAULT_MAX_RECORD_SAMPLES, FreeParam, MeasuredNode, MeasuredTrace, calibrate,
    param_value, set_param,
};
use airloop_model::flow::{QUARTIC_TERMS, Quartic};
use airloop_model::{Curve, FlowLaw, Network, NodeKind, ValveTiming};

const DURATION_S: f64 = 6.0;
const MEASURE_HZ: f64 = 100.0;
const NOISE_PA: f64 = 50.0; // 0.05 kPa

fn inlet_c(net: &Network) -> f64 {
    match &net.passages[0].forward {
        FlowLaw::Iso6358(l) => l.c_m3_per_s_pa,
        other => panic!("inlet1 is not ISO 6358: {other:?}"),
    }
}

fn free_flow(net: &Network) -> f64 {
    match net.pumps[0].flow {
        Curve::Linear { at_zero, .. } => at_zero,
        ref other => panic!("pump curve is not linear: {other:?}"),
    }
}

fn measurement(noise_pa: f64) -> MeasuredTrace {
    let net = double_bellows_s14();
    let opts = Options {
        duration_s: DURATION_S,
        mode: Mode::EventLocated,
        record_hz: Some(MEASURE_HZ),
        ..Options::default()
    };
    let out = simulate(&net, &mut controller(Mechanism::Dido), &opts).unwrap();
    assert!(
        out.cycles >= 2,
        "the run must switch the valves and the pump: {} cycles",
        out.cycles
    );
    let mut m = MeasuredTrace::from_trace(out.trace.as_ref().unwrap(), &["tank", "c1", "c2"], 1).unwrap();
    let mut noise = SensorNoise::new(17, noise_pa);
    for s in &mut m.nodes {
        for p in &mut s.p_abs_pa {
            *p += noise.sample();
        }
    }
    m
}

fn perturbed() -> Network {
    let mut net = double_bellows_s14();
    if let FlowLaw::Iso6358(l) = &mut net.passages[0].forward {
        l.c_m3_per_s_pa *= 1.3;
    }
    if let Curve::Linear { at_zero, .. } = &mut net.pumps[0].flow {
        *at_zero *= 0.8;
    }
    net
}

fn free() -> Vec<FreeParam> {
    vec![
        FreeParam::ValveC {
            passage: "inlet1".into(),
        },
        FreeParam::PumpFreeFlow,
    ]
}

fn twin(noise_pa: f64, tol: f64) {
    let truth = double_bellows_s14();
    let truths = [inlet_c(&truth), free_flow(&truth)];
    let m = measurement(noise_pa);
    let start = std::time::Instant::now();
    let res = calibrate(
        &perturbed(),
        || controller(Mechanism::Dido),
        &m,
        &free(),
        &CalibrateOptions::default(),
    )
    .unwrap();
    eprintln!(
        "calibrate σ={noise_pa} Pa: rms {:.2} → {:.3} Pa, {} iterations, {} runs, converged {}, {:.2} s",
        res.initial_rms_pa,
        res.rms_pa,
        res.iterations,
        res.simulations,
        res.converged,
        start.elapsed().as_secs_f64()
    );
    assert!(res.converged);
    for (p, truth) in res.params.iter().zip(truths) {
        let err = (p.value - truth).abs() / truth;
        let z = (p.value - truth).abs() / p.std_uncertainty;
        eprintln!(
            "  {}: start {:.5e}, fit {:.5e} ± {:.2e}, truth {truth:.5e} (rel err {err:.1e}, {z:.2} σ)",
            p.param, p.initial, p.value, p.std_uncertainty
        );
        assert!(err <= tol, "{} off by {err}", p.param);
        assert!(p.std_uncertainty.is_finite() && p.std_uncertainty > 0.0);
        if noise_pa > 0.0 {
            assert!(z <= 3.0, "{}: truth {z} σ away", p.param);
            // The residual is the sensor noise once the parameters are right.
            assert!((res.rms_pa - noise_pa).abs() < 0.1 * noise_pa, "rms {}", res.rms_pa);
        }
    }
    assert_eq!(inlet_c(&res.network), res.params[0].value);
    assert_eq!(free_flow(&res.network), res.params[1].value);
}

#[test]
fn calibration_recovers_inlet_c_and_pump_free_flow_from_a_clean_trace() {
    twin(0.0, 0.02);
}

#[test]
fn calibration_recovers_inlet_c_and_pump_free_flow_through_sensor_noise() {
    twin(NOISE_PA, 0.05);
}

#[test]
fn calibration_names_what_is_wrong_instead_of_panicking() {
    let net = double_bellows_s14();
    let m = measurement(0.0);
    let run = |net: &Network, m: &MeasuredTrace, free: &[FreeParam]| {
        calibrate(
            net,
            || controller(Mechanism::Dido),
            m,
            free,
            &CalibrateOptions::default(),
        )
        .unwrap_err()
        .to_string()
    };
    let e = run(&net, &m, &[FreeParam::ValveC { passage: "nope".into() }]);
    assert!(e.contains("\"nope\"") && e.contains("inlet1"), "{e}");
    let e = run(&net, &m, &[FreeParam::TankVolume { node: "c1".into() }]);
    assert!(e.contains("chamber"), "{e}");
    let e = run(&net, &m, &[FreeParam::ValveTau { valve: "x".into() }]);
    assert!(e.contains("no valve called \"x\""), "{e}");
    let e = run(&net, &m, &[]);
    assert!(e.contains("no free parameter"), "{e}");
    let e = run(&net, &MeasuredTrace::default(), &free());
    assert!(e.contains("t_s is empty"), "{e}");
    let mut bad = m.clone();
    bad.nodes[1].node = "c9".into();
    let e = run(&net, &bad, &free());
    assert!(e.contains("\"c9\""), "{e}");
    let mut bad = m.clone();
    bad.nodes[0].p_abs_pa[3] = f64::NAN;
    let e = run(&net, &bad, &free());
    assert!(e.contains("p_abs_pa[3]"), "{e}");

    let mut quartic = net.clone();
    quartic.passages[0].forward = FlowLaw::Quartic(Quartic {
        coefficients: [0.0; QUARTIC_TERMS],
        p_high_range_pa: [0.0, 2e5],
        p_low_range_pa: [0.0, 2e5],
    });
    let err = calibrate(
        &quartic,
        || controller(Mechanism::Dido),
        &m,
        &free()[..1],
        &CalibrateOptions::default(),
    )
    .unwrap_err();
    assert!(matches!(err, CalibrateError::NotInNetwork { .. }), "{err}");
    assert!(err.to_string().contains("quartic"), "{err}");
}

#[test]
fn calibration_fits_tank_volume_and_valve_tau_on_a_short_window() {
    // The tank volume moves the pump's hysteresis switching and so the phase of every later cycle:
    // over 6 s a 2 % error already costs 13 kPa RMS and the cost has local minima. A 3 s window
    // keeps the start (tank +10 %, τ −10 %) inside the basin of the truth.
    let mut m = measurement(0.0);
    let n = m.t_s.iter().filter(|&&t| t <= 3.0).count();
    m.t_s.truncate(n);
    for s in &mut m.nodes {
        s.p_abs_pa.truncate(n);
    }
    let mut net = double_bellows_s14();
    net.nodes[0].kind = NodeKind::Rigid { volume_m3: 1.1e-3 };
    net.valves[0].timing = ValveTiming::Linear {
        tau_on_s: 0.18,
        tau_off_s: 0.18,
    };
    let free = [
        FreeParam::TankVolume { node: "tank".into() },
        FreeParam::ValveTau { valve: "inlet1".into() },
    ];
    let res = calibrate(
        &net,
        || controller(Mechanism::Dido),
        &m,
        &free,
        &CalibrateOptions::default(),
    )
    .unwrap();
    eprintln!(
        "volume/τ: {:.6e} m³, {:.6} s; rms {:.1} → {:.3} Pa in {} iterations",
        res.params[0].value, res.params[1].value, res.initial_rms_pa, res.rms_pa, res.iterations
    );
    assert!(res.converged);
    assert!((res.params[0].value - 1e-3).abs() < 1e-3 * 0.02);
    assert!((res.params[1].value - 0.2).abs() < 0.2 * 0.02);
    // Both τ moved together: equal τ stay equal.
    let ValveTiming::Linear { tau_on_s, tau_off_s } = res.network.valves[0].timing else {
        panic!("timing changed kind");
    };
    assert!((tau_on_s - tau_off_s).abs() < 1e-12 && tau_on_s == res.params[1].value);
}

/// D1 of the robustness report: a 21-row log whose last time is 1e6 s made every residual
/// evaluation record 1e9 samples, and the run aborted near 2.9 GB. The record length is bounded
/// before the first simulation; the error names the last time, the rate and the limit.
#[test]
fn a_log_too_long_to_simulate_is_refused_before_any_simulation() {
    let t_s: Vec<f64> = (0..21).map(|i| i as f64 * 5e4).collect();
    let m = MeasuredTrace {
        nodes: vec![MeasuredNode {
            node: "tank".into(),
            p_abs_pa: vec![226_325.0; t_s.len()],
        }],
        t_s,
    };
    let started = std::time::Instant::now();
    let net = double_bellows_s14();
    let e = calibrate(
        &net,
        || controller(Mechanism::Dido),
        &m,
        &[FreeParam::PumpFreeFlow],
        &CalibrateOptions::default(),
    )
    .unwrap_err();
    let CalibrateError::TooLong {
        samples, max_samples, ..
    } = &e
    else {
        panic!("{e}");
    };
    assert_eq!(*max_samples, DEFAULT_MAX_RECORD_SAMPLES);
    assert!(*samples >= 1e9, "{samples}");
    let text = e.to_string();
    assert!(
        text.contains("1000000 s") && text.contains("limit of 2000000"),
        "{text}"
    );
    assert!(started.elapsed().as_secs_f64() < 1.0);
    // The bound is the option: raised, the same log passes this check (and would simulate).
    let short = MeasuredTrace {
        t_s: m.t_s[..3].iter().map(|t| t * 1e-5).collect(),
        nodes: vec![MeasuredNode {
            node: "tank".into(),
            p_abs_pa: vec![226_325.0; 3],
        }],
    };
    let tight = CalibrateOptions {
        max_record_samples: 100,
        ..CalibrateOptions::default()
    };
    let e = calibrate(
        &net,
        || controller(Mechanism::Dido),
        &short,
        &[FreeParam::PumpFreeFlow],
        &tight,
    )
    .unwrap_err();
    assert!(matches!(e, CalibrateError::TooLong { .. }), "{e}");
}

/// Setting a parameter goes through the same code as the fit's steps: ratios kept, names and
/// values checked.
#[test]
fn set_param_moves_one_parameter_and_keeps_its_ratios() {
    let mut net = double_bellows_s14();
    let tau = FreeParam::ValveTau {
        valve: net.valves[0].name.clone(),
    };
    let ValveTiming::Linear { tau_on_s, tau_off_s } = net.valves[0].timing else {
        panic!("the reference valves have linear timing");
    };
    set_param(&mut net, &tau, 2.0 * tau_on_s).unwrap();
    assert_eq!(param_value(&net, &tau).unwrap(), 2.0 * tau_on_s);
    let ValveTiming::Linear { tau_off_s: off, .. } = net.valves[0].timing else {
        unreachable!()
    };
    assert!((off / tau_off_s - 2.0).abs() < 1e-12);
    set_param(&mut net, &FreeParam::PumpFreeFlow, 1e-4).unwrap();
    assert_eq!(free_flow(&net), 1e-4);
    let e = set_param(&mut net, &FreeParam::PumpFreeFlow, -1.0).unwrap_err();
    assert!(matches!(e, CalibrateError::NonPositiveStart { .. }), "{e}");
    let e = set_param(&mut net, &FreeParam::TankVolume { node: "nope".into() }, 1e-3).unwrap_err();
    assert!(e.to_string().contains("nope"), "{e}");
}
