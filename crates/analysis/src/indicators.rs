//! Performance indicators of main-text Table 1 over a steady window (docs/model.md §9).

use serde::Serialize;

use crate::air::{J_PER_MWH, P_ATM_PA};
use crate::error::{AnalysisError, Result, RowRef};
use crate::record::{CycleSource, Record};
use crate::series;
use crate::steady::{
    CycleSummary, CycleWindow, SteadyConfig, SteadyVerdict, TransientReason, assess_steady, cycle_summaries,
    window_starts,
};

/// Where the pump's electric power comes from.
#[derive(Clone, Copy)]
pub enum PumpPower<'a> {
    /// The record's measured `pump_power_w` column (trapezoidal time average).
    Measured,
    /// Pump state × a power curve of the absolute tank pressure, `curve(p_tank_abs_pa) -> W`
    /// (Fig. S2c: the pump draws more at higher outlet pressure). The state is held between
    /// samples; the curve is evaluated at the samples and taken linear between them.
    StateTimesCurve(&'a dyn Fn(f64) -> f64),
}

impl std::fmt::Debug for PumpPower<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            PumpPower::Measured => write!(f, "Measured"),
            PumpPower::StateTimesCurve(_) => write!(f, "StateTimesCurve(..)"),
        }
    }
}

/// Where the valves' electric power comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Default)]
pub enum ValvePower {
    /// The record's `valves_power_w` column when it has one (held between samples, as the
    /// commands it follows), else N · P_valve. A simulated trace carries the column, so the
    /// indicators of a trace read back equal the run's, whatever each valve draws.
    #[default]
    Auto,
    /// Always N · P_valve with [`IndicatorConfig::power_per_valve_w`], ignoring the column.
    PerValve,
}

/// Settings of the indicator computation.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct IndicatorConfig {
    /// Electric power of one energized valve P_valve, W (used when the record has no valve
    /// power column, or with [`ValvePower::PerValve`]).
    pub power_per_valve_w: f64,
    /// Where P_valves comes from.
    pub valve_power: ValvePower,
    /// Where cycle boundaries come from.
    pub cycles: CycleSource,
    /// Steady-state test and window length.
    pub steady: SteadyConfig,
    /// Atmospheric pressure for the gauge values reported, Pa.
    pub atmosphere_pa: f64,
}

impl IndicatorConfig {
    /// Defaults for everything except the valve power: automatic cycle source, 20 s window,
    /// 3 % / 1 kPa tolerances, p_a = 101325 Pa.
    pub fn new(power_per_valve_w: f64) -> Self {
        IndicatorConfig {
            power_per_valve_w,
            valve_power: ValvePower::Auto,
            cycles: CycleSource::Auto,
            steady: SteadyConfig::default(),
            atmosphere_pa: P_ATM_PA,
        }
    }
}

/// Table 1 indicators over one window of whole cycles.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Indicators {
    /// The window averaged over.
    pub window: CycleWindow,
    /// Actuation frequency f = cycles / window duration, Hz (cycles/s).
    pub frequency_hz: f64,
    /// Time-averaged tank pressure, Pa absolute.
    pub tank_pressure_abs_pa: f64,
    /// Time-averaged tank pressure, kPa gauge (the paper's reporting unit).
    pub tank_pressure_gauge_kpa: f64,
    /// N: time-weighted average number of energized valves (dimensionless).
    pub energized_valves_mean: f64,
    /// P_valve, W per energized valve: the configured one, or P_valves / N when the valve power
    /// was measured (the configured one when N = 0).
    pub power_per_valve_w: f64,
    /// P_valves = N · P_valve, or the time average of the measured valve power, W.
    pub valve_power_w: f64,
    /// P_pump: time-averaged pump electric power, W.
    pub pump_power_w: f64,
    /// P = P_valves + P_pump, W.
    pub system_power_w: f64,
    /// e = P / f, J per cycle.
    pub energy_j_per_cycle: f64,
    /// e = P / f, mWh per cycle (1 mWh = 3.6 J).
    pub energy_mwh_per_cycle: f64,
    /// Variation of the cycle period over the window, relative (see the steady criterion).
    pub period_variation_rel: f64,
    /// Variation of the per-cycle mean tank pressure over the window, Pa.
    pub tank_pressure_variation_pa: f64,
}

