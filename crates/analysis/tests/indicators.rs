//! Table 1 indicators and the steady-state test on synthetic traces with known answers.

use airloop_analysis::{
    Assessment, CycleSource, IndicatorConfig, P_ATM_PA, PumpPower, Record, SteadyConfig, TransientReason, analyze,
};
use approx::assert_relative_eq;

const DT_MS: u64 = 1;

/// A 2-chamber square-wave pattern sampled every 1 ms for `duration_ms`, period `period_ms`:
/// in1 on for the first 30 %, out1 on from 50 % to 100 %, in2 on from 50 % to 75 %.
/// All edges fall on samples, so the held-command averages are exact.
fn square_wave(period_ms: u64, duration_ms: u64, p_tank_abs_pa: f64, pump_w: f64) -> Record {
    let n = (duration_ms / DT_MS + 1) as usize;
    let mut t = Vec::with_capacity(n);
    let (mut in1, mut out1, mut in2) = (Vec::new(), Vec::new(), Vec::new());
    let mut p_c1 = Vec::new();
    for i in 0..n as u64 {
        let ms = i * DT_MS;
        let phase = ms % period_ms;
        t.push(ms as f64 * 1e-3);
        in1.push(phase < period_ms * 3 / 10);
        out1.push(phase >= period_ms / 2);
        in2.push(phase >= period_ms / 2 && phase < period_ms * 3 / 4);
        // chamber 1 rises linearly while in1 is on, then decays: crosses 150 kPa abs once per cycle
        let x = phase as f64 / period_ms as f64;
        p_c1.push(P_ATM_PA + if x < 0.3 { 2.5e5 * x } else { 7.5e4 * (1.0 - x) / 0.7 });
    }
    Record::builder(t, vec![p_tank_abs_pa; n])
        .chamber("c1", p_c1)
        .valve("in1", in1)
        .valve("out1", out1)
        .valve("in2", in2)
        .pump_power_w(vec![pump_w; n])
        .pump_on(vec![true; n])
        .build()
        .unwrap()
}

#[test]
fn square_wave_gives_exact_frequency_and_energized_valve_count() {
    let rec = square_wave(800, 40_000, 2.2e5, 12.0);
    let result = analyze(&rec, &IndicatorConfig::new(1.5), PumpPower::Measured).unwrap();
    assert!(result.is_steady(), "{:?}", result.reasons());
    let ind = result.indicators();
    assert_relative_eq!(ind.frequency_hz, 1.25, max_relative = 1e-9);
    // N = 0.30 + 0.50 + 0.25
    assert_relative_eq!(ind.energized_valves_mean, 1.05, max_relative = 1e-9);
    assert_relative_eq!(ind.valve_power_w, 1.05 * 1.5, max_relative = 1e-9);
    // window is whole cycles, at least 20 s: 25 cycles of 0.8 s
    assert_eq!(ind.window.cycles, 25);
    assert_relative_eq!(ind.window.duration_s(), 20.0, max_relative = 1e-9);
}

#[test]
fn constant_pump_power_gives_exact_system_power_and_energy_per_cycle() {
    let rec = square_wave(800, 40_000, 2.2e5, 12.0);
    let ind = analyze(&rec, &IndicatorConfig::new(1.5), PumpPower::Measured)
        .unwrap()
        .steady()
        .cloned()
        .unwrap();
    let p = 1.05 * 1.5 + 12.0;
    assert_relative_eq!(ind.pump_power_w, 12.0, max_relative = 1e-12);
    assert_relative_eq!(ind.system_power_w, p, max_relative = 1e-9);
    assert_relative_eq!(ind.energy_j_per_cycle, p / 1.25, max_relative = 1e-9);
    assert_relative_eq!(ind.energy_mwh_per_cycle, p / 1.25 / 3.6, max_relative = 1e-9);
    assert_relative_eq!(
        ind.tank_pressure_gauge_kpa,
        (2.2e5 - P_ATM_PA) / 1e3,
        max_relative = 1e-12
    );
}

#[test]
fn pump_state_times_curve_averages_power_only_while_running() {
    let n = 30_001;
    let t: Vec<f64> = (0..n).map(|i| i as f64 * 1e-3).collect();
    // cycles from explicit starts every 1 s; pump runs the first 250 ms of each second
    let on: Vec<bool> = (0..n).map(|i| i % 1000 < 250).collect();
    let rec = Record::builder(t, vec![2.0e5; n])
        .pump_on(on)
        .cycle_starts_s((0..=30).map(f64::from).collect())
        .build()
        .unwrap();
    let curve = |p_abs: f64| 4.0 + 5e-5 * (p_abs - P_ATM_PA); // ≈ 8.93 W at 2 bar abs
    let ind = analyze(&rec, &IndicatorConfig::new(1.0), PumpPower::StateTimesCurve(&curve))
        .unwrap()
        .indicators()
        .clone();
    assert_relative_eq!(ind.pump_power_w, 0.25 * curve(2.0e5), max_relative = 1e-9);
    assert_relative_eq!(ind.energized_valves_mean, 0.0);
    assert_relative_eq!(ind.frequency_hz, 1.0, max_relative = 1e-9);
}

