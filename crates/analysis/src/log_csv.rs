//! Reader for measured logs in CSV (format documented at the crate root).

use std::io;
use std::path::Path;

use serde::Serialize;

use crate::air::P_ATM_PA;
use crate::error::{AnalysisError, Result, RowRef};
use crate::record::{GapRule, Record};

const PRESSURE_UNITS: &str = "kpa, pa, bar (gauge) or kpa_abs, pa_abs, bar_abs (absolute)";
const TIME_UNITS: &str = "s, ms";
const POWER_UNITS: &str = "w";

/// Options of the log reader.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct LogCsvOptions {
    /// Atmospheric pressure added to gauge columns, Pa.
    pub atmosphere_pa: f64,
    /// Gap check on the time column.
    pub gap_rule: GapRule,
}

impl Default for LogCsvOptions {
    fn default() -> Self {
        LogCsvOptions {
            atmosphere_pa: P_ATM_PA,
            gap_rule: GapRule::default(),
        }
    }
}

/// A measured log read from CSV.
#[derive(Debug, Clone, PartialEq)]
pub struct MeasuredLog {
    /// The validated record (pressures absolute Pa, time s).
    pub record: Record,
    /// Header names the reader does not use (e.g. temperature, force), kept so a caller can warn.
    pub ignored_columns: Vec<String>,
}

#[derive(Debug, Clone, PartialEq)]
enum Target {
    Time,
    Tank,
    Chamber(String),
    Valve(String),
    Pump,
    PumpPower,
}

#[derive(Debug, Clone, PartialEq)]
struct Column {
    header: String,
    target: Target,
    /// SI value = scale · cell + offset.
    scale: f64,
    offset: f64,
}

fn unknown_unit(header: &str, unit: &str, allowed: &'static str) -> AnalysisError {
    AnalysisError::UnknownUnit {
        column: header.to_string(),
        unit: unit.to_string(),
        allowed,
    }
}

/// Classify one header; `None` for a column the reader ignores.
fn classify(header: &str, atmosphere_pa: f64) -> Result<Option<Column>> {
    let h = header.to_ascii_lowercase();
    let column = |target, scale, offset| {
        Ok(Some(Column {
            header: header.to_string(),
            target,
            scale,
            offset,
        }))
    };
    if h == "t" || h.starts_with("t_") {
        let unit = h.strip_prefix("t_").unwrap_or("");
        return match unit {
            "s" => column(Target::Time, 1.0, 0.0),
            "ms" => column(Target::Time, 1e-3, 0.0),
            _ => Err(unknown_unit(header, unit, TIME_UNITS)),
        };
    }
    if let Some(rest) = h.strip_prefix("p_") {
        let (rest, absolute) = match rest.strip_suffix("_abs") {
            Some(r) => (r, true),
            None => (rest, false),
        };
        let (name, unit) = rest.rsplit_once('_').unwrap_or((rest, ""));
        let scale = match unit {
            "pa" => 1.0,
            "kpa" => 1e3,
            "bar" => 1e5,
            _ => {
                let shown = if absolute {
                    format!("{unit}_abs")
                } else {
                    unit.to_string()
                };
                return Err(unknown_unit(header, &shown, PRESSURE_UNITS));
            }
        };
        if name.is_empty() {
            return Err(AnalysisError::MissingColumn {
                column: header.to_string(),
                why: "a pressure column needs a name: p_<tank|chamber>_<unit>".to_string(),
            });
        }
        let offset = if absolute { 0.0 } else { atmosphere_pa };
        let target = if name == "tank" {
            Target::Tank
        } else {
            Target::Chamber(name.to_string())
        };
        return column(target, scale, offset);
    }
    if let Some(name) = h.strip_prefix("valve_") {
        if name.is_empty() {
            return Err(AnalysisError::MissingColumn {
                column: header.to_string(),
                why: "a valve column needs a name: valve_<name>".to_string(),
            });
        }
        return column(Target::Valve(name.to_string()), 1.0, 0.0);
    }
    if h == "pump" {
        return column(Target::Pump, 1.0, 0.0);
    }
    if h == "pump_power" || h.starts_with("pump_power_") {
        let unit = h.strip_prefix("pump_power_").unwrap_or("");
        return match unit {
            "w" => column(Target::PumpPower, 1.0, 0.0),
            _ => Err(unknown_unit(header, unit, POWER_UNITS)),
        };
    }
    Ok(None)
}

/// Read a measured log from a CSV file.
pub fn read_log_csv_path(path: impl AsRef<Path>, options: &LogCsvOptions) -> Result<MeasuredLog> {
    let path = path.as_ref();
    let file =
        std::fs::File::open(path).map_err(|e| AnalysisError::Csv(format!("cannot open '{}': {e}", path.display())))?;
    read_log_csv(file, options)
}

