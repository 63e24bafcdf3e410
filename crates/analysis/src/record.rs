//! The input of the analysis: one time series of an air supply, simulated or measured.

use serde::Serialize;

use crate::error::{AnalysisError, Result, RowRef};
use crate::series;

/// How large a time step may be before it counts as a gap in the recording.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub enum GapRule {
    /// No gap check (e.g. an adaptive-step simulation trace).
    None,
    /// A step longer than this many seconds is a gap.
    MaxStep(f64),
    /// A step longer than this factor times the median step is a gap.
    RelativeToMedian(f64),
}

impl Default for GapRule {
    /// [`GapRule::DEFAULT_FACTOR`] times the median step.
    fn default() -> Self {
        GapRule::RelativeToMedian(GapRule::DEFAULT_FACTOR)
    }
}

impl GapRule {
    /// Factor of the default rule: a step above ten times the median step is a gap. A logger
    /// at a fixed rate never jitters that much, and a fixed-rate simulation recording with
    /// extra samples at events only has shorter steps. The one gap rule of measured logs:
    /// `fit`'s bench-log readers use it too.
    pub const DEFAULT_FACTOR: f64 = 10.0;

    /// Checks that `t` (s) strictly increases without a gap under this rule. Errors:
    /// [`AnalysisError::DuplicateTime`], [`AnalysisError::UnsortedTime`],
    /// [`AnalysisError::TimeGap`] (at [`RowRef::Sample`] index of the sample after the gap),
    /// [`AnalysisError::InvalidParameter`] for a rule with a non-positive bound.
    pub fn check(&self, t: &[f64]) -> Result<()> {
        check_time(t, *self)
    }
}

/// A validated time series of an air supply.
///
/// All pressures are absolute, in Pa. Commands and states are held from their sample to the
/// next (zero-order hold); pressures and powers are linear between samples.
#[derive(Debug, Clone, PartialEq)]
pub struct Record {
    t_s: Vec<f64>,
    p_tank_abs_pa: Vec<f64>,
    chambers: Vec<(String, Vec<f64>)>,
    valves: Vec<(String, Vec<bool>)>,
    pump_on: Option<Vec<bool>>,
    pump_power_w: Option<Vec<f64>>,
    valve_power_w: Option<Vec<f64>>,
    cycle_starts_s: Option<Vec<f64>>,
}

/// Collects the columns of a [`Record`]; [`RecordBuilder::build`] validates them all.
#[derive(Debug, Clone)]
pub struct RecordBuilder {
    t_s: Vec<f64>,
    p_tank_abs_pa: Vec<f64>,
    chambers: Vec<(String, Vec<f64>)>,
    valves: Vec<(String, Vec<bool>)>,
    pump_on: Option<Vec<bool>>,
    pump_power_w: Option<Vec<f64>>,
    valve_power_w: Option<Vec<f64>>,
    cycle_starts_s: Option<Vec<f64>>,
    gap_rule: GapRule,
}

impl RecordBuilder {
    /// Add a chamber pressure column (absolute Pa).
    pub fn chamber(mut self, name: impl Into<String>, p_abs_pa: Vec<f64>) -> Self {
        self.chambers.push((name.into(), p_abs_pa));
        self
    }

    /// Add a valve command column (true = energized).
    pub fn valve(mut self, name: impl Into<String>, energized: Vec<bool>) -> Self {
        self.valves.push((name.into(), energized));
        self
    }

    /// Set the pump state column (true = running).
    pub fn pump_on(mut self, on: Vec<bool>) -> Self {
        self.pump_on = Some(on);
        self
    }

    /// Set the measured pump electric power column (W).
    pub fn pump_power_w(mut self, power_w: Vec<f64>) -> Self {
        self.pump_power_w = Some(power_w);
        self
    }

