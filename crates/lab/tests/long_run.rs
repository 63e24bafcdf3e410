//! A run without a full trace records only the trailing span its indicators need (issue 8,
//! bounded work): memory is bounded by the window, not by the duration, and a slow actuator's
//! widened window still has the cycles it needs.

use airloop_config::System;
use airloop_control::Mechanism;
use airloop_lab::{Experiment, run};

const DB: &str = include_str!("../../config/systems/double_bellows.toml");
const QUADRUPED: &str = include_str!("../../config/systems/quadruped.toml");

fn system(text: &str, name: &str) -> System {
    airloop_config::parse(text, name).unwrap()
}

#[test]
fn a_long_run_without_a_trace_records_a_bounded_window() {
    let s = system(DB, "double_bellows.toml");
    let mut exp = Experiment::from_system(&s, Mechanism::Iear);
    exp.options.duration_s = 3000.0;
    // 50 s at the indicators' 1 kHz: above the 40 s a 20 s window needs (1.5 × 20 s + 10 s),
    // far below the 1,500 s the second half of this run was (which this limit refused).
    exp.options.limits.max_record_samples = 50_000;
    let r = run(&s, &exp).expect("a 3000 s run without a trace fits in a 50 s record");
    let trace = r.outcome.trace.as_ref().unwrap();
    // 40 s at 1 kHz, both ends, plus the samples of controller events inside it.
    assert!(
        trace.len() <= 40_001 + 2 * r.outcome.cycles as usize,
        "{} samples",
        trace.len()
    );
    let span = trace.t_s[trace.len() - 1] - trace.t_s[0];
    assert!((span - 40.0).abs() < 1e-6, "recorded span {span} s");
    // The indicators over the last 20 s are the steady ones of a 60 s run: the same cycle
    // (the Double Bellows is steady within 20 s), to 0.5 % (a few cycles' beat of the pump's
    // hysteresis against the actuation cycle).
    assert!(r.row.steady, "{:?}", r.row.note);
    let short = run(&s, &Experiment::from_system(&s, Mechanism::Iear)).unwrap();
    let rel = (r.row.frequency_hz / short.row.frequency_hz - 1.0).abs();
    assert!(rel < 5e-3, "f {} vs {} Hz", r.row.frequency_hz, short.row.frequency_hz);
}

#[test]
fn a_slow_actuators_widened_window_is_recorded_whole() {
    // The quadruped's DIDO cycles take ~11 s: its window widens to four of them (~46 s),
    // more than the 40 s recorded for a 20 s window, so the run records what it needs.
    let s = system(QUADRUPED, "quadruped.toml");
    let exp = Experiment::from_system(&s, Mechanism::Dido);
    let r = run(&s, &exp).unwrap();
    assert!(r.row.window_s > 40.0, "window {} s", r.row.window_s);
    assert!(r.row.steady, "{:?}", r.row.note);
    let trace = r.outcome.trace.as_ref().unwrap();
    let span = trace.t_s[trace.len() - 1] - trace.t_s[0];
    // The run sizes the record from the exact cycle ends, the window is taken from the
    // samples they fall on: up to 1.02 × 1.5 × one 1 ms sample interval longer.
    assert!(
        span >= 1.5 * r.row.window_s + 10.0 - 2e-3,
        "recorded {span} s for a {} s window",
        r.row.window_s
    );
    // The same indicators as with the whole run recorded.
    let full = run(
        &s,
        &Experiment {
            full_trace: true,
            ..exp.clone()
        },
    )
    .unwrap();
    assert_eq!(r.row.window_s, full.row.window_s);
    assert_eq!(r.row.frequency_hz, full.row.frequency_hz);
    assert_eq!(r.row.energy_mwh_per_cycle, full.row.energy_mwh_per_cycle);
}
