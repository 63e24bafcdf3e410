//! Physical constants shared across airloop (docs/model.md §2).

use serde::Serialize;

/// Atmospheric pressure p_a, Pa (absolute).
pub const P_ATM_PA: f64 = 101_325.0;
/// Isothermal air temperature T, K (assumption ii of the seed).
pub const T_AIR_K: f64 = 293.15;
/// Specific gas constant of air R_s, J/(kg·K).
pub const R_S_AIR: f64 = 287.05;
/// Joules in one milliwatt-hour: 1 mWh = 1e-3 W · 3600 s = 3.6 J.
pub const J_PER_MWH: f64 = 3.6;

/// The state of the surrounding air that gauge pressures and exergies are measured against.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Air {
    /// Specific gas constant R_s, J/(kg·K).
    pub r_s_j_per_kg_k: f64,
    /// Isothermal temperature T, K.
    pub temperature_k: f64,
    /// Atmospheric (dead-state) pressure p_a, Pa absolute.
    pub atmosphere_pa: f64,
}

impl Default for Air {
    fn default() -> Self {
        Air {
            r_s_j_per_kg_k: R_S_AIR,
            temperature_k: T_AIR_K,
            atmosphere_pa: P_ATM_PA,
        }
    }
}
