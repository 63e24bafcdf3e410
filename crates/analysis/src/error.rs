//! Errors of the analysis crate: every one names the column, the row and the value at fault.

use std::fmt;

use thiserror::Error;

use crate::num::Num;

/// Where in the input a bad value sits.
///
/// A [`crate::Record`] built in memory counts samples from 0; a record read from CSV reports the
/// line of the file (header = line 1), so a user can jump to it in an editor.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub enum RowRef {
    /// 0-based sample index of an in-memory series.
    Sample(usize),
    /// 1-based line number of a CSV file.
    Line(usize),
}

impl fmt::Display for RowRef {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            RowRef::Sample(i) => write!(f, "sample {i}"),
            RowRef::Line(l) => write!(f, "line {l}"),
        }
    }
}

/// Everything that can go wrong when analysing a trace or a log.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum AnalysisError {
    /// A sample is NaN or infinite.
    #[error("column '{column}', {row}: value {} is not a finite number; every sample must be finite", Num(*value))]
    NotFinite { column: String, row: RowRef, value: f64 },
    /// Two samples carry the same time.
    #[error(
        "column 't_s', {row}: duplicate time {} s (same as the previous sample); time must be strictly increasing",
        Num(*t_s)
    )]
    DuplicateTime { row: RowRef, t_s: f64 },
    /// Time runs backwards.
    #[error(
        "column 't_s', {row}: time {} s is before the previous sample's {} s; time must be sorted ascending",
        Num(*t_s),
        Num(*previous_s)
    )]
    UnsortedTime { row: RowRef, t_s: f64, previous_s: f64 },
    /// The time step before `row` is larger than the gap rule allows.
    #[error(
        "column 't_s', {row}: gap of {} s after the previous sample (t = {} s); the largest step allowed is {} s",
        Num(*step_s),
        Num(*previous_s),
        Num(*max_step_s)
    )]
    TimeGap {
        row: RowRef,
        previous_s: f64,
        step_s: f64,
        max_step_s: f64,
    },
    /// A column has a different number of samples than `t_s`.
    #[error("column '{column}' has {len} samples but 't_s' has {expected}; all columns must have one sample per time")]
    LengthMismatch {
        column: String,
        len: usize,
        expected: usize,
    },
    /// A column the analysis needs is absent.
    #[error("missing column '{column}': {why}")]
    MissingColumn { column: String, why: String },
    /// A column appears twice (in a file, or under two spellings of one quantity, e.g.
    /// `p_c1_kpa` and `p_c1_bar`): which one to use would be a guess.
    #[error(
        "column '{column}' is given twice, as columns {first} and {second} (counting from 1); each quantity may have one column only"
    )]
    DuplicateColumn {
        column: String,
        first: usize,
        second: usize,
    },
    /// Too few samples to form even one interval.
    #[error("the record has {found} sample(s); at least {needed} are needed to form one time step")]
    TooFewSamples { found: usize, needed: usize },
    /// A run too short to record the two samples the indicators need at the least.
    #[error(
        "the duration {} s is shorter than the indicators need: at least {} s (two samples at the {} Hz recording rate), and for steady-state numbers several cycles in the trailing window (20 s by default)",
        Num(*duration_s),
        Num(*min_duration_s),
        Num(*record_hz)
    )]
    DurationTooShort {
        duration_s: f64,
        min_duration_s: f64,
        record_hz: f64,
    },
    /// A value that cannot be negative (a power, a frequency) is.
    #[error("column '{column}', {row}: {} {unit} is negative; allowed: {allowed}", Num(*value))]
    Negative {
        column: String,
        row: RowRef,
        value: f64,
        unit: &'static str,
        allowed: &'static str,
    },
    /// The input is larger than the reader's bound (a device such as /dev/zero, or a runaway file).
    #[error("the input is larger than the limit of {limit_bytes} bytes")]
    TooLarge { limit_bytes: u64 },
    /// The input is not a regular file (a device, a FIFO, a directory).
    #[error("'{path}' is not a regular file; a log must be a file (devices, FIFOs and directories are refused)")]
    NotAFile { path: String },
    /// The last line has no line end: the file was most likely cut while it was written, and its
    /// last cell may be a fragment of a number (`8.` of `8.2004`).
    #[error(
        "line {line}, the last, has no line end: the file looks cut off while it was written (its last cell may be a fragment of a number); a complete log ends with a line end, add one if this file is complete"
    )]
    TruncatedLastLine { line: usize },
    /// A column name ends in a unit the reader does not know.
    #[error("column '{column}': unknown or missing unit '{unit}'; allowed units: {allowed}")]
    UnknownUnit {
        column: String,
        unit: String,
        allowed: &'static str,
    },
    /// A CSV cell that cannot be read as the column's type.
    #[error("column '{column}', {row}: cannot read '{text}' as {expected}")]
    Parse {
        column: String,
        row: RowRef,
        text: String,
        expected: &'static str,
    },
    /// The CSV layer itself failed (I/O, ragged rows, bad UTF-8).
    #[error("CSV: {0}")]
    Csv(String),
    /// A pressure that must be positive (it enters ln(p/p_a)) is not.
    #[error(
        "column '{column}', {row}: absolute pressure {} Pa is not positive; absolute pressures must be > 0 Pa",
        Num(*value)
    )]
    PressureNotPositive { column: String, row: RowRef, value: f64 },
    /// A log cell whose pressure, as written, is at or below absolute zero.
    #[error(
        "column '{column}', {row}: '{text}' is {} Pa absolute; allowed: a pressure above absolute zero (a gauge column is read against an atmosphere of {} Pa)",
        Num(*absolute_pa),
        Num(*atmosphere_pa)
    )]
    PressureCellNotPositive {
        column: String,
        row: RowRef,
        text: String,
        absolute_pa: f64,
        atmosphere_pa: f64,
    },
    /// Fewer cycle starts than the analysis needs.
    #[error("found {found} cycle starts from {source_desc}; at least {needed} are needed (that is {} complete cycles)", needed.saturating_sub(1))]
    TooFewCycles {
        found: usize,
        needed: usize,
        source_desc: String,
    },
    /// An explicit cycle start lies outside the recorded time.
    #[error(
        "cycle start {index} at {} s lies outside the record [{}, {}] s or is not after the previous start",
        Num(*t_s),
        Num(*t_first_s),
        Num(*t_last_s)
    )]
    BadCycleStart {
        index: usize,
        t_s: f64,
        t_first_s: f64,
        t_last_s: f64,
    },
    /// A configuration number out of its range.
    #[error("parameter '{name}' = {} is invalid; allowed: {allowed}", Num(*value))]
    InvalidParameter {
        name: &'static str,
        value: f64,
        allowed: &'static str,
    },
    /// The pump power curve returned an unusable number.
    #[error(
        "pump power curve returned {} W at p_tank = {} Pa (absolute, {row}); it must return a finite power >= 0 W",
        Num(*watts),
        Num(*p_tank_abs_pa)
    )]
    BadPumpPower {
        row: RowRef,
        p_tank_abs_pa: f64,
        watts: f64,
    },
    /// The averaging window is not inside the recorded time of a series.
    #[error(
        "window [{}, {}] s is not inside the time of '{series}' [{}, {}] s",
        Num(*start_s),
        Num(*end_s),
        Num(*t_first_s),
        Num(*t_last_s)
    )]
    WindowOutsideSeries {
        series: String,
        start_s: f64,
        end_s: f64,
        t_first_s: f64,
        t_last_s: f64,
    },
    /// Repeat statistics need n >= 2 for a sample standard deviation.
    #[error(
        "group '{group}'{} has {n} run(s); sample statistics need at least 2",
        lines_text(lines)
    )]
    TooFewRuns {
        group: String,
        n: usize,
        /// The file lines of the group's rows (empty for runs given in memory).
        lines: Vec<usize>,
    },
    /// The mean frequency is zero, so e = P/f is undefined.
    #[error("mean frequency of group '{group}' is {} Hz; energy per cycle needs f > 0", Num(*frequency_hz))]
    ZeroFrequency { group: String, frequency_hz: f64 },
}

