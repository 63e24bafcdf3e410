//! Integration of sampled signals over an arbitrary sub-interval of their time base.
//!
//! Two sample models are used, chosen by what the signal is:
//! - commands and states (bool) are **held** from their sample to the next (zero-order hold),
//!   as a controller that samples at a fixed rate sets them;
//! - physical quantities (pressure, power, flow) are **linear** between samples, integrated by the
//!   trapezoidal rule, which is exact for a piecewise-linear signal.

use std::ops::Range;

/// Call `segment(i, lo, hi)` for every interval `[t_i, t_{i+1}]` that overlaps `[a, b]`, with
/// `[lo, hi]` the overlap, and sum the results. `t` must be strictly increasing with >= 2 samples.
fn sum_over_segments(t: &[f64], a: f64, b: f64, mut segment: impl FnMut(usize, f64, f64) -> f64) -> f64 {
    if t.len() < 2 || b <= a {
        return 0.0;
    }
    // First interval whose right end is beyond a.
    let first = t.partition_point(|&v| v <= a).saturating_sub(1);
    let mut sum = 0.0;
    for i in first..t.len() - 1 {
        if t[i] >= b {
            break;
        }
        let lo = a.max(t[i]);
        let hi = b.min(t[i + 1]);
        if hi > lo {
            sum += segment(i, lo, hi);
        }
    }
    sum
}

/// Linear interpolation of `y` on interval `i` at time `x`.
fn lerp_on(t: &[f64], y: &[f64], i: usize, x: f64) -> f64 {
    let w = (x - t[i]) / (t[i + 1] - t[i]);
    y[i] + w * (y[i + 1] - y[i])
}

/// The intervals [`sum_over_segments`] visits, in its order, as three runs: the first and the
/// last may be cut by `[a, b]`; those of the middle run lie inside `(a, b)` with
/// `0 < t_{i+1} − t_i < ∞`. On one of those the overlap is the whole interval, and
/// `lerp_on`'s weights are exactly 0 at its start (`+0 / dt`) and 1 at its end (`dt / dt`):
/// a trapezoid over it needs neither division nor overlap, the most of its cost, for the same
/// bits. `None` for a NaN bound (every interval is then passed to the general rule).
fn split(t: &[f64], a: f64, b: f64) -> Option<[Range<usize>; 3]> {
    if a.is_nan() || b.is_nan() {
        return None;
    }
    if t.len() < 2 || b <= a {
        return Some([0..0, 0..0, 0..0]);
    }
    let first = t.partition_point(|&v| v <= a).saturating_sub(1);
    // The intervals start before b up to `end`, and end before b up to `stop − 1`.
    let stop = t.partition_point(|&v| v < b);
    let end = stop.min(t.len() - 1).max(first);
    let from = (first + 1).min(end);
    let to = stop.saturating_sub(1).clamp(from, end);
    // Every step of the middle run is at most its span, so finite if that is.
    if !(t[to] - t[from] < f64::INFINITY) {
        return Some([first..end, end..end, end..end]);
    }
    Some([first..from, from..to, to..end])
}

/// `(t_i, t_{i+1})` and `(y_i, y_{i+1})` of the intervals of `inner` (a middle run of [`split`]).
fn pairs<'a, T: Copy>(
    t: &'a [f64],
    y: &'a [T],
    inner: &Range<usize>,
) -> impl Iterator<Item = ((f64, f64), (T, T))> + 'a {
    let (t, y) = (&t[inner.start..inner.end + 1], &y[inner.start..inner.end + 1]);
    t.iter()
        .zip(&t[1..])
        .map(|(&t0, &t1)| (t0, t1))
        .zip(y.iter().zip(&y[1..]).map(|(&y0, &y1)| (y0, y1)))
}

