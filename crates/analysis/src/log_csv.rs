//! Reader for measured logs in CSV (format documented at the crate root).

use std::collections::HashMap;
use std::io::{self, Read};
use std::path::Path;

use serde::Serialize;

use crate::air::P_ATM_PA;
use crate::error::{AnalysisError, Result, RowRef};
use crate::record::{GapRule, Record};

const PRESSURE_UNITS: &str = "kpa, pa, bar (gauge) or kpa_abs, pa_abs, bar_abs (absolute)";
const TIME_UNITS: &str = "s, ms";
const POWER_UNITS: &str = "w";

/// Default bound on the size of a log, bytes (1 GiB): a bench log at 1 kHz with ten columns
/// is ~60 MB per hour, and the reader holds about as many bytes of numbers as it reads.
pub const DEFAULT_MAX_LOG_BYTES: u64 = 1 << 30;

/// Options of the log reader.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct LogCsvOptions {
    /// Atmospheric pressure added to gauge columns, Pa.
    pub atmosphere_pa: f64,
    /// Gap check on the time column.
    pub gap_rule: GapRule,
    /// Largest input read, bytes ([`AnalysisError::TooLarge`] beyond it).
    pub max_bytes: u64,
}

impl Default for LogCsvOptions {
    fn default() -> Self {
        LogCsvOptions {
            atmosphere_pa: P_ATM_PA,
            gap_rule: GapRule::default(),
            max_bytes: DEFAULT_MAX_LOG_BYTES,
        }
    }
}

/// A log's byte stream, bounded and checked for a cut-off end: every log reader wraps its input
/// in one, so that `/dev/zero` or a runaway file stops at a limit instead of exhausting memory,
/// and a file cut while it was written (its last cell a fragment such as `8.` of `8.2004`) is
/// refused instead of read as a smaller number.
///
/// ```
/// use std::io::Read;
/// use airloop_analysis::LogInput;
/// let mut input = LogInput::new("t_s,p\n0,1\n0.1,8.".as_bytes(), 1000);
/// let mut text = String::new();
/// input.read_to_string(&mut text).unwrap();
/// assert!(input.check_complete().is_err()); // no line end after `8.`
/// let mut big = LogInput::new(std::io::repeat(b'0'), 1000);
/// assert!(big.read_to_end(&mut Vec::new()).is_err() && big.exceeded());
/// ```
#[derive(Debug)]
pub struct LogInput<R> {
    inner: R,
    limit_bytes: u64,
    bytes: u64,
    line_ends: u64,
    last: Option<u8>,
    exceeded: bool,
}

impl<R: Read> LogInput<R> {
    /// Wrap `inner`; reading more than `limit_bytes` bytes is an error.
    pub fn new(inner: R, limit_bytes: u64) -> Self {
        LogInput {
            inner,
            limit_bytes,
            bytes: 0,
            line_ends: 0,
            last: None,
            exceeded: false,
        }
    }

    /// The wrapped reader (to hand a checked file to a reader that bounds it itself).
    pub fn into_inner(self) -> R {
        self.inner
    }

    /// True when the input went beyond the limit (the read that crossed it failed).
    pub fn exceeded(&self) -> bool {
        self.exceeded
    }

    /// The error for an input beyond the limit.
    pub fn too_large(&self) -> AnalysisError {
        AnalysisError::TooLarge {
            limit_bytes: self.limit_bytes,
        }
    }

    /// After the whole input is read: `Ok` when it is empty or ends with a line end, else
    /// [`AnalysisError::TruncatedLastLine`] with the number of the last line.
    pub fn check_complete(&self) -> Result<()> {
        match self.last {
            None | Some(b'\n') | Some(b'\r') => Ok(()),
            Some(_) => Err(AnalysisError::TruncatedLastLine {
                line: (self.line_ends + 1) as usize,
            }),
        }
    }
}

