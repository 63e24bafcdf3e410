//! The EEAR comparison of Supplementary Note 9 on the shipped `double_bellows_eear`: all four
//! mechanisms over p_high = 50…100 kPa. Prints f and e per point.
use airloop_lab::{Experiment, SweepGrid, mechanisms_of, sweep};

fn main() {
    let sys = airloop_config::load("double_bellows_eear").expect("embedded");
    let grid = SweepGrid {
        mechanisms: mechanisms_of(&sys),
        p_high_pa: (5..=10).map(|k| k as f64 * 10e3).collect(),
        dp_pa: vec![10e3],
    };
    let rows = sweep(&sys, &grid, &Experiment::from_system(&sys, grid.mechanisms[0]), &|| {});
    println!("| mechanism | p_high kPa | f Hz | e mWh/cycle | p_tank kPa | steady |");
    println!("|---|---|---|---|---|---|");
    for r in rows {
        let r = r.expect("runs");
        println!(
            "| {} | {:.0} | {:.4} | {:.3} | {:.1} | {} |",
            r.mechanism, r.p_high_kpa, r.frequency_hz, r.energy_mwh_per_cycle, r.tank_pressure_kpa, r.steady
        );
    }
}
