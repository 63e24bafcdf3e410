//! The snippets `airloop fit` writes drop into a system file as they are: rig → fit → snippet
//! → a Double Bellows whose pump, flow law and valve timing all come from fits, which then
//! runs and gives the frequency of the rig's truth (the §14 system, 0.754 Hz under IEAR).

mod common;
use common::*;

use std::path::Path;
use std::process::Output;

/// Runs airloop and insists that it succeeds.
fn ok(dir: &Path, args: &[&str]) -> Output {
    let o = airloop(dir, args);
    assert!(o.status.success(), "airloop {args:?}: {}", stderr(&o));
    o
}

#[test]
fn fitted_snippets_make_a_system_that_runs_like_the_truth() {
    let d = scratch("snippets", "fitted");
    ok(&d, &["rig", "pump", "--out", "pump.csv"]);
    ok(
        &d,
        &[
            "fit",
            "pump",
            "pump.csv",
            "--tank-volume",
            "1L",
            "--power",
            "--snippet",
            "pump.toml",
        ],
    );
    ok(&d, &["rig", "flow", "--out", "flow.csv"]);
    ok(
        &d,
        &[
            "fit",
            "flow",
            "flow.csv",
            "--upstream-volume",
            "10L",
            "--name",
            "valve",
            "--snippet",
            "flow.toml",
        ],
    );
    ok(&d, &["rig", "valve", "--out", "valve.csv"]);
    ok(
        &d,
        &[
            "fit",
            "valve",
            "valve.csv",
            "--tank-volume",
            "1L",
            "--C",
            "0.15dm3/(s*bar)",
            "--b",
            "0.3",
            "--name",
            "solenoid",
            "--snippet",
            "valve.toml",
        ],
    );
    let base = include_str!("data/bellows_without_supply.toml").replace("\"LAW\"", "\"valve\"");
    let mut system = base;
    for f in ["pump.toml", "flow.toml", "valve.toml"] {
        system += "\n";
        system += &std::fs::read_to_string(d.join(f)).unwrap();
    }
    // The valve fit knows the timing, not the coil: the user adds the electric power.
    system += "power = \"2.5 W\"\n";
    std::fs::write(d.join("fitted.toml"), system).unwrap();
    let out = ok(&d, &["run", "fitted.toml", "--duration", "60s", "--json"]);
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let r = &v["results"][0];
    assert_eq!(r["steady"], true, "{r}");
    let f = r["frequency_hz"].as_f64().unwrap();
    assert!(
        (f - 0.7536).abs() < 0.01 * 0.7536,
        "fitted system runs at {f} Hz, the truth at 0.7536 Hz"
    );
}
