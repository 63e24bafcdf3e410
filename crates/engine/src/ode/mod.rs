//! One-step integrators with dense output, behind a small trait.
//!
//! The engine never integrates across a discontinuity: it ends a step on every valve kink and
//! [`Stepper::reset`]s the method at every command change, which discards the previous
//! right-hand side (the "first same as last" stage), the only history a one-step method keeps.
//! The choice among the methods here was made by measurement: `docs/decisions/integrator.md`.

mod bs23;
mod dopri5;
mod rk4;

pub use bs23::Bs23;
pub use dopri5::Dopri5;
pub use rk4::Rk4Fixed;

use serde::{Deserialize, Serialize};

/// A system `dy/dt = f(t, y)` whose evaluation may fail (a non-physical state).
pub trait OdeSystem {
    type Error;
    fn dim(&self) -> usize;
    /// Leading components that enter the error norm (the rest are quadratures that follow).
    fn controlled(&self) -> usize {
        self.dim()
    }
    /// Leading components that [`rhs`](Self::rhs) reads: the others (quadratures) enter no
    /// right-hand side, so a method need not form them at its inner stages.
    fn coupled(&self) -> usize {
        self.dim()
    }
    /// Absolute tolerance of component `i`.
    fn atol(&self, i: usize) -> f64;
    fn rhs(&mut self, t: f64, y: &[f64], dy: &mut [f64]) -> Result<(), Self::Error>;
}

/// Relative tolerance and step limits.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Tolerances {
    pub rtol: f64,
    /// Largest step, s.
    pub h_max_s: f64,
    /// Smallest step before the integrator gives up, s.
    pub h_min_s: f64,
}

impl Default for Tolerances {
    fn default() -> Self {
        Tolerances {
            rtol: 1e-6,
            h_max_s: 0.05,
            h_min_s: 1e-12,
        }
    }
}

/// Why a step failed.
#[derive(Debug)]
pub enum StepError<E> {
    /// The right-hand side failed even for the smallest allowed step.
    System(E),
    /// The step size fell below `h_min`.
    StepTooSmall { t: f64, h: f64 },
}

/// Work counters.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Work {
    pub steps: u64,
    pub rejected: u64,
    pub rhs_evals: u64,
    pub resets: u64,
}

/// A one-step method with continuous extension.
pub trait Stepper {
    fn name(&self) -> &'static str;
    /// Starts afresh at `(t, y)`: forgets every stage of the previous steps.
    fn reset<S: OdeSystem>(&mut self, sys: &mut S, t: f64, y: &[f64]) -> Result<(), S::Error>;
    /// Takes one accepted step ending at or before `t_max`; returns its end time. A step that
    /// is clamped to `t_max` ends exactly on it.
    fn step<S: OdeSystem>(&mut self, sys: &mut S, t_max: f64) -> Result<f64, StepError<S::Error>>;
    /// Time and state at the end of the last step (or of the reset).
    fn t(&self) -> f64;
    fn y(&self) -> &[f64];
    /// State at `t` within the last step, from the continuous extension: its `out.len()`
    /// leading components (a caller that reads only the pressures interpolates only those).
    fn interpolate(&self, t: f64, out: &mut [f64]);
    /// [`interpolate`](Self::interpolate) at each of `ts`, column by column: `cols[i]` is
    /// extended by component `i`'s values where `kept[i]` (as long as `cols`), the same values
    /// to the bit. `buf` (as long as `cols`) is scratch for a method without a column form. A
    /// record takes its samples' pressures so, in one pass per component rather than one call
    /// per sample.
    fn interpolate_columns(&self, ts: &[f64], buf: &mut [f64], cols: &mut [Vec<f64>], kept: &[bool]) {
        interpolate_each(self, ts, buf, cols, kept)
    }
    /// Bounds `(lo, hi)` on component `i` of the continuous extension over the last step:
    /// every value [`interpolate`](Self::interpolate) gives for it, at any time, lies in
    /// them (rounding included). `None` where the method gives none. Sampled control reads
    /// them to pass over the samples of a step where no watched condition can hold, and a
    /// lean record to skip its test of pressures that cannot be other than finite and positive.
    fn enclosure(&self, _i: usize) -> Option<(f64, f64)> {
        None
    }
    fn work(&self) -> Work;
}

/// [`Stepper::interpolate_columns`] sample by sample: the form of a method without a column
/// form, and of Dormand–Prince where it has none (a zero-length step, quadratures).
pub(crate) fn interpolate_each<S: Stepper + ?Sized>(
    st: &S,
    ts: &[f64],
    buf: &mut [f64],
    cols: &mut [Vec<f64>],
    kept: &[bool],
) {
    debug_assert_eq!(buf.len(), cols.len(), "scratch for every column");
    debug_assert_eq!(kept.len(), cols.len(), "a choice for every column");
    for &t in ts {
        st.interpolate(t, buf);
        for ((col, &x), _) in cols.iter_mut().zip(buf.iter()).zip(kept).filter(|(_, k)| **k) {
            col.push(x);
        }
    }
}

/// Weighted RMS norm of an error estimate (Hairer, Nørsett & Wanner, II.4).
#[inline]
pub(crate) fn error_norm<S: OdeSystem>(sys: &S, rtol: f64, y0: &[f64], y1: &[f64], err: &[f64]) -> f64 {
    error_norm_of(sys.controlled(), sys, rtol, y0, y1, err)
}

