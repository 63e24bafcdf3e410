//! The subcommands. Each module holds its clap `Args` and a `run` that only parses, calls the
//! libraries, prints and plots.
//! `fit`, `rig` and `calibrate` go through `airloop-fit` (bench-data fitting, issue 5).

pub mod analyze;
pub mod calibrate;
pub mod compare;
pub mod design;
pub mod fit;
pub mod fmu;
pub mod rig;
pub mod run;
pub mod show;
pub mod sweep;

pub use analyze::{AnalyzeArgs, StatsArgs};
pub use calibrate::CalibrateArgs;
pub use compare::CompareArgs;
pub use design::DesignArgs;
pub use fit::FitArgs;
pub use fmu::FmuArgs;
pub use rig::RigArgs;
pub use run::RunArgs;
pub use show::ShowArgs;
pub use sweep::SweepArgs;

use airloop_config::System;
use airloop_control::Mechanism;
use airloop_engine::Mode;
use airloop_lab::{Experiment, LabError, mechanisms_of};
use clap::{Args, ValueEnum};
use serde::Serialize;

use crate::units;

/// An error the user gets to read; `main` prints it and exits with a failure code.
#[derive(Debug, thiserror::Error)]
pub enum CliError {
    #[error("{0}")]
    Msg(String),
    #[error(transparent)]
    Lab(#[from] LabError),
    #[error(transparent)]
    Analysis(#[from] airloop_analysis::AnalysisError),
}

impl From<String> for CliError {
    fn from(s: String) -> Self {
        CliError::Msg(s)
    }
}

pub type Result<T> = std::result::Result<T, CliError>;

/// clap value parser for a mechanism name.
pub fn parse_mechanism(s: &str) -> std::result::Result<Mechanism, String> {
    s.parse::<Mechanism>().map_err(|_| {
        let allowed: Vec<&str> = Mechanism::ALL.iter().map(|m| m.as_str()).collect();
        format!("unknown mechanism '{s}'; allowed: {}", allowed.join(", "))
    })
}

/// Run settings shared by compare, run and sweep; each defaults to the system's own.
#[derive(Args, Debug, Clone, Default)]
pub struct RunSettings {
    /// Venting threshold p_low, gauge (Pa, kPa, bar) [default: the system's]
    #[arg(long, value_name = "P", value_parser = units::pressure_pa)]
    pub p_low: Option<f64>,
    /// Simulated time per run (s, ms, min); indicators average its last 20 s [default: the system's]
    #[arg(long, value_name = "T", value_parser = units::duration_s)]
    pub duration: Option<f64>,
    /// Act at the exact threshold crossings (event-located) instead of sampling at the system's rate
    #[arg(long)]
    pub events: bool,
}

/// Plot file format.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, ValueEnum)]
pub enum PlotFormat {
    #[default]
    Svg,
    Png,
}

impl PlotFormat {
    pub fn ext(self) -> &'static str {
        match self {
            PlotFormat::Svg => "svg",
            PlotFormat::Png => "png",
        }
    }
}

/// The experiment of `mechanism` at the system's working point, with the user's overrides
/// (`p_high`, `dp` gauge/difference Pa).
pub fn experiment(
    system: &System,
    mechanism: Mechanism,
    p_high_pa: Option<f64>,
    dp_pa: Option<f64>,
    settings: &RunSettings,
) -> Result<Experiment> {
    let mut exp = Experiment::from_system(system, mechanism);
    if let Some(p) = p_high_pa {
        exp.p_high_pa = p;
    }
    if let Some(p) = settings.p_low {
        exp.p_low_pa = p;
    }
    if let Some(dp) = dp_pa {
        exp.dp_pa = dp;
    }
    if let Some(d) = settings.duration {
        exp.options.duration_s = d;
    }
    if settings.events {
        exp.options.mode = Mode::EventLocated;
    }
    check_point(exp.p_high_pa, exp.p_low_pa, exp.dp_pa)?;
    if exp.options.duration_s < exp.window_s {
        // Shorter runs still give numbers, over whatever whole cycles they hold.
        exp.window_s = exp.options.duration_s * 0.5;
    }
    Ok(exp)
}

/// Working-point checks the user can act on, before any simulation starts.
pub fn check_point(p_high_pa: f64, p_low_pa: f64, dp_pa: f64) -> Result<()> {
    if !(p_low_pa > 0.0) {
        return Err(format!(
            "--p-low {} kPa: the venting threshold must be above atmosphere (gauge > 0)",
            units::kpa(p_low_pa)
        )
        .into());
    }
    if !(p_high_pa > p_low_pa) {
        return Err(format!(
            "--p-high {} kPa must be above --p-low {} kPa",
            units::kpa(p_high_pa),
            units::kpa(p_low_pa)
        )
        .into());
    }
    if !(dp_pa > 0.0) {
        return Err(format!(
            "--dp {} kPa: the recirculation stop difference must be positive",
            units::kpa(dp_pa)
        )
        .into());
    }
    Ok(())
}

/// The mechanisms asked for, each checked against what the system's layout supports.
pub fn checked_mechanisms(system: &System, asked: &[Mechanism]) -> Result<Vec<Mechanism>> {
    let supported = mechanisms_of(system);
    if asked.is_empty() {
        return Ok(supported);
    }
    for m in asked {
        if !supported.contains(m) {
            let names: Vec<&str> = supported.iter().map(|m| m.as_str()).collect();
            let why = if m.uses_buffer() {
                "it has no exhaust buffer"
            } else {
                "it has no link valves between chambers"
            };
            return Err(format!(
                "system '{}' cannot run {}: {why}; it supports {}",
                system.name,
                m.as_str(),
                names.join(", ")
            )
            .into());
        }
    }
    let mut out: Vec<Mechanism> = Vec::new();
    for m in asked {
        if !out.contains(m) {
            out.push(*m);
        }
    }
    Ok(out)
}

/// The machine-readable output of compare, run, sweep and analyze.
#[derive(Serialize)]
pub struct JsonOut<'a, R: Serialize> {
    pub system: &'a str,
    pub results: &'a [R],
}

pub fn print_json<R: Serialize>(system: &str, results: &[R]) -> Result<()> {
    let s =
        serde_json::to_string_pretty(&JsonOut { system, results }).map_err(|e| format!("cannot write JSON: {e}"))?;
    println!("{s}");
    Ok(())
}

/// Upper-case label of a mechanism, as the paper writes it.
pub fn label(m: &str) -> String {
    m.to_ascii_uppercase()
}

/// `+12.3 %` or `—` when there is nothing to compare with.
pub fn change_pct(x: f64, reference: f64) -> String {
    let c = (x / reference - 1.0) * 100.0;
    if c.is_finite() {
        format!("{c:+.1} %")
    } else {
        "—".into()
    }
}

/// A number for a table, `—` for NaN.
pub fn num(x: f64, decimals: usize) -> String {
    if x.is_finite() {
        format!("{x:.decimals$}")
    } else {
        "—".into()
    }
}
