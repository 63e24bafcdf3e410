//! Twin experiments: simulate the bench procedures with known parameters, fit, and recover them.

mod common;

use airloop_fit::{
    FlowSampleOptions, Iso6358Options, LogLimits, OpenDegreeOptions, PumpFitOptions, SubsonicExponent,
    TimingFitOptions, fit_iso6358, fit_pump_log, fit_pump_power, fit_quartic, fit_valve_timing, flow_samples,
    open_degree_samples, read_flow_log, read_pump_log, read_valve_pulse_log,
};
use common::{Noise, P_A, RHO_N, flow_log_csv, iso_flow, pulse_log_csv, pump_log_csv};

const SENSOR_SIGMA_PA: f64 = 50.0; // 0.05 kPa

// Pump rig (docs/model.md §14): 3 L/min ANR free flow, zero at 200 kPa, 1 L tank, 60 s.
const V_PUMP_TANK: f64 = 1e-3;
const Q_FREE_L_MIN: f64 = 3.0;
const P_ZERO_GAUGE: f64 = 200e3;

fn q_free_kg_s() -> f64 {
    Q_FREE_L_MIN * 1e-3 / 60.0 * RHO_N
}

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs()
}

fn pump_recovery(sigma: f64, tol_flow: f64, tol_zero: f64) {
    let csv = pump_log_csv(
        V_PUMP_TANK,
        q_free_kg_s(),
        P_ZERO_GAUGE,
        60.0,
        &mut Noise::new(7, sigma),
    );
    let log = read_pump_log(csv.as_bytes(), LogLimits::default()).unwrap();
    let (samples, fit) = fit_pump_log(&log, V_PUMP_TANK, PumpFitOptions::default()).unwrap();
    let lin = fit.linear.model;
    let e_q = rel(lin.free_flow_l_min_anr(), Q_FREE_L_MIN);
    let e_p = rel(lin.zero_flow_p_pa - P_A, P_ZERO_GAUGE);
    eprintln!(
        "pump σ={sigma}: free flow {:.5} L/min ({e_q:.2e}), zero {:.3} kPa ({e_p:.2e}), R² {:.6}",
        lin.free_flow_l_min_anr(),
        (lin.zero_flow_p_pa - P_A) * 1e-3,
        fit.linear.quality.r_squared
    );
    assert!(e_q < tol_flow, "free flow error {e_q}");
    assert!(e_p < tol_zero, "zero-flow pressure error {e_p}");
    // The cubic must reproduce the straight line over the sampled range.
    let (lo, hi) = fit.polynomial.domain_pa;
    assert!(lo - P_A < 5e3 && hi - P_A > 140e3, "domain {lo}..{hi}");
    for k in 0..=10 {
        let p = lo + (hi - lo) * k as f64 / 10.0;
        let truth = q_free_kg_s() * (1.0 - (p - P_A) / P_ZERO_GAUGE);
        assert!((fit.polynomial.model.eval(p) - truth).abs() < tol_flow * q_free_kg_s() * 2.0);
    }
    assert!(fit.linear.quality.r_squared > if sigma == 0.0 { 0.999999 } else { 0.99 });
    assert_eq!(fit.linear.quality.n_samples, samples.p_tank_pa.len());
}

#[test]
fn pump_twin_recovers_the_linear_curve_from_a_clean_log() {
    pump_recovery(0.0, 1e-4, 1e-4);
}

#[test]
fn pump_twin_recovers_the_linear_curve_through_sensor_noise() {
    pump_recovery(SENSOR_SIGMA_PA, 5e-3, 5e-3);
}

#[test]
fn pump_power_fit_recovers_a_rising_line_through_noise() {
    let mut noise = Noise::new(3, 0.05);
    let p: Vec<f64> = (0..5000).map(|i| P_A + 200e3 * i as f64 / 5000.0).collect();
    let w: Vec<f64> = p.iter().map(|p| 4.0 + 0.02e-3 * (p - P_A) + noise.sample()).collect();
    let fit = fit_pump_power(&p, &w, 2).unwrap();
    assert!((fit.linear.model.power_at_ambient_w - 4.0).abs() < 0.01);
    assert!(rel(fit.linear.model.slope_w_per_pa, 0.02e-3) < 0.01);
    assert!(
        (fit.linear.quality.rms - 0.05).abs() < 0.005,
        "rms {}",
        fit.linear.quality.rms
    );
    assert!((fit.polynomial.model.eval(P_A + 100e3) - 6.0).abs() < 0.01);
}

