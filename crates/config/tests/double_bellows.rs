//! The shipped Double Bellows file describes exactly the hand-built docs/model.md §14 network.

use airloop_control::{Mechanism, Thresholds};
use airloop_engine::reference::{double_bellows_layout, double_bellows_s14};
use airloop_model::Curve;

#[test]
fn double_bellows_toml_resolves_to_the_hand_built_s14_network() {
    let sys = airloop_config::load("double_bellows").unwrap();
    let mut net = sys.network.clone();
    let reference = double_bellows_s14();
    // The calibrated numbers differ from §14 by design (2.5 W per valve, a 2.75 L/min pump
    // drawing 8.2 W + 4 W per 100 kPa): compare them apart, then everything else exactly.
    for v in &net.valves {
        assert_eq!(v.power_w, 2.5, "valve {}", v.name);
    }
    match &net.pumps[0].power {
        Curve::Polynomial { coefficients } => {
            assert_eq!(coefficients.len(), 2);
            assert_eq!(coefficients[0], 8.2);
            assert!((coefficients[1] - 4e-5).abs() < 1e-18);
        }
        other => panic!("pump power {other:?}"),
    }
    match &net.pumps[0].flow {
        Curve::Linear { at_zero, zero_at_pa } => {
            let rho_n = net.air.rho_normal();
            assert!((at_zero - rho_n * 2.75e-3 / 60.0).abs() < 1e-15);
            assert_eq!(*zero_at_pa, 200e3);
        }
        other => panic!("pump flow {other:?}"),
    }
    net.pumps[0].flow = reference.pumps[0].flow.clone();
    for (v, r) in net.valves.iter_mut().zip(&reference.valves) {
        v.power_w = r.power_w;
    }
    net.pumps[0].power = reference.pumps[0].power.clone();
    assert_eq!(net, reference);
    assert_eq!(sys.layout, double_bellows_layout());
}

#[test]
fn double_bellows_controller_settings_are_the_papers() {
    let sys = airloop_config::load("double_bellows").unwrap();
    assert_eq!(sys.controller.mechanism, Mechanism::Iear);
    assert_eq!(sys.controller.thresholds, Thresholds::from_gauge_kpa(75.0, 10.0, 10.0));
    let pump = sys.controller.pump.as_ref().unwrap();
    assert_eq!(pump.p_tank_low_pa(), 101_325.0 + 120e3);
    assert_eq!(pump.p_tank_high_pa(), 101_325.0 + 125e3);
    assert_eq!(pump.tank(), 0);
    for m in [Mechanism::Dido, Mechanism::Iear] {
        let built = sys.controller_for(m, &sys.controller.thresholds).unwrap();
        let reference = airloop_engine::reference::controller(m);
        assert_eq!(built.phases(), reference.phases(), "{m}");
    }
    assert!(sys.controller_for(Mechanism::Eear, &sys.controller.thresholds).is_err());
}
