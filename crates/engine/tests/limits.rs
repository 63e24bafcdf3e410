//! A run that cannot make progress stops with an error naming the input at fault, and work
//! that cannot be done is refused before it starts (robustness report H1–H3, D3, U3).
use std::time::Instant;

use airloop_control::Mechanism;
use airloop_engine::reference::{C1, C2, TANK, controller, double_bellows_s14};
use airloop_engine::{IntegratorKind, Limits, Mode, Options, Progress, SimError, simulate};
use airloop_model::flow::Iso6358;
use airloop_model::volume::DoubleBellows;
use airloop_model::{FlowLaw, Network, NodeKind, VolumeModel};

fn with_valve_c(c_dm3_s_bar: f64) -> Network {
    let mut net = double_bellows_s14();
    for p in &mut net.passages {
        p.forward = FlowLaw::Iso6358(Iso6358::new(c_dm3_s_bar * 1e-8, 0.3));
    }
    net
}

fn run(net: &Network, opts: &Options) -> (Result<airloop_engine::Outcome, SimError>, f64) {
    let mut ctl = controller(Mechanism::Iear);
    let t0 = Instant::now();
    let r = simulate(net, &mut ctl, opts);
    (r, t0.elapsed().as_secs_f64())
}

fn secs(duration_s: f64) -> Options {
    Options {
        duration_s,
        ..Options::default()
    }
}

/// No number in a message printed with more than 12 digits in a row (U4).
fn no_long_numbers(msg: &str) {
    let mut run = 0;
    for ch in msg.chars() {
        run = if ch.is_ascii_digit() { run + 1 } else { 0 };
        assert!(run <= 12, "a long number in: {msg}");
    }
}

#[test]
fn a_huge_valve_conductance_stops_on_the_step_budget_naming_a_chamber_passage() {
    // H2: C = 1e6 dm³/(s·bar) into 25 mL chambers is a time constant of ~1e-10 s: an explicit
    // method needs ~1e10 steps per simulated second. Without a budget a 2 s run does not end.
    let (r, wall) = run(&with_valve_c(1e6), &secs(2.0));
    let e = r.unwrap_err();
    let msg = e.to_string();
    match &e {
        SimError::WorkBudget {
            steps, stiffest, t_s, ..
        } => {
            assert!(*steps > 100_000 && *t_s < 1.0, "{msg}");
            let s = stiffest.as_ref().expect("a diagnosis");
            // The chambers are 40 times smaller than the tank: the stiffness is at a chamber.
            assert!(s.node == "c1" || s.node == "c2", "{msg}");
            assert!(s.tau_s < 1e-8, "{msg}");
        }
        other => panic!("expected the step budget, got {other}"),
    }
    assert!(
        msg.contains("limits.max_steps_per_s") && msg.contains("passage \""),
        "{msg}"
    );
    no_long_numbers(&msg);
    assert!(wall < 20.0, "took {wall} s");
}

#[test]
fn a_femtolitre_tank_is_named_as_the_stiff_node() {
    // H2b: a 1e-15 L tank.
    let mut net = double_bellows_s14();
    net.nodes[TANK].kind = NodeKind::Rigid { volume_m3: 1e-18 };
    let (r, wall) = run(&net, &secs(2.0));
    let e = r.unwrap_err();
    let msg = e.to_string();
    let s = match &e {
        SimError::WorkBudget { stiffest, .. }
        | SimError::StepTooSmall { stiffest, .. }
        | SimError::Diverged { stiffest, .. } => stiffest.as_ref().expect("a diagnosis"),
        other => panic!("expected a stiffness error, got {other}"),
    };
    assert_eq!(s.node, "tank", "{msg}");
    assert_eq!(s.capacity_m3, 1e-18, "{msg}");
    no_long_numbers(&msg);
    assert!(wall < 20.0, "took {wall} s");
}

#[test]
fn a_gigahertz_sample_rate_and_a_nanosecond_rk4_step_are_refused_before_the_run() {
    // H3: before the fix both crawled (2e9 samples, 2e9 steps); now nothing is simulated.
    let net = double_bellows_s14();
    for opts in [
        Options {
            mode: Mode::Sampled { rate_hz: 1e9 },
            ..secs(2.0)
        },
        Options {
            integrator: IntegratorKind::Rk4Fixed { h_s: 1e-9 },
            ..secs(2.0)
        },
    ] {
        let (r, wall) = run(&net, &opts);
        match r.unwrap_err() {
            SimError::Limit(l) => {
                assert_eq!(l.field, "limits.max_steps_per_s");
                assert!((l.needed - 1e9).abs() < 1.0, "{l}");
                let msg = l.to_string();
                assert!(msg.contains("1e9") && msg.contains("max_steps_per_s = 100000"), "{msg}");
            }
            other => panic!("expected a limit, got {other}"),
        }
        assert!(wall < 0.1, "took {wall} s");
        // Raising the limit lets a short such run go (it is legal, only slow).
        let raised = Options {
            duration_s: 1e-4,
            limits: Limits {
                max_steps_per_s: 2e9,
                ..Limits::default()
            },
            ..opts
        };
        run(&net, &raised).0.unwrap();
    }
}