/// [`error_norm`] over the `m` leading components (`sys.controlled()`), for a caller that
/// knows `m` as a constant.
#[inline(always)]
pub(crate) fn error_norm_of<S: OdeSystem>(m: usize, sys: &S, rtol: f64, y0: &[f64], y1: &[f64], err: &[f64]) -> f64 {
    let (y0, y1, err) = (&y0[..m], &y1[..m], &err[..m]);
    let mut acc = 0.0;
    for i in 0..m {
        let sc = sys.atol(i) + rtol * y0[i].abs().max(y1[i].abs());
        let e = err[i] / sc;
        acc += e * e;
    }
    (acc / m as f64).sqrt()
}

/// Initial step from the scale of `y` and `f` (Hairer's heuristic, first part).
pub(crate) fn initial_step<S: OdeSystem>(sys: &S, rtol: f64, y: &[f64], f: &[f64], order: i32) -> f64 {
    let m = sys.controlled();
    let (mut d0, mut d1) = (0.0, 0.0);
    for i in 0..m {
        let sc = sys.atol(i) + rtol * y[i].abs();
        d0 += (y[i] / sc).powi(2);
        d1 += (f[i] / sc).powi(2);
    }
    let (d0, d1) = ((d0 / m as f64).sqrt(), (d1 / m as f64).sqrt());
    let h = if d0 < 1e-5 || d1 < 1e-5 { 1e-6 } else { 0.01 * d0 / d1 };
    // Keep the local error of the first step near the tolerance: h ~ tol^(1/(order+1)).
    h.min(rtol.powf(1.0 / (order as f64 + 1.0)) * 0.1).max(1e-9)
}

/// An accepted step of an embedded method.
pub(crate) struct Accepted {
    /// Step size taken, s.
    pub h: f64,
    /// The step was cut to end exactly on `t_max`.
    pub clamped: bool,
    /// Proposal for the next step, s.
    pub next_h: f64,
    /// Attempts rejected before this one.
    pub rejected: u64,
}

/// How an embedded method chooses its next step from its error estimates.
#[derive(Clone, Copy, Debug)]
pub(crate) struct StepControl {
    /// `order` of [`adapt`]: the order of the error estimate plus one.
    pub order: f64,
    /// Weight of the previous step's error (Gustafsson's PI control, as Hairer's DOPRI5 with
    /// its β = 0.04); 0 for the plain I-controller.
    pub beta: f64,
    /// After a rejection the accepted step does not propose a longer one (Hairer, Nørsett &
    /// Wanner II.4: `facmax = 1` right after a rejection).
    pub hold_after_reject: bool,
    /// Factor on the proposal after a step cut short at `t_max`, a valve kink: beyond it the
    /// right-hand side's slope has changed, which the previous estimates did not see.
    pub after_cut: f64,
}

impl StepControl {
    /// The plain controller of the first version (kept for Bogacki–Shampine).
    pub const fn classic(order: f64) -> Self {
        StepControl {
            order,
            beta: 0.0,
            hold_after_reject: false,
            after_cut: 1.0,
        }
    }
}

/// The smallest error a PI controller remembers (Hairer's DOPRI5 `facold` floor).
pub(crate) const ERR_FLOOR: f64 = 1e-4;

/// The step-size loop of the embedded methods (Hairer, Nørsett & Wanner II.4): tries
/// `attempt(h)`, which returns the error norm, until it is ≤ 1; shrinks the step on a rejection
/// and on a failed evaluation (a trial stage may leave the physical domain when the step is too
/// long), choosing the next step by `ctl`; `err_prev` is the PI controller's memory of the
/// last accepted error.
pub(crate) fn adapt<E>(
    tol: &Tolerances,
    t: f64,
    t_max: f64,
    h_proposed: f64,
    ctl: &StepControl,
    err_prev: &mut f64,
    mut attempt: impl FnMut(f64) -> Result<f64, E>,
) -> Result<Accepted, StepError<E>> {
    let order = ctl.order;
    let mut h = h_proposed.min(tol.h_max_s);
    let mut rejected = 0;
    loop {
        let remaining = t_max - t;
        let clamped = h >= remaining;
        if clamped {
            h = remaining;
        }
        if h < tol.h_min_s && !clamped {
            return Err(StepError::StepTooSmall { t, h });
        }
        match attempt(h) {
            Ok(err) if err <= 1.0 => {
                let mut fac = if err == 0.0 {
                    5.0
                } else if ctl.beta > 0.0 {
                    let e = err.max(ERR_FLOOR);
                    (0.9 * e.powf(-(1.0 / order - 0.75 * ctl.beta)) * err_prev.powf(ctl.beta)).clamp(0.2, 5.0)
                } else {
                    (0.9 * err.powf(-1.0 / order)).clamp(0.2, 5.0)
                };
                if ctl.beta > 0.0 {
                    *err_prev = err.max(ERR_FLOOR);
                }
                if ctl.hold_after_reject && rejected > 0 {
                    fac = fac.min(1.0);
                }
                // A step cut short by t_max says nothing about the size the error allows.
                let next_h = if clamped {
                    h_proposed.max(h * fac) * ctl.after_cut
                } else {
                    h * fac
                };
                return Ok(Accepted {
                    h,
                    clamped,
                    next_h,
                    rejected,
                });
            }
            Ok(err) => {
                rejected += 1;
                h *= (0.9 * err.powf(-1.0 / order)).clamp(0.1, 0.9);
            }
            Err(e) => {
                rejected += 1;
                h *= 0.25;
                if h < tol.h_min_s {
                    return Err(StepError::System(e));
                }
            }
        }
    }
}
