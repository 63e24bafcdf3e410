//! Each fit on a 10-minute 1 kHz log (600k rows). Goal: under 1 s each in release.
//! Run: `cargo bench -p airloop-fit` (short measurement: 10 samples, 3 s per benchmark).

use std::hint::black_box;
use std::time::Duration;

use airloop_fit::{
    FlowSampleOptions, FlowTest, Iso6358Options, LogLimits, OpenDegreeOptions, PumpFitOptions, PumpLog,
    SubsonicExponent, TimingFitOptions, ValvePulse, fit_iso6358, fit_pump_log, fit_quartic, fit_valve_timing,
    flow_samples, open_degree_samples, read_pump_log,
};
use criterion::{Criterion, criterion_group, criterion_main};

#[path = "../tests/common/mod.rs"]
mod common;
use common::{Noise, P_A, RHO_N, RT, iso_flow, pulse_gamma, rk4};

const ROWS: usize = 600_000;
const SIGMA: f64 = 50.0;

fn pump_log() -> PumpLog {
    let mut noise = Noise::new(1, SIGMA);
    let q_free = 3e-3 / 60.0 * RHO_N;
    // A 10 L tank so the 10-minute fill still covers most of the curve.
    let f = |_t: f64, p: f64| RT / 10e-3 * q_free * (1.0 - (p - P_A) / 200e3);
    let p = rk4(f, P_A, 0.0, 1e-3, ROWS, 1, |_| false);
    PumpLog {
        t_s: (0..ROWS).map(|i| i as f64 * 1e-3).collect(),
        p_tank_pa: p.iter().map(|p| p + noise.sample()).collect(),
        power_w: None,
    }
}

fn flow_tests() -> Vec<FlowTest> {
    let mut noise = Noise::new(2, SIGMA);
    let per_test = ROWS / 13;
    (0..13)
        .map(|k| {
            let p_lo = P_A + k as f64 * 10e3;
            let f = |_t: f64, p: f64| -RT / 10e-3 * iso_flow(0.15e-8, 0.3, p, p_lo);
            let p = rk4(f, P_A + 200e3, 0.0, 1e-3, per_test, 1, |_| false);
            FlowTest {
                label: format!("low{k}"),
                t_s: (0..p.len()).map(|i| i as f64 * 1e-3).collect(),
                p_high_pa: p.iter().map(|p| p + noise.sample()).collect(),
                p_low_pa: p.iter().map(|_| p_lo + noise.sample()).collect(),
            }
        })
        .collect()
}

fn valve_pulses() -> Vec<ValvePulse> {
    let mut noise = Noise::new(3, SIGMA);
    let n = 1101;
    (0..ROWS / n)
        .map(|k| {
            let pulse = 0.05 * (1 + k % 5) as f64;
            let f = |t: f64, p: f64| -RT / 1e-3 * pulse_gamma(0.2, 0.15, pulse, t) * iso_flow(0.15e-8, 0.3, p, P_A);
            let p = rk4(f, P_A + 60e3, -0.1, 1e-3, n, 1, |_| false);
            ValvePulse {
                label: format!("p{k}"),
                pulse_s: pulse,
                t_s: (0..n).map(|i| -0.1 + i as f64 * 1e-3).collect(),
                p_tank_pa: p.iter().map(|p| p + noise.sample()).collect(),
                p_other_pa: vec![P_A; n],
            }
        })
        .collect()
}

fn benches(c: &mut Criterion) {
    let pump = pump_log();
    let mut csv = String::from("t_s,p_tank_kpa\n");
    for (t, p) in pump.t_s.iter().zip(&pump.p_tank_pa) {
        csv.push_str(&format!("{t:.3},{:.5}\n", (p - P_A) * 1e-3));
    }
    c.bench_function("read_pump_log_600k_rows", |b| {
        b.iter(|| read_pump_log(black_box(csv.as_bytes()), LogLimits::default()).unwrap())
    });
    c.bench_function("pump_fit_600k", |b| {
        b.iter(|| fit_pump_log(black_box(&pump), 10e-3, PumpFitOptions::default()).unwrap())
    });

    let tests = flow_tests();
    c.bench_function("flow_samples_600k", |b| {
        b.iter(|| flow_samples(black_box(&tests), 10e-3, FlowSampleOptions::default()).unwrap())
    });
    let samples = flow_samples(&tests, 10e-3, FlowSampleOptions::default()).unwrap();
    let iso = fit_iso6358(&samples, Iso6358Options::default()).unwrap().model;
    eprintln!(
        "flow fits use {} samples; ISO fit C = {:.4e}, b = {:.4}",
        samples.len(),
        iso.c_m3_per_s_pa,
        iso.b
    );
    c.bench_function("quartic_fit", |b| b.iter(|| fit_quartic(black_box(&samples)).unwrap()));
    c.bench_function("iso6358_fit_m_fixed", |b| {
        b.iter(|| fit_iso6358(black_box(&samples), Iso6358Options::default()).unwrap())
    });
    let free = Iso6358Options {
        m: SubsonicExponent::Free,
        ..Iso6358Options::default()
    };
    c.bench_function("iso6358_fit_m_free", |b| {
        b.iter(|| fit_iso6358(black_box(&samples), free).unwrap())
    });

    let pulses = valve_pulses();
    let psi = |hi: f64, lo: f64| iso_flow(0.15e-8, 0.3, hi, lo);
    c.bench_function("open_degree_samples_600k", |b| {
        b.iter(|| open_degree_samples(black_box(&pulses), 1e-3, psi, OpenDegreeOptions::default()).unwrap())
    });
    let gamma = open_degree_samples(&pulses, 1e-3, psi, OpenDegreeOptions::default()).unwrap();
    let timing = fit_valve_timing(&gamma, TimingFitOptions::default()).unwrap().timing;
    eprintln!("valve fit uses {} samples; {timing:?}", gamma.len());
    c.bench_function("valve_timing_fit", |b| {
        b.iter(|| fit_valve_timing(black_box(&gamma), TimingFitOptions::default()).unwrap())
    });
}

criterion_group! {
    name = fits;
    config = Criterion::default().sample_size(10).measurement_time(Duration::from_secs(3)).warm_up_time(Duration::from_secs(1));
    targets = benches
}
criterion_main!(fits);
