//! `airloop fit pump|flow|valve LOG.csv`: the characterization fits of docs/model.md §11 (S35–S41)
//! on bench logs, through `airloop-fit`. Each prints the fitted model with R², RMS and domain,
//! the TOML snippet to paste into a system file, and can plot the samples against the fit.
//!
//! All numerics (readers, derivatives, fits, snippets) live in `airloop-fit`; this module only
//! parses arguments, formats, and turns results into the plain data of a figure.

use std::path::{Path, PathBuf};

use airloop_fit::units::{DM3_PER_S_BAR, RHO_N, abs_pa_to_gauge_kpa, kg_s_to_l_min_anr};
use airloop_fit::{
    CurveFit, FitQuality, FlowDomain, FlowSampleOptions, FlowSamples, FlowTest, Iso6358, Iso6358Fit, Iso6358Options,
    LogLimits, OpenDegreeOptions, Polynomial, PumpFitOptions, PumpFlowCurve, PumpPowerCurve, QuarticFit,
    SubsonicExponent, TimingFitOptions, fit_iso6358, fit_pump_log, fit_pump_power, fit_quartic, fit_valve_timing,
    flow_samples, iso6358_snippet, open_degree_samples, pump_snippet, quartic_snippet, read_flow_log_file,
    read_pump_log_file, read_valve_pulse_log_file, valve_snippet,
};
use clap::{Args, Subcommand, ValueEnum};
use plotters::coord::Shift;
use plotters::prelude::*;
use serde_json::{Value, json};

use super::Result;
use crate::plot::{Figure, Format, render};
use crate::units;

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
A cell that is not a number, NaN, a gap, unsorted or duplicate time, too few points or a
column in another unit is an error naming its row (header = row 1) and column.";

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

#[derive(Args, Debug)]
#[command(after_help = EXAMPLES)]
pub struct FitPumpArgs {
    /// Pump log: t_s, p_tank_kpa[, power_w]
    pub log: PathBuf,
    /// Volume of the rigid tank the pump fills (L, m3, ml)
    #[arg(long, value_name = "V", value_parser = volume_m3)]
    pub tank_volume: f64,
    /// Also fit the power curve P(p) from the log's power_w column
    #[arg(long)]
    pub power: bool,
    /// Degree of the polynomial curves (0..=8)
    #[arg(long, value_name = "N", default_value_t = 3)]
    pub degree: usize,
    /// Which curves go into the snippet
    #[arg(long, value_enum, default_value_t = CurveKind::Linear)]
    pub curve: CurveKind,
    #[command(flatten)]
    pub out: FitOutput,
}

/// The pump-curve form written to the snippet.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum CurveKind {
    Linear,
    Polynomial,
}

/// Which flow-function models to fit.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum FlowModel {
    Iso6358,
    Quartic,
    Both,
}

/// The x axis of the flow plot.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum FlowAxis {
    /// p_high − p_low
    Dp,
    /// Upstream pressure p_high
    PHigh,
    /// Downstream pressure p_low
    PLow,
}

#[derive(Args, Debug)]
#[command(after_help = EXAMPLES)]
pub struct FitFlowArgs {
    /// Two-tank log: [test,] t_s, p_high_kpa, p_low_kpa
    pub log: PathBuf,
    /// Volume of the upstream tank (L, m3)
    #[arg(long, value_name = "V", value_parser = volume_m3)]
    pub upstream_volume: f64,
    /// Models to fit
    #[arg(long, value_enum, default_value_t = FlowModel::Both)]
    pub model: FlowModel,
    /// Fit the ISO 6358 subsonic exponent m too (else held at 0.5)
    #[arg(long)]
    pub free_m: bool,
    /// Name of the [flow_law.NAME] table in the snippet
    #[arg(long, default_value = "valve")]
    pub name: String,
    /// x axis of the plot
    #[arg(long, value_enum, default_value_t = FlowAxis::Dp)]
    pub x: FlowAxis,
    #[command(flatten)]
    pub out: FitOutput,
}

