use serde::{Deserialize, Serialize};

use super::Flow;

/// Number of coefficients of a full bivariate quartic (S38 with the inner sum from i = 0).
pub const QUARTIC_TERMS: usize = 15;

/// Exponents `(i, k)` of `x^i y^k` in coefficient order:
/// `[a00, a01, a10, a02, a11, a20, a03, a12, a21, a30, a04, a13, a22, a31, a40]`.
pub const QUARTIC_EXPONENTS: [(i32, i32); QUARTIC_TERMS] = [
    (0, 0),
    (0, 1),
    (1, 0),
    (0, 2),
    (1, 1),
    (2, 0),
    (0, 3),
    (1, 2),
    (2, 1),
    (3, 0),
    (0, 4),
    (1, 3),
    (2, 2),
    (3, 1),
    (4, 0),
];

/// Pressure scale of the polynomial's variables: gauge pressure in units of 100 kPa keeps the
/// quartic's terms of similar size (a fit in Pa would span 20 orders of magnitude).
pub const QUARTIC_P_SCALE_PA: f64 = 1e5;

/// The data-driven flow function of S38, `f(x, y) = Σ a_ik x^i y^k` with `x`, `y` the gauge
/// upstream and downstream pressures over [`QUARTIC_P_SCALE_PA`], in kg/s.
///
/// A raw least-squares polynomial neither vanishes at `x = y` nor stays positive off its data
/// (docs/model.md §5). This type evaluates `Ψ(x, y) = max(0, f(x, y) − f(y, y))`: exactly zero at equal
/// pressures, unchanged for a fit made with that constraint (as `airloop-fit` makes them), and
/// flags evaluations outside the fitted domain.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Quartic {
    pub coefficients: [f64; QUARTIC_TERMS],
    /// Fitted domain of the gauge upstream pressure, Pa: `[min, max]`.
    pub p_high_range_pa: [f64; 2],
    /// Fitted domain of the gauge downstream pressure, Pa: `[min, max]`.
    pub p_low_range_pa: [f64; 2],
}

impl Quartic {
    #[inline]
    pub fn raw(&self, x: f64, y: f64) -> f64 {
        // Horner-free but exact enough: 15 terms of bounded size.
        let xp = [1.0, x, x * x, x * x * x, x * x * x * x];
        let yp = [1.0, y, y * y, y * y * y, y * y * y * y];
        let mut acc = 0.0;
        for (a, (i, k)) in self.coefficients.iter().zip(QUARTIC_EXPONENTS) {
            acc += a * xp[i as usize] * yp[k as usize];
        }
        acc
    }

    /// S38 made physical: `max(0, f(x, y) − f(y, y))`, from gauge pressures in Pa.
    #[inline]
    pub fn psi(&self, p_high_gauge_pa: f64, p_low_gauge_pa: f64) -> Flow {
        let x = p_high_gauge_pa / QUARTIC_P_SCALE_PA;
        let y = p_low_gauge_pa / QUARTIC_P_SCALE_PA;
        let q = (self.raw(x, y) - self.raw(y, y)).max(0.0);
        // A margin of 0.1 % of the span (at least 1 Pa): data that end at 0 kPa gauge should not
        // warn for a chamber a hair below atmosphere.
        let inside = |v: f64, r: [f64; 2]| {
            let tol = (1e-3 * (r[1] - r[0])).max(1.0);
            v >= r[0] - tol && v <= r[1] + tol
        };
        Flow {
            q_kg_s: q,
            out_of_domain: !(inside(p_high_gauge_pa, self.p_high_range_pa)
                && inside(p_low_gauge_pa, self.p_low_range_pa)),
        }
    }

    pub fn validate(&self) -> Result<(), String> {
        if let Some((i, a)) = self.coefficients.iter().enumerate().find(|(_, a)| !a.is_finite()) {
            return Err(format!("coefficient {i} = {a} must be finite"));
        }
        for (name, r) in [
            ("p_high_range", self.p_high_range_pa),
            ("p_low_range", self.p_low_range_pa),
        ] {
            if !(r[0].is_finite() && r[1].is_finite() && r[0] <= r[1]) {
                return Err(format!("{name} = [{}, {}] Pa must be an increasing pair", r[0], r[1]));
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quartic_vanishes_at_equal_pressures_and_is_never_negative() {
        // A deliberately bad raw fit: a constant offset and negative curvature.
        let mut a = [0.0; QUARTIC_TERMS];
        a[0] = 1e-5;
        a[2] = 2e-4; // x
        a[1] = -1.8e-4; // y
        a[5] = -3e-4; // x²
        let q = Quartic {
            coefficients: a,
            p_high_range_pa: [0.0, 130e3],
            p_low_range_pa: [0.0, 120e3],
        };
        for k in 0..50 {
            let p = k as f64 * 3e3;
            assert_eq!(q.psi(p, p).q_kg_s, 0.0);
            for j in 0..50 {
                assert!(q.psi(j as f64 * 4e3, p).q_kg_s >= 0.0);
            }
        }
        assert!(!q.psi(100e3, 50e3).out_of_domain);
        assert!(q.psi(200e3, 50e3).out_of_domain);
    }
}
