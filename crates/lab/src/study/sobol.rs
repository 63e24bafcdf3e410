//! Variance-based global sensitivity: Sobol' first-order and total indices.
//!
//! The design is Saltelli's (Saltelli et al. 2010, "Variance based sensitivity analysis of
//! model output. Design and estimator for the total sensitivity index", Comput. Phys. Commun.
//! 181, 259–270): two N × d matrices A and B from one 2d-dimensional quasi-random Sobol'
//! sequence (Owen-scrambled and seeded, `sobol_burley`), and for every parameter i the matrix
//! A_B^(i): A with its column i taken from B. That is N·(d + 2) model evaluations. With f
//! centred on the mean of A ∪ B and V = Var(f) over A ∪ B, the estimators are (their Table 2):
//! - first order S_i = (1/N) Σ_j f(B)_j (f(A_B^(i))_j − f(A)_j) / V  (Saltelli 2010, (b));
//! - total ST_i = (1/2N) Σ_j (f(A)_j − f(A_B^(i))_j)² / V  (Jansen 1999, (f)).
//!
//! Confidence intervals are bootstrap percentile intervals over the N base samples (each
//! resample keeps a base sample's A, B and A_B rows together), seeded, so a study repeats
//! exactly. The bootstrap treats the base samples as independent, which a scrambled Sobol'
//! design's are not (its error shrinks faster than 1/√N): on Ishigami at N = 2^13, over 40
//! seeds none of the 240 intervals of S1 and ST missed the exact index, and every estimate was
//! within 0.02 of it. Read the intervals as conservative.
//!
//! A base sample any of whose d + 2 points failed is left out of every estimator, and the
//! number left out is part of the result: never dropped silently.

use super::space::{Param, Prior};

/// The most dimensions of the scrambled sequence (`sobol_burley::NUM_DIMENSIONS` = 256): a
/// Saltelli design needs 2d of them.
pub const MAX_PARAMS: usize = (sobol_burley::NUM_DIMENSIONS / 2) as usize;
/// The longest sequence `sobol_burley` gives, 2^16 base samples.
pub const MAX_SAMPLES: usize = 1 << 16;
/// Coverage of the bootstrap intervals.
pub const CI_LEVEL: f64 = 0.95;

/// A Saltelli design over the unit cube `[0, 1)^d`: rows in blocks of d + 2 per base sample j
/// (A_j, B_j, then A_B^(i)_j for i = 0..d), so a failed block is one base sample.
#[derive(Clone, Debug)]
pub struct SaltelliDesign {
    pub params: usize,
    pub samples: usize,
    pub seed: u32,
    /// `samples · (params + 2)` rows of `params` values in [0, 1).
    pub unit: Vec<Vec<f64>>,
}

impl SaltelliDesign {
    /// The design of `samples` base samples of `params` parameters; `seed` chooses the
    /// scrambling. Refuses sizes the sequence does not have.
    pub fn new(params: usize, samples: usize, seed: u32) -> Result<SaltelliDesign, String> {
        if params == 0 {
            return Err("a Sobol' study needs at least one varied parameter".into());
        }
        if params > MAX_PARAMS {
            return Err(format!(
                "{params} parameters: a Sobol' design takes at most {MAX_PARAMS} (its sequence has {} dimensions); use Morris screening for more",
                sobol_burley::NUM_DIMENSIONS
            ));
        }
        if !(4..=MAX_SAMPLES).contains(&samples) {
            return Err(format!(
                "--samples {samples}: a Sobol' design takes 4 to {MAX_SAMPLES} base samples (a power of two keeps the sequence balanced)"
            ));
        }
        let d = params;
        let point = |j: usize, first_dim: usize| -> Vec<f64> {
            (0..d)
                .map(|i| sobol_burley::sample(j as u32, (first_dim + i) as u32, seed) as f64)
                .collect()
        };
        let mut unit = Vec::with_capacity(samples * (d + 2));
        for j in 0..samples {
            let a = point(j, 0);
            let b = point(j, d);
            let ab: Vec<Vec<f64>> = (0..d)
                .map(|i| {
                    let mut x = a.clone();
                    x[i] = b[i];
                    x
                })
                .collect();
            unit.push(a);
            unit.push(b);
            unit.extend(ab);
        }
        Ok(SaltelliDesign {
            params,
            samples,
            seed,
            unit,
        })
    }

