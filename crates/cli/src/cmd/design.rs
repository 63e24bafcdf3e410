//! `airloop design --channels N`: Table S2 of Supplementary Note 15 (docs/model.md §12).

use airloop_lab::design::{components, guidance};
use clap::Args;

use super::{Result, print_pretty};

const EXAMPLES: &str = "\
Examples:
  airloop design --channels 2
  airloop design --channels 6 --directivity --json
  airloop design --channels 4 --simulate

Counts are Table S2 of the Supporting Information: valves are 2/2 valves; DIDO needs an inlet
and an outlet per channel, EEAR the same plus one exhaust buffer per channel, IEAR also one
valve per pair of channels, C(n,2). With --directivity every valve is counted twice (the
seed's footnote 1: a valve per flow direction). One buffer is taken as two valves in size.

--simulate answers the question by simulation as well (an EXTENSION of the paper): an
n-channel bellows (a Double Bellows for n = 2, an n-tube bundle of the same tubes otherwise)
on the supply of SYSTEM (default: the calibrated double_bellows), run under DIDO and IEAR at
the system's working point, with one link valve from each chamber to the next.";

#[derive(Args, Debug)]
#[command(after_help = EXAMPLES)]
pub struct DesignArgs {
    /// Number of channels (chambers or chamber groups driven separately)
    #[arg(long, short = 'n', value_name = "N", value_parser = clap::value_parser!(u32).range(1..=1000))]
    pub channels: u32,
    /// Count a valve per flow direction (doubles every valve count)
    #[arg(long)]
    pub directivity: bool,
    /// Also simulate DIDO and IEAR on an n-channel bellows with this supply (2 to 16 channels)
    #[arg(long)]
    pub simulate: bool,
    /// The system whose supply (tank, pump, valves) the simulated design uses
    #[arg(long, value_name = "SYSTEM", default_value = "double_bellows")]
    pub supply: String,
}

/// DIDO and IEAR on the n-channel bellows of `supply`.
fn simulate(n: u64, supply: &str) -> Result<Vec<airloop_lab::ResultRow>> {
    use airloop_control::Mechanism;
    let template = airloop_config::load(supply).map_err(|e| e.to_string())?;
    let sys = airloop_lab::design::bellows_ring(n as usize, &template)?;
    let base = airloop_lab::Experiment::from_system(&sys, Mechanism::Dido);
    let rows: std::result::Result<Vec<_>, String> =
        airloop_lab::compare(&sys, &[Mechanism::Dido, Mechanism::Iear], &base)
            .into_iter()
            .map(|r| r.map(|r| r.row).map_err(|e| e.to_string()))
            .collect();
    Ok(rows?)
}

pub fn run(args: &DesignArgs, json: bool) -> Result<()> {
    let n = u16::try_from(args.channels).map_err(|_| format!("--channels {}: at most 1000", args.channels))?;
    let table = components(n, args.directivity);
    let text = guidance(n);
    let simulated = if args.simulate {
        Some(simulate(n.into(), &args.supply)?)
    } else {
        None
    };
    if json {
        print_pretty(&serde_json::json!({
            "channels": n,
            "directivity": args.directivity,
            "strategies": table,
            "guidance": text,
            "simulated": simulated,
        }))?;
        return Ok(());
    }
    println!(
        "Air supply for n = {n} channels (Table S2{}):",
        if args.directivity {
            ", a valve per flow direction"
        } else {
            ""
        }
    );
    println!();
    println!(
        "{:<9} {:>7} {:>8} {:>6} {:>7} {:>8} {:>12}  {:<15} air tanks",
        "strategy", "inlets", "outlets", "links", "valves", "buffers", "valve equiv.", "pumps"
    );
    for c in &table {
        println!(
            "{:<9} {:>7} {:>8} {:>6} {:>7} {:>8} {:>12}  {:<15} {}",
            c.strategy,
            c.inlet_valves,
            c.outlet_valves,
            c.link_valves,
            c.valves,
            c.buffers,
            c.valve_equivalents,
            c.pump,
            c.tank
        );
    }
    println!();
    println!(
        "valves: DIDO 2n, EEAR 2n + n buffers, IEAR C(n,2) + 2n{}",
        if args.directivity { ", each ×2" } else { "" }
    );
    println!("pumps and tanks: what equal performance needs (most … least).");
    println!();
    println!("Guidance (Supplementary Note 15): {text}");
    if let Some(rows) = simulated {
        println!();
        println!(
            "Simulated: a {n}-channel bellows on the supply of {} (60 s per run):",
            args.supply
        );
        let dido = &rows[0];
        for r in &rows {
            let change = |x: f64, base: f64| {
                if std::ptr::eq(r, dido) {
                    String::new()
                } else {
                    format!("{:+.1} %", 100.0 * (x / base - 1.0))
                }
            };
            println!(
                "  {:<5} f = {:.3} Hz {:>9}   e = {:.2} mWh/cycle {:>9}{}",
                r.mechanism.to_uppercase(),
                r.frequency_hz,
                change(r.frequency_hz, dido.frequency_hz),
                r.energy_mwh_per_cycle,
                change(r.energy_mwh_per_cycle, dido.energy_mwh_per_cycle),
                if r.steady { "" } else { "  (not steady)" }
            );
        }
    }
    Ok(())
}
