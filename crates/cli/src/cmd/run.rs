//! `airloop run SYSTEM`.

use std::path::{Path, PathBuf};

use airloop_control::Mechanism;
use clap::Args;

use super::{Result, RunSettings, checked_mechanisms, experiment_of, label, num, parse_mechanism, print_json};
use crate::figures::write_run_plots;
use crate::plot::Format;
use crate::systems;
use crate::trace_file;
use crate::units::{self, kpa};
use airloop_config::{Program, System};

const EXAMPLES: &str = "\
Examples:
  airloop run double_bellows
  airloop run double_bellows --mechanism iear --p-high 75kPa --p-low 10kPa --dp 10kPa --duration 60s
  airloop run double_bellows --mechanism dido --trace dido.csv --plot dido.png
  airloop run double_bellows --events --json

--plot FILE.svg writes the pressure traces to FILE.svg and the valve timing chart to
FILE-valves.svg. The --trace CSV can be read back by `airloop analyze`; a .parquet
trace has the same columns.";

/// The thresholds a single run may override on the command line (`run`, `compare`, `hil`;
/// `sweep` takes sets of them instead).
#[derive(Args, Debug, Clone, Default)]
pub struct ThresholdArgs {
    /// Inflation threshold p_high, gauge (Pa, kPa, bar), or absolute with `abs` [default: the system's]
    #[arg(long, value_name = "P", value_parser = units::pressure)]
    pub p_high: Option<units::Pressure>,
    /// IEAR recirculation stops when the chambers differ by Δp (Pa, kPa, bar) [default: the system's]
    #[arg(long, value_name = "P", value_parser = units::pressure_difference_pa)]
    pub dp: Option<f64>,
}

/// What a single run's `--mechanism` means (`run`, `hil`, `calibrate`): that template, even
/// on a system with its own phase list, checked against the system; without it, what the
/// system runs by default.
pub fn program_of(system: &System, mechanism: Option<Mechanism>) -> Result<Program> {
    let program = match mechanism {
        Some(m) => Program::Template(m),
        None => system.default_program(),
    };
    if let Program::Template(m) = program {
        checked_mechanisms(system, &[m])?;
    }
    Ok(program)
}

#[derive(Args, Debug)]
#[command(after_help = EXAMPLES)]
pub struct RunArgs {
    /// System: an embedded name (see `airloop systems`) or a system file
    pub system: String,
    /// Mechanism: dido, iear, eear, iear+eear [default: the system's own phase list, else its mechanism]
    #[arg(long, value_parser = parse_mechanism)]
    pub mechanism: Option<Mechanism>,
    #[command(flatten)]
    pub thresholds: ThresholdArgs,
    #[command(flatten)]
    pub settings: RunSettings,
    /// Write the whole trace (pressures, valve commands and Γ, volumes, bending, flows, pump) to FILE.csv or FILE.parquet
    #[arg(long, value_name = "FILE.csv|FILE.parquet")]
    pub trace: Option<PathBuf>,
    /// Plot pressures to this file (.svg or .png) and the valve chart beside it
    #[arg(long, value_name = "FILE.svg")]
    pub plot: Option<PathBuf>,
}

/// `dir/stem-valves.ext` beside `plot`.
fn valves_path(plot: &Path) -> PathBuf {
    let stem = plot
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    let ext = plot
        .extension()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    plot.with_file_name(format!("{stem}-valves.{ext}"))
}

