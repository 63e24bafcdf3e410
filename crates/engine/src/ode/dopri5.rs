use super::{
    ERR_FLOOR, OdeSystem, StepControl, StepError, Stepper, Tolerances, Work, adapt, error_norm_of, initial_step,
    interpolate_each,
};

// Dormand–Prince 5(4) tableau (Hairer, Nørsett & Wanner, Table II.5.2).
const C2: f64 = 1.0 / 5.0;
const C3: f64 = 3.0 / 10.0;
const C4: f64 = 4.0 / 5.0;
const C5: f64 = 8.0 / 9.0;
const A21: f64 = 1.0 / 5.0;
const A31: f64 = 3.0 / 40.0;
const A32: f64 = 9.0 / 40.0;
const A41: f64 = 44.0 / 45.0;
const A42: f64 = -56.0 / 15.0;
const A43: f64 = 32.0 / 9.0;
const A51: f64 = 19372.0 / 6561.0;
const A52: f64 = -25360.0 / 2187.0;
const A53: f64 = 64448.0 / 6561.0;
const A54: f64 = -212.0 / 729.0;
const A61: f64 = 9017.0 / 3168.0;
const A62: f64 = -355.0 / 33.0;
const A63: f64 = 46732.0 / 5247.0;
const A64: f64 = 49.0 / 176.0;
const A65: f64 = -5103.0 / 18656.0;
const A71: f64 = 35.0 / 384.0;
const A73: f64 = 500.0 / 1113.0;
const A74: f64 = 125.0 / 192.0;
const A75: f64 = -2187.0 / 6784.0;
const A76: f64 = 11.0 / 84.0;
const E1: f64 = 71.0 / 57600.0;
const E3: f64 = -71.0 / 16695.0;
const E4: f64 = 71.0 / 1920.0;
const E5: f64 = -17253.0 / 339200.0;
const E6: f64 = 22.0 / 525.0;
const E7: f64 = -1.0 / 40.0;
// Continuous extension of order 4 (Hairer's DOPRI5 `contd5`).
const D1: f64 = -12715105075.0 / 11282082432.0;
const D3: f64 = 87487479700.0 / 32700410799.0;
const D4: f64 = -10690763975.0 / 1880347072.0;
const D5: f64 = 701980252875.0 / 199316789632.0;
const D6: f64 = -1453857185.0 / 822651844.0;
const D7: f64 = 69997945.0 / 29380423.0;

/// The step-size control (docs/decisions/integrator.md, "Step-size control"): Hairer's DOPRI5
/// PI controller (β = 0.04, no growth right after a rejection), and 0.7 × the proposal after a
/// step cut at a valve kink, where 94 % of the first attempts at the full proposal were
/// rejected (0.6 and 0.8 measured alike).
const CONTROL: StepControl = StepControl {
    order: 5.0,
    beta: 0.04,
    hold_after_reject: true,
    after_cut: 0.7,
};

/// Dormand–Prince 5(4) with FSAL and a 4th-order dense output: the explicit workhorse for
/// mildly stiff pneumatic networks once the flow laws are Lipschitz at Δp = 0.
#[derive(Clone, Debug)]
pub struct Dopri5 {
    tol: Tolerances,
    t: f64,
    t_prev: f64,
    h: f64,
    y: Vec<f64>,
    /// `k[0]` is the slope at `(t, y)` (first same as last), which the attempts read; they
    /// write `k[1..]`.
    k: [Vec<f64>; 7],
    ytmp: Vec<f64>,
    ynew: Vec<f64>,
    err: Vec<f64>,
    /// Dense-output coefficients of the controlled components (the pressures), the five of
    /// each together (one bounds check and one cache line per component interpolated).
    rcont: Vec<[f64; 5]>,
    /// Components with coefficients in `rcont`: the rest (quadratures, read only where the
    /// method restarts) are formed on demand from the last step's own values below, which
    /// no attempt writes, so they stay the last step's after a failed one too.
    m: usize,
    /// Size of the last step, start state and slope, and its stages 3 to 6.
    h_step: f64,
    y_prev: Vec<f64>,
    f_prev: Vec<f64>,
    stages: [Vec<f64>; 4],
    work: Work,
    err_prev: f64,
}

