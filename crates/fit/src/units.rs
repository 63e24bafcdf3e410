//! Physical constants shared across airloop (docs/model.md §2) and unit conversions at the edges.
//!
//! Inside the crate everything is SI with absolute pressure; logs and TOML snippets use gauge kPa,
//! L/min (ANR) and the like, converted here in one place.

/// Ambient (and ANR reference) pressure, Pa.
pub const P_ATM_PA: f64 = 101_325.0;
/// Isothermal gas temperature, K (assumption ii of the seed).
pub const T_K: f64 = 293.15;
/// Specific gas constant of air, J/(kg K).
pub const R_S: f64 = 287.05;
/// `R_s·T`, J/kg: the seed's ξ with Q taken as a mass flow (S35–S37).
pub const R_S_T: f64 = R_S * T_K;
/// Normal (ANR) density `p_a/(R_s T)`, kg/m³: a volumetric ANR flow q [m³/s] is the mass flow `RHO_N·q`.
pub const RHO_N: f64 = P_ATM_PA / (R_S * T_K);
/// 1 dm³/(s·bar) in m³/(s·Pa), the datasheet unit of the ISO 6358 sonic conductance.
pub const DM3_PER_S_BAR: f64 = 1e-8;
/// Pressure scale of the polynomial variables `x = (p − p_a)/1e5` (S38, docs/model.md §5).
pub const POLY_PRESSURE_SCALE_PA: f64 = 1e5;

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