#[derive(Args, Debug)]
#[command(after_help = EXAMPLES)]
pub struct FitValveArgs {
    /// Pulse log: [test,] [pulse_s,] t_s, p_tank_kpa[, p_other_kpa]
    pub log: PathBuf,
    /// Volume of the rigid tank the valve vents or fills (L, m3)
    #[arg(long, value_name = "V", value_parser = volume_m3)]
    pub tank_volume: f64,
    /// ISO 6358 sonic conductance of the fully open valve (dm3/(s*bar), m3/(s*Pa))
    #[arg(long = "C", visible_alias = "c", value_name = "C", value_parser = sonic_conductance)]
    pub c: f64,
    /// ISO 6358 critical pressure ratio
    #[arg(long, value_name = "B", value_parser = critical_ratio)]
    pub b: f64,
    /// ISO 6358 subsonic exponent
    #[arg(long, value_name = "M", default_value_t = 0.5)]
    pub m: f64,
    /// Pulse length, for a log without a pulse_s column (s, ms)
    #[arg(long, value_name = "T", value_parser = units::duration_s)]
    pub pulse: Option<f64>,
    /// Name of the [valve.NAME] table in the snippet
    #[arg(long, default_value = "valve")]
    pub name: String,
    #[command(flatten)]
    pub out: FitOutput,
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

fn io_err(path: &Path, e: impl std::fmt::Display) -> String {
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

fn check_outputs(out: &FitOutput) -> Result<()> {
    if let Some(p) = &out.plot {
        Format::of(p)?;
    }
    Ok(())
}

fn quality_json(q: &FitQuality) -> Value {
    json!({ "r_squared": q.r_squared, "rms": q.rms, "n_samples": q.n_samples })
}

fn kpa_range(r: (f64, f64)) -> [f64; 2] {
    [abs_pa_to_gauge_kpa(r.0), abs_pa_to_gauge_kpa(r.1)]
}

fn domain_json(d: &FlowDomain) -> Value {
    json!({ "p_high_kpa": kpa_range(d.p_high_pa), "p_low_kpa": kpa_range(d.p_low_pa) })
}

fn fmt_range(r: (f64, f64)) -> String {
    let [a, b] = kpa_range(r);
    format!("{a:.1} … {b:.1} kPa")
}

fn emit(json_out: bool, report: &str, value: Value, snippet: &str, out: &FitOutput, written: &[PathBuf]) -> Result<()> {
    if let Some(path) = &out.snippet {
        write_text(path, snippet)?;
    }
    if json_out {
        let s = serde_json::to_string_pretty(&value).map_err(|e| format!("cannot write JSON: {e}"))?;
        println!("{s}");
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
        FitKind::Pump(a) => pump(a, json),
        FitKind::Flow(a) => flow(a, json),
        FitKind::Valve(a) => valve(a, json),
    }
}

// ---- pump ----

fn poly_text(p: &Polynomial) -> String {
    let c: Vec<String> = p.coefficients.iter().map(|c| format!("{c:.5e}")).collect();
    format!("[{}]", c.join(", "))
}

fn poly_json(fit: &CurveFit<Polynomial>) -> Value {
    json!({
        "coefficients": fit.model.coefficients,
        "quality": quality_json(&fit.quality),
        "domain_kpa": kpa_range(fit.domain_pa),
    })
}

/// S35, S36: `Q = V/(R_s T)·dp/dt`, then the linear and polynomial curves.
fn pump(a: &FitPumpArgs, json_out: bool) -> Result<()> {
    check_outputs(&a.out)?;
    let log = read_pump_log_file(&a.log, LogLimits::default()).map_err(|e| io_err(&a.log, e))?;
    let options = PumpFitOptions {
        poly_degree: a.degree,
        ..PumpFitOptions::default()
    };
    let (samples, flow) = fit_pump_log(&log, a.tank_volume, options).map_err(|e| io_err(&a.log, e))?;
    let power = if a.power {
        let w = log.power_w.as_ref().ok_or_else(|| {
            io_err(
                &a.log,
                "--power needs a `power_w` column (W), which this log does not have",
            )
        })?;
        Some(fit_pump_power(&log.p_tank_pa, w, a.degree).map_err(|e| io_err(&a.log, e))?)
    } else {
        None
    };
    let flow_curve = match a.curve {
        CurveKind::Linear => PumpFlowCurve::Linear(&flow.linear),
        CurveKind::Polynomial => PumpFlowCurve::Polynomial(&flow.polynomial),
    };
    let power_curve = power.as_ref().map(|p| match a.curve {
        CurveKind::Linear => PumpPowerCurve::Linear(&p.linear),
        CurveKind::Polynomial => PumpPowerCurve::Polynomial(&p.polynomial),
    });
    let snippet = pump_snippet(flow_curve, power_curve);

    let lin = &flow.linear;
    let free = lin.model.free_flow_l_min_anr();
    let zero_kpa = abs_pa_to_gauge_kpa(lin.model.zero_flow_p_pa);
    let mut report = format!(
        "pump flow from {} ({} samples, tank {} L):\n",
        a.log.display(),
        lin.quality.n_samples,
        a.tank_volume * 1e3
    );
    report += &format!(
        "  linear      free flow {free:.4} L/min (ANR), zero at {zero_kpa:.2} kPa   R² = {:.6}, RMS = {:.3e} kg/s ({:.4} L/min), domain {}\n",
        lin.quality.r_squared,
        lin.quality.rms,
        kg_s_to_l_min_anr(lin.quality.rms),
        fmt_range(lin.domain_pa)
    );
    let poly = &flow.polynomial;
    report += &format!(
        "  polynomial  degree {}: Q = Σ c_i·x^i kg/s, x = p/(100 kPa) gauge, c = {}   R² = {:.6}, RMS = {:.3e} kg/s\n",
        a.degree,
        poly_text(&poly.model),
        poly.quality.r_squared,
        poly.quality.rms
    );
    if let Some(p) = &power {
        report += &format!(
            "pump power:\n  linear      {:.4} W at atmosphere, {:.5} W/kPa   R² = {:.6}, RMS = {:.3e} W, domain {}\n",
            p.linear.model.power_at_ambient_w,
            p.linear.model.slope_w_per_pa * 1e3,
            p.linear.quality.r_squared,
            p.linear.quality.rms,
            fmt_range(p.linear.domain_pa)
        );
        report += &format!(
            "  polynomial  degree {}: c = {} W   R² = {:.6}, RMS = {:.3e} W\n",
            a.degree,
            poly_text(&p.polynomial.model),
            p.polynomial.quality.r_squared,
            p.polynomial.quality.rms
        );
    }
    let value = json!({
        "log": a.log.display().to_string(),
        "tank_volume_m3": a.tank_volume,
        "flow": {
            "linear": {
                "free_flow_l_min": free,
                "free_flow_kg_s": lin.model.free_flow_kg_s,
                "zero_at_kpa": zero_kpa,
                "quality": quality_json(&lin.quality),
                "domain_kpa": kpa_range(lin.domain_pa),
            },
            "polynomial": poly_json(poly),
        },
        "power": power.as_ref().map(|p| json!({
            "linear": {
                "at_zero_w": p.linear.model.power_at_ambient_w,
                "slope_w_per_kpa": p.linear.model.slope_w_per_pa * 1e3,
                "quality": quality_json(&p.linear.quality),
                "domain_kpa": kpa_range(p.linear.domain_pa),
            },
            "polynomial": poly_json(&p.polynomial),
        })),
        "snippet": snippet,
    });

    let mut written = Vec::new();
    if let Some(path) = &a.out.plot {
        let to_lmin = |q: f64| kg_s_to_l_min_anr(q);
        let (lo, hi) = lin.domain_pa;
        let grid: Vec<f64> = (0..=200).map(|i| lo + (hi - lo) * i as f64 / 200.0).collect();
        let curve = |f: &dyn Fn(f64) -> f64| -> Vec<(f64, f64)> {
            grid.iter().map(|&p| (abs_pa_to_gauge_kpa(p), f(p))).collect()
        };
        let mut panels = vec![Panel {
            title: format!(
                "flow: linear {free:.3} L/min → 0 at {zero_kpa:.1} kPa (R² = {:.5})",
                lin.quality.r_squared
            ),
            x_desc: "tank (pump outlet) pressure, gauge (kPa)".into(),
            y_desc: "pump flow Q (L/min ANR)".into(),
            series: vec![
                Series::dots(
                    "samples V/(R_s T)·dp/dt",
                    palette(1),
                    samples
                        .p_tank_pa
                        .iter()
                        .zip(&samples.mass_flow_kg_s)
                        .map(|(&p, &q)| (abs_pa_to_gauge_kpa(p), to_lmin(q)))
                        .collect(),
                ),
                Series::line("linear fit", RGBColor(0, 0, 0), curve(&|p| to_lmin(lin.model.eval(p)))),
                Series::dashed(
                    &format!("polynomial fit (degree {})", a.degree),
                    palette(2),
                    curve(&|p| to_lmin(poly.model.eval(p))),
                ),
            ],
            keys: vec![],
        }];
        if let (Some(p), Some(w)) = (&power, &log.power_w) {
            panels.push(Panel {
                title: format!(
                    "power: {:.3} W + {:.4} W/kPa (R² = {:.5})",
                    p.linear.model.power_at_ambient_w,
                    p.linear.model.slope_w_per_pa * 1e3,
                    p.linear.quality.r_squared
                ),
                x_desc: "tank (pump outlet) pressure, gauge (kPa)".into(),
                y_desc: "pump power P (W)".into(),
                series: vec![
                    Series::dots(
                        "logged power",
                        palette(1),
                        log.p_tank_pa
                            .iter()
                            .zip(w)
                            .map(|(&p, &w)| (abs_pa_to_gauge_kpa(p), w))
                            .collect(),
                    ),
                    Series::line("linear fit", RGBColor(0, 0, 0), curve(&|x| p.linear.model.eval(x))),
                    Series::dashed(
                        &format!("polynomial fit (degree {})", a.degree),
                        palette(2),
                        curve(&|x| p.polynomial.model.eval(x)),
                    ),
                ],
                keys: vec![],
            });
        }
        let fig = FitFigure {
            title: format!("pump characterization: {}", file_name(&a.log)),
            panels,
        };
        render(path, &fig)?;
        written.push(path.clone());
    }
    emit(json_out, &report, value, &snippet, &a.out, &written)
}

// ---- flow ----

fn iso_json(fit: &Iso6358Fit) -> Value {
    json!({
        "C_dm3_per_s_bar": fit.model.c_m3_per_s_pa / DM3_PER_S_BAR,
        "C_m3_per_s_pa": fit.model.c_m3_per_s_pa,
        "b": fit.model.b,
        "m": fit.model.m,
        "r_lam": fit.model.r_lam,
        "quality": quality_json(&fit.quality),
        "domain": domain_json(&fit.domain),
    })
}

fn quartic_json(fit: &QuarticFit) -> Value {
    json!({
        "coefficients_kg_s": fit.model.coefficients,
        "quality": quality_json(&fit.quality),
        "domain": domain_json(&fit.domain),
    })
}

/// The samples of each test separately (for one colour per test) and all together.
fn samples_per_test(tests: &[FlowTest], v_high: f64, log: &Path) -> Result<(Vec<FlowSamples>, FlowSamples)> {
    let mut per = Vec::with_capacity(tests.len());
    let mut all = FlowSamples::default();
    for t in tests {
        let s = flow_samples(std::slice::from_ref(t), v_high, FlowSampleOptions::default())
            .map_err(|e| io_err(log, format!("test `{}`: {e}", t.label)))?;
        all.p_high_pa.extend_from_slice(&s.p_high_pa);
        all.p_low_pa.extend_from_slice(&s.p_low_pa);
        all.mass_flow_kg_s.extend_from_slice(&s.mass_flow_kg_s);
        per.push(s);
    }
    Ok((per, all))
}

/// S37 samples, then ISO 6358 (C, b[, m]) and/or the constrained S38 quartic.
fn flow(a: &FitFlowArgs, json_out: bool) -> Result<()> {
    check_outputs(&a.out)?;
    let tests = read_flow_log_file(&a.log, LogLimits::default()).map_err(|e| io_err(&a.log, e))?;
    let (per_test, samples) = samples_per_test(&tests, a.upstream_volume, &a.log)?;
    let iso = if a.model != FlowModel::Quartic {
        let options = Iso6358Options {
            m: if a.free_m {
                SubsonicExponent::Free
            } else {
                SubsonicExponent::Fixed(0.5)
            },
            ..Iso6358Options::default()
        };
        Some(fit_iso6358(&samples, options).map_err(|e| io_err(&a.log, e))?)
    } else {
        None
    };
    let quartic = if a.model != FlowModel::Iso6358 {
        Some(fit_quartic(&samples).map_err(|e| io_err(&a.log, e))?)
    } else {
        None
    };
    let mut snippet = String::new();
    let mut report = format!(
        "flow function from {} ({} tests, {} samples, upstream {} L):\n",
        a.log.display(),
        tests.len(),
        samples.len(),
        a.upstream_volume * 1e3
    );
    if let Some(f) = &iso {
        snippet += &iso6358_snippet(&a.name, f).map_err(|e| format!("--name: {e}"))?;
        report += &format!(
            "  ISO 6358   C = {:.5} dm3/(s*bar), b = {:.4}, m = {:.4}   R² = {:.6}, RMS = {:.3e} kg/s, domain p_high {}, p_low {}\n",
            f.model.c_m3_per_s_pa / DM3_PER_S_BAR,
            f.model.b,
            f.model.m,
            f.quality.r_squared,
            f.quality.rms,
            fmt_range(f.domain.p_high_pa),
            fmt_range(f.domain.p_low_pa)
        );
    }
    if let Some(f) = &quartic {
        // Both laws cannot share one table name.
        let name = if iso.is_some() {
            format!("{}_quartic", a.name)
        } else {
            a.name.clone()
        };
        if !snippet.is_empty() {
            snippet.push('\n');
        }
        snippet += &quartic_snippet(&name, f).map_err(|e| format!("--name: {e}"))?;
        report += &format!(
            "  quartic    Ψ(p,p) = 0 built in, 15 coefficients (S38)   R² = {:.6}, RMS = {:.3e} kg/s, domain p_high {}, p_low {}\n",
            f.quality.r_squared,
            f.quality.rms,
            fmt_range(f.domain.p_high_pa),
            fmt_range(f.domain.p_low_pa)
        );
    }
    let value = json!({
        "log": a.log.display().to_string(),
        "upstream_volume_m3": a.upstream_volume,
        "tests": tests.len(),
        "samples": samples.len(),
        "iso6358": iso.as_ref().map(iso_json),
        "quartic": quartic.as_ref().map(quartic_json),
        "snippet": snippet,
    });
    let mut written = Vec::new();
    if let Some(path) = &a.out.plot {
        let fig = flow_figure(a, &tests, &per_test, iso.as_ref(), quartic.as_ref());
        render(path, &fig)?;
        written.push(path.clone());
    }
    emit(json_out, &report, value, &snippet, &a.out, &written)
}

fn flow_figure(
    a: &FitFlowArgs,
    tests: &[FlowTest],
    per_test: &[FlowSamples],
    iso: Option<&Iso6358Fit>,
    quartic: Option<&QuarticFit>,
) -> FitFigure {
    let x_of = |h: f64, l: f64| match a.x {
        FlowAxis::Dp => (h - l) * 1e-3,
        FlowAxis::PHigh => abs_pa_to_gauge_kpa(h),
        FlowAxis::PLow => abs_pa_to_gauge_kpa(l),
    };
    let to_lmin = kg_s_to_l_min_anr;
    let mut series = Vec::new();
    let mut keys = Vec::new();
    for (k, (t, s)) in tests.iter().zip(per_test).enumerate() {
        let c = palette(k + 1);
        let pts = |f: &dyn Fn(f64, f64, f64) -> f64| -> Vec<(f64, f64)> {
            s.p_high_pa
                .iter()
                .zip(&s.p_low_pa)
                .zip(&s.mass_flow_kg_s)
                .map(|((&h, &l), &q)| (x_of(h, l), to_lmin(f(h, l, q))))
                .collect()
        };
        let label = match s.p_low_pa.first() {
            Some(&l) => format!("p_low ≈ {:.0} kPa", abs_pa_to_gauge_kpa(l)),
            None => format!("test {}", t.label),
        };
        series.push(Series::dots(&label, c, pts(&|_, _, q| q)));
        if let Some(f) = iso {
            series.push(Series::line("", c, pts(&|h, l, _| f.eval(h, l))));
        }
        if let Some(f) = quartic {
            series.push(Series::dashed("", c, pts(&|h, l, _| f.eval(h, l))));
        }
    }
    let mut title = String::from("Ψ samples (dots)");
    if let Some(f) = iso {
        keys.push(("ISO 6358 fit".to_string(), Style::Line, RGBColor(0, 0, 0)));
        title += &format!(
            ", ISO 6358 C = {:.4} dm3/(s·bar), b = {:.3} (R² = {:.5})",
            f.model.c_m3_per_s_pa / DM3_PER_S_BAR,
            f.model.b,
            f.quality.r_squared
        );
    }
    if let Some(f) = quartic {
        keys.push(("quartic fit (S38)".to_string(), Style::Dashed, RGBColor(0, 0, 0)));
        title += &format!(", quartic R² = {:.5}", f.quality.r_squared);
    }
    let x_desc = match a.x {
        FlowAxis::Dp => "p_high − p_low (kPa)",
        FlowAxis::PHigh => "p_high, gauge (kPa)",
        FlowAxis::PLow => "p_low, gauge (kPa)",
    };
    FitFigure {
        title: format!("flow function: {}", file_name(&a.log)),
        panels: vec![Panel {
            title,
            x_desc: x_desc.into(),
            y_desc: "full-open flow Ψ (L/min ANR)".into(),
            series,
            keys,
        }],
    }
}

// ---- valve ----

/// S39: `Γ = Q/Ψ` with Ψ from the given ISO 6358 law, then τ_ON, τ_OFF of S40/S41.
fn valve(a: &FitValveArgs, json_out: bool) -> Result<()> {
    check_outputs(&a.out)?;
    if !(a.m > 0.0 && a.m <= 5.0) {
        return Err(format!("--m {}: the subsonic exponent must be in (0, 5]", a.m).into());
    }
    let law = Iso6358 {
        c_m3_per_s_pa: a.c,
        b: a.b,
        m: a.m,
        r_lam: Iso6358Options::default().r_lam,
    };
    let pulses = read_valve_pulse_log_file(&a.log, a.pulse, LogLimits::default()).map_err(|e| io_err(&a.log, e))?;
    let samples = open_degree_samples(
        &pulses,
        a.tank_volume,
        |h, l| law.mass_flow(h, l, RHO_N),
        OpenDegreeOptions::default(),
    )
    .map_err(|e| io_err(&a.log, e))?;
    let fit = fit_valve_timing(&samples, TimingFitOptions::default()).map_err(|e| io_err(&a.log, e))?;
    let snippet = valve_snippet(&a.name, &fit).map_err(|e| format!("--name: {e}"))?;
    let t = fit.timing;
    let lengths: Vec<f64> = pulses.iter().map(|p| p.pulse_s).collect();
    let report = format!(
        "valve timing from {} ({} pulses, Δt = {:?} s, {} Γ samples, Ψ from ISO 6358 C = {} dm3/(s*bar), b = {}):\n  τ_ON = {:.4} s, τ_OFF = {:.4} s   R² = {:.6}, RMS = {:.4} (open degree)\n",
        a.log.display(),
        pulses.len(),
        lengths,
        samples.len(),
        a.c / DM3_PER_S_BAR,
        a.b,
        t.tau_on_s,
        t.tau_off_s,
        fit.quality.r_squared,
        fit.quality.rms
    );
    let value = json!({
        "log": a.log.display().to_string(),
        "tank_volume_m3": a.tank_volume,
        "pulses_s": lengths,
        "tau_on_s": t.tau_on_s,
        "tau_off_s": t.tau_off_s,
        "quality": quality_json(&fit.quality),
        "snippet": snippet,
    });
    let mut written = Vec::new();
    if let Some(path) = &a.out.plot {
        let mut series = Vec::new();
        for (k, p) in pulses.iter().enumerate() {
            let c = palette(k + 1);
            let pts: Vec<(f64, f64)> = samples
                .pulse
                .iter()
                .zip(&samples.t_s)
                .zip(&samples.gamma)
                .filter(|((i, _), _)| **i == k)
                .map(|((_, &t), &g)| (t, g))
                .collect();
            series.push(Series::dots(&format!("Δt = {} s", p.pulse_s), c, pts));
            let t_end = p.t_s.last().copied().unwrap_or(1.0);
            let model: Vec<(f64, f64)> = (0..=1000)
                .map(|i| {
                    let tt = t_end * i as f64 / 1000.0;
                    (tt, t.pulse_open_degree(p.pulse_s, tt))
                })
                .collect();
            series.push(Series::line("", c, model));
        }
        let fig = FitFigure {
            title: format!("valve timing: {}", file_name(&a.log)),
            panels: vec![Panel {
                title: format!(
                    "Γ = Q/Ψ samples (dots) and S40/S41 fit τ_ON = {:.3} s, τ_OFF = {:.3} s (R² = {:.4})",
                    t.tau_on_s, t.tau_off_s, fit.quality.r_squared
                ),
                x_desc: "time since command ON (s)".into(),
                y_desc: "open degree Γ".into(),
                series,
                keys: vec![("S40/S41 fit".into(), Style::Line, RGBColor(0, 0, 0))],
            }],
        };
        render(path, &fig)?;
        written.push(path.clone());
    }
    emit(json_out, &report, value, &snippet, &a.out, &written)
}

fn file_name(p: &Path) -> String {
    p.file_name()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| p.display().to_string())
}

// ---- a data-against-fit figure (scatter and lines), on the plot module's renderer ----

const FONT: &str = "sans-serif";
const LEGEND_W: u32 = 200;
/// Most points drawn per series: SVGs of 1 kHz logs would otherwise weigh megabytes.
const MAX_POINTS: usize = 1500;

/// How a series is drawn.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Style {
    Dots,
    Line,
    Dashed,
}