/// One inner stage's state, `out[i] = y[i] + h·(0 + Σⱼ a[j]·k[j][i])` with the terms in the
/// tableau's order. A function of its own so that `out` is known not to overlap the slopes:
/// the loops over a few pressures then carry no run-time overlap checks.
#[inline(always)]
fn stage<const J: usize>(out: &mut [f64], y: &[f64], h: f64, a: [f64; J], k: [&[f64]; J]) {
    // The small networks' sizes as constants: the loop unrolls to straight code (a loop of
    // three became a two-wide vector step, a scalar one and their set-up).
    match out.len() {
        3 => stage_of(3, out, y, h, a, k),
        4 => stage_of(4, out, y, h, a, k),
        len => stage_of(len, out, y, h, a, k),
    }
}

#[inline(always)]
fn stage_of<const J: usize>(len: usize, out: &mut [f64], y: &[f64], h: f64, a: [f64; J], k: [&[f64]; J]) {
    let out = &mut out[..len];
    let y = &y[..len];
    for kj in &k {
        // Once, so that the loop carries no bounds checks.
        assert!(kj.len() >= len);
    }
    for i in 0..len {
        let mut sum = 0.0;
        for j in 0..J {
            sum += a[j] * k[j][i];
        }
        out[i] = y[i] + h * sum;
    }
}

/// The embedded error estimate of the `m` controlled components into `err`, and its norm.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn error_of<S: OdeSystem>(
    m: usize,
    sys: &S,
    rtol: f64,
    h: f64,
    y: &[f64],
    ynew: &[f64],
    k: [&[f64]; 6],
    err: &mut [f64],
) -> f64 {
    let err = &mut err[..m];
    let [k0, k2, k3, k4, k5, k6] = k;
    let (k0, k2, k3, k4, k5, k6) = (&k0[..m], &k2[..m], &k3[..m], &k4[..m], &k5[..m], &k6[..m]);
    for i in 0..m {
        err[i] = h * (E1 * k0[i] + E3 * k2[i] + E4 * k3[i] + E5 * k4[i] + E6 * k5[i] + E7 * k6[i]);
    }
    error_norm_of(m, sys, rtol, y, ynew, err)
}

/// The dense-output coefficients of the `m` controlled components of the step from `y` to
/// `ynew` (Hairer's DOPRI5 `contd5`).
#[inline(always)]
fn dense_coefficients(m: usize, h: f64, y: &[f64], ynew: &[f64], k: [&Vec<f64>; 6], rcont: &mut [[f64; 5]]) {
    let (y, ynew, rcont) = (&y[..m], &ynew[..m], &mut rcont[..m]);
    let [k0, k2, k3, k4, k5, k6] = k;
    let (k0, k2, k3, k4, k5, k6) = (&k0[..m], &k2[..m], &k3[..m], &k4[..m], &k5[..m], &k6[..m]);
    for i in 0..m {
        rcont[i] = contd5(h, y[i], ynew[i], [k0[i], k2[i], k3[i], k4[i], k5[i], k6[i]]);
    }
}

/// One component's dense-output coefficients of a step of size `h` from `y0` to `y1`, with
/// the slopes `k = [k₀, k₂, k₃, k₄, k₅, k₆]` (Hairer's DOPRI5 `contd5`): the one rule, for the
/// controlled components at each step and the quadratures where a restart reads them.
#[inline(always)]
fn contd5(h: f64, y0: f64, y1: f64, k: [f64; 6]) -> [f64; 5] {
    let [k0, k2, k3, k4, k5, k6] = k;
    let dy = y1 - y0;
    let bspl = h * k0 - dy;
    [
        y0,
        dy,
        bspl,
        dy - h * k6 - bspl,
        h * (D1 * k0 + D3 * k2 + D4 * k3 + D5 * k4 + D6 * k5 + D7 * k6),
    ]
}

