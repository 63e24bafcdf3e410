//! `airloop fit pump|flow|valve LOG.csv`: the characterization fits of docs/model.md §11 (S35–S41)
//! on bench logs, through `airloop-fit`. Each prints the fitted model with R², RMS and domain,
//! the TOML snippet to paste into a system file, and can plot the samples against the fit.
//!
//! All numerics (readers, derivatives, fits, snippets) live in `airloop-fit`; this module only
//! parses arguments, formats, and turns results into the plain data of a figure
//! ([`crate::plot::SeriesFigure`], the plot module's one x–y figure builder).
//!
//! One file per subcommand ([`pump`], [`flow`], [`valve`]); this one holds the arguments they
//! share, the value parsers `rig` and `calibrate` use too, and the report/JSON/snippet output.

mod flow;
mod pump;
mod valve;

use std::path::{Path, PathBuf};

use airloop_fit::units::abs_pa_to_gauge_kpa;
use airloop_fit::{DEFAULT_MAX_LOG_BYTES, FitQuality, FlowDomain, LogError, LogLimits};
use clap::{Args, Subcommand};
use plotters::style::RGBColor;
use serde_json::{Value, json};

pub use flow::FitFlowArgs;
pub use pump::FitPumpArgs;
pub use valve::FitValveArgs;

use super::{Result, print_pretty};
use crate::plot::Format;

const EXAMPLES: &str = "\
Examples:
  airloop fit pump pump.csv --tank-volume 1L --power --plot pump.png
  airloop fit flow flow.csv --upstream-volume 10L --model both --name valve --plot flow.svg
  airloop fit valve pulses.csv --tank-volume 1L --C '0.15dm3/(s*bar)' --b 0.3 --plot gamma.png
  airloop rig pump --out pump.csv && airloop fit pump pump.csv --tank-volume 1L --json

Log formats (CSV, header row, pressures gauge kPa, times s; `airloop rig` writes them):
  pump   t_s, p_tank_kpa[, power_w]                      a rigid tank filled by the pump
  flow   [test,] t_s, p_high_kpa, p_low_kpa              two-tank tests, one per `test` label
  valve  [test,] [pulse_s,] t_s, p_tank_kpa[, p_other_kpa]  pulse tests: ON at t = 0, OFF at pulse_s
A cell that is not a number, NaN, a gap, unsorted or duplicate time, too few points, a
column in another unit or a last line without its line break (a cut file) is an error naming
its row (header = row 1) and column.";

/// Fit bench logs: pump curve (S35, S36), flow function (S37, S38, ISO 6358), valve timing (S39–S41).
#[derive(Args, Debug)]
#[command(after_help = EXAMPLES)]
pub struct FitArgs {
    #[command(subcommand)]
    pub kind: FitKind,
}

#[derive(Subcommand, Debug)]
pub enum FitKind {
    /// Pump flow Q(p) (and power P(p)) from a tank-inflation log.
    Pump(FitPumpArgs),
    /// Flow function Ψ(p_high, p_low) from two-tank tests: ISO 6358 (C, b) and/or the S38 quartic.
    Flow(FitFlowArgs),
    /// Valve τ_ON, τ_OFF from pulse tests, with Ψ from a given ISO 6358 law.
    Valve(FitValveArgs),
}

/// Bounds on the log read.
#[derive(Args, Debug, Clone)]
pub struct FitInput {
    /// Most bytes read from the log; a larger log is refused
    #[arg(long, value_name = "BYTES", default_value_t = DEFAULT_MAX_LOG_BYTES)]
    pub max_log_bytes: u64,
}

impl FitInput {
    fn limits(&self) -> LogLimits {
        LogLimits {
            max_bytes: self.max_log_bytes,
            ..LogLimits::default()
        }
    }
}

/// A log-reading error, prefixed with the file, and with the flag that raises a size bound.
fn log_err(path: &Path, e: LogError) -> String {
    match e {
        LogError::TooLarge { .. } => io_err(path, format!("{e} with --max-log-bytes N")),
        e => io_err(path, e),
    }
}

/// Where the snippet and the plot go.
#[derive(Args, Debug, Clone, Default)]
pub struct FitOutput {
    /// Plot samples against the fit to FILE (.svg or .png)
    #[arg(long, value_name = "FILE.svg")]
    pub plot: Option<PathBuf>,
    /// Also write the TOML snippet to FILE
    #[arg(long, value_name = "FILE.toml")]
    pub snippet: Option<PathBuf>,
}

// ---- value parsers shared with `rig` and `calibrate` ----

/// A positive volume, m³: `1L`, `10 L`, `500ml`, `0.001m3`.
pub fn volume_m3(text: &str) -> std::result::Result<f64, String> {
    let v = airloop_config::units::volume(text.trim()).map_err(|e| e.to_string())?;
    if !(v > 0.0) {
        return Err(format!("volume '{text}' must be positive"));
    }
    Ok(v)
}