/// [`sum_over_segments`] of `segment`, with the middle run of [`split`] added by `inner`
/// (given the run and the sum so far, it returns the sum after the run): the same intervals in
/// the same order, so the same bits wherever `inner` adds what `segment` would.
fn sum_split(
    t: &[f64],
    a: f64,
    b: f64,
    segment: impl Fn(usize, f64, f64) -> f64,
    inner: impl FnOnce(&Range<usize>, f64) -> f64,
) -> f64 {
    let Some([head, mid, tail]) = split(t, a, b) else {
        return sum_over_segments(t, a, b, segment);
    };
    let sum = head.fold(0.0, |sum, i| edge(t, a, b, sum, i, &segment));
    let sum = inner(&mid, sum);
    tail.fold(sum, |sum, i| edge(t, a, b, sum, i, &segment))
}

/// `sum` plus `segment` over interval `i`'s overlap with `[a, b]`, if they overlap: the edge
/// intervals of [`sum_split`]'s runs.
#[inline(always)]
fn edge(t: &[f64], a: f64, b: f64, sum: f64, i: usize, segment: impl Fn(usize, f64, f64) -> f64) -> f64 {
    let lo = a.max(t[i]);
    let hi = b.min(t[i + 1]);
    if hi > lo { sum + segment(i, lo, hi) } else { sum }
}

/// The trapezoid from `y0` to `y1` over a whole interval of length `dt`: `lerp_on` at weights
/// 0 and 1, term by term ([`split`] says why that is the general rule's value).
#[inline(always)]
fn whole_trapezoid(y0: f64, y1: f64, dt: f64) -> f64 {
    let d = y1 - y0;
    0.5 * ((y0 + 0.0 * d) + (y0 + 1.0 * d)) * dt
}

/// [`integrate_held`]'s segment: the time the held boolean `h` is true on `[lo, hi]` of
/// interval `i`.
#[inline(always)]
fn on_time(h: &[bool], i: usize, lo: f64, hi: f64) -> f64 {
    if h[i] { hi - lo } else { 0.0 }
}

/// [`integrate_held_f64`]'s segment: the held `y` over `[lo, hi]` of interval `i`.
#[inline(always)]
fn rect(y: &[f64], i: usize, lo: f64, hi: f64) -> f64 {
    y[i] * (hi - lo)
}

/// ∫_a^b y dt for `y` linear between samples (trapezoidal rule).
pub(crate) fn integrate_linear(t: &[f64], y: &[f64], a: f64, b: f64) -> f64 {
    let trapezoid = |i, lo, hi| 0.5 * (lerp_on(t, y, i, lo) + lerp_on(t, y, i, hi)) * (hi - lo);
    sum_split(t, a, b, trapezoid, |inner, mut sum| {
        for ((t0, t1), (y0, y1)) in pairs(t, y, inner) {
            sum += whole_trapezoid(y0, y1, t1 - t0);
        }
        sum
    })
}

/// `∫_a^b y_j dt` for `K` linear signals at once, each sample of each signal computed by
/// `sample(i)` once (at most): the same trapezoids, summed in the same order, as
/// [`integrate_linear`] on each signal, so the results are equal to the last bit; only the
/// samples of the intervals that overlap `[a, b]` are computed.
pub(crate) fn integrate_linear_many<const K: usize>(
    t: &[f64],
    a: f64,
    b: f64,
    sample: impl FnMut(usize) -> [f64; K],
) -> [f64; K] {
    integrate_linear_many_sparse(t, a, b, |_| false, sample)
}

