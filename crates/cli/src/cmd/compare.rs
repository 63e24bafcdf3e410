//! `airloop compare [SYSTEM]` (and `airloop` with no arguments).

use std::path::PathBuf;

use airloop_control::Mechanism;
use airloop_lab::{RunResult, compare};
use clap::Args;

use super::{
    PlotFormat, Result, RunSettings, change_pct, checked_mechanisms, experiment, label, num, parse_mechanism,
    print_json,
};
use crate::figures::write_run_plots;
use crate::systems::{self, DEFAULT_SYSTEM};
use crate::units::{self, kpa};

const EXAMPLES: &str = "\
Examples:
  airloop compare                                  DIDO vs IEAR (vs EEAR) on the default system
  airloop compare double_bellows --p-high 100kPa --dp 5kPa
  airloop compare --mechanism dido,iear --format png --out figs
  airloop --json compare";

/// Default folder for the plots of compare.
pub const DEFAULT_OUT: &str = "airloop-out";

#[derive(Args, Debug, Default)]
#[command(after_help = EXAMPLES)]
pub struct CompareArgs {
    /// System: an embedded name (see `airloop systems`) or a system file [default: double_bellows]
    pub system: Option<String>,
    /// Mechanisms, comma-separated: dido, iear, eear, iear+eear [default: all the system supports]
    #[arg(long, value_delimiter = ',', value_parser = parse_mechanism)]
    pub mechanism: Vec<Mechanism>,
    /// Inflation threshold p_high, gauge (Pa, kPa, bar) [default: the system's]
    #[arg(long, value_name = "P", value_parser = units::pressure_pa)]
    pub p_high: Option<f64>,
    /// IEAR recirculation stops when the chambers differ by Δp (Pa, kPa, bar) [default: the system's]
    #[arg(long, value_name = "P", value_parser = units::pressure_difference_pa)]
    pub dp: Option<f64>,
    #[command(flatten)]
    pub settings: RunSettings,
    /// Folder the plots are written to [default: airloop-out]
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Plot format
    #[arg(long, value_enum, default_value_t)]
    pub format: PlotFormat,
    /// Write no plots
    #[arg(long)]
    pub no_plots: bool,
}

pub fn run(args: &CompareArgs, json: bool) -> Result<()> {
    let name = args.system.as_deref().unwrap_or(DEFAULT_SYSTEM);
    let system = systems::load(name)?;
    let mechanisms = checked_mechanisms(&system, &args.mechanism)?;
    let mut base = experiment(&system, Mechanism::Dido, args.p_high, args.dp, &args.settings)?;
    base.full_trace = !args.no_plots;
    if !json {
        eprintln!(
            "running {} on {name} for {} s each…",
            mechanisms
                .iter()
                .map(|m| label(m.as_str()))
                .collect::<Vec<_>>()
                .join(", "),
            base.options.duration_s
        );
    }
    let mut runs: Vec<RunResult> = Vec::new();
    for (m, r) in mechanisms.iter().zip(compare(&system, &mechanisms, &base)) {
        runs.push(r.map_err(|e| format!("{}: {e}", label(m.as_str())))?);
    }
    let written = if args.no_plots {
        Vec::new()
    } else {
        let dir = args.out.clone().unwrap_or_else(|| PathBuf::from(DEFAULT_OUT));
        let ext = args.format.ext();
        let refs: Vec<&RunResult> = runs.iter().collect();
        write_run_plots(&system, &refs, &dir.join(format!("pressures.{ext}")), |m| {
            dir.join(format!("valves_{m}.{ext}"))
        })?
    };
    let rows: Vec<_> = runs.iter().map(|r| r.row.clone()).collect();
    if json {
        print_json(name, &rows)?;
        for w in &written {
            eprintln!("wrote {}", w.display());
        }
        return Ok(());
    }
    println!("{name}: {}", system.description);
    println!(
        "p_high = {} kPa, p_low = {} kPa, Δp = {} kPa (IEAR); {} s per run, indicators over the last {} s",
        kpa(base.p_high_pa),
        kpa(base.p_low_pa),
        kpa(base.dp_pa),
        base.options.duration_s,
        base.window_s
    );
    println!();
    let dido = rows.iter().find(|r| r.mechanism == Mechanism::Dido.as_str());
    println!(
        "{:<10} {:>8} {:>9} {:>13} {:>7} {:>9} {:>14} {:>9}  steady",
        "mechanism", "f (Hz)", "Δf", "p_tank (kPa)", "P (W)", "ΔP", "e (mWh/cycle)", "Δe"
    );
    for r in &rows {
        let (df, dp, de) = match dido {
            Some(d) if d.mechanism != r.mechanism => (
                change_pct(r.frequency_hz, d.frequency_hz),
                change_pct(r.power_w, d.power_w),
                change_pct(r.energy_mwh_per_cycle, d.energy_mwh_per_cycle),
            ),
            _ => ("".into(), "".into(), "".into()),
        };
        println!(
            "{:<10} {:>8} {:>9} {:>13} {:>7} {:>9} {:>14} {:>9}  {}",
            label(&r.mechanism),
            num(r.frequency_hz, 3),
            df,
            num(r.tank_pressure_kpa, 1),
            num(r.power_w, 2),
            dp,
            num(r.energy_mwh_per_cycle, 2),
            de,
            if r.steady { "yes" } else { "no" }
        );
    }
    if dido.is_some() && rows.len() > 1 {
        println!("(Δ: change against DIDO)");
    }
    for r in &rows {
        if let Some(n) = &r.note {
            println!("note, {}: {n}", label(&r.mechanism));
        }
    }
    if !written.is_empty() {
        let dir = written[0].parent().map(|p| p.display().to_string()).unwrap_or_default();
        let files: Vec<String> = written
            .iter()
            .filter_map(|w| w.file_name().map(|f| f.to_string_lossy().into_owned()))
            .collect();
        println!();
        println!("plots written to {dir}/: {}", files.join(", "));
    }
    Ok(())
}