impl<R: Read> Read for LogInput<R> {
    fn read(&mut self, buf: &mut [u8]) -> io::Result<usize> {
        // Ask for one byte beyond the limit at most, to tell "exactly at" from "beyond".
        let room = (self.limit_bytes - self.bytes.min(self.limit_bytes)).saturating_add(1);
        let want = buf.len().min(usize::try_from(room).unwrap_or(usize::MAX));
        let n = self.inner.read(&mut buf[..want])?;
        self.bytes += n as u64;
        if self.bytes > self.limit_bytes {
            self.exceeded = true;
            return Err(io::Error::other(self.too_large().to_string()));
        }
        if n > 0 {
            self.last = Some(buf[n - 1]);
            self.line_ends += buf[..n].iter().filter(|&&b| b == b'\n').count() as u64;
        }
        Ok(n)
    }
}

/// Open a log file for reading: a regular file (devices, FIFOs and directories are refused
/// before a byte is read) of at most `limit_bytes` bytes.
pub fn open_log_file(path: &Path, limit_bytes: u64) -> Result<LogInput<std::fs::File>> {
    let shown = path.display().to_string();
    let meta = std::fs::metadata(path).map_err(|e| AnalysisError::Csv(format!("cannot open '{shown}': {e}")))?;
    if !meta.is_file() {
        return Err(AnalysisError::NotAFile { path: shown });
    }
    if meta.len() > limit_bytes {
        return Err(AnalysisError::TooLarge { limit_bytes });
    }
    let file = std::fs::File::open(path).map_err(|e| AnalysisError::Csv(format!("cannot open '{shown}': {e}")))?;
    Ok(LogInput::new(file, limit_bytes))
}

/// A measured log read from CSV.
#[derive(Debug, Clone, PartialEq)]
pub struct MeasuredLog {
    /// The validated record (pressures absolute Pa, time s).
    pub record: Record,
    /// Header names the reader does not use (e.g. temperature, force), kept so a caller can warn.
    pub ignored_columns: Vec<String>,
}

#[derive(Debug, Clone, PartialEq, Eq, Hash)]
enum Target {
    Time,
    Tank,
    Chamber(String),
    Valve(String),
    Pump,
    PumpPower,
    ValvePower,
    CycleStart,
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
    if h == "cycle_start" {
        return column(Target::CycleStart, 1.0, 0.0);
    }
    for (prefix, target) in [("pump_power", Target::PumpPower), ("valves_power", Target::ValvePower)] {
        if h == prefix || h.strip_prefix(prefix).is_some_and(|r| r.starts_with('_')) {
            let unit = h.strip_prefix(prefix).and_then(|r| r.strip_prefix('_')).unwrap_or("");
            return match unit {
                "w" => column(target, 1.0, 0.0),
                _ => Err(unknown_unit(header, unit, POWER_UNITS)),
            };
        }
    }
    Ok(None)
}

/// Read a measured log from a CSV file: a regular file of at most `options.max_bytes`.
pub fn read_log_csv_path(path: impl AsRef<Path>, options: &LogCsvOptions) -> Result<MeasuredLog> {
    let input = open_log_file(path.as_ref(), options.max_bytes)?;
    read_log_csv(input.into_inner(), options)
}