/// [`integrate_linear_many`] of signals that are often zero together (a flow through a closed
/// valve), `zero(i)` telling, without computing it, that every signal's sample `i` is ±0:
/// a whole interval from a zero sample to a zero sample adds +0 to each sum, whatever the
/// signs (`0.5·((y0 + 0·d) + (y0 + 1·d))·dt` with `y0, y1 ∈ {+0, −0}` is +0), which leaves the
/// sum unchanged (a trapezoid sum of round-to-nearest additions starting at +0 is never −0),
/// so such intervals are passed over and their samples not computed. And the interval after
/// a zero sample gives the same bits whichever sign its zeros have, so the left end of a run
/// passed over is taken as +0. The same bits as [`integrate_linear_many`] for any `zero` that
/// tells the truth.
pub(crate) fn integrate_linear_many_sparse<const K: usize>(
    t: &[f64],
    a: f64,
    b: f64,
    zero: impl Fn(usize) -> bool,
    mut sample: impl FnMut(usize) -> [f64; K],
) -> [f64; K] {
    let mut sum = [0.0; K];
    if t.len() < 2 || b <= a {
        return sum;
    }
    let Some([head, inner, tail]) = split(t, a, b) else {
        // A NaN bound: interval by interval, as `sum_over_segments`.
        let first = t.partition_point(|&v| v <= a).saturating_sub(1);
        let mut left = sample(first);
        for i in first..t.len() - 1 {
            if t[i] >= b {
                break;
            }
            let right = sample(i + 1);
            add_trapezoids(&mut sum, &left, &right, t, i, a, b);
            left = right;
        }
        return sum;
    };
    let Some(first) = head.clone().chain(inner.clone()).chain(tail.clone()).next() else {
        return sum;
    };
    let mut left = sample(first);
    for i in head {
        let right = sample(i + 1);
        add_trapezoids(&mut sum, &left, &right, t, i, a, b);
        left = right;
    }
    let mut left_zero = left.iter().all(|&y| y == 0.0);
    for i in inner {
        if left_zero && zero(i + 1) {
            left = [0.0; K];
            continue;
        }
        let right = sample(i + 1);
        let dt = t[i + 1] - t[i];
        for j in 0..K {
            sum[j] += whole_trapezoid(left[j], right[j], dt);
        }
        left = right;
        left_zero = left.iter().all(|&y| y == 0.0);
    }
    for i in tail {
        let right = sample(i + 1);
        add_trapezoids(&mut sum, &left, &right, t, i, a, b);
        left = right;
    }
    sum
}

/// The trapezoids of interval `i`'s overlap with `[a, b]` of `K` signals from `left` to `right`.
fn add_trapezoids<const K: usize>(
    sum: &mut [f64; K],
    left: &[f64; K],
    right: &[f64; K],
    t: &[f64],
    i: usize,
    a: f64,
    b: f64,
) {
    let lo = a.max(t[i]);
    let hi = b.min(t[i + 1]);
    if hi > lo {
        // lerp_on, term by term.
        let w_lo = (lo - t[i]) / (t[i + 1] - t[i]);
        let w_hi = (hi - t[i]) / (t[i + 1] - t[i]);
        for j in 0..K {
            let y_lo = left[j] + w_lo * (right[j] - left[j]);
            let y_hi = left[j] + w_hi * (right[j] - left[j]);
            sum[j] += 0.5 * (y_lo + y_hi) * (hi - lo);
        }
    }
}

/// ∫_a^b h dt for a held boolean `h` (true = 1): the time `h` is true within `[a, b]`.
pub(crate) fn integrate_held(t: &[f64], h: &[bool], a: f64, b: f64) -> f64 {
    // The intervals where `h` is false add +0 (the sum, ≥ +0, is the same to the bit) or are
    // passed over: a valve is closed most of a cycle.
    sum_split(
        t,
        a,
        b,
        |i, lo, hi| on_time(h, i, lo, hi),
        |inner, mut sum| {
            for ((t0, t1), (on, _)) in pairs(t, h, inner) {
                if on {
                    sum += t1 - t0;
                }
            }
            sum
        },
    )
}

/// The window integrals of a record's indicators, each as its own function gives it.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct WindowIntegrals {
    /// [`integrate_linear`] of the tank pressure.
    pub tank: f64,
    /// [`integrate_linear`] of the pump power, where one was given.
    pub pump: Option<f64>,
    /// [`integrate_held_f64`] of the valves' power, where one was given.
    pub valve_power: Option<f64>,
    /// [`integrate_held`] of each command.
    pub energized: Vec<f64>,
}