    /// Set the electric power of all valves together (W), a function of the valve commands and
    /// so, like them, held from its sample to the next (a simulator's `valves_power_w`). When
    /// present, P_valves is its time average instead of N · P_valve ([`crate::ValvePower`]).
    pub fn valve_power_w(mut self, power_w: Vec<f64>) -> Self {
        self.valve_power_w = Some(power_w);
        self
    }

    /// Set explicit cycle start times (s), e.g. from a simulator's controller.
    pub fn cycle_starts_s(mut self, starts_s: Vec<f64>) -> Self {
        self.cycle_starts_s = Some(starts_s);
        self
    }

    /// Choose the gap rule (default [`GapRule::RelativeToMedian`]`(10.0)`).
    pub fn gap_rule(mut self, rule: GapRule) -> Self {
        self.gap_rule = rule;
        self
    }

    /// Validate every column and build the record.
    ///
    /// Errors: fewer than 2 samples, NaN/infinite values, duplicate or unsorted time, gaps,
    /// length mismatch, duplicate names, non-positive absolute pressure, negative power, cycle
    /// starts outside the record or not increasing. Each error names the column and the sample.
    pub fn build(self) -> Result<Record> {
        let n = self.t_s.len();
        if n < 2 {
            return Err(AnalysisError::TooFewSamples { found: n, needed: 2 });
        }
        check_finite("t_s", &self.t_s)?;
        check_time(&self.t_s, self.gap_rule)?;
        check_pressure("p_tank", &self.p_tank_abs_pa, n)?;
        check_unique(self.chambers.iter().map(|(name, _)| name.as_str()), "p_")?;
        for (name, p) in &self.chambers {
            check_pressure(&format!("p_{name}"), p, n)?;
        }
        check_unique(self.valves.iter().map(|(name, _)| name.as_str()), "valve_")?;
        for (name, v) in &self.valves {
            check_len(&format!("valve_{name}"), v.len(), n)?;
        }
        if let Some(on) = &self.pump_on {
            check_len("pump", on.len(), n)?;
        }
        for (column, w) in [
            ("pump_power_w", &self.pump_power_w),
            ("valves_power_w", &self.valve_power_w),
        ] {
            if let Some(w) = w {
                check_power(column, w, n)?;
            }
        }
        if let Some(starts) = &self.cycle_starts_s {
            check_cycle_starts(starts, self.t_s[0], self.t_s[n - 1])?;
        }
        Ok(Record {
            t_s: self.t_s,
            p_tank_abs_pa: self.p_tank_abs_pa,
            chambers: self.chambers,
            valves: self.valves,
            pump_on: self.pump_on,
            pump_power_w: self.pump_power_w,
            valve_power_w: self.valve_power_w,
            cycle_starts_s: self.cycle_starts_s,
        })
    }
}

/// Names must be unique; positions in the error count from 1 among the names of that kind.
/// A hash set, so that a record with 80,000 chambers is checked in linear time.
fn check_unique<'a>(names: impl Iterator<Item = &'a str>, prefix: &str) -> Result<()> {
    let mut seen: std::collections::HashMap<&str, usize> = std::collections::HashMap::new();
    for (k, name) in names.enumerate() {
        if let Some(first) = seen.insert(name, k) {
            return Err(AnalysisError::DuplicateColumn {
                column: format!("{prefix}{name}"),
                first: first + 1,
                second: k + 1,
            });
        }
    }
    Ok(())
}

/// An electric power: finite and not negative (a supply does not give energy back).
fn check_power(column: &str, w: &[f64], n: usize) -> Result<()> {
    check_len(column, w.len(), n)?;
    if let (least, true) = least_and_finite(w)
        && least >= 0.0
    {
        return Ok(());
    }
    check_finite(column, w)?;
    match w.iter().position(|&v| v < 0.0) {
        Some(i) => Err(AnalysisError::Negative {
            column: column.to_string(),
            row: RowRef::Sample(i),
            value: w[i],
            unit: "W",
            allowed: "an electric power >= 0 W",
        }),
        None => Ok(()),
    }
}