pub fn run(args: &RunArgs, json: bool) -> Result<()> {
    // Output paths are checked before a minute of simulation, not after.
    if let Some(t) = &args.trace {
        trace_file::check_path(t)?;
    }
    if let Some(p) = &args.plot {
        Format::of(p)?;
    }
    let system = systems::load(&args.system)?;
    let program = program_of(&system, args.mechanism)?;
    let mut exp = experiment_of(
        &system,
        program,
        args.thresholds.p_high,
        args.thresholds.dp,
        &args.settings,
    )?;
    exp.full_trace = args.trace.is_some() || args.plot.is_some();
    let progress = RunProgress::start(&mut exp.options);
    let result = airloop_lab::run(&system, &exp);
    drop(progress);
    let result = result?;
    let mut written = Vec::new();
    if let (Some(path), Some(trace)) = (&args.trace, &result.outcome.trace) {
        trace_file::write(path, trace, system.network.air.p_atm_pa, &result.outcome.cycle_ends_s)?;
        written.push(path.clone());
    }
    if let Some(plot) = &args.plot {
        let valves = valves_path(plot);
        written.extend(write_run_plots(&system, &[&result], plot, |_| valves.clone())?);
    }
    let r = &result.row;
    if json {
        print_json(&args.system, std::slice::from_ref(r))?;
        for w in &written {
            eprintln!("wrote {}", w.display());
        }
        return Ok(());
    }
    let dp = r.dp_kpa.map(|d| format!(", Δp = {d} kPa")).unwrap_or_default();
    println!(
        "{} on {}: p_high = {} kPa, p_low = {} kPa{dp}, {} s, {} cycles",
        label(&r.mechanism),
        system.name,
        kpa(exp.p_high_pa),
        kpa(exp.p_low_pa),
        exp.options.duration_s,
        r.cycles
    );
    println!("  steady state        {}", if r.steady { "yes" } else { "no" });
    println!("  frequency f         {} Hz", num(r.frequency_hz, 3));
    println!("  tank pressure       {} kPa (gauge)", num(r.tank_pressure_kpa, 1));
    println!("  valves on (mean N)  {}", num(r.valves_on_avg, 3));
    println!("  valve power         {} W", num(r.valve_power_w, 2));
    println!("  pump power          {} W", num(r.pump_power_w, 2));
    println!("  system power P      {} W", num(r.power_w, 2));
    println!("  energy per cycle e  {} mWh/cycle", num(r.energy_mwh_per_cycle, 2));
    println!(
        "  exergy              {} mWh/cycle from the tank, {} lost in the exhaust",
        num(r.exergy_supplied_mwh_per_cycle, 3),
        num(r.exergy_exhaust_lost_mwh_per_cycle, 3)
    );
    if r.exergy_recirculated_mwh_per_cycle > 0.0 {
        println!(
            "  recirculated        {} mWh/cycle leave the donor, {} arrive, {} lost in the link",
            num(r.exergy_recirculated_mwh_per_cycle, 3),
            num(r.exergy_recirculation_delivered_mwh_per_cycle, 3),
            num(r.exergy_link_loss_mwh_per_cycle, 3)
        );
    }
    println!(
        "  speed (Fig. S1)     {} mL/s = p_high·V·f/p_tank, V = {} mL",
        num(r.speed_indicator_ml_per_s, 1),
        num(r.actuator_volume_ml, 1)
    );
    if !system.layout.groups.is_empty() || system.gait.is_some() {
        println!(
            "  strokes             {} per step (a cycle), {} Hz, {} mWh/stroke",
            r.groups.map_or_else(|| "—".into(), |g| g.to_string()),
            num(r.stroke_frequency_hz, 3),
            num(r.energy_mwh_per_stroke, 2)
        );
    }
    if let (Some(t), Some(d), Some(s)) = (r.walk_time_s, r.walk_distance_mm, r.stride_mm) {
        println!(
            "  walk                {} mm in {} s ({} mm per step)",
            num(d, 0),
            num(t, 1),
            num(s, 1)
        );
    }
    if let Some(n) = &r.note {
        println!("  note: {n}");
    }
    for w in &written {
        println!("wrote {}", w.display());
    }
    Ok(())
}

/// Simulated samples above which a run shows its progress (100 s at 1 kHz: ~10 ms of CPU;
/// shorter runs end before a bar would be seen).
const PROGRESS_MIN_SAMPLES: f64 = 1e5;

/// A progress bar on stderr for a long run, fed by the engine's published simulated time.
/// Drawn only on a terminal, and only once the run has taken half a second.
struct RunProgress {
    stop: std::sync::Arc<std::sync::atomic::AtomicBool>,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl RunProgress {
    fn start(options: &mut airloop_engine::Options) -> Self {
        use std::io::IsTerminal;
        use std::sync::atomic::{AtomicBool, Ordering};
        let rate_hz = match options.mode {
            airloop_engine::Mode::Sampled { rate_hz } => rate_hz,
            airloop_engine::Mode::EventLocated => 1000.0,
        };
        let stop = std::sync::Arc::new(AtomicBool::new(false));
        if !std::io::stderr().is_terminal() || options.duration_s * rate_hz <= PROGRESS_MIN_SAMPLES {
            return RunProgress { stop, thread: None };
        }
        let progress = airloop_engine::Progress::watched();
        options.progress = progress.clone();
        let duration_s = options.duration_s;
        let flag = stop.clone();
        let thread = std::thread::spawn(move || {
            let started = std::time::Instant::now();
            let mut bar: Option<indicatif::ProgressBar> = None;
            while !flag.load(Ordering::Relaxed) {
                std::thread::sleep(std::time::Duration::from_millis(100));
                if started.elapsed().as_secs_f64() < 0.5 {
                    continue;
                }
                let b = bar.get_or_insert_with(|| {
                    let b = indicatif::ProgressBar::new(duration_s.ceil() as u64).with_elapsed(started.elapsed());
                    if let Ok(style) = indicatif::ProgressStyle::with_template(
                        "{bar:40} {pos}/{len} s simulated, {elapsed} elapsed, ~{eta} left",
                    ) {
                        b.set_style(style);
                    }
                    b
                });
                b.set_position(progress.t_s() as u64);
            }
            if let Some(b) = bar {
                b.finish_and_clear();
            }
        });
        RunProgress {
            stop,
            thread: Some(thread),
        }
    }
}

impl Drop for RunProgress {
    fn drop(&mut self) {
        self.stop.store(true, std::sync::atomic::Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}
