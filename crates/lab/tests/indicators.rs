//! The result row's derived indicators (docs/model.md §9) recomputed from the run's own trace
//! by independent code: the exergy that recirculation delivers and loses, strokes and steps,
//! the walk over the quadruped's stride, and Figure S1's speed indicator.

use airloop_config::System;
use airloop_control::Mechanism;
use airloop_lab::{Experiment, RunResult, run};
use airloop_model::Port;

fn shipped(name: &str) -> System {
    airloop_config::load(name).unwrap_or_else(|e| panic!("{name}: {e}"))
}

fn run_of(sys: &System, m: Mechanism) -> RunResult {
    let r = run(sys, &Experiment::from_system(sys, m)).unwrap();
    assert!(r.row.steady, "{m}: {:?}", r.row.note);
    r
}

fn is_chamber(sys: &System, p: Port) -> bool {
    matches!(p, Port::Node(i) if sys.layout.chambers.iter().any(|c| c.sensor == i))
}

/// Σ over the chamber → chamber passages of ∫ ṁ R_s T ln(p/p_a) dt per cycle, with p the
/// pressure of the passage's `to` (delivered) or `from` (leaving) node; trapezoids over the
/// samples inside the window.
fn link_exergy_mwh(sys: &System, r: &RunResult, at_receiver: bool) -> f64 {
    let trace = r.outcome.trace.as_ref().unwrap();
    let w = r.energy.as_ref().unwrap().window;
    let air = &sys.network.air;
    let mut total = 0.0;
    for (k, pas) in sys.network.passages.iter().enumerate() {
        if !(is_chamber(sys, pas.from) && is_chamber(sys, pas.to)) {
            continue;
        }
        let node = match (at_receiver, pas.from, pas.to) {
            (true, _, Port::Node(i)) | (false, Port::Node(i), _) => i,
            _ => unreachable!(),
        };
        let rate = |j: usize| {
            trace.passage_flow_kg_s[k][j] * air.r_s * air.t_k * (trace.p_abs_pa[node][j] / air.p_atm_pa).ln()
        };
        for j in 1..trace.t_s.len() {
            let (a, b) = (trace.t_s[j - 1], trace.t_s[j]);
            if a >= w.start_s - 1e-9 && b <= w.end_s + 1e-9 {
                total += 0.5 * (rate(j - 1) + rate(j)) * (b - a);
            }
        }
    }
    total / w.cycles as f64 / 3.6
}

#[test]
fn double_bellows_recirculation_delivers_exergy_at_the_receivers_pressure() {
    let sys = shipped("double_bellows");
    let r = run_of(&sys, Mechanism::Iear);
    let row = &r.row;
    let leaving = link_exergy_mwh(&sys, &r, false);
    let arriving = link_exergy_mwh(&sys, &r, true);
    // Same trapezoids over the same samples: agreement to rounding.
    assert!(
        (row.exergy_recirculated_mwh_per_cycle - leaving).abs() <= 1e-9 * leaving,
        "{} vs {leaving}",
        row.exergy_recirculated_mwh_per_cycle
    );
    assert!(
        (row.exergy_recirculation_delivered_mwh_per_cycle - arriving).abs() <= 1e-9 * leaving,
        "{} vs {arriving}",
        row.exergy_recirculation_delivered_mwh_per_cycle
    );
    let loss = row.exergy_recirculated_mwh_per_cycle - row.exergy_recirculation_delivered_mwh_per_cycle;
    assert!((row.exergy_link_loss_mwh_per_cycle - loss).abs() <= 1e-12);
    // Air flows down the pressure difference, so the receiver gets less than the donor gives.
    assert!(
        row.exergy_recirculation_delivered_mwh_per_cycle > 0.0 && loss > 0.0,
        "{row:?}"
    );
    // DIDO has no links: nothing recirculated, delivered or lost.
    let d = run_of(&sys, Mechanism::Dido).row;
    assert_eq!(d.exergy_recirculated_mwh_per_cycle, 0.0);
    assert_eq!(d.exergy_recirculation_delivered_mwh_per_cycle, 0.0);
    assert_eq!(d.exergy_link_loss_mwh_per_cycle, 0.0);
}

