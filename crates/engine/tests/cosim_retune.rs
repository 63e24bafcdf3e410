//! The working point of the controller inside changed between steps
//! ([`Cosim::set_working_point`]): it acts from the next sample on, a refused one changes
//! nothing, and another mechanism takes over without the cycle count going back.
//!
//! The inlet closing pressure is exact to one sample: the controller closes the inlet at the
//! first 1 kHz sample at which `p(c1) >= p_high`, so the pressure at the communication point
//! where the command goes off is `>= p_high`, and the one a sample earlier is `< p_high`.

use airloop_control::{ControlError, Mechanism, PhaseController, ThresholdField, Thresholds};
use airloop_engine::reference::{C1, INLET1, LINK12, LINK21, controller, double_bellows_layout, double_bellows_s14};
use airloop_engine::{Cosim, CosimError, Options};

fn opts() -> Options {
    Options {
        duration_s: 30.0,
        keep_cycle_times: false,
        ..Options::default()
    }
}

/// Steps in 1 ms from the current time to `to_s` and returns, for every closing of inlet 1,
/// the chamber-1 pressure a sample before and at the closing.
fn closings(cs: &mut Cosim<'_, PhaseController>, to_s: f64) -> Vec<(f64, f64, f64)> {
    let mut out = Vec::new();
    let mut k = (cs.time() * 1e3).round() as u64;
    let (mut was_on, mut p_prev) = (cs.commands().valves[INLET1], cs.pressures()[C1]);
    while (k as f64) < to_s * 1e3 - 0.5 {
        k += 1;
        cs.step_to(k as f64 * 1e-3).unwrap();
        let (on, p) = (cs.commands().valves[INLET1], cs.pressures()[C1]);
        if was_on && !on {
            out.push((cs.time(), p_prev, p));
        }
        (was_on, p_prev) = (on, p);
    }
    out
}

fn assert_closes_at(cl: &[(f64, f64, f64)], p_high_pa: f64) {
    assert!(cl.len() >= 3, "too few closings to judge: {cl:?}");
    for &(t, before, at) in cl {
        assert!(
            before < p_high_pa && at >= p_high_pa,
            "t = {t} s: inlet 1 closed with p(c1) {before} -> {at} Pa, p_high = {p_high_pa} Pa"
        );
    }
}

#[test]
fn a_new_p_high_sets_the_inlet_closing_pressure_from_then_on() {
    let net = double_bellows_s14();
    let opts = opts();
    let layout = double_bellows_layout();
    let th = Thresholds::from_gauge_kpa(75.0, 10.0, 10.0);
    let mut ctl = controller(Mechanism::Dido);
    let mut cs = Cosim::with_controller(&net, &mut ctl, &opts).unwrap();
    assert_closes_at(&closings(&mut cs, 10.0), th.p_high_pa);
    // 60 kPa: 15 kPa lower, far more than the pressure rise of one sample (~0.3 kPa).
    let lower = th.with_gauge_pa(60e3, 10e3, 10e3);
    let cycles = cs.cycles();
    cs.set_working_point(Mechanism::Dido, &layout, &lower).unwrap();
    let after = closings(&mut cs, 20.0);
    assert_closes_at(&after, lower.p_high_pa);
    // The machine was not restarted: it went on counting cycles, faster at the lower p_high.
    assert!(cs.cycles() > cycles + 3, "{} then {}", cycles, cs.cycles());
    // And back up: the closings follow again.
    cs.set_working_point(Mechanism::Dido, &layout, &th).unwrap();
    assert_closes_at(&closings(&mut cs, 30.0), th.p_high_pa);
}

