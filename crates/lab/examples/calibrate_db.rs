//! Calibration of the shipped Double Bellows (issue: DIDO at 75/10 kPa gives 0.49 Hz and
//! 8.08 mWh/cycle). Scans the pump's free flow, then sets the power numbers; prints the rows.
use airloop_control::Mechanism;
use airloop_lab::{Experiment, reference_system, run};
use airloop_model::Curve;

fn main() {
    // Arguments: free flow (L/min), valve power (W), pump power at zero rise (W) and its slope
    // (W per 100 kPa); defaults are the shipped calibration.
    let args: Vec<f64> = std::env::args().skip(1).filter_map(|a| a.parse().ok()).collect();
    let arg = |i: usize, default: f64| args.get(i).copied().unwrap_or(default);
    let (lpm, valve_w, p0, slope) = (arg(0, 2.75), arg(1, 2.5), arg(2, 8.2), arg(3, 4.0));
    let mut sys = reference_system();
    let rho = sys.network.air.rho_normal();
    sys.network.pumps[0].flow = Curve::Linear {
        at_zero: rho * lpm * 1e-3 / 60.0,
        zero_at_pa: 200e3,
    };
    sys.network.pumps[0].power = Curve::Polynomial {
        coefficients: vec![p0, slope / 1e5],
    };
    for v in &mut sys.network.valves {
        v.power_w = valve_w;
    }
    for m in [Mechanism::Dido, Mechanism::Iear] {
        let r = run(&sys, &Experiment::from_system(&sys, m)).expect("runs");
        println!("{}", serde_json::to_string(&r.row).expect("json"));
    }
}