#[test]
fn pressure_crossing_cycle_source_finds_the_same_frequency_as_the_valve_edges() {
    let rec = square_wave(800, 40_000, 2.2e5, 12.0);
    let mut config = IndicatorConfig::new(1.5);
    config.cycles = CycleSource::PressureCrossing {
        chamber: "c1".into(),
        level_abs_pa: P_ATM_PA + 5e4,
        hysteresis_pa: 5e3,
    };
    let by_pressure = analyze(&rec, &config, PumpPower::Measured).unwrap();
    config.cycles = CycleSource::ValveRisingEdge("in2".into());
    let by_in2 = analyze(&rec, &config, PumpPower::Measured).unwrap();
    assert!(by_pressure.is_steady() && by_in2.is_steady());
    assert_relative_eq!(by_pressure.indicators().frequency_hz, 1.25, max_relative = 1e-6);
    assert_relative_eq!(by_in2.indicators().frequency_hz, 1.25, max_relative = 1e-9);
    // a window of whole cycles gives the same N wherever the cycle boundary sits
    assert_relative_eq!(
        by_pressure.indicators().energized_valves_mean,
        1.05,
        max_relative = 1e-3
    );
}

/// Explicit cycle starts with periods growing geometrically by `growth` per cycle.
fn drifting(growth: f64, p_tank: impl Fn(f64) -> f64) -> Record {
    let mut starts = vec![0.0];
    let mut period = 0.5;
    while *starts.last().unwrap() < 40.0 {
        starts.push(starts.last().unwrap() + period);
        period *= growth;
    }
    let t_end = *starts.last().unwrap();
    let n = (t_end / 1e-2).ceil() as usize + 1;
    let t: Vec<f64> = (0..n).map(|i| (i as f64 * 1e-2).min(t_end)).collect();
    let mut t = t;
    t.dedup();
    let p: Vec<f64> = t.iter().map(|&x| p_tank(x)).collect();
    let n = t.len();
    Record::builder(t, p)
        .pump_power_w(vec![10.0; n])
        .cycle_starts_s(starts)
        .build()
        .unwrap()
}

#[test]
fn period_still_drifting_is_reported_transient_with_its_numbers() {
    // +1 % per cycle: over ≥ 20 s of cycles the period varies by far more than 3 %
    let rec = drifting(1.01, |_| 2.2e5);
    let result = analyze(&rec, &IndicatorConfig::new(1.0), PumpPower::Measured).unwrap();
    assert!(!result.is_steady());
    assert!(result.steady().is_none());
    assert!(
        result
            .reasons()
            .iter()
            .any(|r| matches!(r, TransientReason::PeriodVaries { .. })),
        "{:?}",
        result.reasons()
    );
    // still labelled numbers: the pump power is exact whatever the verdict
    assert_relative_eq!(result.indicators().pump_power_w, 10.0, max_relative = 1e-12);
    assert!(result.indicators().period_variation_rel > 0.03);
}

#[test]
fn constant_period_with_a_creeping_tank_pressure_is_not_steady() {
    // tank creeps 100 Pa/s: per-cycle means over a 20 s window differ by ~2 kPa > 1 kPa
    let rec = drifting(1.0, |t| 2.0e5 + 100.0 * t);
    let result = analyze(&rec, &IndicatorConfig::new(1.0), PumpPower::Measured).unwrap();
    assert_eq!(result.reasons().len(), 1, "{:?}", result.reasons());
    assert!(matches!(
        result.reasons()[0],
        TransientReason::TankPressureVaries { .. }
    ));
    // and with a looser tolerance it passes
    let mut config = IndicatorConfig::new(1.0);
    config.steady = SteadyConfig {
        tank_pressure_tolerance_pa: 3000.0,
        ..SteadyConfig::default()
    };
    assert!(analyze(&rec, &config, PumpPower::Measured).unwrap().is_steady());
}

#[test]
fn record_shorter_than_the_window_is_not_steady() {
    let rec = square_wave(800, 10_000, 2.2e5, 12.0);
    let result = analyze(&rec, &IndicatorConfig::new(1.5), PumpPower::Measured).unwrap();
    assert!(matches!(result.reasons(), [TransientReason::RecordTooShort { .. }]));
    assert_relative_eq!(result.indicators().frequency_hz, 1.25, max_relative = 1e-9);
}

#[test]
fn assessment_serializes_with_its_state_and_unit_named_fields() {
    let rec = drifting(1.01, |_| 2.2e5);
    let result = analyze(&rec, &IndicatorConfig::new(1.0), PumpPower::Measured).unwrap();
    let json = serde_json::to_value(&result).unwrap();
    assert_eq!(json["state"], "transient");
    assert!(json["indicators"]["energy_mwh_per_cycle"].is_f64());
    assert!(json["indicators"]["tank_pressure_gauge_kpa"].is_f64());
    assert!(matches!(result, Assessment::Transient { .. }));
}
