//! `airloop optimize SYSTEM`: which design to build, by simulation (`airloop_lab::study::optimize`).

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

use airloop_config::edit::{self, Value};
use airloop_config::units as config_units;
use airloop_control::Mechanism;
use airloop_lab::study::optimize::{self, Constraint, Design, ENERGY, FREQUENCY, Objective, Outcome, Settings, Status};
use airloop_lab::study::{Prior, Space};
use clap::Args;
use plotters::style::RGBColor;
use serde::Serialize;

use super::{PlotFormat, Result, label, num, parse_mechanism, print_pretty};
use crate::plot::{Panel, Series, SeriesFigure, Style, render};
use crate::systems;

const EXAMPLES: &str = "\
Examples:
  airloop optimize double_bellows --vary p_high=50kPa..100kPa --vary dp=2kPa..20kPa --vary tank.volume=0.1L..5L --objective max-frequency
  airloop optimize double_bellows --vary dp=2kPa..20kPa:0.5kPa --vary 'mechanism=dido|iear' --objective min-energy --constraint 'frequency_hz>=0.6'
  airloop optimize double_bellows --vary p_high=50kPa..100kPa --vary dp=2kPa..20kPa --objective pareto --budget 400 --out front
  airloop run airloop-out/optimize/best.toml        reproduces the best design's f and e

--vary takes PATH=LO..HI (searched on 201 levels), PATH=LO..HI:STEP (on that step) or
PATH=a|b|c (choices). Paths are those of the system file, with short forms: p_high, dp,
tank.volume, solenoid.tau_on, mechanism. A design is one run at the system's own duration
(or --duration); it counts as feasible when it reaches a steady state and meets every
--constraint FIELD>=V / FIELD<=V (V in the unit of the field's name: frequency_hz,
tank_pressure_kpa, energy_mwh_per_cycle, ...). Infeasible and failed designs are listed with
their reason in designs.csv. Ctrl-C stops after the runs under way and reports what was found.";

#[derive(Args, Debug)]
#[command(after_help = EXAMPLES)]
pub struct OptimizeArgs {
    /// System: an embedded name (see `airloop systems`) or a system file
    pub system: String,
    /// A varied parameter: PATH=LO..HI, PATH=LO..HI:STEP or PATH=a|b|c (repeatable)
    #[arg(long, value_name = "PATH=RANGE", required = true)]
    pub vary: Vec<String>,
    /// What to find: max-frequency, min-energy, pareto (f against e), or max:FIELD / min:FIELD of a result row
    #[arg(long, value_name = "OBJECTIVE", default_value = "max-frequency", value_parser = Objective::parse)]
    pub objective: Objective,
    /// A bound on a result field, FIELD>=V or FIELD<=V (repeatable), e.g. 'tank_pressure_kpa<=150'
    #[arg(long, value_name = "BOUND", value_parser = Constraint::parse)]
    pub constraint: Vec<Constraint>,
    /// Run every design under this mechanism (sets controller.mechanism; or vary it with --vary mechanism=dido|iear)
    #[arg(long, value_parser = parse_mechanism)]
    pub mechanism: Option<Mechanism>,
    /// Simulated time per design (sets simulation.duration; at least the 20 s indicator window) [default: the system's]
    #[arg(long, value_name = "T", value_parser = crate::units::duration_s)]
    pub duration: Option<f64>,
    /// Most runs, fixed before the search starts
    #[arg(long, value_name = "N", default_value_t = 200, value_parser = budget)]
    pub budget: usize,
    /// Seed of the search: the same seed gives the same designs on any number of threads
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Worker threads [default: the number of cores]
    #[arg(long, short = 'j', value_name = "N", value_parser = clap::value_parser!(u16).range(1..))]
    pub jobs: Option<u16>,
    /// Output folder: best.toml (or pareto-01.toml, ...), designs.csv and the plot
    #[arg(long, value_name = "DIR", default_value = "airloop-out/optimize")]
    pub out: PathBuf,
    /// Designs listed in the table of a single-objective search
    #[arg(long, value_name = "N", default_value_t = 10)]
    pub top: usize,
    /// Plot format
    #[arg(long, value_enum, default_value_t)]
    pub format: PlotFormat,
    /// Write no plot
    #[arg(long)]
    pub no_plots: bool,
}