/// The continuous extension at `s` (with `s1 = 1 − s`) from a component's coefficients.
#[inline(always)]
fn dense(r: &[f64; 5], s: f64, s1: f64) -> f64 {
    r[0] + s * (r[1] + s1 * (r[2] + s * (r[3] + s1 * r[4])))
}

impl Dopri5 {
    pub fn new(n: usize, tol: Tolerances) -> Self {
        let v = || vec![0.0; n];
        Dopri5 {
            tol,
            t: 0.0,
            t_prev: 0.0,
            h: 0.0,
            y: v(),
            k: [v(), v(), v(), v(), v(), v(), v()],
            ytmp: v(),
            ynew: v(),
            err: v(),
            rcont: vec![[0.0; 5]; n],
            m: n,
            h_step: 0.0,
            y_prev: v(),
            f_prev: v(),
            stages: [v(), v(), v(), v()],
            work: Work::default(),
            err_prev: ERR_FLOOR,
        }
    }

    /// Attempts a step of size `h`; returns the error norm. Every vector is cut to the state's
    /// length once, so the loops run without bounds checks; each stage sums its terms in the
    /// tableau's order from `0.0`, the same operations as a sum over the stage's coefficients.
    /// The inner stages' states are formed only for the components the right-hand side reads
    /// ([`OdeSystem::coupled`]); the new state for all.
    fn attempt<S: OdeSystem>(&mut self, sys: &mut S, h: f64) -> Result<f64, S::Error> {
        let t = self.t;
        let n = self.y.len();
        let c = sys.coupled().min(n);
        let [k0, k1, k2, k3, k4, k5, k6] = &mut self.k;
        let y = &self.y[..n];
        let ytmp = &mut self.ytmp[..n];
        let k0 = &k0[..n];
        stage(&mut ytmp[..c], y, h, [A21], [k0]);
        sys.rhs(t + C2 * h, ytmp, k1)?;
        let k1 = &k1[..n];
        stage(&mut ytmp[..c], y, h, [A31, A32], [k0, k1]);
        sys.rhs(t + C3 * h, ytmp, k2)?;
        let k2 = &k2[..n];
        stage(&mut ytmp[..c], y, h, [A41, A42, A43], [k0, k1, k2]);
        sys.rhs(t + C4 * h, ytmp, k3)?;
        let k3 = &k3[..n];
        stage(&mut ytmp[..c], y, h, [A51, A52, A53, A54], [k0, k1, k2, k3]);
        sys.rhs(t + C5 * h, ytmp, k4)?;
        let k4 = &k4[..n];
        stage(&mut ytmp[..c], y, h, [A61, A62, A63, A64, A65], [k0, k1, k2, k3, k4]);
        sys.rhs(t + h, ytmp, k5)?;
        let k5 = &k5[..n];
        let ynew = &mut self.ynew[..n];
        for i in 0..n {
            ynew[i] = y[i] + h * (A71 * k0[i] + A73 * k2[i] + A74 * k3[i] + A75 * k4[i] + A76 * k5[i]);
        }
        sys.rhs(t + h, ynew, k6)?;
        self.work.rhs_evals += 6;
        let k6 = &k6[..n];
        // Only the components the norm reads: the quadratures have no error estimate.
        let m = sys.controlled().min(n);
        let (rtol, err, k) = (self.tol.rtol, &mut self.err[..], [k0, k2, k3, k4, k5, k6]);
        // The small networks' sizes as constants, as in `stage`.
        Ok(match m {
            3 => error_of(3, sys, rtol, h, y, ynew, k, err),
            4 => error_of(4, sys, rtol, h, y, ynew, k, err),
            m => error_of(m, sys, rtol, h, y, ynew, k, err),
        })
    }