// Flow rig (Supplementary Note 11): 10 L upstream tank from 200 kPa into p_low = 0…120 kPa.
const V_HIGH: f64 = 10e-3;
const C_TRUE: f64 = 0.5e-8; // 0.5 dm³/(s·bar)
const B_TRUE: f64 = 0.3;

fn p_lows() -> Vec<f64> {
    (0..=12).map(|k| k as f64 * 10e3).collect()
}

fn flow_samples_from_rig(sigma: f64) -> airloop_fit::FlowSamples {
    let psi = |hi: f64, lo: f64| iso_flow(C_TRUE, B_TRUE, hi, lo);
    let csv = flow_log_csv(V_HIGH, psi, 200e3, &p_lows(), &mut Noise::new(11, sigma));
    let tests = read_flow_log(csv.as_bytes(), LogLimits::default()).unwrap();
    assert_eq!(tests.len(), 13);
    flow_samples(&tests, V_HIGH, FlowSampleOptions::default()).unwrap()
}

fn iso_recovery(sigma: f64, tol_c: f64, tol_b: f64) {
    let samples = flow_samples_from_rig(sigma);
    let fit = fit_iso6358(&samples, Iso6358Options::default()).unwrap();
    let m = fit.model;
    eprintln!(
        "iso σ={sigma}: C {:.5} dm3/(s bar), b {:.5}, R² {:.6}, n {}",
        m.c_m3_per_s_pa * 1e8,
        m.b,
        fit.quality.r_squared,
        fit.quality.n_samples
    );
    assert!(rel(m.c_m3_per_s_pa, C_TRUE) < tol_c, "C = {}", m.c_m3_per_s_pa);
    assert!((m.b - B_TRUE).abs() < tol_b, "b = {}", m.b);
    assert_eq!(m.m, 0.5);
    // The domain is the data's box: p_low 0…120 kPa, p_high up to about 200 kPa.
    let d = fit.domain;
    assert!(
        (d.p_low_pa.0 - P_A).abs() < 2e3 && (d.p_low_pa.1 - P_A - 120e3).abs() < 2e3,
        "{d:?}"
    );
    assert!(d.p_high_pa.1 - P_A > 195e3 && d.p_high_pa.1 - P_A <= 200.5e3, "{d:?}");
}

#[test]
fn iso6358_twin_recovers_c_and_b_from_clean_two_tank_tests() {
    iso_recovery(0.0, 1e-3, 2e-3);
}

#[test]
fn iso6358_twin_recovers_c_and_b_through_sensor_noise() {
    iso_recovery(SENSOR_SIGMA_PA, 5e-3, 0.01);
}

#[test]
fn iso6358_with_free_exponent_finds_m_near_one_half() {
    let samples = flow_samples_from_rig(SENSOR_SIGMA_PA);
    let opts = Iso6358Options {
        m: SubsonicExponent::Free,
        ..Iso6358Options::default()
    };
    let fit = fit_iso6358(&samples, opts).unwrap();
    eprintln!("iso free m: {:?}", fit.model);
    assert!((fit.model.m - 0.5).abs() < 0.03, "m = {}", fit.model.m);
    assert!((fit.model.b - B_TRUE).abs() < 0.03);
    assert!(rel(fit.model.c_m3_per_s_pa, C_TRUE) < 0.01);
}

#[test]
fn quartic_fit_of_iso_tests_vanishes_on_the_diagonal_and_tracks_the_law() {
    let samples = flow_samples_from_rig(SENSOR_SIGMA_PA);
    let fit = fit_quartic(&samples).unwrap();
    let q_max = C_TRUE * RHO_N * (P_A + 200e3);
    eprintln!(
        "quartic on iso: R² {:.6}, rms/Qmax {:.4}",
        fit.quality.r_squared,
        fit.quality.rms / q_max
    );
    // A polynomial cannot follow the square-root rise of ISO 6358 off the diagonal, so the
    // match is approximate (the seed's quartic is a data-driven approximation, not a law).
    assert!(fit.quality.r_squared > 0.975);
    assert!(fit.quality.rms < 0.04 * q_max);
    for p in [P_A, P_A + 50e3, P_A + 133e3] {
        // Zero up to the round-off of the expanded 15-coefficient form.
        assert!(fit.eval(p, p) < 1e-12 * q_max);
    }
    // Away from the diagonal the quartic is within 5 % of the peak flow of the true law.
    for &(hi, lo) in &[(150e3, 0.0), (200e3, 60e3), (180e3, 120e3), (100e3, 50e3)] {
        let (hi, lo) = (P_A + hi, P_A + lo);
        let err = (fit.eval(hi, lo) - iso_flow(C_TRUE, B_TRUE, hi, lo)).abs();
        eprintln!("  ({hi}, {lo}): err/Qmax {:.4}", err / q_max);
        assert!(err < 0.05 * q_max, "({hi}, {lo}): {err}");
    }
}

