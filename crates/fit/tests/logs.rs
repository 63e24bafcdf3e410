//! Every bad-log case gives the right error, naming row (file line, header = 1) and column.

mod common;

use airloop_fit::{LogError, LogLimits, read_flow_log, read_pump_log, read_valve_pulse_log};

/// A clean pump log of `n` rows at 1 kHz, as lines (header first).
fn pump_lines(n: usize) -> Vec<String> {
    let mut v = vec!["t_s,p_tank_kpa".to_string()];
    v.extend((0..n).map(|i| format!("{:.3},{:.3}", i as f64 * 1e-3, 10.0 + i as f64 * 0.01)));
    v
}

fn pump(lines: &[String]) -> Result<airloop_fit::PumpLog, LogError> {
    read_pump_log((lines.join("\n") + "\n").as_bytes(), LogLimits::default())
}

/// Replaces data row `i` (0-based data index → file row i + 2).
fn with_row(mut lines: Vec<String>, i: usize, row: &str) -> Vec<String> {
    lines[i + 1] = row.to_string();
    lines
}

#[test]
fn a_clean_pump_log_reads_as_absolute_pascal() {
    let log = pump(&pump_lines(30)).unwrap();
    assert_eq!(log.t_s.len(), 30);
    assert!((log.p_tank_pa[0] - 111_325.0).abs() < 1e-9);
    assert!(log.power_w.is_none());
}

#[test]
fn headers_are_case_insensitive_and_extra_columns_are_ignored() {
    let mut lines = vec!["T_S, P_Tank_kPa ,note,power_w".to_string()];
    lines.extend((0..30).map(|i| format!("{},{},x,{}", i as f64 * 1e-3, 5.0, 4.5)));
    let log = pump(&lines).unwrap();
    assert_eq!(log.power_w.unwrap()[3], 4.5);
}

#[test]
fn nan_inf_and_empty_cells_name_row_and_column() {
    for (bad, value) in [
        ("0.005,NaN", "NaN"),
        ("0.005,inf", "inf"),
        ("0.005,", ""),
        ("0.005,12kPa", "12kPa"),
    ] {
        match pump(&with_row(pump_lines(30), 5, bad)) {
            Err(LogError::NotFinite { row, column, value: v }) => {
                assert_eq!((row, column.as_str(), v.as_str()), (7, "p_tank_kpa", value));
            }
            other => panic!("{bad}: {other:?}"),
        }
    }
    match pump(&with_row(pump_lines(30), 2, "-inf,1.0")) {
        Err(LogError::NotFinite { row: 4, column, .. }) => assert_eq!(column, "t_s"),
        other => panic!("{other:?}"),
    }
}

#[test]
fn a_gap_above_five_median_steps_is_reported_at_the_row_after_it() {
    let mut lines = pump_lines(40);
    for (i, line) in lines.iter_mut().enumerate().skip(21) {
        *line = format!("{:.3},10.0", (i - 1) as f64 * 1e-3 + 0.010);
    }
    match pump(&lines) {
        Err(LogError::Gap {
            row, column, step_s, ..
        }) => {
            assert_eq!((row, column.as_str()), (22, "t_s"));
            assert!((step_s - 0.011).abs() < 1e-9);
        }
        other => panic!("{other:?}"),
    }
    // Four median steps is not a gap.
    let mut lines = pump_lines(40);
    for (i, line) in lines.iter_mut().enumerate().skip(21) {
        *line = format!("{:.3},10.0", (i - 1) as f64 * 1e-3 + 0.003);
    }
    assert!(pump(&lines).is_ok());
}

#[test]
fn unsorted_and_duplicate_times_are_rejected_at_the_offending_row() {
    let unsorted = with_row(pump_lines(30), 10, "0.008,10.0");
    assert!(matches!(
        pump(&unsorted),
        Err(LogError::TimeNotIncreasing { row: 12, .. })
    ));
    let duplicate = with_row(pump_lines(30), 10, "0.009,10.0");
    match pump(&duplicate) {
        Err(LogError::TimeNotIncreasing {
            row,
            column,
            t_s,
            previous_s,
        }) => {
            assert_eq!((row, column.as_str(), t_s, previous_s), (12, "t_s", 0.009, 0.009));
        }
        other => panic!("{other:?}"),
    }
}

#[test]
fn too_few_points_is_an_error_not_a_fit() {
    assert!(matches!(
        pump(&pump_lines(19)),
        Err(LogError::TooFewPoints { n: 19, min: 20, .. })
    ));
    assert!(matches!(pump(&pump_lines(0)), Err(LogError::TooFewPoints { n: 0, .. })));
    assert!(matches!(pump(&[]), Err(LogError::MissingColumn { .. })));
}

