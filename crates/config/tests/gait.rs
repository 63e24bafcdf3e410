//! `[gait]`: the stride of a walking robot, read in SI, defaulted, checked, written back.

fn with_gait(gait: &str) -> Result<airloop_config::System, airloop_config::ConfigError> {
    let (_, text) = airloop_config::embedded()
        .iter()
        .find(|(n, _)| *n == "double_bellows")
        .unwrap();
    airloop_config::parse(&format!("{text}\n[gait]\n{gait}\n"), "gait.toml")
}

#[test]
fn a_stride_reads_in_metres_and_the_distance_defaults_to_the_papers_900_mm() {
    let g = with_gait("stride = \"66 mm\"").unwrap().gait.unwrap();
    assert_eq!(g.stride_m, 0.066);
    assert_eq!(g.distance_m, 0.9);
    let g = with_gait("stride = \"6.6 cm\"\ndistance = \"2 m\"")
        .unwrap()
        .gait
        .unwrap();
    assert!((g.stride_m - 0.066).abs() < 1e-15);
    assert_eq!(g.distance_m, 2.0);
    let none = airloop_config::load("double_bellows").unwrap();
    assert!(none.gait.is_none());
}

#[test]
fn a_bad_gait_is_an_error_naming_the_field_and_the_value() {
    for (gait, field, value) in [
        ("stride = \"-66 mm\"", "gait.stride", "-66"),
        ("stride = \"0 mm\"", "gait.stride", "0"),
        ("stride = \"66 kPa\"", "gait.stride", "kPa"),
        ("stride = 66", "gait.stride", "66"),
        ("stride = \"66 mm\"\ndistance = \"nan mm\"", "gait.distance", "nan"),
        ("distance = \"900 mm\"", "stride", "stride"),
        ("stride = \"66 mm\"\nlength = \"1 m\"", "length", "length"),
    ] {
        let e = with_gait(gait).map(|_| ()).unwrap_err().to_string();
        assert!(
            e.contains(field) && e.to_lowercase().contains(&value.to_lowercase()),
            "{gait}: {e}"
        );
    }
}

#[test]
fn the_gait_survives_the_resolved_toml() {
    let sys = with_gait("stride = \"66 mm\"\ndistance = \"1.5 m\"").unwrap();
    let back = airloop_config::parse(&airloop_config::resolved_toml(&sys), "resolved").unwrap();
    assert_eq!(back.gait, sys.gait);
}