    #[cold]
    #[inline(never)]
    fn cold_coefficients(&self, i: usize) -> [f64; 5] {
        self.coefficients(i)
    }

    /// The dense-output coefficients of component `i ≥ m` of the last step: what `step`
    /// forms for the controlled components, by the same operations.
    fn coefficients(&self, i: usize) -> [f64; 5] {
        let [k2, k3, k4, k5] = &self.stages;
        let k = [self.f_prev[i], k2[i], k3[i], k4[i], k5[i], self.k[0][i]];
        contd5(self.h_step, self.y_prev[i], self.y[i], k)
    }
}

impl Stepper for Dopri5 {
    fn name(&self) -> &'static str {
        "dopri5"
    }

    fn reset<S: OdeSystem>(&mut self, sys: &mut S, t: f64, y: &[f64]) -> Result<(), S::Error> {
        self.t = t;
        self.t_prev = t;
        self.y.copy_from_slice(y);
        sys.rhs(t, &self.y, &mut self.k[0])?;
        self.work.rhs_evals += 1;
        self.work.resets += 1;
        let guess = initial_step(sys, self.tol.rtol, &self.y, &self.k[0], 5);
        // The step size that worked before a switch is usually a good start after it.
        self.h = if self.h > 0.0 {
            self.h.min(guess.max(self.h * 0.1))
        } else {
            guess
        };
        // The dense output of a zero-length "step" is the state itself (`t_prev = t`).
        Ok(())
    }

    fn step<S: OdeSystem>(&mut self, sys: &mut S, t_max: f64) -> Result<f64, StepError<S::Error>> {
        let (tol, t) = (self.tol, self.t);
        let mut err_prev = self.err_prev;
        let acc = adapt(&tol, t, t_max, self.h, &CONTROL, &mut err_prev, |h| {
            self.attempt(sys, h)
        })?;
        self.err_prev = err_prev;
        let h = acc.h;
        let n = self.y.len();
        let m = sys.controlled().min(n);
        let [k0, _, k2, k3, k4, k5, k6] = &self.k;
        let (y, ynew, rcont, k) = (&self.y, &self.ynew, &mut self.rcont, [k0, k2, k3, k4, k5, k6]);
        // The small networks' sizes as constants, as in `stage`.
        match m {
            3 => dense_coefficients(3, h, y, ynew, k, rcont),
            4 => dense_coefficients(4, h, y, ynew, k, rcont),
            m => dense_coefficients(m, h, y, ynew, k, rcont),
        }
        self.m = m;
        self.h_step = h;
        self.t_prev = t;
        self.t = if acc.clamped { t_max } else { t + h };
        // The step's start, end and stages become the dense output's; the end's slope the
        // next step's first (FSAL). Buffers change places, no value is copied.
        std::mem::swap(&mut self.y_prev, &mut self.y);
        std::mem::swap(&mut self.y, &mut self.ynew);
        let [k0, _, k2, k3, k4, k5, k6] = &mut self.k;
        std::mem::swap(&mut self.f_prev, k0);
        std::mem::swap(k0, k6);
        for (d, k) in self.stages.iter_mut().zip([k2, k3, k4, k5]) {
            std::mem::swap(d, k);
        }
        self.work.steps += 1;
        self.work.rejected += acc.rejected;
        self.h = acc.next_h;
        Ok(self.t)
    }

    fn t(&self) -> f64 {
        self.t
    }

    fn y(&self) -> &[f64] {
        &self.y
    }

    #[inline]
    fn interpolate(&self, t: f64, out: &mut [f64]) {
        let h = self.t - self.t_prev;
        if h <= 0.0 {
            out.copy_from_slice(&self.y[..out.len()]);
            return;
        }
        let s = ((t - self.t_prev) / h).clamp(0.0, 1.0);
        let s1 = 1.0 - s;
        let m = self.m.min(out.len());
        let (head, rest) = out.split_at_mut(m);
        for (o, r) in head.iter_mut().zip(&self.rcont[..m]) {
            *o = dense(r, s, s1);
        }
        for (i, o) in (m..).zip(rest) {
            *o = dense(&self.coefficients(i), s, s1);
        }
    }

    fn interpolate_columns(&self, ts: &[f64], buf: &mut [f64], cols: &mut [Vec<f64>], kept: &[bool]) {
        debug_assert_eq!(kept.len(), cols.len(), "a choice for every column");
        let h = self.t - self.t_prev;
        if h <= 0.0 || cols.len() > self.m {
            // A copy of the state, or quadratures formed on demand: the sample-wise form.
            return interpolate_each(self, ts, buf, cols, kept);
        }
        // `s` as `interpolate` forms it, a chunk at a time; then each component's Horner
        // form over the chunk, a loop the compiler vectorizes. A step records about 20
        // samples: a chunk of 32 (and `1 − s` formed in the loop, as `interpolate` does) keeps
        // the array's zeroing at every call small (64 of `s` and of `1 − s` had been a
        // 1 kB `memset` a call).
        const CHUNK: usize = 32;
        let mut s = [0.0; CHUNK];
        for chunk in ts.chunks(CHUNK) {
            let c = chunk.len();
            for (sj, &t) in s.iter_mut().zip(chunk) {
                *sj = ((t - self.t_prev) / h).clamp(0.0, 1.0);
            }
            for ((col, r), _) in cols.iter_mut().zip(&self.rcont).zip(kept).filter(|(_, k)| **k) {
                col.extend(s[..c].iter().map(|&s| dense(r, s, 1.0 - s)));
            }
        }
    }

    /// `r₀ ± (|r₁| + |r₂| + |r₃| + |r₄|)`: with `s` and `1 − s` in `[0, 1]` (the clamp) each
    /// Horner term is at most its coefficient's magnitude. The rounding of the evaluation's
    /// eight operations is below `8u·(|r₀| + b)`, `u = 2⁻⁵³`; the bounds are widened by
    /// `1e-9·(|r₀| + b)`, far more, which absorbs their own rounding too. A NaN or an
    /// infinity gives NaN or infinite bounds, which hold nothing out.
    #[inline(always)]
    fn enclosure(&self, i: usize) -> Option<(f64, f64)> {
        if self.t - self.t_prev <= 0.0 {
            // `interpolate` copies the state.
            let y = self.y[i];
            return Some((y, y));
        }
        let quadrature;
        let r = match self.rcont[..self.m].get(i) {
            Some(r) => r,
            None => {
                // Not for sampled control, whose conditions read pressures.
                quadrature = self.cold_coefficients(i);
                &quadrature
            }
        };
        let b = r[1].abs() + r[2].abs() + r[3].abs() + r[4].abs();
        let slack = 1e-9 * (r[0].abs() + b);
        Some((r[0] - b - slack, r[0] + b + slack))
    }

    fn work(&self) -> Work {
        self.work
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Pressure-like components (large value, fast swings) and a quadrature, so the
    /// continuous extension bends within a step.
    struct Swing {
        /// Evaluations fail from this time on.
        fail_from_s: f64,
    }

    impl Swing {
        /// A swing whose evaluations never fail.
        fn smooth() -> Self {
            Swing {
                fail_from_s: f64::INFINITY,
            }
        }
    }

    /// A Dormand–Prince stepper started on a smooth [`Swing`] (steps up to 0.05 s, at least
    /// `h_min_s`).
    fn swinging(h_min_s: f64) -> (Dopri5, Swing) {
        let tol = Tolerances {
            rtol: 1e-6,
            h_max_s: 0.05,
            h_min_s,
        };
        let mut st = Dopri5::new(3, tol);
        let mut sys = Swing::smooth();
        st.reset(&mut sys, 0.0, &[1e5, 2e5, 0.0]).unwrap();
        (st, sys)
    }

    /// [`Swing`], saying that its right-hand side reads the pressures only (it does).
    struct CoupledSwing(Swing);

    impl OdeSystem for CoupledSwing {
        type Error = ();
        fn dim(&self) -> usize {
            self.0.dim()
        }
        fn controlled(&self) -> usize {
            self.0.controlled()
        }
        fn coupled(&self) -> usize {
            2
        }
        fn atol(&self, i: usize) -> f64 {
            self.0.atol(i)
        }
        fn rhs(&mut self, t: f64, y: &[f64], dy: &mut [f64]) -> Result<(), ()> {
            assert!(y[2].is_finite(), "the quadrature's slot holds a number (not read)");
            self.0.rhs(t, y, dy)
        }
    }

    impl OdeSystem for Swing {
        type Error = ();
        fn dim(&self) -> usize {
            3
        }
        fn controlled(&self) -> usize {
            2
        }
        fn atol(&self, _: usize) -> f64 {
            1.0
        }
        fn rhs(&mut self, t: f64, y: &[f64], dy: &mut [f64]) -> Result<(), ()> {
            if t >= self.fail_from_s {
                // A wild stage first, as a failing model leaves its outputs.
                dy.fill(1e30);
                return Err(());
            }
            // A jump in the slope now and then, where steps are rejected.
            let jump = if (3.0 * t).sin() > 0.0 { 3e5 } else { -3e5 };
            dy[0] = 4e5 * (9.0 * t).cos() - 0.5 * (y[0] - 1e5) + jump;
            dy[1] = -3e4 * (y[1] - 2e5) * 1e-4 + 2e5 * (23.0 * t).sin();
            dy[2] = y[0] * 1e-5;
            Ok(())
        }
    }

    /// The column form gives `interpolate`'s values to the bit: over more than one chunk of
    /// samples, times outside the step (clamped), right after a reset (the state), and for a
    /// quadrature (the sample-wise form); and it leaves the columns not kept as they were.
    #[test]
    fn the_column_form_is_the_sample_form_to_the_bit() {
        let (mut st, mut sys) = swinging(1e-12);
        let check = |st: &Dopri5, ts: &[f64], width: usize| {
            for kept in [vec![true; width], (0..width).map(|i| i % 2 == 1).collect()] {
                let mut cols = vec![vec![-1.0]; width];
                let mut buf = vec![0.0; width];
                st.interpolate_columns(ts, &mut buf, &mut cols, &kept);
                for (j, &t) in ts.iter().enumerate() {
                    st.interpolate(t, &mut buf);
                    for (i, col) in cols.iter().enumerate().filter(|(i, _)| kept[*i]) {
                        assert_eq!(col[0], -1.0, "the column is extended, not overwritten");
                        assert_eq!(col[1 + j].to_bits(), buf[i].to_bits(), "{i} at {t}");
                    }
                }
                for (col, &k) in cols.iter().zip(&kept) {
                    let len = if k { ts.len() + 1 } else { 1 };
                    assert_eq!(col.len(), len, "kept {k}");
                }
            }
        };
        check(&st, &[0.0, 0.5, -1.0], 2);
        let mut swung = 0.0f64;
        for _ in 0..50 {
            let t0 = st.t();
            let t1 = st.step(&mut sys, 2.0).unwrap();
            let ts: Vec<f64> = (0..=150).map(|j| t0 + (t1 - t0) * (j as f64 / 140.0 - 0.03)).collect();
            check(&st, &ts, 2);
            check(&st, &ts[..7], 3);
            check(&st, &[], 2);
            let mut a = [0.0; 2];
            let mut b = [0.0; 2];
            st.interpolate(t0, &mut a);
            st.interpolate(0.5 * (t0 + t1), &mut b);
            swung = swung.max((a[0] - b[0]).abs());
        }
        assert!(swung > 1.0, "the steps bend: {swung}");
    }

    /// Every interpolated value of every step, ends included, lies in the step's enclosure,
    /// and the enclosure is within a factor of the step's own swing (Horner's terms cancel, the
    /// bound adds their magnitudes; a useless bound would be far wider).
    #[test]
    fn the_enclosure_holds_every_interpolated_value() {
        let (mut st, mut sys) = swinging(1e-12);
        // Right after a reset: the state itself.
        for i in 0..3 {
            assert_eq!(st.enclosure(i), Some((st.y()[i], st.y()[i])));
        }
        let mut out = [0.0; 3];
        for _ in 0..200 {
            let t0 = st.t();
            let y0 = st.y().to_vec();
            let t1 = st.step(&mut sys, 2.0).unwrap();
            for i in 0..3 {
                let (lo, hi) = st.enclosure(i).unwrap();
                let (mut least, mut most) = (f64::INFINITY, f64::NEG_INFINITY);
                for j in 0..=1000 {
                    let t = t0 + (t1 - t0) * j as f64 / 1000.0;
                    st.interpolate(t, &mut out);
                    assert!(
                        lo <= out[i] && out[i] <= hi,
                        "{i} at {t}: {} outside [{lo}, {hi}]",
                        out[i]
                    );
                    (least, most) = (least.min(out[i]), most.max(out[i]));
                }
                let swing = (most - least).max((st.y()[i] - y0[i]).abs());
                assert!(
                    hi - lo <= 20.0 * swing + 1e-6 * y0[i].abs(),
                    "{i}: [{lo}, {hi}] for a swing of {swing}"
                );
            }
        }
    }

    /// The whole state's continuous extension (the quadratures formed on demand from the
    /// step's kept values) is the last accepted step's, the same bits, after a step that
    /// failed: the attempts write none of what it reads.
    #[test]
    fn a_failed_step_leaves_the_last_steps_dense_output() {
        let (mut st, mut sys) = swinging(1e-3);
        for _ in 0..5 {
            st.step(&mut sys, 2.0).unwrap();
        }
        let (t0, t1) = (st.t_prev, st.t());
        let at = |st: &Dopri5| {
            (0..=20)
                .map(|j| {
                    let mut out = [0.0; 3];
                    st.interpolate(t0 + (t1 - t0) * j as f64 / 20.0, &mut out);
                    out.map(f64::to_bits)
                })
                .collect::<Vec<_>>()
        };
        let before = at(&st);
        let end = st.y().to_vec();
        assert!(before[0][2] != before[20][2], "the quadrature moves within the step");
        sys.fail_from_s = t1;
        assert!(st.step(&mut sys, 2.0).is_err());
        assert_eq!(at(&st), before);
        assert_eq!(st.y(), &end[..]);
    }

    /// Forming the inner stages for the coupled components only leaves every step, state,
    /// rejection and interpolated value as they were.
    #[test]
    fn stages_of_the_coupled_components_only_change_no_bit() {
        let tol = Tolerances::default();
        let (mut a, mut b) = (Dopri5::new(3, tol), Dopri5::new(3, tol));
        let mut all = Swing::smooth();
        let mut coupled = CoupledSwing(Swing::smooth());
        a.reset(&mut all, 0.0, &[1e5, 2e5, 0.0]).unwrap();
        b.reset(&mut coupled, 0.0, &[1e5, 2e5, 0.0]).unwrap();
        let (mut oa, mut ob) = ([0.0; 3], [0.0; 3]);
        while a.t() < 3.0 {
            let ta = a.step(&mut all, 3.0).unwrap();
            assert_eq!(ta.to_bits(), b.step(&mut coupled, 3.0).unwrap().to_bits());
            assert_eq!(a.y(), b.y());
            let t = 0.5 * (a.t_prev + ta);
            a.interpolate(t, &mut oa);
            b.interpolate(t, &mut ob);
            assert_eq!(oa.map(f64::to_bits), ob.map(f64::to_bits));
        }
        assert_eq!(a.work(), b.work());
        assert!(a.work().rejected > 0, "the run exercises rejections too");
    }
}
