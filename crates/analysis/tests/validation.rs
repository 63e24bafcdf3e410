//! Bad input gives an error naming the column and the row (or file line), never a panic.

use airloop_analysis::{
    AnalysisError, CycleSource, GapRule, IndicatorConfig, LogCsvOptions, P_ATM_PA, PumpPower, Record, RowRef, analyze,
    read_log_csv,
};

fn times(n: usize) -> Vec<f64> {
    (0..n).map(|i| i as f64 * 0.01).collect()
}

#[test]
fn nan_in_tank_pressure_is_reported_at_its_sample() {
    let mut p = vec![2e5; 10];
    p[5] = f64::NAN;
    let e = Record::builder(times(10), p).build().unwrap_err();
    assert!(
        matches!(
            e,
            AnalysisError::NotFinite { ref column, row: RowRef::Sample(5), .. } if column == "p_tank"
        ),
        "{e}"
    );
}

#[test]
fn unsorted_and_duplicate_times_are_told_apart_with_their_sample() {
    let mut t = times(10);
    t.swap(3, 4);
    let e = Record::builder(t, vec![2e5; 10]).build().unwrap_err();
    assert!(
        matches!(
            e,
            AnalysisError::UnsortedTime {
                row: RowRef::Sample(4),
                ..
            }
        ),
        "{e}"
    );
    let mut t = times(10);
    t[7] = t[6];
    let e = Record::builder(t, vec![2e5; 10]).build().unwrap_err();
    assert!(
        matches!(
            e,
            AnalysisError::DuplicateTime {
                row: RowRef::Sample(7),
                ..
            }
        ),
        "{e}"
    );
}

#[test]
fn a_gap_larger_than_ten_median_steps_is_an_error_unless_the_rule_is_off() {
    let mut t = times(100);
    for x in &mut t[60..] {
        *x += 0.5; // 0.51 s step before sample 60
    }
    let e = Record::builder(t.clone(), vec![2e5; 100]).build().unwrap_err();
    assert!(
        matches!(
            e,
            AnalysisError::TimeGap {
                row: RowRef::Sample(60),
                ..
            }
        ),
        "{e}"
    );
    assert!(
        Record::builder(t.clone(), vec![2e5; 100])
            .gap_rule(GapRule::None)
            .build()
            .is_ok()
    );
    let e = Record::builder(t, vec![2e5; 100])
        .gap_rule(GapRule::MaxStep(0.05))
        .build()
        .unwrap_err();
    assert!(matches!(e, AnalysisError::TimeGap { max_step_s, .. } if max_step_s == 0.05));
}

#[test]
fn column_length_mismatch_names_the_column() {
    let e = Record::builder(times(10), vec![2e5; 10])
        .valve("in1", vec![false; 9])
        .build()
        .unwrap_err();
    assert_eq!(
        e,
        AnalysisError::LengthMismatch {
            column: "valve_in1".into(),
            len: 9,
            expected: 10
        }
    );
}

#[test]
fn missing_inlet_valve_and_missing_pump_power_are_clear_errors() {
    let rec = Record::builder(times(10), vec![2e5; 10])
        .valve("out1", vec![false; 10])
        .build()
        .unwrap();
    let e = analyze(&rec, &IndicatorConfig::new(1.0), PumpPower::Measured).unwrap_err();
    assert!(matches!(e, AnalysisError::MissingColumn { .. }), "{e}");
    assert!(e.to_string().contains("out1"), "lists the valves present: {e}");

    let mut config = IndicatorConfig::new(1.0);
    config.cycles = CycleSource::ValveRisingEdge("out1".into());
    // no rising edge at all: too few cycles, not a panic
    let e = analyze(&rec, &config, PumpPower::Measured).unwrap_err();
    assert!(matches!(e, AnalysisError::TooFewCycles { found: 0, .. }), "{e}");
}

#[test]
fn cycle_start_outside_the_record_is_rejected() {
    let e = Record::builder(times(10), vec![2e5; 10])
        .cycle_starts_s(vec![0.0, 0.05, 0.2])
        .build()
        .unwrap_err();
    assert!(matches!(e, AnalysisError::BadCycleStart { index: 2, .. }), "{e}");
}

const HEADER: &str = "t_s,p_tank_kpa,p_c1_kpa,valve_in1,pump,pump_power_w,temp_c\n";

fn csv_rows(n: usize) -> Vec<String> {
    (0..n)
        .map(|i| format!("{},120,{},{},1,10.5,21", i as f64 * 0.01, i, (i % 10 < 3) as u8))
        .collect()
}

fn read(rows: &[String]) -> Result<airloop_analysis::MeasuredLog, AnalysisError> {
    let text = format!("{HEADER}{}\n", rows.join("\n"));
    read_log_csv(text.as_bytes(), &LogCsvOptions::default())
}