    /// Model evaluations the design needs for `params` and `samples`: N·(d + 2), `None` on
    /// overflow.
    pub fn points_for(params: usize, samples: usize) -> Option<usize> {
        samples.checked_mul(params.checked_add(2)?)
    }
}

/// The value of `param` at unit coordinate `u ∈ [0, 1)`: its range or choice list
/// ([`Param::from_unit`]), or for a normal prior the quantile `u` (the inverse CDF). A
/// coordinate of 0 is moved half a step of the sequence's 2^-24 grid inward, where a normal
/// quantile is finite.
pub fn value_at(param: &Param, u: f64) -> Option<f64> {
    match &param.prior {
        Prior::Normal { mean, sd } => {
            if !(0.0..1.0).contains(&u) {
                return None;
            }
            let u = (u * GRID).floor() / GRID + 0.5 / GRID;
            Some(mean + sd * inverse_normal_cdf(u))
        }
        _ => param.from_unit(u),
    }
}

/// The points of a design: each of its unit-cube points mapped through the parameters' priors
/// ([`value_at`]); an error names the parameter and the coordinate without a value.
pub fn points_at(params: &[Param], unit: &[Vec<f64>]) -> Result<Vec<Vec<f64>>, String> {
    unit.iter()
        .map(|u| {
            params
                .iter()
                .zip(u)
                .map(|(p, &u)| value_at(p, u).ok_or_else(|| format!("{}: no value at unit {u}", p.name)))
                .collect()
        })
        .collect()
}

/// Resolution of `sobol_burley`'s f32 coordinates.
const GRID: f64 = (1u64 << 24) as f64;

/// Φ⁻¹(p) of the standard normal for p in (0, 1) (statrs).
pub fn inverse_normal_cdf(p: f64) -> f64 {
    use statrs::distribution::{ContinuousCDF, Normal};
    Normal::standard().inverse_cdf(p)
}

/// One index with its bootstrap interval.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct Estimate {
    pub value: f64,
    /// Lower end of the [`CI_LEVEL`] bootstrap percentile interval.
    pub lo: f64,
    pub hi: f64,
}

/// The indices of one output.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Indices {
    /// First order S_i, one per parameter.
    pub first: Vec<Estimate>,
    /// Total ST_i, one per parameter.
    pub total: Vec<Estimate>,
    /// Mean and variance of the output over A ∪ B.
    pub mean: f64,
    pub variance: f64,
    /// Base samples used, and left out because one of their points failed.
    pub used: usize,
    pub excluded: usize,
    pub bootstrap: usize,
}

/// Point estimates over the base samples `idx` of a design's output blocks `y`.
fn estimate(y: &[Vec<f64>], idx: &[usize], d: usize) -> (Vec<f64>, Vec<f64>, f64, f64) {
    let n = idx.len() as f64;
    let mean = idx.iter().map(|&j| y[j][0] + y[j][1]).sum::<f64>() / (2.0 * n);
    let var = idx
        .iter()
        .map(|&j| (y[j][0] - mean).powi(2) + (y[j][1] - mean).powi(2))
        .sum::<f64>()
        / (2.0 * n);
    let mut s1 = vec![0.0; d];
    let mut st = vec![0.0; d];
    for &j in idx {
        let (fa, fb) = (y[j][0] - mean, y[j][1] - mean);
        for i in 0..d {
            let fab = y[j][2 + i] - mean;
            s1[i] += fb * (fab - fa);
            st[i] += (fa - fab) * (fa - fab);
        }
    }
    for i in 0..d {
        s1[i] /= n * var;
        st[i] /= 2.0 * n * var;
    }
    (s1, st, mean, var)
}

/// The percentile `q ∈ [0, 1]` of sorted `x`, linearly interpolated (Hyndman–Fan type 7).
pub fn percentile_sorted(x: &[f64], q: f64) -> f64 {
    if x.is_empty() {
        return f64::NAN;
    }
    let h = q.clamp(0.0, 1.0) * (x.len() - 1) as f64;
    let (lo, frac) = (h.floor() as usize, h.fract());
    if lo + 1 < x.len() {
        x[lo] + frac * (x[lo + 1] - x[lo])
    } else {
        x[lo]
    }
}