fn check_len(column: &str, len: usize, expected: usize) -> Result<()> {
    if len != expected {
        return Err(AnalysisError::LengthMismatch {
            column: column.to_string(),
            len,
            expected,
        });
    }
    Ok(())
}

/// Of `y`: the least value (NaNs left out) and whether every value is finite, in a pass that
/// the compiler vectorizes (eight lanes without early exit, so that the lanes' chains of
/// additions overlap; `v·0` is NaN for a non-finite `v`). The checks of a valid record's
/// columns are this pass; the error paths after it find the first offending sample.
fn least_and_finite(y: &[f64]) -> (f64, bool) {
    const LANES: usize = 8;
    let mut least = [f64::INFINITY; LANES];
    let mut zero = [0.0f64; LANES];
    let mut chunks = y.chunks_exact(LANES);
    for c in &mut chunks {
        for k in 0..LANES {
            least[k] = if c[k] < least[k] { c[k] } else { least[k] };
            zero[k] += c[k] * 0.0;
        }
    }
    let mut m = least.iter().fold(f64::INFINITY, |m, &x| m.min(x));
    let mut z = zero.iter().sum::<f64>();
    for &v in chunks.remainder() {
        m = if v < m { v } else { m };
        z += v * 0.0;
    }
    (m, z == 0.0)
}

fn check_finite(column: &str, y: &[f64]) -> Result<()> {
    if least_and_finite(y).1 {
        return Ok(());
    }
    match y.iter().position(|v| !v.is_finite()) {
        Some(i) => Err(AnalysisError::NotFinite {
            column: column.to_string(),
            row: RowRef::Sample(i),
            value: y[i],
        }),
        None => Ok(()),
    }
}

fn check_pressure(column: &str, p: &[f64], n: usize) -> Result<()> {
    check_len(column, p.len(), n)?;
    if let (least, true) = least_and_finite(p)
        && least > 0.0
    {
        return Ok(());
    }
    check_finite(column, p)?;
    match p.iter().position(|&v| v <= 0.0) {
        Some(i) => Err(AnalysisError::PressureNotPositive {
            column: column.to_string(),
            row: RowRef::Sample(i),
            value: p[i],
        }),
        None => Ok(()),
    }
}

/// The shortest and the longest step of `t` (NaN steps left out: no rule finds a gap at
/// one) and whether every time is finite, in one vectorized pass (as [`least_and_finite`]).
fn step_range(t: &[f64]) -> (f64, f64, bool) {
    if t.len() < 2 {
        return (f64::INFINITY, f64::NEG_INFINITY, least_and_finite(t).1);
    }
    let (from, to) = (&t[..t.len() - 1], &t[1..]);
    let mut least = [f64::INFINITY; 4];
    let mut most = [f64::NEG_INFINITY; 4];
    let mut zero = [0.0f64; 4];
    let (mut a, mut b) = (from.chunks_exact(4), to.chunks_exact(4));
    for (x, y) in (&mut a).zip(&mut b) {
        for k in 0..4 {
            let step = y[k] - x[k];
            least[k] = if step < least[k] { step } else { least[k] };
            most[k] = if step > most[k] { step } else { most[k] };
            zero[k] += x[k] * 0.0;
        }
    }
    let mut lo = least[0].min(least[1]).min(least[2].min(least[3]));
    let mut hi = most[0].max(most[1]).max(most[2].max(most[3]));
    let mut z = (zero[0] + zero[1]) + (zero[2] + zero[3]) + t[t.len() - 1] * 0.0;
    for (&x, &y) in a.remainder().iter().zip(b.remainder()) {
        let step = y - x;
        lo = if step < lo { step } else { lo };
        hi = if step > hi { step } else { hi };
        z += x * 0.0;
    }
    (lo, hi, z == 0.0)
}