fn budget(text: &str) -> std::result::Result<usize, String> {
    let n = super::count(text)?;
    if n > optimize::MAX_BUDGET as u64 {
        return Err(format!("{n} runs: at most {} are allowed", optimize::MAX_BUDGET));
    }
    Ok(n as usize)
}

/// `PATH=LO..HI:STEP` → (`PATH=LO..HI`, `Some(STEP)`); other specs unchanged.
fn split_step(spec: &str) -> (String, Option<String>) {
    if let Some((name, prior)) = spec.split_once('=')
        && let Some((lo, rest)) = prior.split_once("..")
        && let Some((hi, step)) = rest.rsplit_once(':')
    {
        return (format!("{name}={lo}..{hi}"), Some(step.trim().to_string()));
    }
    (spec.to_string(), None)
}

/// The space of the search: the system file with --mechanism and --duration written into
/// it (so a design's file is what ran), the varied parameters and their grid steps.
fn space_of(args: &OptimizeArgs) -> Result<(Space, Vec<Option<f64>>, String)> {
    let system = systems::load(&args.system)?;
    if system.controller.phases.is_some() && args.mechanism.is_none() {
        return Err(format!(
            "system '{}' runs its own phase list ([[controller.phase]]), whose thresholds are in the file; \
             optimize varies the templates: add --mechanism or --vary mechanism=a|b to run one",
            system.name
        )
        .into());
    }
    let mut doc: toml::Table = airloop_config::load_text(&args.system)
        .map_err(|e| e.to_string())?
        .0
        .parse()
        .map_err(|e| format!("{}: {e}", args.system))?;
    if let Some(m) = args.mechanism {
        edit::set(&mut doc, "controller.mechanism", Value::Text(m.as_str().into()))
            .map_err(|e| format!("--mechanism: {e}"))?;
    }
    super::study_duration(&system, args.duration)?;
    if let Some(d) = args.duration {
        edit::set(&mut doc, "simulation.duration", Value::Text(format!("{d:?} s")))
            .map_err(|e| format!("--duration: {e}"))?;
    }
    let text = toml::to_string(&doc).map_err(|e| e.to_string())?;
    let mut space = Space::new(&text, &args.system).map_err(|e| e.to_string())?;
    let rho_n = system.network.air.rho_normal();
    let mut steps = Vec::new();
    for spec in &args.vary {
        let (range, step) = split_step(spec);
        let p = space.add(&range).map_err(|e| e.to_string())?.clone();
        if args.mechanism.is_some() && p.path == "controller.mechanism" {
            return Err(format!("--vary {spec}: the mechanism is fixed by --mechanism; give one of the two").into());
        }
        let step = match (step, p.dimension) {
            (None, _) => None,
            (Some(s), Some(d)) if matches!(p.prior, Prior::Uniform { .. }) => {
                let r = config_units::read(&s, d, rho_n).map_err(|e| format!("--vary {spec}: step {e}"))?;
                if r.absolute {
                    return Err(format!("--vary {spec}: a step is a difference, not an absolute pressure").into());
                }
                Some(r.si)
            }
            (Some(s), _) => return Err(format!("--vary {spec}: a step ':{s}' applies to a range LO..HI only").into()),
        };
        steps.push(step);
    }
    Ok((space, steps, system.name.clone()))
}

/// What `--json` prints.
#[derive(Serialize)]
struct JsonOut<'a> {
    system: &'a str,
    objective: String,
    runs: usize,
    budget: usize,
    cancelled: bool,
    /// The best designs (one objective: best first; pareto: the front by falling f).
    results: Vec<&'a Design>,
    /// Every design that ran, feasible or not.
    designs: &'a [Design],
    files: Vec<String>,
}

