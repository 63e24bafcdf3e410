//! Strokes, steps and walking: the indicators of actuators driven as groups (docs/model.md §9,
//! "Grouped actuators"; the paper's quadruped, §13).
//!
//! A controller cycle passes once through the chamber groups in their rhythmic order. A
//! **stroke** is one group's inflation, so a cycle holds `groups` strokes; a **step** is one
//! cycle (every group inflated once: each leg of the quadruped has moved through its three
//! chambers). Given a stride length (distance covered per step), the walking speed is
//! stride × step frequency and the time to walk a distance is distance / speed.

use serde::Serialize;

use crate::error::{AnalysisError, Result};

/// The paper's walking distance for the quadruped (main text: "900 mm in 95.1 s"), m.
pub const PAPER_WALK_DISTANCE_M: f64 = 0.9;

/// What the actuator covers per step, and the distance a walk time is reported for.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Stride {
    /// Distance covered per step (one cycle), m; > 0.
    pub stride_m: f64,
    /// Distance the walk time is computed for, m; > 0 (default [`PAPER_WALK_DISTANCE_M`]).
    pub distance_m: f64,
}

/// A walk over a distance at the cycle rate.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Walk {
    pub stride_m: f64,
    pub distance_m: f64,
    /// stride × step frequency, m/s.
    pub speed_m_per_s: f64,
    /// distance / speed, s.
    pub time_s: f64,
}

/// Strokes and steps of a run.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Gait {
    /// Chamber groups the cycle passes through (strokes per step).
    pub groups: usize,
    /// groups × f, Hz.
    pub stroke_frequency_hz: f64,
    /// e / groups, J per stroke.
    pub energy_j_per_stroke: f64,
    /// f (a step is a cycle), Hz.
    pub step_frequency_hz: f64,
    /// e, J per step.
    pub energy_j_per_step: f64,
    /// The walk, when a stride is known.
    pub walk: Option<Walk>,
}

fn positive(name: &'static str, value: f64, allowed: &'static str) -> Result<f64> {
    if value.is_finite() && value > 0.0 {
        Ok(value)
    } else {
        Err(AnalysisError::InvalidParameter { name, value, allowed })
    }
}

/// Strokes, steps and (given a stride) the walk of a run with cycle frequency `frequency_hz`
/// and energy per cycle `energy_j_per_cycle` through `groups` chamber groups.
pub fn gait(frequency_hz: f64, energy_j_per_cycle: f64, groups: usize, stride: Option<&Stride>) -> Result<Gait> {
    let f = positive("frequency_hz", frequency_hz, "a finite frequency > 0")?;
    if !(energy_j_per_cycle.is_finite() && energy_j_per_cycle >= 0.0) {
        return Err(AnalysisError::InvalidParameter {
            name: "energy_j_per_cycle",
            value: energy_j_per_cycle,
            allowed: "a finite energy ≥ 0",
        });
    }
    if groups == 0 {
        return Err(AnalysisError::InvalidParameter {
            name: "groups",
            value: 0.0,
            allowed: "at least one chamber group",
        });
    }
    let walk = match stride {
        Some(s) => {
            let stride_m = positive("stride_m", s.stride_m, "a finite length > 0")?;
            let distance_m = positive("distance_m", s.distance_m, "a finite length > 0")?;
            let speed_m_per_s = stride_m * f;
            Some(Walk {
                stride_m,
                distance_m,
                speed_m_per_s,
                time_s: distance_m / speed_m_per_s,
            })
        }
        None => None,
    };
    let g = groups as f64;
    Ok(Gait {
        groups,
        stroke_frequency_hz: g * f,
        energy_j_per_stroke: energy_j_per_cycle / g,
        step_frequency_hz: f,
        energy_j_per_step: energy_j_per_cycle,
        walk,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn three_groups_make_three_strokes_per_step_and_the_walk_follows_the_stride() {
        // 0.1 Hz, 180 J per cycle, three groups, 100 mm per step over 900 mm:
        // 9 steps at 0.1 steps/s = 90 s.
        let s = Stride {
            stride_m: 0.1,
            distance_m: 0.9,
        };
        let g = gait(0.1, 180.0, 3, Some(&s)).unwrap();
        assert!((g.stroke_frequency_hz - 0.3).abs() < 1e-15);
        assert!((g.energy_j_per_stroke - 60.0).abs() < 1e-12);
        assert_eq!(g.step_frequency_hz, 0.1);
        assert_eq!(g.energy_j_per_step, 180.0);
        let w = g.walk.unwrap();
        assert!((w.speed_m_per_s - 0.01).abs() < 1e-15);
        assert!((w.time_s - 90.0).abs() < 1e-9);
        assert!(gait(0.1, 180.0, 3, None).unwrap().walk.is_none());
    }

    #[test]
    fn a_bad_stride_or_no_group_is_an_error_naming_it() {
        let bad = Stride {
            stride_m: -0.1,
            distance_m: 0.9,
        };
        let e = gait(0.1, 1.0, 3, Some(&bad)).unwrap_err().to_string();
        assert!(e.contains("stride_m") && e.contains("-0.1"), "{e}");
        let e = gait(0.1, 1.0, 0, None).unwrap_err().to_string();
        assert!(e.contains("groups"), "{e}");
        assert!(gait(f64::NAN, 1.0, 3, None).is_err());
    }
}