/// Strictly increasing time without gaps.
pub(crate) fn check_time(t: &[f64], rule: GapRule) -> Result<()> {
    let (shortest_s, longest_s, finite) = step_range(t);
    // A finite time base whose shortest step is positive strictly increases.
    if !(finite && shortest_s > 0.0) {
        for (i, w) in t.windows(2).enumerate() {
            let (previous_s, t_s) = (w[0], w[1]);
            if t_s == previous_s {
                return Err(AnalysisError::DuplicateTime {
                    row: RowRef::Sample(i + 1),
                    t_s,
                });
            }
            if t_s < previous_s {
                return Err(AnalysisError::UnsortedTime {
                    row: RowRef::Sample(i + 1),
                    t_s,
                    previous_s,
                });
            }
        }
    }
    let max_step_s = match rule {
        GapRule::None => return Ok(()),
        GapRule::MaxStep(m) => {
            if !(m.is_finite() && m > 0.0) {
                return Err(AnalysisError::InvalidParameter {
                    name: "GapRule::MaxStep",
                    value: m,
                    allowed: "a finite step > 0 s",
                });
            }
            m
        }
        GapRule::RelativeToMedian(k) => {
            if !(k.is_finite() && k >= 1.0) {
                return Err(AnalysisError::InvalidParameter {
                    name: "GapRule::RelativeToMedian",
                    value: k,
                    allowed: "a finite factor >= 1",
                });
            }
            // Fewer than two samples have no step, and so no gap; and no step is a gap when
            // none exceeds k times the shortest, since the median is at least that (a
            // fixed-rate record): the median is selected only where a gap may be.
            if t.len() < 2 || longest_s <= k * shortest_s {
                return Ok(());
            }
            let mut steps: Vec<f64> = t.windows(2).map(|w| w[1] - w[0]).collect();
            // The element a sort would put at len/2 (the same bits: equal under `total_cmp`
            // is equal bit for bit), without sorting the rest.
            let mid = steps.len() / 2;
            let (_, median, _) = steps.select_nth_unstable_by(mid, f64::total_cmp);
            k * *median
        }
    };
    if !(longest_s > max_step_s) {
        return Ok(());
    }
    for i in 1..t.len() {
        let step_s = t[i] - t[i - 1];
        if step_s > max_step_s {
            return Err(AnalysisError::TimeGap {
                row: RowRef::Sample(i),
                previous_s: t[i - 1],
                step_s,
                max_step_s,
            });
        }
    }
    Ok(())
}

fn check_cycle_starts(starts: &[f64], t_first: f64, t_last: f64) -> Result<()> {
    for (index, &s) in starts.iter().enumerate() {
        let after_previous = index == 0 || s > starts[index - 1];
        if !(s.is_finite() && s >= t_first && s <= t_last && after_previous) {
            return Err(AnalysisError::BadCycleStart {
                index,
                t_s: s,
                t_first_s: t_first,
                t_last_s: t_last,
            });
        }
    }
    Ok(())
}

/// The columns of a [`Record`] handed back ([`Record::into_columns`]), as the builder took them.
#[derive(Debug, Clone, PartialEq)]
pub struct RecordColumns {
    pub t_s: Vec<f64>,
    pub p_tank_abs_pa: Vec<f64>,
    pub chambers: Vec<(String, Vec<f64>)>,
    pub valves: Vec<(String, Vec<bool>)>,
    pub pump_on: Option<Vec<bool>>,
    pub pump_power_w: Option<Vec<f64>>,
    pub valve_power_w: Option<Vec<f64>>,
    pub cycle_starts_s: Option<Vec<f64>>,
}

impl Record {
    /// The record's columns, given back to a caller that lent them (moved, not copied: a
    /// simulated trace's columns go into a record for the analysis and back).
    pub fn into_columns(self) -> RecordColumns {
        RecordColumns {
            t_s: self.t_s,
            p_tank_abs_pa: self.p_tank_abs_pa,
            chambers: self.chambers,
            valves: self.valves,
            pump_on: self.pump_on,
            pump_power_w: self.pump_power_w,
            valve_power_w: self.valve_power_w,
            cycle_starts_s: self.cycle_starts_s,
        }
    }

