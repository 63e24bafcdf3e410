//! Each error kind gives its message at the right line:column, and no input panics.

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

#[test]
fn syntax_error_points_at_the_line() {
    let (text, line, _) = mutate("mechanism = \"iear\"", "mechanism = \"iear");
    let e = error(&text);
    assert_eq!(e.kind, ErrorKind::Syntax, "{e}");
    assert_eq!(e.line, Some(line), "{e}");
    assert!(e.to_string().starts_with(&format!("db.toml:{line}:")), "{e}");
}

#[test]
fn unknown_field_suggests_the_nearest_known_field() {
    let (text, line, col) = mutate("p_high = \"75 kPa\"", "p_hihg = \"75 kPa\"");
    let e = error(&text);
    assert_eq!(e.kind, ErrorKind::UnknownField);
    assert!(
        e.to_string().starts_with(&format!(
            "db.toml:{line}:{col}: unknown field `p_hihg`, did you mean `p_high`?"
        )),
        "{e}"
    );
}

#[test]
fn bad_unit_names_value_dimension_and_accepted_units() {
    let (text, line, col) = mutate("\"7.35 mm\"", "\"7.35 kg\"");
    let e = error(&text);
    assert_eq!(e.kind, ErrorKind::Unit);
    let m = e.to_string();
    assert!(
        m.starts_with(&format!(
            "db.toml:{line}:{col}: actuator[0].r: \"7.35 kg\" is not a valid length"
        )),
        "{m}"
    );
    assert!(m.contains("accepted units: m, cm, mm"), "{m}");
}

#[test]
fn reference_to_a_missing_name_suggests_the_nearest() {
    let (text, line, col) = mutate("to = \"c1\"\nvalve", "to = \"cl\"\nvalve");
    let e = error(&text);
    assert_eq!(e.kind, ErrorKind::UnknownName);
    let m = e.to_string();
    assert!(
        m.starts_with(&format!(
            "db.toml:{line}:{}: passage[0].to: no node named `cl`",
            col + 5
        )),
        "{m}"
    );
    let (text, _, _) = mutate("law = \"valve\"", "law = \"valv\"");
    assert!(
        error(&text)
            .to_string()
            .contains("no flow law named `valv`, did you mean `valve`?")
    );
}

#[test]
fn impossible_parameters_name_field_value_and_range() {
    let (text, line, col) = mutate("b = 0.3", "b = 1.2");
    let e = error(&text);
    assert_eq!(e.kind, ErrorKind::Invalid);
    assert!(
        e.to_string().starts_with(&format!(
            "db.toml:{line}:{}: flow_law.valve.b: b = 1.2 is not allowed",
            col + 4
        )),
        "{e}"
    );
    let (text, line, col) = mutate("volume = \"1 L\"", "volume = \"-1 L\"");
    let e = error(&text);
    assert_eq!((e.line, e.column), (Some(line), Some(col + 9)), "{e}");
    assert!(e.message.contains("must be > 0"), "{e}");
    let (text, line, _) = mutate("p_low = \"10 kPa\"", "p_low = \"80 kPa\"");
    let e = error(&text);
    assert_eq!(e.line, Some(line));
    assert!(
        e.message.contains("p_low = 80.0 kPa must be below p_high = 75.0 kPa"),
        "{e}"
    );
}

#[test]
fn invalid_network_and_controller_are_reported_with_their_path() {
    // Two actuators claiming the same chamber: only Network::validate sees it.
    let dup = DB.replacen(
        "[flow_law.valve]",
        "[[actuator]]\nname = \"again\"\nchambers = [\"c1\", \"c2\"]\nmodel = \"double_bellows\"\nr = \"7 mm\"\ns = \"10 mm\"\nL = \"150 mm\"\nk = \"400 N/m\"\n\n[flow_law.valve]",
        1,
    );
    let e = error(&dup);
    assert_eq!(e.kind, ErrorKind::Network, "{e}");
    let m = e.to_string();
    assert!(
        m.contains("actuator[1]: the network is not valid: actuator `again`: chamber \"c1\" already belongs"),
        "{m}"
    );
    // EEAR as the default mechanism on a system without a buffer.
    let (text, _, _) = mutate("mechanism = \"iear\"", "mechanism = \"eear\"");
    let e = error(&text);
    assert_eq!(e.kind, ErrorKind::Controller, "{e}");
    assert!(e.message.contains("buffer"), "{e}");
}

#[test]
fn custom_phases_resolve_names_and_symbolic_thresholds() {
    let text = DB.replacen(
        "[simulation]",
        "[[controller.phase]]\nactions = [ { open = \"inlet1\", until = [{ node = \"c1\", at_least = \"p_high\" }] },\n  { open = \"outlet2\", until = [{ node = \"c2\", at_most = \"10 kPa\" }] } ]\n\n[[controller.phase]]\nactions = [ { steps = [ { open = \"link12\", until = [{ node = \"c1\", minus = \"c2\", at_most = \"dp\" }] } ] } ]\n\n[simulation]",
        1,
    );
    let sys = parse(&text, "db.toml").unwrap();
    let ctl = sys
        .controller_for(sys.controller.mechanism, &sys.controller.thresholds)
        .unwrap();
    assert_eq!(ctl.phases().len(), 2);
    assert_eq!(
        ctl.phases()[0].actions[0].steps[0].until[0],
        airloop_control::Condition::AtLeast {
            node: 1,
            p_pa: 101_325.0 + 75e3
        }
    );
    let bad = text.replacen("open = \"link12\"", "open = \"link13\"", 1);
    assert!(
        error(&bad)
            .to_string()
            .contains("no passage named `link13`, did you mean")
    );
}

#[test]
fn no_input_panics() {
    // Every prefix, every deleted line and a set of byte mutations of a real file.
    let lines: Vec<&str> = DB.lines().collect();
    for i in 0..lines.len() {
        let mut l = lines.clone();
        l.remove(i);
        let _ = parse(&l.join("\n"), "m");
    }
    for cut in (0..DB.len()).step_by(7).filter(|c| DB.is_char_boundary(*c)) {
        let _ = parse(&DB[..cut], "m");
    }
    let swaps = ["0", "-", "\"", "[", "]", "=", "e9", "abs", "\n", "x", "nan", "{"];
    let bytes: Vec<usize> = (0..DB.len()).step_by(13).filter(|c| DB.is_char_boundary(*c)).collect();
    for (k, at) in bytes.iter().enumerate() {
        let mut t = DB.to_string();
        t.insert_str(*at, swaps[k % swaps.len()]);
        let _ = parse(&t, "m");
    }
}

mod prop {
    use proptest::prelude::*;
    proptest! {
        #[test]
        fn arbitrary_text_never_panics(s in "\\PC{0,200}") {
            let _ = airloop_config::parse(&s, "p");
        }
        #[test]
        fn arbitrary_quantities_never_panic(s in "[0-9eE+\\-. a-zA-Z/()*³·]{0,20}") {
            let _ = airloop_config::units::pressure_abs(&s, 101_325.0);
            let _ = airloop_config::units::mass_flow(&s, 1.2);
            let _ = airloop_config::units::sonic_conductance(&s);
        }
    }
}