#[test]
fn csv_log_converts_gauge_kpa_to_absolute_pa_and_lists_ignored_columns() {
    let log = read(&csv_rows(20)).unwrap();
    assert_eq!(log.record.p_tank_abs_pa()[0], 120e3 + P_ATM_PA);
    assert_eq!(log.record.chamber("c1").unwrap()[3], 3e3 + P_ATM_PA);
    assert_eq!(log.record.valve("in1").unwrap()[..4], [true, true, true, false]);
    assert_eq!(log.ignored_columns, vec!["temp_c".to_string()]);
}

#[test]
fn csv_nan_is_reported_at_its_file_line() {
    let mut rows = csv_rows(20);
    rows[4] = "0.04,NaN,4,0,1,10.5,21".into(); // data row 4 = line 6
    let e = read(&rows).unwrap_err();
    // NaN != NaN, so match on the fields rather than compare the error
    assert!(
        matches!(e, AnalysisError::NotFinite { ref column, row: RowRef::Line(6), .. } if column == "p_tank_kpa"),
        "{e}"
    );
}

#[test]
fn csv_unsorted_time_and_gap_are_reported_at_their_file_line() {
    let mut rows = csv_rows(20);
    rows[8] = "0.065,120,8,0,1,10.5,21".into(); // before row 7 (0.07): line 10
    let e = read(&rows).unwrap_err();
    assert!(
        matches!(
            e,
            AnalysisError::UnsortedTime {
                row: RowRef::Line(10),
                ..
            }
        ),
        "{e}"
    );

    let mut rows = csv_rows(40);
    rows[30] = "0.9,120,8,0,1,10.5,21".into(); // 0.29 → 0.9: gap before line 32
    rows.truncate(31);
    let e = read(&rows).unwrap_err();
    assert!(
        matches!(
            e,
            AnalysisError::TimeGap {
                row: RowRef::Line(32),
                ..
            }
        ),
        "{e}"
    );
    assert!(e.to_string().contains("line 32"));
}

#[test]
fn csv_empty_cell_and_bad_valve_value_name_column_and_line() {
    let mut rows = csv_rows(5);
    rows[2] = "0.02,,2,0,1,10.5,21".into();
    let e = read(&rows).unwrap_err();
    assert!(
        matches!(e, AnalysisError::Parse { ref column, row: RowRef::Line(4), .. } if column == "p_tank_kpa"),
        "{e}"
    );
    let mut rows = csv_rows(5);
    rows[1] = "0.01,120,1,2,1,10.5,21".into();
    let e = read(&rows).unwrap_err();
    assert!(
        matches!(e, AnalysisError::Parse { ref column, row: RowRef::Line(3), expected: "0 or 1", .. } if column == "valve_in1"),
        "{e}"
    );
}

#[test]
fn csv_unknown_unit_names_the_column_and_the_allowed_units() {
    for (header, unit) in [
        ("t_min,p_tank_kpa\n", "min"),
        ("t_s,p_tank_psi\n", "psi"),
        ("t_s,p_tank_kpa,pump_power_kw\n", "kw"),
        ("t_s,p_tank\n", ""),
    ] {
        let e = read_log_csv(header.as_bytes(), &LogCsvOptions::default()).unwrap_err();
        match &e {
            AnalysisError::UnknownUnit { unit: u, allowed, .. } => {
                assert_eq!(u, unit, "{header}");
                assert!(!allowed.is_empty());
            }
            other => panic!("{header}: expected UnknownUnit, got {other}"),
        }
    }
}

#[test]
fn csv_without_tank_pressure_is_a_missing_column() {
    let e = read_log_csv("t_s,p_c1_kpa\n0,1\n".as_bytes(), &LogCsvOptions::default()).unwrap_err();
    assert!(matches!(e, AnalysisError::MissingColumn { ref column, .. } if column == "p_tank_kpa"));
}

#[test]
fn csv_two_columns_for_one_quantity_name_both_positions() {
    // S7: the same name twice, and one quantity under two units
    for (header, second, first, column) in [
        ("t_s,p_tank_kpa,pump_power_w,pump_power_w\n", 4, 3, "pump_power_w"),
        (
            "t_s,p_tank_kpa,p_c1_kpa,p_c1_bar\n",
            4,
            3,
            "p_c1_bar' (the same quantity as 'p_c1_kpa')",
        ),
    ] {
        let e = read_log_csv(format!("{header}0,1,1,1\n").as_bytes(), &LogCsvOptions::default()).unwrap_err();
        assert_eq!(
            e,
            AnalysisError::DuplicateColumn {
                column: column.into(),
                first,
                second
            },
            "{header}"
        );
        assert!(e.to_string().contains(&format!("columns {first} and {second}")), "{e}");
    }
}