#[test]
fn figure_s1_speed_indicator_is_p_high_v_f_over_the_mean_tank_pressure() {
    let sys = shipped("double_bellows");
    for m in [Mechanism::Dido, Mechanism::Iear] {
        let r = run_of(&sys, m);
        let row = &r.row;
        let trace = r.outcome.trace.as_ref().unwrap();
        let w = r.energy.as_ref().unwrap().window;
        // V: each chamber's largest volume in the window, summed.
        let v_ml: f64 = sys
            .layout
            .chambers
            .iter()
            .map(|c| {
                trace
                    .t_s
                    .iter()
                    .zip(&trace.volume_m3[c.sensor])
                    .fold(0.0_f64, |acc, (t, v)| {
                        if *t >= w.start_s && *t <= w.end_s {
                            acc.max(*v)
                        } else {
                            acc
                        }
                    })
                    * 1e6
            })
            .sum();
        assert!((row.actuator_volume_ml - v_ml).abs() <= 1e-12 * v_ml, "{m}");
        // An inflated bellows is larger than two chambers at rest (25.46 mL each, §14).
        assert!(v_ml > 2.0 * 25.46, "{m}: V = {v_ml} mL");
        let q = row.p_high_kpa * v_ml * row.frequency_hz / row.tank_pressure_kpa;
        assert!((row.speed_indicator_ml_per_s - q).abs() <= 1e-9 * q, "{m}: {row:?}");
    }
}

#[test]
fn strokes_and_steps_follow_the_groups_and_the_quadruped_walks_its_stride() {
    let db = run_of(&shipped("double_bellows"), Mechanism::Iear).row;
    // Two chambers, each its own group: two strokes per cycle.
    assert_eq!(db.groups, Some(2));
    assert!((db.stroke_frequency_hz - 2.0 * db.frequency_hz).abs() <= 1e-15);
    assert!((db.energy_mwh_per_stroke - db.energy_mwh_per_cycle / 2.0).abs() <= 1e-15);
    assert_eq!(db.walk_time_s, None, "no [gait] in the Double Bellows file");

    let sys = shipped("quadruped");
    let g = sys.gait.expect("the quadruped file gives a stride");
    let dido = run_of(&sys, Mechanism::Dido).row;
    let iear = run_of(&sys, Mechanism::Iear).row;
    for r in [&dido, &iear] {
        assert_eq!(r.groups, Some(3), "three groups of four chambers");
        assert!((r.stroke_frequency_hz - 3.0 * r.frequency_hz).abs() <= 1e-15);
        assert!((r.energy_mwh_per_stroke * 3.0 - r.energy_mwh_per_cycle).abs() <= 1e-12);
        assert_eq!(r.step_frequency_hz, r.frequency_hz);
        assert_eq!(r.energy_mwh_per_step, r.energy_mwh_per_cycle);
        let t = g.distance_m / (g.stride_m * r.frequency_hz);
        assert!((r.walk_time_s.unwrap() - t).abs() <= 1e-9 * t, "{r:?}");
        assert_eq!(r.walk_distance_mm, Some(900.0));
    }
    // The stride was chosen so that DIDO walks 900 mm in the paper's 95.1 s (the file's note):
    // a stride rounded to 0.1 mm (0.1 %) and the integrator (5e-4) allow 0.2 %.
    let t = dido.walk_time_s.unwrap();
    assert!((t / 95.1 - 1.0).abs() < 2e-3, "DIDO walks 900 mm in {t} s");
    // IEAR is then a prediction; faster than DIDO as in the paper (64.5 s).
    assert!(iear.walk_time_s.unwrap() < t);
}