    /// Start a record from its time base (s, strictly increasing) and tank pressure (Pa absolute).
    pub fn builder(t_s: Vec<f64>, p_tank_abs_pa: Vec<f64>) -> RecordBuilder {
        RecordBuilder {
            t_s,
            p_tank_abs_pa,
            chambers: Vec::new(),
            valves: Vec::new(),
            pump_on: None,
            pump_power_w: None,
            valve_power_w: None,
            cycle_starts_s: None,
            gap_rule: GapRule::default(),
        }
    }

    /// Sample times, s.
    pub fn t_s(&self) -> &[f64] {
        &self.t_s
    }

    /// Tank pressure, Pa absolute.
    pub fn p_tank_abs_pa(&self) -> &[f64] {
        &self.p_tank_abs_pa
    }

    /// Chamber pressure by name, Pa absolute.
    pub fn chamber(&self, name: &str) -> Option<&[f64]> {
        self.chambers.iter().find(|(n, _)| n == name).map(|(_, p)| p.as_slice())
    }

    /// Names of the chamber pressure columns, in insertion order.
    pub fn chamber_names(&self) -> impl Iterator<Item = &str> {
        self.chambers.iter().map(|(n, _)| n.as_str())
    }

    /// Valve command by name (true = energized).
    pub fn valve(&self, name: &str) -> Option<&[bool]> {
        self.valves.iter().find(|(n, _)| n == name).map(|(_, v)| v.as_slice())
    }

    /// Names of the valve command columns, in insertion order.
    pub fn valve_names(&self) -> impl Iterator<Item = &str> {
        self.valves.iter().map(|(n, _)| n.as_str())
    }

    pub(crate) fn valves(&self) -> &[(String, Vec<bool>)] {
        &self.valves
    }

    /// Pump state (true = running), if recorded.
    pub fn pump_on(&self) -> Option<&[bool]> {
        self.pump_on.as_deref()
    }

    /// Measured pump electric power, W, if recorded.
    pub fn pump_power_w(&self) -> Option<&[f64]> {
        self.pump_power_w.as_deref()
    }

    /// Electric power of all valves together, W, if recorded (held between samples).
    pub fn valve_power_w(&self) -> Option<&[f64]> {
        self.valve_power_w.as_deref()
    }

    /// Explicit cycle start times, s, if given.
    pub fn cycle_starts_s(&self) -> Option<&[f64]> {
        self.cycle_starts_s.as_deref()
    }

    /// The cycle start times according to `source`, within the record's time.
    pub fn cycle_starts(&self, source: &CycleSource) -> Result<Vec<f64>> {
        match source {
            CycleSource::Auto => match &self.cycle_starts_s {
                Some(s) => Ok(s.clone()),
                None => {
                    let name = self.first_inlet_valve().ok_or_else(|| AnalysisError::MissingColumn {
                        column: "valve_in*".to_string(),
                        why: format!(
                            "no explicit cycle starts and no inlet valve (a name starting with \
                                 'inlet', 'in_' or 'in' + digit) among the valves [{}]; choose \
                                 a CycleSource",
                            self.valve_names().collect::<Vec<_>>().join(", ")
                        ),
                    })?;
                    self.cycle_starts(&CycleSource::ValveRisingEdge(name.to_string()))
                }
            },
            CycleSource::Explicit => self.cycle_starts_s.clone().ok_or_else(|| AnalysisError::MissingColumn {
                column: "cycle_starts_s".to_string(),
                why: "CycleSource::Explicit needs explicit cycle start times".to_string(),
            }),
            CycleSource::ValveRisingEdge(name) => {
                let cmd = self.valve(name).ok_or_else(|| AnalysisError::MissingColumn {
                    column: format!("valve_{name}"),
                    why: format!(
                        "cycle starts are taken from its rising edges; valves present: [{}]",
                        self.valve_names().collect::<Vec<_>>().join(", ")
                    ),
                })?;
                Ok((1..cmd.len())
                    .filter(|&i| cmd[i] && !cmd[i - 1])
                    .map(|i| self.t_s[i])
                    .collect())
            }
            CycleSource::PressureCrossing {
                chamber,
                level_abs_pa,
                hysteresis_pa,
            } => {
                for (name, value) in [("level_abs_pa", *level_abs_pa), ("hysteresis_pa", *hysteresis_pa)] {
                    if !(value.is_finite() && value >= 0.0) {
                        return Err(AnalysisError::InvalidParameter {
                            name,
                            value,
                            allowed: "a finite pressure >= 0 Pa",
                        });
                    }
                }
                let p = self.chamber(chamber).ok_or_else(|| AnalysisError::MissingColumn {
                    column: format!("p_{chamber}"),
                    why: format!(
                        "cycle starts are taken from its upward crossings; chambers present: [{}]",
                        self.chamber_names().collect::<Vec<_>>().join(", ")
                    ),
                })?;
                Ok(upward_crossings(&self.t_s, p, *level_abs_pa, *hysteresis_pa))
            }
        }
    }