pub fn run(args: &OptimizeArgs, json: bool) -> Result<()> {
    let (space, steps, system_name) = space_of(args)?;
    let settings = Settings {
        objective: args.objective.clone(),
        constraints: args.constraint.clone(),
        budget: args.budget,
        seed: args.seed,
        steps,
    };
    let pool = super::worker_pool(args.jobs)?;
    let cancel = Arc::new(AtomicBool::new(false));
    install_ctrl_c(cancel.clone());
    let bar = super::progress_bar(args.budget as u64, "runs, {elapsed} elapsed (Ctrl-C: stop and report)");
    let done = AtomicUsize::new(0);
    let tick = || {
        done.fetch_add(1, Ordering::Relaxed);
        bar.inc(1);
    };
    let started = std::time::Instant::now();
    let outcome = pool.install(|| optimize::optimize(&space, &settings, &cancel, &tick));
    bar.finish_and_clear();
    let outcome = outcome.map_err(|e| e.to_string())?;
    let elapsed = started.elapsed().as_secs_f64();

    std::fs::create_dir_all(&args.out).map_err(|e| format!("cannot create folder '{}': {e}", args.out.display()))?;
    let mut written = Vec::new();
    let best = best_designs(&outcome, &settings.objective);
    for (name, d) in &best {
        let path = args.out.join(name);
        let text = design_file(&space, d, &system_name, &settings)?;
        crate::atomic::write_atomic(&path, |tmp| std::fs::write(tmp, &text).map_err(|e| e.to_string()))
            .map_err(|e| format!("'{}': {e}", path.display()))?;
        written.push(path);
    }
    let csv_path = args.out.join("designs.csv");
    write_designs(&csv_path, &space, &outcome)?;
    written.push(csv_path);
    if !args.no_plots && outcome.designs.iter().any(|d| d.row.is_some()) {
        let stem = if settings.objective == Objective::Pareto {
            "pareto"
        } else {
            "designs"
        };
        let path = args.out.join(format!("{stem}.{}", args.format.ext()));
        render(&path, &figure(&system_name, &outcome, &settings.objective))?;
        written.push(path);
    }
    let feasible = outcome.designs.iter().filter(|d| d.feasible()).count();
    let failed = outcome
        .designs
        .iter()
        .filter(|d| matches!(d.status, Status::Failed(_)))
        .count();
    if json {
        let out = JsonOut {
            system: &args.system,
            objective: settings.objective.label(),
            runs: outcome.runs,
            budget: outcome.budget,
            cancelled: outcome.cancelled,
            results: best.iter().map(|(_, d)| *d).collect(),
            designs: &outcome.designs,
            files: written.iter().map(|p| p.display().to_string()).collect(),
        };
        print_pretty(&out)?;
    } else {
        println!(
            "{} runs of {} on {} ({} threads, {:.1} s), {}: {feasible} feasible, {} infeasible, {failed} failed{}",
            outcome.runs,
            outcome.budget,
            system_name,
            pool.current_num_threads(),
            elapsed,
            settings.objective.label(),
            outcome.designs.len() - feasible - failed,
            if outcome.cancelled { "; stopped by Ctrl-C" } else { "" }
        );
        print_table(&space, &outcome, &settings.objective, args.top);
        for w in &written {
            println!("wrote {}", w.display());
        }
    }
    if best.is_empty() {
        // The least violation, first found among equals (a failed run's is infinite).
        let closest = outcome
            .designs
            .iter()
            .reduce(|a, b| if b.violation < a.violation { b } else { a });
        let why = closest
            .map(|d| match &d.status {
                Status::Infeasible(r) => format!("; the closest misses {}", r.join("; ")),
                Status::Failed(e) => format!("; the first failed: {e}"),
                Status::Feasible => String::new(),
            })
            .unwrap_or_default();
        return Err(format!(
            "no feasible design in {} runs{why} (every design is in {})",
            outcome.runs,
            args.out.join("designs.csv").display()
        )
        .into());
    }
    Ok(())
}

/// The first Ctrl-C asks the search to stop after the runs under way; a second one quits.
fn install_ctrl_c(cancel: Arc<AtomicBool>) {
    // A second handler cannot be installed in one process; the search then runs to its budget.
    let _ = ctrlc::set_handler(move || {
        if cancel.swap(true, Ordering::Relaxed) {
            std::process::exit(130);
        }
        eprintln!("\nstopping after the runs under way (Ctrl-C again to quit at once)");
    });
}

/// The files of the best designs: `best.toml`, or `pareto-01.toml`... along the front.
fn best_designs<'a>(outcome: &'a Outcome, objective: &Objective) -> Vec<(String, &'a Design)> {
    match objective {
        Objective::Pareto => outcome
            .best
            .iter()
            .enumerate()
            .map(|(k, &i)| (format!("pareto-{:02}.toml", k + 1), &outcome.designs[i]))
            .collect(),
        Objective::Single { .. } => outcome
            .best
            .first()
            .map(|&i| &outcome.designs[i])
            .filter(|d| d.feasible())
            .map(|d| vec![("best.toml".to_string(), d)])
            .unwrap_or_default(),
    }
}

