use std::f64::consts::PI;

use serde::{Deserialize, Serialize};

use super::{Bending, GeometricLimit, positive};

/// `n ≥ 3` equal bellows tubes equally spaced at `α_i = (i−1)·2π/n` around a central axis of
/// constant length; `n = 3` is the Triple Bellows (Supplementary Note 3).
///
/// Closed form (docs/model.md §4, checked against a numeric solve of S34 in the tests): with gauge
/// pressures `p'_i`, `A = Σ p'_i cos α_i`, `B = Σ p'_i sin α_i`, the bending direction is
/// `φ = atan2(B, −A)`, the angle `θ = π r² s √(A²+B²) / (k (n s²/2 + n r²))`, and
/// `V_i = π r² L + c_n Σ_j p'_j cos(α_i − α_j)`, `c_n = 2 π² r⁴ s² / (n k (s² + 2 r²))`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Bundle {
    /// Number of tubes (≥ 3).
    pub n: usize,
    pub r_m: f64,
    pub s_m: f64,
    pub l_m: f64,
    pub k_n_per_m: f64,
}

/// Largest bundle the fixed-size scratch of [`Bundle::evaluate`] supports.
pub const MAX_TUBES: usize = 16;

impl Bundle {
    /// The Triple Bellows (S29–S34).
    pub fn triple(r_m: f64, s_m: f64, l_m: f64, k_n_per_m: f64) -> Self {
        Bundle {
            n: 3,
            r_m,
            s_m,
            l_m,
            k_n_per_m,
        }
    }

    fn alpha(&self, i: usize) -> f64 {
        i as f64 * 2.0 * PI / self.n as f64
    }

    pub fn rest_volume_m3(&self) -> f64 {
        PI * self.r_m * self.r_m * self.l_m
    }

    /// `c_n = 2 π² r⁴ s² / (n k (s² + 2 r²))`, m³/Pa (for n = 3 the `c3` of docs/model.md §4).
    pub fn c_n(&self) -> f64 {
        let (r, s) = (self.r_m, self.s_m);
        2.0 * PI * PI * r.powi(4) * s * s / (self.n as f64 * self.k_n_per_m * (s * s + 2.0 * r * r))
    }

    /// Bending angle and direction from the closed form.
    pub fn bending(&self, p_abs_pa: &[f64], p_atm_pa: f64) -> Bending {
        let (a, b) = self.moments(p_abs_pa, p_atm_pa);
        let (r, s, n) = (self.r_m, self.s_m, self.n as f64);
        let theta = PI * r * r * s * a.hypot(b) / (self.k_n_per_m * (n * s * s / 2.0 + n * r * r));
        Bending {
            theta_rad: theta,
            phi_rad: b.atan2(-a),
        }
    }

    fn moments(&self, p: &[f64], p_atm: f64) -> (f64, f64) {
        let mut a = 0.0;
        let mut b = 0.0;
        for (i, pi) in p.iter().enumerate().take(self.n) {
            let g = pi - p_atm;
            a += g * self.alpha(i).cos();
            b += g * self.alpha(i).sin();
        }
        (a, b)
    }

    pub fn evaluate(&self, p: &[f64], v: &mut [f64], jac: &mut [f64]) -> Result<(), GeometricLimit> {
        // Gauge pressures enter only through differences (Σ_j cos(α_i − α_j) = 0), so the
        // atmosphere can be taken as any reference: use p as is.
        let bend = self.bending(p, 0.0);
        let limit = self.l_m / self.s_m;
        if bend.theta_rad >= limit {
            return Err(GeometricLimit::BendingBeyondGeometry {
                theta_rad: bend.theta_rad,
                limit_rad: limit,
            });
        }
        let c = self.c_n();
        let v0 = self.rest_volume_m3();
        let n = self.n;
        for i in 0..n {
            let mut acc = 0.0;
            for j in 0..n {
                let cij = c * (self.alpha(i) - self.alpha(j)).cos();
                jac[i * n + j] = cij;
                acc += cij * p[j];
            }
            v[i] = v0 + acc;
        }
        Ok(())
    }

    pub fn validate(&self) -> Result<(), String> {
        if !(3..=MAX_TUBES).contains(&self.n) {
            return Err(format!(
                "n = {} tubes: a bundle needs 3 to {MAX_TUBES} (two tubes: use double_bellows)",
                self.n
            ));
        }
        positive("r", self.r_m)?;
        positive("s", self.s_m)?;
        positive("L", self.l_m)?;
        positive("k", self.k_n_per_m)
    }
}