    fn first_inlet_valve(&self) -> Option<&str> {
        self.valve_names().find(|n| is_inlet_name(n))
    }

    /// Time-average of the tank pressure over `[a, b]`, Pa absolute.
    pub(crate) fn mean_tank_pressure(&self, a: f64, b: f64) -> f64 {
        series::integrate_linear(&self.t_s, &self.p_tank_abs_pa, a, b) / (b - a)
    }
}

/// For each event time, the first sample at or after it (to round-off) marked `true`: how a
/// simulator's cycle starts become a `cycle_start` column, and the sample times the record and
/// the written trace then share exactly. Events outside the samples are left out.
pub fn mark_first_samples(t_s: &[f64], events_s: &[f64]) -> Vec<bool> {
    let mut marks = vec![false; t_s.len()];
    for i in first_samples(t_s, events_s) {
        marks[i] = true;
    }
    marks
}

/// The samples [`mark_first_samples`] marks, in increasing order, each once: a record's cycle
/// starts on its samples without a pass over all of them.
pub fn first_samples(t_s: &[f64], events_s: &[f64]) -> Vec<usize> {
    let mut first = Vec::with_capacity(events_s.len());
    for &e in events_s {
        // An event on a sample time may come out a few ulps after it.
        let tol = 1e-9 * (1.0 + e.abs());
        let i = t_s.partition_point(|&t| t < e - tol);
        if i < t_s.len() && (i > 0 || e >= t_s[0] - tol) {
            first.push(i);
        }
    }
    // Events in time order give these in order already.
    if !first.is_sorted() {
        first.sort_unstable();
    }
    first.dedup();
    first
}

/// Inlet valves by naming convention: `inlet…`, `in_…`, or `in` followed by a digit.
fn is_inlet_name(name: &str) -> bool {
    let lower = name.to_ascii_lowercase();
    lower.starts_with("inlet")
        || lower.starts_with("in_")
        || (lower.starts_with("in") && lower[2..].starts_with(|c: char| c.is_ascii_digit()))
}

/// Times where `p` rises through `level`, linearly interpolated; after a crossing, `p` must fall
/// to `level − hysteresis` before the next one counts (so sensor noise near the level does not
/// start extra cycles). A trace that starts above `level − hysteresis` is not armed until it
/// falls below it.
fn upward_crossings(t: &[f64], p: &[f64], level: f64, hysteresis: f64) -> Vec<f64> {
    let mut out = Vec::new();
    let mut armed = p[0] <= level - hysteresis;
    for i in 1..p.len() {
        if armed && p[i - 1] < level && p[i] >= level {
            let w = (level - p[i - 1]) / (p[i] - p[i - 1]);
            out.push(t[i - 1] + w * (t[i] - t[i - 1]));
            armed = false;
        }
        if p[i] <= level - hysteresis {
            armed = true;
        }
    }
    out
}

