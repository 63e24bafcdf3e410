//! Figure S1's normalized speed indicator (Supplementary Information, Fig. S1; docs/model.md §9
//! and §12): `p_work · V · f / p_source`, the volume flow an actuator of volume V would displace
//! at frequency f if its source sat at its working pressure. The SI places typical soft
//! actuators on a chart by it; airloop gives it for every run, so a design can be placed there.
//!
//! **INFERRED** (the SI names the quantities but not how to measure them on a trace):
//! - `p_work` = the inflation threshold p_high, gauge;
//! - `V` = the actuator's volume at the working point: the sum over its chambers of each
//!   chamber's largest volume in the indicator window ([`working_volume_m3`]);
//! - `f` = the actuation frequency (cycles/s);
//! - `p_source` = the time-averaged tank pressure, gauge.
//!
//! Gauge pressures, because a source at the atmosphere drives nothing; the ratio makes the
//! indicator a volume flow, m³/s.

use crate::error::{AnalysisError, Result};
use crate::steady::CycleWindow;

/// The sum over chambers of each chamber's largest sampled volume in `window`, m³.
///
/// Each chamber series shares `t_s`; only samples with `window.start_s ≤ t ≤ window.end_s`
/// count.
pub fn working_volume_m3(t_s: &[f64], chamber_volumes_m3: &[&[f64]], window: &CycleWindow) -> Result<f64> {
    if chamber_volumes_m3.is_empty() {
        return Err(AnalysisError::InvalidParameter {
            name: "chamber_volumes_m3",
            value: 0.0,
            allowed: "at least one chamber",
        });
    }
    let mut total = 0.0;
    for v in chamber_volumes_m3 {
        if v.len() != t_s.len() {
            return Err(AnalysisError::LengthMismatch {
                column: "volume_m3".into(),
                len: v.len(),
                expected: t_s.len(),
            });
        }
        let largest = t_s
            .iter()
            .zip(v.iter())
            .filter(|(t, _)| **t >= window.start_s && **t <= window.end_s)
            .map(|(_, &x)| x)
            .fold(f64::NEG_INFINITY, f64::max);
        if !(largest.is_finite() && largest > 0.0) {
            return Err(AnalysisError::InvalidParameter {
                name: "volume_m3",
                value: largest,
                allowed: "a finite chamber volume > 0 sampled inside the window",
            });
        }
        total += largest;
    }
    Ok(total)
}

/// `p_work · V · f / p_source`, m³/s (Fig. S1), with both pressures gauge, Pa.
pub fn speed_indicator_m3_per_s(
    p_work_gauge_pa: f64,
    volume_m3: f64,
    frequency_hz: f64,
    p_source_gauge_pa: f64,
) -> Result<f64> {
    let check = |name: &'static str, value: f64, allowed: &'static str| {
        if value.is_finite() && value > 0.0 {
            Ok(value)
        } else {
            Err(AnalysisError::InvalidParameter { name, value, allowed })
        }
    };
    let p_work = check("p_work_gauge_pa", p_work_gauge_pa, "a finite gauge pressure > 0")?;
    let v = check("volume_m3", volume_m3, "a finite volume > 0")?;
    let f = check("frequency_hz", frequency_hz, "a finite frequency > 0")?;
    let p_source = check(
        "p_source_gauge_pa",
        p_source_gauge_pa,
        "a finite gauge pressure > 0 (a source at the atmosphere drives nothing)",
    )?;
    Ok(p_work * v * f / p_source)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn working_volume_takes_each_chambers_largest_volume_inside_the_window() {
        let t: Vec<f64> = (0..=10).map(|i| i as f64).collect();
        // chamber 1 peaks at 9 mL at t = 10 (outside), 7 mL at t = 6 inside; chamber 2 at 5 mL
        let c1 = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 6.0, 5.0, 4.0, 9.0].map(|x| x * 1e-6);
        let c2 = [5.0, 4.0, 3.0, 4.0, 5.0, 4.0, 3.0, 4.0, 5.0, 4.0, 3.0].map(|x| x * 1e-6);
        let w = CycleWindow {
            start_s: 2.0,
            end_s: 8.0,
            cycles: 2,
        };
        let v = working_volume_m3(&t, &[&c1, &c2], &w).unwrap();
        assert!((v - 12e-6).abs() < 1e-18, "{v}");
    }

    #[test]
    fn the_indicator_is_p_work_v_f_over_p_source() {
        // 75 kPa, 60 mL, 0.5 Hz, from a 100 kPa source: 75/100 · 60 mL · 0.5 /s = 22.5 mL/s
        let q = speed_indicator_m3_per_s(75e3, 60e-6, 0.5, 100e3).unwrap();
        assert!((q - 22.5e-6).abs() < 1e-18, "{q}");
        let e = speed_indicator_m3_per_s(75e3, 60e-6, 0.5, 0.0).unwrap_err().to_string();
        assert!(e.contains("p_source_gauge_pa"), "{e}");
    }
}