#[test]
fn a_missing_column_is_named_with_the_columns_found() {
    let lines = ["test,t_s,p_high_kpa".to_string(), "a,0,1".to_string()];
    match read_flow_log((lines.join("\n") + "\n").as_bytes(), LogLimits::default()) {
        Err(LogError::MissingColumn { column, found, .. }) => {
            assert_eq!(column, "p_low_kpa");
            assert_eq!(found, "test, t_s, p_high_kpa");
        }
        other => panic!("{other:?}"),
    }
}

#[test]
fn a_column_in_another_unit_is_refused_with_the_allowed_unit() {
    for (header, unit) in [
        ("t_s,p_tank_psi", "psi"),
        ("t_s,p_tank", "(none)"),
        ("t_ms,p_tank_kpa", "ms"),
    ] {
        let mut lines = pump_lines(30);
        lines[0] = header.to_string();
        let err = pump(&lines).unwrap_err();
        match &err {
            LogError::WrongUnit {
                unit: u,
                allowed,
                expected_header,
                ..
            } => {
                assert_eq!(u, unit);
                assert!(allowed == "kpa" || allowed == "s");
                assert!(err.to_string().contains(expected_header.as_str()), "{err}");
            }
            other => panic!("{header}: {other:?}"),
        }
    }
}

#[test]
fn impossible_values_are_out_of_range() {
    let vacuum = with_row(pump_lines(30), 3, "0.003,-101.4");
    assert!(matches!(pump(&vacuum), Err(LogError::OutOfRange { row: 5, .. })));
    let mut lines = vec!["t_s,p_tank_kpa,power_w".to_string()];
    lines.extend((0..30).map(|i| format!("{},1,{}", i as f64 * 1e-3, if i == 4 { -1.0 } else { 3.0 })));
    match pump(&lines) {
        Err(LogError::OutOfRange { row, column, .. }) => assert_eq!((row, column.as_str()), (6, "power_w")),
        other => panic!("{other:?}"),
    }
}

#[test]
fn a_ragged_row_and_a_duplicate_column_are_reported() {
    let ragged = with_row(pump_lines(30), 7, "0.007,10,3");
    assert!(
        matches!(pump(&ragged), Err(LogError::Csv { row: 9, .. })),
        "{:?}",
        pump(&ragged)
    );
    let mut dup = pump_lines(30);
    dup[0] = "t_s,p_tank_kpa,p_tank_kpa".into();
    for line in dup.iter_mut().skip(1) {
        line.push_str(",1");
    }
    assert!(matches!(pump(&dup), Err(LogError::DuplicateColumn { .. })));
}

#[test]
fn a_pump_log_with_two_tests_is_refused() {
    let mut lines = vec!["test,t_s,p_tank_kpa".to_string()];
    lines.extend((0..60).map(|i| format!("{},{},1", if i < 30 { "a" } else { "b" }, (i % 30) as f64 * 1e-3)));
    assert!(matches!(pump(&lines), Err(LogError::MultipleTests { row: 32, .. })));
}

#[test]
fn flow_tests_are_split_by_label_and_time_restarts_per_test() {
    let mut lines = vec!["test,t_s,p_high_kpa,p_low_kpa".to_string()];
    for label in ["low0", "low10"] {
        lines.extend((0..25).map(|i| format!("{label},{},130,10", i as f64 * 1e-3)));
    }
    let tests = read_flow_log((lines.join("\n") + "\n").as_bytes(), LogLimits::default()).unwrap();
    assert_eq!(
        tests.iter().map(|t| t.label.as_str()).collect::<Vec<_>>(),
        ["low0", "low10"]
    );
    assert_eq!(tests[1].t_s.len(), 25);
    // A test of its own that is too short is named.
    lines.push("short,0,130,10".into());
    match read_flow_log((lines.join("\n") + "\n").as_bytes(), LogLimits::default()) {
        Err(LogError::TooFewPoints { test, n: 1, .. }) => assert_eq!(test, "short"),
        other => panic!("{other:?}"),
    }
}

#[test]
fn a_pulse_length_comes_from_the_column_or_the_caller_and_must_be_constant() {
    let body = |pulse: &dyn Fn(usize) -> String| {
        let mut lines = vec!["t_s,p_tank_kpa,pulse_s".to_string()];
        lines.extend((0..30).map(|i| format!("{},60,{}", i as f64 * 1e-3, pulse(i))));
        lines.join("\n") + "\n"
    };
    let ok = read_valve_pulse_log(body(&|_| "0.1".into()).as_bytes(), None, LogLimits::default()).unwrap();
    assert_eq!(ok[0].pulse_s, 0.1);
    assert_eq!(ok[0].p_other_pa[0], common::P_A);
    let varying = body(&|i| if i == 12 { "0.2".into() } else { "0.1".into() });
    match read_valve_pulse_log(varying.as_bytes(), None, LogLimits::default()) {
        Err(LogError::NotConstant { row, column, .. }) => assert_eq!((row, column.as_str()), (14, "pulse_s")),
        other => panic!("{other:?}"),
    }
    let zero = body(&|_| "0".into());
    assert!(matches!(
        read_valve_pulse_log(zero.as_bytes(), None, LogLimits::default()),
        Err(LogError::OutOfRange { row: 2, .. })
    ));
    let mut lines = vec!["t_s,p_tank_kpa".to_string()];
    lines.extend((0..30).map(|i| format!("{},60", i as f64 * 1e-3)));
    let no_pulse = lines.join("\n") + "\n";
    assert!(matches!(
        read_valve_pulse_log(no_pulse.as_bytes(), None, LogLimits::default()),
        Err(LogError::MissingColumn { .. })
    ));
    let given = read_valve_pulse_log(no_pulse.as_bytes(), Some(0.05), LogLimits::default()).unwrap();
    assert_eq!(given[0].pulse_s, 0.05);
    assert!(read_valve_pulse_log(no_pulse.as_bytes(), Some(f64::NAN), LogLimits::default()).is_err());
}

