//! `airloop sweep SYSTEM`: a grid of working points, in parallel.

use std::io::IsTerminal;
use std::path::PathBuf;

use airloop_control::Mechanism;
use airloop_lab::{ResultRow, SweepGrid, sweep};
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};

use super::{
    Given, PlotFormat, Result, RunSettings, check_experiment, checked_mechanisms, experiment_of, label, parse_mechanism,
};
use crate::figures::sweep_figures;
use crate::plot::render;
use crate::systems;
use crate::units::{self, PressureSet, Pressures, kpa, table_num as num};
use airloop_config::Program;

const EXAMPLES: &str = "\
Examples:
  airloop sweep double_bellows --p-high 50kPa..100kPa:10kPa --dp 5kPa,10kPa,15kPa --mechanism dido,iear
  airloop sweep double_bellows --p-high 0.5bar..1bar:0.25bar --jobs 2 --out runs/sweep.csv --format png
  airloop --json sweep double_bellows --p-high 60kPa,80kPa --duration 30s

Ranges are LO..HI:STEP (HI included), lists are comma-separated; every value needs a unit.
Δp varies only for IEAR and IEAR+EEAR. Plots of f and e against p_high are written beside the
CSV as <stem>_frequency.<ext> and <stem>_energy.<ext>.";

#[derive(Args, Debug)]
#[command(after_help = EXAMPLES)]
pub struct SweepArgs {
    /// System: an embedded name (see `airloop systems`) or a system file
    pub system: String,
    /// p_high values, gauge (or `abs`, against the system's atmosphere): LO..HI:STEP or a comma list [default: the system's]
    #[arg(long, value_name = "SET", value_parser = units::sweep_pressure_set)]
    pub p_high: Option<Pressures>,
    /// Δp values (IEAR): LO..HI:STEP or a comma list [default: the system's]
    #[arg(long, value_name = "SET", value_parser = units::sweep_difference_set)]
    pub dp: Option<PressureSet>,
    /// Mechanisms, comma-separated [default: all the system supports]
    #[arg(long, value_delimiter = ',', value_parser = parse_mechanism)]
    pub mechanism: Vec<Mechanism>,
    #[command(flatten)]
    pub settings: RunSettings,
    /// Worker threads [default: the number of cores]
    #[arg(long, short = 'j', value_name = "N", value_parser = clap::value_parser!(u16).range(1..))]
    pub jobs: Option<u16>,
    /// CSV file of the result rows
    #[arg(long, value_name = "FILE.csv", default_value = "airloop-out/sweep.csv")]
    pub out: PathBuf,
    /// Plot format
    #[arg(long, value_enum, default_value_t)]
    pub format: PlotFormat,
    /// Write no plots
    #[arg(long)]
    pub no_plots: bool,
    /// Largest number of runs the grid may have (mechanisms × p_high × Δp), checked before any starts
    #[arg(long, value_name = "N", default_value_t = DEFAULT_MAX_RUNS, value_parser = clap::value_parser!(u64).range(1..))]
    pub max_runs: u64,
}

/// Default bound on the runs of one sweep: a typo in a step (`1Pa` for `1kPa`) should fail
/// loudly instead of queueing a day of runs (or allocating gigabytes for their list).
const DEFAULT_MAX_RUNS: u64 = 10_000;

