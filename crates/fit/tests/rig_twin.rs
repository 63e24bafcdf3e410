//! Twin experiments through the engine: the virtual rig simulates the bench procedures with
//! `airloop-engine`, the fits read the logs back and must recover the truth. The engine and the
//! fits share the model's flow and valve laws but not the integration (the fits differentiate
//! sampled pressures), so a pass checks the engine's integration and the fits' extraction.

use airloop_fit::RigError;
use airloop_fit::rig::{DEFAULT_MAX_SAMPLES, flow_test, pump_test, valve_test};
use airloop_fit::units::{P_ATM_PA, RHO_N};
use airloop_fit::{
    FlowSampleOptions, Iso6358Options, LogLimits, OpenDegreeOptions, PumpFitOptions, TimingFitOptions, fit_iso6358,
    fit_pump_log, fit_quartic, fit_valve_timing, flow_samples, open_degree_samples, read_flow_log, read_pump_log,
    read_valve_pulse_log,
};
use airloop_model::flow::Iso6358;
use airloop_model::{Curve, FlowLaw, InletModel, Port, Pump, ValveTiming};

/// 0.05 kPa, the sensor noise of the twin experiments.
const NOISE_KPA: f64 = 0.05;

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs()
}

// Pump (docs/model.md §14): 3 L/min ANR free flow, zero at 200 kPa, into a 1 L tank for 60 s.
const Q_FREE_L_MIN: f64 = 3.0;
const P_ZERO_PA: f64 = 200e3;

fn reference_pump() -> Pump {
    Pump {
        name: "pump".into(),
        inlet: Port::Atmosphere,
        outlet: 0,
        flow: Curve::Linear {
            at_zero: Q_FREE_L_MIN * 1e-3 / 60.0 * RHO_N,
            zero_at_pa: P_ZERO_PA,
        },
        power: Curve::Polynomial {
            coefficients: vec![6.0, 2e-5],
        },
        inlet_model: InletModel::DensityAndRise,
    }
}

fn pump_twin(noise_kpa: f64) {
    let rig = pump_test(&reference_pump(), 1e-3, 60.0, noise_kpa, 1, DEFAULT_MAX_SAMPLES).unwrap();
    let log = read_pump_log(rig.csv.as_bytes(), LogLimits::default()).unwrap();
    assert_eq!(log.t_s.len(), 60_001, "1 kHz for 60 s, both ends");
    let (_, fit) = fit_pump_log(&log, rig.truth.tank_volume_m3, PumpFitOptions::default()).unwrap();
    let lin = fit.linear.model;
    let e_q = rel(lin.free_flow_l_min_anr(), Q_FREE_L_MIN);
    let e_p = rel(lin.zero_flow_p_pa - P_ATM_PA, P_ZERO_PA);
    eprintln!(
        "rig pump σ={noise_kpa} kPa: free flow {:.5} L/min ({e_q:.1e}), zero {:.3} kPa ({e_p:.1e})",
        lin.free_flow_l_min_anr(),
        (lin.zero_flow_p_pa - P_ATM_PA) * 1e-3
    );
    assert!(e_q <= 0.01, "free flow off by {e_q}");
    assert!(e_p <= 0.01, "zero-flow pressure off by {e_p}");
    // The logged power is the pump's curve at the logged pressure.
    let power = log.power_w.as_ref().unwrap();
    let k = 30_000;
    let expect = 6.0 + 2e-5 * (log.p_tank_pa[k] - P_ATM_PA);
    assert!(
        (power[k] - expect).abs() < 2e-5 * 500.0,
        "power {} vs {expect}",
        power[k]
    );
}

#[test]
fn engine_rig_pump_test_recovers_free_flow_and_dead_head_clean() {
    pump_twin(0.0);
}

#[test]
fn engine_rig_pump_test_recovers_free_flow_and_dead_head_through_noise() {
    pump_twin(NOISE_KPA);
}

// Flow (Supplementary Note 11): 10 L upstream, p_low = 0…120 kPa in 10 kPa steps.
const C_TRUE: f64 = 0.5e-8;
const B_TRUE: f64 = 0.3;
const V_HIGH: f64 = 10e-3;

fn iso_truth() -> Iso6358 {
    Iso6358::new(C_TRUE, B_TRUE)
}