/// Read a measured log from CSV text (see the crate documentation for the format).
///
/// Errors name the column and the file line (header = line 1): unknown units, empty or
/// unreadable cells, NaN, negative powers, valve/pump cells other than 0/1, unsorted or
/// duplicate time, gaps, two columns for one quantity (with both positions), more than
/// `options.max_bytes` of input, a last line without a line end (a file cut while written).
/// Work is linear in the size of the input (80,000 columns are read in well under a second).
pub fn read_log_csv<R: io::Read>(reader: R, options: &LogCsvOptions) -> Result<MeasuredLog> {
    check_options(options)?;
    let mut csv = csv::ReaderBuilder::new()
        .trim(csv::Trim::All)
        .comment(Some(b'#'))
        .from_reader(LogInput::new(reader, options.max_bytes));
    let bounded = |csv: &csv::Reader<LogInput<R>>, e: csv::Error| {
        if csv.get_ref().exceeded() {
            csv.get_ref().too_large()
        } else {
            AnalysisError::from(e)
        }
    };
    let headers = match csv.headers() {
        Ok(h) => h.clone(),
        Err(e) => return Err(bounded(&csv, e)),
    };
    let layout = Layout::of(headers.iter(), options)?;
    let mut values: Vec<Vec<f64>> = vec![Vec::new(); layout.columns.len()];
    let mut line_of_sample = Vec::new();
    let mut records = csv.records();
    // `while let`, not `for`: the loop needs the reader back to tell a bound from a CSV error.
    #[allow(clippy::while_let_on_iterator)]
    while let Some(row) = records.next() {
        let row = row.map_err(|e| bounded(records.reader(), e))?;
        let line = row.position().map_or(0, |p| p.line() as usize);
        line_of_sample.push(line);
        for (j, column) in layout.columns.iter().enumerate() {
            let Some(column) = column else { continue };
            let text = row.get(j).unwrap_or("");
            values[j].push(parse_cell(column, text, line)?);
        }
    }
    drop(records);
    csv.get_ref().check_complete()?;
    layout
        .build(values, options)
        .map_err(|e| e.sample_to_line(&line_of_sample))
}

/// Build a measured log from named columns of numbers, as a columnar file (Parquet) holds them:
/// the same names, units and checks as [`read_log_csv`] (switches are 0/1, `true` = 1), with
/// errors naming the column and the sample (counted from 0).
pub fn log_from_columns(names: &[String], columns: Vec<Vec<f64>>, options: &LogCsvOptions) -> Result<MeasuredLog> {
    check_options(options)?;
    let layout = Layout::of(names.iter().map(String::as_str), options)?;
    let mut values: Vec<Vec<f64>> = vec![Vec::new(); layout.columns.len()];
    for ((j, column), raw) in layout.columns.iter().enumerate().zip(columns) {
        let Some(column) = column else { continue };
        values[j] = raw
            .iter()
            .enumerate()
            .map(|(i, &v)| check_cell(column, v, &v.to_string(), RowRef::Sample(i)))
            .collect::<Result<_>>()?;
    }
    layout.build(values, options)
}

fn check_options(options: &LogCsvOptions) -> Result<()> {
    if !(options.atmosphere_pa.is_finite() && options.atmosphere_pa > 0.0) {
        return Err(AnalysisError::InvalidParameter {
            name: "atmosphere_pa",
            value: options.atmosphere_pa,
            allowed: "a finite pressure > 0 Pa",
        });
    }
    Ok(())
}

/// What each column of a header is, checked: one column per quantity, time and tank present.
struct Layout {
    columns: Vec<Option<Column>>,
    /// Hashed, so that a header of n columns is checked in O(n), not O(n²) (H4).
    position_of: HashMap<Target, usize>,
    ignored_columns: Vec<String>,
}

