//! How much the recirculation stop difference Δp matters, with the shipped slow valves
//! (S40/S41, τ = 0.2 s) and with ideal valves. Prints f and e of IEAR at 75 kPa.
use airloop_control::Mechanism;
use airloop_lab::{Experiment, run};
use airloop_model::ValveTiming;

fn main() {
    let slow = airloop_config::load("double_bellows").expect("embedded");
    let mut ideal = slow.clone();
    for v in &mut ideal.network.valves {
        v.timing = ValveTiming::Ideal;
    }
    println!("| valves | Δp kPa | f Hz | e mWh/cycle |");
    println!("|---|---|---|---|");
    for (label, sys) in [("S40/S41, τ = 0.2 s", &slow), ("ideal", &ideal)] {
        for dp in [5.0, 10.0, 15.0, 25.0] {
            let exp = Experiment {
                dp_pa: dp * 1e3,
                ..Experiment::from_system(sys, Mechanism::Iear)
            };
            let r = run(sys, &exp).expect("runs").row;
            println!(
                "| {label} | {dp} | {:.4} | {:.3} |",
                r.frequency_hz, r.energy_mwh_per_cycle
            );
        }
    }
}
