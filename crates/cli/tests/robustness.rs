//! Bad or extreme input to the binary, from the robustness report (issue 8): each test ends in
//! a clear error, or the correct result, where the report found a crash, a silent wrong answer
//! or an unclear message.

mod common;
use common::*;

use std::path::Path;

use serde_json::Value;

/// The indicator fields `run` and `analyze` share.
const SHARED: [&str; 7] = [
    "frequency_hz",
    "tank_pressure_kpa",
    "valves_on_avg",
    "valve_power_w",
    "pump_power_w",
    "power_w",
    "energy_mwh_per_cycle",
];

fn first(v: &Value) -> &Value {
    &v["results"][0]
}

fn files_in(d: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(d)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

fn assert_round_trip(system: &str, trace: &str, extra: &[&str]) {
    let d = scratch("robustness", &format!("round-trip-{system}-{trace}"));
    let mut args = vec!["--json", "run", system, "--trace", trace];
    args.extend_from_slice(extra);
    let run = json(&airloop(&d, &args));
    let analyzed = json(&airloop(&d, &["--json", "analyze", trace]));
    let (r, a) = (first(&run), first(&analyzed));
    assert_eq!(r["steady"], a["steady"], "{system} {trace}");
    for k in SHARED {
        let (x, y) = (r[k].as_f64().unwrap(), a[k].as_f64().unwrap());
        // The same samples, the same cycle boundaries, the same sums: only the gauge↔absolute
        // conversion of the written pressures (kPa·1e3 + p_a) may differ, by an ulp or so.
        assert!(
            (x - y).abs() <= 1e-9 * x.abs(),
            "{system} {trace}: {k} run {x} vs analyze {y}"
        );
    }
}

#[test]
fn a_csv_trace_analysed_gives_the_runs_indicators() {
    // Before: analyze assumed 2 W per valve (P = 13.81 W) where the run said 14.46 W, and took
    // the inlet valve's edges (0.17 s after the controller's cycle starts) as cycle starts.
    assert_round_trip("double_bellows", "t.csv", &[]);
}

#[test]
fn a_parquet_trace_analysed_gives_the_runs_indicators() {
    assert_round_trip("double_bellows", "t.parquet", &["--mechanism", "dido"]);
}

#[test]
fn a_short_run_analysed_uses_the_runs_shortened_window() {
    // 12 s: the run averages over its last 6 s (half the duration), and so must analyze
    assert_round_trip("double_bellows", "short.csv", &["--duration", "12s"]);
}

fn write(d: &Path, name: &str, text: &str) -> String {
    std::fs::write(d.join(name), text).unwrap();
    name.to_string()
}

/// A 1 Hz log of 30 s in the measured-log format, with `cell` as every pump-power cell.
fn log(pump_power: impl Fn(usize) -> String) -> String {
    let mut s = String::from("t_s,p_tank_kpa,valve_in1,pump_power_w\n");
    for i in 0..=3000 {
        s += &format!("{},120,{},{}\n", i as f64 * 0.01, u8::from(i % 100 < 40), pump_power(i));
    }
    s
}

#[test]
fn analyze_refuses_a_negative_power_naming_line_and_value_in_short_form() {
    // S7: P = −4.98e295 W, printed with 296 digits
    let d = scratch("robustness", "negative-power");
    let f = write(
        &d,
        "neg.csv",
        &log(|i| if i == 1500 { "-1e300".into() } else { "10".into() }),
    );
    let o = airloop(&d, &["analyze", &f]);
    let e = stderr(&o);
    assert!(!o.status.success());
    assert!(
        e.contains("pump_power_w") && e.contains("line 1502") && e.contains("-1e300 W"),
        "{e}"
    );
    assert!(e.len() < 300, "{e}");
}

#[test]
fn analyze_refuses_two_columns_for_one_quantity_with_both_positions() {
    let d = scratch("robustness", "dup-log");
    let f = write(
        &d,
        "dup.csv",
        "t_s,p_tank_kpa,pump_power_w,valve_in1,pump_power_w\n0,1,1,0,1\n",
    );
    let e = stderr(&airloop(&d, &["analyze", &f]));
    assert!(e.contains("'pump_power_w'") && e.contains("columns 3 and 5"), "{e}");
}

#[test]
fn stats_refuses_duplicate_and_negative_columns_and_names_group_lines() {
    let d = scratch("robustness", "stats");
    let head = "mechanism,frequency_hz,tank_pressure_kpa,valve_power_w,pump_power_w";
    // S7: the second frequency_hz (999) was ignored silently
    let f = write(
        &d,
        "dup.csv",
        &format!("{head},frequency_hz\ndido,1,120,1,3,999\ndido,1,120,1,3,999\n"),
    );
    let e = stderr(&airloop(&d, &["stats", &f]));
    assert!(e.contains("'frequency_hz'") && e.contains("columns 2 and 6"), "{e}");
    let f = write(&d, "neg.csv", &format!("{head}\ndido,1,120,1,-1000\ndido,1,120,1,3\n"));
    let e = stderr(&airloop(&d, &["stats", &f]));
    assert!(
        e.contains("pump_power_w") && e.contains("line 2") && e.contains("negative"),
        "{e}"
    );
    // U7: a group of one run is told with its line
    let f = write(
        &d,
        "one.csv",
        &format!("{head}\ndido,1,120,1,3\niear,1,120,1,3\ndido,1,120,1,3\n"),
    );
    let e = stderr(&airloop(&d, &["stats", &f]));
    assert!(e.contains("mechanism=iear") && e.contains("(line 3)"), "{e}");
}

#[test]
fn analyze_refuses_a_device_and_a_log_beyond_its_size_limit_naming_the_flag() {
    // D5: /dev/zero was read until memory ran out
    let d = scratch("robustness", "bounded");
    let e = stderr(&airloop(&d, &["analyze", "/dev/zero"]));
    assert!(e.contains("not a regular file"), "{e}");
    let e = stderr(&airloop(&d, &["stats", "/dev/zero"]));
    assert!(e.contains("not a regular file"), "{e}");
    let f = write(&d, "log.csv", &log(|_| "10".into()));
    let e = stderr(&airloop(&d, &["analyze", &f, "--max-log-bytes", "1000"]));
    assert!(e.contains("1000 bytes") && e.contains("--max-log-bytes"), "{e}");
    assert!(airloop(&d, &["analyze", &f]).status.success());
}

#[test]
fn analyze_refuses_a_log_cut_inside_its_last_cell() {
    // I1b: `10.` of a cut `10.5` is a number; only the missing line end tells the cut
    let d = scratch("robustness", "cut");
    let mut text = log(|_| "10.5".into());
    text.truncate(text.len() - 2);
    let f = write(&d, "cut.csv", &text);
    let e = stderr(&airloop(&d, &["analyze", &f]));
    assert!(e.contains("line 3002") && e.contains("no line end"), "{e}");
}

#[test]
fn a_negative_quantity_is_a_value_whose_option_is_named() {
    // U1: "unexpected argument '-5'" with a wrong tip
    let d = scratch("robustness", "negative-option");
    let e = stderr(&airloop(&d, &["run", "double_bellows", "--p-high", "-5kPa"]));
    assert!(e.contains("--p-high -5 kPa"), "{e}");
    let e = stderr(&airloop(&d, &["run", "double_bellows", "--p-low", "-5kPa"]));
    assert!(e.contains("--p-low -5 kPa"), "{e}");
    let e = stderr(&airloop(&d, &["analyze", "x.csv", "--valve-power", "-1W"]));
    assert!(e.contains("--valve-power") && e.contains("must not be negative"), "{e}");
    // S7: an unknown mechanism was accepted as a label
    let e = stderr(&airloop(&d, &["analyze", "x.csv", "--mechanism", "turbo"]));
    assert!(e.contains("unknown mechanism 'turbo'") && e.contains("dido"), "{e}");
    let e = stderr(&airloop(&d, &["run", "double_bellows", "--duration", "-1s"]));
    assert!(e.contains("--duration") && e.contains("positive"), "{e}");
}

#[test]
fn a_sweep_grid_beyond_the_run_limit_is_refused_before_it_starts() {
    // D2: a 9,901 × 9,901 grid aborted on a 5.1 GB allocation
    let d = scratch("robustness", "grid");
    let o = airloop(
        &d,
        &[
            "sweep",
            "double_bellows",
            "--p-high",
            "20kPa..119kPa:10Pa",
            "--dp",
            "1kPa..10.9kPa:1Pa",
            "--no-plots",
            "--out",
            "sw.csv",
        ],
    );
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{e}");
    assert!(e.contains("98039702 runs") && e.contains("--max-runs"), "{e}");
    let e = stderr(&airloop(
        &d,
        &[
            "sweep",
            "double_bellows",
            "--p-high",
            "50kPa,60kPa",
            "--max-runs",
            "1",
            "--out",
            "s.csv",
        ],
    ));
    assert!(e.contains("at most 1 are allowed"), "{e}");
    assert!(files_in(&d).is_empty(), "{:?}", files_in(&d));
}

#[test]
fn a_sweep_step_that_overflows_the_point_count_is_an_error_naming_the_option() {
    // S1: 1e-300 Pa overflowed the count to 0: `{"results": []}`, exit 0
    let d = scratch("robustness", "step");
    let o = airloop(
        &d,
        &[
            "--json",
            "sweep",
            "double_bellows",
            "--p-high",
            "50kPa..100kPa:1e-300Pa",
            "--no-plots",
            "--out",
            "s1.csv",
        ],
    );
    let e = stderr(&o);
    assert!(!o.status.success());
    assert!(e.contains("--p-high") && e.contains("at most 1000000"), "{e}");
    assert!(stdout(&o).is_empty() && !d.join("s1.csv").exists());
}

#[test]
fn a_run_too_short_for_two_samples_names_the_minimum_duration() {
    // U6: "the record has 1 samples"
    let d = scratch("robustness", "short");
    let e = stderr(&airloop(&d, &["run", "double_bellows", "--duration", "1e-9s"]));
    assert!(e.contains("1e-9 s") && e.contains("at least 0.001 s"), "{e}");
}

/// Runs `args` in `d` with the file size limited to 64 KiB, as a full disk would cut a write.
fn with_file_size_limit(d: &Path, args: &[&str]) -> std::process::Output {
    let quoted: Vec<String> = args.iter().map(|a| format!("'{a}'")).collect();
    std::process::Command::new("bash")
        .arg("-c")
        .arg(format!(
            "ulimit -f 64; trap '' XFSZ; exec '{}' {}",
            env!("CARGO_BIN_EXE_airloop"),
            quoted.join(" ")
        ))
        .current_dir(d)
        .output()
        .expect("bash starts")
}

#[test]
fn a_failed_write_leaves_no_file_under_the_final_name_and_no_temporary_file() {
    // I1: every writer left a truncated file under its final name
    for (name, args) in [
        (
            "trace-csv",
            vec!["run", "double_bellows", "--duration", "10s", "--trace", "out.csv"],
        ),
        (
            "trace-parquet",
            vec!["run", "double_bellows", "--duration", "10s", "--trace", "out.parquet"],
        ),
        (
            "plot-svg",
            vec!["run", "double_bellows", "--duration", "10s", "--plot", "out.svg"],
        ),
        (
            "plot-png",
            vec!["run", "double_bellows", "--duration", "10s", "--plot", "out.png"],
        ),
    ] {
        let d = scratch("robustness", &format!("full-{name}"));
        let o = with_file_size_limit(&d, &args);
        assert!(!o.status.success(), "{name}: {}", stderr(&o));
        assert!(stderr(&o).contains("out."), "{name}: {}", stderr(&o));
        assert!(files_in(&d).is_empty(), "{name}: {:?}", files_in(&d));
    }
}

#[test]
fn a_sweep_csv_that_cannot_be_put_in_place_leaves_no_temporary_file() {
    // the final name is taken by a folder: the rename fails after the temporary file is whole
    let d = scratch("robustness", "sweep-write");
    std::fs::create_dir_all(d.join("s.csv")).unwrap();
    let args = [
        "sweep",
        "double_bellows",
        "--p-high",
        "60kPa",
        "--mechanism",
        "dido",
        "--duration",
        "5s",
        "--no-plots",
        "--out",
    ];
    let o = airloop(&d, &[&args[..], &["s.csv"]].concat());
    assert!(!o.status.success());
    assert!(stderr(&o).contains("s.csv"), "{}", stderr(&o));
    assert_eq!(files_in(&d), vec!["s.csv".to_string()]);
    let ok = airloop(&d, &[&args[..], &["good/s.csv"]].concat());
    assert!(ok.status.success(), "{}", stderr(&ok));
    assert_eq!(files_in(&d.join("good")), vec!["s.csv".to_string()]);
}

#[test]
fn a_reader_that_stops_reading_is_no_panic() {
    // `airloop design | head -1` panicked ("failed printing to stdout: Broken pipe", exit 101)
    let (reader, writer) = std::io::pipe().unwrap();
    drop(reader); // every write to the pipe now fails with EPIPE
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_airloop"))
        .args(["design", "--channels", "3"])
        .stdout(writer)
        .output()
        .unwrap();
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(141), "{e}");
    assert!(!e.contains("panicked"), "{e}");
}
