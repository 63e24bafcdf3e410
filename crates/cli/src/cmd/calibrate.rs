//! `airloop calibrate SYSTEM --log measured.csv --free ...`: fit chosen parameters of a system
//! so that its simulated pressures match a measured trace (issue 5, beyond the paper), by the
//! Levenberg–Marquardt of `airloop_fit::calibrate`. The controller of `--mechanism`'s template,
//! or without it the system's own program, built by [`System::controller`], drives every simulation; t = 0 of the log is the start of the
//! simulation from the system's initial state.
//!
//! The measured CSV is a measured log as `analyze` reads it (`airloop_analysis::read_log_csv`:
//! `t_s`, `p_tank_<unit>` and `p_<node>_<unit>` columns; the `--trace` CSV of `airloop run` is
//! one), so both commands accept the same files with the same checks, gaps included. `p_tank`
//! is the system's tank node, whatever its name.

use std::path::{Path, PathBuf};

use std::io::Read;

use airloop_analysis::{LogCsvOptions, read_log_csv};
use airloop_config::System;
use airloop_control::Mechanism;
use airloop_engine::{Mode, Options};
use airloop_fit::units::RHO_N;
use airloop_fit::{
    CalibrateError, CalibrateOptions, DEFAULT_MAX_LOG_BYTES, DEFAULT_MAX_RECORD_SAMPLES, FreeParam, MeasuredTrace,
    calibrate, calibration_snippet, measured_trace, set_param,
};
use airloop_model::Network;
use clap::Args;
use serde_json::json;

use super::fit::{sonic_conductance, volume_m3};
use super::{Result, label, parse_mechanism, positive_number, print_pretty, sim_message};
use crate::{systems, units};

const EXAMPLES: &str = "\
Examples:
  airloop run double_bellows --mechanism dido --duration 6s --trace measured.csv
  airloop calibrate double_bellows --log measured.csv --free pump_free_flow --mechanism dido
  airloop calibrate double_bellows --log bench.csv --free valve_c:inlet1,pump_free_flow --start pump_free_flow=2.2L/min
  airloop calibrate my_system.toml --log bench.csv --free tank_volume:tank,valve_tau:inlet1 --nodes tank,c1 --json

Free parameters:
  valve_c:PASSAGE    sonic conductance C of the passage's ISO 6358 law (a separate reverse law scales with it)
  pump_free_flow     free flow of the system's only pump (linear curve)
  tank_volume:NODE   volume of a rigid node
  valve_tau:VALVE    τ_ON of a valve; τ_OFF keeps its ratio to τ_ON

The log: t_s, p_tank_kpa and p_<node>_kpa columns (the --trace CSV of `airloop run`; other
pressure units as `airloop analyze` takes them), t = 0 at the system's initial state, no gaps
(no time step above 10 × the median). Each simulation records at 1 kHz up to the last logged
time, at most --max-samples samples. Uncertainties are the standard ones of σ²(JᵀJ)⁻¹: they assume sensor
noise and a model that can fit the data.";

#[derive(Args, Debug)]
#[command(after_help = EXAMPLES)]
pub struct CalibrateArgs {
    /// System: an embedded name (see `airloop systems`) or a system file
    pub system: String,
    /// Measured trace: t_s and gauge p_<node>_kpa columns
    #[arg(long, value_name = "FILE.csv")]
    pub log: PathBuf,
    /// Parameters to fit, comma-separated (see below)
    #[arg(long, value_name = "PARAM", value_delimiter = ',', required = true, value_parser = parse_free)]
    pub free: Vec<FreeParam>,
    /// Mechanism whose controller drives the simulation [default: the system's]
    #[arg(long, value_parser = parse_mechanism)]
    pub mechanism: Option<Mechanism>,
    /// Only these measured nodes (comma-separated) [default: every p_<node>_kpa column]
    #[arg(long, value_name = "NODE", value_delimiter = ',')]
    pub nodes: Vec<String>,
    /// Starting values instead of the system's, e.g. pump_free_flow=2.2L/min,valve_c:inlet1=0.2dm3/(s*bar)
    #[arg(long, value_name = "PARAM=VALUE", value_delimiter = ',')]
    pub start: Vec<String>,
    /// Use every N-th row of the log
    #[arg(long, value_name = "N", default_value_t = 1)]
    pub every: usize,
    /// Simulate in the system's own control mode (e.g. sampled at 1 kHz) instead of at the exact
    /// threshold crossings. Event location keeps the residual smooth in the parameters; sampled
    /// switching makes it a staircase on which the fit can stall far from the optimum
    #[arg(long)]
    pub system_mode: bool,
    /// Most Levenberg–Marquardt iterations
    #[arg(long, value_name = "N", default_value_t = 30)]
    pub max_iterations: usize,
    /// Most samples one simulation may record (1 kHz × the last logged time); a longer log is
    /// refused before any simulation
    #[arg(long, value_name = "N", default_value_t = DEFAULT_MAX_RECORD_SAMPLES)]
    pub max_samples: usize,
    /// Most bytes of the log (the bound of `airloop fit`'s logs); a larger log is refused
    /// before it is read
    #[arg(long, value_name = "BYTES", default_value_t = DEFAULT_MAX_LOG_BYTES)]
    pub max_log_bytes: u64,
    /// Most integrator steps per simulated second of one simulation; a stiffer one stops with an error
    #[arg(long, value_name = "N", value_parser = positive_number, default_value_t = airloop_engine::Limits::default().max_steps_per_s)]
    pub max_steps_per_s: f64,
}

