//! The one check of a working point (`Thresholds::validate`), judged against the system's own
//! atmosphere, and the phase-list rules that keep a cycle from taking no time.

mod common;

use airloop_control::{
    Action, Condition, ControlError, Mechanism, Num, Phase, PhaseController, ThresholdField, ThresholdRule, Thresholds,
};
use common::layout;

/// A lab at 90 kPa: 5 kPa gauge there is 95 kPa absolute, below the standard atmosphere.
fn at_altitude(p_high_gauge_pa: f64, p_low_gauge_pa: f64, dp_pa: f64) -> Thresholds {
    Thresholds {
        p_atm_pa: 90e3,
        ..Thresholds::from_gauge_kpa(0.0, 0.0, 0.0)
    }
    .with_gauge_pa(p_high_gauge_pa, p_low_gauge_pa, dp_pa)
}

#[test]
fn venting_threshold_is_judged_against_the_systems_atmosphere() {
    let th = at_altitude(75e3, 5e3, 10e3);
    assert_eq!(th.p_low_pa, 95e3);
    assert_eq!(th.p_high_gauge_pa(), 75e3);
    assert!(
        th.validate(Mechanism::Iear).is_ok(),
        "95 kPa abs is above a 90 kPa atmosphere"
    );
    let e = at_altitude(75e3, -1e3, 10e3).validate(Mechanism::Dido).unwrap_err();
    assert_eq!(
        e,
        ControlError::BadThreshold {
            field: ThresholdField::PLow,
            value_pa: 89e3,
            rule: ThresholdRule::AboveAtmosphere { p_atm_pa: 90e3 },
        }
    );
    assert!(e.to_string().contains("90000 Pa"), "{e}");
}

#[test]
fn a_recirculation_stop_at_or_above_the_swing_is_refused_for_iear_only() {
    // p_high − p_low = 65 kPa: Δp = 65 kPa would end every recirculation at once.
    let th = Thresholds::from_gauge_kpa(75.0, 10.0, 65.0);
    assert!(th.validate(Mechanism::Dido).is_ok(), "DIDO does not use Δp");
    for m in [Mechanism::Iear, Mechanism::IearEear] {
        let e = th.validate(m).unwrap_err();
        assert!(
            matches!(
                e,
                ControlError::BadThreshold {
                    field: ThresholdField::Dp,
                    rule: ThresholdRule::BelowSpan { span_pa },
                    ..
                } if span_pa == 65e3
            ),
            "{m}: {e}"
        );
    }
    assert!(
        Thresholds::from_gauge_kpa(75.0, 10.0, 64.9)
            .validate(Mechanism::Iear)
            .is_ok()
    );
    assert!(
        Mechanism::Iear.phases(&layout(2), &th).is_err(),
        "the templates use the same check"
    );
}

#[test]
fn a_phase_without_actions_is_refused() {
    let e = PhaseController::new(vec![Phase::new("idle", vec![])], 3, 4).unwrap_err();
    assert_eq!(e, ControlError::EmptyPhase { phase: 0 });
    // Actions without steps are done at once too: such a phase takes no time either.
    let hold = Action::single(0, Condition::AtLeast { node: 0, p_pa: 2e5 });
    let phases = vec![
        Phase::new("work", vec![hold]),
        Phase::new("idle", vec![Action::default(), Action::default()]),
    ];
    let e = PhaseController::new(phases, 3, 4).unwrap_err();
    assert_eq!(e, ControlError::EmptyPhase { phase: 1 });
}

#[test]
fn numbers_in_messages_never_run_to_hundreds_of_digits() {
    assert_eq!(Num(176325.0).to_string(), "176325");
    assert_eq!(Num(0.05).to_string(), "0.05");
    assert_eq!(Num(1e300).to_string(), "1.0e300");
    assert_eq!(Num(-4.25e-12).to_string(), "-4.25e-12");
    assert_eq!(Num(f64::NAN).to_string(), "NaN");
    let e = ControlError::BadThreshold {
        field: ThresholdField::Dp,
        value_pa: 1e300,
        rule: ThresholdRule::Positive,
    };
    assert!(e.to_string().len() < 120, "{e}");
}