/// A passage whose true Ψ is itself a constrained quartic, `(x − y)·g` with a positive cubic g.
fn quartic_truth(hi: f64, lo: f64) -> f64 {
    let (x, y) = ((hi - P_A) / 1e5, (lo - P_A) / 1e5);
    (x - y) * 1e-3 * (1.0 + 0.3 * x - 0.2 * y + 0.05 * x * y - 0.04 * x * x + 0.02 * y * y * y)
}

#[test]
fn quartic_twin_recovers_a_quartic_flow_function() {
    for sigma in [0.0, SENSOR_SIGMA_PA] {
        let csv = flow_log_csv(V_HIGH, quartic_truth, 200e3, &p_lows(), &mut Noise::new(5, sigma));
        let tests = read_flow_log(csv.as_bytes(), LogLimits::default()).unwrap();
        let samples = flow_samples(&tests, V_HIGH, FlowSampleOptions::default()).unwrap();
        let fit = fit_quartic(&samples).unwrap();
        let tol = if sigma == 0.0 { 5e-4 } else { 3e-3 };
        let mut worst: f64 = 0.0;
        for &(hi, lo) in &[(150e3, 0.0), (200e3, 60e3), (180e3, 120e3), (100e3, 50e3), (40e3, 10e3)] {
            let (hi, lo) = (P_A + hi, P_A + lo);
            let truth = quartic_truth(hi, lo);
            worst = worst.max(((fit.eval(hi, lo) - truth) / truth).abs());
        }
        eprintln!(
            "quartic twin σ={sigma}: worst rel err {worst:.2e}, R² {:.8}",
            fit.quality.r_squared
        );
        assert!(worst < tol, "worst relative error {worst}");
    }
}

// Valve rig (Supplementary Note 12): 1 L tank at 60 kPa venting through an ISO valve.
const V_VALVE_TANK: f64 = 1e-3;
const C_VALVE: f64 = 0.15e-8;
const TAU_ON: f64 = 0.2;
const TAU_OFF: f64 = 0.15;

fn valve_recovery(sigma: f64, tol_s: f64) {
    valve_recovery_with(60e3, None, sigma, tol_s);
}

/// `p0` the tank's start (gauge Pa); `supply` the gauge pressure feeding it, or `None` to vent.
fn valve_recovery_with(p0: f64, supply: Option<f64>, sigma: f64, tol_s: f64) {
    let psi = |hi: f64, lo: f64| iso_flow(C_VALVE, B_TRUE, hi, lo);
    let pulses = [0.05, 0.10, 0.15, 0.20, 0.25];
    let csv = pulse_log_csv(
        V_VALVE_TANK,
        psi,
        p0,
        supply,
        TAU_ON,
        TAU_OFF,
        &pulses,
        &mut Noise::new(13, sigma),
    );
    let tests = read_valve_pulse_log(csv.as_bytes(), None, LogLimits::default()).unwrap();
    assert_eq!(tests.iter().map(|t| t.pulse_s).collect::<Vec<_>>(), pulses);
    let samples = open_degree_samples(&tests, V_VALVE_TANK, psi, OpenDegreeOptions::default()).unwrap();
    let fit = fit_valve_timing(&samples, TimingFitOptions::default()).unwrap();
    let t = fit.timing;
    eprintln!(
        "valve p0={p0} supply={supply:?} σ={sigma}: τ_ON {:.5} s, τ_OFF {:.5} s, rms {:.4}",
        t.tau_on_s, t.tau_off_s, fit.quality.rms
    );
    assert!((t.tau_on_s - TAU_ON).abs() < tol_s, "tau_on {}", t.tau_on_s);
    assert!((t.tau_off_s - TAU_OFF).abs() < tol_s, "tau_off {}", t.tau_off_s);
}

#[test]
fn valve_twin_recovers_tau_on_and_tau_off_from_clean_pulses() {
    valve_recovery(0.0, 1e-3);
}

#[test]
fn valve_twin_recovers_tau_on_and_tau_off_through_sensor_noise() {
    valve_recovery(SENSOR_SIGMA_PA, 3e-3);
}

#[test]
fn valve_twin_recovers_the_timing_from_filling_pulses_too() {
    // Tank at 0 kPa filled from a 60 kPa supply logged in `p_other_kpa`: flow runs into the tank.
    valve_recovery_with(0.0, Some(60e3), SENSOR_SIGMA_PA, 3e-3);
}