/// The indicators of a record together with the steady-state verdict.
///
/// Transient numbers are still given, but only under a label that says so.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "state", rename_all = "snake_case")]
pub enum Assessment {
    /// The trailing window passed the steady-state test.
    Steady { indicators: Indicators },
    /// The trailing window did not pass; the numbers describe a transient.
    Transient {
        reasons: Vec<TransientReason>,
        indicators: Indicators,
    },
}

impl Assessment {
    /// True when the window is steady.
    pub fn is_steady(&self) -> bool {
        matches!(self, Assessment::Steady { .. })
    }

    /// The steady indicators, or `None` for a transient.
    pub fn steady(&self) -> Option<&Indicators> {
        match self {
            Assessment::Steady { indicators } => Some(indicators),
            Assessment::Transient { .. } => None,
        }
    }

    /// The indicators whatever the verdict (check [`Assessment::is_steady`] before trusting them).
    pub fn indicators(&self) -> &Indicators {
        match self {
            Assessment::Steady { indicators } | Assessment::Transient { indicators, .. } => indicators,
        }
    }

    /// Why the window is not steady (empty when it is).
    pub fn reasons(&self) -> &[TransientReason] {
        match self {
            Assessment::Steady { .. } => &[],
            Assessment::Transient { reasons, .. } => reasons,
        }
    }
}

/// Find the cycles, test the trailing window for steady state and compute the Table 1
/// indicators over it (§9).
pub fn analyze(record: &Record, config: &IndicatorConfig, pump: PumpPower<'_>) -> Result<Assessment> {
    let starts = record.cycle_starts(&config.cycles)?;
    let cycles = checked_cycles(record, &starts, config)?;
    let verdict: SteadyVerdict = assess_steady(&cycles, &config.steady)?;
    let mut indicators = indicators_over(record, verdict.window, config, pump)?;
    indicators.period_variation_rel = verdict.period_variation_rel;
    indicators.tank_pressure_variation_pa = verdict.tank_pressure_variation_pa;
    Ok(if verdict.is_steady() {
        Assessment::Steady { indicators }
    } else {
        Assessment::Transient {
            reasons: verdict.reasons,
            indicators,
        }
    })
}

/// The summaries of the cycles the steady test reads ([`window_starts`]).
fn checked_cycles(record: &Record, starts: &[f64], config: &IndicatorConfig) -> Result<Vec<CycleSummary>> {
    if starts.len() < 2 {
        return Err(AnalysisError::TooFewCycles {
            found: starts.len(),
            needed: 2,
            source_desc: format!("{:?}", config.cycles),
        });
    }
    Ok(cycle_summaries(record, window_starts(starts, &config.steady)))
}

