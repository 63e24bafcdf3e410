//! Without a trace, a run's memory does not grow with its duration: the number of heap
//! allocations of a 6 s and a 60 s run of the reference case are the same.
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

use airloop_control::Mechanism;
use airloop_engine::reference::{controller, double_bellows_s14};
use airloop_engine::{Mode, Options, simulate};

struct Counting;

thread_local! {
    // Per thread: the test harness's own threads allocate too.
    static ALLOCS: Cell<u64> = const { Cell::new(0) };
}

fn bump() {
    ALLOCS.with(|c| c.set(c.get() + 1));
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        bump();
        unsafe { System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        unsafe { System.dealloc(p, l) }
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, n: usize) -> *mut u8 {
        bump();
        unsafe { System.realloc(p, l, n) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn allocations(duration_s: f64, mode: Mode) -> u64 {
    let net = double_bellows_s14();
    let mut ctl = controller(Mechanism::Iear);
    let opts = Options {
        duration_s,
        mode,
        keep_cycle_times: false,
        ..Options::default()
    };
    let before = ALLOCS.with(Cell::get);
    let out = simulate(&net, &mut ctl, &opts).unwrap();
    let after = ALLOCS.with(Cell::get);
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
