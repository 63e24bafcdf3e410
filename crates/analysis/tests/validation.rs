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
