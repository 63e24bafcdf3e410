//! `airloop`: the command line of the airloop toolkit. Argument parsing, printing and plots;
//! the physics and the experiments live in the library crates (`airloop-lab` and below).

mod cmd;
mod figures;
mod plot;
mod png;
mod systems;
mod trace_file;
mod units;

use std::process::ExitCode;

use clap::{Parser, Subcommand};

use cmd::{
    AnalyzeArgs, CalibrateArgs, CompareArgs, DesignArgs, FitArgs, FmuArgs, RigArgs, RunArgs, ShowArgs, StatsArgs,
    SweepArgs,
};

const EXAMPLES: &str = "\
Examples:
  airloop                                   compare DIDO and IEAR on the default Double Bellows
  airloop compare --p-high 100kPa --out figs
  airloop run double_bellows --mechanism iear --duration 30s --plot iear.svg --trace iear.csv
  airloop sweep double_bellows --p-high 50kPa..100kPa:10kPa --dp 5kPa,10kPa --mechanism dido,iear
  airloop analyze bench_log.csv --valve-power 2.5W
  airloop design --channels 4
  airloop rig pump --out pump.csv && airloop fit pump pump.csv --tank-volume 1L --plot pump.png
  airloop calibrate double_bellows --log measured.csv --free valve_c:inlet1,pump_free_flow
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
    /// Indicators (f, p_tank, P, e) of a measured log in CSV.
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
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let json = cli.json;
    let result = match cli.command {
        None => cmd::compare::run(&CompareArgs::default(), json),
        Some(Command::Compare(a)) => cmd::compare::run(&a, json),
        Some(Command::Run(a)) => cmd::run::run(&a, json),
        Some(Command::Sweep(a)) => cmd::sweep::run(&a, json),
        Some(Command::Analyze(a)) => cmd::analyze::run(&a, json),
        Some(Command::Stats(a)) => cmd::analyze::stats(&a, json),
        Some(Command::Design(a)) => cmd::design::run(&a, json),
        Some(Command::Systems) => cmd::show::systems(json),
        Some(Command::Show(a)) => cmd::show::run(&a, json),
        Some(Command::Fit(a)) => cmd::fit::run(&a, json),
        Some(Command::Rig(a)) => cmd::rig::run(&a, json),
        Some(Command::Calibrate(a)) => cmd::calibrate::run(&a, json),
        Some(Command::Fmu(a)) => cmd::fmu::run(&a, json),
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
        use clap::CommandFactory;
        Cli::command().debug_assert();
    }
}
