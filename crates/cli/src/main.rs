//! `airloop`: the command line of the airloop toolkit. Argument parsing, printing and plots;
//! the physics and the experiments live in the library crates (`airloop-lab` and below).

mod atomic;
mod cmd;
mod figures;
mod plot;
mod png;
mod systems;
mod trace_file;
mod units;

use std::process::ExitCode;

use clap::{CommandFactory, FromArgMatches, Parser, Subcommand};

use cmd::{
    AnalyzeArgs, CalibrateArgs, CompareArgs, DesignArgs, DriveArgs, EmulatorArgs, FitArgs, FmuArgs, HilArgs, MergeArgs,
    OptimizeArgs, RigArgs, RunArgs, SensitivityArgs, ServeArgs, ShowArgs, StatsArgs, SweepArgs, UncertaintyArgs,
};

const EXAMPLES: &str = "\
Examples:
  airloop                                   compare DIDO and IEAR on the default Double Bellows
  airloop compare --p-high 100kPa --out figs
  airloop run double_bellows --mechanism iear --duration 30s --plot iear.svg --trace iear.csv
  airloop sweep double_bellows --p-high 50kPa..100kPa:10kPa --dp 5kPa,10kPa --mechanism dido,iear
  airloop analyze bench_log.csv --valve-power 2.5W
  airloop optimize double_bellows --vary dp=2kPa..20kPa --vary 'mechanism=dido|iear' --objective pareto
  airloop design --channels 4
  airloop rig pump --out pump.csv && airloop fit pump pump.csv --tank-volume 1L --plot pump.png
  airloop calibrate double_bellows --log measured.csv --free valve_c:inlet1,pump_free_flow
  airloop serve                             the browser playground on http://127.0.0.1:8080/
  airloop --json compare | jq '.results[].frequency_hz'";

/// Air supply of soft pneumatic actuators: simulate DIDO, IEAR and EEAR, compare them, sweep
/// working points, analyze measured logs, and plot.
///
/// With no command, runs `airloop compare` on the embedded default Double Bellows.
#[derive(Parser, Debug)]
#[command(name = "airloop", version, after_help = EXAMPLES)]
struct Cli {
    /// Print JSON only on stdout: {"system": NAME, "results": [...]} (compare, run, sweep, analyze);
    /// fit, rig and calibrate print their own JSON object.
    #[arg(long, global = true)]
    json: bool,

    #[command(subcommand)]
    command: Option<Command>,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Compare mechanisms at a system's working point: table of f, p_tank, P, e and plots.
    Compare(CompareArgs),
    /// Run one mechanism on a system; optionally write the trace and plots.
    Run(RunArgs),
    /// Run a grid of working points in parallel; write a CSV and plots of f and e against p_high.
    Sweep(SweepArgs),
    /// Search a design space (--vary PATH=LO..HI) for the best f or e, or their Pareto front; write the best designs as system files.
    Optimize(OptimizeArgs),
    /// Global sensitivity: Sobol' indices or Morris screening of f, e and the IEAR gain over varied parameters.
    Sensitivity(SensitivityArgs),
    /// Propagate parameter uncertainty (a calibration's covariance, or normal priors) to f, p_tank, P, e.
    Uncertainty(UncertaintyArgs),
    /// Join the Parquet shards of `sweep --shard I/N` into the whole grid's table (CSV or Parquet).
    Merge(MergeArgs),
    /// Indicators (f, p_tank, P, e) of a measured log in CSV, or of a run's trace (CSV, Parquet).
    Analyze(AnalyzeArgs),
    /// Repeat statistics (means, sample standard deviations, σ_e) per group of a results CSV.
    Stats(StatsArgs),
    /// Component counts for n channels (Supplementary Note 15, Table S2) and the paper's guidance.
    Design(DesignArgs),
    /// List the embedded systems.
    Systems,
    /// Print a system: a summary, or the fully resolved model with --resolved.
    Show(ShowArgs),
    /// Fit bench logs: pump curve, flow function (ISO 6358, quartic), valve timing; snippets and plots.
    Fit(FitArgs),
    /// Virtual test rig: simulate a bench procedure (pump, flow, valve) and write its log.
    Rig(RigArgs),
    /// Fit system parameters (valve C, pump free flow, tank volume, valve τ) to a measured trace.
    Calibrate(CalibrateArgs),
    /// Export the system as an FMI 2.0 co-simulation FMU (plant only, or with its controller).
    Fmu(FmuArgs),
    /// Hardware in the loop: the plant in lockstep with the controller firmware under qemu.
    Hil(HilArgs),
    /// Drive a board that cannot run the controller: the host runs it against the board's pressures.
    Drive(DriveArgs),
    /// The browser playground on 127.0.0.1: tune a system and watch the pressures move.
    Serve(ServeArgs),
    /// A simulated board for `drive` on a pseudo-terminal (for tests).
    #[command(hide = true)]
    BoardEmulator(EmulatorArgs),
}

