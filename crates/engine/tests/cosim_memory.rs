//! `Cosim::step_to` does not allocate: after a warm-up, thousands of 1 ms steps (with command
//! changes from outside, or with the controller inside switching valves) make no heap
//! allocation at all.
mod counting;

use airloop_control::Mechanism;
use airloop_engine::reference::{controller, double_bellows_s14};
use airloop_engine::{Cosim, Options};

#[global_allocator]
static GLOBAL: counting::Counting = counting::Counting;

fn opts() -> Options {
    Options {
        duration_s: 10.0,
        keep_cycle_times: false,
        ..Options::default()
    }
}

#[test]
fn stepping_with_the_controller_inside_does_not_allocate() {
    let net = double_bellows_s14();
    let opts = opts();
    let mut ctl = controller(Mechanism::Iear);
    let mut cs = Cosim::with_controller(&net, &mut ctl, &opts).unwrap();
    cs.step_to(0.1).unwrap();
    let before = counting::allocations();
    for i in 101..=6000 {
        cs.step_to(i as f64 * 1e-3).unwrap();
    }
    let after = counting::allocations();
    assert!(cs.cycles() > 3 && cs.switches() > 20, "the controller must have acted");
    assert_eq!(after - before, 0, "allocations in 5900 steps");
}

#[test]
fn stepping_with_commands_from_outside_does_not_allocate() {
    let net = double_bellows_s14();
    let opts = opts();
    let mut cs = Cosim::plant_only(&net, &opts).unwrap();
    cs.set_pump(true).unwrap();
    cs.step_to(0.1).unwrap();
    let before = counting::allocations();
    for i in 101..=6000 {
        // Inflate and deflate chamber 1 every 0.3 s.
        let inflate = (i / 300) % 2 == 0;
        cs.set_valve(0, inflate).unwrap();
        cs.set_valve(2, !inflate).unwrap();
        cs.step_to(i as f64 * 1e-3).unwrap();
        let _ = (cs.pressures()[1], cs.energy().valve_energy_j, cs.bending_angles()[0]);
    }
    let after = counting::allocations();
    assert!(cs.switches() > 15, "{}", cs.switches());
    assert_eq!(after - before, 0, "allocations in 5900 steps");
}

#[test]
fn stepping_after_a_working_point_change_does_not_allocate() {
    // The change builds its phase list (that allocates); the samples that apply it, the
    // same-shape rebase and the other-mechanism restart, do not.
    let net = double_bellows_s14();
    let opts = opts();
    let layout = airloop_engine::reference::double_bellows_layout();
    let mut ctl = controller(Mechanism::Dido);
    let mut cs = Cosim::with_controller(&net, &mut ctl, &opts).unwrap();
    cs.step_to(0.1).unwrap();
    let th = airloop_control::Thresholds::from_gauge_kpa(60.0, 10.0, 10.0);
    let mut steps_allocs = 0;
    for (i, m) in [Mechanism::Dido, Mechanism::Iear, Mechanism::Dido]
        .into_iter()
        .enumerate()
    {
        cs.set_working_point(m, &layout, &th).unwrap();
        let before = counting::allocations();
        let from = 101 + i as u64 * 2000;
        for k in from..from + 2000 {
            cs.step_to(k as f64 * 1e-3).unwrap();
        }
        steps_allocs += counting::allocations() - before;
    }
    assert!(cs.cycles() > 3, "the controller must have acted");
    assert_eq!(steps_allocs, 0, "allocations while stepping after the changes");
}
