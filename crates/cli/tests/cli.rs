//! The `airloop` binary, run as a user runs it.

mod common;
use common::*;

use std::path::Path;

use serde_json::Value;

fn result<'a>(v: &'a Value, mechanism: &str) -> &'a Value {
    v["results"]
        .as_array()
        .unwrap()
        .iter()
        .find(|r| r["mechanism"] == mechanism)
        .unwrap_or_else(|| panic!("no {mechanism} result in {v}"))
}

fn non_empty(path: &Path) -> Vec<u8> {
    let bytes = std::fs::read(path).unwrap_or_else(|e| panic!("{} not written: {e}", path.display()));
    assert!(bytes.len() > 1000, "{} has only {} bytes", path.display(), bytes.len());
    bytes
}

#[test]
fn json_compare_shows_iear_faster_and_cheaper_than_dido() {
    let d = scratch("cli", "json-compare");
    // The full 60 s: IEAR's tank needs more than 10 s to leave its initial 125 kPa behind.
    let v = json(&airloop(&d, &["--json", "compare", "--no-plots"]));
    assert_eq!(v["system"], "double_bellows");
    let (dido, iear) = (result(&v, "dido"), result(&v, "iear"));
    let f = |r: &Value| r["frequency_hz"].as_f64().unwrap();
    let e = |r: &Value| r["energy_mwh_per_cycle"].as_f64().unwrap();
    assert!(dido["steady"].as_bool().unwrap() && iear["steady"].as_bool().unwrap());
    assert!(f(iear) > 1.2 * f(dido), "IEAR {} Hz vs DIDO {} Hz", f(iear), f(dido));
    assert!(e(iear) < e(dido), "IEAR {} vs DIDO {} mWh/cycle", e(iear), e(dido));
    assert!(dido["dp_kpa"].is_null() && iear["dp_kpa"] == 10.0);
}

#[test]
fn no_arguments_compares_prints_a_table_and_names_the_plot_folder() {
    let d = scratch("cli", "no-args");
    let o = airloop(&d, &[]);
    assert!(o.status.success(), "{}", stderr(&o));
    let out = stdout(&o);
    assert!(
        out.contains("DIDO") && out.contains("IEAR") && out.contains("e (mWh/cycle)"),
        "{out}"
    );
    assert!(out.contains("% "), "change against DIDO missing: {out}");
    assert!(out.contains("plots written to airloop-out/"), "{out}");
    for f in ["pressures.svg", "valves_dido.svg", "valves_iear.svg"] {
        let svg = String::from_utf8(non_empty(&d.join("airloop-out").join(f))).unwrap();
        assert!(
            svg.contains("<svg") && (svg.contains("IEAR") || svg.contains("DIDO")),
            "{f}"
        );
    }
}

#[test]
fn run_json_has_every_result_field() {
    let d = scratch("cli", "run-json");
    let v = json(&airloop(
        &d,
        &[
            "run",
            "double_bellows",
            "--mechanism",
            "iear",
            "--p-high",
            "0.7bar",
            "--duration",
            "30s",
            "--json",
        ],
    ));
    let r = &v["results"][0];
    // Every field of the contract and no other (its order: lab's test of `FIELDS`).
    for k in airloop_lab::ResultRow::FIELDS {
        assert!(r.get(k).is_some(), "field {k} missing in {r}");
    }
    assert_eq!(
        r.as_object().unwrap().len(),
        airloop_lab::ResultRow::FIELDS.len(),
        "{r}"
    );
    assert_eq!(r["mechanism"], "iear");
    assert!((r["p_high_kpa"].as_f64().unwrap() - 70.0).abs() < 1e-9);
    // P = P_valves + P_pump and e = P/f in mWh (1 mWh = 3.6 J).
    let g = |k: &str| r[k].as_f64().unwrap();
    assert!((g("power_w") - g("valve_power_w") - g("pump_power_w")).abs() < 1e-9);
    assert!((g("energy_mwh_per_cycle") - g("power_w") / g("frequency_hz") / 3.6).abs() < 1e-9);
}

