//! The snippets `airloop fit` writes drop into a system file as they are: rig → fit → snippet
//! → a Double Bellows whose pump, flow law and valve timing all come from fits, which then
//! runs and gives the frequency of the rig's truth (the §14 system, 0.754 Hz under IEAR).

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn airloop(dir: &Path, args: &[&str]) -> Output {
    let o = Command::new(env!("CARGO_BIN_EXE_airloop"))
        .args(args)
        .current_dir(dir)
        .output()
        .expect("binary starts");
    assert!(
        o.status.success(),
        "airloop {args:?}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    o
}

fn scratch() -> PathBuf {
    let d = std::env::temp_dir().join(format!("airloop-snippets-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn fitted_snippets_make_a_system_that_runs_like_the_truth() {
    let d = scratch();
    airloop(&d, &["rig", "pump", "--out", "pump.csv"]);
    airloop(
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
    airloop(&d, &["rig", "flow", "--out", "flow.csv"]);
    airloop(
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
    airloop(&d, &["rig", "valve", "--out", "valve.csv"]);
    airloop(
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
    let out = airloop(&d, &["run", "fitted.toml", "--duration", "60s", "--json"]);
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let r = &v["results"][0];
    assert_eq!(r["steady"], true, "{r}");
    let f = r["frequency_hz"].as_f64().unwrap();
    assert!(
        (f - 0.7536).abs() < 0.01 * 0.7536,
        "fitted system runs at {f} Hz, the truth at 0.7536 Hz"
    );
}