#[test]
fn a_p_high_below_a_filling_chamber_closes_its_inlet_at_the_next_sample() {
    let net = double_bellows_s14();
    let opts = opts();
    let layout = double_bellows_layout();
    let mut ctl = controller(Mechanism::Dido);
    let mut cs = Cosim::with_controller(&net, &mut ctl, &opts).unwrap();
    // Step until inlet 1 is filling chamber 1 above 40 kPa gauge.
    let mut k = 0u64;
    loop {
        k += 1;
        cs.step_to(k as f64 * 1e-3).unwrap();
        let p = cs.pressures()[C1] - net.air.p_atm_pa;
        if cs.commands().valves[INLET1] && p > 40e3 {
            break;
        }
        assert!(k < 10_000, "inlet 1 never filled chamber 1 past 40 kPa");
    }
    let th = Thresholds::from_gauge_kpa(30.0, 10.0, 10.0);
    cs.set_working_point(Mechanism::Dido, &layout, &th).unwrap();
    // The change acts from the first sample after the current time, not before it.
    assert!(cs.commands().valves[INLET1]);
    cs.step_to((k + 1) as f64 * 1e-3).unwrap();
    assert!(!cs.commands().valves[INLET1], "the inlet must close at the next sample");
}

#[test]
fn a_bad_working_point_is_refused_and_the_run_goes_on_unchanged() {
    let net = double_bellows_s14();
    let opts = opts();
    let layout = double_bellows_layout();
    let th = Thresholds::from_gauge_kpa(75.0, 10.0, 10.0);
    let mut ctl = controller(Mechanism::Dido);
    let mut cs = Cosim::with_controller(&net, &mut ctl, &opts).unwrap();
    closings(&mut cs, 5.0);
    // p_high below p_low, then a NaN, then IEAR's Δp wider than p_high − p_low.
    let bad = [
        (Mechanism::Dido, th.with_gauge_pa(5e3, 10e3, 10e3), ThresholdField::PLow),
        (
            Mechanism::Dido,
            th.with_gauge_pa(f64::NAN, 10e3, 10e3),
            ThresholdField::PHigh,
        ),
        (Mechanism::Iear, th.with_gauge_pa(75e3, 10e3, 70e3), ThresholdField::Dp),
    ];
    for (m, t, field) in bad {
        match cs.set_working_point(m, &layout, &t) {
            Err(CosimError::WorkingPoint(ControlError::BadThreshold { field: f, .. })) => {
                assert_eq!(f, field, "{t:?}")
            }
            other => panic!("{t:?} must be refused naming {field:?}, got {other:?}"),
        }
    }
    let msg = cs
        .set_working_point(Mechanism::Dido, &layout, &bad[0].1)
        .unwrap_err()
        .to_string();
    assert!(msg.contains("p_low"), "{msg}");
    // The run goes on at the old working point, and equals a run that was never asked.
    assert_closes_at(&closings(&mut cs, 15.0), th.p_high_pa);
    let mut ctl2 = controller(Mechanism::Dido);
    let mut plain = Cosim::with_controller(&net, &mut ctl2, &opts).unwrap();
    for k in 1..=15_000 {
        plain.step_to(k as f64 * 1e-3).unwrap();
    }
    assert_eq!(plain.pressures(), cs.pressures());
    assert_eq!(plain.cycles(), cs.cycles());
}

#[test]
fn another_mechanism_takes_over_at_the_next_sample_and_cycles_count_on() {
    let net = double_bellows_s14();
    let opts = opts();
    let layout = double_bellows_layout();
    let th = Thresholds::from_gauge_kpa(75.0, 10.0, 10.0);
    let mut ctl = controller(Mechanism::Dido);
    let mut cs = Cosim::with_controller(&net, &mut ctl, &opts).unwrap();
    let mut links_used = false;
    for k in 1..=8000 {
        cs.step_to(k as f64 * 1e-3).unwrap();
        links_used |= cs.commands().valves[LINK12] || cs.commands().valves[LINK21];
    }
    assert!(!links_used, "DIDO never recirculates");
    let cycles = cs.cycles();
    assert!(cycles >= 3);
    cs.set_working_point(Mechanism::Iear, &layout, &th).unwrap();
    let mut last = cycles;
    for k in 8001..=20_000 {
        cs.step_to(k as f64 * 1e-3).unwrap();
        links_used |= cs.commands().valves[LINK12] || cs.commands().valves[LINK21];
        assert!(cs.cycles() >= last, "the cycle count went back at {k} ms");
        last = cs.cycles();
    }
    assert!(links_used, "IEAR recirculates");
    assert!(cs.cycles() >= cycles + 3, "{cycles} then {}", cs.cycles());
    assert!(cs.stall().is_none());
}