/// A design as a system file `airloop run` reproduces, with what it gave as comments.
fn design_file(space: &Space, d: &Design, system: &str, s: &Settings) -> Result<String> {
    let body = space.toml_at(&d.x).map_err(|e| e.to_string())?;
    let mut head = format!("# airloop optimize {system}: {}\n", s.objective.label());
    for (p, (&x, v)) in space.params.iter().zip(d.x.iter().zip(&d.values)) {
        head.push_str(&format!("#   {} = {}\n", p.name, shown_value(p, x, v)));
    }
    if let Some(r) = &d.row {
        head.push_str(&format!(
            "# gave f = {:?} Hz, e = {:?} mWh/cycle, p_tank = {:?} kPa ({} mechanism)\n",
            r.frequency_hz,
            r.energy_mwh_per_cycle,
            r.tank_pressure_kpa,
            label(&r.mechanism)
        ));
    }
    Ok(format!("{head}\n{body}"))
}

/// A parameter's value for a person: pressures in kPa, volumes in L, the rest as the file
/// holds it.
fn shown_value(p: &airloop_lab::study::Param, x: f64, text: &str) -> String {
    let round = |v: f64| (v * 1e6).round() / 1e6;
    match p.dimension {
        Some(config_units::Dimension::Pressure | config_units::Dimension::PressureDifference) => {
            format!("{} kPa{}", round(x / 1e3), if p.absolute { " abs" } else { "" })
        }
        Some(config_units::Dimension::Volume) => format!("{} L", round(x * 1e3)),
        // The file's text is `{:?}` of an f64 in SI (0.10750000000000001 s): six significant
        // digits are what a person compares.
        Some(d) => format!(
            "{} {}",
            airloop_analysis::Num(x),
            config_units::write_si(1.0, d).trim_start_matches("1.0 ")
        ),
        None => text.to_string(),
    }
}

fn status_text(d: &Design) -> String {
    match &d.status {
        Status::Feasible => "feasible".into(),
        Status::Infeasible(r) => format!("infeasible: {}", r.join("; ")),
        Status::Failed(e) => format!("failed: {e}"),
    }
}

fn print_table(space: &Space, outcome: &Outcome, objective: &Objective, top: usize) {
    let shown: Vec<usize> = match objective {
        Objective::Pareto => outcome.best.clone(),
        Objective::Single { .. } => outcome.best.iter().copied().take(top).collect(),
    };
    if shown.is_empty() {
        println!("no design on the front: none is feasible");
        return;
    }
    let cells: Vec<Vec<String>> = shown
        .iter()
        .map(|&i| {
            let d = &outcome.designs[i];
            space
                .params
                .iter()
                .zip(d.x.iter().zip(&d.values))
                .map(|(p, (&x, t))| shown_value(p, x, t))
                .collect()
        })
        .collect();
    let widths: Vec<usize> = space
        .params
        .iter()
        .enumerate()
        .map(|(j, p)| {
            cells
                .iter()
                .map(|c| c[j].chars().count())
                .fold(p.name.len(), usize::max)
        })
        .collect();
    let mut head = format!("{:>4}", "#");
    for (p, w) in space.params.iter().zip(&widths) {
        head.push_str(&format!("  {:>w$}", p.name));
    }
    println!(
        "{head}  {:>8}  {:>13}  {:>12}  status",
        "f (Hz)", "e (mWh/cycle)", "p_tank (kPa)"
    );
    for (k, &i) in shown.iter().enumerate() {
        let d = &outcome.designs[i];
        let mut line = format!("{:>4}", k + 1);
        for (v, w) in cells[k].iter().zip(&widths) {
            line.push_str(&format!("  {v:>w$}"));
        }
        let (f, e, p) = d.row.as_ref().map_or((f64::NAN, f64::NAN, f64::NAN), |r| {
            (r.frequency_hz, r.energy_mwh_per_cycle, r.tank_pressure_kpa)
        });
        println!(
            "{line}  {:>8}  {:>13}  {:>12}  {}",
            num(f, 4),
            num(e, 4),
            num(p, 1),
            status_text(d)
        );
    }
}

