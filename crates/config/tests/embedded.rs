//! Every shipped system loads, validates, and builds a controller for each mechanism its
//! layout supports.

use airloop_control::Mechanism;

fn expected_mechanisms(name: &str) -> &'static [Mechanism] {
    use Mechanism::*;
    match name {
        "double_bellows_eear" => &[Dido, Iear, Eear, IearEear],
        _ => &[Dido, Iear],
    }
}

#[test]
fn every_embedded_system_loads_validates_and_builds_its_controllers() {
    assert_eq!(
        airloop_config::embedded()[0].0,
        "double_bellows",
        "the default comes first"
    );
    for (name, _) in airloop_config::embedded() {
        let sys = airloop_config::load(name).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(&sys.name, name);
        sys.network.validate().unwrap();
        assert_eq!(sys.mechanisms(), expected_mechanisms(name), "{name}");
        for m in expected_mechanisms(name) {
            let ctl = sys.controller_for(*m, &sys.controller.thresholds).unwrap();
            assert_eq!(ctl.n_valves(), sys.network.valves.len().min(ctl.n_valves()));
            assert!(ctl.pump().is_some(), "{name}: the pump hysteresis is set");
        }
    }
}

#[test]
fn quadruped_drives_twelve_chambers_as_three_groups_of_four() {
    let sys = airloop_config::load("quadruped").unwrap();
    assert_eq!(sys.layout.chambers.len(), 12);
    assert_eq!(sys.network.actuators.len(), 4);
    assert_eq!(sys.layout.groups.len(), 3);
    assert!(sys.layout.groups.iter().all(|g| g.len() == 4));
    let ctl = sys.controller_for(Mechanism::Iear, &sys.controller.thresholds).unwrap();
    // IEAR: a recirculation phase and an inflate/vent phase per group.
    assert_eq!(ctl.phases().len(), 6);
}

#[test]
fn triple_bellows_has_links_both_ways_between_consecutive_chambers() {
    let sys = airloop_config::load("triple_bellows").unwrap();
    let l = &sys.layout;
    for (a, b) in [(0, 1), (1, 2), (2, 0)] {
        let ab = l.links.iter().find(|k| k.from == a && k.to == b).map(|k| k.valve);
        let ba = l.links.iter().find(|k| k.from == b && k.to == a).map(|k| k.valve);
        assert!(ab.is_some() && ba.is_some() && ab != ba, "{a}↔{b}");
    }
    assert_eq!(sys.network.valves.len(), 12);
}

#[test]
fn eear_buffer_feeds_the_pump_and_takes_air_from_atmosphere_only_inwards() {
    use airloop_model::{Port, Reverse};
    let sys = airloop_config::load("double_bellows_eear").unwrap();
    let net = &sys.network;
    let buffer = net.node("buffer").unwrap();
    assert_eq!(net.pumps[0].inlet, Port::Node(buffer));
    assert_eq!(sys.layout.buffer, Some(buffer));
    let check = net.passages.iter().find(|p| p.name == "check").unwrap();
    assert_eq!(
        (check.from, check.to, check.valve),
        (Port::Atmosphere, Port::Node(buffer), None)
    );
    assert_eq!(check.reverse, Reverse::Blocked);
    // The outlets to atmosphere remain for EEAR's fallback.
    assert!(sys.layout.chambers.iter().all(|c| c.buffer_outlet.is_some()));
    let outlet = &net.passages[net.valves.iter().position(|v| v.name == "outlet_c1").unwrap()];
    assert_eq!(outlet.to, Port::Atmosphere);
}

#[test]
fn fabric_finger_chambers_squeeze_each_other() {
    use airloop_model::VolumeModel;
    let sys = airloop_config::load("fabric_finger").unwrap();
    let VolumeModel::Linear(m) = &sys.network.actuators[0].model else {
        panic!()
    };
    // The calibrated values (DIDO at 75 kPa gives the paper's 0.33 Hz; see the file's notes).
    assert_eq!(m.v0_m3, vec![31.5e-6, 31.5e-6]);
    assert_eq!(m.compliance_m3_per_pa, vec![0.108e-9, -0.027e-9, -0.027e-9, 0.108e-9]);
    // Inflating one chamber squeezes the other: negative cross terms, positive own compliance.
    let c = &m.compliance_m3_per_pa;
    assert!(c[0] > 0.0 && c[3] > 0.0 && c[1] < 0.0 && c[2] < 0.0);
}

#[test]
fn a_path_is_loaded_before_an_embedded_name_and_unknown_names_get_a_suggestion() {
    let dir = std::env::temp_dir().join(format!("airloop-config-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("db.toml");
    std::fs::write(&path, airloop_config::embedded()[0].1).unwrap();
    let sys = airloop_config::load(path.to_str().unwrap()).unwrap();
    assert_eq!(sys.name, "double_bellows");
    let e = airloop_config::load("double_bellow").unwrap_err();
    assert_eq!(e.kind, airloop_config::ErrorKind::NotFound);
    assert!(e.to_string().contains("did you mean `double_bellows`?"), "{e}");
    std::fs::remove_dir_all(&dir).ok();
}
