//! The snippets `airloop fit` writes drop into a system file as they are: rig → fit → snippet
//! → a Double Bellows whose pump, flow law and valve timing all come from fits, which then
//! runs at the frequency of the same Double Bellows built from the rig's truth (the parameters
//! `airloop rig --json` reports), simulated alongside.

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

/// The ground truth a rig reports with `--json`.
fn truth(dir: &Path, args: &[&str]) -> serde_json::Value {
    let mut a = args.to_vec();
    a.push("--json");
    let v: serde_json::Value = serde_json::from_slice(&ok(dir, &a).stdout).unwrap();
    v["truth"].clone()
}

/// The IEAR frequency of a system file, from a 60 s run (steady after the tank's transient).
fn frequency(dir: &Path, file: &str) -> f64 {
    let out = ok(dir, &["run", file, "--duration", "60s", "--json"]);
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let r = &v["results"][0];
    assert_eq!(r["steady"], true, "{file}: {r}");
    r["frequency_hz"].as_f64().unwrap()
}

#[test]
fn fitted_snippets_make_a_system_that_runs_like_the_truth() {
    let d = scratch("snippets", "fitted");
    let pump = truth(&d, &["rig", "pump", "--out", "pump.csv"]);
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
    let flow = truth(&d, &["rig", "flow", "--out", "flow.csv"]);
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
    let valve = truth(&d, &["rig", "valve", "--out", "valve.csv"]);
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
    let mut system = base.clone();
    for f in ["pump.toml", "flow.toml", "valve.toml"] {
        system += "\n";
        system += &std::fs::read_to_string(d.join(f)).unwrap();
    }
    // The valve fit knows the timing, not the coil: the user adds the electric power.
    system += "power = \"2.5 W\"\n";
    std::fs::write(d.join("fitted.toml"), system).unwrap();
    // The same system from the rigs' truth, in the tables the snippets fill.
    let t = |v: &serde_json::Value, k: &str| v[k].as_f64().unwrap_or_else(|| panic!("truth has no {k}: {v}"));
    let truth_system = format!(
        "{base}
[pump]
flow = {{ kind = \"linear\", free_flow = \"{} L/min\", zero_at = \"{} kPa\" }}
power = {{ kind = \"linear\", at_zero = \"{} W\", slope = \"{} W/kPa\" }}

[flow_law.valve]
kind = \"iso6358\"
C = \"{} dm3/(s*bar)\"
b = {}
m = {}
r_lam = {}

[valve.solenoid]
tau_on = \"{} s\"
tau_off = \"{} s\"
power = \"2.5 W\"
",
        t(&pump, "free_flow_l_min"),
        t(&pump, "zero_at_kpa"),
        t(&pump, "power_at_zero_w"),
        t(&pump, "power_slope_w_per_kpa"),
        t(&flow, "C_dm3_per_s_bar"),
        t(&flow, "b"),
        t(&flow, "m"),
        t(&flow, "r_lam"),
        t(&valve, "tau_on_s"),
        t(&valve, "tau_off_s"),
    );
    std::fs::write(d.join("truth.toml"), truth_system).unwrap();
    let fitted = frequency(&d, "fitted.toml");
    let truth = frequency(&d, "truth.toml");
    // Noise-free rigs: the fits recover every parameter to 0.1 % (τ to 0.08 %, the free flow
    // to 0.0003 %), and f moves at most in proportion to any of them (the pump-limited rate
    // follows the free flow; τ + 5 % moves f by 0.6 %), so the frequencies agree to 0.1 %
    // (0.02 % measured); a snippet that lost or misplaced a parameter moves f by more.
    assert!(
        (fitted - truth).abs() < 0.001 * truth,
        "fitted system runs at {fitted} Hz, the truth at {truth} Hz"
    );
}
