//! Valve open degree (S39–S41): the piecewise-linear model and the fit of `τ_ON`, `τ_OFF`
//! to pulse tests.
//!
//! A pulse test vents (or fills) a rigid tank through the valve, command ON at `t = 0` and OFF at
//! `t = Δt`. The valve mass flow is `Q = V/(R_s T)·|dp_tank/dt|`, and with the known full-open flow
//! function `Ψ` the open degree is `Γ = Q/Ψ` (S39). `τ_ON`, `τ_OFF` are fitted to the Γ samples of
//! all pulses jointly.

use crate::derivative::{SavitzkyGolay, SgConfig};
use crate::error::FitError;
use crate::log::ValvePulse;
use crate::lsq::{FitQuality, QualityAcc};
use crate::units::R_S_T;

/// Opening and closing times of a valve (S40, S41).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ValveTiming {
    /// Time to go from closed to fully open, s.
    pub tau_on_s: f64,
    /// Time to go from fully open to closed, s.
    pub tau_off_s: f64,
}

impl ValveTiming {
    /// The simulator's description of this timing (S40, S41).
    pub fn to_model(&self) -> airloop_model::ValveTiming {
        airloop_model::ValveTiming::Linear {
            tau_on_s: self.tau_on_s,
            tau_off_s: self.tau_off_s,
        }
    }

    /// Open degree `since_s` after the latest command change, which found the valve at `gamma_c`
    /// and set the command to `command_on` (S40 for ON→OFF, S41 for OFF→ON), clamped to [0, 1].
    /// Evaluated by the model's valve law, so the fitted τ mean what the simulator does with them.
    pub fn open_degree_after_change(&self, gamma_c: f64, command_on: bool, since_s: f64) -> f64 {
        let state = airloop_model::ValveState {
            command: command_on,
            t_c_s: 0.0,
            gamma_c,
        };
        state.open_degree(&self.to_model(), since_s)
    }

    /// Open degree at `t_s` after a command history `(time, on)` sorted by time, starting closed
    /// with the command OFF. Changes after `t_s` are ignored; repeated commands are not changes.
    pub fn open_degree(&self, commands: &[(f64, bool)], t_s: f64) -> f64 {
        let mut gamma_c = 0.0;
        let mut last: Option<(f64, bool)> = None;
        for &(tc, on) in commands {
            if tc > t_s {
                break;
            }
            if last.is_some_and(|(_, was_on)| was_on == on) || (last.is_none() && !on) {
                continue;
            }
            if let Some((t_prev, was_on)) = last {
                gamma_c = self.open_degree_after_change(gamma_c, was_on, tc - t_prev);
            }
            last = Some((tc, on));
        }
        match last {
            Some((tc, on)) => self.open_degree_after_change(gamma_c, on, t_s - tc),
            None => 0.0,
        }
    }

    /// Open degree in a pulse test: closed before 0, ON at 0, OFF at `pulse_s`.
    pub fn pulse_open_degree(&self, pulse_s: f64, t_s: f64) -> f64 {
        if t_s < 0.0 {
            0.0
        } else if t_s < pulse_s {
            self.open_degree_after_change(0.0, true, t_s)
        } else {
            let gamma_c = self.open_degree_after_change(0.0, true, pulse_s);
            self.open_degree_after_change(gamma_c, false, t_s - pulse_s)
        }
    }
}

/// Options of the open-degree extraction.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OpenDegreeOptions {
    /// Differentiation filter. The default is short (21 samples, order 2): Γ has kinks tens of
    /// milliseconds apart, and a wide window would round them off and bias τ.
    pub sg: SgConfig,
    /// Samples with `|p_tank − p_other|` below this (Pa) are dropped: there Ψ → 0 and Q/Ψ is noise.
    pub min_difference_pa: f64,
}

impl Default for OpenDegreeOptions {
    fn default() -> Self {
        Self {
            sg: SgConfig {
                half_window: 10,
                order: 2,
            },
            min_difference_pa: 2e3,
        }
    }
}

/// Open-degree samples of all pulses (S39).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct OpenDegreeSamples {
    /// Index of the pulse in the input.
    pub pulse: Vec<usize>,
    /// Pulse length of each sample's test, s.
    pub pulse_s: Vec<f64>,
    /// Time since command ON, s.
    pub t_s: Vec<f64>,
    /// Open degree `Q/Ψ` (not clamped: noise may push it outside [0, 1]).
    pub gamma: Vec<f64>,
}