pub fn run(args: &SweepArgs, json: bool) -> Result<()> {
    if args.out.extension().and_then(|e| e.to_str()) != Some("csv") {
        return Err(format!("--out '{}': the results file must end in .csv", args.out.display()).into());
    }
    let system = systems::load(&args.system)?;
    let mechanisms = checked_mechanisms(&system, &args.mechanism)?;
    // A sweep varies the templates' working point: a file's own phase list has none to vary.
    let first = mechanisms.first().copied().unwrap_or(Mechanism::Dido);
    let base = experiment_of(&system, Program::Template(first), None, None, &args.settings)?;
    let grid = SweepGrid {
        mechanisms,
        p_high_pa: args.p_high.as_ref().map_or_else(
            || vec![base.p_high_pa],
            |s| s.0.iter().map(|p| p.gauge_pa(base.p_atm_pa)).collect(),
        ),
        dp_pa: args.dp.clone().map(|s| s.0).unwrap_or_else(|| vec![base.dp_pa]),
    };
    let runs = grid.runs().filter(|&n| n as u64 <= args.max_runs).ok_or_else(|| {
        let n = grid.runs().map_or("more than 2^64".to_string(), |n| n.to_string());
        format!(
            "the sweep has {n} runs ({} mechanism(s) × {} p_high × {} Δp for the recirculating ones); at most {} are allowed: use fewer points or raise the limit with --max-runs N",
            grid.mechanisms.len(),
            grid.p_high_pa.len(),
            grid.dp_pa.len(),
            args.max_runs
        )
    })?;
    if runs == 0 {
        return Err("the sweep has no runs: give at least one p_high and one mechanism"
            .to_string()
            .into());
    }
    let experiments = grid.experiments(&base);
    // Every point checked for its own mechanism (control's one threshold rule, against the
    // system's atmosphere) before the first run starts.
    let given = Given {
        p_high: args.p_high.is_some(),
        p_low: args.settings.p_low.is_some(),
        dp: args.dp.is_some(),
    };
    for e in &experiments {
        check_experiment(&system, e, e.mechanism, given).map_err(|err| {
            format!(
                "{} at p_high = {} kPa, Δp = {} kPa: {err}",
                label(e.mechanism.as_str()),
                kpa(e.p_high_pa),
                kpa(e.dp_pa)
            )
        })?;
    }
    let jobs = args
        .jobs
        .map(usize::from)
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(jobs)
        .build()
        .map_err(|e| format!("cannot start {jobs} worker threads: {e}"))?;
    let bar = if std::io::stderr().is_terminal() {
        let b = ProgressBar::new(experiments.len() as u64);
        if let Ok(style) = ProgressStyle::with_template("{bar:40} {pos}/{len} runs, {elapsed} elapsed, ~{eta} left") {
            b.set_style(style);
        }
        b
    } else {
        ProgressBar::hidden()
    };
    let tick = || bar.inc(1);
    let results = pool.install(|| sweep(&system, &grid, &base, &tick));
    bar.finish_and_clear();
    let mut rows: Vec<ResultRow> = Vec::with_capacity(results.len());
    for (e, r) in experiments.iter().zip(results) {
        rows.push(r.map_err(|err| {
            format!(
                "{} at p_high = {} kPa, Δp = {} kPa: {}",
                label(e.mechanism.as_str()),
                kpa(e.p_high_pa),
                kpa(e.dp_pa),
                super::lab_message(&err)
            )
        })?);
    }
    write_csv(&args.out, &rows)?;
    let mut written = vec![args.out.clone()];
    if !args.no_plots {
        let stem = args
            .out
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
        for (what, fig) in sweep_figures(&system, &rows, base.p_low_pa / 1e3) {
            let path = args.out.with_file_name(format!("{stem}_{what}.{}", args.format.ext()));
            render(&path, &fig)?;
            written.push(path);
        }
    }
    if json {
        super::print_json(&args.system, &rows)?;
        for w in &written {
            eprintln!("wrote {}", w.display());
        }
        return Ok(());
    }
    let unsteady = rows.iter().filter(|r| !r.steady).count();
    println!(
        "{} runs on {} ({} threads), {} s each{}",
        rows.len(),
        system.name,
        jobs,
        units::eng(base.options.duration_s),
        if unsteady > 0 {
            format!("; {unsteady} not steady (left out of the plots, see the note column)")
        } else {
            String::new()
        }
    );
    println!(
        "{:<10} {:>9} {:>7} {:>8} {:>13} {:>7} {:>14}  steady",
        "mechanism", "p_high", "Δp", "f (Hz)", "p_tank (kPa)", "P (W)", "e (mWh/cycle)"
    );
    for r in &rows {
        println!(
            "{:<10} {:>9} {:>7} {:>8} {:>13} {:>7} {:>14}  {}",
            label(&r.mechanism),
            format!("{} kPa", r.p_high_kpa),
            r.dp_kpa.map(|d| format!("{d} kPa")).unwrap_or_else(|| "—".into()),
            num(r.frequency_hz, 3),
            num(r.tank_pressure_kpa, 1),
            num(r.power_w, 2),
            num(r.energy_mwh_per_cycle, 2),
            if r.steady { "yes" } else { "no" }
        );
    }
    for w in &written {
        println!("wrote {}", w.display());
    }
    Ok(())
}

fn write_csv(path: &std::path::Path, rows: &[ResultRow]) -> Result<()> {
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(|e| format!("cannot create folder '{}': {e}", dir.display()))?;
    }
    crate::atomic::write_atomic(path, |tmp| {
        let mut w = csv::Writer::from_path(tmp).map_err(|e| e.to_string())?;
        for r in rows {
            w.serialize(r).map_err(|e| e.to_string())?;
        }
        w.flush().map_err(|e| e.to_string())
    })
    .map_err(|e| format!("results file '{}': {e}", path.display()))?;
    Ok(())
}
