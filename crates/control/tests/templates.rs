//! Template phase lists and their behaviour on a hand-set plant (docs/model.md §8).

mod common;

use airloop_control::{
    Action, Condition, ControlError, Controller, Layout, Mechanism, Phase, PhaseController, ThresholdField,
    ThresholdRule, Thresholds,
};
use common::{g, layout, open};

fn th() -> Thresholds {
    Thresholds::from_gauge_kpa(75.0, 10.0, 10.0)
}

/// Valves of the first step of every action of a phase (what it opens when nothing holds).
fn phase_valves(p: &Phase) -> Vec<usize> {
    let mut v: Vec<usize> = p.actions.iter().map(|a| a.steps[0].valve).collect();
    v.sort_unstable();
    v
}

#[test]
fn dido_two_chambers_first_phase_opens_inlet0_and_outlet1() {
    let mut ctl = PhaseController::from_template(Mechanism::Dido, &layout(2), &th()).unwrap();
    let mut cmd = ctl.commands();
    // chamber 1 still high from a previous cycle, tank between the hysteresis bounds
    let p = [g(0.0), g(80.0), g(122.0), g(0.0)];
    ctl.update(0.0, &p, &mut cmd);
    assert_eq!(open(&cmd), vec![0, 3], "inlet(0) = 0, outlet(1) = 3");
    assert!(cmd.pump);
    assert_eq!(ctl.status().phase, 0);
}

#[test]
fn dido_switches_phases_exactly_at_p_high_and_p_low() {
    let mut ctl = PhaseController::from_template(Mechanism::Dido, &layout(2), &th()).unwrap();
    let mut cmd = ctl.commands();
    let mut p = [g(0.0), g(80.0), g(122.0), g(0.0)];
    ctl.update(0.0, &p, &mut cmd);

    p[1] = g(10.0) + 1.0;
    ctl.update(0.1, &p, &mut cmd);
    assert_eq!(open(&cmd), vec![0, 3], "1 Pa above p_low: still venting");
    p[1] = g(10.0);
    ctl.update(0.2, &p, &mut cmd);
    assert_eq!(open(&cmd), vec![0], "at p_low the outlet closes, the inlet stays");
    assert_eq!(ctl.status().phase, 0);

    p[0] = g(75.0) - 1.0;
    ctl.update(0.3, &p, &mut cmd);
    assert_eq!(ctl.status().phase, 0);
    p[0] = g(75.0);
    ctl.update(0.4, &p, &mut cmd);
    let s = ctl.status();
    assert_eq!((s.phase, s.cycles, s.phase_start_s), (1, 0, 0.4));
    assert_eq!(open(&cmd), vec![1, 2], "phase 1: inlet(1), outlet(0)");

    p[1] = g(75.0);
    p[0] = g(10.0);
    ctl.update(0.5, &p, &mut cmd);
    let s = ctl.status();
    assert_eq!((s.phase, s.cycles, s.cycle_start_s), (0, 1, 0.5), "second cycle began");
    assert_eq!(open(&cmd), vec![0, 3]);
}

#[test]
fn iear_recirculation_phase_precedes_each_inflation() {
    let phases = Mechanism::Iear.phases(&layout(2), &th()).unwrap();
    let labels: Vec<&str> = phases.iter().map(|p| p.label.as_str()).collect();
    assert_eq!(
        labels,
        [
            "recirculate g1 -> g0",
            "inflate g0 / vent g1",
            "recirculate g0 -> g1",
            "inflate g1 / vent g0"
        ]
    );
    // the single link valve (pair 0-1 is valve 6) serves both directions
    assert_eq!(phase_valves(&phases[0]), vec![6]);
    assert_eq!(phase_valves(&phases[2]), vec![6]);
    assert_eq!(
        phases[2].actions[0].steps[0].until,
        vec![Condition::DiffAtMost {
            a: 0,
            b: 1,
            dp_pa: 10_000.0
        }]
    );
    assert_eq!(phase_valves(&phases[1]), vec![0, 3]);
    assert_eq!(phase_valves(&phases[3]), vec![1, 2]);
}

