//! `update`, `watch` (into a reserved buffer), `status` and `next_deadline` must not
//! allocate: they run at 1 kHz on a valve island.

mod common;

use std::alloc::{GlobalAlloc, Layout as AllocLayout, System};
use std::cell::Cell;
use std::sync::atomic::{AtomicUsize, Ordering};

use airloop_control::{Controller, Mechanism, PhaseController, Thresholds};
use common::{g, layout};

struct Counting;
static ALLOCS: AtomicUsize = AtomicUsize::new(0);

thread_local! {
    /// Only the control loop's own thread is counted: the test harness's main thread
    /// allocates while the test runs (it made this test fail now and then).
    static COUNTING: Cell<bool> = const { Cell::new(false) };
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: AllocLayout) -> *mut u8 {
        if COUNTING.try_with(Cell::get).unwrap_or(false) {
            ALLOCS.fetch_add(1, Ordering::Relaxed);
        }
        unsafe { System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: AllocLayout) {
        unsafe { System.dealloc(p, l) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

/// A crude plant, 100 Pa per ms through every open valve: inlets fill, outlets vent to
/// atmosphere or into the buffer, links move air from the higher chamber to the lower.
fn plant_step(lay: &airloop_control::Layout, open: &[bool], p: &mut [f64]) {
    let atm = g(0.0);
    for (c, ch) in lay.chambers.iter().enumerate() {
        if open[ch.inlet] {
            p[c] += 100.0;
        }
        if open[ch.outlet] || ch.buffer_outlet.is_some_and(|v| open[v]) {
            p[c] = (p[c] - 100.0).max(atm);
        }
    }
    for l in lay.links.iter().filter(|l| open[l.valve]) {
        let (hi, lo) = if p[l.from] > p[l.to] {
            (l.from, l.to)
        } else {
            (l.to, l.from)
        };
        let step = (0.5 * (p[hi] - p[lo])).min(100.0);
        p[hi] -= step;
        p[lo] += step;
    }
}

#[test]
fn control_loop_does_not_allocate() {
    let th = Thresholds::from_gauge_kpa(75.0, 10.0, 10.0);
    for m in Mechanism::ALL {
        let lay = layout(3);
        let mut ctl = PhaseController::from_template(m, &lay, &th).unwrap();
        let mut cmd = ctl.commands();
        let mut watched = Vec::with_capacity(64);
        let atm = g(0.0);
        let mut p = [atm, atm, atm, g(122.0), g(5.0)];
        let mut cycles = 0;
        COUNTING.with(|c| c.set(true));
        for i in 0..20_000u32 {
            let t = f64::from(i) * 1e-3;
            ctl.update(t, &p, &mut cmd);
            watched.clear();
            ctl.watch(&mut watched);
            let _ = ctl.next_deadline(t);
            cycles = ctl.status().cycles;
            plant_step(&lay, &cmd.valves, &mut p);
        }
        COUNTING.with(|c| c.set(false));
        assert_eq!(ALLOCS.load(Ordering::SeqCst), 0, "{m} allocated");
        assert!(cycles > 0, "{m} never cycled");
        assert!(ctl.status().stall.is_none(), "{m}: {:?}", ctl.status());
    }
}