/// One series; an empty label keeps it out of the legend.
pub struct Series {
    pub label: String,
    pub color: RGBColor,
    pub style: Style,
    pub points: Vec<(f64, f64)>,
}

impl Series {
    fn new(label: &str, color: RGBColor, style: Style, points: Vec<(f64, f64)>) -> Self {
        Series {
            label: label.into(),
            color,
            style,
            points,
        }
    }
    pub fn dots(label: &str, color: RGBColor, points: Vec<(f64, f64)>) -> Self {
        Self::new(label, color, Style::Dots, points)
    }
    pub fn line(label: &str, color: RGBColor, points: Vec<(f64, f64)>) -> Self {
        Self::new(label, color, Style::Line, points)
    }
    pub fn dashed(label: &str, color: RGBColor, points: Vec<(f64, f64)>) -> Self {
        Self::new(label, color, Style::Dashed, points)
    }
}

/// One chart: series and extra legend keys.
pub struct Panel {
    pub title: String,
    pub x_desc: String,
    pub y_desc: String,
    pub series: Vec<Series>,
    /// Legend-only entries (e.g. "ISO 6358 fit" for lines drawn in every test's colour).
    pub keys: Vec<(String, Style, RGBColor)>,
}

/// Panels stacked vertically, each with its legend in the right margin.
pub struct FitFigure {
    pub title: String,
    pub panels: Vec<Panel>,
}

