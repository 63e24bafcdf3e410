//! Silent wrong answers of issue 8: the working point at altitude, and what `compare` runs for
//! a file with its own phase list.

use airloop_config::{Program, System};
use airloop_control::Mechanism;
use airloop_lab::{Experiment, run};

const DB: &str = include_str!("../../config/systems/double_bellows.toml");

fn at_90_kpa() -> System {
    let text = DB.replacen("[[node]]", "[air]\np_atm = \"90 kPa abs\"\n\n[[node]]", 1);
    airloop_config::parse(&text, "db_90kPa.toml").unwrap()
}

#[test]
fn thresholds_at_altitude_reach_the_controller_unchanged() {
    let sys = at_90_kpa();
    let exp = Experiment::from_system(&sys, Mechanism::Dido);
    // Bit for bit: the file's absolute thresholds, not moved by 101.325 − 90 kPa.
    assert_eq!(exp.thresholds(&sys), sys.controller.thresholds);
    assert_eq!(exp.thresholds(&sys).p_high_pa, 165e3);
    // An override is gauge against the same atmosphere.
    let exp = Experiment { p_high_pa: 60e3, ..exp };
    assert_eq!(exp.thresholds(&sys).p_high_pa, 150e3);
}

#[test]
fn a_chamber_at_altitude_is_inflated_to_the_files_p_high() {
    let sys = at_90_kpa();
    let exp = Experiment {
        options: airloop_engine::Options {
            duration_s: 12.0,
            ..sys.simulation.clone()
        },
        full_trace: true,
        ..Experiment::from_system(&sys, Mechanism::Dido)
    };
    let r = run(&sys, &exp).unwrap();
    let trace = r.outcome.trace.as_ref().unwrap();
    let c1 = sys.layout.chambers[0].sensor;
    let inlet = sys.layout.chambers[0].inlet;
    // The controller closes c1's inlet when c1 reaches p_high = 165 kPa abs (the valve's
    // 0.2 s closing lets it rise further afterwards, so the peak says nothing).
    let k = (1..trace.len())
        .find(|&k| trace.command[inlet][k - 1] && !trace.command[inlet][k])
        .expect("c1's inlet closes");
    let p = trace.p_abs_pa[c1][k];
    // Within 2 kPa: a few samples of inflation at < 0.1 kPa/ms. The bug closed it at 176.3 kPa.
    assert!(
        (p - 165e3).abs() < 2e3,
        "inlet closed at {p} Pa abs; p_high is 165000 Pa abs"
    );
    assert!(r.outcome.cycles >= 3, "{} cycles", r.outcome.cycles);
}

/// The double bellows driven by its own two-phase list (DIDO by hand).
fn custom() -> System {
    let phases = "[[controller.phase]]\nlabel = \"fill c1\"\nactions = [ { open = \"inlet1\", until = [{ node = \"c1\", at_least = \"p_high\" }] },\n  { open = \"outlet2\", until = [{ node = \"c2\", at_most = \"p_low\" }] } ]\n\n[[controller.phase]]\nlabel = \"fill c2\"\nactions = [ { open = \"inlet2\", until = [{ node = \"c2\", at_least = \"p_high\" }] },\n  { open = \"outlet1\", until = [{ node = \"c1\", at_most = \"p_low\" }] } ]\n\n[simulation]";
    airloop_config::parse(&DB.replacen("[simulation]", phases, 1), "custom.toml").unwrap()
}

#[test]
fn a_custom_phase_list_is_labelled_custom_and_templates_run_only_when_asked() {
    let sys = custom();
    let short = |exp: Experiment| Experiment {
        options: airloop_engine::Options {
            duration_s: 6.0,
            ..sys.simulation.clone()
        },
        ..exp
    };
    let exp = short(Experiment::from_system(&sys, Mechanism::Iear));
    assert_eq!(exp.program(), Program::Custom);
    let r = run(&sys, &exp).unwrap();
    assert_eq!(r.row.mechanism, "custom");
    assert_eq!(r.row.dp_kpa, None, "a custom list has no template Δp");
    // The templates are still there on request, and IEAR is not the custom list.
    let iear = run(
        &sys,
        &Experiment {
            custom: false,
            ..exp.clone()
        },
    )
    .unwrap();
    assert_eq!(iear.row.mechanism, "iear");
    assert_ne!(
        iear.outcome.cycles, r.outcome.cycles,
        "IEAR recirculates; the custom list does not"
    );
    assert_eq!(sys.mechanisms(), vec![Mechanism::Dido, Mechanism::Iear]);
    // A sweep's working point cannot silently relabel the custom list's run.
    let moved = Experiment { p_high_pa: 50e3, ..exp };
    let e = run(&sys, &moved).unwrap_err().to_string();
    assert!(e.contains("do not apply"), "{e}");
}
