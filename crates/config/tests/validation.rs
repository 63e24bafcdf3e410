//! Inputs the robustness report (2026-12) found accepted with wrong results, or refused with
//! a message that named the wrong thing: each is now an error naming the file's field, its
//! line and column, the value and what is allowed.

use airloop_config::{ErrorKind, parse};

const DB: &str = include_str!("../systems/double_bellows.toml");

/// The double bellows file with `from` replaced by `to` (once), and the 1-based line and
/// column where `to` starts.
fn mutate(from: &str, to: &str) -> (String, usize, usize) {
    let at = DB.find(from).unwrap_or_else(|| panic!("{from} not in the file"));
    let text = DB.replacen(from, to, 1);
    let line = DB[..at].matches('\n').count() + 1;
    let col = at - DB[..at].rfind('\n').map_or(0, |i| i + 1) + 1;
    (text, line, col)
}

fn error(text: &str) -> airloop_config::ConfigError {
    parse(text, "db.toml").unwrap_err()
}

/// The error is at `line`, at or after `col`, under `path`, and says all of `words`.
fn assert_at(e: &airloop_config::ConfigError, line: usize, col: usize, path: &str, words: &[&str]) {
    assert_eq!(e.line, Some(line), "{e}");
    assert!(e.column.is_some_and(|c| c >= col), "{e}");
    assert_eq!(e.path.as_deref(), Some(path), "{e}");
    for w in words {
        assert!(e.message.contains(w), "`{w}` missing: {e}");
    }
}

#[test]
fn thresholds_at_altitude_are_absolute_against_the_files_atmosphere() {
    let text = DB.replacen("[[node]]", "[air]\np_atm = \"90 kPa abs\"\n\n[[node]]", 1);
    let sys = parse(&text, "db.toml").unwrap();
    let th = sys.controller.thresholds;
    assert_eq!(th.p_atm_pa, 90e3);
    assert_eq!(
        (th.p_high_pa, th.p_low_pa),
        (165e3, 100e3),
        "75 and 10 kPa gauge at 90 kPa"
    );
    // 5 kPa gauge is 95 kPa abs: below the standard atmosphere, above this one.
    let low = text.replacen("p_low = \"10 kPa\"", "p_low = \"5 kPa\"", 1);
    assert_eq!(parse(&low, "db.toml").unwrap().controller.thresholds.p_low_pa, 95e3);
    let below = text.replacen("p_low = \"10 kPa\"", "p_low = \"95 kPa abs\"", 1);
    assert!(
        parse(&below, "db.toml").is_ok(),
        "95 kPa abs is above a 90 kPa atmosphere"
    );
    let below = text.replacen("p_low = \"10 kPa\"", "p_low = \"89 kPa abs\"", 1);
    let e = error(&below);
    assert!(e.message.contains("above atmosphere"), "{e}");
}

#[test]
fn s2_a_phase_without_actions_is_refused_by_name() {
    let text = DB.replacen(
        "[simulation]",
        "[[controller.phase]]\nlabel = \"idle\"\nactions = []\n\n[simulation]",
        1,
    );
    let e = error(&text);
    let line = text[..text.find("actions = []").unwrap()].matches('\n').count() + 1;
    assert_eq!(e.kind, ErrorKind::Controller, "{e}");
    assert_at(
        &e,
        line,
        11,
        "controller.phase[0].actions",
        &["`idle`", "allowed", "open"],
    );
}

#[test]
fn s3_negative_pump_power_is_refused_not_clamped() {
    let (text, line, col) = mutate("at_zero = \"8.2 W\"", "at_zero = \"-8.2 W\"");
    let e = error(&text);
    assert_eq!(e.kind, ErrorKind::Invalid, "{e}");
    assert_at(&e, line, col, "pump.power.at_zero", &["-8.2 W", "≥ 0"]);
    // A slope that takes the power below 0 before the dead head (200 kPa): 8.2 W − 0.05 W/kPa · 200 kPa.
    let (text, line, col) = mutate("slope = \"0.04 W/kPa\"", "slope = \"-0.05 W/kPa\"");
    let e = error(&text);
    assert_at(&e, line, col, "pump.power.slope", &["-0.05 W/kPa", "dead head"]);
    // A falling power that stays positive is a curve, not an error.
    let (text, _, _) = mutate("slope = \"0.04 W/kPa\"", "slope = \"-0.04 W/kPa\"");
    assert!(parse(&text, "db.toml").is_ok());
}

