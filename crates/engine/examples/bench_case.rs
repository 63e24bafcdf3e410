//! Runs the docs/model.md §14 reference case once and prints its result as JSON (for
//! `bench/speedup.py`). `--dido` for DIDO, `--events` for event-located control.
use std::time::Instant;

use airloop_control::Mechanism;
use airloop_engine::reference::{TANK, controller, double_bellows_s14};
use airloop_engine::{Mode, Options, simulate};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let mech = if args.iter().any(|a| a == "--dido") {
        Mechanism::Dido
    } else {
        Mechanism::Iear
    };
    let mode = if args.iter().any(|a| a == "--events") {
        Mode::EventLocated
    } else {
        Mode::Sampled { rate_hz: 1000.0 }
    };
    let net = double_bellows_s14();
    let opts = Options {
        mode,
        ..Options::default()
    };
    // Warm up once, then time the best of five runs.
    let mut best = f64::INFINITY;
    let mut out = None;
    for _ in 0..6 {
        let mut ctl = controller(mech);
        let t0 = Instant::now();
        let o = simulate(&net, &mut ctl, &opts).expect("reference case runs");
        best = best.min(t0.elapsed().as_secs_f64());
        out = Some(o);
    }
    let o = out.expect("ran");
    let ends: Vec<f64> = o
        .cycle_ends_s
        .iter()
        .copied()
        .filter(|t| *t >= 40.0 && *t <= 60.0)
        .collect();
    let f = if ends.len() >= 2 {
        (ends.len() - 1) as f64 / (ends[ends.len() - 1] - ends[0])
    } else {
        f64::NAN
    };
    let g = |i: usize| (o.final_p_abs_pa[i] - 101_325.0) / 1e3;
    println!(
        "{{\"engine\":\"airloop\",\"mechanism\":\"{}\",\"mode\":\"{}\",\"wall_s\":{best:.6},\"sim_s\":60.0,\"cycles\":{},\"frequency_hz\":{f:.5},\"final_kpa\":{{\"tank\":{:.3},\"c1\":{:.3},\"c2\":{:.3}}},\"steps\":{},\"rhs_evals\":{}}}",
        mech.as_str(),
        if matches!(mode, Mode::EventLocated) {
            "events"
        } else {
            "sampled"
        },
        o.cycles,
        g(TANK),
        g(1),
        g(2),
        o.work.steps,
        o.work.rhs_evals
    );
}
