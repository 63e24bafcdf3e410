//! Pump hysteresis, stall detection, `watch` and the phase loop guard, on a hand-set plant.

mod common;

use airloop_control::{
    Action, Commands, Condition, Controller, Mechanism, Phase, PhaseController, PumpHysteresis, StallConfig, Thresholds,
};
use common::{g, layout, open};

fn dido2() -> PhaseController {
    let th = Thresholds::from_gauge_kpa(75.0, 10.0, 10.0);
    PhaseController::from_template(Mechanism::Dido, &layout(2), &th).unwrap()
}

#[test]
fn pump_hysteresis_switches_at_120_and_125_kpa_gauge() {
    let mut h = PumpHysteresis::paper_default(0);
    let seq = [
        (110.0, true),
        (124.999, true),
        (125.0, false),
        (122.0, false),
        (120.001, false),
        (120.0, true),
        (123.0, true),
    ];
    for (kpa, on) in seq {
        assert_eq!(h.update(&[g(kpa)]), on, "at {kpa} kPa gauge");
    }
    let mut full = PumpHysteresis::paper_default(0);
    assert!(!full.update(&[g(126.0)]), "a full tank does not start the pump");
    let mut mid = PumpHysteresis::paper_default(0);
    assert!(mid.update(&[g(122.0)]), "a tank below p_tank_high is topped up first");
    assert_eq!(
        mid.next_switch(),
        Condition::AtLeast {
            node: 0,
            p_pa: 226_325.0
        }
    );
    assert!(PumpHysteresis::from_gauge_kpa(0, 125.0, 120.0).is_err());
}

#[test]
fn controller_commands_pump_by_tank_hysteresis() {
    let mut ctl = dido2();
    let mut cmd = ctl.commands();
    let mut p = [g(0.0), g(0.0), g(100.0), g(0.0)];
    ctl.update(0.0, &p, &mut cmd);
    assert!(cmd.pump);
    p[2] = g(125.0);
    ctl.update(0.001, &p, &mut cmd);
    assert!(!cmd.pump);
    p[2] = g(121.0);
    ctl.update(0.002, &p, &mut cmd);
    assert!(!cmd.pump);
    p[2] = g(120.0);
    ctl.update(0.003, &p, &mut cmd);
    assert!(cmd.pump);
}

/// Sampled mode at 1 kHz: chamber 0 fills at 100 Pa/ms until it reaches `ceiling` (a tank
/// that cannot supply p_high), chamber 1 already vented. Returns the stall time.
fn run_until_stall(ctl: &mut PhaseController, ceiling: f64, t_end: f64) -> Option<f64> {
    let mut cmd = ctl.commands();
    let mut p = [g(0.0), g(0.0), g(122.0), g(0.0)];
    let mut i = 0u32;
    loop {
        let t = f64::from(i) * 1e-3;
        if t > t_end {
            return None;
        }
        ctl.update(t, &p, &mut cmd);
        if let Some(s) = ctl.status().stall {
            assert!(cmd.valves.iter().all(|v| !v) && !cmd.pump, "safe state on stall");
            return Some(s.t_s);
        }
        if cmd.valves[0] {
            p[0] = (p[0] + 100.0).min(ceiling);
        }
        i += 1;
    }
}

#[test]
fn phase_whose_pressure_stops_rising_is_reported_stalled() {
    let mut ctl = dido2();
    let t = run_until_stall(&mut ctl, g(60.0), 60.0).expect("must stall");
    // progress stops at 0.6 s; windows of 3 s from t = 0: progress at 3 s, none at 6 s
    assert!((t - 6.0).abs() < 1.5e-3, "stall at {t}");
    let s = ctl.status().stall.unwrap();
    assert_eq!(s.phase, 0);
    assert_eq!(s.unmet, Condition::AtLeast { node: 0, p_pa: g(75.0) });

    // stays stalled and safe even if the pressure then recovers
    let mut cmd = ctl.commands();
    cmd.valves.fill(true);
    cmd.pump = true;
    ctl.update(7.0, &[g(80.0), g(0.0), g(100.0), g(0.0)], &mut cmd);
    assert!(cmd.valves.iter().all(|v| !v) && !cmd.pump);
    assert_eq!(ctl.status().stall, Some(s));
    let mut w = Vec::new();
    ctl.watch(&mut w);
    assert!(w.is_empty());
    assert_eq!(ctl.next_deadline(7.0), None);

    ctl.reset();
    assert_eq!(ctl.status().stall, None);
}

