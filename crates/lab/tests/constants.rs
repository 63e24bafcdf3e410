//! The physical constants are defined once, in `airloop_model::air`. Two crates keep copies
//! because they may depend on no other airloop crate: `airloop-control` (no_std, it could run on
//! a valve island) and `airloop-analysis` (measured logs meet it without the model). lab depends
//! on all three, so here the copies are held to the original, exactly: a threshold converted
//! from gauge with one atmosphere and back with another would be off by their difference.

use airloop_model::air;

#[test]
fn control_keeps_the_models_atmosphere() {
    assert_eq!(airloop_control::P_ATM_PA, air::P_ATM_PA);
}

#[test]
fn analysis_keeps_the_models_gas_constants() {
    assert_eq!(airloop_analysis::P_ATM_PA, air::P_ATM_PA);
    assert_eq!(airloop_analysis::T_AIR_K, air::T_K);
    assert_eq!(airloop_analysis::R_S_AIR, air::R_AIR);
}

#[test]
fn the_default_air_is_built_from_the_constants() {
    let a = air::Air::default();
    assert_eq!((a.p_atm_pa, a.t_k, a.r_s), (air::P_ATM_PA, air::T_K, air::R_AIR));
    assert_eq!(a.rho_normal(), air::RHO_N);
    assert_eq!(a.xi(), air::XI);
}