/// A positive ISO 6358 sonic conductance, m³/(s·Pa): `0.15dm3/(s*bar)`.
pub fn sonic_conductance(text: &str) -> std::result::Result<f64, String> {
    let c = airloop_config::units::sonic_conductance(text.trim()).map_err(|e| e.to_string())?;
    if !(c > 0.0) {
        return Err(format!("sonic conductance '{text}' must be positive"));
    }
    Ok(c)
}

/// An ISO 6358 critical pressure ratio in [0, 1).
pub fn critical_ratio(text: &str) -> std::result::Result<f64, String> {
    let b: f64 = text
        .trim()
        .parse()
        .map_err(|_| format!("critical pressure ratio '{text}' is not a number (a bare ratio such as 0.3)"))?;
    if !(0.0..1.0).contains(&b) {
        return Err(format!("critical pressure ratio {b} must be in [0, 1)"));
    }
    Ok(b)
}

/// An ISO 6358 subsonic exponent in (0, 5] (0.5 in ISO 6358-1; the fits search no further).
pub fn subsonic_exponent(text: &str) -> std::result::Result<f64, String> {
    let m: f64 = text
        .trim()
        .parse()
        .map_err(|_| format!("subsonic exponent '{text}' is not a number (a bare exponent such as 0.5)"))?;
    if !(m > 0.0 && m <= 5.0) {
        return Err(format!("subsonic exponent {m} must be in (0, 5]"));
    }
    Ok(m)
}

pub(super) fn io_err(path: &Path, e: impl std::fmt::Display) -> String {
    format!("{}: {e}", path.display())
}

/// Writes `text` to `path`, creating its folder.
pub fn write_text(path: &Path, text: &str) -> Result<()> {
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(|e| format!("cannot create folder '{}': {e}", dir.display()))?;
    }
    std::fs::write(path, text).map_err(|e| format!("cannot write '{}': {e}", path.display()))?;
    Ok(())
}

pub(super) fn check_outputs(out: &FitOutput) -> Result<()> {
    if let Some(p) = &out.plot {
        Format::of(p)?;
    }
    Ok(())
}

pub(super) fn quality_json(q: &FitQuality) -> Value {
    json!({ "r_squared": q.r_squared, "rms": q.rms, "n_samples": q.n_samples })
}

pub(super) fn kpa_range(r: (f64, f64)) -> [f64; 2] {
    [abs_pa_to_gauge_kpa(r.0), abs_pa_to_gauge_kpa(r.1)]
}

pub(super) fn domain_json(d: &FlowDomain) -> Value {
    json!({ "p_high_kpa": kpa_range(d.p_high_pa), "p_low_kpa": kpa_range(d.p_low_pa) })
}

pub(super) fn fmt_range(r: (f64, f64)) -> String {
    let [a, b] = kpa_range(r);
    format!("{a:.1} … {b:.1} kPa")
}

pub(super) fn emit(
    json_out: bool,
    report: &str,
    value: Value,
    snippet: &str,
    out: &FitOutput,
    written: &[PathBuf],
) -> Result<()> {
    if let Some(path) = &out.snippet {
        write_text(path, snippet)?;
    }
    if json_out {
        print_pretty(&value)?;
        for w in written.iter().chain(&out.snippet) {
            eprintln!("wrote {}", w.display());
        }
        return Ok(());
    }
    print!("{report}");
    println!("\nsnippet for the system file:\n{snippet}");
    for w in written.iter().chain(&out.snippet) {
        println!("wrote {}", w.display());
    }
    Ok(())
}

pub fn run(args: &FitArgs, json: bool) -> Result<()> {
    match &args.kind {
        FitKind::Pump(a) => pump::run(a, json),
        FitKind::Flow(a) => flow::run(a, json),
        FitKind::Valve(a) => valve::run(a, json),
    }
}

pub(super) fn file_name(p: &Path) -> String {
    p.file_name()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| p.display().to_string())
}

/// Colour `i`: 0 black, then the cycle the other plots use.
fn palette(i: usize) -> RGBColor {
    crate::plot::color(i)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parsers_take_datasheet_units_and_refuse_bad_values() {
        assert!((sonic_conductance("0.15dm3/(s*bar)").unwrap() - 0.15e-8).abs() < 1e-20);
        assert!((volume_m3("10L").unwrap() - 0.01).abs() < 1e-15);
        assert!(volume_m3("0L").unwrap_err().contains("positive"));
        assert!(critical_ratio("1.2").unwrap_err().contains("[0, 1)"));
        assert_eq!(critical_ratio("0.3").unwrap(), 0.3);
        assert_eq!(subsonic_exponent("0.5").unwrap(), 0.5);
        assert!(subsonic_exponent("0").unwrap_err().contains("(0, 5]"));
        assert!(subsonic_exponent("nan").unwrap_err().contains("(0, 5]"));
    }
}