#[test]
fn s4_a_link_must_use_the_passage_between_its_two_chambers() {
    let (text, line, col) = mutate("passage = \"link21\"", "passage = \"inlet1\"");
    let e = error(&text);
    assert_at(
        &e,
        line,
        col,
        "link[0].passage",
        &["`inlet1`", "`tank` → `c1`", "from `c2` to `c1`"],
    );
    let (text, _, _) = mutate("passage = \"link21\"", "passage = \"outlet2\"");
    assert!(
        error(&text).message.contains("`c2` → `atmosphere`"),
        "an exhaust is no link"
    );
    let (text, _, _) = mutate("passage = \"link21\"", "passage = \"link12\"");
    assert!(error(&text).message.contains("`c1` → `c2`"), "the wrong direction");
    let (text, line, _) = mutate("[[link]]\nfrom = \"c2\"", "[[link]]\nfrom = \"c1\"");
    let e = error(&text);
    assert_at(&e, line + 2, 1, "link[0].to", &["`c1` to itself"]);
}

#[test]
fn s5_the_controllers_tank_and_buffer_must_be_nodes_of_that_kind() {
    let (text, line, _) = mutate("mechanism = \"iear\"", "mechanism = \"iear\"\ntank = \"c1\"");
    let e = error(&text);
    assert_at(
        &e,
        line + 1,
        1,
        "controller.tank",
        &["`c1`", "\"chamber\"", "allowed: `tank`"],
    );
    let (text, line, _) = mutate("mechanism = \"iear\"", "mechanism = \"iear\"\nbuffer = \"tank\"");
    let e = error(&text);
    assert_at(
        &e,
        line + 1,
        1,
        "controller.buffer",
        &["`tank`", "no node of kind \"buffer\""],
    );
}

#[test]
fn s6_a_recirculation_stop_at_or_above_the_swing_is_refused() {
    // p_high − p_low = 65 kPa.
    let (text, line, col) = mutate("dp = \"10 kPa\"", "dp = \"65 kPa\"");
    let e = error(&text);
    assert_at(
        &e,
        line,
        col,
        "controller.dp",
        &["\"65 kPa\"", "below p_high − p_low = 65.0 kPa"],
    );
    let (text, _, _) = mutate("dp = \"10 kPa\"", "dp = \"64 kPa\"");
    assert!(parse(&text, "db.toml").is_ok());
}

#[test]
fn u2_a_file_cut_after_an_equals_sign_says_what_is_missing() {
    let cut = &DB[..DB.find("from = \"tank\"").unwrap() + "from = ".len()];
    let e = error(cut);
    let m = e.to_string();
    assert!(m.contains("a value for `from` is missing"), "{m}");
    assert!(m.contains("the file ends here"), "{m}");
}

#[test]
fn u5_chambers_are_named_not_numbered() {
    let twice = DB.replacen(
        "[[link]]",
        "[[chamber]]\nsensor = \"c1\"\ninlet = \"inlet1\"\noutlet = \"outlet1\"\n\n[[link]]",
        1,
    );
    let e = error(&twice);
    assert!(
        e.message.contains("chamber `c1` is already listed as chamber[0]"),
        "{e}"
    );
    let text = format!("groups = [[\"c1\"], [\"c1\"]]\n{DB}");
    let e = error(&text);
    assert!(e.message.contains("chamber `c1` is in groups[0] and groups[1]"), "{e}");
    assert!(!e.message.contains("chamber 0"), "{e}");
    // Pointed at the second entry: line 1, `["c1"]` of the second group.
    assert_eq!(
        (e.line, e.column, e.path.as_deref()),
        (Some(1), Some(20), Some("groups[1][0]")),
        "{e}"
    );
}

#[test]
fn u7_the_field_at_fault_is_the_one_named() {
    let (text, line, col) = mutate("integrator = \"dopri5\"", "integrator = \"dopri5\"\nh_min = \"-1 s\"");
    let e = error(&text);
    assert_at(&e, line + 1, col.min(1), "simulation.h_min", &["\"-1 s\"", "> 0"]);
    let (text, line, col) = mutate("p_tank_high = \"125 kPa\"", "p_tank_high = \"-200 kPa\"");
    let e = error(&text);
    assert_at(&e, line, col, "controller.p_tank_high", &["p_tank_high"]);
}

#[test]
fn the_resolved_file_of_a_system_at_altitude_keeps_its_thresholds() {
    let text = DB.replacen("[[node]]", "[air]\np_atm = \"90 kPa abs\"\n\n[[node]]", 1);
    let sys = parse(&text, "db.toml").unwrap();
    let back = parse(&airloop_config::resolved_toml(&sys), "resolved").unwrap();
    assert_eq!(back.controller.thresholds, sys.controller.thresholds);
    assert_eq!(
        back.controller.pump.as_ref().map(|p| p.p_tank_high_pa()),
        Some(90e3 + 125e3)
    );
}

// ---------------------------------------------------------------------------------------------
// The mutation test's findings (lab/tests/mutation.rs): each refused at load, with the field,
// the value as written and what is allowed.