/// Value names of the options that take a quantity or a number. A value of theirs may start
/// with a minus (`--p-high -5kPa`, `--valve-power -1W`): clap would otherwise take it for an
/// option and answer "unexpected argument '-5'" (report U1), where the option's own parser
/// gives a message that names the option, the value and what is allowed.
const QUANTITY_VALUE_NAMES: [&str; 12] = [
    "P",
    "T",
    "W",
    "W/kPa",
    "V",
    "Q",
    "C",
    "B",
    "M",
    "SET",
    "N",
    "PARAM=VALUE",
];

/// `cmd` and its subcommands with hyphen values allowed for every quantity option.
fn allow_negative_quantities(cmd: clap::Command) -> clap::Command {
    let quantity = |a: &clap::Arg| {
        !a.is_positional()
            && a.get_value_names()
                .is_some_and(|names| names.iter().any(|n| QUANTITY_VALUE_NAMES.contains(&n.as_str())))
    };
    let ids: Vec<clap::Id> = cmd
        .get_arguments()
        .filter(|a| quantity(a))
        .map(|a| a.get_id().clone())
        .collect();
    let mut cmd = ids
        .into_iter()
        .fold(cmd, |c, id| c.mut_arg(id, |a| a.allow_hyphen_values(true)));
    let subcommands: Vec<String> = cmd.get_subcommands().map(|s| s.get_name().to_string()).collect();
    for name in subcommands {
        cmd = cmd.mut_subcommand(name, allow_negative_quantities);
    }
    cmd
}

/// `airloop … | head` closes stdout before airloop is done printing, and `println!` then panics
/// ("failed printing to stdout: Broken pipe", exit 101, with a backtrace). A reader that stops
/// reading is not a failure of airloop: exit quietly with 141 (128 + SIGPIPE), as a filter
/// killed by the signal does, and leave every other panic to the default hook.
fn quiet_broken_pipe() {
    let default = std::panic::take_hook();
    std::panic::set_hook(Box::new(move |info| {
        let payload = info.payload();
        let msg = payload
            .downcast_ref::<String>()
            .map(String::as_str)
            .or_else(|| payload.downcast_ref::<&str>().copied())
            .unwrap_or("");
        if msg.starts_with("failed printing to stdout") && msg.contains("Broken pipe") {
            std::process::exit(141);
        }
        default(info);
    }));
}

/// Keeps the memory a run frees in the process for the next one. A run's record columns are a
/// few hundred kB each: glibc gives such blocks back to the kernel when they are freed (mmap,
/// and trimming the heap), so the next run faults fresh pages in, and with two worker threads
/// every unmap also interrupts the other core to flush its TLB. On a 204-run sweep on 2
/// threads that kernel work was 0.22–0.47 s of about 2 s of CPU; with these thresholds
/// 0.03–0.08 s, and the wall time 11–23 % less (docs/decisions/integrator.md). 32 MiB is
/// glibc's largest mmap threshold on 64-bit targets; what is kept is bounded by the largest
/// run's working set per thread.
#[cfg(all(target_os = "linux", target_env = "gnu"))]
fn keep_freed_memory() {
    // SAFETY: mallopt only sets allocator parameters; called before any thread starts. A
    // value glibc refuses (a 32-bit target's smaller limit) leaves its default: the same
    // results, only the kernel work above.
    unsafe {
        libc::mallopt(libc::M_MMAP_THRESHOLD, 32 << 20);
        libc::mallopt(libc::M_TRIM_THRESHOLD, 64 << 20);
    }
}

