//! The resolved TOML of every shipped system is itself a loadable system file that gives
//! back the same network, layout, controller and options; the JSON is valid JSON.

#[test]
fn resolved_toml_of_every_system_loads_back_to_the_same_system() {
    for (name, _) in airloop_config::embedded() {
        let sys = airloop_config::load(name).unwrap();
        let text = airloop_config::resolved_toml(&sys);
        let back = airloop_config::parse(&text, "resolved").unwrap_or_else(|e| panic!("{name}: {e}\n{text}"));
        assert_eq!(back.network, sys.network, "{name}");
        assert_eq!(back.layout, sys.layout, "{name}");
        assert_eq!(back.controller.mechanism, sys.controller.mechanism);
        assert_eq!(back.controller.thresholds, sys.controller.thresholds);
        assert_eq!(back.controller.pump, sys.controller.pump);
        assert_eq!(back.controller.stall, sys.controller.stall);
        assert_eq!(back.controller.phases, sys.controller.phases);
        assert_eq!(back.simulation, sys.simulation);
        assert_eq!(airloop_config::resolved_toml(&back), text, "{name}: a fixed point");
    }
}

#[test]
fn resolved_json_is_json_with_si_values() {
    let sys = airloop_config::load("double_bellows").unwrap();
    let v: serde_json::Value = serde_json::from_str(&airloop_config::resolved_json(&sys)).unwrap();
    assert_eq!(v["network"]["nodes"][0]["p0_abs_pa"], 101_325.0 + 125e3);
    assert_eq!(v["controller"]["mechanism"], "iear");
    assert_eq!(v["controller"]["p_high_pa"], 101_325.0 + 75e3);
}