#[test]
fn the_pump_hysteresis_shows_its_pressures_as_written_not_in_absolute_pa() {
    let (text, line, col) = mutate("p_tank_low = \"120 kPa\"", "p_tank_low = \"-120 kPa\"");
    let e = error(&text);
    // -120 kPa gauge is -18675 Pa absolute: the message must not show the converted number only.
    assert_at(&e, line, col, "controller.p_tank_low", &["\"-120 kPa\"", "absolute"]);
    let (text, line, col) = mutate("p_tank_low = \"120 kPa\"", "p_tank_low = \"1e300 kPa\"");
    let e = error(&text);
    assert_at(&e, line, col, "controller.p_tank_low", &["\"1e300 kPa\"", "1e7 Pa"]);
    assert!(
        e.to_string().len() < 400,
        "no number printed with hundreds of digits: {e}"
    );
    // In range but not below p_tank_high: both as written.
    let (text, line, col) = mutate("p_tank_low = \"120 kPa\"", "p_tank_low = \"130 kPa\"");
    let e = error(&text);
    assert_at(&e, line, col, "controller.p_tank_low", &["\"130 kPa\"", "\"125 kPa\""]);
}

#[test]
fn an_engine_limit_is_pointed_at_the_simulation_key_that_raises_it() {
    let (text, line, col) = mutate("sample_rate = \"1 kHz\"", "sample_rate = \"1e300 kHz\"");
    let e = error(&text);
    assert_at(
        &e,
        line,
        col,
        "simulation.sample_rate",
        &["\"1e300 kHz\"", "limits.max_steps_per_s"],
    );
}

#[test]
fn absurd_magnitudes_are_refused_at_load_with_the_plausible_range() {
    for (from, to, path, range) in [
        (
            "initial_pressure = \"125 kPa\"",
            "initial_pressure = \"1e300 kPa\"",
            "node[0].initial_pressure",
            "1e7 Pa",
        ),
        ("r = \"7.35 mm\"", "r = \"1e300 mm\"", "actuator[0].r", "10 m"),
        ("s = \"10 mm\"", "s = \"1e300 mm\"", "actuator[0].s", "10 m"),
        (
            "C = \"0.15 dm3/(s*bar)\"",
            "C = \"1e300 dm3/(s*bar)\"",
            "flow_law.valve.C",
            "1e-5 m³/(s·Pa)",
        ),
        (
            "free_flow = \"2.75 L/min\"",
            "free_flow = \"1e300 L/min\"",
            "pump.flow.free_flow",
            "0.2 kg/s",
        ),
        ("volume = \"1 L\"", "volume = \"2 m3\"", "node[0].volume", "1 m³"),
        (
            "tau_on = \"0.2 s\"",
            "tau_on = \"0.1 us\"",
            "valve_type.solenoid.tau_on",
            "≥ 1e-6 s",
        ),
    ] {
        let (text, line, col) = mutate(from, to);
        let e = error(&text);
        let written = to.split_once(" = ").unwrap().1;
        assert_eq!(e.kind, ErrorKind::Invalid, "{e}");
        assert_at(&e, line, col, path, &[written, range, "must be"]);
        assert!(e.message.len() < 250, "no long numbers: {e}");
    }
    let (text, _, _) = mutate("free_flow = \"2.75 L/min\"", "free_flow = \"1e300 L/min\"");
    assert!(error(&text).message.contains("(2.007e295 kg/s)"), "{}", error(&text));
    // The rig's largest tank (10 L) is plausible.
    let (text, _, _) = mutate("volume = \"1 L\"", "volume = \"10 L\"");
    assert!(parse(&text, "db.toml").is_ok());
}

const FINGER: &str = include_str!("../systems/fabric_finger.toml");
const SILICONE: &str = include_str!("../systems/silicone_actuator.toml");

#[test]
fn a_compliance_matrix_that_is_not_symmetric_positive_definite_is_refused() {
    // A negative diagonal entry: the chamber would shrink as it fills.
    let text = SILICONE.replacen("[\"0.05 mL/kPa\", \"0 mL/kPa\"]", "[\"-0.05 mL/kPa\", \"0 mL/kPa\"]", 1);
    let e = parse(&text, "s.toml").unwrap_err();
    assert_eq!(e.path.as_deref(), Some("actuator[0].compliance[0][0]"), "{e}");
    assert!(
        e.message.contains("\"-0.05 mL/kPa\"") && e.message.contains("positive definite"),
        "{e}"
    );
    // One cross term changed: not symmetric; both entries are shown.
    let text = SILICONE.replacen("[\"0 mL/kPa\", \"0.05 mL/kPa\"]", "[\"-1 mL/kPa\", \"0.05 mL/kPa\"]", 1);
    let e = parse(&text, "s.toml").unwrap_err();
    assert_eq!(e.path.as_deref(), Some("actuator[0].compliance[1][0]"), "{e}");
    assert!(
        e.message.contains("\"-1 mL/kPa\"") && e.message.contains("symmetric"),
        "{e}"
    );
    // Equal cross terms larger than the chambers' own: symmetric but indefinite.
    let text = SILICONE
        .replacen(
            "[\"0.05 mL/kPa\", \"0 mL/kPa\"]",
            "[\"0.05 mL/kPa\", \"0.06 mL/kPa\"]",
            1,
        )
        .replacen(
            "[\"0 mL/kPa\", \"0.05 mL/kPa\"]",
            "[\"0.06 mL/kPa\", \"0.05 mL/kPa\"]",
            1,
        );
    let e = parse(&text, "s.toml").unwrap_err();
    assert_eq!(e.path.as_deref(), Some("actuator[0].compliance[1][1]"), "{e}");
    assert!(parse(FINGER, "f.toml").is_ok(), "the shipped matrices are SPD");
}