#[test]
fn stall_window_and_progress_threshold_are_configurable() {
    // ceiling never reached: 0.05 kPa/s of progress is below the default 0.2 kPa per 3 s
    let slow = |min_progress_pa: f64| {
        let th = Thresholds::from_gauge_kpa(75.0, 10.0, 10.0);
        let mut ctl = PhaseController::from_template(Mechanism::Dido, &layout(2), &th)
            .unwrap()
            .with_stall(StallConfig {
                min_progress_pa,
                ..StallConfig::default()
            })
            .unwrap();
        let mut cmd = ctl.commands();
        let mut p = [g(0.0), g(0.0), g(122.0), g(0.0)];
        for i in 0..20_000u32 {
            let t = f64::from(i) * 1e-3;
            p[0] = g(0.05 * t);
            ctl.update(t, &p, &mut cmd);
            if let Some(s) = ctl.status().stall {
                return Some(s.t_s);
            }
        }
        None
    };
    let t = slow(200.0).expect("0.15 kPa per window is no progress");
    assert!((t - 3.0).abs() < 1.5e-3, "{t}");
    assert_eq!(
        slow(100.0),
        None,
        "with 0.1 kPa required, 0.15 kPa per window is progress"
    );
    assert!(
        StallConfig {
            window_s: 0.0,
            ..StallConfig::default()
        }
        .validate()
        .is_err()
    );
    assert!(
        StallConfig {
            min_progress_pa: f64::NAN,
            ..StallConfig::default()
        }
        .validate()
        .is_err()
    );
}

#[test]
fn phase_longer_than_timeout_is_stalled_even_while_progressing() {
    let th = Thresholds::from_gauge_kpa(75.0, 10.0, 10.0);
    let mut ctl = PhaseController::from_template(Mechanism::Dido, &layout(2), &th).unwrap();
    let mut cmd = ctl.commands();
    let mut p = [g(0.0), g(0.0), g(122.0), g(0.0)];
    let mut stall = None;
    for i in 0..40_000u32 {
        let t = f64::from(i) * 1e-3;
        p[0] = g(1.0 * t); // 1 kPa/s: 3 kPa per window, but 75 s to p_high
        ctl.update(t, &p, &mut cmd);
        if let Some(s) = ctl.status().stall {
            stall = Some(s);
            break;
        }
    }
    let s = stall.expect("phase timeout");
    assert!((s.t_s - 30.0).abs() < 1.5e-3, "{}", s.t_s);
    assert_eq!(s.unmet, Condition::AtLeast { node: 0, p_pa: g(75.0) });
}

#[test]
fn next_deadline_lets_event_mode_detect_a_stall_without_pressure_events() {
    let mut ctl = dido2();
    let mut cmd = ctl.commands();
    assert_eq!(
        ctl.next_deadline(0.0),
        None,
        "nothing scheduled before the first update"
    );
    let mut p = [g(0.0), g(0.0), g(122.0), g(0.0)];
    ctl.update(0.0, &p, &mut cmd);
    assert_eq!(ctl.next_deadline(0.0), Some(3.0));
    p[0] = g(30.0);
    ctl.update(3.0, &p, &mut cmd);
    assert_eq!(ctl.status().stall, None, "30 kPa of progress in the window");
    assert_eq!(ctl.next_deadline(3.0), Some(6.0));
    ctl.update(6.0, &p, &mut cmd);
    let s = ctl.status().stall.expect("no progress between 3 s and 6 s");
    assert_eq!((s.phase, s.t_s), (0, 6.0));
}

/// Sets `p` so that `c` just holds, leaving other nodes alone.
fn satisfy(c: &Condition, p: &mut [f64]) {
    match *c {
        Condition::AtLeast { node, p_pa } | Condition::AtMost { node, p_pa } => p[node] = p_pa,
        Condition::DiffAtMost { a, b, dp_pa } => p[a] = p[b] + dp_pa,
    }
}

/// Every watched condition, once it holds, changes the commands; unchanged pressures don't.
fn assert_watch_is_exact(ctl: &PhaseController, t: f64, p: &[f64]) -> Vec<Condition> {
    let mut w = Vec::new();
    ctl.watch(&mut w);
    let run = |p: &[f64]| {
        let mut c = ctl.clone();
        let mut cmd = ctl.commands();
        c.update(t, p, &mut cmd);
        cmd
    };
    let base: Commands = run(p);
    for c in &w {
        assert!(!c.holds(p), "{c:?} already holds");
        let mut q = p.to_vec();
        satisfy(c, &mut q);
        assert_ne!(run(&q), base, "{c:?} becoming true must change the commands");
    }
    w
}