#[test]
fn sweep_writes_one_csv_row_per_run_and_both_plots() {
    let d = scratch("cli", "sweep");
    let o = airloop(
        &d,
        &[
            "sweep",
            "double_bellows",
            "--p-high",
            "60kPa..80kPa:10kPa",
            "--dp",
            "5kPa,10kPa",
            "--mechanism",
            "dido,iear",
            "--duration",
            "30s",
            "--jobs",
            "2",
            "--out",
            "out/s.csv",
        ],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let csv = std::fs::read_to_string(d.join("out/s.csv")).unwrap();
    let lines: Vec<&str> = csv.lines().collect();
    // DIDO: 3 p_high; IEAR: 3 p_high × 2 Δp; plus the header.
    assert_eq!(lines.len(), 1 + 3 + 6, "{csv}");
    assert!(lines[0].starts_with("mechanism,p_high_kpa,p_low_kpa,dp_kpa,steady,frequency_hz"));
    assert_eq!(lines.iter().filter(|l| l.starts_with("iear,")).count(), 6);
    non_empty(&d.join("out/s_frequency.svg"));
    non_empty(&d.join("out/s_energy.svg"));
}

#[test]
fn design_for_three_channels_counts_table_s2() {
    let d = scratch("cli", "design");
    let v = json(&airloop(&d, &["design", "--channels", "3", "--json"]));
    let s = v["strategies"].as_array().unwrap();
    let by = |name: &str| s.iter().find(|c| c["strategy"] == name).unwrap();
    assert_eq!(by("DIDO")["valves"], 6);
    assert_eq!(by("EEAR")["valves"], 6);
    assert_eq!(by("EEAR")["buffers"], 3);
    assert_eq!(by("IEAR")["valves"], 9);
    let o = airloop(&d, &["design", "--channels", "3"]);
    let text = stdout(&o);
    assert!(text.contains("1 <= N < 5"), "{text}");
    let row = |name: &str| text.lines().find(|l| l.starts_with(name)).unwrap().to_string();
    let cols = |l: String| l.split_whitespace().map(String::from).collect::<Vec<_>>();
    assert_eq!(cols(row("IEAR"))[4], "9");
    assert_eq!(cols(row("EEAR"))[4..6], ["6".to_string(), "3".to_string()]);
    let v = json(&airloop(&d, &["design", "--channels", "3", "--directivity", "--json"]));
    assert_eq!(v["strategies"][2]["valves"], 18);
}

#[test]
fn design_by_simulation_shows_iear_ahead_for_three_channels() {
    let d = scratch("cli", "design-sim");
    let v = json(&airloop(&d, &["design", "--channels", "3", "--simulate", "--json"]));
    let rows = v["simulated"].as_array().unwrap();
    let f = |m: &str| {
        rows.iter().find(|r| r["mechanism"] == m).unwrap()["frequency_hz"]
            .as_f64()
            .unwrap()
    };
    assert!(f("iear") > 1.2 * f("dido"), "IEAR {} vs DIDO {}", f("iear"), f("dido"));
    let o = airloop(&d, &["design", "--channels", "20", "--simulate"]);
    assert!(
        !o.status.success() && stderr(&o).contains("2 to 16 channels"),
        "{}",
        stderr(&o)
    );
}

#[test]
fn a_bad_pressure_is_refused_with_a_clear_message_and_a_failure_code() {
    let d = scratch("cli", "bad-p");
    let o = airloop(&d, &["run", "double_bellows", "--p-high", "75kPax"]);
    assert!(!o.status.success());
    let e = stderr(&o);
    assert!(
        e.contains("--p-high") && e.contains("75kPax") && e.contains("kPa"),
        "{e}"
    );
    let o = airloop(&d, &["run", "double_bellows", "--p-high", "5kPa"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("must be above --p-low 10 kPa"), "{}", stderr(&o));
    let o = airloop(&d, &["sweep", "double_bellows", "--p-high", "100kPa..50kPa:10kPa"]);
    assert!(
        !o.status.success() && stderr(&o).contains("below the start"),
        "{}",
        stderr(&o)
    );
    let o = airloop(&d, &["run", "no_such_system"]);
    assert!(
        !o.status.success() && stderr(&o).contains("no_such_system"),
        "{}",
        stderr(&o)
    );
    let o = airloop(&d, &["run", "double_bellows", "--trace", "t.xlsx"]);
    assert!(
        !o.status.success() && stderr(&o).contains("must be .csv or .parquet"),
        "{}",
        stderr(&o)
    );
    assert!(!stderr(&o).contains("panicked"));
}

/// 30 s of a 1 Hz rhythm: inlet on for 0.4 s of each second, pump drawing 10 W.
fn square_wave_log(nan_at_sample: Option<usize>) -> String {
    let mut csv = String::from("t_s,p_tank_kpa,p_c1_kpa,valve_inlet1,valve_outlet1,pump,pump_power_w\n");
    for i in 0..=3000 {
        let t = i as f64 * 0.01;
        let on = (i % 100) < 40;
        let p = if nan_at_sample == Some(i) {
            "NaN".to_string()
        } else {
            "120".into()
        };
        csv += &format!(
            "{t},{p},{},{},{},1,10\n",
            if on { 70 } else { 10 },
            on as u8,
            (!on) as u8
        );
    }
    csv
}

#[test]
fn analyze_gives_the_indicators_of_a_known_log() {
    let d = scratch("cli", "analyze");
    std::fs::write(d.join("log.csv"), square_wave_log(None)).unwrap();
    let v = json(&airloop(&d, &["analyze", "log.csv", "--valve-power", "1.5W", "--json"]));
    let r = &v["results"][0];
    assert!(r["steady"].as_bool().unwrap());
    assert!((r["frequency_hz"].as_f64().unwrap() - 1.0).abs() < 1e-6);
    // One valve energized at every instant (inlet or outlet): N = 1, P = 1.5 + 10 W.
    assert!((r["valves_on_avg"].as_f64().unwrap() - 1.0).abs() < 1e-6);
    assert!((r["power_w"].as_f64().unwrap() - 11.5).abs() < 1e-6);
    assert!((r["energy_mwh_per_cycle"].as_f64().unwrap() - 11.5 / 3.6).abs() < 1e-6);
}

#[test]
fn analyze_of_a_log_with_nan_fails_naming_the_row() {
    let d = scratch("cli", "analyze-nan");
    // Sample 5 is on file line 7 (header = line 1).
    std::fs::write(d.join("log.csv"), square_wave_log(Some(5))).unwrap();
    let o = airloop(&d, &["analyze", "log.csv"]);
    assert_eq!(o.status.code(), Some(1));
    let e = stderr(&o);
    assert!(e.contains("line 7") && e.contains("p_tank_kpa"), "{e}");
}

#[test]
fn a_simulated_trace_reads_back_through_analyze_with_the_same_frequency() {
    let d = scratch("cli", "roundtrip");
    let run = json(&airloop(
        &d,
        &[
            "run",
            "double_bellows",
            "--mechanism",
            "dido",
            "--duration",
            "30s",
            "--trace",
            "t.csv",
            "--json",
        ],
    ));
    let f_run = run["results"][0]["frequency_hz"].as_f64().unwrap();
    let back = json(&airloop(&d, &["analyze", "t.csv", "--window", "15s", "--json"]));
    let f_log = back["results"][0]["frequency_hz"].as_f64().unwrap();
    assert!((f_log / f_run - 1.0).abs() < 0.02, "run {f_run} Hz, log {f_log} Hz");
}

#[test]
fn run_plots_are_written_in_the_format_the_extension_names() {
    let d = scratch("cli", "plots");
    let o = airloop(
        &d,
        &[
            "run",
            "double_bellows",
            "--mechanism",
            "iear",
            "--duration",
            "30s",
            "--plot",
            "p/iear.svg",
        ],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let svg = String::from_utf8(non_empty(&d.join("p/iear.svg"))).unwrap();
    assert!(svg.starts_with("<svg") && svg.contains("gauge pressure (kPa)") && svg.contains("IEAR tank"));
    let valves = String::from_utf8(non_empty(&d.join("p/iear-valves.svg"))).unwrap();
    assert!(valves.contains("inlet1") && valves.contains("IEAR open degree"));
    let o = airloop(
        &d,
        &[
            "run",
            "double_bellows",
            "--duration",
            "30s",
            "--plot",
            "p/dido.png",
            "--mechanism",
            "dido",
        ],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(non_empty(&d.join("p/dido.png")).starts_with(b"\x89PNG"));
    assert!(non_empty(&d.join("p/dido-valves.png")).starts_with(b"\x89PNG"));
    let o = airloop(&d, &["run", "double_bellows", "--plot", "p/x.pdf"]);
    assert!(!o.status.success() && stderr(&o).contains(".svg or .png"));
}

#[test]
fn stats_groups_repeats_and_propagates_the_error_of_e() {
    let d = scratch("cli", "stats");
    let csv = "mechanism,frequency_hz,tank_pressure_kpa,valve_power_w,pump_power_w\n\
               dido,0.48,74,2,8\ndido,0.50,74,2,8\ndido,0.49,74,2,8\n\
               iear,0.98,75,2,8\niear,1.00,75,2,8\n";
    std::fs::write(d.join("r.csv"), csv).unwrap();
    let o = airloop(&d, &["stats", "r.csv", "--json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: Value = serde_json::from_str(&stdout(&o)).unwrap();
    let g = v["groups"].as_array().unwrap();
    assert_eq!(g.len(), 2);
    let s = &g[0]["stats"];
    assert_eq!(s["n"], 3);
    assert!((s["frequency_hz"]["mean"].as_f64().unwrap() - 0.49).abs() < 1e-12);
    assert!((s["frequency_hz"]["std"].as_f64().unwrap() - 0.01).abs() < 1e-12);
    // σ_P = 0 here, so σ_e = P̄·σ_f/f̄² (J), in mWh.
    let sigma_e = 10.0 * 0.01 / (0.49f64 * 0.49) / 3.6;
    assert!((s["energy_mwh_per_cycle"]["std"].as_f64().unwrap() - sigma_e).abs() < 1e-9);
}

#[test]
fn systems_lists_the_default_and_show_resolves_it() {
    let d = scratch("cli", "systems");
    let o = airloop(&d, &["systems"]);
    assert!(stdout(&o).lines().next().unwrap().starts_with("double_bellows"));
    let o = airloop(&d, &["show", "double_bellows", "--resolved", "--json"]);
    let v: Value = serde_json::from_str(&stdout(&o)).unwrap();
    assert_eq!(v["name"], "double_bellows");
    let o = airloop(&d, &["show", "double_bellows", "--resolved"]);
    let t = stdout(&o);
    assert!(o.status.success() && t.contains("[[node]]"), "{t}");
}
