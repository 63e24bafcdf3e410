//! Repeat statistics over n runs of one working condition (Supplementary Note 13, docs/model.md §10).

use std::io;
use std::path::Path;

use serde::Serialize;

use crate::air::{J_PER_MWH, P_ATM_PA};
use crate::error::{AnalysisError, Result, RowRef};
use crate::indicators::Indicators;
use crate::log_csv::{DEFAULT_MAX_LOG_BYTES, LogInput, open_log_file};

/// The per-run numbers the statistics need.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct RunResult {
    /// Actuation frequency f, Hz.
    pub frequency_hz: f64,
    /// Mean tank pressure, Pa absolute.
    pub tank_pressure_abs_pa: f64,
    /// P_valves (all valves), W.
    pub valve_power_w: f64,
    /// P_pump, W.
    pub pump_power_w: f64,
}

impl From<&Indicators> for RunResult {
    fn from(i: &Indicators) -> Self {
        RunResult {
            frequency_hz: i.frequency_hz,
            tank_pressure_abs_pa: i.tank_pressure_abs_pa,
            valve_power_w: i.valve_power_w,
            pump_power_w: i.pump_power_w,
        }
    }
}

/// A mean and its standard deviation (same unit as the field name says).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct MeanStd {
    pub mean: f64,
    pub std: f64,
}

/// Means and errors of n repeated runs.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct RepeatStats {
    /// Number of runs.
    pub n: usize,
    /// f̄ and σ̂_f, Hz.
    pub frequency_hz: MeanStd,
    /// p̄_tank and σ̂, Pa absolute.
    pub tank_pressure_abs_pa: MeanStd,
    /// p̄_tank and σ̂, kPa gauge.
    pub tank_pressure_gauge_kpa: MeanStd,
    /// P̄_valves and σ̂, W.
    pub valve_power_w: MeanStd,
    /// P̄_pump and σ̂, W.
    pub pump_power_w: MeanStd,
    /// P̄ = P̄_valves + P̄_pump and σ̂_P = √(σ̂_Pvalves² + σ̂_Ppump²), W.
    pub system_power_w: MeanStd,
    /// ē = P̄/f̄ and σ̂_e, J per cycle.
    pub energy_j_per_cycle: MeanStd,
    /// ē = P̄/f̄ and σ̂_e, mWh per cycle.
    pub energy_mwh_per_cycle: MeanStd,
}

/// Sample mean and sample standard deviation (divisor n − 1). Needs n >= 2.
fn mean_std(x: impl Iterator<Item = f64> + Clone) -> MeanStd {
    let n = x.clone().count() as f64;
    let mean = x.clone().sum::<f64>() / n;
    let ss: f64 = x.map(|v| (v - mean) * (v - mean)).sum();
    MeanStd {
        mean,
        std: (ss / (n - 1.0)).sqrt(),
    }
}

/// Error of e = P/f propagated to first order from independent errors of P and f:
/// σ_e = √((σ_P/f̄)² + (P̄·σ_f/f̄²)²), since ∂e/∂P = 1/f and ∂e/∂f = −P/f².
///
/// **Departure from the seed**: Supplementary Note 13 prints
/// σ_e = √((σ_f/f̄)² + (P̄·σ_P/f̄²)²), which swaps σ_f and σ_P. That expression is not even
/// an energy: its first term σ_f/f̄ is dimensionless and its second P̄·σ_P/f̄² is W²·s². The
/// first-order Taylor expansion of e(P, f) = P/f about (P̄, f̄) gives the form above, and a
/// Monte-Carlo check in the tests agrees with it (docs/model.md §10).
pub fn energy_per_cycle_std(power_mean_w: f64, power_std_w: f64, frequency_mean_hz: f64, frequency_std_hz: f64) -> f64 {
    let f = frequency_mean_hz;
    ((power_std_w / f).powi(2) + (power_mean_w * frequency_std_hz / (f * f)).powi(2)).sqrt()
}

