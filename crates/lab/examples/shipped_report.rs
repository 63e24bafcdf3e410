//! Runs every embedded system under each mechanism it supports at its working point and
//! prints the indicator rows (the numbers quoted in the shipped systems' notes).
use airloop_lab::{Experiment, compare, mechanisms_of};

fn main() {
    for (name, _) in airloop_config::embedded() {
        let sys = airloop_config::load(name).expect("embedded system loads");
        let mechs = mechanisms_of(&sys);
        let base = Experiment::from_system(&sys, mechs[0]);
        for r in compare(&sys, &mechs, &base) {
            match r {
                Ok(r) => println!("{name}: {}", serde_json::to_string(&r.row).expect("json")),
                Err(e) => println!("{name}: error {e}"),
            }
        }
    }
}
