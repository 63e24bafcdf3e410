use serde::{Deserialize, Serialize};

/// ISO 6358 flow through a pneumatic component (EXTENSION): sonic conductance `C`
/// (m³/(s·Pa) at ANR), critical pressure ratio `b`, subsonic exponent `m`, and a laminar region
/// near ratio 1 where the flow falls linearly to zero.
///
/// With `r = p_low/p_high`:
/// - choked, `r ≤ b`: `Q = C ρ_n p_high`;
/// - subsonic, `b < r ≤ r_lam`: `Q = C ρ_n p_high [1 − ((r − b)/(1 − b))²]^m`;
/// - laminar, `r > r_lam`: `Q = Q(r_lam)·(1 − r)/(1 − r_lam)`.
///
/// The laminar region (INFERRED: ISO 6358 leaves it open; default `r_lam = 0.995`) makes `Q`
/// Lipschitz at `Δp = 0`: the bare subsonic branch has infinite slope there, which would make the
/// pressure equations infinitely stiff as two chambers equalize. It is continuous at `b` and at
/// `r_lam` by construction. Isothermal at 20 °C, so the `√(T0/T)` factor is 1.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Iso6358 {
    /// Sonic conductance, m³/(s·Pa) (ANR). 1 dm³/(s·bar) = 1e-8 m³/(s·Pa).
    pub c_m3_per_s_pa: f64,
    /// Critical pressure ratio.
    pub b: f64,
    /// Subsonic exponent (0.5 in ISO 6358-1).
    #[serde(default = "default_m")]
    pub m: f64,
    /// Pressure ratio above which the flow is laminar.
    #[serde(default = "default_r_lam")]
    pub r_lam: f64,
}

fn default_m() -> f64 {
    0.5
}
fn default_r_lam() -> f64 {
    0.995
}

impl Iso6358 {
    pub fn new(c_m3_per_s_pa: f64, b: f64) -> Self {
        Iso6358 {
            c_m3_per_s_pa,
            b,
            m: default_m(),
            r_lam: default_r_lam(),
        }
    }

    #[inline]
    fn subsonic_factor(&self, r: f64) -> f64 {
        let x = (r - self.b) / (1.0 - self.b);
        let base = 1.0 - x * x;
        if self.m == 0.5 { base.sqrt() } else { base.powf(self.m) }
    }

    /// Mass flow from `p_high` to `p_low` (absolute Pa), kg/s.
    #[inline]
    pub fn mass_flow(&self, p_high: f64, p_low: f64, rho_n: f64) -> f64 {
        if p_high <= 0.0 || p_low >= p_high {
            return 0.0;
        }
        let choked = self.c_m3_per_s_pa * rho_n * p_high;
        let r = (p_low / p_high).max(0.0);
        if r <= self.b {
            choked
        } else if r <= self.r_lam {
            choked * self.subsonic_factor(r)
        } else {
            choked * self.subsonic_factor(self.r_lam) * (1.0 - r) / (1.0 - self.r_lam)
        }
    }

    pub fn validate(&self) -> Result<(), String> {
        if !(self.c_m3_per_s_pa.is_finite() && self.c_m3_per_s_pa > 0.0) {
            return Err(format!("C = {} m³/(s·Pa) must be positive", self.c_m3_per_s_pa));
        }
        if !(0.0..1.0).contains(&self.b) {
            return Err(format!("b = {} must lie in [0, 1)", self.b));
        }
        if !(self.m.is_finite() && self.m > 0.0) {
            return Err(format!("m = {} must be positive", self.m));
        }
        if !(self.r_lam > self.b && self.r_lam < 1.0) {
            return Err(format!("r_lam = {} must lie in (b, 1) = ({}, 1)", self.r_lam, self.b));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const RHO: f64 = 1.20412;

    #[test]
    fn iso6358_is_choked_below_b_and_continuous_at_both_bounds() {
        let l = Iso6358::new(1.5e-9, 0.3);
        let ph = 200e3;
        assert_eq!(l.mass_flow(ph, 0.2 * ph, RHO), 1.5e-9 * RHO * ph);
        for r in [l.b, l.r_lam] {
            let below = l.mass_flow(ph, (r - 1e-12) * ph, RHO);
            let above = l.mass_flow(ph, (r + 1e-12) * ph, RHO);
            assert!((below - above).abs() < 1e-9 * below, "jump at r = {r}");
        }
        assert_eq!(l.mass_flow(ph, ph, RHO), 0.0);
        assert_eq!(l.mass_flow(ph, 1.1 * ph, RHO), 0.0);
    }

    #[test]
    fn iso6358_flow_falls_monotonically_with_downstream_pressure() {
        let l = Iso6358::new(1.5e-9, 0.3);
        let mut last = f64::INFINITY;
        for k in 0..=1000 {
            let q = l.mass_flow(200e3, 200e3 * k as f64 / 1000.0, RHO);
            assert!(q <= last && q >= 0.0);
            last = q;
        }
    }

    #[test]
    fn invalid_critical_ratio_is_rejected() {
        assert!(Iso6358::new(1e-9, 1.2).validate().unwrap_err().contains("b = 1.2"));
        assert!(
            Iso6358 {
                r_lam: 0.2,
                ..Iso6358::new(1e-9, 0.3)
            }
            .validate()
            .is_err()
        );
    }
}