const QUADRUPED: &str = include_str!("../systems/quadruped.toml");

#[test]
fn a_layout_without_groups_says_that_groups_is_missing() {
    let start = QUADRUPED.find("groups = [").unwrap();
    let end = start + QUADRUPED[start..].find("\n]\n").unwrap() + 2;
    let dropped = format!("{}{}", &QUADRUPED[..start], &QUADRUPED[end..]);
    let e = parse(&dropped, "q.toml").unwrap_err();
    assert!(e.message.contains("`groups` is not given"), "{e}");
    assert!(
        e.message.contains("`d3`") && e.message.contains("12 chambers"),
        "names, not indices: {e}"
    );
    let emptied = format!("{}groups = []{}", &QUADRUPED[..start], &QUADRUPED[end..]);
    let e = parse(&emptied, "q.toml").unwrap_err();
    assert_eq!(e.path.as_deref(), Some("groups"), "{e}");
    assert!(e.message.contains("`groups` is empty"), "{e}");
}

const EEAR: &str = include_str!("../systems/double_bellows_eear.toml");

#[test]
fn a_missing_buffer_outlet_names_the_chamber_entry_and_its_sensor() {
    let line = EEAR
        .lines()
        .find(|l| l.trim_start().starts_with("buffer_outlet"))
        .unwrap();
    let text = EEAR.replacen(&format!("{line}\n"), "", 1);
    let e = parse(&text, "e.toml").unwrap_err();
    assert_eq!(e.path.as_deref(), Some("chamber[0].buffer_outlet"), "{e}");
    assert!(e.line.is_some() && e.column.is_some(), "{e}");
    assert!(
        e.message.contains("`c1`") && !e.message.contains("chamber 0"),
        "by name: {e}"
    );
    // Groups play no part in this error, so the message does not bring them up.
    assert!(!e.message.contains("groups"), "{e}");
}

#[test]
fn a_file_over_the_engines_step_budget_names_its_key_and_may_raise_the_limit_itself() {
    // 200 kHz sampling is twice the default budget of steps per simulated second.
    let (text, line, col) = mutate("sample_rate = \"1 kHz\"", "sample_rate = \"200 kHz\"");
    let e = error(&text);
    assert_at(
        &e,
        line,
        col,
        "simulation.sample_rate",
        &["200 kHz", "simulation.max_steps_per_s"],
    );
    let raised = text.replacen("[simulation]", "[simulation]\nmax_steps_per_s = 1e6", 1);
    let sys = parse(&raised, "db.toml").unwrap();
    assert_eq!(sys.simulation.limits.max_steps_per_s, 1e6);
    // The raised limit survives a round trip through the resolved file.
    let again = parse(&airloop_config::resolved_toml(&sys), "resolved.toml").unwrap();
    assert_eq!(again.simulation.limits, sys.simulation.limits);
    let bad = text.replacen("[simulation]", "[simulation]\nmax_trace_samples = 2.5", 1);
    let e = error(&bad);
    assert!(
        e.path.as_deref() == Some("simulation.max_trace_samples") && e.message.contains("2.5"),
        "{e}"
    );
}

#[test]
fn integrator_tolerances_are_refused_at_their_own_key() {
    for (add, path) in [
        ("rtol = 0.0", "simulation.rtol"),
        ("rtol = 1.5", "simulation.rtol"),
        ("atol = \"0 Pa\"", "simulation.atol"),
        ("h_min = \"1 s\"", "simulation.h_min"),
        ("h_max = \"1e-13 s\"", "simulation.h_max"),
    ] {
        let text = DB.replacen("[simulation]", &format!("[simulation]\n{add}"), 1);
        let e = error(&text);
        assert_eq!(e.path.as_deref(), Some(path), "{add}: {e}");
        assert!(e.line.is_some(), "{add}: no line in {e}");
    }
}
