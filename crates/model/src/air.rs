//! The gas: ideal, isothermal air (docs/model.md §2, assumptions i and ii).

use serde::{Deserialize, Serialize};

/// Standard atmosphere, Pa.
pub const P_ATM_PA: f64 = 101_325.0;
/// Isothermal temperature of the paper's experiments (20 °C), K.
pub const T_K: f64 = 293.15;
/// Specific gas constant of dry air, J/(kg·K).
pub const R_AIR: f64 = 287.05;
/// `ξ = R_s·T` of the default air, J/kg: S11's factor when `Q` is a mass flow (docs/model.md §2).
pub const XI: f64 = R_AIR * T_K;
/// Density at ANR normal conditions (20 °C, 101.325 kPa), kg/m³: a volumetric ANR flow `q`
/// (m³/s) is the mass flow `RHO_N·q`. [`Air::rho_normal`] of the default air.
pub const RHO_N: f64 = P_ATM_PA / (R_AIR * T_K);
/// 1 dm³/(s·bar) in m³/(s·Pa): the datasheet unit of the ISO 6358 sonic conductance C.
pub const DM3_PER_S_BAR: f64 = 1e-8;

/// Ambient conditions and gas constant.
///
/// Convention (docs/model.md §2): flows `Q` are **mass** flows in kg/s, so the seed's
/// `ξ = ρRT/M` becomes `R_s·T`. Volumetric flows given at the edges in L/min are ANR (normal)
/// flows at 20 °C and 101.325 kPa and convert to mass flow with [`Air::rho_normal`].
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Air {
    /// Atmospheric pressure, Pa (absolute).
    pub p_atm_pa: f64,
    /// Temperature of the air everywhere, K.
    pub t_k: f64,
    /// Specific gas constant, J/(kg·K).
    pub r_s: f64,
}

impl Default for Air {
    fn default() -> Self {
        Air {
            p_atm_pa: P_ATM_PA,
            t_k: T_K,
            r_s: R_AIR,
        }
    }
}

impl Air {
    /// `ξ = R_s·T`, the factor of S11 when `Q` is a mass flow, J/kg.
    #[inline]
    pub fn xi(&self) -> f64 {
        self.r_s * self.t_k
    }

    /// Density at ANR normal conditions (20 °C, 101.325 kPa), kg/m³.
    #[inline]
    pub fn rho_normal(&self) -> f64 {
        P_ATM_PA / (self.r_s * T_K)
    }

    /// Air mass held in `volume_m3` at `p_abs_pa` (S1: pV = m R_s T), kg.
    #[inline]
    pub fn mass(&self, p_abs_pa: f64, volume_m3: f64) -> f64 {
        p_abs_pa * volume_m3 / self.xi()
    }

    /// Absolute pressure from gauge pressure.
    #[inline]
    pub fn abs(&self, p_gauge_pa: f64) -> f64 {
        p_gauge_pa + self.p_atm_pa
    }

    /// Gauge pressure from absolute pressure.
    #[inline]
    pub fn gauge(&self, p_abs_pa: f64) -> f64 {
        p_abs_pa - self.p_atm_pa
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn normal_density_is_that_of_dry_air_at_20_c() {
        let a = Air::default();
        assert!((a.rho_normal() - 1.20412).abs() < 1e-4);
        assert_eq!(a.rho_normal(), RHO_N);
        assert_eq!(a.xi(), XI);
        // One litre at atmosphere holds rho_n · 1 L of air.
        assert!((a.mass(P_ATM_PA, 1e-3) - a.rho_normal() * 1e-3).abs() < 1e-12);
    }
}
