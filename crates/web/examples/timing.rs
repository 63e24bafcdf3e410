//! Time of the playground's `simulate` for the default Double Bellows compare (60 s, DIDO
//! and IEAR), natively, beside what its parts cost; `node crates/web/examples/timing.mjs`
//! measures the wasm build.
use std::time::Instant;

use airloop_control::Mechanism;
use airloop_lab::Experiment;

/// Time this thread has run, s: on Linux its CPU time (`/proc/thread-self/schedstat`), so
/// that the time waiting for a core on a shared machine is left out; elsewhere wall time.
fn now_s() -> f64 {
    static START: std::sync::OnceLock<Instant> = std::sync::OnceLock::new();
    std::fs::read_to_string("/proc/thread-self/schedstat")
        .ok()
        .and_then(|s| s.split_whitespace().next()?.parse::<f64>().ok())
        .map(|ns| ns * 1e-9)
        .unwrap_or_else(|| START.get_or_init(Instant::now).elapsed().as_secs_f64())
}

/// Mean of `n` timings of `f` (`N`, default 20), ms. (The mean, not the median: the CPU
/// time advances in scheduler ticks of a few ms, and only its mean is right.)
fn mean_ms(n: usize, mut f: impl FnMut()) -> f64 {
    let t = now_s();
    for _ in 0..n {
        f();
    }
    (now_s() - t) * 1e3 / n as f64
}

fn main() {
    let text = airloop_config::embedded()[0].1;
    let system = airloop_config::parse(text, "x").unwrap();
    let n: usize = std::env::var("N").ok().and_then(|n| n.parse().ok()).unwrap_or(20);
    for m in [Mechanism::Dido, Mechanism::Iear] {
        let base = Experiment::from_system(&system, m);
        let engine = mean_ms(n, || {
            let mut c = system.controller(base.program(), &base.thresholds(&system)).unwrap();
            airloop_engine::simulate(&system.network, &mut c, &base.options).unwrap();
        });
        let mut line = format!("{m:?}: engine without a record {engine:.1} ms");
        for (hz, from, cols) in [
            (1000.0, 0.0, airloop_engine::TraceColumns::All),
            (1000.0, 0.0, airloop_engine::TraceColumns::Indicators),
            (1000.0, 20.0, airloop_engine::TraceColumns::All),
            (200.0, 0.0, airloop_engine::TraceColumns::All),
        ] {
            let o = airloop_engine::Options {
                record_hz: Some(hz),
                record_from_s: from,
                trace_columns: cols,
                ..base.options.clone()
            };
            let ms = mean_ms(n, || {
                let mut c = system.controller(base.program(), &base.thresholds(&system)).unwrap();
                airloop_engine::simulate(&system.network, &mut c, &o).unwrap();
            });
            line += &format!(", engine {hz} Hz from {from} s {cols:?} {ms:.1} ms");
        }
        for (what, full, core) in [
            ("lab::run core_only", false, true),
            ("lab::run", false, false),
            ("lab::run full_trace", true, false),
        ] {
            let e = Experiment {
                full_trace: full,
                core_only: core,
                ..base.clone()
            };
            let ms = mean_ms(n, || {
                airloop_lab::run(&system, &e).unwrap();
            });
            line += &format!(", {what} {ms:.1} ms");
        }
        let ms = mean_ms(n, || {
            airloop_lab::run_late_record(&system, &base).unwrap();
        });
        line += &format!(", lab::run_late_record {ms:.1} ms");
        println!("{line}");
    }
    for row in ["full", "core"] {
        for hz in [200.0, 50.0, 1000.0] {
            let req = serde_json::json!({"toml": text, "trace_hz": hz, "row": row}).to_string();
            let mut len = 0;
            let ms = mean_ms(n, || len = airloop_web::api::simulate(&req).len());
            println!("api::simulate (DIDO + IEAR), {row} rows, trace_hz {hz}: {ms:.1} ms, {len} bytes");
        }
    }
}