#[test]
fn watch_returns_exactly_the_conditions_that_change_the_output() {
    let mut ctl = dido2();
    let mut cmd = ctl.commands();
    let mut p = [g(0.0), g(40.0), g(122.0), g(0.0)];
    ctl.update(0.0, &p, &mut cmd);
    let w = assert_watch_is_exact(&ctl, 0.001, &p);
    assert_eq!(
        w,
        vec![
            Condition::AtLeast { node: 0, p_pa: g(75.0) },
            Condition::AtMost { node: 1, p_pa: g(10.0) },
            Condition::AtLeast {
                node: 2,
                p_pa: g(125.0)
            },
        ]
    );
    // once chamber 1 is vented its condition is no longer watched
    p[1] = g(5.0);
    ctl.update(0.1, &p, &mut cmd);
    let w = assert_watch_is_exact(&ctl, 0.101, &p);
    assert_eq!(
        w,
        vec![
            Condition::AtLeast { node: 0, p_pa: g(75.0) },
            Condition::AtLeast {
                node: 2,
                p_pa: g(125.0)
            }
        ]
    );

    // EEAR: the running buffer step's two exits are watched, the atmosphere step is not yet
    let th = Thresholds::from_gauge_kpa(75.0, 10.0, 10.0);
    let mut eear = PhaseController::from_template(Mechanism::Eear, &layout(2), &th).unwrap();
    let p = [g(0.0), g(70.0), g(126.0), g(20.0)];
    eear.update(0.0, &p, &mut cmd);
    let w = assert_watch_is_exact(&eear, 0.001, &p);
    assert_eq!(
        w,
        vec![
            Condition::AtLeast { node: 0, p_pa: g(75.0) },
            Condition::AtMost { node: 1, p_pa: g(10.0) },
            Condition::DiffAtMost {
                a: 1,
                b: 3,
                dp_pa: 2_000.0
            },
            Condition::AtMost {
                node: 2,
                p_pa: g(120.0)
            },
        ]
    );
}

#[test]
fn phase_list_whose_conditions_all_hold_advances_one_cycle_per_update() {
    let always = Condition::AtLeast { node: 0, p_pa: 0.0 };
    let phases = vec![
        Phase::new("a", vec![Action::single(0, always)]),
        Phase::new("b", vec![Action::single(1, always), Action::default()]),
    ];
    let mut ctl = PhaseController::new(phases, 1, 2).unwrap();
    let mut cmd = ctl.commands();
    for i in 1..=5u64 {
        ctl.update(i as f64, &[1e5], &mut cmd);
        let s = ctl.status();
        assert_eq!((s.cycles, s.phase, s.cycle_start_s), (i, 0, i as f64));
        assert!(open(&cmd).is_empty(), "a step that holds at once never opens its valve");
    }
    // the guard left phase 0 unevaluated: nothing to watch but the pump (none here), no stall
    assert_eq!(ctl.status().stall, None);
    assert_eq!(ctl.next_deadline(5.0), None);
    let mut w = Vec::new();
    ctl.watch(&mut w);
    assert!(w.is_empty(), "{w:?}");
}

#[test]
fn cycle_count_and_start_times_follow_a_simulated_dido_run() {
    let mut ctl = dido2();
    let mut cmd = ctl.commands();
    let atm = g(0.0);
    let mut p = [atm, atm, g(122.0), atm];
    let mut starts = Vec::new();
    let mut last = 0;
    for i in 0..10_000u32 {
        let t = f64::from(i) * 1e-3;
        ctl.update(t, &p, &mut cmd);
        let s = ctl.status();
        if s.cycles != last {
            assert_eq!(s.cycles, last + 1);
            last = s.cycles;
            starts.push(s.cycle_start_s);
        }
        for (c, pc) in p.iter_mut().take(2).enumerate() {
            if cmd.valves[c] {
                *pc += 100.0;
            }
            if cmd.valves[2 + c] {
                *pc = (*pc - 100.0).max(atm);
            }
        }
    }
    // first cycle: two fills from atmosphere, 750 samples each; then each phase is a fill
    // from p_low to p_high (650 samples), the vent (650) overlapping it
    assert!((starts[0] - 1.5).abs() < 2.5e-3, "{starts:?}");
    assert!(starts.len() >= 6, "{starts:?}");
    for w in starts.windows(2) {
        assert!((w[1] - w[0] - 1.3).abs() < 2.5e-3, "{starts:?}");
    }
}
