//! Savitzky–Golay smoothing and differentiation of a sampled trace (used for S36, S37, S39).
//!
//! Each output is the value or slope at a sample of the least-squares polynomial of degree
//! `order` through the `2·half_window + 1` samples around it; near the ends the window stays inside
//! the data and the evaluation point moves off-centre. Cost: O(n · window).
//!
//! The time axis need not be exactly uniform: `dy/dt` is computed as `(dy/di)/(dt/di)` with the
//! same filter applied to `y` and to `t` (chain rule on the sample index). For evenly spaced samples
//! `dt/di` is the step exactly, because the filter reproduces polynomials of its order.

use crate::error::FitError;
use crate::lsq::solve_dense;

/// Window and polynomial order of a Savitzky–Golay filter.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SgConfig {
    /// Samples on each side of the evaluation point (window length `2·half_window + 1`).
    pub half_window: usize,
    /// Degree of the local polynomial (≥ 1, below the window length).
    pub order: usize,
}

/// A Savitzky–Golay filter with its centred weights precomputed.
#[derive(Debug, Clone)]
pub struct SavitzkyGolay {
    config: SgConfig,
    centre_value: Vec<f64>,
    centre_slope: Vec<f64>,
}

impl SavitzkyGolay {
    /// Builds the filter; the order must be at least 1 (a slope is wanted) and below the window length.
    pub fn new(config: SgConfig) -> Result<Self, FitError> {
        let SgConfig { half_window, order } = config;
        // The end weights cost O(half_window² · order²) to build: cap the window at 4 s of 1 kHz data.
        if half_window == 0 || half_window > 2_000 {
            return Err(FitError::InvalidParameter {
                name: "half_window",
                value: half_window as f64,
                allowed: "1 ..= 2000 samples",
            });
        }
        if order == 0 || order > 10 || order > 2 * half_window {
            return Err(FitError::InvalidParameter {
                name: "order",
                value: order as f64,
                allowed: "1 ..= 10 and below the window length 2·half_window + 1",
            });
        }
        let (centre_value, centre_slope) = weights(config, half_window);
        Ok(Self {
            config,
            centre_value,
            centre_slope,
        })
    }

    /// The configuration.
    pub fn config(&self) -> SgConfig {
        self.config
    }

    /// Window length `2·half_window + 1`, the fewest samples the filter accepts.
    pub fn window_len(&self) -> usize {
        2 * self.config.half_window + 1
    }

    fn check_len(&self, n: usize) -> Result<(), FitError> {
        if n < self.window_len() {
            return Err(FitError::TooFewSamples {
                what: "Savitzky–Golay filter",
                n,
                min: self.window_len(),
            });
        }
        Ok(())
    }

    /// Smoothed values (degree-0 output of the local fit).
    pub fn smooth(&self, y: &[f64]) -> Result<Vec<f64>, FitError> {
        self.check_len(y.len())?;
        Ok(self.apply(y, Output::Value))
    }

    /// Slope per sample index, `dy/di`.
    pub fn slope_per_sample(&self, y: &[f64]) -> Result<Vec<f64>, FitError> {
        self.check_len(y.len())?;
        Ok(self.apply(y, Output::Slope))
    }

    /// Time derivative `dy/dt` of `y` sampled at strictly increasing times `t_s`.
    pub fn derivative(&self, t_s: &[f64], y: &[f64]) -> Result<Vec<f64>, FitError> {
        crate::lsq::check_pairs("Savitzky–Golay derivative", "t_s", t_s, "y", y)?;
        self.check_len(y.len())?;
        let dy = self.apply(y, Output::Slope);
        let dt = self.apply(t_s, Output::Slope);
        let mut out = dy;
        for (i, (o, d)) in out.iter_mut().zip(&dt).enumerate() {
            if !(*d > 0.0) {
                return Err(FitError::NonPhysical {
                    what: "Savitzky–Golay derivative",
                    detail: format!("time does not increase around sample {i} (dt/di = {d})"),
                });
            }
            *o /= d;
        }
        Ok(out)
    }

    fn apply(&self, y: &[f64], out: Output) -> Vec<f64> {
        let m = self.config.half_window;
        let n = y.len();
        let centre = match out {
            Output::Value => &self.centre_value,
            Output::Slope => &self.centre_slope,
        };
        let mut res = vec![0.0; n];
        for (i, r) in res.iter_mut().enumerate().take(n - m).skip(m) {
            *r = dot(centre, &y[i - m..=i + m]);
        }
        // Ends: the window is pinned to the data and the evaluation point slides off-centre.
        let w = 2 * m + 1;
        for e in 0..m {
            let (value, slope) = weights(self.config, e);
            let wts = match out {
                Output::Value => value,
                Output::Slope => slope,
            };
            res[e] = dot(&wts, &y[..w]);
            // Right end mirrors the left one: index reversed, slope sign flipped.
            let tail = &y[n - w..];
            let s: f64 = wts.iter().zip(tail.iter().rev()).map(|(a, b)| a * b).sum();
            res[n - 1 - e] = match out {
                Output::Value => s,
                Output::Slope => -s,
            };
        }
        res
    }
}