/// Where the cycle boundaries of a record come from.
#[derive(Debug, Clone, PartialEq, Serialize, Default)]
pub enum CycleSource {
    /// Explicit starts if the record has them, else the rising edges of the first inlet valve
    /// (name `inlet…`, `in_…` or `in<digit>…`, in column order).
    #[default]
    Auto,
    /// The record's explicit cycle start times (error if absent).
    Explicit,
    /// Rising edges (false → true) of the named valve's command.
    ValveRisingEdge(String),
    /// Upward crossings of a chamber's absolute pressure through a level, with hysteresis.
    PressureCrossing {
        chamber: String,
        level_abs_pa: f64,
        hysteresis_pa: f64,
    },
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The vectorized scans say what the sample-by-sample checks say, wherever in a column
    /// (in the four lanes or the remainder) a bad value sits, and the time check gives the
    /// error of the first bad step.
    #[test]
    fn the_vectorized_checks_agree_with_the_plain_ones() {
        let bad = [f64::NAN, f64::INFINITY, f64::NEG_INFINITY, 0.0, -0.0, -1.0, 5e-324];
        for n in [0, 1, 2, 3, 4, 5, 7, 8, 9, 33] {
            for pos in 0..n {
                for &v in &bad {
                    let mut y = vec![1.5; n];
                    y[pos] = v;
                    let (least, finite) = least_and_finite(&y);
                    assert_eq!(finite, y.iter().all(|x| x.is_finite()), "{n} {pos} {v}");
                    assert_eq!(finite && least > 0.0, y.iter().all(|&x| x.is_finite() && x > 0.0));
                    assert_eq!(finite && least >= 0.0, y.iter().all(|&x| x.is_finite() && x >= 0.0));
                    // A time base with a bad time, or a step back or a repeat, at `pos`.
                    let mut t: Vec<f64> = (0..n).map(|i| i as f64 * 0.25).collect();
                    t[pos] = v;
                    let plain = |t: &[f64]| (1..t.len()).find(|&i| t[i] <= t[i - 1]).map(|i| (i, t[i] == t[i - 1]));
                    for t in [t.clone(), {
                        let mut r = t.clone();
                        if pos > 0 {
                            r[pos] = r[pos - 1];
                        }
                        r
                    }] {
                        let got = match check_time(&t, GapRule::None) {
                            Ok(()) => None,
                            Err(AnalysisError::DuplicateTime {
                                row: RowRef::Sample(i), ..
                            }) => Some((i, true)),
                            Err(AnalysisError::UnsortedTime {
                                row: RowRef::Sample(i), ..
                            }) => Some((i, false)),
                            Err(e) => panic!("{e}"),
                        };
                        assert_eq!(got, plain(&t), "{t:?}");
                    }
                }
            }
        }
    }

    #[test]
    fn inlet_names_follow_the_documented_convention() {
        assert!(is_inlet_name("in1"));
        assert!(is_inlet_name("in_c0"));
        assert!(is_inlet_name("Inlet_a"));
        assert!(!is_inlet_name("internal"));
        assert!(!is_inlet_name("out1"));
        assert!(!is_inlet_name("in"));
    }

    #[test]
    fn upward_crossings_interpolate_and_ignore_noise_inside_the_hysteresis() {
        let t = [0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0];
        // rises through 10 at t = 0.5, wiggles (9.5 is within the hysteresis of 1), falls, rises again at 5.5
        let p = [5.0, 15.0, 9.5, 10.5, 5.0, 5.0, 15.0];
        let c = upward_crossings(&t, &p, 10.0, 1.0);
        assert_eq!(c.len(), 2);
        assert!((c[0] - 0.5).abs() < 1e-12);
        assert!((c[1] - 5.5).abs() < 1e-12);
    }
}