#[test]
fn csv_negative_pump_power_is_refused_at_its_line_in_short_form() {
    // S7: −1e300 W used to give P = −4.98e295 W, printed with 296 digits
    let mut rows = csv_rows(20);
    rows[5] = "0.05,120,5,0,1,-1e300,21".into(); // line 7
    let e = read(&rows).unwrap_err();
    assert!(
        matches!(e, AnalysisError::Negative { ref column, row: RowRef::Line(7), .. } if column == "pump_power_w"),
        "{e}"
    );
    assert!(e.to_string().contains("-1e300 W"), "{e}");
}

#[test]
fn csv_cut_inside_its_last_cell_is_refused_naming_the_line() {
    // I1b: `8.` of a cell `8.2004` cut by a full disk parses as a number; only the missing line
    // end tells the cut
    let rows = csv_rows(20);
    let mut text = format!("{HEADER}{}\n", rows.join("\n"));
    text.truncate(text.len() - 3); // "…,10.5,21\n" → "…,10.5,"
    text.push('2'); // a well-formed but cut last cell
    let e = read_log_csv(text.as_bytes(), &LogCsvOptions::default()).unwrap_err();
    assert_eq!(e, AnalysisError::TruncatedLastLine { line: 21 });
    // the same file with its line end is fine
    text.push('\n');
    read_log_csv(text.as_bytes(), &LogCsvOptions::default()).unwrap();
}

#[test]
fn csv_input_beyond_the_size_limit_is_refused_not_read_without_bound() {
    // D5: /dev/zero used to be read until memory ran out
    let options = LogCsvOptions {
        max_bytes: 10_000,
        ..LogCsvOptions::default()
    };
    let e = read_log_csv(std::io::repeat(b'0'), &options).unwrap_err();
    assert_eq!(e, AnalysisError::TooLarge { limit_bytes: 10_000 });
    let rows = csv_rows(20);
    let text = format!("{HEADER}{}\n", rows.join("\n"));
    let exact = LogCsvOptions {
        max_bytes: text.len() as u64,
        ..LogCsvOptions::default()
    };
    read_log_csv(text.as_bytes(), &exact).unwrap();
    let e = airloop_analysis::read_log_csv_path("/dev/zero", &LogCsvOptions::default()).unwrap_err();
    assert!(matches!(e, AnalysisError::NotAFile { .. }), "{e}");
}

#[test]
fn a_wide_header_is_read_in_linear_time() {
    // H4: 80,000 columns took 19.7 s (quadratic duplicate checks); linear, it is ~0.1 s. The
    // bound is loose for a loaded machine or a debug build, and still 5x below the old time.
    let n = 80_000;
    let mut text = String::from("t_s,p_tank_kpa");
    for i in 0..n {
        text += &format!(",p_c{i}_kpa");
    }
    for t in ["0", "0.001"] {
        text += &format!("\n{t},0{}", ",0".repeat(n));
    }
    text.push('\n');
    let start = std::time::Instant::now();
    let log = read_log_csv(text.as_bytes(), &LogCsvOptions::default()).unwrap();
    assert_eq!(log.record.chamber_names().count(), n);
    let s = start.elapsed().as_secs_f64();
    assert!(s < 4.0, "{n} columns took {s} s");
}

#[test]
fn a_measured_valve_power_column_replaces_n_times_p_valve() {
    // 1 Hz, inlet on 40 % of the time; the valve draws 3 W (not the configured 1.5 W)
    let mut csv = String::from("t_s,p_tank_kpa,valve_in1,pump_power_w,valves_power_w\n");
    for i in 0..=3000 {
        let on = (i % 100) < 40;
        csv += &format!(
            "{},120,{},10,{}\n",
            i as f64 * 0.01,
            on as u8,
            if on { 3.0 } else { 0.0 }
        );
    }
    let log = read_log_csv(csv.as_bytes(), &LogCsvOptions::default()).unwrap();
    let ind = analyze(&log.record, &IndicatorConfig::new(1.5), PumpPower::Measured).unwrap();
    let ind = ind.indicators();
    assert!((ind.valve_power_w - 0.4 * 3.0).abs() < 1e-9, "{}", ind.valve_power_w);
    assert!((ind.power_per_valve_w - 3.0).abs() < 1e-9);
    let mut per_valve = IndicatorConfig::new(1.5);
    per_valve.valve_power = airloop_analysis::ValvePower::PerValve;
    let ind = analyze(&log.record, &per_valve, PumpPower::Measured).unwrap();
    assert!((ind.indicators().valve_power_w - 0.4 * 1.5).abs() < 1e-9);
}