#[test]
fn an_absurd_conductance_names_the_passage_and_prints_short_numbers() {
    // U3: C = 1e30 dm³/(s·bar) gave "pressure of node tank is -733943587160.3475 Pa".
    let (r, _) = run(&with_valve_c(1e30), &secs(1.0));
    let e = r.unwrap_err();
    let msg = e.to_string();
    let s = match &e {
        SimError::WorkBudget { stiffest, .. }
        | SimError::StepTooSmall { stiffest, .. }
        | SimError::Diverged { stiffest, .. } => stiffest.as_ref().expect("a diagnosis"),
        other => panic!("expected a stiffness error, got {other}"),
    };
    assert!(s.tau_s < 1e-20, "{msg}");
    assert!(msg.contains(&format!("passage \"{}\"", s.passage)), "{msg}");
    no_long_numbers(&msg);
}

#[test]
fn a_nanometre_bellows_radius_names_a_chamber_when_the_step_collapses() {
    // U3: r = 1e-9 mm gave "the integrator's step fell to 9.4e-13 s" and nothing more.
    let mut net = double_bellows_s14();
    net.actuators[0].model = VolumeModel::DoubleBellows(DoubleBellows {
        r_m: 1e-12,
        s_m: 10e-3,
        l_m: 0.150,
        k_n_per_m: 400.0,
    });
    let (r, _) = run(&net, &secs(1.0));
    let e = r.unwrap_err();
    let msg = e.to_string();
    let s = match &e {
        SimError::WorkBudget { stiffest, .. }
        | SimError::StepTooSmall { stiffest, .. }
        | SimError::Diverged { stiffest, .. } => stiffest.as_ref().expect("a diagnosis"),
        other => panic!("expected a stiffness error, got {other}"),
    };
    assert!(s.node == net.nodes[C1].name || s.node == net.nodes[C2].name, "{msg}");
    no_long_numbers(&msg);
}

#[test]
fn a_billion_second_run_is_refused_at_once_with_or_without_a_trace() {
    // D3 / H1: 1e9 s at 1 kHz is 1e12 controller samples (a day of CPU, or 180 TB of trace).
    let net = double_bellows_s14();
    for (record_hz, mode, field) in [
        (
            Some(1000.0),
            Mode::Sampled { rate_hz: 1000.0 },
            "limits.max_control_samples",
        ),
        (None, Mode::Sampled { rate_hz: 1000.0 }, "limits.max_control_samples"),
        (Some(1000.0), Mode::EventLocated, "limits.max_record_samples"),
    ] {
        let opts = Options {
            record_hz,
            mode,
            ..secs(1e9)
        };
        let (r, wall) = run(&net, &opts);
        match r.unwrap_err() {
            SimError::Limit(l) => assert_eq!(l.field, field, "{l}"),
            other => panic!("expected a limit, got {other}"),
        }
        assert!(wall < 0.1, "took {wall} s");
    }
}

#[test]
fn the_reference_case_runs_far_inside_the_step_budget_and_publishes_its_progress() {
    let net = double_bellows_s14();
    let progress = Progress::watched();
    let opts = Options {
        progress: progress.clone(),
        ..secs(60.0)
    };
    let (r, _) = run(&net, &opts);
    let out = r.unwrap();
    // Measured 72 in the busiest second (the shipped systems: 42–94): far below the default
    // budget of 1e5.
    assert!(
        out.peak_steps_per_s > 10.0 && out.peak_steps_per_s < 1e4,
        "{}",
        out.peak_steps_per_s
    );
    assert_eq!(progress.t_s(), 60.0);
    // A budget below the need stops the run: the budget is really enforced. (In event mode:
    // sampled at 1 kHz, a budget under 1000 steps/s refuses the sample rate before the run.)
    let tight = Options {
        mode: Mode::EventLocated,
        limits: Limits {
            max_steps_per_s: out.peak_steps_per_s / 2.0,
            ..Limits::default()
        },
        ..secs(60.0)
    };
    assert!(matches!(run(&net, &tight).0, Err(SimError::WorkBudget { .. })));
}

#[test]
fn an_invalid_step_bound_is_reported_under_its_own_name() {
    // Report U5: h_min = -1 s was reported as "h_max = 0.05: steps need 0 < h_min < h_max".
    let mut o = Options::default();
    o.tolerances.h_min_s = -1.0;
    let msg = o.validate().unwrap_err().to_string();
    assert!(msg.contains("h_min = -1"), "{msg}");
    let mut o = Options::default();
    o.tolerances.h_max_s = -1e300;
    let msg = o.validate().unwrap_err().to_string();
    assert!(msg.contains("h_max = -1e300"), "{msg}");
    let mut o = Options::default();
    o.tolerances.h_min_s = 1.0;
    let msg = o.validate().unwrap_err().to_string();
    assert!(msg.contains("h_min = 1 s is not below h_max = 0.05 s"), "{msg}");
}