/// Table 1 indicators over a given window of whole cycles, without a steady-state test (the
/// variation fields are then 0). Use [`analyze`] unless the window is chosen by hand.
///
/// - f = cycles / duration;
/// - p_tank = (1/Δt)∫p_tank dt (trapezoidal);
/// - N = (1/Δt) Σ_valves ∫ cmd dt (commands held between samples); P_valves = N·P_valve, or
///   (1/Δt)∫P_valves dt (held) of a measured valve power column ([`ValvePower`]);
/// - P_pump = (1/Δt)∫P_pump dt; P = P_valves + P_pump; e = P/f.
pub fn indicators_over(
    record: &Record,
    window: CycleWindow,
    config: &IndicatorConfig,
    pump: PumpPower<'_>,
) -> Result<Indicators> {
    let p_valve = config.power_per_valve_w;
    if !(p_valve.is_finite() && p_valve >= 0.0) {
        return Err(AnalysisError::InvalidParameter {
            name: "power_per_valve_w",
            value: p_valve,
            allowed: "a finite power >= 0 W",
        });
    }
    let t = record.t_s();
    let (a, b) = (window.start_s, window.end_s);
    if !(window.cycles >= 1 && a < b && a >= t[0] && b <= t[t.len() - 1]) {
        return Err(AnalysisError::WindowOutsideSeries {
            series: "record".to_string(),
            start_s: a,
            end_s: b,
            t_first_s: t[0],
            t_last_s: t[t.len() - 1],
        });
    }
    let duration_s = b - a;
    let frequency_hz = window.cycles as f64 / duration_s;
    // The window's integrals in one pass ([`series::window_integrals`]): the same values as
    // one at a time, to the bit.
    let commands: Vec<&[bool]> = record.valves().iter().map(|(_, cmd)| cmd.as_slice()).collect();
    let measured_pump = match pump {
        PumpPower::Measured => record.pump_power_w(),
        _ => None,
    };
    let measured_valves = match config.valve_power {
        ValvePower::Auto => record.valve_power_w(),
        ValvePower::PerValve => None,
    };
    let sums = series::window_integrals(
        t,
        a,
        b,
        record.p_tank_abs_pa(),
        measured_pump,
        measured_valves,
        &commands,
    );
    let tank_pressure_abs_pa = sums.tank / (b - a);
    let pump_energy_j = sums.pump;
    let energized_s: f64 = sums.energized.iter().sum();
    let energized_valves_mean = energized_s / duration_s;
    let (valve_power_w, p_valve) = match sums.valve_power {
        Some(integral) => {
            let mean = integral / duration_s;
            let per_valve = if energized_valves_mean > 0.0 {
                mean / energized_valves_mean
            } else {
                p_valve
            };
            (mean, per_valve)
        }
        None => (energized_valves_mean * p_valve, p_valve),
    };
    let pump_power_w = match pump_energy_j {
        Some(e) => e / (b - a),
        None => mean_pump_power(record, pump, a, b)?,
    };
    let system_power_w = valve_power_w + pump_power_w;
    let energy_j_per_cycle = system_power_w / frequency_hz;
    Ok(Indicators {
        window,
        frequency_hz,
        tank_pressure_abs_pa,
        tank_pressure_gauge_kpa: (tank_pressure_abs_pa - config.atmosphere_pa) / 1e3,
        energized_valves_mean,
        power_per_valve_w: p_valve,
        valve_power_w,
        pump_power_w,
        system_power_w,
        energy_j_per_cycle,
        energy_mwh_per_cycle: energy_j_per_cycle / J_PER_MWH,
        period_variation_rel: 0.0,
        tank_pressure_variation_pa: 0.0,
    })
}

fn mean_pump_power(record: &Record, pump: PumpPower<'_>, a: f64, b: f64) -> Result<f64> {
    let t = record.t_s();
    let energy_j = match pump {
        PumpPower::Measured => {
            let w = record.pump_power_w().ok_or_else(|| AnalysisError::MissingColumn {
                column: "pump_power_w".to_string(),
                why: "PumpPower::Measured needs the measured pump power; or use \
                          PumpPower::StateTimesCurve with the pump state"
                    .to_string(),
            })?;
            series::integrate_linear(t, w, a, b)
        }
        PumpPower::StateTimesCurve(curve) => {
            let on = record.pump_on().ok_or_else(|| AnalysisError::MissingColumn {
                column: "pump".to_string(),
                why: "PumpPower::StateTimesCurve needs the pump state column".to_string(),
            })?;
            let p = record.p_tank_abs_pa();
            let mut w = Vec::with_capacity(p.len());
            for (i, &p_i) in p.iter().enumerate() {
                let watts = curve(p_i);
                if !(watts.is_finite() && watts >= 0.0) {
                    return Err(AnalysisError::BadPumpPower {
                        row: RowRef::Sample(i),
                        p_tank_abs_pa: p_i,
                        watts,
                    });
                }
                w.push(watts);
            }
            series::integrate_held_times_linear(t, on, &w, a, b)
        }
    };
    Ok(energy_j / (b - a))
}