#[test]
fn iear_links_high_chamber_to_next_until_difference_is_dp() {
    let mut ctl = PhaseController::from_template(Mechanism::Iear, &layout(2), &th()).unwrap();
    let mut cmd = ctl.commands();
    let mut p = [g(0.0), g(0.0), g(122.0), g(0.0)];
    ctl.update(0.0, &p, &mut cmd);
    assert_eq!(
        ctl.status().phase,
        1,
        "recirculation with no difference is skipped at once"
    );
    assert_eq!(open(&cmd), vec![0]);

    p[0] = g(75.0);
    ctl.update(0.1, &p, &mut cmd);
    assert_eq!(ctl.status().phase, 2);
    assert_eq!(open(&cmd), vec![6], "only the link is open while recirculating");

    p[0] = g(45.0);
    p[1] = g(35.0) - 1.0;
    ctl.update(0.2, &p, &mut cmd);
    assert_eq!(ctl.status().phase, 2, "difference 1 Pa above dp: still linked");
    p[1] = g(35.0);
    ctl.update(0.3, &p, &mut cmd);
    assert_eq!(ctl.status().phase, 3);
    assert_eq!(
        open(&cmd),
        vec![1, 2],
        "then the tank tops up chamber 1 and chamber 0 vents"
    );
}

#[test]
fn iear_recirculation_completes_at_once_when_difference_already_within_dp() {
    let mut ctl = PhaseController::from_template(Mechanism::Iear, &layout(2), &th()).unwrap();
    let mut cmd = ctl.commands();
    let mut p = [g(0.0), g(0.0), g(122.0), g(0.0)];
    ctl.update(0.0, &p, &mut cmd);
    p[0] = g(75.0);
    p[1] = g(70.0);
    ctl.update(0.1, &p, &mut cmd);
    assert_eq!(ctl.status().phase, 3, "recirculation 0 -> 1 skipped in the same update");
    assert_eq!(open(&cmd), vec![1, 2]);
}

#[test]
fn eear_vents_into_buffer_then_falls_back_to_atmosphere_when_buffer_is_full() {
    let mut ctl = PhaseController::from_template(Mechanism::Eear, &layout(2), &th()).unwrap();
    let mut cmd = ctl.commands();
    // buffer outlets are valves 4, 5; atmosphere outlets 2, 3
    let mut p = [g(0.0), g(75.0), g(122.0), g(20.0)];
    ctl.update(0.0, &p, &mut cmd);
    assert_eq!(open(&cmd), vec![0, 5], "chamber 1 exhausts into the buffer");

    p[3] = g(73.0);
    p[1] = g(75.0) + 1.0;
    ctl.update(0.1, &p, &mut cmd);
    assert_eq!(
        open(&cmd),
        vec![0, 5],
        "2 kPa + 1 Pa above the buffer: keep venting into it"
    );
    p[1] = g(75.0);
    ctl.update(0.2, &p, &mut cmd);
    assert_eq!(
        open(&cmd),
        vec![0, 3],
        "within 2 kPa of the buffer: finish to atmosphere"
    );
    p[1] = g(10.0);
    ctl.update(0.3, &p, &mut cmd);
    assert_eq!(open(&cmd), vec![0]);
    assert_eq!(ctl.status().phase, 0);
}

#[test]
fn eear_never_opens_atmosphere_outlet_when_buffer_takes_all_exhaust() {
    let mut ctl = PhaseController::from_template(Mechanism::Eear, &layout(2), &th()).unwrap();
    let mut cmd = ctl.commands();
    let mut p = [g(0.0), g(75.0), g(122.0), g(0.0)];
    ctl.update(0.0, &p, &mut cmd);
    assert_eq!(open(&cmd), vec![0, 5]);
    p[1] = g(10.0);
    p[3] = g(5.0);
    ctl.update(0.1, &p, &mut cmd);
    assert_eq!(
        open(&cmd),
        vec![0],
        "p_low reached through the buffer ends the whole chain"
    );
}

#[test]
fn iear_eear_is_iear_with_buffered_vents() {
    let phases = Mechanism::IearEear.phases(&layout(2), &th()).unwrap();
    assert_eq!(phases.len(), 4);
    assert_eq!(phase_valves(&phases[0]), vec![6]);
    let vent = &phases[1].actions[1];
    let valves: Vec<usize> = vent.steps.iter().map(|s| s.valve).collect();
    assert_eq!(
        valves,
        vec![5, 3],
        "buffer outlet of chamber 1, then its atmosphere outlet"
    );
    assert_eq!(
        vent.steps[0].until,
        vec![
            Condition::AtMost { node: 1, p_pa: g(10.0) },
            Condition::DiffAtMost {
                a: 1,
                b: 3,
                dp_pa: 2_000.0
            }
        ]
    );
}

#[test]
fn three_chamber_dido_inflates_k_and_vents_k_minus_1() {
    let phases = Mechanism::Dido.phases(&layout(3), &th()).unwrap();
    // inlet(c) = c, outlet(c) = 3 + c
    assert_eq!(phase_valves(&phases[0]), vec![0, 5]);
    assert_eq!(phase_valves(&phases[1]), vec![1, 3]);
    assert_eq!(phase_valves(&phases[2]), vec![2, 4]);
    let iear = Mechanism::Iear.phases(&layout(3), &th()).unwrap();
    assert_eq!(iear.len(), 6);
    // link valves from 9: (0,1) = 9, (0,2) = 10, (1,2) = 11
    assert_eq!(phase_valves(&iear[0]), vec![10], "2 -> 0 uses the 0-2 valve");
    assert_eq!(phase_valves(&iear[2]), vec![9]);
    assert_eq!(phase_valves(&iear[4]), vec![11]);
}