/// Sobol' indices of one output from its values `y` on `design`'s rows (`None`: the point
/// failed), with `bootstrap` resamples (seeded by `seed`) for the intervals.
pub fn analyze(design: &SaltelliDesign, y: &[Option<f64>], bootstrap: usize, seed: u64) -> Result<Indices, String> {
    let d = design.params;
    if y.len() != design.unit.len() {
        return Err(format!(
            "{} values for a design of {} points",
            y.len(),
            design.unit.len()
        ));
    }
    let blocks: Vec<Option<Vec<f64>>> = y
        .chunks(d + 2)
        .map(|b| b.iter().map(|v| v.filter(|v| v.is_finite())).collect())
        .collect();
    let excluded = blocks.iter().filter(|b| b.is_none()).count();
    let good: Vec<Vec<f64>> = blocks.into_iter().flatten().collect();
    if good.len() < 4 {
        return Err(format!(
            "only {} of {} base samples have all their points: too few for the indices",
            good.len(),
            design.samples
        ));
    }
    let all: Vec<usize> = (0..good.len()).collect();
    let (s1, st, mean, variance) = estimate(&good, &all, d);
    if !(variance > 0.0) {
        return Err(format!(
            "the output does not vary over the design (variance {variance:e}, mean {mean}): no parameter moves it"
        ));
    }
    let mut rng = oorandom::Rand64::new(u128::from(seed));
    let mut boot_s1: Vec<Vec<f64>> = vec![Vec::with_capacity(bootstrap); d];
    let mut boot_st: Vec<Vec<f64>> = vec![Vec::with_capacity(bootstrap); d];
    let mut idx = vec![0usize; good.len()];
    for _ in 0..bootstrap {
        for k in idx.iter_mut() {
            *k = rng.rand_range(0..good.len() as u64) as usize;
        }
        let (b1, bt, _, v) = estimate(&good, &idx, d);
        if v > 0.0 {
            for i in 0..d {
                boot_s1[i].push(b1[i]);
                boot_st[i].push(bt[i]);
            }
        }
    }
    let interval = |point: f64, mut b: Vec<f64>| {
        b.sort_by(f64::total_cmp);
        let tail = (1.0 - CI_LEVEL) / 2.0;
        Estimate {
            value: point,
            lo: percentile_sorted(&b, tail),
            hi: percentile_sorted(&b, 1.0 - tail),
        }
    };
    Ok(Indices {
        first: s1.iter().zip(boot_s1).map(|(&v, b)| interval(v, b)).collect(),
        total: st.iter().zip(boot_st).map(|(&v, b)| interval(v, b)).collect(),
        mean,
        variance,
        used: good.len(),
        excluded,
        bootstrap,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    use std::f64::consts::PI;

    /// Ishigami & Homma (1990) with a = 7, b = 0.1 on [−π, π]³.
    fn ishigami(x: &[f64]) -> f64 {
        let [x1, x2, x3] = [x[0], x[1], x[2]].map(|u| -PI + 2.0 * PI * u);
        x1.sin() + 7.0 * x2.sin().powi(2) + 0.1 * x3.powi(4) * x1.sin()
    }

    /// The analytic indices (e.g. Saltelli et al. 2008, Global Sensitivity Analysis: The
    /// Primer; V = a²/8 + bπ⁴/5 + b²π⁸/18 + 1/2).
    fn ishigami_exact() -> ([f64; 3], [f64; 3]) {
        let (a, b) = (7.0f64, 0.1f64);
        let v1 = 0.5 * (1.0 + b * PI.powi(4) / 5.0).powi(2);
        let v2 = a * a / 8.0;
        let v13 = b * b * PI.powi(8) * (1.0 / 18.0 - 1.0 / 50.0);
        let v = v1 + v2 + v13;
        ([v1 / v, v2 / v, 0.0], [(v1 + v13) / v, v2 / v, v13 / v])
    }

    #[test]
    fn the_analytic_ishigami_indices_are_the_published_ones() {
        let (s1, st) = ishigami_exact();
        for (got, want) in s1.iter().chain(&st).zip([0.3139, 0.4424, 0.0, 0.5576, 0.4424, 0.2437]) {
            assert!((got - want).abs() < 5e-5, "{got} vs {want}");
        }
    }

    #[test]
    fn the_estimators_recover_the_ishigami_indices_within_their_intervals_and_0_02() {
        let design = SaltelliDesign::new(3, 1 << 13, 7).unwrap();
        assert_eq!(design.unit.len(), (1 << 13) * 5);
        let y: Vec<Option<f64>> = design.unit.iter().map(|x| Some(ishigami(x))).collect();
        let r = analyze(&design, &y, 500, 1).unwrap();
        let (s1, st) = ishigami_exact();
        for (what, est, exact) in [("S1", &r.first, s1), ("ST", &r.total, st)] {
            for i in 0..3 {
                let e = est[i];
                eprintln!(
                    "{what}{}: {:.4} [{:.4}, {:.4}], exact {:.4}",
                    i + 1,
                    e.value,
                    e.lo,
                    e.hi,
                    exact[i]
                );
                assert!(
                    (e.value - exact[i]).abs() < 0.02,
                    "{what}{}: {} vs {}",
                    i + 1,
                    e.value,
                    exact[i]
                );
                assert!(
                    e.lo <= exact[i] && exact[i] <= e.hi,
                    "{what}{}: {} outside [{}, {}]",
                    i + 1,
                    exact[i],
                    e.lo,
                    e.hi
                );
                // A 95 % interval at N = 2^13 is a few hundredths wide, not a blanket.
                assert!(e.hi - e.lo < 0.1, "{what}{}: [{}, {}]", i + 1, e.lo, e.hi);
            }
        }
        assert_eq!((r.used, r.excluded), (1 << 13, 0));
    }

    #[test]
    fn a_failed_point_removes_its_base_sample_and_is_counted() {
        let design = SaltelliDesign::new(3, 256, 3).unwrap();
        let mut y: Vec<Option<f64>> = design.unit.iter().map(|x| Some(ishigami(x))).collect();
        // Fail an A_B point of sample 10 and the A point of sample 20.
        y[10 * 5 + 3] = None;
        y[20 * 5] = Some(f64::NAN);
        let r = analyze(&design, &y, 50, 1).unwrap();
        assert_eq!((r.used, r.excluded), (254, 2));
        let all_failed = vec![None; design.unit.len()];
        assert!(analyze(&design, &all_failed, 10, 1).unwrap_err().contains("too few"));
    }

    #[test]
    fn the_design_is_seeded_and_blocks_share_a_and_b() {
        let a = SaltelliDesign::new(2, 8, 1).unwrap();
        let b = SaltelliDesign::new(2, 8, 1).unwrap();
        let c = SaltelliDesign::new(2, 8, 2).unwrap();
        assert_eq!(a.unit, b.unit);
        assert_ne!(a.unit, c.unit);
        for blk in a.unit.chunks(4) {
            let (pa, pb) = (&blk[0], &blk[1]);
            assert_eq!(blk[2], vec![pb[0], pa[1]]);
            assert_eq!(blk[3], vec![pa[0], pb[1]]);
        }
        assert!(SaltelliDesign::new(129, 8, 1).unwrap_err().contains("Morris"));
        assert!(SaltelliDesign::new(2, 2, 1).unwrap_err().contains("--samples 2"));
    }

    #[test]
    fn a_constant_output_is_an_error_not_nan_indices() {
        let design = SaltelliDesign::new(2, 16, 1).unwrap();
        let y = vec![Some(1.0); design.unit.len()];
        assert!(analyze(&design, &y, 10, 1).unwrap_err().contains("does not vary"));
    }

    #[test]
    fn a_normal_prior_maps_the_unit_interval_to_its_quantiles() {
        let p = Param {
            name: "x".into(),
            path: "x".into(),
            dimension: None,
            absolute: false,
            prior: Prior::Normal { mean: 2.0, sd: 0.5 },
        };
        assert!((value_at(&p, 0.5).unwrap() - 2.0).abs() < 1e-6);
        // Φ⁻¹(0.975) = 1.959964 (standard tables).
        assert!((value_at(&p, 0.975).unwrap() - (2.0 + 0.5 * 1.959964)).abs() < 1e-5);
        assert!(value_at(&p, 0.0).unwrap().is_finite());
        assert!(value_at(&p, 1.0).is_none());
        // A design's points, coordinate by coordinate; a coordinate without a value is an
        // error naming its parameter.
        let q = Param {
            name: "y".into(),
            prior: Prior::Normal { mean: -1.0, sd: 2.0 },
            ..p.clone()
        };
        let pts = points_at(&[p.clone(), q.clone()], &[vec![0.5, 0.5], vec![0.975, 0.5]]).unwrap();
        assert!((pts[0][0] - 2.0).abs() < 1e-6 && (pts[0][1] + 1.0).abs() < 1e-6);
        assert_eq!(pts[1][0], value_at(&p, 0.975).unwrap());
        let e = points_at(&[p, q], &[vec![0.5, 1.0]]).unwrap_err();
        assert!(e.starts_with("y: no value at unit 1"), "{e}");
    }
}