#[test]
fn random_garbage_never_panics_the_readers() {
    let mut noise = common::Noise::new(99, 1.0);
    let alphabet: &[u8] = b"0123456789.,-e\n\"tsp_ankhigowlkpa NaN";
    for _ in 0..300 {
        let len = (noise.sample().abs() * 300.0) as usize;
        let bytes: Vec<u8> = (0..len)
            .map(|_| alphabet[(noise.sample().abs() * 7.0) as usize % alphabet.len()])
            .collect();
        let _ = read_pump_log(bytes.as_slice(), LogLimits::default());
        let _ = read_flow_log(bytes.as_slice(), LogLimits::default());
        let _ = read_valve_pulse_log(bytes.as_slice(), Some(0.1), LogLimits::default());
        let mut with_header = b"t_s,p_tank_kpa\n".to_vec();
        with_header.extend_from_slice(&bytes);
        let _ = read_pump_log(
            with_header.as_slice(),
            LogLimits {
                min_points: 0,
                ..LogLimits::default()
            },
        );
    }
}

/// I1b of the robustness report: a pump log cut inside the last cell of its last line
/// (`2.701,13.226312,8.` of `…,8.72886`) was read and fitted, the cut `8.` parsing as 8 W. A
/// file that does not end in a line break is refused, naming that line; the same rows with the
/// line break read.
#[test]
fn a_log_cut_inside_its_last_line_is_refused_naming_the_line() {
    let mut text = String::from("t_s,p_tank_kpa,power_w\n");
    for i in 0..30 {
        text += &format!("{:.3},{:.6},8.728863\n", i as f64 * 1e-3, 10.0 + i as f64 * 0.01);
    }
    text += "0.030,10.300000,8.";
    match read_pump_log(text.as_bytes(), LogLimits::default()) {
        Err(e @ LogError::Truncated { row: 32 }) => assert!(e.to_string().contains("row 32"), "{e}"),
        other => panic!("{other:?}"),
    }
    text.push('\n');
    assert_eq!(
        read_pump_log(text.as_bytes(), LogLimits::default()).unwrap().t_s.len(),
        31
    );
    // Windows line ends are line breaks too.
    let crlf = text.replace('\n', "\r\n");
    assert!(read_pump_log(crlf.as_bytes(), LogLimits::default()).is_ok());
}

/// D5 of the robustness report: `fit pump /dev/zero` read without end. Only regular files are
/// read.
#[cfg(unix)]
#[test]
fn a_device_is_refused_before_it_is_read() {
    let e = airloop_fit::read_pump_log_file("/dev/zero", LogLimits::default()).unwrap_err();
    assert!(matches!(e, LogError::Io { .. }), "{e}");
    assert!(
        e.to_string().contains("/dev/zero") && e.to_string().contains("not a regular file"),
        "{e}"
    );
    let dir = std::env::temp_dir();
    assert!(airloop_fit::read_flow_log_file(&dir, LogLimits::default()).is_err());
}

/// A log larger than the size bound is refused when the bound is reached, naming the bound; a
/// log of exactly the bound reads.
#[test]
fn a_log_larger_than_the_size_bound_is_refused() {
    let text = pump_lines(30).join("\n") + "\n";
    let n = text.len() as u64;
    let limits = |max_bytes| LogLimits {
        max_bytes,
        ..LogLimits::default()
    };
    assert!(read_pump_log(text.as_bytes(), limits(n)).is_ok());
    match read_pump_log(text.as_bytes(), limits(n - 1)) {
        Err(e @ LogError::TooLarge { max_bytes, .. }) => {
            assert_eq!(max_bytes, n - 1);
            assert!(e.to_string().contains(&format!("{} bytes", n - 1)), "{e}");
        }
        other => panic!("{other:?}"),
    }
    // A header alone over the bound.
    assert!(matches!(
        read_pump_log(text.as_bytes(), limits(5)),
        Err(LogError::TooLarge { row: 1, .. })
    ));
}
