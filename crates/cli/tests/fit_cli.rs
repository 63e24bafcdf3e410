//! `airloop rig`, `airloop fit` and `airloop calibrate` as a user runs them: twin experiments
//! through the binary (the rig's truth must come back out of the fit), snippets that are TOML,
//! plots that are written, and bad logs that fail naming the row and column.

mod common;
use common::*;

use std::path::Path;
use std::process::Output;

use serde_json::Value;

fn num(v: &Value, path: &[&str]) -> f64 {
    let mut x = v;
    for k in path {
        x = &x[*k];
    }
    x.as_f64().unwrap_or_else(|| panic!("{path:?} is not a number in {v}"))
}

fn non_empty(path: &Path) {
    let n = std::fs::metadata(path)
        .unwrap_or_else(|e| panic!("{} not written: {e}", path.display()))
        .len();
    assert!(n > 1000, "{} has only {n} bytes", path.display());
}

/// The snippet file parses as TOML; returns the table.
fn toml_snippet(path: &Path) -> toml::Table {
    let text = std::fs::read_to_string(path).unwrap();
    text.parse::<toml::Table>()
        .unwrap_or_else(|e| panic!("snippet is not TOML ({e}):\n{text}"))
}

/// A copy of `log` with the cell of `column` in file row `row` (header = row 1) set to NaN.
fn with_nan(log: &Path, row: usize, column: &str, out: &Path) {
    let text = std::fs::read_to_string(log).unwrap();
    let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
    let col = lines[0].split(',').position(|h| h == column).unwrap();
    let mut cells: Vec<&str> = lines[row - 1].split(',').collect();
    cells[col] = "NaN";
    lines[row - 1] = cells.join(",");
    std::fs::write(out, lines.join("\n") + "\n").unwrap();
}

fn fails_naming(o: &Output, parts: &[&str]) {
    assert!(!o.status.success(), "should have failed");
    let e = stderr(o);
    assert!(!e.contains("panicked"), "panic instead of an error: {e}");
    for p in parts {
        assert!(e.contains(p), "error should name {p:?}: {e}");
    }
}

#[test]
fn rig_pump_then_fit_pump_recovers_free_flow_and_dead_head_within_one_percent() {
    let d = scratch("fit-cli", "pump");
    let rig = json(&airloop(
        &d,
        &[
            "rig", "pump", "--noise", "0.05kPa", "--seed", "3", "--out", "pump.csv", "--json",
        ],
    ));
    let (q_true, p0_true) = (
        num(&rig, &["truth", "free_flow_l_min"]),
        num(&rig, &["truth", "zero_at_kpa"]),
    );
    assert_eq!((q_true, p0_true), (3.0, 200.0), "docs/model.md §14 defaults");
    let fit = json(&airloop(
        &d,
        &[
            "fit",
            "pump",
            "pump.csv",
            "--tank-volume",
            "1L",
            "--power",
            "--plot",
            "pump.svg",
            "--snippet",
            "pump.toml",
            "--json",
        ],
    ));
    let q = num(&fit, &["flow", "linear", "free_flow_l_min"]);
    let p0 = num(&fit, &["flow", "linear", "zero_at_kpa"]);
    eprintln!("pump: free flow {q:.5} L/min (truth {q_true}), zero at {p0:.3} kPa (truth {p0_true})");
    assert!((q / q_true - 1.0).abs() < 0.01, "free flow {q}");
    assert!((p0 / p0_true - 1.0).abs() < 0.01, "zero-flow pressure {p0}");
    assert!(num(&fit, &["flow", "linear", "quality", "r_squared"]) > 0.99);
    let w0 = num(&fit, &["power", "linear", "at_zero_w"]);
    assert!(
        (w0 - num(&rig, &["truth", "power_at_zero_w"])).abs() < 0.05,
        "power at zero {w0}"
    );
    let snippet = toml_snippet(&d.join("pump.toml"));
    let flow = &snippet["pump"]["flow"];
    assert_eq!(flow["kind"].as_str(), Some("linear"));
    assert!(flow["free_flow"].as_str().unwrap().ends_with("L/min"));
    assert!(snippet["pump"].get("power").is_some());
    non_empty(&d.join("pump.svg"));

    with_nan(&d.join("pump.csv"), 7, "p_tank_kpa", &d.join("bad.csv"));
    let o = airloop(&d, &["fit", "pump", "bad.csv", "--tank-volume", "1L"]);
    fails_naming(&o, &["row 7", "p_tank_kpa", "NaN"]);
}