impl OpenDegreeSamples {
    /// Number of samples.
    pub fn len(&self) -> usize {
        self.gamma.len()
    }

    /// True when there are no samples.
    pub fn is_empty(&self) -> bool {
        self.gamma.is_empty()
    }
}

/// `Γ = Q/Ψ` samples (S39) from pulse tests on a rigid tank of `tank_volume_m3`, with `psi(p_hi, p_lo)`
/// the valve's full-open flow function (kg/s, absolute Pa). Flow runs from the higher pressure, so
/// venting and filling tests both work. The half-window at each end of a test is dropped.
pub fn open_degree_samples(
    pulses: &[ValvePulse],
    tank_volume_m3: f64,
    psi: impl Fn(f64, f64) -> f64,
    options: OpenDegreeOptions,
) -> Result<OpenDegreeSamples, FitError> {
    if !(tank_volume_m3 > 0.0 && tank_volume_m3.is_finite()) {
        return Err(FitError::InvalidParameter {
            name: "tank_volume_m3",
            value: tank_volume_m3,
            allowed: "> 0 m³, finite",
        });
    }
    let filter = SavitzkyGolay::new(options.sg)?;
    let gain = tank_volume_m3 / R_S_T;
    let m = options.sg.half_window;
    let mut out = OpenDegreeSamples::default();
    for (k, pulse) in pulses.iter().enumerate() {
        if !(pulse.pulse_s > 0.0 && pulse.pulse_s.is_finite()) {
            return Err(FitError::InvalidParameter {
                name: "pulse_s",
                value: pulse.pulse_s,
                allowed: "> 0 s, finite",
            });
        }
        if pulse.p_other_pa.len() != pulse.t_s.len() {
            return Err(FitError::LengthMismatch {
                what: "open-degree samples",
                a: "t_s",
                len_a: pulse.t_s.len(),
                b: "p_other_pa",
                len_b: pulse.p_other_pa.len(),
            });
        }
        let dpdt = filter.derivative(&pulse.t_s, &pulse.p_tank_pa)?;
        let p = filter.smooth(&pulse.p_tank_pa)?;
        for i in m..pulse.t_s.len() - m {
            let other = pulse.p_other_pa[i];
            if (p[i] - other).abs() < options.min_difference_pa {
                continue;
            }
            // Venting: flow out of the tank is −dp/dt; filling: +dp/dt.
            let (q, full) = if p[i] > other {
                (-gain * dpdt[i], psi(p[i], other))
            } else {
                (gain * dpdt[i], psi(other, p[i]))
            };
            if !(full > 0.0 && full.is_finite()) {
                continue;
            }
            out.pulse.push(k);
            out.pulse_s.push(pulse.pulse_s);
            out.t_s.push(pulse.t_s[i]);
            out.gamma.push(q / full);
        }
    }
    Ok(out)
}

/// Search range of the timing fit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TimingFitOptions {
    /// Smallest τ considered, s.
    pub tau_min_s: f64,
    /// Largest τ considered, s.
    pub tau_max_s: f64,
}

impl Default for TimingFitOptions {
    fn default() -> Self {
        Self {
            tau_min_s: 0.005,
            tau_max_s: 2.0,
        }
    }
}

/// The fitted timing with its quality on the Γ samples.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ValveTimingFit {
    /// The timing.
    pub timing: ValveTiming,
    /// Quality of the S40/S41 model on the Γ samples.
    pub quality: FitQuality,
}

fn timing_sse(samples: &OpenDegreeSamples, stride: usize, timing: ValveTiming) -> f64 {
    samples
        .t_s
        .iter()
        .zip(&samples.pulse_s)
        .zip(&samples.gamma)
        .step_by(stride)
        .map(|((&t, &dt), &g)| (g - timing.pulse_open_degree(dt, t)).powi(2))
        .sum()
}

