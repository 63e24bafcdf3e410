//! The shipped Double Bellows file describes exactly the hand-built MODEL.md §14 network.

use airloop_control::{Mechanism, Thresholds};
use airloop_engine::reference::{double_bellows_layout, double_bellows_s14};
use airloop_model::Curve;

#[test]
fn double_bellows_toml_resolves_to_the_hand_built_s14_network() {
    let sys = airloop_config::load("double_bellows").unwrap();
    let mut net = sys.network.clone();
    let reference = double_bellows_s14();
    // Powers are the calibration engineer's to set: compare them apart, with the
    // placeholders of the file (2 W per valve, 6 W + 2 W per 100 kPa).
    for v in &net.valves {
        assert_eq!(v.power_w, 2.0, "valve {}", v.name);
    }
    match &net.pumps[0].power {
        Curve::Polynomial { coefficients } => {
            assert_eq!(coefficients.len(), 2);
            assert_eq!(coefficients[0], 6.0);
            assert!((coefficients[1] - 2e-5).abs() < 1e-18);
        }
        other => panic!("pump power {other:?}"),
    }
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