#[derive(Clone, Copy)]
enum Output {
    Value,
    Slope,
}

/// Dot product with eight independent partial sums: a single running sum is bound by the latency
/// of one float add per element, which made the 501-sample window 5× slower than it need be.
fn dot(a: &[f64], b: &[f64]) -> f64 {
    let (ca, cb) = (a.chunks_exact(8), b.chunks_exact(8));
    let tail: f64 = ca.remainder().iter().zip(cb.remainder()).map(|(x, y)| x * y).sum();
    let mut acc = [0.0; 8];
    for (x, y) in ca.zip(cb) {
        for k in 0..8 {
            acc[k] += x[k] * y[k];
        }
    }
    acc.iter().sum::<f64>() + tail
}

/// Value and slope (per index) weights of the local fit evaluated at window position `e`.
fn weights(config: SgConfig, e: usize) -> (Vec<f64>, Vec<f64>) {
    let SgConfig {
        half_window: m,
        order: k,
    } = config;
    let w = 2 * m + 1;
    let scale = m as f64;
    // Abscissae scaled to about [−2, 2] keep the Gram matrix well conditioned for wide windows.
    let z: Vec<f64> = (0..w).map(|j| (j as f64 - e as f64) / scale).collect();
    let q = k + 1;
    let mut gram = vec![0.0; q * q];
    for &zj in &z {
        let mut pow = vec![1.0; 2 * q - 1];
        for d in 1..pow.len() {
            pow[d] = pow[d - 1] * zj;
        }
        for a in 0..q {
            for b in 0..q {
                gram[a * q + b] += pow[a + b];
            }
        }
    }
    let coeff_row = |unit: usize| {
        let mut rhs = vec![0.0; q];
        rhs[unit] = 1.0;
        // The Gram matrix of distinct abscissae with q ≤ w is positive definite.
        let u = solve_dense(gram.clone(), rhs).unwrap_or_else(|| vec![0.0; q]);
        z.iter()
            .map(|&zj| {
                let mut p = 1.0;
                let mut s = 0.0;
                for ua in &u {
                    s += ua * p;
                    p *= zj;
                }
                s
            })
            .collect::<Vec<f64>>()
    };
    let value = coeff_row(0);
    let slope = coeff_row(1).into_iter().map(|c| c / scale).collect();
    (value, slope)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sg(m: usize, k: usize) -> SavitzkyGolay {
        SavitzkyGolay::new(SgConfig {
            half_window: m,
            order: k,
        })
        .unwrap()
    }

    #[test]
    fn derivative_of_a_cubic_is_exact_everywhere_including_the_ends() {
        let t: Vec<f64> = (0..200).map(|i| i as f64 * 1e-3).collect();
        let y: Vec<f64> = t
            .iter()
            .map(|t| 1.0 + 2.0 * t - 30.0 * t * t + 50.0 * t * t * t)
            .collect();
        let d = sg(12, 3).derivative(&t, &y).unwrap();
        for (t, d) in t.iter().zip(&d) {
            let exact = 2.0 - 60.0 * t + 150.0 * t * t;
            assert!((d - exact).abs() < 1e-8, "t={t}: {d} vs {exact}");
        }
    }

    #[test]
    fn uneven_sampling_is_handled_by_the_chain_rule() {
        // Slowly drifting clock: steps from 0.9 ms to 1.1 ms.
        let mut t = vec![0.0];
        for i in 1..500 {
            let last = t[i - 1];
            t.push(last + 0.9e-3 + 0.2e-3 * i as f64 / 500.0);
        }
        let y: Vec<f64> = t.iter().map(|t| 5.0 * t).collect();
        let d = sg(20, 2).derivative(&t, &y).unwrap();
        assert!(d.iter().all(|d| (d - 5.0).abs() < 1e-3), "{:?}", &d[..3]);
    }

    #[test]
    fn smoothing_reduces_white_noise_variance() {
        let mut state = 1u64;
        let y: Vec<f64> = (0..5000)
            .map(|_| {
                state = state
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                (state >> 11) as f64 / (1u64 << 53) as f64 - 0.5
            })
            .collect();
        let s = sg(25, 2).smooth(&y).unwrap();
        let var = |v: &[f64]| v.iter().map(|x| x * x).sum::<f64>() / v.len() as f64;
        assert!(var(&s[25..4975]) < 0.1 * var(&y));
    }

    #[test]
    fn rejects_an_order_that_the_window_cannot_carry() {
        assert!(
            SavitzkyGolay::new(SgConfig {
                half_window: 1,
                order: 3
            })
            .is_err()
        );
        assert!(
            SavitzkyGolay::new(SgConfig {
                half_window: 5,
                order: 0
            })
            .is_err()
        );
        assert!(sg(5, 2).smooth(&[1.0; 10]).is_err());
    }
}