/// Fits `τ_ON`, `τ_OFF` of S40/S41 to the Γ samples of all pulses jointly (least squares): a
/// log-spaced grid on a thinned subset finds the basin (the cost is only piecewise smooth in τ),
/// then Nelder–Mead on all samples refines it.
pub fn fit_valve_timing(samples: &OpenDegreeSamples, options: TimingFitOptions) -> Result<ValveTimingFit, FitError> {
    const WHAT: &str = "valve timing fit";
    let TimingFitOptions {
        tau_min_s: lo,
        tau_max_s: hi,
    } = options;
    if !(lo > 0.0 && hi > lo && hi.is_finite()) {
        return Err(FitError::InvalidParameter {
            name: "tau_min_s",
            value: lo,
            allowed: "0 < tau_min_s < tau_max_s < inf",
        });
    }
    if samples.len() < 10 {
        return Err(FitError::TooFewSamples {
            what: WHAT,
            n: samples.len(),
            min: 10,
        });
    }
    let n = samples.len();
    if samples.t_s.len() != n || samples.pulse_s.len() != n {
        return Err(FitError::LengthMismatch {
            what: WHAT,
            a: "t_s",
            len_a: samples.t_s.len(),
            b: "gamma",
            len_b: n,
        });
    }
    for (input, v) in [
        ("t_s", &samples.t_s),
        ("pulse_s", &samples.pulse_s),
        ("gamma", &samples.gamma),
    ] {
        if let Some((index, &value)) = v.iter().enumerate().find(|(_, x)| !x.is_finite()) {
            return Err(FitError::NonFinite {
                what: WHAT,
                input,
                index,
                value,
            });
        }
    }
    let stride = (n / 20_000).max(1);
    let n_grid = 30;
    let tau_at = |j: usize| lo * (hi / lo).powf(j as f64 / (n_grid - 1) as f64);
    let mut best = (
        ValveTiming {
            tau_on_s: lo,
            tau_off_s: lo,
        },
        f64::INFINITY,
    );
    for a in 0..n_grid {
        for b in 0..n_grid {
            let timing = ValveTiming {
                tau_on_s: tau_at(a),
                tau_off_s: tau_at(b),
            };
            let s = timing_sse(samples, stride, timing);
            if s < best.1 {
                best = (timing, s);
            }
        }
    }
    // Nelder–Mead in log τ keeps both parameters positive and equally scaled.
    let cost = |v: [f64; 2]| {
        let timing = ValveTiming {
            tau_on_s: v[0].exp().clamp(lo, hi),
            tau_off_s: v[1].exp().clamp(lo, hi),
        };
        timing_sse(samples, 1, timing)
    };
    let thinned = |v: [f64; 2]| {
        let timing = ValveTiming {
            tau_on_s: v[0].exp().clamp(lo, hi),
            tau_off_s: v[1].exp().clamp(lo, hi),
        };
        timing_sse(samples, stride, timing)
    };
    let start = [best.0.tau_on_s.ln(), best.0.tau_off_s.ln()];
    let step = (hi / lo).ln() / (n_grid - 1) as f64;
    // Converge on the thinned subset first; the full set then only polishes (few costly passes).
    let v = nelder_mead_2d(thinned, start, step, 1e-6, 400);
    let v = if stride > 1 {
        nelder_mead_2d(cost, v, 0.01, 1e-6, 200)
    } else {
        v
    };
    let timing = ValveTiming {
        tau_on_s: v[0].exp().clamp(lo, hi),
        tau_off_s: v[1].exp().clamp(lo, hi),
    };
    let mut acc = QualityAcc::default();
    for ((&t, &dt), &g) in samples.t_s.iter().zip(&samples.pulse_s).zip(&samples.gamma) {
        acc.push(g, timing.pulse_open_degree(dt, t));
    }
    Ok(ValveTimingFit {
        timing,
        quality: acc.finish(),
    })
}