/// Statistics of n >= 2 runs (Supplementary Note 13 with the corrected σ_e, see
/// [`energy_per_cycle_std`]). σ_P adds the valve and pump variances as the seed does, which
/// assumes the two are uncorrelated. `group` names the condition in error messages.
pub fn repeat_stats(runs: &[RunResult], group: &str) -> Result<RepeatStats> {
    if runs.len() < 2 {
        return Err(AnalysisError::TooFewRuns {
            group: group.to_string(),
            n: runs.len(),
            lines: Vec::new(),
        });
    }
    for (i, r) in runs.iter().enumerate() {
        let fields = [
            ("frequency_hz", r.frequency_hz),
            ("tank_pressure_abs_pa", r.tank_pressure_abs_pa),
            ("valve_power_w", r.valve_power_w),
            ("pump_power_w", r.pump_power_w),
        ];
        for (column, value) in fields {
            if !value.is_finite() {
                return Err(AnalysisError::NotFinite {
                    column: column.to_string(),
                    row: RowRef::Sample(i),
                    value,
                });
            }
        }
    }
    let f = mean_std(runs.iter().map(|r| r.frequency_hz));
    let p_tank = mean_std(runs.iter().map(|r| r.tank_pressure_abs_pa));
    let pv = mean_std(runs.iter().map(|r| r.valve_power_w));
    let pp = mean_std(runs.iter().map(|r| r.pump_power_w));
    if f.mean <= 0.0 {
        return Err(AnalysisError::ZeroFrequency {
            group: group.to_string(),
            frequency_hz: f.mean,
        });
    }
    let p = MeanStd {
        mean: pv.mean + pp.mean,
        std: (pv.std * pv.std + pp.std * pp.std).sqrt(),
    };
    let e = MeanStd {
        mean: p.mean / f.mean,
        std: energy_per_cycle_std(p.mean, p.std, f.mean, f.std),
    };
    Ok(RepeatStats {
        n: runs.len(),
        frequency_hz: f,
        tank_pressure_abs_pa: p_tank,
        tank_pressure_gauge_kpa: MeanStd {
            mean: (p_tank.mean - P_ATM_PA) / 1e3,
            std: p_tank.std / 1e3,
        },
        valve_power_w: pv,
        pump_power_w: pp,
        system_power_w: p,
        energy_j_per_cycle: e,
        energy_mwh_per_cycle: MeanStd {
            mean: e.mean / J_PER_MWH,
            std: e.std / J_PER_MWH,
        },
    })
}

/// Grouping column names and their values.
type GroupKey = Vec<(String, String)>;

/// Statistics of one group of a results table.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct GroupStats {
    /// The grouping columns and their values, in column order (empty: one group of all rows).
    pub key: Vec<(String, String)>,
    pub stats: RepeatStats,
}

/// Which columns of a results table form the group key.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Default)]
pub enum GroupBy {
    /// Every column other than the four value columns (e.g. `mechanism`, `p_high_kpa`).
    #[default]
    AllOtherColumns,
    /// Only these columns (others, e.g. a `run` index, are ignored).
    Columns(Vec<String>),
}

const VALUE_COLUMNS: [&str; 4] = ["frequency_hz", "tank_pressure_kpa", "valve_power_w", "pump_power_w"];

/// Read a results table from a CSV file (a regular file of at most [`DEFAULT_MAX_LOG_BYTES`]);
/// see [`read_results_csv`].
pub fn read_results_csv_path(path: impl AsRef<Path>, group_by: &GroupBy) -> Result<Vec<GroupStats>> {
    let input = open_log_file(path.as_ref(), DEFAULT_MAX_LOG_BYTES)?;
    read_results_csv(input.into_inner(), group_by)
}

/// Which rule a value column of a results table obeys.
fn check_value(column: &str, value: f64, row: RowRef) -> Result<()> {
    let nonnegative = |unit, allowed| {
        if value < 0.0 {
            Err(AnalysisError::Negative {
                column: column.to_string(),
                row,
                value,
                unit,
                allowed,
            })
        } else {
            Ok(())
        }
    };
    match column {
        "frequency_hz" => nonnegative("Hz", "a frequency >= 0 Hz"),
        "tank_pressure_kpa" if value * 1e3 + P_ATM_PA <= 0.0 => Err(AnalysisError::PressureNotPositive {
            column: column.to_string(),
            row,
            value: value * 1e3 + P_ATM_PA,
        }),
        "valve_power_w" | "pump_power_w" => nonnegative("W", "an electric power >= 0 W"),
        _ => Ok(()),
    }
}