#[test]
fn rig_flow_then_fit_flow_recovers_iso6358_c_within_one_percent_and_b_within_0_02() {
    let d = scratch("fit-cli", "flow");
    let rig = json(&airloop(
        &d,
        &["rig", "flow", "--noise", "0.05kPa", "--out", "flow.csv", "--json"],
    ));
    let c_true = num(&rig, &["truth", "C_dm3_per_s_bar"]);
    let b_true = num(&rig, &["truth", "b"]);
    assert_eq!(
        rig["truth"]["tests"].as_array().unwrap().len(),
        13,
        "p_low 0..120 kPa step 10"
    );
    let fit = json(&airloop(
        &d,
        &[
            "fit",
            "flow",
            "flow.csv",
            "--upstream-volume",
            "10L",
            "--model",
            "both",
            "--plot",
            "flow.png",
            "--snippet",
            "flow.toml",
            "--json",
        ],
    ));
    let c = num(&fit, &["iso6358", "C_dm3_per_s_bar"]);
    let b = num(&fit, &["iso6358", "b"]);
    eprintln!("flow: C {c:.5} dm3/(s*bar) (truth {c_true}), b {b:.4} (truth {b_true})");
    assert!((c / c_true - 1.0).abs() < 0.01, "C {c}");
    assert!((b - b_true).abs() < 0.02, "b {b}");
    assert!(num(&fit, &["quartic", "quality", "r_squared"]) > 0.95);
    let snippet = toml_snippet(&d.join("flow.toml"));
    assert_eq!(snippet["flow_law"]["valve"]["kind"].as_str(), Some("iso6358"));
    let coeffs = snippet["flow_law"]["valve_quartic"]["coefficients"].as_array().unwrap();
    assert_eq!(coeffs.len(), 15, "S38 has 15 coefficients");
    non_empty(&d.join("flow.png"));

    with_nan(&d.join("flow.csv"), 12, "p_low_kpa", &d.join("bad.csv"));
    let o = airloop(&d, &["fit", "flow", "bad.csv", "--upstream-volume", "10L"]);
    fails_naming(&o, &["row 12", "p_low_kpa"]);
}

#[test]
fn rig_valve_then_fit_valve_recovers_tau_on_and_tau_off_within_5_ms() {
    let d = scratch("fit-cli", "valve");
    let rig = json(&airloop(
        &d,
        &[
            "rig",
            "valve",
            "--tau-off",
            "0.15s",
            "--noise",
            "0.05kPa",
            "--out",
            "v.csv",
            "--json",
        ],
    ));
    let (on_true, off_true) = (num(&rig, &["truth", "tau_on_s"]), num(&rig, &["truth", "tau_off_s"]));
    let fit = json(&airloop(
        &d,
        &[
            "fit",
            "valve",
            "v.csv",
            "--tank-volume",
            "1L",
            "--C",
            "0.15dm3/(s*bar)",
            "--b",
            "0.3",
            "--name",
            "inlet",
            "--plot",
            "gamma.svg",
            "--snippet",
            "v.toml",
            "--json",
        ],
    ));
    let (on, off) = (num(&fit, &["tau_on_s"]), num(&fit, &["tau_off_s"]));
    eprintln!("valve: τ_ON {on:.4} s (truth {on_true}), τ_OFF {off:.4} s (truth {off_true})");
    assert!((on - on_true).abs() < 5e-3, "τ_ON {on}");
    assert!((off - off_true).abs() < 5e-3, "τ_OFF {off}");
    let snippet = toml_snippet(&d.join("v.toml"));
    assert!(snippet["valve"]["inlet"]["tau_on"].as_str().unwrap().ends_with(" s"));
    non_empty(&d.join("gamma.svg"));

    with_nan(&d.join("v.csv"), 30, "p_tank_kpa", &d.join("bad.csv"));
    let o = airloop(
        &d,
        &[
            "fit",
            "valve",
            "bad.csv",
            "--tank-volume",
            "1L",
            "--C",
            "0.15dm3/(s*bar)",
            "--b",
            "0.3",
        ],
    );
    fails_naming(&o, &["row 30", "p_tank_kpa"]);
}