/// Most commands [`window_integrals`] takes in its one pass (a bit each in a `u16`).
const WINDOW_COMMANDS: usize = 16;

/// [`integrate_linear`] of `tank` and of `pump`, [`integrate_held_f64`] of `valve_power` and
/// [`integrate_held`] of each of `held` over `[a, b]`, each to the bit, in one pass over the
/// middle run of [`split`]: each sum adds the same terms in the same order as alone, but the
/// sums' chains of additions (each waits for the one before) are in flight together rather
/// than one pass after another. The commands go first into a bit mask per sample, a pass
/// that vectorizes. A signal not given is integrated as the tank pressure and dropped, so
/// that every record takes the one pass. Beyond 16 commands, or for a window the general
/// rule must take, each function on its own.
pub(crate) fn window_integrals(
    t: &[f64],
    a: f64,
    b: f64,
    tank: &[f64],
    pump: Option<&[f64]>,
    valve_power: Option<&[f64]>,
    held: &[&[bool]],
) -> WindowIntegrals {
    let (pump_w, valve_w) = (pump.unwrap_or(tank), valve_power.unwrap_or(tank));
    let ([tank_int, pump_int], valve_int, energized) = held_and_linear(t, a, b, [tank, pump_w], valve_w, held);
    WindowIntegrals {
        tank: tank_int,
        pump: pump.map(|_| pump_int),
        valve_power: valve_power.map(|_| valve_int),
        energized,
    }
}

/// The sums of [`window_integrals`].
fn held_and_linear(
    t: &[f64],
    a: f64,
    b: f64,
    linear: [&[f64]; 2],
    held_f64: &[f64],
    held: &[&[bool]],
) -> ([f64; 2], f64, Vec<f64>) {
    let alone = || {
        (
            integrate_linear_many(t, a, b, |i| [linear[0][i], linear[1][i]]),
            integrate_held_f64(t, held_f64, a, b),
            held.iter().map(|h| integrate_held(t, h, a, b)).collect(),
        )
    };
    if t.len() < 2 || b <= a || held.len() > WINDOW_COMMANDS {
        return alone();
    }
    let Some([head, mid, tail]) = split(t, a, b) else {
        return alone();
    };
    let Some(first) = head.clone().chain(mid.clone()).chain(tail.clone()).next() else {
        return alone();
    };
    let n = t.len();
    let (y0, y1) = (&linear[0][..n], &linear[1][..n]);
    let (w, ts) = (&held_f64[..n], &t[..n]);
    let rects_over = |sum, i| edge(ts, a, b, sum, i, |i, lo, hi| rect(w, i, lo, hi));
    let on_over = |h: &[bool], sum, i| edge(ts, a, b, sum, i, |i, lo, hi| on_time(h, i, lo, hi));
    let mut lin = [0.0; 2];
    let mut left = [y0[first], y1[first]];
    for i in head.clone() {
        let right = [y0[i + 1], y1[i + 1]];
        add_trapezoids(&mut lin, &left, &right, ts, i, a, b);
        left = right;
    }
    let mut rects = head.clone().fold(0.0, rects_over);
    let mut on = [0.0; WINDOW_COMMANDS];
    for (s, h) in on.iter_mut().zip(held) {
        *s = head.clone().fold(0.0, |sum, i| on_over(h, sum, i));
    }
    let mut mask = vec![0u16; mid.len()];
    for (k, h) in held.iter().enumerate() {
        for (m, &x) in mask.iter_mut().zip(&h[mid.clone()]) {
            *m |= u16::from(x) << k;
        }
    }
    for (i, &m) in mid.clone().zip(&mask) {
        let dt = ts[i + 1] - ts[i];
        let right = [y0[i + 1], y1[i + 1]];
        for j in 0..2 {
            lin[j] += whole_trapezoid(left[j], right[j], dt);
        }
        left = right;
        rects += w[i] * dt;
        let mut bits = m;
        while bits != 0 {
            on[bits.trailing_zeros() as usize] += dt;
            bits &= bits - 1;
        }
    }
    for i in tail.clone() {
        let right = [y0[i + 1], y1[i + 1]];
        add_trapezoids(&mut lin, &left, &right, ts, i, a, b);
        left = right;
    }
    let rects = tail.clone().fold(rects, rects_over);
    let energized = on
        .iter()
        .zip(held)
        .map(|(&s, h)| tail.clone().fold(s, |sum, i| on_over(h, sum, i)))
        .collect();
    (lin, rects, energized)
}