/// The quadruped: 4 Triple Bellows legs, chamber i of leg l is 3 l + i, group i drives
/// chamber i of every leg; links only within a leg.
fn quadruped() -> Layout {
    let mut l = layout(12);
    let full = l.links.clone();
    l.links = full.into_iter().filter(|k| k.from / 3 == k.to / 3).collect();
    l.groups = (0..3).map(|i| (0..4).map(|leg| 3 * leg + i).collect()).collect();
    l
}

#[test]
fn grouped_twelve_chambers_drive_three_groups_together() {
    let l = quadruped();
    let dido = Mechanism::Dido.phases(&l, &th()).unwrap();
    assert_eq!(dido.len(), 3);
    // inlets = chamber index; outlets = 12 + chamber
    assert_eq!(
        phase_valves(&dido[0]),
        vec![0, 3, 6, 9, 12 + 2, 12 + 5, 12 + 8, 12 + 11]
    );
    assert_eq!(phase_valves(&dido[1]), vec![1, 4, 7, 10, 12, 12 + 3, 12 + 6, 12 + 9]);
    assert_eq!(
        phase_valves(&dido[2]),
        vec![2, 5, 8, 11, 12 + 1, 12 + 4, 12 + 7, 12 + 10]
    );

    let iear = Mechanism::Iear.phases(&l, &th()).unwrap();
    assert_eq!(iear.len(), 6);
    for (k, ph) in iear.iter().step_by(2).enumerate() {
        let prev = (k + 2) % 3;
        let mut want: Vec<usize> = (0..4)
            .map(|leg| l.link_valve(3 * leg + prev, 3 * leg + k).unwrap())
            .collect();
        want.sort_unstable();
        assert_eq!(phase_valves(ph), want, "recirculation into group {k}");
        for (leg, a) in ph.actions.iter().enumerate() {
            assert_eq!(
                a.steps[0].until,
                vec![Condition::DiffAtMost {
                    a: 3 * leg + prev,
                    b: 3 * leg + k,
                    dp_pa: 10_000.0
                }]
            );
        }
    }
}

#[test]
fn grouped_controller_opens_whole_groups() {
    let mut ctl = PhaseController::from_template(Mechanism::Dido, &quadruped(), &th()).unwrap();
    let mut cmd = ctl.commands();
    let mut p = vec![g(0.0); 14];
    p[12] = g(122.0);
    for c in [2, 5, 8, 11] {
        p[c] = g(75.0);
    }
    ctl.update(0.0, &p, &mut cmd);
    assert_eq!(open(&cmd), vec![0, 3, 6, 9, 14, 17, 20, 23]);
    for c in [0, 3, 6] {
        p[c] = g(75.0);
    }
    ctl.update(0.1, &p, &mut cmd);
    assert_eq!(
        ctl.status().phase,
        0,
        "the phase waits for the last chamber of the group"
    );
    assert_eq!(open(&cmd), vec![9, 14, 17, 20, 23]);
}