#[test]
fn bad_arguments_are_errors_that_name_the_argument() {
    let d = scratch("fit-cli", "args");
    let o = airloop(&d, &["rig", "pump", "--tank-volume", "1", "--out", "p.csv"]);
    fails_naming(&o, &["--tank-volume", "unit is missing"]);
    let o = airloop(&d, &["rig", "valve", "--pulses", "0.05s..0.25s", "--out", "v.csv"]);
    fails_naming(&o, &["--pulses", "needs a step"]);
    // U6b: a vanishing step overflowed the pulse count to 0 pulses.
    let o = airloop(
        &d,
        &["rig", "valve", "--pulses", "0.05s..0.25s:1e-300s", "--out", "v.csv"],
    );
    fails_naming(&o, &["--pulses", "1e-300s", "at most 1000"]);
    // D4: a 1e5 s pump test is refused before it is simulated (it aborted near 2.9 GB).
    let o = airloop(&d, &["rig", "pump", "--duration", "1e5s", "--out", "p.csv"]);
    fails_naming(&o, &["100000 s", "limit of 2000000 samples", "--max-samples"]);
    assert!(!d.join("p.csv").exists());
    // A log above the size bound is refused, naming the bound and the flag that raises it.
    std::fs::write(
        d.join("big.csv"),
        "t_s,p_tank_kpa\n".to_string() + &"0.001,1.0\n".repeat(100),
    )
    .unwrap();
    let o = airloop(
        &d,
        &[
            "fit",
            "pump",
            "big.csv",
            "--tank-volume",
            "1L",
            "--max-log-bytes",
            "500",
        ],
    );
    fails_naming(&o, &["big.csv", "500 bytes", "--max-log-bytes"]);
    let o = airloop(&d, &["fit", "pump", "missing.csv", "--tank-volume", "1L"]);
    fails_naming(&o, &["missing.csv"]);
    let o = airloop(
        &d,
        &["fit", "flow", "x.csv", "--upstream-volume", "10L", "--plot", "x.pdf"],
    );
    fails_naming(&o, &[".svg or .png"]);
    let o = airloop(
        &d,
        &["calibrate", "double_bellows", "--log", "x.csv", "--free", "pump_speed"],
    );
    fails_naming(&o, &["--free", "pump_free_flow"]);
}

