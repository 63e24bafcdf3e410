//! Errors of the analysis crate: every one names the column, the row and the value at fault.

use std::fmt;

use thiserror::Error;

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
    #[error("column '{column}', {row}: value {value} is not a finite number; every sample must be finite")]
    NotFinite { column: String, row: RowRef, value: f64 },
    /// Two samples carry the same time.
    #[error(
        "column 't_s', {row}: duplicate time {t_s} s (same as the previous sample); time must be strictly increasing"
    )]
    DuplicateTime { row: RowRef, t_s: f64 },
    /// Time runs backwards.
    #[error(
        "column 't_s', {row}: time {t_s} s is before the previous sample's {previous_s} s; time must be sorted ascending"
    )]
    UnsortedTime { row: RowRef, t_s: f64, previous_s: f64 },
    /// The time step before `row` is larger than the gap rule allows.
    #[error(
        "column 't_s', {row}: gap of {step_s} s after the previous sample (t = {previous_s} s); the largest step allowed is {max_step_s} s"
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
    /// A column name appears twice.
    #[error("column '{column}' is given twice; column names must be unique")]
    DuplicateColumn { column: String },
    /// Too few samples to form even one interval.
    #[error("the record has {found} samples; at least {needed} are needed")]
    TooFewSamples { found: usize, needed: usize },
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
        "column '{column}', {row}: absolute pressure {value} Pa is not positive; absolute pressures must be > 0 Pa"
    )]
    PressureNotPositive { column: String, row: RowRef, value: f64 },
    /// Fewer cycle starts than the analysis needs.
    #[error("found {found} cycle starts from {source_desc}; at least {needed} are needed (that is {} complete cycles)", needed.saturating_sub(1))]
    TooFewCycles {
        found: usize,
        needed: usize,
        source_desc: String,
    },
    /// An explicit cycle start lies outside the recorded time.
    #[error(
        "cycle start {index} at {t_s} s lies outside the record [{t_first_s}, {t_last_s}] s or is not after the previous start"
    )]
    BadCycleStart {
        index: usize,
        t_s: f64,
        t_first_s: f64,
        t_last_s: f64,
    },
    /// A configuration number out of its range.
    #[error("parameter '{name}' = {value} is invalid; allowed: {allowed}")]
    InvalidParameter {
        name: &'static str,
        value: f64,
        allowed: &'static str,
    },
    /// The pump power curve returned an unusable number.
    #[error(
        "pump power curve returned {watts} W at p_tank = {p_tank_abs_pa} Pa (absolute, {row}); it must return a finite power >= 0 W"
    )]
    BadPumpPower {
        row: RowRef,
        p_tank_abs_pa: f64,
        watts: f64,
    },
    /// The averaging window is not inside the recorded time of a series.
    #[error("window [{start_s}, {end_s}] s is not inside the time of '{series}' [{t_first_s}, {t_last_s}] s")]
    WindowOutsideSeries {
        series: String,
        start_s: f64,
        end_s: f64,
        t_first_s: f64,
        t_last_s: f64,
    },
    /// Repeat statistics need n >= 2 for a sample standard deviation.
    #[error("group '{group}' has {n} runs; sample statistics need at least 2")]
    TooFewRuns { group: String, n: usize },
    /// The mean frequency is zero, so e = P/f is undefined.
    #[error("mean frequency of group '{group}' is {frequency_hz} Hz; energy per cycle needs f > 0")]
    ZeroFrequency { group: String, frequency_hz: f64 },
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
