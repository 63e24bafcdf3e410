//! Without a trace, a run's memory does not grow with its duration: the number of heap
//! allocations of a 6 s and a 60 s run of the reference case are the same.
mod counting;

use airloop_control::Mechanism;
use airloop_engine::reference::{controller, double_bellows_s14};
use airloop_engine::{Mode, Options, simulate};

#[global_allocator]
static GLOBAL: counting::Counting = counting::Counting;

fn allocations(duration_s: f64, mode: Mode) -> u64 {
    let net = double_bellows_s14();
    let mut ctl = controller(Mechanism::Iear);
    let opts = Options {
        duration_s,
        mode,
        keep_cycle_times: false,
        ..Options::default()
    };
    let before = counting::allocations();
    let out = simulate(&net, &mut ctl, &opts).unwrap();
    let after = counting::allocations();
    assert!(out.cycles > 3);
    after - before
}

#[test]
fn memory_is_independent_of_duration_without_a_trace() {
    for mode in [Mode::Sampled { rate_hz: 1000.0 }, Mode::EventLocated] {
        let short = allocations(6.0, mode);
        let long = allocations(60.0, mode);
        assert_eq!(short, long, "{mode:?}: {short} allocations for 6 s, {long} for 60 s");
    }
}