/// Colour `i`: 0 black, then the cycle the other plots use.
pub fn palette(i: usize) -> RGBColor {
    crate::plot::color(i)
}

fn perr(e: impl std::fmt::Display) -> String {
    e.to_string()
}

fn thinned(points: &[(f64, f64)]) -> Vec<(f64, f64)> {
    let k = points.len().div_ceil(MAX_POINTS).max(1);
    let mut out: Vec<(f64, f64)> = points
        .iter()
        .step_by(k)
        .copied()
        .filter(|(x, y)| x.is_finite() && y.is_finite())
        .collect();
    if let Some(&last) = points.last()
        && k > 1
        && last.0.is_finite()
        && last.1.is_finite()
    {
        out.push(last);
    }
    out
}

fn span(lo: f64, hi: f64) -> (f64, f64) {
    if !(lo.is_finite() && hi.is_finite()) {
        return (0.0, 1.0);
    }
    let s = (hi - lo).max(1e-9 * hi.abs().max(1.0)).max(1e-12);
    (lo - 0.04 * s, hi + 0.04 * s)
}

impl Figure for FitFigure {
    fn size(&self) -> (u32, u32) {
        let entries = self
            .panels
            .iter()
            .map(|p| p.series.iter().filter(|s| !s.label.is_empty()).count() + p.keys.len())
            .max()
            .unwrap_or(0) as u32;
        (
            1000 + LEGEND_W,
            50 + 460.max(110 + 20 * entries) * self.panels.len().max(1) as u32,
        )
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> std::result::Result<(), String>
    where
        DB::ErrorType: 'static,
    {
        root.fill(&WHITE).map_err(perr)?;
        let outer = root;
        let titled = root.titled(&self.title, (FONT, 22)).map_err(perr)?;
        let n = self.panels.len().max(1);
        for (area, panel) in titled.split_evenly((n, 1)).iter().zip(&self.panels) {
            let drawn: Vec<(&Series, Vec<(f64, f64)>)> = panel.series.iter().map(|s| (s, thinned(&s.points))).collect();
            let all = || drawn.iter().flat_map(|(_, p)| p.iter());
            let (xl, xh) = all().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| (a.min(p.0), b.max(p.0)));
            let (yl, yh) = all().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| (a.min(p.1), b.max(p.1)));
            let (x0, x1) = span(xl, xh);
            let (y0, y1) = span(yl.min(0.0), yh);
            let mut chart = ChartBuilder::on(area)
                .caption(&panel.title, (FONT, 16))
                .margin(10)
                .margin_right(LEGEND_W)
                .x_label_area_size(45)
                .y_label_area_size(70)
                .build_cartesian_2d(x0..x1, y0..y1)
                .map_err(perr)?;
            chart
                .configure_mesh()
                .x_desc(&panel.x_desc)
                .y_desc(&panel.y_desc)
                .label_style((FONT, 14))
                .axis_desc_style((FONT, 15))
                .light_line_style(RGBColor(235, 235, 235))
                .draw()
                .map_err(perr)?;
            // Dots first, so the fitted lines stay visible on top of dense data.
            for (s, pts) in drawn.iter().filter(|(s, _)| s.style == Style::Dots) {
                let c = s.color.mix(0.6);
                chart
                    .draw_series(pts.iter().map(|p| Circle::new(*p, 2, c.filled())))
                    .map_err(perr)?;
            }
            for (s, pts) in drawn.iter().filter(|(s, _)| s.style != Style::Dots) {
                let style = s.color.stroke_width(2);
                if s.style == Style::Line {
                    chart.draw_series(LineSeries::new(pts.clone(), style)).map_err(perr)?;
                } else {
                    chart
                        .draw_series(DashedLineSeries::new(pts.clone(), 7, 5, style))
                        .map_err(perr)?;
                }
            }
            let mut entries: Vec<(String, Style, RGBColor)> = panel
                .series
                .iter()
                .filter(|s| !s.label.is_empty())
                .map(|s| (s.label.clone(), s.style, s.color))
                .collect();
            entries.extend(panel.keys.iter().cloned());
            let at = chart.backend_coord(&(x1, y1));
            let text = (FONT, 13).into_font().color(&BLACK);
            for (k, (label, style, c)) in entries.iter().enumerate() {
                let (x, y) = (at.0 + 12, at.1 + 8 + 20 * k as i32);
                match style {
                    Style::Dots => outer.draw(&Circle::new((x + 12, y), 3, c.filled())),
                    Style::Line => outer.draw(&PathElement::new(vec![(x, y), (x + 24, y)], c.stroke_width(2))),
                    Style::Dashed => outer
                        .draw(&PathElement::new(vec![(x, y), (x + 9, y)], c.stroke_width(2)))
                        .and_then(|_| outer.draw(&PathElement::new(vec![(x + 15, y), (x + 24, y)], c.stroke_width(2)))),
                }
                .map_err(perr)?;
                outer
                    .draw(&Text::new(label.clone(), (x + 30, y - 7), text.clone()))
                    .map_err(perr)?;
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn thinning_bounds_the_points_and_keeps_the_last() {
        let pts: Vec<(f64, f64)> = (0..10_001).map(|i| (i as f64, 0.0)).collect();
        let t = thinned(&pts);
        assert!(t.len() <= MAX_POINTS + 1);
        assert_eq!(t.last(), Some(&(10_000.0, 0.0)));
    }

    #[test]
    fn parsers_take_datasheet_units_and_refuse_bad_values() {
        assert!((sonic_conductance("0.15dm3/(s*bar)").unwrap() - 0.15e-8).abs() < 1e-20);
        assert!((volume_m3("10L").unwrap() - 0.01).abs() < 1e-15);
        assert!(volume_m3("0L").unwrap_err().contains("positive"));
        assert!(critical_ratio("1.2").unwrap_err().contains("[0, 1)"));
        assert_eq!(critical_ratio("0.3").unwrap(), 0.3);
    }
}