#[test]
fn calibrate_on_a_run_trace_recovers_the_systems_pump_free_flow_within_two_percent() {
    let d = scratch("fit-cli", "calibrate");
    let o = airloop(
        &d,
        &[
            "run",
            "double_bellows",
            "--mechanism",
            "dido",
            "--duration",
            "6s",
            "--trace",
            "t.csv",
        ],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let header = std::fs::read_to_string(d.join("t.csv")).unwrap();
    let header = header.lines().next().unwrap();
    for c in ["t_s", "p_tank_kpa", "p_c1_kpa", "p_c2_kpa"] {
        assert!(header.split(',').any(|h| h == c), "trace lacks {c}: {header}");
    }
    let truth = 2.75; // L/min, the shipped double_bellows.toml
    // From the system's own value and from 20 % below it: the fit must find the truth.
    for start in [None, Some("pump_free_flow=2.2L/min")] {
        let mut args = vec![
            "calibrate",
            "double_bellows",
            "--log",
            "t.csv",
            "--free",
            "pump_free_flow",
            "--mechanism",
            "dido",
            "--json",
        ];
        if let Some(s) = start {
            args.extend(["--start", s]);
        }
        let v = json(&airloop(&d, &args));
        let p = &v["params"][0];
        let q = num(p, &["value"]);
        let sd = num(p, &["std_uncertainty"]);
        eprintln!(
            "calibrate from {start:?}: {q:.5} ± {sd:.1e} L/min (truth {truth}), RMS {:.4} → {:.4} kPa, converged {}",
            num(&v, &["initial_rms_kpa"]),
            num(&v, &["rms_kpa"]),
            v["converged"]
        );
        assert_eq!(p["unit"], "L/min");
        assert!((q / truth - 1.0).abs() < 0.02, "free flow {q} L/min");
        assert!(sd.is_finite() && sd > 0.0);
        assert!(num(&v, &["rms_kpa"]) <= num(&v, &["initial_rms_kpa"]));
    }

    with_nan(&d.join("t.csv"), 50, "p_c1_kpa", &d.join("bad.csv"));
    let o = airloop(
        &d,
        &[
            "calibrate",
            "double_bellows",
            "--log",
            "bad.csv",
            "--free",
            "pump_free_flow",
        ],
    );
    // Read by `analyze`'s log reader: its wording, "line" (header = line 1).
    fails_naming(&o, &["line 50", "p_c1_kpa"]);
}

/// S8 and D1 of the robustness report. S8: a log with a 100 s gap after 20 ms of samples was
/// accepted and fitted; `analyze` and `fit` refuse gaps, and now `calibrate` reads the log with
/// `analyze`'s reader, so the same rule refuses it, naming the line. D1: a gap-free log whose
/// last time is 1e6 s made every simulation record 1e9 samples (abort near 2.9 GB); the record
/// length is bounded before any simulation, and the error names the limit and the flag.
#[test]
fn calibrate_refuses_a_gap_and_a_log_too_long_to_simulate() {
    let d = scratch("fit-cli", "calibrate-bounds");
    let mut gap = String::from("t_s,p_tank_kpa\n");
    for i in 0..20 {
        gap += &format!("{},125.0\n", i as f64 * 1e-3);
    }
    gap += "100,125.0\n";
    std::fs::write(d.join("gap.csv"), gap).unwrap();
    let args = |log: &'static str| ["calibrate", "double_bellows", "--log", log, "--free", "pump_free_flow"];
    let o = airloop(&d, &args("gap.csv"));
    fails_naming(&o, &["gap.csv", "line 22", "gap", "t_s"]);

    let mut long = String::from("t_s,p_tank_kpa\n");
    for i in 0..21 {
        long += &format!("{},125.0\n", i as f64 * 5e4);
    }
    std::fs::write(d.join("long.csv"), long).unwrap();
    let started = std::time::Instant::now();
    let o = airloop(&d, &args("long.csv"));
    fails_naming(&o, &["1000000 s", "limit of 2000000", "--max-samples"]);
    // D5 for calibrate: a device would be read without end; a log above the size bound too.
    if cfg!(unix) {
        let o = airloop(&d, &args("/dev/zero"));
        fails_naming(&o, &["/dev/zero", "not a regular file"]);
    }
    let o = airloop(&d, &[&args("long.csv")[..], &["--max-log-bytes", "100"]].concat());
    fails_naming(&o, &["long.csv", "limit of 100 bytes", "--max-log-bytes"]);
    assert!(
        started.elapsed().as_secs_f64() < 20.0,
        "refused only after {:?}",
        started.elapsed()
    );
}