fn parse_free(text: &str) -> std::result::Result<FreeParam, String> {
    FreeParam::parse(text)
}

fn spelling(p: &FreeParam) -> String {
    p.spelling()
}

fn display_unit(p: &FreeParam, si: f64) -> (f64, &'static str) {
    p.display_unit(si)
}

/// Reads `VALUE` of a `--start` entry in the parameter's dimension, SI.
fn start_value(p: &FreeParam, text: &str) -> std::result::Result<f64, String> {
    let v = match p {
        FreeParam::ValveC { .. } => sonic_conductance(text)?,
        FreeParam::PumpFreeFlow => airloop_config::units::mass_flow(text.trim(), RHO_N).map_err(|e| e.to_string())?,
        FreeParam::TankVolume { .. } => volume_m3(text)?,
        FreeParam::ValveTau { .. } => units::duration_s(text)?,
    };
    if !(v > 0.0 && v.is_finite()) {
        return Err(format!("--start {}={text}: the value must be positive", spelling(p)));
    }
    Ok(v)
}

/// Reads the measured trace with `analyze`'s log reader (its checks: units, finite cells,
/// strictly increasing time, gaps), then keeps the columns of the system's nodes (`p_tank` is
/// the system's tank node), or only those of `--nodes`, every `every`-th row.
/// Only a regular file of at most `max_bytes` is read: `/dev/zero` or a pipe would be read
/// without end.
fn read_measured(path: &Path, system: &System, net: &Network, args: &CalibrateArgs) -> Result<MeasuredTrace> {
    let (only, every, max_bytes) = (&args.nodes, args.every, args.max_log_bytes);
    let at = |msg: String| format!("{}: {msg}", path.display());
    let file = std::fs::File::open(path).map_err(|e| at(format!("cannot read: {e}")))?;
    let meta = file.metadata().map_err(|e| at(format!("cannot read: {e}")))?;
    if !meta.is_file() {
        return Err(at("not a regular file (a device, pipe or folder); the log is a CSV file".into()).into());
    }
    if meta.len() > max_bytes {
        return Err(at(format!(
            "{} bytes, above the limit of {max_bytes} bytes; cut the log to the window to fit, or raise the limit with --max-log-bytes N",
            meta.len()
        ))
        .into());
    }
    let options = LogCsvOptions {
        atmosphere_pa: net.air.p_atm_pa,
        ..LogCsvOptions::default()
    };
    // The bound holds even if the file grows while it is read.
    let reader = std::io::BufReader::new(file.take(max_bytes));
    let log = read_log_csv(reader, &options).map_err(|e| at(e.to_string()))?;
    let node_names: Vec<&str> = net.nodes.iter().map(|n| n.name.as_str()).collect();
    let tank = node_names.get(system.layout.tank).copied().unwrap_or("tank");
    measured_trace(&log.record, tank, &node_names, only, every).map_err(|e| at(e.message("--nodes", "--every")).into())
}

fn value_text(p: &FreeParam, si: f64) -> String {
    let (v, u) = display_unit(p, si);
    format!("{v:.6} {u}")
}