/// Read a table of per-run results and compute [`RepeatStats`] per group.
///
/// Columns: `frequency_hz`, `tank_pressure_kpa` (gauge kPa), `valve_power_w` (P_valves, all
/// valves), `pump_power_w`, one row per run, plus optional grouping columns. Groups keep the
/// order of their first row. Errors: a missing value column or group column, a column given
/// twice (with both positions), an unreadable, negative or non-finite value (with its line), a
/// group with fewer than 2 runs (with the lines of its rows), a last line without a line end.
pub fn read_results_csv<R: io::Read>(reader: R, group_by: &GroupBy) -> Result<Vec<GroupStats>> {
    let mut csv = csv::ReaderBuilder::new()
        .trim(csv::Trim::All)
        .comment(Some(b'#'))
        .from_reader(LogInput::new(reader, DEFAULT_MAX_LOG_BYTES));
    let bounded = |input: &LogInput<R>, e: csv::Error| {
        if input.exceeded() {
            input.too_large()
        } else {
            AnalysisError::from(e)
        }
    };
    let headers = match csv.headers() {
        Ok(h) => h.clone(),
        Err(e) => return Err(bounded(csv.get_ref(), e)),
    };
    let mut position_of: std::collections::HashMap<&str, usize> = std::collections::HashMap::new();
    for (j, h) in headers.iter().enumerate() {
        if let Some(first) = position_of.insert(h, j) {
            return Err(AnalysisError::DuplicateColumn {
                column: h.to_string(),
                first: first + 1,
                second: j + 1,
            });
        }
    }
    let find = |name: &str| position_of.get(name).copied();
    let mut value_idx = [0usize; 4];
    for (k, name) in VALUE_COLUMNS.iter().enumerate() {
        value_idx[k] = find(name).ok_or_else(|| AnalysisError::MissingColumn {
            column: name.to_string(),
            why: format!("a results table needs the columns {}", VALUE_COLUMNS.join(", ")),
        })?;
    }
    let group_idx: Vec<usize> = match group_by {
        GroupBy::AllOtherColumns => (0..headers.len()).filter(|j| !value_idx.contains(j)).collect(),
        GroupBy::Columns(names) => names
            .iter()
            .map(|n| {
                find(n).ok_or_else(|| AnalysisError::MissingColumn {
                    column: n.clone(),
                    why: "named as a grouping column".to_string(),
                })
            })
            .collect::<Result<_>>()?,
    };
    let mut groups: Vec<(GroupKey, Vec<RunResult>, Vec<usize>)> = Vec::new();
    let mut records = csv.records();
    // `while let`, not `for`: the loop needs the reader back to tell a bound from a CSV error.
    #[allow(clippy::while_let_on_iterator)]
    while let Some(row) = records.next() {
        let row = row.map_err(|e| bounded(records.reader().get_ref(), e))?;
        let line = row.position().map_or(0, |p| p.line() as usize);
        let mut v = [0.0; 4];
        for (k, &j) in value_idx.iter().enumerate() {
            let text = row.get(j).unwrap_or("");
            let parsed: f64 = text.parse().map_err(|_| AnalysisError::Parse {
                column: VALUE_COLUMNS[k].to_string(),
                row: RowRef::Line(line),
                text: text.to_string(),
                expected: "a number",
            })?;
            if !parsed.is_finite() {
                return Err(AnalysisError::NotFinite {
                    column: VALUE_COLUMNS[k].to_string(),
                    row: RowRef::Line(line),
                    value: parsed,
                });
            }
            check_value(VALUE_COLUMNS[k], parsed, RowRef::Line(line))?;
            v[k] = parsed;
        }
        let run = RunResult {
            frequency_hz: v[0],
            tank_pressure_abs_pa: v[1] * 1e3 + P_ATM_PA,
            valve_power_w: v[2],
            pump_power_w: v[3],
        };
        let key: Vec<(String, String)> = group_idx
            .iter()
            .map(|&j| (headers[j].to_string(), row.get(j).unwrap_or("").to_string()))
            .collect();
        match groups.iter_mut().find(|(k, _, _)| *k == key) {
            Some((_, runs, lines)) => {
                runs.push(run);
                lines.push(line);
            }
            None => groups.push((key, vec![run], vec![line])),
        }
    }
    drop(records);
    csv.get_ref().check_complete()?;
    if groups.is_empty() {
        return Err(AnalysisError::TooFewRuns {
            group: "all rows".to_string(),
            n: 0,
            lines: Vec::new(),
        });
    }
    groups
        .into_iter()
        .map(|(key, runs, lines)| {
            let name = if key.is_empty() {
                "all rows".to_string()
            } else {
                key.iter()
                    .map(|(k, v)| format!("{k}={v}"))
                    .collect::<Vec<_>>()
                    .join(", ")
            };
            let stats = repeat_stats(&runs, &name).map_err(|e| match e {
                AnalysisError::TooFewRuns { group, n, .. } => AnalysisError::TooFewRuns { group, n, lines },
                other => other,
            })?;
            Ok(GroupStats { stats, key })
        })
        .collect()
}
