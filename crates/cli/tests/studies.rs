//! `airloop sensitivity` and `airloop uncertainty` from the outside: bad input is refused
//! before any run with the flag and value named; a small study prints its JSON.

use std::process::{Command, Output};

const BIN: &str = env!("CARGO_BIN_EXE_airloop");

fn airloop(args: &[&str]) -> Output {
    Command::new(BIN).args(args).output().unwrap()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

#[test]
fn impossible_studies_fail_before_any_run_and_name_what_is_wrong() {
    for (args, want) in [
        (
            vec!["sensitivity", "double_bellows", "--vary", "p_high=90kPa..60kPa"],
            "must rise",
        ),
        (
            vec![
                "sensitivity",
                "double_bellows",
                "--vary",
                "p_high=60kPa..90kPa",
                "--samples",
                "100000",
            ],
            "--max-runs",
        ),
        (
            vec![
                "sensitivity",
                "double_bellows",
                "--vary",
                "p_high=60kPa..90kPa",
                "--samples",
                "2",
            ],
            "--samples 2",
        ),
        (
            vec![
                "sensitivity",
                "double_bellows",
                "--method",
                "morris",
                "--vary",
                "p_high=normal(75kPa,5kPa)",
            ],
            "Morris",
        ),
        (
            vec![
                "sensitivity",
                "double_bellows",
                "--vary",
                "p_high=60kPa..90kPa",
                "--duration",
                "10s",
            ],
            "--duration 10 s: a design is measured over the trailing 20 s window",
        ),
        (
            vec![
                "uncertainty",
                "double_bellows",
                "--vary",
                "p_high=normal(75kPa,1kPa)",
                "--duration",
                "5s",
            ],
            "--duration 5 s: a design is measured over the trailing 20 s window",
        ),
        (vec!["uncertainty", "double_bellows"], "--from"),
        (
            vec!["uncertainty", "double_bellows", "--vary", "p_high=60kPa..90kPa"],
            "normal(MEAN,SD)",
        ),
        (
            vec!["uncertainty", "double_bellows", "--from", "/nonexistent/cal.json"],
            "/nonexistent/cal.json",
        ),
        (
            // The bound names the runs it counts, as sensitivity's does: 200 draws × 2 mechanisms.
            vec![
                "uncertainty",
                "double_bellows",
                "--vary",
                "p_high=normal(75kPa,1kPa)",
                "--max-runs",
                "399",
            ],
            "the study needs 400 runs (200 draws × 2 mechanisms); at most 399 are allowed",
        ),
    ] {
        let t = std::time::Instant::now();
        let o = airloop(&args);
        assert!(!o.status.success(), "{args:?} succeeded");
        let e = stderr(&o);
        assert!(e.contains(want), "{args:?}: {e}");
        assert!(!e.contains("panicked"), "{args:?}: {e}");
        // The banner before the runs ("… = N runs of T s") is not reached.
        assert!(!e.contains(" runs of "), "{args:?} started its runs: {e}");
        // Refused up front: no 60 s run was simulated.
        assert!(t.elapsed().as_secs_f64() < 5.0, "{args:?} took {:?}", t.elapsed());
    }
}

#[test]
fn a_small_morris_study_prints_its_json() {
    let o = airloop(&[
        "--json",
        "sensitivity",
        "double_bellows",
        "--method",
        "morris",
        "--samples",
        "2",
        "--vary",
        "p_high=60kPa..90kPa",
        "--bootstrap",
        "20",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["method"], "morris");
    assert_eq!(v["points"], 4);
    assert_eq!(v["runs"], 8);
    let outs = v["outputs"].as_array().unwrap();
    assert_eq!(outs.len(), 6);
    // DIDO's f falls as p_high rises (more air per stroke from a pump-limited tank).
    let f = &outs[0]["screening"][0];
    assert!(f["mu"].as_f64().unwrap() < 0.0, "{f}");
}

#[test]
fn a_calibration_propagates_to_both_mechanisms_and_iear_is_faster_on_the_same_draws() {
    let dir = std::env::temp_dir().join(format!("airloop-studies-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let cal = dir.join("cal.json");
    // The shape `airloop --json calibrate` writes: 5 % on the inlet's C, 2 % on the pump flow.
    std::fs::write(
        &cal,
        r#"{"system": "double_bellows", "params": [
            {"param": "valve_c:inlet1", "value_si": 1.5e-9, "std_uncertainty_si": 7.5e-11},
            {"param": "pump_free_flow", "value_si": 5.5e-5, "std_uncertainty_si": 1.1e-6}],
            "correlation": [1.0, -0.6, -0.6, 1.0]}"#,
    )
    .unwrap();
    let o = airloop(&[
        "--json",
        "uncertainty",
        "double_bellows",
        "--from",
        cal.to_str().unwrap(),
        "--samples",
        "4",
    ]);
    std::fs::remove_dir_all(&dir).unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["params"], serde_json::json!(["valve_c:inlet1", "pump_free_flow"]));
    let mechs = v["mechanisms"].as_array().unwrap();
    assert_eq!(mechs.len(), 2);
    for m in mechs {
        let f = &m["outputs"]["f"]["summary"];
        assert_eq!(f["n"], 4, "{m}");
        // A few % on C and the pump move f by a few %, not by its whole value.
        assert!(f["sd"].as_f64().unwrap() < 0.1 * f["mean"].as_f64().unwrap(), "{f}");
    }
    let f_cmp = v["comparisons"]
        .as_array()
        .unwrap()
        .iter()
        .find(|c| c["output"] == "f")
        .unwrap();
    assert_eq!(f_cmp["mechanism"], "iear");
    assert!(f_cmp["paired_difference"]["ci_lo"].as_f64().unwrap() > 0.0, "{f_cmp}");
    assert_eq!(f_cmp["welch"]["repeats"], 7);
}

/// Draws that fail the same way are told in one line with their count and a draw they failed
/// at, not one line per draw: 25 s runs at 62 kPa do not settle within the 20 s window.
#[test]
fn unsteady_draws_are_grouped_by_kind() {
    let o = airloop(&[
        "uncertainty",
        "double_bellows",
        "--vary",
        "p_high=normal(62kPa,2kPa)",
        "--samples",
        "12",
        "--duration",
        "25s",
    ]);
    let err = stderr(&o);
    assert!(err.contains("12 of 12 draws had a failed or unsteady run"), "{err}");
    for m in ["dido", "iear"] {
        let lines: Vec<&str> = err
            .lines()
            .filter(|l| l.contains(&format!("× {m}: not steady")))
            .collect();
        assert_eq!(lines.len(), 1, "{err}");
        assert!(
            lines[0].trim_start().starts_with("12 × ") && lines[0].contains("(e.g. draw 0: p_high = "),
            "{err}"
        );
    }
}