/// The cells of one result row as `airloop sweep`'s CSV writes them (its header and order).
fn row_cells(row: &airloop_lab::ResultRow, headers: bool) -> std::result::Result<Vec<Vec<String>>, String> {
    let mut w = csv::WriterBuilder::new().has_headers(headers).from_writer(vec![]);
    w.serialize(row).map_err(|e| e.to_string())?;
    let bytes = w.into_inner().map_err(|e| e.to_string())?;
    csv::ReaderBuilder::new()
        .has_headers(false)
        .from_reader(&bytes[..])
        .records()
        .map(|r| {
            r.map(|r| r.iter().map(String::from).collect())
                .map_err(|e| e.to_string())
        })
        .collect()
}

/// Every design as one CSV row: its parameter values (as the file holds them), its status
/// and the reasons, the stage that asked for it, then the run's result row in the columns of
/// `airloop sweep` (empty for a run without one).
fn write_designs(path: &Path, space: &Space, outcome: &Outcome) -> Result<()> {
    crate::atomic::write_atomic(path, |tmp| {
        let row_header = row_cells(&airloop_lab::ResultRow::default(), true)?.remove(0);
        let mut w = csv::Writer::from_path(tmp).map_err(|e| e.to_string())?;
        let mut header: Vec<String> = space.params.iter().map(|p| p.name.clone()).collect();
        header.extend(["status", "reasons", "stage"].map(String::from));
        header.extend(row_header.iter().cloned());
        w.write_record(&header).map_err(|e| e.to_string())?;
        for d in &outcome.designs {
            let (status, reasons) = match &d.status {
                Status::Feasible => ("feasible", String::new()),
                Status::Infeasible(r) => ("infeasible", r.join("; ")),
                Status::Failed(e) => ("failed", e.clone()),
            };
            let mut rec: Vec<String> = d.values.clone();
            rec.extend([status.to_string(), reasons, d.stage.clone()]);
            match &d.row {
                Some(r) => rec.extend(row_cells(r, false)?.remove(0)),
                None => rec.extend(std::iter::repeat_n(String::new(), row_header.len())),
            }
            w.write_record(&rec).map_err(|e| e.to_string())?;
        }
        w.flush().map_err(|e| e.to_string())
    })
    .map_err(|e| format!("'{}': {e}", path.display()))?;
    Ok(())
}

/// f against e of every design that ran: feasible ones, infeasible ones, and the best
/// (the front, or the single best design).
fn figure(system: &str, outcome: &Outcome, objective: &Objective) -> SeriesFigure {
    let point = |d: &Design| d.row.as_ref().map(|r| (r.energy_mwh_per_cycle, r.frequency_hz));
    let of = |keep: &dyn Fn(&Design) -> bool| -> Vec<(f64, f64)> {
        outcome.designs.iter().filter(|d| keep(d)).filter_map(point).collect()
    };
    let best: Vec<(f64, f64)> = outcome
        .best
        .iter()
        .map(|&i| &outcome.designs[i])
        .filter(|d| d.feasible())
        .take(if *objective == Objective::Pareto { usize::MAX } else { 1 })
        .filter_map(point)
        .collect();
    let (best_label, best_style) = match objective {
        Objective::Pareto => ("Pareto front", Style::LineMarkers),
        Objective::Single { .. } => ("best design", Style::LineMarkers),
    };
    SeriesFigure {
        title: format!(
            "airloop optimize {system}: {} designs in {} runs",
            outcome.designs.len(),
            outcome.runs
        ),
        panels: vec![Panel {
            title: objective.label(),
            x_desc: format!("e ({ENERGY}, mWh/cycle)"),
            y_desc: format!("f ({FREQUENCY}, Hz)"),
            series: vec![
                Series::dots("feasible", RGBColor(31, 119, 180), of(&|d| d.feasible())),
                Series::dots("infeasible", RGBColor(188, 189, 34), of(&|d| !d.feasible())),
                Series::new(best_label, RGBColor(214, 39, 40), best_style, best),
            ],
            keys: Vec::new(),
            x_decimals: None,
        }],
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_step_is_split_from_a_range_only() {
        assert_eq!(
            split_step("dp=2kPa..20kPa:0.5kPa"),
            ("dp=2kPa..20kPa".to_string(), Some("0.5kPa".to_string()))
        );
        assert_eq!(split_step("dp=2kPa..20kPa"), ("dp=2kPa..20kPa".to_string(), None));
        assert_eq!(
            split_step("mechanism=dido|iear"),
            ("mechanism=dido|iear".to_string(), None)
        );
    }
}