pub fn run(args: &CalibrateArgs, json_out: bool) -> Result<()> {
    if args.every == 0 {
        return Err("--every 0: use every N-th row with N >= 1".to_string().into());
    }
    let system = systems::load(&args.system)?;
    let program = super::run::program_of(&system, args.mechanism)?;
    let controller = system
        .controller(program, &system.controller.thresholds)
        .map_err(|e| e.to_string())?;
    let mut network = system.network.clone();
    for entry in &args.start {
        let (name, value) = entry
            .split_once('=')
            .ok_or_else(|| format!("--start '{entry}': write PARAM=VALUE, e.g. pump_free_flow=2.2L/min"))?;
        let p = parse_free(name).map_err(|e| format!("--start: {e}"))?;
        if !args.free.contains(&p) {
            return Err(format!("--start {}: not among the --free parameters", spelling(&p)).into());
        }
        let v = start_value(&p, value)?;
        set_param(&mut network, &p, v).map_err(|e| format!("--start {}: {e}", spelling(&p)))?;
    }
    let measured = read_measured(&args.log, &system, &network, args)?;
    let mode = if args.system_mode {
        system.simulation.mode
    } else {
        Mode::EventLocated
    };
    let mut sim = Options {
        mode,
        keep_cycle_times: false,
        ..system.simulation.clone()
    };
    // --max-samples bounds the record here, and the engine's own bound must not be lower.
    sim.limits.max_record_samples = sim.limits.max_record_samples.max(args.max_samples as u64);
    sim.limits.max_steps_per_s = args.max_steps_per_s;
    let options = CalibrateOptions {
        sim,
        max_iterations: args.max_iterations,
        max_record_samples: args.max_samples,
        ..CalibrateOptions::default()
    };
    let started = std::time::Instant::now();
    let flags = [
        ("limits.max_steps_per_s", "--max-steps-per-s"),
        ("limits.max_record_samples", "--max-samples"),
    ];
    let res = calibrate(&network, || controller.clone(), &measured, &args.free, &options).map_err(|e| match e {
        CalibrateError::TooLong { .. } => format!("calibrate {}: {e} with --max-samples N", system.name),
        CalibrateError::Sim(s) => format!("calibrate {}: {}", system.name, sim_message(&s, &flags)),
        e => format!("calibrate {}: {e}", system.name),
    })?;
    let seconds = started.elapsed().as_secs_f64();
    let snippet = calibration_snippet(&system.name, &res.params, &res.network);
    let nodes: Vec<&str> = measured.nodes.iter().map(|n| n.node.as_str()).collect();
    if json_out {
        let params: Vec<_> = res
            .params
            .iter()
            .map(|p| {
                let (v, u) = display_unit(&p.param, p.value);
                json!({
                    "param": spelling(&p.param),
                    "initial_si": p.initial,
                    "value_si": p.value,
                    "std_uncertainty_si": p.std_uncertainty,
                    "value": v,
                    "unit": u,
                    "std_uncertainty": display_unit(&p.param, p.std_uncertainty).0,
                })
            })
            .collect();
        let v = json!({
            "system": system.name,
            "mechanism": program.label(),
            "log": args.log.display().to_string(),
            "nodes": nodes,
            "samples": measured.t_s.len(),
            "params": params,
            "initial_rms_kpa": res.initial_rms_pa * 1e-3,
            "rms_kpa": res.rms_pa * 1e-3,
            "n_residuals": res.n_residuals,
            "iterations": res.iterations,
            "simulations": res.simulations,
            "converged": res.converged,
            "correlation": res.correlation,
            "seconds": seconds,
            "snippet": snippet,
        });
        print_pretty(&v)?;
        return Ok(());
    }
    println!(
        "calibrate {} under {} against {} ({} samples of {}, t = {} … {} s)",
        system.name,
        label(program.label()),
        args.log.display(),
        measured.t_s.len(),
        nodes.join(", "),
        measured.t_s.first().copied().unwrap_or(0.0),
        measured.t_s.last().copied().unwrap_or(0.0)
    );
    for p in &res.params {
        let (_, u) = display_unit(&p.param, p.value);
        let (sd, _) = display_unit(&p.param, p.std_uncertainty);
        println!(
            "  {:<22} {} → {:.6} ± {sd:.2e} {u}  ({:+.3} %)",
            spelling(&p.param),
            value_text(&p.param, p.initial),
            display_unit(&p.param, p.value).0,
            (p.value / p.initial - 1.0) * 100.0
        );
    }
    println!(
        "  RMS residual {:.4} kPa → {:.4} kPa over {} values; {} iterations, {} simulations, {:.1} s{}",
        res.initial_rms_pa * 1e-3,
        res.rms_pa * 1e-3,
        res.n_residuals,
        res.iterations,
        res.simulations,
        seconds,
        if res.converged { "" } else { " (NOT converged)" }
    );
    let np = res.params.len();
    if np > 1 {
        for i in 0..np {
            for j in i + 1..np {
                println!(
                    "  correlation {} / {}: {:+.3}",
                    spelling(&res.params[i].param),
                    spelling(&res.params[j].param),
                    res.correlation[i * np + j]
                );
            }
        }
    }
    println!("\nfor the system file:\n{snippet}");
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn free_parameters_parse_and_bad_ones_name_the_allowed_forms() {
        assert_eq!(
            parse_free("valve_c:inlet1").unwrap(),
            FreeParam::ValveC {
                passage: "inlet1".into()
            }
        );
        assert_eq!(parse_free("pump_free_flow").unwrap(), FreeParam::PumpFreeFlow);
        assert!(parse_free("valve_c").unwrap_err().contains("passage name"));
        assert!(parse_free("tau").unwrap_err().contains("allowed"));
        assert!(parse_free("pump_free_flow:x").unwrap_err().contains("no name"));
    }
}