/// The force and moment balance S34 of the Triple Bellows written term by term (S20–S24,
/// S29–S33), solved numerically for the bending angle θ and direction φ, and the chamber
/// volumes S33 that follow. Independent of the closed form, which the tests check against it.
///
/// For a fixed φ the axis-b balance is linear in θ; substituting it into the axis-r balance
/// leaves one equation in φ, bracketed on a grid and refined by bisection.
pub fn triple_bellows_equilibrium_numeric(m: &Bundle, p_gauge_pa: [f64; 3]) -> (Bending, [f64; 3]) {
    let (r, s, l, k) = (m.r_m, m.s_m, m.l_m, m.k_n_per_m);
    // Residuals of S34 for given θ and φ.
    let residuals = |theta: f64, phi: f64| -> (f64, f64) {
        let mut eq_b = 0.0;
        let mut eq_r = 0.0;
        for (i, pg) in p_gauge_pa.iter().enumerate() {
            let phi_i = phi + i as f64 * 2.0 * PI / 3.0; // S29
            let s_i = s * phi_i.cos(); // S31
            let big_r = l / theta; // S17
            let l_i = (big_r - s_i) * theta; // S30, S32
            let f_p = PI * r * r * pg; // S20
            let f_i = k * (l_i - l); // S21
            let f1 = 0.5 * (f_i + k * r * theta); // S22
            let f2 = 0.5 * (f_i - k * r * theta); // S23
            let m_i = (f1 - f2) * r; // S24
            eq_b += (f_p - f_i) * s_i + m_i;
            eq_r += (f_p - f_i) * s * phi_i.sin();
        }
        (eq_b, eq_r)
    };
    // eq_b is affine in θ (L_i = L − s_i θ, M_i = k r² θ): two evaluations give it exactly.
    let theta_of = |phi: f64| -> f64 {
        let (b1, _) = residuals(1.0, phi);
        let (b2, _) = residuals(2.0, phi);
        let slope = b2 - b1;
        -(b1 - slope) / slope
    };
    let g = |phi: f64| residuals(theta_of(phi).max(1e-12), phi).1;
    let all_equal = p_gauge_pa.iter().all(|p| (p - p_gauge_pa[0]).abs() < 1e-9);
    let (theta, phi) = if all_equal {
        (0.0, 0.0)
    } else {
        let steps = 360;
        let mut best: Option<(f64, f64)> = None;
        for i in 0..steps {
            let (mut lo, mut hi) = (
                i as f64 * 2.0 * PI / steps as f64,
                (i + 1) as f64 * 2.0 * PI / steps as f64,
            );
            let (glo, ghi) = (g(lo), g(hi));
            if glo == 0.0 || glo.signum() != ghi.signum() {
                for _ in 0..80 {
                    let mid = 0.5 * (lo + hi);
                    if g(lo).signum() == g(mid).signum() {
                        lo = mid;
                    } else {
                        hi = mid;
                    }
                }
                let phi = 0.5 * (lo + hi);
                let theta = theta_of(phi);
                // Of the two roots (φ and φ + π) the physical one bends with θ ≥ 0.
                if theta >= 0.0 && best.is_none_or(|(t, _)| theta > t) {
                    best = Some((theta, phi));
                }
            }
        }
        best.unwrap_or((0.0, 0.0))
    };
    let mut v = [0.0; 3];
    for (i, vi) in v.iter_mut().enumerate() {
        let phi_i = phi + i as f64 * 2.0 * PI / 3.0;
        // S33: V_i = π θ (R − s cos φ_i) r² with R = L/θ.
        *vi = PI * r * r * (l - s * theta * phi_i.cos());
    }
    (
        Bending {
            theta_rad: theta,
            phi_rad: phi.rem_euclid(2.0 * PI),
        },
        v,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn triple() -> Bundle {
        Bundle::triple(7.35e-3, 10e-3, 0.150, 400.0)
    }

    #[test]
    fn triple_bellows_closed_form_equals_numeric_solve_of_s34() {
        let m = triple();
        let cases = [
            [75e3, 0.0, 0.0],
            [10e3, 75e3, 0.0],
            [30e3, 45e3, 70e3],
            [0.0, 5e3, 80e3],
            [60e3, 60e3, 10e3],
        ];
        for pg in cases {
            let (bend_num, v_num) = triple_bellows_equilibrium_numeric(&m, pg);
            let mut v = [0.0; 3];
            let mut j = [0.0; 9];
            let p_abs = pg.map(|g| g + 101_325.0);
            m.evaluate(&p_abs, &mut v, &mut j).unwrap();
            let bend = m.bending(&p_abs, 101_325.0);
            for i in 0..3 {
                assert!(
                    (v[i] - v_num[i]).abs() <= 1e-9 * v[i],
                    "case {pg:?} chamber {i}: {} vs {}",
                    v[i],
                    v_num[i]
                );
            }
            assert!(
                (bend.theta_rad - bend_num.theta_rad).abs() < 1e-9,
                "θ {pg:?}: {} vs {}",
                bend.theta_rad,
                bend_num.theta_rad
            );
            let dphi = (bend.phi_rad.rem_euclid(2.0 * PI) - bend_num.phi_rad).abs();
            assert!(
                dphi < 1e-6 || (dphi - 2.0 * PI).abs() < 1e-6,
                "φ {pg:?}: {} vs {}",
                bend.phi_rad,
                bend_num.phi_rad
            );
        }
    }

    #[test]
    fn bundle_total_volume_is_constant() {
        for n in 3..=6 {
            let m = Bundle { n, ..triple() };
            let mut v = vec![0.0; n];
            let mut j = vec![0.0; n * n];
            let p: Vec<f64> = (0..n).map(|i| 101_325.0 + 13e3 * i as f64).collect();
            m.evaluate(&p, &mut v, &mut j).unwrap();
            let total: f64 = v.iter().sum();
            assert!((total - n as f64 * m.rest_volume_m3()).abs() < 1e-15, "n = {n}");
        }
    }

    #[test]
    fn pressurized_tube_grows_and_bending_points_away_from_it() {
        let m = triple();
        let p = [101_325.0 + 75e3, 101_325.0, 101_325.0];
        let mut v = [0.0; 3];
        let mut j = [0.0; 9];
        m.evaluate(&p, &mut v, &mut j).unwrap();
        assert!(v[0] > m.rest_volume_m3() && v[1] < m.rest_volume_m3());
        // The centre of curvature lies opposite the inflated tube 0 (at α = 0): φ = π.
        let b = m.bending(&p, 101_325.0);
        assert!((b.phi_rad.abs() - PI).abs() < 1e-12);
    }
}