/// ` (lines 2, 7)` for a message, or nothing when no line is known.
fn lines_text(lines: &[usize]) -> String {
    match lines {
        [] => String::new(),
        [l] => format!(" (line {l})"),
        _ => {
            let shown: Vec<String> = lines.iter().take(10).map(|l| l.to_string()).collect();
            let more = if lines.len() > 10 { ", …" } else { "" };
            format!(" (lines {}{more})", shown.join(", "))
        }
    }
}

impl AnalysisError {
    /// Re-express a sample index as the CSV line it came from (header on line 1, so sample i is
    /// on line i + 2 when no comment lines precede it).
    pub(crate) fn sample_to_line(self, line_of_sample: &[usize]) -> Self {
        let map = |r: RowRef| match r {
            RowRef::Sample(i) => line_of_sample.get(i).map_or(RowRef::Sample(i), |&l| RowRef::Line(l)),
            line => line,
        };
        match self {
            AnalysisError::NotFinite { column, row, value } => AnalysisError::NotFinite {
                column,
                row: map(row),
                value,
            },
            AnalysisError::DuplicateTime { row, t_s } => AnalysisError::DuplicateTime { row: map(row), t_s },
            AnalysisError::UnsortedTime { row, t_s, previous_s } => AnalysisError::UnsortedTime {
                row: map(row),
                t_s,
                previous_s,
            },
            AnalysisError::TimeGap {
                row,
                previous_s,
                step_s,
                max_step_s,
            } => AnalysisError::TimeGap {
                row: map(row),
                previous_s,
                step_s,
                max_step_s,
            },
            AnalysisError::PressureNotPositive { column, row, value } => AnalysisError::PressureNotPositive {
                column,
                row: map(row),
                value,
            },
            AnalysisError::Negative {
                column,
                row,
                value,
                unit,
                allowed,
            } => AnalysisError::Negative {
                column,
                row: map(row),
                value,
                unit,
                allowed,
            },
            other => other,
        }
    }
}

impl From<csv::Error> for AnalysisError {
    fn from(e: csv::Error) -> Self {
        AnalysisError::Csv(e.to_string())
    }
}

/// Result alias of this crate.
pub type Result<T> = std::result::Result<T, AnalysisError>;
