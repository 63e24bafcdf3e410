//! Detecting a phase that cannot complete (EXTENSION: the paper's controller has no such
//! rule; without one a deadlocked simulation would run on in silence).
//!
//! # Rule
//! Each running step has a *checkpoint* `(t_c, m_c)`: the time and the step's margin
//! (the largest [`margin`](crate::Condition::margin) of its conditions, i.e. minus the
//! distance to its threshold) when the step started or last proved progress. At the first
//! update with `t >= t_c + window`, the step's margin `m` is compared with `m_c`:
//! - `m >= m_c + min_progress`: progress; the checkpoint moves to `(t, m)`;
//! - otherwise the step is **stalled**.
//!
//! Independently, a phase still running `phase_timeout` after it began is stalled.
//! A stall is therefore reported between `window` and `2 window` after progress stops
//! (plus one sample in sampled mode), and both rules act at times known in advance
//! ([`next_deadline`](crate::Controller::next_deadline)), so sampled and event-located
//! runs detect the same stall at (nearly) the same time.
//!
//! A stalled controller closes every valve and stops the pump (safe state) and stays so
//! until [`reset`](crate::PhaseController::reset).

use crate::error::ControlError;

/// Thresholds of the stall rule. Use `f64::INFINITY` for `window_s` or `phase_timeout_s`
/// to switch that rule off.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StallConfig {
    /// How long a step may go without `min_progress_pa` of progress, s (default 3 s).
    pub window_s: f64,
    /// Least margin gain per window that counts as progress, Pa (default 0.2 kPa).
    pub min_progress_pa: f64,
    /// Longest a phase may run, s (default 30 s).
    pub phase_timeout_s: f64,
}

impl Default for StallConfig {
    fn default() -> Self {
        StallConfig {
            window_s: 3.0,
            min_progress_pa: 200.0,
            phase_timeout_s: 30.0,
        }
    }
}

impl StallConfig {
    /// No stall detection at all.
    pub fn disabled() -> Self {
        StallConfig {
            window_s: f64::INFINITY,
            min_progress_pa: 0.0,
            phase_timeout_s: f64::INFINITY,
        }
    }

    /// Checks the ranges: times `> 0` (infinity allowed), progress finite and `>= 0`.
    pub fn validate(&self) -> Result<(), ControlError> {
        if self.window_s.is_nan() || self.window_s <= 0.0 {
            return Err(ControlError::BadParameter {
                field: "stall.window_s",
                value: self.window_s,
                allowed: "> 0 s (infinity switches the rule off)",
            });
        }
        if self.phase_timeout_s.is_nan() || self.phase_timeout_s <= 0.0 {
            return Err(ControlError::BadParameter {
                field: "stall.phase_timeout_s",
                value: self.phase_timeout_s,
                allowed: "> 0 s (infinity switches the rule off)",
            });
        }
        if !(self.min_progress_pa.is_finite() && self.min_progress_pa >= 0.0) {
            return Err(ControlError::BadParameter {
                field: "stall.min_progress_pa",
                value: self.min_progress_pa,
                allowed: "a finite number >= 0 Pa",
            });
        }
        Ok(())
    }
}
