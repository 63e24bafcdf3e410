//! A measured log to its indicators with the user's few choices (window, valve power, pump
//! power), decided here once so that `airloop analyze` and the Python package give the same
//! numbers for the same log.

use serde::Serialize;
use thiserror::Error;

use crate::indicators::{Assessment, IndicatorConfig, PumpPower, ValvePower, analyze};
use crate::record::{CycleSource, Record};
use crate::steady::{SteadyConfig, default_window_s};
use crate::{AnalysisError, Num};

/// Valve power assumed for a log that has no `valves_power_w` column and gets no valve power, W.
pub const DEFAULT_VALVE_POWER_W: f64 = 2.0;

/// What the user says about a measured log; `None` takes the default of each.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct MeasuredOptions {
    /// Electric power of one energized valve, W: P_valves = N·this, ignoring a
    /// `valves_power_w` column. `None`: the column, else [`DEFAULT_VALVE_POWER_W`] per valve.
    pub valve_power_w: Option<f64>,
    /// Pump power while the `pump` column is 1, W, for a log without `pump_power_w`. `None`:
    /// the measured column, which the log must then have.
    pub pump_power_w: Option<f64>,
    /// Trailing window, s. `None`: the default window (20 s, half the log if shorter), widened
    /// to the last cycles for slow actuators by [`default_window_s`], the rule a simulated run
    /// uses, so that a trace analysed gives the run's indicators.
    pub window_s: Option<f64>,
}

/// Why a measured log gives no indicators. Each front end names its own option for the first
/// three (a flag on the command line, a keyword in Python).
#[derive(Debug, Clone, PartialEq, Error)]
pub enum MeasuredError {
    /// The window is zero, negative or not finite.
    #[error("window {} s must be positive and finite", Num(*.0))]
    Window(f64),
    /// A pump power was given but the log does not say when the pump runs.
    #[error("a pump power needs a `pump` column (0/1) saying when the pump runs")]
    PumpPowerNeedsPumpColumn,
    /// The log has no measured pump power and none was given.
    #[error("the log has no pump_power_w column: give a pump power (W, drawn while the `pump` column is 1)")]
    NoPumpPower,
    /// The log itself (cycles, steady state, columns).
    #[error(transparent)]
    Log(#[from] AnalysisError),
}

/// The indicators of a measured log with the choices of [`MeasuredOptions`].
pub fn analyze_measured(record: &Record, options: &MeasuredOptions) -> Result<Assessment, MeasuredError> {
    let window_s = match options.window_s {
        Some(w) if w > 0.0 && w.is_finite() => w,
        Some(w) => return Err(MeasuredError::Window(w)),
        None => {
            let starts = record.cycle_starts(&CycleSource::Auto)?;
            let t = record.t_s();
            default_window_s(SteadyConfig::default().window_s, t[t.len() - 1] - t[0], &starts)
        }
    };
    let config = IndicatorConfig {
        steady: SteadyConfig {
            window_s,
            ..SteadyConfig::default()
        },
        valve_power: if options.valve_power_w.is_some() {
            ValvePower::PerValve
        } else {
            ValvePower::Auto
        },
        ..IndicatorConfig::new(options.valve_power_w.unwrap_or(DEFAULT_VALVE_POWER_W))
    };
    let constant_pump = options.pump_power_w.unwrap_or(0.0);
    let curve = move |_p: f64| constant_pump;
    let pump = match options.pump_power_w {
        None if record.pump_power_w().is_some() => PumpPower::Measured,
        None => return Err(MeasuredError::NoPumpPower),
        Some(_) if record.pump_on().is_none() => return Err(MeasuredError::PumpPowerNeedsPumpColumn),
        Some(_) => PumpPower::StateTimesCurve(&curve),
    };
    Ok(analyze(record, &config, pump)?)
}

/// The result row of a measured log: the fields of a simulated run's row that a log can give,
/// as `airloop analyze --json` and the Python package report them.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MeasuredRow {
    pub steady: bool,
    pub frequency_hz: f64,
    /// Mean tank pressure over the window, kPa gauge.
    pub tank_pressure_kpa: f64,
    pub valves_on_avg: f64,
    pub valve_power_w: f64,
    pub pump_power_w: f64,
    pub power_w: f64,
    pub energy_mwh_per_cycle: f64,
    /// Whole cycles in the window.
    pub cycles: usize,
    pub window_start_s: f64,
    pub window_end_s: f64,
    /// Why the window is not steady, if it is not.
    pub note: Option<String>,
}

impl From<&Assessment> for MeasuredRow {
    fn from(a: &Assessment) -> Self {
        let i = a.indicators();
        let reasons: Vec<String> = a.reasons().iter().map(|r| r.to_string()).collect();
        MeasuredRow {
            steady: a.is_steady(),
            frequency_hz: i.frequency_hz,
            tank_pressure_kpa: i.tank_pressure_gauge_kpa,
            valves_on_avg: i.energized_valves_mean,
            valve_power_w: i.valve_power_w,
            pump_power_w: i.pump_power_w,
            power_w: i.system_power_w,
            energy_mwh_per_cycle: i.energy_mwh_per_cycle,
            cycles: i.window.cycles,
            window_start_s: i.window.start_s,
            window_end_s: i.window.end_s,
            note: (!reasons.is_empty()).then(|| format!("not steady: {}", reasons.join("; "))),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{LogCsvOptions, read_log_csv};

    /// 30 s at 1 Hz, inlet on 40 % of each cycle; `extra` columns appended to every row.
    fn log(header_extra: &str, row_extra: &str) -> Record {
        let mut csv = format!("t_s,p_tank_kpa,valve_in1{header_extra}\n");
        for i in 0..=3000 {
            let on = (i % 100) < 40;
            csv += &format!("{},120,{}{row_extra}\n", i as f64 * 0.01, on as u8);
        }
        read_log_csv(csv.as_bytes(), &LogCsvOptions::default()).unwrap().record
    }

    #[test]
    fn a_constant_pump_power_counts_only_while_the_pump_runs() {
        let r = log(",pump", ",1");
        let o = MeasuredOptions {
            valve_power_w: Some(1.5),
            pump_power_w: Some(10.0),
            window_s: None,
        };
        let row = MeasuredRow::from(&analyze_measured(&r, &o).unwrap());
        // P = N·P_valve + P_pump = 0.4·1.5 + 10 W, exactly (a square wave on sample edges).
        assert!((row.power_w - 10.6).abs() < 1e-9, "{}", row.power_w);
        assert!((row.frequency_hz - 1.0).abs() < 1e-9);
    }

    #[test]
    fn the_pump_power_choice_is_refused_when_the_log_cannot_carry_it() {
        let r = log("", "");
        assert_eq!(
            analyze_measured(&r, &MeasuredOptions::default()),
            Err(MeasuredError::NoPumpPower)
        );
        let o = MeasuredOptions {
            pump_power_w: Some(10.0),
            ..MeasuredOptions::default()
        };
        assert_eq!(analyze_measured(&r, &o), Err(MeasuredError::PumpPowerNeedsPumpColumn));
        for w in [0.0, -1.0, f64::INFINITY, f64::NAN] {
            let o = MeasuredOptions {
                window_s: Some(w),
                pump_power_w: Some(1.0),
                ..MeasuredOptions::default()
            };
            assert!(matches!(analyze_measured(&r, &o), Err(MeasuredError::Window(_))), "{w}");
        }
    }
}