fn flow_rig_samples(noise_kpa: f64) -> airloop_fit::FlowSamples {
    let p_lows: Vec<f64> = (0..=12).map(|k| 10.0 * k as f64).collect();
    let rig = flow_test(
        &FlowLaw::Iso6358(iso_truth()),
        V_HIGH,
        &p_lows,
        noise_kpa,
        2,
        DEFAULT_MAX_SAMPLES,
    )
    .unwrap();
    let tests = read_flow_log(rig.csv.as_bytes(), LogLimits::default()).unwrap();
    assert_eq!(tests.len(), 13);
    for (t, &(lo, hi0)) in tests.iter().zip(&rig.truth.tests_gauge_kpa) {
        // Each test starts at max(130, p_low + 30) kPa and ends within 2 kPa of p_low.
        assert!((hi0 - (lo + 30.0_f64).max(130.0)).abs() < 1e-9);
        let last = t.p_high_pa.len() - 1;
        let gap = t.p_high_pa[last] - t.p_low_pa[last];
        assert!(
            gap < 2e3 + 5.0 * noise_kpa * 1e3 && gap > 1.5e3 - 5.0 * noise_kpa * 1e3,
            "gap {gap}"
        );
    }
    flow_samples(&tests, V_HIGH, FlowSampleOptions::default()).unwrap()
}

fn iso_twin(noise_kpa: f64) {
    let samples = flow_rig_samples(noise_kpa);
    let fit = fit_iso6358(&samples, Iso6358Options::default()).unwrap();
    let m = fit.model;
    let e_c = rel(m.c_m3_per_s_pa, C_TRUE);
    eprintln!(
        "rig flow σ={noise_kpa} kPa: C {:.5} dm³/(s·bar) ({e_c:.1e}), b {:.4}, n {}",
        m.c_m3_per_s_pa * 1e8,
        m.b,
        samples.len()
    );
    assert!(e_c <= 0.01, "C off by {e_c}");
    assert!((m.b - B_TRUE).abs() <= 0.02, "b = {}", m.b);

    // The constrained quartic approximates the ISO surface over the sampled domain.
    let q = fit_quartic(&samples).unwrap();
    let truth: Vec<f64> = samples
        .p_high_pa
        .iter()
        .zip(&samples.p_low_pa)
        .map(|(&h, &l)| iso_truth().mass_flow(h, l, RHO_N))
        .collect();
    let mean = truth.iter().sum::<f64>() / truth.len() as f64;
    let ss_tot: f64 = truth.iter().map(|y| (y - mean).powi(2)).sum();
    let ss_res: f64 = samples
        .p_high_pa
        .iter()
        .zip(&samples.p_low_pa)
        .zip(&truth)
        .map(|((&h, &l), y)| (q.eval(h, l) - y).powi(2))
        .sum();
    let r2 = 1.0 - ss_res / ss_tot;
    eprintln!("rig flow σ={noise_kpa} kPa: quartic R² vs ISO truth {r2:.5}");
    assert!(r2 > 0.97, "quartic R² vs the ISO truth {r2}");
}

#[test]
fn engine_rig_flow_test_recovers_iso6358_c_b_and_a_quartic_clean() {
    iso_twin(0.0);
}

#[test]
fn engine_rig_flow_test_recovers_iso6358_c_b_and_a_quartic_through_noise() {
    iso_twin(NOISE_KPA);
}

// Valve (Supplementary Note 12): 1 L tank at 60 kPa venting through a slow valve.
const TAU_ON: f64 = 0.2;
const TAU_OFF: f64 = 0.15;