fn nelder_mead_2d(f: impl Fn([f64; 2]) -> f64, start: [f64; 2], step: f64, tol: f64, max_iter: usize) -> [f64; 2] {
    let mut s = [start, [start[0] + step, start[1]], [start[0], start[1] + step]];
    let mut fs = s.map(&f);
    let comb = |a: [f64; 2], b: [f64; 2], t: f64| [a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])];
    for _ in 0..max_iter {
        let mut idx = [0, 1, 2];
        idx.sort_by(|&i, &j| fs[i].total_cmp(&fs[j]));
        s = idx.map(|i| s[i]);
        fs = idx.map(|i| fs[i]);
        let size = (s[1][0] - s[0][0])
            .abs()
            .max((s[1][1] - s[0][1]).abs())
            .max((s[2][0] - s[0][0]).abs())
            .max((s[2][1] - s[0][1]).abs());
        if size < tol {
            break;
        }
        let centroid = comb(s[0], s[1], 0.5);
        let reflect = comb(centroid, s[2], -1.0);
        let fr = f(reflect);
        if fr < fs[0] {
            let expand = comb(centroid, s[2], -2.0);
            let fe = f(expand);
            (s[2], fs[2]) = if fe < fr { (expand, fe) } else { (reflect, fr) };
        } else if fr < fs[1] {
            (s[2], fs[2]) = (reflect, fr);
        } else {
            let contract = comb(centroid, s[2], 0.5);
            let fc = f(contract);
            if fc < fs[2] {
                (s[2], fs[2]) = (contract, fc);
            } else {
                for i in 1..3 {
                    s[i] = comb(s[0], s[i], 0.5);
                    fs[i] = f(s[i]);
                }
            }
        }
    }
    let best = (0..3).min_by(|&i, &j| fs[i].total_cmp(&fs[j])).unwrap_or(0);
    s[best]
}

#[cfg(test)]
mod tests {
    use super::*;

    const TIMING: ValveTiming = ValveTiming {
        tau_on_s: 0.2,
        tau_off_s: 0.15,
    };

    #[test]
    fn a_full_pulse_opens_in_tau_on_and_closes_in_tau_off_without_delay() {
        let t = TIMING;
        assert_eq!(t.pulse_open_degree(0.25, 0.1), 0.5);
        assert_eq!(t.pulse_open_degree(0.25, 0.2), 1.0);
        // Γ_c = 1 at OFF: no hold, fall at 1/τ_OFF.
        assert!((t.pulse_open_degree(0.25, 0.25 + 0.075) - 0.5).abs() < 1e-12);
        assert_eq!(t.pulse_open_degree(0.25, 0.25 + 0.15), 0.0);
    }

    #[test]
    fn a_short_pulse_holds_for_the_remaining_opening_time_before_closing() {
        // Δt = 0.05: Γ_c = 0.25; S40 holds for (1 − 0.25)·0.2 = 0.15 s.
        let t = TIMING;
        assert!((t.pulse_open_degree(0.05, 0.05 + 0.149) - 0.25).abs() < 1e-12);
        let g = t.pulse_open_degree(0.05, 0.05 + 0.15 + 0.015);
        assert!((g - (0.25 - 0.1)).abs() < 1e-12, "{g}");
    }

    #[test]
    fn reopening_a_partly_closed_valve_waits_gamma_c_times_tau_off() {
        let t = TIMING;
        let cmds = [(0.0, true), (0.25, false), (0.25 + 0.075, true)];
        // At the reopening Γ_c = 0.5: S41 holds for 0.5·0.15 = 0.075 s, then rises at 1/τ_ON.
        assert!((t.open_degree(&cmds, 0.325 + 0.07) - 0.5).abs() < 1e-12);
        assert!((t.open_degree(&cmds, 0.325 + 0.075 + 0.02) - 0.6).abs() < 1e-12);
        assert_eq!(t.open_degree(&cmds, -1.0), 0.0);
        let pulse = [(0.0, true), (0.05, false)];
        assert_eq!(t.open_degree(&pulse, 0.3), t.pulse_open_degree(0.05, 0.3));
    }

    /// What the deleted copy of S40/S41 guaranteed: a fitted timing opens and closes the valve
    /// exactly as the simulator's valve state does under the same commands.
    #[test]
    fn pulse_open_degree_is_the_simulators() {
        let model = TIMING.to_model();
        for pulse in [0.03, 0.05, 0.12, 0.2, 0.25] {
            for k in 0..=800 {
                let t = k as f64 * 1e-3;
                let mut v = airloop_model::ValveState::default();
                v.set_command(&model, 0.0, true);
                if t >= pulse {
                    v.set_command(&model, pulse, false);
                }
                assert_eq!(
                    TIMING.pulse_open_degree(pulse, t),
                    v.open_degree(&model, t),
                    "Δt {pulse}, t {t}"
                );
            }
        }
    }
}
