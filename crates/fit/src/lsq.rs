//! Linear least squares and fit-quality statistics.
//!
//! The design matrix of a 600k-sample log never exists: rows are folded one at a time into the
//! triangular factor `R` by Givens rotations (O(k²) per row, O(k²) memory), which keeps the
//! conditioning of QR instead of squaring it as the normal equations would.

use crate::error::FitError;

/// Incremental QR least squares for `k` unknowns.
#[derive(Debug, Clone)]
pub(crate) struct Lsq {
    k: usize,
    r: Vec<f64>,
    qtb: Vec<f64>,
    rows: usize,
}

impl Lsq {
    pub(crate) fn new(k: usize) -> Self {
        Self {
            k,
            r: vec![0.0; k * k],
            qtb: vec![0.0; k],
            rows: 0,
        }
    }

    /// Folds one equation `row · θ ≈ y` into the factor. `row` is used as scratch.
    pub(crate) fn add_row(&mut self, row: &mut [f64], mut y: f64) {
        let k = self.k;
        debug_assert_eq!(row.len(), k);
        self.rows += 1;
        for i in 0..k {
            let a = row[i];
            if a == 0.0 {
                continue;
            }
            let rii = self.r[i * k + i];
            let h = rii.hypot(a);
            let (c, s) = (rii / h, a / h);
            self.r[i * k + i] = h;
            for j in i + 1..k {
                let rij = self.r[i * k + j];
                let xj = row[j];
                self.r[i * k + j] = c * rij + s * xj;
                row[j] = c * xj - s * rij;
            }
            let qi = self.qtb[i];
            self.qtb[i] = c * qi + s * y;
            y = c * y - s * qi;
        }
    }

    /// Solves `R θ = Qᵀ y`; a diagonal of `R` tiny against the largest means rank deficiency.
    pub(crate) fn solve(&self, what: &'static str) -> Result<Vec<f64>, FitError> {
        let k = self.k;
        if self.rows < k {
            return Err(FitError::TooFewSamples {
                what,
                n: self.rows,
                min: k,
            });
        }
        let max_diag = (0..k).map(|i| self.r[i * k + i].abs()).fold(0.0, f64::max);
        let mut theta = vec![0.0; k];
        for i in (0..k).rev() {
            let rii = self.r[i * k + i];
            if !(rii.abs() > 1e-12 * max_diag) {
                return Err(FitError::Singular { what });
            }
            let s = self.qtb[i] - (i + 1..k).map(|j| self.r[i * k + j] * theta[j]).sum::<f64>();
            theta[i] = s / rii;
        }
        Ok(theta)
    }
}

/// Solves the small dense system `a x = b` (row-major `n×n`) by Gaussian elimination with
/// partial pivoting; `None` when singular.
pub(crate) fn solve_dense(mut a: Vec<f64>, mut b: Vec<f64>) -> Option<Vec<f64>> {
    let n = b.len();
    for col in 0..n {
        let pivot = (col..n).max_by(|&i, &j| a[i * n + col].abs().total_cmp(&a[j * n + col].abs()))?;
        if a[pivot * n + col].abs() < 1e-300 {
            return None;
        }
        if pivot != col {
            for j in 0..n {
                a.swap(pivot * n + j, col * n + j);
            }
            b.swap(pivot, col);
        }
        for i in col + 1..n {
            let f = a[i * n + col] / a[col * n + col];
            if f != 0.0 {
                for j in col..n {
                    a[i * n + j] -= f * a[col * n + j];
                }
                b[i] -= f * b[col];
            }
        }
    }
    let mut x = vec![0.0; n];
    for i in (0..n).rev() {
        let s: f64 = (i + 1..n).map(|j| a[i * n + j] * x[j]).sum();
        x[i] = (b[i] - s) / a[i * n + i];
    }
    x.iter().all(|v| v.is_finite()).then_some(x)
}

/// How well a fitted model reproduces its samples.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FitQuality {
    /// Coefficient of determination `1 − SS_res/SS_tot`.
    pub r_squared: f64,
    /// Root-mean-square residual, in the unit of the fitted quantity (kg/s, W or 1 for Γ).
    pub rms: f64,
    /// Number of samples the fit used.
    pub n_samples: usize,
}

/// Accumulates residual statistics in one pass (Welford for the variance of the data, so a large
/// mean does not cancel the spread).
#[derive(Debug, Default)]
pub(crate) struct QualityAcc {
    n: usize,
    mean: f64,
    m2: f64,
    ss_res: f64,
}

impl QualityAcc {
    pub(crate) fn push(&mut self, observed: f64, predicted: f64) {
        self.n += 1;
        let d = observed - self.mean;
        self.mean += d / self.n as f64;
        self.m2 += d * (observed - self.mean);
        let r = observed - predicted;
        self.ss_res += r * r;
    }

    pub(crate) fn finish(&self) -> FitQuality {
        let n = self.n.max(1) as f64;
        let r_squared = if self.m2 > 0.0 {
            1.0 - self.ss_res / self.m2
        } else {
            f64::NAN
        };
        FitQuality {
            r_squared,
            rms: (self.ss_res / n).sqrt(),
            n_samples: self.n,
        }
    }
}

/// Checks two paired inputs for equal length and finiteness.
pub(crate) fn check_pairs(
    what: &'static str,
    a_name: &'static str,
    a: &[f64],
    b_name: &'static str,
    b: &[f64],
) -> Result<(), FitError> {
    if a.len() != b.len() {
        return Err(FitError::LengthMismatch {
            what,
            a: a_name,
            len_a: a.len(),
            b: b_name,
            len_b: b.len(),
        });
    }
    for (name, v) in [(a_name, a), (b_name, b)] {
        if let Some((index, &value)) = v.iter().enumerate().find(|(_, x)| !x.is_finite()) {
            return Err(FitError::NonFinite {
                what,
                input: name,
                index,
                value,
            });
        }
    }
    Ok(())
}

/// Min and max of a slice (`(+inf, −inf)` when empty).
pub(crate) fn min_max(v: &[f64]) -> (f64, f64) {
    v.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &x| {
        (lo.min(x), hi.max(x))
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn givens_least_squares_recovers_an_exact_line() {
        let mut lsq = Lsq::new(2);
        for i in 0..50 {
            let x = i as f64 * 0.1;
            lsq.add_row(&mut [1.0, x], 2.0 - 3.0 * x);
        }
        let th = lsq.solve("line").unwrap();
        assert!((th[0] - 2.0).abs() < 1e-12 && (th[1] + 3.0).abs() < 1e-12);
    }

    #[test]
    fn collinear_columns_are_reported_singular() {
        let mut lsq = Lsq::new(2);
        for i in 0..10 {
            let x = i as f64;
            lsq.add_row(&mut [x, 2.0 * x], x);
        }
        assert!(matches!(lsq.solve("dup"), Err(FitError::Singular { .. })));
    }

    #[test]
    fn dense_solve_handles_a_zero_leading_pivot() {
        let x = solve_dense(vec![0.0, 1.0, 1.0, 0.0], vec![3.0, 4.0]).unwrap();
        assert_eq!(x, vec![4.0, 3.0]);
    }
}