/// ∫_a^b y dt for `y` held from its sample to the next (a quantity that follows held commands).
pub(crate) fn integrate_held_f64(t: &[f64], y: &[f64], a: f64, b: f64) -> f64 {
    sum_split(
        t,
        a,
        b,
        |i, lo, hi| rect(y, i, lo, hi),
        |inner, mut sum| {
            for ((t0, t1), (y0, _)) in pairs(t, y, inner) {
                sum += y0 * (t1 - t0);
            }
            sum
        },
    )
}

/// ∫_a^b h·y dt for a held boolean gate `h` times a linear signal `y`.
pub(crate) fn integrate_held_times_linear(t: &[f64], h: &[bool], y: &[f64], a: f64, b: f64) -> f64 {
    sum_over_segments(t, a, b, |i, lo, hi| {
        if h[i] {
            0.5 * (lerp_on(t, y, i, lo) + lerp_on(t, y, i, hi)) * (hi - lo)
        } else {
            0.0
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `n` uneven sample times: steps of `dt`, each moved by `wobble·sin(freq·i)`.
    fn uneven(n: usize, dt: f64, freq: f64, wobble: f64) -> Vec<f64> {
        (0..n)
            .map(|i| i as f64 * dt + (i as f64 * freq).sin() * wobble)
            .collect()
    }

    /// Without the divisions inside the window, the integral is the one with them, bit for
    /// bit: on uneven times, on partial windows, whole ones and windows beyond the samples;
    /// and so are the held integrals.
    #[test]
    fn the_trapezoids_without_divisions_are_the_ones_with_them() {
        let with_divisions = |t: &[f64], y: &[f64], a: f64, b: f64| {
            sum_over_segments(t, a, b, |i, lo, hi| {
                0.5 * (lerp_on(t, y, i, lo) + lerp_on(t, y, i, hi)) * (hi - lo)
            })
        };
        for amplitude in [0.001, 0.009] {
            let t: Vec<f64> = (0..400)
                .map(|i| (i as f64 * 0.37).sin() * amplitude + i as f64 * 0.013 - 1.0)
                .collect();
            // Neighbours far apart, so that y0 + (y1 − y0) is not always y1.
            let y: Vec<f64> = (0..400)
                .map(|i| (i as f64 * 7.1).cos() * 3.3e5 * (i % 3) as f64 + 0.37 * i as f64 + 1.1)
                .collect();
            for (a, b) in [(-0.5, 2.0), (t[3], t[300]), (-5.0, 9.0), (0.1, 0.1003), (t[10], 1.0)] {
                let (fast, slow) = (integrate_linear(&t, &y, a, b), with_divisions(&t, &y, a, b));
                assert_eq!(fast.to_bits(), slow.to_bits(), "[{a}, {b}]: {fast} vs {slow}");
                let [many] = integrate_linear_many(&t, a, b, |i| [y[i]]);
                assert_eq!(many.to_bits(), slow.to_bits(), "[{a}, {b}]");
                let h: Vec<bool> = (0..400).map(|i| (i / 7) % 3 == 0).collect();
                let held = sum_over_segments(&t, a, b, |i, lo, hi| if h[i] { hi - lo } else { 0.0 });
                assert_eq!(integrate_held(&t, &h, a, b).to_bits(), held.to_bits(), "[{a}, {b}]");
                let held = sum_over_segments(&t, a, b, |i, lo, hi| y[i] * (hi - lo));
                assert_eq!(integrate_held_f64(&t, &y, a, b).to_bits(), held.to_bits(), "[{a}, {b}]");
            }
        }
    }

    #[test]
    fn trapezoid_is_exact_for_a_ramp_on_a_partial_window() {
        let t = [0.0, 1.0, 2.0, 3.0];
        let y = [0.0, 1.0, 2.0, 3.0];
        // ∫_0.5^2.5 t dt = (2.5² − 0.5²)/2 = 3
        assert!((integrate_linear(&t, &y, 0.5, 2.5) - 3.0).abs() < 1e-12);
    }

    /// The fused integral is the single one, to the last bit, on a partial window of uneven
    /// samples (where `lerp_on` at an interval's right end is not exactly the sample).
    #[test]
    fn many_signals_at_once_equal_one_at_a_time_exactly() {
        let t = uneven(200, 0.013, 0.37, 0.1);
        let y1: Vec<f64> = t.iter().map(|x| (x * 7.1).cos() * 3.3e-4).collect();
        let y2: Vec<f64> = t.iter().map(|x| x.exp() - 1.7).collect();
        for (a, b) in [(0.1234, 2.01), (-1.0, 5.0), (0.5, 0.5004), (3.0, 1.0)] {
            let [i1, i2] = integrate_linear_many(&t, a, b, |i| [y1[i], y2[i]]);
            assert_eq!(i1.to_bits(), integrate_linear(&t, &y1, a, b).to_bits(), "[{a}, {b}]");
            assert_eq!(i2.to_bits(), integrate_linear(&t, &y2, a, b).to_bits(), "[{a}, {b}]");
        }
    }

    /// Passing over the intervals between zero samples changes no bit: signals that are zero
    /// together (of either sign, mixed) in runs of every length, one of them also zero alone
    /// (an exhaust's exergy at the atmosphere's pressure), on windows that cut runs; the
    /// samples passed over are not computed.
    #[test]
    fn passing_over_zero_runs_changes_no_bit() {
        let n = 600;
        let t = uneven(n, 1e-3, 0.37, 1e-4);
        // Runs of zeros 1, 2, 3, … samples long between runs of flow.
        let zero = |i: usize| ((i as f64).sqrt() as usize).is_multiple_of(2);
        let y: Vec<[f64; 3]> = (0..n)
            .map(|i| {
                if zero(i) {
                    let z = if i % 3 == 0 { -0.0 } else { 0.0 };
                    [z, -z, 0.0]
                } else {
                    let m = (i as f64 * 0.11).sin() * 2e-4;
                    [m * 3.3e4, if i % 5 == 0 { m * 0.0 } else { m * 1.1e4 }, m]
                }
            })
            .collect();
        for (a, b) in [
            (t[0], t[n - 1]),
            (t[5] + 1e-5, t[590] - 2e-5),
            (-1.0, 9.0),
            (t[37], t[38]),
        ] {
            let computed = std::cell::Cell::new(0);
            let sparse = integrate_linear_many_sparse(&t, a, b, zero, |i| {
                computed.set(computed.get() + 1);
                y[i]
            });
            let dense = integrate_linear_many(&t, a, b, |i| y[i]);
            for j in 0..3 {
                assert_eq!(sparse[j].to_bits(), dense[j].to_bits(), "[{a}, {b}] signal {j}");
                let single: Vec<f64> = y.iter().map(|v| v[j]).collect();
                assert_eq!(dense[j].to_bits(), integrate_linear(&t, &single, a, b).to_bits());
            }
            if b - a > 0.5 {
                assert!(computed.get() < n * 2 / 3, "{} samples computed", computed.get());
            }
        }
    }

    #[test]
    fn the_held_integral_is_the_segment_sum_to_the_bit() {
        let t = uneven(500, 1.3e-3, 0.7, 1e-4);
        let h: Vec<bool> = (0..500).map(|i| (i / 7) % 3 == 0).collect();
        for (a, b) in [(0.01234, 0.5), (-1.0, 9.0), (0.2, 0.2003)] {
            let plain = sum_over_segments(&t, a, b, |i, lo, hi| if h[i] { hi - lo } else { 0.0 });
            assert_eq!(integrate_held(&t, &h, a, b).to_bits(), plain.to_bits(), "[{a}, {b}]");
        }
    }

    /// The window's integrals in one pass are each function's own, to the bit: on uneven
    /// times, for windows inside, across and beyond the samples and cut inside an interval,
    /// for 0, 5 and 16 commands. An empty and a reversed window, a NaN bound and 17 commands
    /// (beyond the mask) are handed to the functions alone: for those the test checks only
    /// that they are (each function is held to the plain segment sum above).
    #[test]
    fn the_window_integrals_together_are_each_one_alone() {
        let n = 900;
        let t = uneven(n, 1.1e-3, 0.9, 2e-4);
        let p: Vec<f64> = (0..n).map(|i| 1.2e5 + 3e4 * (i as f64 * 0.031).sin()).collect();
        let pw: Vec<f64> = (0..n)
            .map(|i| if (i / 50) % 2 == 0 { 4.1 + 1e-3 * i as f64 } else { 0.0 })
            .collect();
        let vw: Vec<f64> = (0..n).map(|i| 0.5 * ((i / 37) % 4) as f64).collect();
        let commands: Vec<Vec<bool>> = (0..17)
            .map(|k| (0..n).map(|i| (i / (3 + k)) % (k % 4 + 2) == 0).collect())
            .collect();
        for count in [0, 5, 16, 17] {
            let hs: Vec<&[bool]> = commands[..count].iter().map(Vec::as_slice).collect();
            for (a, b) in [
                (0.01234, 0.5),
                (-1.0, 9.0),
                (t[7], t[800]),
                (0.2, 0.2003),
                (0.3, 0.3),
                (0.5, 0.2),
                (f64::NAN, 0.4),
                (0.1, f64::INFINITY),
            ] {
                let got = window_integrals(&t, a, b, &p, Some(&pw), Some(&vw), &hs);
                let bits = |x: f64| x.to_bits();
                assert_eq!(bits(got.tank), bits(integrate_linear(&t, &p, a, b)), "[{a}, {b}]");
                assert_eq!(
                    got.pump.map(bits),
                    Some(bits(integrate_linear(&t, &pw, a, b))),
                    "[{a}, {b}]"
                );
                assert_eq!(
                    got.valve_power.map(bits),
                    Some(bits(integrate_held_f64(&t, &vw, a, b))),
                    "[{a}, {b}]"
                );
                assert_eq!(got.energized.len(), count);
                for (h, x) in hs.iter().zip(&got.energized) {
                    assert_eq!(bits(*x), bits(integrate_held(&t, h, a, b)), "[{a}, {b}] of {count}");
                }
                // Without the powers: the same tank pressure and commands, no power.
                let bare = window_integrals(&t, a, b, &p, None, None, &hs);
                assert_eq!(
                    (bits(bare.tank), bare.pump, bare.valve_power),
                    (bits(got.tank), None, None)
                );
                assert_eq!(bare.energized, got.energized);
                if (a, b) == (0.01234, 0.5) && count == 5 {
                    assert!(
                        got.energized.iter().all(|x| *x > 0.03) && got.pump > Some(0.5),
                        "{got:?}"
                    );
                }
            }
        }
    }

    #[test]
    fn held_boolean_counts_time_from_its_sample_to_the_next() {
        let t = [0.0, 1.0, 2.0, 3.0];
        let h = [true, false, true, false];
        assert!((integrate_held(&t, &h, 0.0, 3.0) - 2.0).abs() < 1e-12);
        assert!((integrate_held(&t, &h, 0.5, 2.25) - 0.75).abs() < 1e-12);
    }
}
