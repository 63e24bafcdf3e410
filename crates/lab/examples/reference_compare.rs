//! Prints the indicators of DIDO and IEAR on the docs/model.md §14 reference system.
use airloop_control::Mechanism;
use airloop_lab::{Experiment, compare, reference_system};

fn main() {
    let sys = reference_system();
    let base = Experiment::from_system(&sys, Mechanism::Dido);
    for r in compare(&sys, &[Mechanism::Dido, Mechanism::Iear], &base) {
        let r = r.expect("reference runs");
        println!("{}", serde_json::to_string(&r.row).expect("serializable"));
    }
}