fn valve_twin(noise_kpa: f64) {
    let law = FlowLaw::Iso6358(Iso6358::new(0.15e-8, B_TRUE));
    let timing = ValveTiming::Linear {
        tau_on_s: TAU_ON,
        tau_off_s: TAU_OFF,
    };
    let pulses = [0.05, 0.10, 0.15, 0.20, 0.25];
    let rig = valve_test(&law, timing, 1e-3, 60.0, &pulses, noise_kpa, 3, DEFAULT_MAX_SAMPLES).unwrap();
    let tests = read_valve_pulse_log(rig.csv.as_bytes(), None, LogLimits::default()).unwrap();
    assert_eq!(tests.iter().map(|t| t.pulse_s).collect::<Vec<_>>(), pulses);
    let psi = |h: f64, l: f64| law.psi(h, l, RHO_N, P_ATM_PA).q_kg_s;
    let samples = open_degree_samples(&tests, 1e-3, psi, OpenDegreeOptions::default()).unwrap();
    let fit = fit_valve_timing(&samples, TimingFitOptions::default()).unwrap();
    let t = fit.timing;
    eprintln!(
        "rig valve σ={noise_kpa} kPa: τ_ON {:.4} s, τ_OFF {:.4} s",
        t.tau_on_s, t.tau_off_s
    );
    assert!((t.tau_on_s - TAU_ON).abs() <= 5e-3, "τ_ON = {}", t.tau_on_s);
    assert!((t.tau_off_s - TAU_OFF).abs() <= 5e-3, "τ_OFF = {}", t.tau_off_s);
}

#[test]
fn engine_rig_valve_test_recovers_tau_on_and_tau_off_clean() {
    valve_twin(0.0);
}

#[test]
fn engine_rig_valve_test_recovers_tau_on_and_tau_off_through_noise() {
    valve_twin(NOISE_KPA);
}

#[test]
fn rig_rejects_bad_setups_with_the_parameter_named() {
    let law = FlowLaw::Iso6358(iso_truth());
    let e = pump_test(&reference_pump(), -1.0, 1.0, 0.0, 0, DEFAULT_MAX_SAMPLES)
        .unwrap_err()
        .to_string();
    assert!(e.contains("tank_volume_m3"), "{e}");
    let e = flow_test(&law, V_HIGH, &[], 0.0, 0, DEFAULT_MAX_SAMPLES)
        .unwrap_err()
        .to_string();
    assert!(e.contains("p_low"), "{e}");
    let e = flow_test(&law, V_HIGH, &[10.0], f64::NAN, 0, DEFAULT_MAX_SAMPLES)
        .unwrap_err()
        .to_string();
    assert!(e.contains("noise_kpa"), "{e}");
    let e = valve_test(
        &law,
        ValveTiming::Ideal,
        1e-3,
        60.0,
        &[1.5],
        0.0,
        0,
        DEFAULT_MAX_SAMPLES,
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("pulse_length_s"), "{e}");
}

/// D4 of the robustness report: `rig pump --duration 1e5s` simulated and stored 1e8 samples and
/// aborted near 2.9 GB. The bound is checked before the engine runs: the call returns at once.
#[test]
fn a_rig_log_longer_than_the_sample_bound_is_refused_before_it_is_simulated() {
    let started = std::time::Instant::now();
    let e = pump_test(&reference_pump(), 1e-3, 1e5, 0.0, 0, DEFAULT_MAX_SAMPLES).unwrap_err();
    let RigError::TooManySamples {
        samples, max_samples, ..
    } = &e
    else {
        panic!("{e}");
    };
    assert_eq!((*samples, *max_samples), (1e8, DEFAULT_MAX_SAMPLES));
    let text = e.to_string();
    assert!(text.contains("1e5 s") || text.contains("100000 s"), "{text}");
    assert!(text.contains("limit of 2000000 samples"), "{text}");
    assert!(started.elapsed().as_secs_f64() < 1.0);
    // Exactly at the bound is allowed: 60 s at 1 kHz is 60 000 samples.
    assert!(pump_test(&reference_pump(), 1e-3, 60.0, 0.0, 0, 60_000).is_ok());
    assert!(matches!(
        pump_test(&reference_pump(), 1e-3, 60.0, 0.0, 0, 59_999),
        Err(RigError::TooManySamples { .. })
    ));
    // Pulse tests: one 1 s record each.
    let law = FlowLaw::Iso6358(iso_truth());
    let timing = ValveTiming::Linear {
        tau_on_s: 0.2,
        tau_off_s: 0.2,
    };
    let e = valve_test(&law, timing, 1e-3, 60.0, &[0.1; 3], 0.0, 0, 2_999).unwrap_err();
    assert!(matches!(e, RigError::TooManySamples { .. }), "{e}");
    // Flow tests, whose length is known only as they run, stop at the bound.
    let e = flow_test(&law, V_HIGH, &[0.0], 0.0, 0, 10_000).unwrap_err();
    assert!(matches!(e, RigError::TooManySamples { .. }), "{e}");
}
