use serde::{Deserialize, Serialize};

use super::Flow;

/// A measured grid of full-open flows `Ψ(p_high, p_low)`, bilinear in gauge pressures, with
/// `Ψ(p, p) = 0` imposed as for the quartic (`Ψ(x, y) − Ψ(y, y)`, clamped at 0) and the grid's
/// box as its domain (outside it, the nearest edge value is used and flagged).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TabulatedPsi {
    /// Gauge upstream pressures, Pa, strictly increasing.
    pub p_high_pa: Vec<f64>,
    /// Gauge downstream pressures, Pa, strictly increasing.
    pub p_low_pa: Vec<f64>,
    /// Mass flows, kg/s, row-major: `q[i * p_low.len() + j]` at `(p_high[i], p_low[j])`.
    pub q_kg_s: Vec<f64>,
}

fn locate(grid: &[f64], v: f64) -> (usize, f64, bool) {
    let n = grid.len();
    if v <= grid[0] {
        return (0, 0.0, v < grid[0]);
    }
    if v >= grid[n - 1] {
        return (n - 2, 1.0, v > grid[n - 1]);
    }
    let i = grid.partition_point(|g| *g <= v) - 1;
    (i, (v - grid[i]) / (grid[i + 1] - grid[i]), false)
}

impl TabulatedPsi {
    fn raw(&self, x: f64, y: f64) -> (f64, bool) {
        let nl = self.p_low_pa.len();
        let (i, tx, ox) = locate(&self.p_high_pa, x);
        let (j, ty, oy) = locate(&self.p_low_pa, y);
        let q = |a: usize, b: usize| self.q_kg_s[a * nl + b];
        let v = (1.0 - tx) * ((1.0 - ty) * q(i, j) + ty * q(i, j + 1))
            + tx * ((1.0 - ty) * q(i + 1, j) + ty * q(i + 1, j + 1));
        (v, ox || oy)
    }

    pub fn psi(&self, p_high_gauge_pa: f64, p_low_gauge_pa: f64) -> Flow {
        let (f, out) = self.raw(p_high_gauge_pa, p_low_gauge_pa);
        let (d, _) = self.raw(p_low_gauge_pa, p_low_gauge_pa);
        Flow {
            q_kg_s: (f - d).max(0.0),
            out_of_domain: out,
        }
    }

    pub fn validate(&self) -> Result<(), String> {
        for (name, g) in [("p_high", &self.p_high_pa), ("p_low", &self.p_low_pa)] {
            if g.len() < 2 {
                return Err(format!("{name} grid needs at least 2 pressures"));
            }
            if let Some(w) = g.windows(2).find(|w| !(w[1] > w[0])) {
                return Err(format!("{name} grid must increase strictly ({} then {})", w[0], w[1]));
            }
        }
        let need = self.p_high_pa.len() * self.p_low_pa.len();
        if self.q_kg_s.len() != need {
            return Err(format!("q has {} values; the grid needs {need}", self.q_kg_s.len()));
        }
        if let Some(q) = self.q_kg_s.iter().find(|q| !q.is_finite()) {
            return Err(format!("q value {q} must be finite"));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tabulated_psi_interpolates_and_vanishes_on_the_diagonal() {
        // Ψ = 1e-9·(x − y) sampled on a grid is reproduced exactly by bilinear interpolation.
        let g: Vec<f64> = (0..6).map(|i| i as f64 * 20e3).collect();
        let q: Vec<f64> = g
            .iter()
            .flat_map(|x| g.iter().map(move |y| 1e-9 * (x - y).max(0.0)))
            .collect();
        let t = TabulatedPsi {
            p_high_pa: g.clone(),
            p_low_pa: g,
            q_kg_s: q,
        };
        t.validate().unwrap();
        assert!((t.psi(70e3, 40e3).q_kg_s - 3e-5).abs() < 1e-15);
        assert_eq!(t.psi(55e3, 55e3).q_kg_s, 0.0);
        assert!(t.psi(150e3, 0.0).out_of_domain);
    }
}