impl Layout {
    fn of<'a>(headers: impl Iterator<Item = &'a str>, options: &LogCsvOptions) -> Result<Layout> {
        let mut columns: Vec<Option<Column>> = Vec::new();
        let mut ignored_columns = Vec::new();
        let mut position_of: HashMap<Target, usize> = HashMap::new();
        let mut names: Vec<&str> = Vec::new();
        for (j, header) in headers.enumerate() {
            names.push(header);
            let c = classify(header, options.atmosphere_pa)?;
            if let Some(c) = &c {
                if let Some(first) = position_of.insert(c.target.clone(), j) {
                    let column = if names[first] == header {
                        header.to_string()
                    } else {
                        format!("{header}' (the same quantity as '{}')", names[first])
                    };
                    return Err(AnalysisError::DuplicateColumn {
                        column,
                        first: first + 1,
                        second: j + 1,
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
            if !position_of.contains_key(&target) {
                return Err(AnalysisError::MissingColumn {
                    column: name.to_string(),
                    why: why.to_string(),
                });
            }
        }
        Ok(Layout {
            columns,
            position_of,
            ignored_columns,
        })
    }

    /// The record of the SI values of each column (errors count samples from 0).
    fn build(self, mut values: Vec<Vec<f64>>, options: &LogCsvOptions) -> Result<MeasuredLog> {
        let mut take = |target: &Target| -> Vec<f64> {
            self.position_of
                .get(target)
                .map(|&j| std::mem::take(&mut values[j]))
                .unwrap_or_default()
        };
        let t_s = take(&Target::Time);
        let p_tank = take(&Target::Tank);
        let t_of_marks = t_s.clone();
        let mut builder = Record::builder(t_s, p_tank).gap_rule(options.gap_rule);
        for (j, column) in self.columns.iter().enumerate() {
            let Some(column) = column else { continue };
            let v = std::mem::take(&mut values[j]);
            builder = match &column.target {
                Target::Chamber(name) => builder.chamber(name.clone(), v),
                Target::Valve(name) => builder.valve(name.clone(), to_bool(&v)),
                Target::Pump => builder.pump_on(to_bool(&v)),
                Target::PumpPower => builder.pump_power_w(v),
                Target::ValvePower => builder.valve_power_w(v),
                Target::CycleStart => {
                    let starts = t_of_marks
                        .iter()
                        .zip(&v)
                        .filter(|(_, m)| **m != 0.0)
                        .map(|(t, _)| *t)
                        .collect();
                    builder.cycle_starts_s(starts)
                }
                Target::Time | Target::Tank => builder,
            };
        }
        Ok(MeasuredLog {
            record: builder.build()?,
            ignored_columns: self.ignored_columns,
        })
    }
}

fn to_bool(v: &[f64]) -> Vec<bool> {
    v.iter().map(|&x| x != 0.0).collect()
}

fn parse_cell(column: &Column, text: &str, line: usize) -> Result<f64> {
    let row = RowRef::Line(line);
    let value: f64 = text.parse().map_err(|_| AnalysisError::Parse {
        column: column.header.clone(),
        row,
        text: text.to_string(),
        expected: column.expected(),
    })?;
    check_cell(column, value, text, row)
}

/// A cell's value in SI: finite, and 0 or 1 for a switch.
fn check_cell(column: &Column, value: f64, text: &str, row: RowRef) -> Result<f64> {
    if !value.is_finite() {
        return Err(AnalysisError::NotFinite {
            column: column.header.clone(),
            row,
            value,
        });
    }
    if column.is_switch() && value != 0.0 && value != 1.0 {
        return Err(AnalysisError::Parse {
            column: column.header.clone(),
            row,
            text: text.to_string(),
            expected: column.expected(),
        });
    }
    let si = column.scale * value + column.offset;
    // Checked here, where the text is known: the record's check sees only the absolute Pa.
    if matches!(column.target, Target::Tank | Target::Chamber(_)) && si <= 0.0 {
        return Err(AnalysisError::PressureCellNotPositive {
            column: column.header.clone(),
            row,
            text: text.to_string(),
            absolute_pa: si,
            atmosphere_pa: column.offset,
        });
    }
    Ok(si)
}

impl Column {
    fn is_switch(&self) -> bool {
        matches!(self.target, Target::Valve(_) | Target::Pump | Target::CycleStart)
    }

    fn expected(&self) -> &'static str {
        if self.is_switch() { "0 or 1" } else { "a number" }
    }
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

    #[test]
    fn a_pressure_below_absolute_zero_is_shown_as_written() {
        let c = classify("p_tank_kpa", P_ATM_PA).unwrap().unwrap();
        let e = check_cell(&c, -1000.0, "-1000", RowRef::Line(7)).unwrap_err();
        let m = e.to_string();
        // -1000 kPa gauge is -898675 Pa absolute: the cell as the log has it comes first.
        assert!(m.contains("'p_tank_kpa', line 7: '-1000'"), "{m}");
        assert!(m.contains("absolute zero"), "{m}");
        let abs = classify("p_c1_kpa_abs", P_ATM_PA).unwrap().unwrap();
        assert!(check_cell(&abs, 0.0, "0", RowRef::Line(3)).is_err());
        assert_eq!(check_cell(&c, -100.0, "-100", RowRef::Line(3)), Ok(1325.0));
    }
}
