//! Absolute pressures on the command line (issue 8, one conversion): `--p-high "165kPa abs"`
//! is converted against the system's own atmosphere, not a fixed 101.325 kPa.

mod common;
use common::*;

const DB: &str = include_str!("../../config/systems/double_bellows.toml");

#[test]
fn an_absolute_threshold_is_read_against_the_systems_atmosphere() {
    let d = scratch("absolute", "altitude");
    let text = DB.replacen("[[node]]", "[air]\np_atm = \"90 kPa abs\"\n\n[[node]]", 1);
    std::fs::write(d.join("db90.toml"), text).unwrap();
    let row = |args: &[&str]| {
        let v = json(&airloop(
            &d,
            &[&["--json", "run", "db90.toml", "--duration", "2s"][..], args].concat(),
        ));
        v["results"][0].clone()
    };
    // 165 kPa abs at a 90 kPa atmosphere is 75 kPa gauge (with 101.325 kPa it was 63.675).
    let r = row(&["--p-high", "165kPa abs", "--p-low", "100kPa abs"]);
    assert_eq!(r["p_high_kpa"].as_f64().unwrap(), 75.0, "{r}");
    assert_eq!(r["p_low_kpa"].as_f64().unwrap(), 10.0, "{r}");
    // The same run as the gauge values.
    let g = row(&["--p-high", "75kPa", "--p-low", "10kPa"]);
    assert_eq!(r["frequency_hz"], g["frequency_hz"]);
    // A sweep axis too.
    let v = json(&airloop(
        &d,
        &[
            "--json",
            "sweep",
            "db90.toml",
            "--no-plots",
            "--duration",
            "2s",
            "--mechanism",
            "dido",
            "--p-high",
            "165kPa abs",
        ],
    ));
    assert_eq!(v["results"][0]["p_high_kpa"].as_f64().unwrap(), 75.0, "{v}");
}