#[test]
fn template_errors_name_the_problem() {
    let t = th();
    let mut no_link = layout(2);
    no_link.links.clear();
    assert_eq!(
        Mechanism::Iear.phases(&no_link, &t),
        Err(ControlError::MissingLink { from: 1, to: 0 })
    );
    assert!(Mechanism::Dido.phases(&no_link, &t).is_ok(), "DIDO needs no links");

    let mut no_buffer = layout(2);
    no_buffer.buffer = None;
    assert_eq!(Mechanism::Eear.phases(&no_buffer, &t), Err(ControlError::MissingBuffer));
    let mut no_outlet = layout(2);
    no_outlet.chambers[1].buffer_outlet = None;
    assert_eq!(
        Mechanism::IearEear.phases(&no_outlet, &t),
        Err(ControlError::MissingBufferOutlet { chamber: 1 })
    );

    let inverted = Thresholds::from_gauge_kpa(10.0, 75.0, 10.0);
    let e = Mechanism::Dido.phases(&layout(2), &inverted).unwrap_err();
    assert!(
        matches!(
            e,
            ControlError::BadThreshold {
                field: ThresholdField::PLow,
                rule: ThresholdRule::BelowHigh { .. },
                ..
            }
        ),
        "{e}"
    );
    assert!(e.to_string().contains("176325"), "{e}");
    let below_atm = Thresholds::from_gauge_kpa(75.0, 0.0, 10.0);
    assert!(matches!(
        Mechanism::Dido.phases(&layout(2), &below_atm),
        Err(ControlError::BadThreshold {
            field: ThresholdField::PLow,
            ..
        })
    ));
    let no_dp = Thresholds::from_gauge_kpa(75.0, 10.0, 0.0);
    assert!(Mechanism::Dido.phases(&layout(2), &no_dp).is_ok());
    let e = Mechanism::Iear.phases(&layout(2), &no_dp).unwrap_err();
    assert!(
        matches!(
            e,
            ControlError::BadThreshold {
                field: ThresholdField::Dp,
                rule: ThresholdRule::Positive,
                ..
            }
        ),
        "{e}"
    );

    let mut one = layout(2);
    one.groups = vec![vec![0, 1]];
    assert_eq!(
        Mechanism::Dido.phases(&one, &t),
        Err(ControlError::TooFewGroups { groups: 1 })
    );
    let mut uneven = layout(3);
    uneven.groups = vec![vec![0, 1], vec![2]];
    assert!(
        Mechanism::Dido.phases(&uneven, &t).is_ok(),
        "DIDO groups may differ in size"
    );
    assert_eq!(
        Mechanism::Iear.phases(&uneven, &t),
        Err(ControlError::GroupSizeMismatch {
            group: 1,
            len: 1,
            expected: 2
        })
    );
    let mut twice = layout(3);
    twice.groups = vec![vec![0, 1], vec![1, 2]];
    assert_eq!(
        Mechanism::Dido.phases(&twice, &t),
        Err(ControlError::ChamberInTwoGroups {
            chamber: 1,
            first_group: 0,
            second_group: 1
        })
    );
    let mut missing = layout(2);
    missing.groups = vec![vec![0], vec![5]];
    assert_eq!(
        Mechanism::Dido.phases(&missing, &t),
        Err(ControlError::ChamberOutOfRange {
            group: 1,
            chamber: 5,
            n_chambers: 2
        })
    );
}

#[test]
fn custom_phase_list_indices_are_validated() {
    let ok = || {
        vec![Phase::new(
            "fill",
            vec![Action::single(1, Condition::AtLeast { node: 2, p_pa: 2e5 })],
        )]
    };
    assert!(PhaseController::new(ok(), 3, 2).is_ok());
    assert!(matches!(
        PhaseController::new(ok(), 3, 1),
        Err(ControlError::ValveOutOfRange {
            phase: 0,
            action: 0,
            step: 0,
            valve: 1,
            n_valves: 1
        })
    ));
    assert!(matches!(
        PhaseController::new(ok(), 2, 2),
        Err(ControlError::NodeOutOfRange {
            node: 2,
            n_nodes: 2,
            ..
        })
    ));
    assert_eq!(
        PhaseController::new(Vec::new(), 3, 2).err(),
        Some(ControlError::NoPhases)
    );
    let mut empty = ok();
    empty[0].actions[0].steps[0].until.clear();
    assert!(matches!(
        PhaseController::new(empty, 3, 2),
        Err(ControlError::EmptyStep { .. })
    ));
    let nan = vec![Phase::new(
        "x",
        vec![Action::single(
            0,
            Condition::AtMost {
                node: 0,
                p_pa: f64::NAN,
            },
        )],
    )];
    assert!(matches!(
        PhaseController::new(nan, 3, 2),
        Err(ControlError::ThresholdNotFinite { .. })
    ));
    let pump = airloop_control::PumpHysteresis::paper_default(3);
    assert_eq!(
        PhaseController::new(ok(), 3, 2).unwrap().with_pump(Some(pump)).err(),
        Some(ControlError::TankNodeOutOfRange { node: 3, n_nodes: 3 })
    );
}

#[test]
fn mechanism_names_round_trip() {
    for m in Mechanism::ALL {
        assert_eq!(m.as_str().parse::<Mechanism>(), Ok(m));
        assert_eq!(m.to_string(), m.as_str());
    }
    assert_eq!(" IEAR+EEAR ".parse::<Mechanism>(), Ok(Mechanism::IearEear));
    let e = "iear-eear".parse::<Mechanism>().unwrap_err();
    assert!(e.to_string().contains("iear-eear"));
}

#[test]
fn status_reports_sizes_from_layout() {
    let ctl = PhaseController::from_template(Mechanism::IearEear, &layout(2), &th()).unwrap();
    assert_eq!((ctl.n_nodes(), ctl.n_valves()), (4, 7));
    assert_eq!(ctl.pump().unwrap().tank(), 2);
    let _ = ctl.status();
}