/// Read a measured log from CSV text (see the crate documentation for the format).
///
/// Errors name the column and the file line (header = line 1): unknown units, empty or
/// unreadable cells, NaN, valve/pump cells other than 0/1, unsorted or duplicate time, gaps.
pub fn read_log_csv<R: io::Read>(reader: R, options: &LogCsvOptions) -> Result<MeasuredLog> {
    if !(options.atmosphere_pa.is_finite() && options.atmosphere_pa > 0.0) {
        return Err(AnalysisError::InvalidParameter {
            name: "atmosphere_pa",
            value: options.atmosphere_pa,
            allowed: "a finite pressure > 0 Pa",
        });
    }
    let mut csv = csv::ReaderBuilder::new()
        .trim(csv::Trim::All)
        .comment(Some(b'#'))
        .from_reader(reader);
    let headers = csv.headers()?.clone();
    let mut columns: Vec<Option<Column>> = Vec::with_capacity(headers.len());
    let mut ignored_columns = Vec::new();
    for header in headers.iter() {
        let c = classify(header, options.atmosphere_pa)?;
        if let Some(c) = &c {
            if columns.iter().flatten().any(|o| o.target == c.target) {
                return Err(AnalysisError::DuplicateColumn {
                    column: header.to_string(),
                });
            }
        } else {
            ignored_columns.push(header.to_string());
        }
        columns.push(c);
    }
    for (target, name, why) in [
        (Target::Time, "t_s", "the time column (t_s or t_ms) is required"),
        (
            Target::Tank,
            "p_tank_kpa",
            "the tank pressure column p_tank_<unit> is required",
        ),
    ] {
        if !columns.iter().flatten().any(|c| c.target == target) {
            return Err(AnalysisError::MissingColumn {
                column: name.to_string(),
                why: why.to_string(),
            });
        }
    }

    let mut values: Vec<Vec<f64>> = vec![Vec::new(); columns.len()];
    let mut line_of_sample = Vec::new();
    for row in csv.records() {
        let row = row?;
        let line = row.position().map_or(0, |p| p.line() as usize);
        line_of_sample.push(line);
        for (j, column) in columns.iter().enumerate() {
            let Some(column) = column else { continue };
            let text = row.get(j).unwrap_or("");
            values[j].push(parse_cell(column, text, line)?);
        }
    }

    let take = |target: &Target| -> Option<Vec<f64>> {
        columns
            .iter()
            .position(|c| c.as_ref().is_some_and(|c| &c.target == target))
            .map(|j| values[j].clone())
    };
    let t_s = take(&Target::Time).unwrap_or_default();
    let p_tank = take(&Target::Tank).unwrap_or_default();
    let mut builder = Record::builder(t_s, p_tank).gap_rule(options.gap_rule);
    for (j, column) in columns.iter().enumerate() {
        let Some(column) = column else { continue };
        builder = match &column.target {
            Target::Chamber(name) => builder.chamber(name.clone(), values[j].clone()),
            Target::Valve(name) => builder.valve(name.clone(), to_bool(&values[j])),
            Target::Pump => builder.pump_on(to_bool(&values[j])),
            Target::PumpPower => builder.pump_power_w(values[j].clone()),
            Target::Time | Target::Tank => builder,
        };
    }
    let record = builder.build().map_err(|e| e.sample_to_line(&line_of_sample))?;
    Ok(MeasuredLog {
        record,
        ignored_columns,
    })
}

fn to_bool(v: &[f64]) -> Vec<bool> {
    v.iter().map(|&x| x != 0.0).collect()
}

fn parse_cell(column: &Column, text: &str, line: usize) -> Result<f64> {
    let row = RowRef::Line(line);
    let is_switch = matches!(column.target, Target::Valve(_) | Target::Pump);
    let expected = if is_switch { "0 or 1" } else { "a number" };
    let value: f64 = text.parse().map_err(|_| AnalysisError::Parse {
        column: column.header.clone(),
        row,
        text: text.to_string(),
        expected,
    })?;
    if !value.is_finite() {
        return Err(AnalysisError::NotFinite {
            column: column.header.clone(),
            row,
            value,
        });
    }
    if is_switch && value != 0.0 && value != 1.0 {
        return Err(AnalysisError::Parse {
            column: column.header.clone(),
            row,
            text: text.to_string(),
            expected,
        });
    }
    Ok(column.scale * value + column.offset)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gauge_kpa_becomes_absolute_pa_and_abs_suffix_is_kept_absolute() {
        let c = classify("p_tank_kpa", P_ATM_PA).unwrap().unwrap();
        assert_eq!(c.target, Target::Tank);
        assert_eq!(c.scale * 120.0 + c.offset, 221_325.0);
        let c = classify("p_c1_kpa_abs", P_ATM_PA).unwrap().unwrap();
        assert_eq!(c.target, Target::Chamber("c1".into()));
        assert_eq!(c.scale * 120.0 + c.offset, 120_000.0);
    }

    #[test]
    fn unknown_pressure_unit_names_column_and_allowed_units() {
        let e = classify("p_c1_psi", P_ATM_PA).unwrap_err();
        assert_eq!(
            e,
            AnalysisError::UnknownUnit {
                column: "p_c1_psi".into(),
                unit: "psi".into(),
                allowed: PRESSURE_UNITS
            }
        );
        assert!(e.to_string().contains("kpa_abs"));
    }
}
