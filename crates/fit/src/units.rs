//! Unit conversions at the edges (docs/model.md §2), over the physical constants of `airloop_model::air`.
//!
//! Inside the crate everything is SI with absolute pressure; logs and TOML snippets use gauge kPa,
//! L/min (ANR) and the like, converted here in one place.

// The physical constants live once, in `airloop_model::air`; re-exported under this crate's
// names (R_S_T is the model's ξ) so a fit and the simulator can never disagree on them.
pub use airloop_model::air::{DM3_PER_S_BAR, P_ATM_PA, R_AIR as R_S, RHO_N, T_K, XI as R_S_T};
/// Pressure scale of the polynomial variables `x = (p − p_a)/1e5` (S38): the model's.
pub use airloop_model::flow::QUARTIC_P_SCALE_PA as POLY_PRESSURE_SCALE_PA;

/// Gauge kPa → absolute Pa.
pub fn gauge_kpa_to_abs_pa(p_kpa: f64) -> f64 {
    p_kpa * 1e3 + P_ATM_PA
}

/// Absolute Pa → gauge kPa.
pub fn abs_pa_to_gauge_kpa(p_pa: f64) -> f64 {
    (p_pa - P_ATM_PA) * 1e-3
}

/// Mass flow kg/s → volumetric flow L/min at ANR conditions.
pub fn kg_s_to_l_min_anr(q_kg_s: f64) -> f64 {
    q_kg_s / RHO_N * 1e3 * 60.0
}

/// Volumetric flow L/min (ANR) → mass flow kg/s.
pub fn l_min_anr_to_kg_s(q_l_min: f64) -> f64 {
    q_l_min * 1e-3 / 60.0 * RHO_N
}

/// Absolute pressure → the polynomial variable `(p − p_a)/1e5` (gauge, in units of 100 kPa).
pub fn poly_variable(p_abs_pa: f64) -> f64 {
    (p_abs_pa - P_ATM_PA) / POLY_PRESSURE_SCALE_PA
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn anr_density_matches_the_project_constant() {
        assert!((RHO_N - 1.20412).abs() < 1e-5);
    }

    #[test]
    fn three_litres_per_minute_anr_round_trips() {
        let q = l_min_anr_to_kg_s(3.0);
        assert!((q - 6.0206e-5).abs() < 1e-8);
        assert!((kg_s_to_l_min_anr(q) - 3.0).abs() < 1e-12);
    }
}