#[cfg(not(all(target_os = "linux", target_env = "gnu")))]
fn keep_freed_memory() {}

fn main() -> ExitCode {
    keep_freed_memory();
    quiet_broken_pipe();
    let matches = allow_negative_quantities(Cli::command()).get_matches();
    let cli = Cli::from_arg_matches(&matches).unwrap_or_else(|e| e.exit());
    let json = cli.json;
    let result = match cli.command {
        None => cmd::compare::run(&CompareArgs::default(), json),
        Some(Command::Compare(a)) => cmd::compare::run(&a, json),
        Some(Command::Run(a)) => cmd::run::run(&a, json),
        Some(Command::Sweep(a)) => cmd::sweep::run(&a, json),
        Some(Command::Sensitivity(a)) => cmd::sensitivity::run(&a, json),
        Some(Command::Uncertainty(a)) => cmd::uncertainty::run(&a, json),
        Some(Command::Merge(a)) => cmd::merge::run(&a),
        Some(Command::Optimize(a)) => cmd::optimize::run(&a, json),
        Some(Command::Analyze(a)) => cmd::analyze::run(&a, json),
        Some(Command::Stats(a)) => cmd::analyze::stats(&a, json),
        Some(Command::Design(a)) => cmd::design::run(&a, json),
        Some(Command::Systems) => cmd::show::systems(json),
        Some(Command::Show(a)) => cmd::show::run(&a, json),
        Some(Command::Fit(a)) => cmd::fit::run(&a, json),
        Some(Command::Rig(a)) => cmd::rig::run(&a, json),
        Some(Command::Calibrate(a)) => cmd::calibrate::run(&a, json),
        Some(Command::Fmu(a)) => cmd::fmu::run(&a, json),
        Some(Command::Hil(a)) => cmd::hil::run(&a, json),
        Some(Command::Drive(a)) => cmd::drive::run(&a, json),
        Some(Command::Serve(a)) => cmd::serve::run(&a),
        Some(Command::BoardEmulator(a)) => cmd::drive::emulate(&a),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_command_line_definition_is_consistent() {
        Cli::command().debug_assert();
        allow_negative_quantities(Cli::command()).debug_assert();
    }

    #[test]
    fn every_quantity_option_takes_a_negative_value() {
        // U1: 13 options answered "unexpected argument '-5'" to a negative quantity
        fn walk(cmd: &clap::Command, path: &str, found: &mut Vec<String>) {
            for a in cmd.get_arguments() {
                if a.is_allow_hyphen_values_set() {
                    found.push(format!("{path} --{}", a.get_long().unwrap_or("?")));
                }
            }
            for s in cmd.get_subcommands() {
                walk(s, &format!("{path} {}", s.get_name()), found);
            }
        }
        let mut found = Vec::new();
        let mut cmd = allow_negative_quantities(Cli::command());
        cmd.build();
        walk(&cmd, "airloop", &mut found);
        for expected in [
            "airloop run --p-high",
            "airloop run --p-low",
            "airloop run --dp",
            "airloop sweep --p-high",
            "airloop analyze --valve-power",
        ] {
            assert!(found.iter().any(|f| f == expected), "{expected} not in {found:?}");
        }
        assert!(found.len() >= 13, "{found:?}");
        let m = allow_negative_quantities(Cli::command())
            .try_get_matches_from(["airloop", "run", "double_bellows", "--p-high", "-5kPa"])
            .expect("a negative pressure is a value");
        let cli = Cli::from_arg_matches(&m).unwrap();
        assert!(
            matches!(cli.command, Some(Command::Run(ref a)) if a.thresholds.p_high == Some(units::Pressure::Gauge(-5000.0)))
        );
    }
}
