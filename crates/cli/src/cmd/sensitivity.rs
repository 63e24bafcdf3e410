//! `airloop sensitivity SYSTEM --vary PATH=LO..HI ...`: which parameters drive f, e and the
//! IEAR gain, by Sobol' indices (`airloop_lab::study::sobol`) or Morris screening
//! (`airloop_lab::study::morris`). Every point runs DIDO and IEAR, so the gain Δf, Δe of IEAR
//! against DIDO is an output of the same runs.

use std::path::PathBuf;

use airloop_config::System;
use airloop_control::Mechanism;
use airloop_lab::ResultRow;
use airloop_lab::study::morris::{self, MorrisDesign, Screening};
use airloop_lab::study::sobol::{self, Estimate, SaltelliDesign};
use airloop_lab::study::{PointOutcome, Prior, Space};
use clap::{Args, ValueEnum};
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use serde_json::json;

use super::study::{self, Study, StudyRunArgs, space_of};
use super::{Result, checked_mechanisms};
use crate::plot::{Figure, render};
use crate::units;

const EXAMPLES: &str = "\
Examples:
  airloop sensitivity double_bellows --vary p_high=50kPa..100kPa --vary dp=2kPa..20kPa --vary tank.volume=0.5L..2L --samples 256 --plot sens.svg
  airloop sensitivity double_bellows --method morris --samples 20 --vary solenoid.tau_on=0.05s..0.3s --vary solenoid.tau_off=0.05s..0.3s \\
      --vary valve.C=0.1dm3/(s*bar)..0.3dm3/(s*bar) --vary double_bellows.k=300N/m..500N/m --vary p_high=60kPa..90kPa
  airloop --json sensitivity fabric_finger --vary solenoid.tau_on=normal(0.2s,0.02s) --samples 128 --duration 30s

Paths are those of the system file, with short forms (p_high, tank.volume, solenoid.tau_on);
priors are LO..HI (uniform), normal(MEAN,SD) (Sobol' only) or a|b|c (a choice). Every point
runs DIDO and IEAR; the outputs are f and e of each and the IEAR gain Δf %, Δe % against DIDO.

Sobol': --samples N base samples of a Saltelli design, N·(d + 2) points (a power of two keeps
the scrambled Sobol' sequence balanced); S1 (first order) and ST (total), with 95 % bootstrap
intervals over the base samples (conservative for a quasi-random design).
Morris: --samples r trajectories of d + 1 points on a --levels grid; μ* (importance, output
units per parameter range), μ and σ (nonlinearity or interaction).
A point that fails (a stall, a system that does not resolve) or is not steady is counted,
named and left out: a Sobol' base sample with a failed point is dropped whole.";

/// The method of a sensitivity study.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, ValueEnum)]
pub enum Method {
    #[default]
    Sobol,
    Morris,
}

#[derive(Args, Debug)]
#[command(after_help = EXAMPLES)]
pub struct SensitivityArgs {
    /// System: an embedded name (see `airloop systems`) or a system file
    pub system: String,
    /// A varied parameter: PATH=LO..HI, PATH=normal(MEAN,SD) or PATH=a|b|c (repeat for each)
    #[arg(long = "vary", value_name = "PATH=PRIOR", required = true)]
    pub vary: Vec<String>,
    /// Sobol': base samples N (N·(d+2) points); Morris: trajectories r (r·(d+1) points) [default: 256 | 20]
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u64).range(1..))]
    pub samples: Option<u64>,
    #[arg(long, value_enum, default_value_t)]
    pub method: Method,
    /// Morris grid levels (even)
    #[arg(long, value_name = "N", default_value_t = 4)]
    pub levels: usize,
    /// Seed of the design's scrambling (Sobol') or trajectories (Morris) and of the bootstrap
    #[arg(long, value_name = "N", default_value_t = 1)]
    pub seed: u32,
    /// Bootstrap resamples for the intervals
    #[arg(long, value_name = "N", default_value_t = 500)]
    pub bootstrap: usize,
    #[command(flatten)]
    pub run: StudyRunArgs,
    /// Largest number of runs (points × 2 mechanisms), checked before any starts
    #[arg(long, value_name = "N", default_value_t = 20_000, value_parser = clap::value_parser!(u64).range(1..))]
    pub max_runs: u64,
    /// Bar chart of the indices (ST with S1, or μ*), one panel per output; .svg or .png
    #[arg(long, value_name = "FILE.svg|FILE.png")]
    pub plot: Option<PathBuf>,
}

/// The study mechanisms: DIDO is the reference of the gain.
const MECHANISMS: [Mechanism; 2] = [Mechanism::Dido, Mechanism::Iear];

/// The outputs of a point, from its DIDO and IEAR rows: (name, unit, value).
pub(crate) const OUTPUTS: [(&str, &str); 6] = [
    ("f DIDO", "Hz"),
    ("e DIDO", "mWh/cycle"),
    ("f IEAR", "Hz"),
    ("e IEAR", "mWh/cycle"),
    ("Δf IEAR", "%"),
    ("Δe IEAR", "%"),
];

fn outputs_of(rows: &[ResultRow]) -> [f64; 6] {
    let (d, i) = (&rows[0], &rows[1]);
    [
        d.frequency_hz,
        d.energy_mwh_per_cycle,
        i.frequency_hz,
        i.energy_mwh_per_cycle,
        (i.frequency_hz / d.frequency_hz - 1.0) * 100.0,
        (i.energy_mwh_per_cycle / d.energy_mwh_per_cycle - 1.0) * 100.0,
    ]
}

/// The runs of a sensitivity study of `system`: every point runs DIDO and IEAR.
fn study_of(system: &System, run: StudyRunArgs) -> Study<'_> {
    Study {
        what: "sensitivity",
        noun: "points",
        system,
        mechanisms: &MECHANISMS,
        run,
    }
}

/// A point's values of the outputs, or why it counts as failed.
fn point_values(o: &PointOutcome) -> std::result::Result<[f64; 6], String> {
    let rows = o.as_ref().map_err(Clone::clone)?;
    if let Some(r) = rows.iter().find(|r| !r.steady) {
        return Err(study::unsteady_reason(r));
    }
    let v = outputs_of(rows);
    if let Some(k) = v.iter().position(|x| !x.is_finite()) {
        return Err(format!("{} is not finite", OUTPUTS[k].0));
    }
    Ok(v)
}

/// Failed points grouped by kind ([`study::group_failures`]).
fn failures(values: &[std::result::Result<[f64; 6], String>]) -> Vec<(String, usize, usize)> {
    study::group_failures(
        values
            .iter()
            .enumerate()
            .filter_map(|(i, v)| v.as_ref().err().map(|e| (i, e.as_str()))),
    )
}

pub fn run(args: &SensitivityArgs, json: bool) -> Result<()> {
    let (mut space, system) = space_of(&args.system)?;
    checked_mechanisms(&system, &MECHANISMS)?;
    for spec in &args.vary {
        space.add(spec).map_err(|e| e.to_string())?;
    }
    let d = space.params.len();
    if args.method == Method::Morris
        && let Some(p) = space.params.iter().find(|p| matches!(p.prior, Prior::Normal { .. }))
    {
        return Err(format!(
            "--vary {}: Morris moves on a grid over a bounded range; give {}=LO..HI (normal priors are for --method sobol)",
            p.name, p.name
        )
        .into());
    }
    let samples = args
        .samples
        .unwrap_or(if args.method == Method::Sobol { 256 } else { 20 });
    let samples = usize::try_from(samples).map_err(|_| format!("--samples {samples} is too large"))?;
    let n_points = match args.method {
        Method::Sobol => SaltelliDesign::points_for(d, samples),
        Method::Morris => samples.checked_mul(d + 1),
    };
    let runs_needed = n_points.and_then(|n| n.checked_mul(MECHANISMS.len()));
    study::check_runs(
        runs_needed,
        args.max_runs,
        &format!("{samples} samples, {d} parameters, 2 mechanisms"),
    )?;
    let design = match args.method {
        Method::Sobol => {
            let des = SaltelliDesign::new(d, samples, args.seed)?;
            if !samples.is_power_of_two() {
                eprintln!(
                    "note: --samples {samples} is not a power of two; the Sobol' sequence is balanced at powers of two ({} or {})",
                    samples.next_power_of_two() / 2,
                    samples.next_power_of_two()
                );
            }
            Design::Sobol(des)
        }
        Method::Morris => Design::Morris(MorrisDesign::new(d, samples, args.levels, u64::from(args.seed))?),
    };
    let unit = match &design {
        Design::Sobol(des) => &des.unit,
        Design::Morris(des) => &des.unit,
    };
    let points = sobol::points_at(&space.params, unit)?;
    let ran = study_of(&system, args.run).run_space(&space, &points)?;
    let values: Vec<_> = ran.outcomes.iter().map(point_values).collect();
    let report = Report {
        args,
        system: &system.name,
        space: &space,
        points: &points,
        names: space.params.iter().map(|p| p.name.clone()).collect(),
        failed: failures(&values),
        values,
        duration: ran.duration_s,
        seconds: ran.seconds,
    };
    match &design {
        Design::Sobol(des) => sobol_report(&report, des, samples, json),
        Design::Morris(des) => morris_report(&report, des, samples, json),
    }
}

/// Each output's result, with the output's index in [`OUTPUTS`].
type PerOutput<T> = Vec<(usize, T)>;

/// The design of a study, by its method.
enum Design {
    Sobol(SaltelliDesign),
    Morris(MorrisDesign),
}

/// What the Sobol' and Morris reports share: the study as it ran, its failed points, and the
/// pieces both write (each output's analysis, the bar chart, the JSON's fields, the warning).
struct Report<'a> {
    args: &'a SensitivityArgs,
    system: &'a str,
    space: &'a Space,
    points: &'a [Vec<f64>],
    names: Vec<String>,
    /// Each point's outputs, or why it failed.
    values: Vec<std::result::Result<[f64; 6], String>>,
    /// [`failures`] of `values`.
    failed: Vec<(String, usize, usize)>,
    /// Simulated time per run, s.
    duration: f64,
    /// Wall-clock time of the runs, s.
    seconds: f64,
}

impl Report<'_> {
    fn n_failed(&self) -> usize {
        self.failed.iter().map(|f| f.1).sum()
    }

    fn runs(&self) -> usize {
        self.points.len() * MECHANISMS.len()
    }

    /// `analyze` of each output's values (`None` at a failed point), with the outputs it
    /// fails for as `output: why`; an error naming them all when no output has `what`.
    fn analyze<T, E: std::fmt::Display>(
        &self,
        what: &str,
        analyze: impl Fn(&[Option<f64>]) -> std::result::Result<T, E>,
    ) -> Result<(PerOutput<T>, Vec<String>)> {
        let mut results = Vec::new();
        let mut errors = Vec::new();
        for k in 0..OUTPUTS.len() {
            let column: Vec<Option<f64>> = self.values.iter().map(|v| v.as_ref().ok().map(|v| v[k])).collect();
            match analyze(&column) {
                Ok(r) => results.push((k, r)),
                Err(e) => errors.push(format!("{}: {e}", OUTPUTS[k].0)),
            }
        }
        if results.is_empty() {
            self.warn_failed();
            return Err(format!("no output has {what}: {}", errors.join("; ")).into());
        }
        Ok((results, errors))
    }

    /// The bar chart at `--plot`, when it is given: under `title`, a panel per output of
    /// `results`, its title and series made by `panel`.
    fn plot<T>(
        &self,
        title: String,
        x_desc: &str,
        results: &PerOutput<T>,
        panel: impl Fn(usize, &T) -> (String, Vec<(String, Vec<Estimate>)>),
    ) -> Result<()> {
        if let Some(path) = &self.args.plot {
            let panels = results
                .iter()
                .map(|(k, x)| {
                    let (title, series) = panel(*k, x);
                    BarPanel {
                        title,
                        labels: self.names.clone(),
                        series,
                    }
                })
                .collect();
            let fig = BarFigure {
                title,
                x_desc: x_desc.into(),
                panels,
            };
            render(path, &fig)?;
            eprintln!("wrote {}", path.display());
        }
        Ok(())
    }

    /// The `--json` report: the fields of every method, the method's `own`, each output's
    /// result (`outputs`: the results, the key of a result and its JSON) and the outputs
    /// without (`errors`); then the warning.
    fn print_json<T>(
        &self,
        own: impl IntoIterator<Item = (&'static str, serde_json::Value)>,
        (results, key, result_json): (&PerOutput<T>, &str, impl Fn(&T) -> serde_json::Value),
        errors: &[String],
    ) -> Result<()> {
        let outputs: Vec<_> = results
            .iter()
            .map(|(k, x)| json!({"output": OUTPUTS[*k].0, "unit": OUTPUTS[*k].1, key: result_json(x)}))
            .collect();
        let params: Vec<_> = self
            .space
            .params
            .iter()
            .map(|p| json!({"name": p.name, "path": p.path, "prior": study::prior_text(p)}))
            .collect();
        let failed: Vec<_> = self
            .failed
            .iter()
            .map(|(reason, count, first)| {
                json!({"reason": reason, "points": count, "first_point": first,
                    "at": study::point_json(self.space, &self.points[*first])})
            })
            .collect();
        let common = [
            ("system", json!(self.system)),
            ("seed", json!(self.args.seed)),
            ("bootstrap", json!(self.args.bootstrap)),
            ("ci_level", json!(sobol::CI_LEVEL)),
            ("params", json!(params)),
            ("points", json!(self.points.len())),
            ("runs", json!(self.runs())),
            ("duration_s", json!(self.duration)),
            ("failed_points", json!(self.n_failed())),
            ("failed", json!(failed)),
            ("outputs", json!(outputs)),
            ("output_errors", json!(errors)),
            ("seconds", json!(self.seconds)),
        ];
        let v: serde_json::Map<String, serde_json::Value> =
            common.into_iter().chain(own).map(|(k, x)| (k.to_string(), x)).collect();
        super::print_pretty(&v)?;
        self.warn_failed();
        Ok(())
    }

    /// The text header's account of the runs: `N points × 2 mechanisms = R runs of T s, S s`.
    fn runs_text(&self) -> String {
        format!(
            "{} points × 2 mechanisms = {} runs of {} s, {:.1} s",
            self.points.len(),
            self.runs(),
            units::eng(self.duration),
            self.seconds
        )
    }

    /// The width of a table's parameter column.
    fn name_width(&self) -> usize {
        self.names.iter().map(|n| n.chars().count()).max().unwrap_or(4).max(9)
    }

    /// The text report's end: the outputs without results, then the warning.
    fn print_end(&self, errors: &[String]) {
        for e in errors {
            println!("\n{e}");
        }
        self.warn_failed();
    }

    /// The failed points on stderr, grouped by kind, each kind with a point it failed at.
    fn warn_failed(&self) {
        let n_failed = self.n_failed();
        if n_failed > 0 {
            eprintln!(
                "warning: {n_failed} of {} points failed and are left out{}:",
                self.points.len(),
                if self.args.method == Method::Sobol {
                    " (with the rest of their base samples)"
                } else {
                    " (with the effects that touch them)"
                }
            );
            for (reason, count, first) in &self.failed {
                eprintln!(
                    "  {count} × {reason} (e.g. point {first}: {})",
                    study::point_text(self.space, &self.points[*first])
                );
            }
        }
    }
}

/// An output as a heading names it: `f DIDO [Hz]`.
fn output_heading(k: usize) -> String {
    format!("{} [{}]", OUTPUTS[k].0, OUTPUTS[k].1)
}

/// Sobol' indices S1 and ST of each output, with their bootstrap intervals.
fn sobol_report(r: &Report, des: &SaltelliDesign, samples: usize, json: bool) -> Result<()> {
    let args = r.args;
    let (results, errors) = r.analyze("indices", |column| {
        sobol::analyze(des, column, args.bootstrap, u64::from(args.seed))
    })?;
    r.plot(
        format!(
            "Sobol' indices of {} ({} base samples, 95 % bootstrap)",
            r.system, samples
        ),
        "index",
        &results,
        |k, ix| {
            (
                format!("{} ({})", OUTPUTS[k].0, OUTPUTS[k].1),
                vec![("ST".into(), ix.total.clone()), ("S1".into(), ix.first.clone())],
            )
        },
    )?;
    if json {
        return r.print_json(
            [("method", json!("sobol")), ("samples", json!(samples))],
            (&results, "indices", |ix| json!(ix)),
            &errors,
        );
    }
    let d = r.names.len();
    println!(
        "Sobol' indices of {}: {samples} base samples × ({d} + 2) = {} ({:.0} runs/s); seed {}, 95 % bootstrap intervals ({} resamples)",
        r.system,
        r.runs_text(),
        r.runs() as f64 / r.seconds,
        args.seed,
        args.bootstrap
    );
    let w = r.name_width();
    for (k, ix) in &results {
        println!(
            "\n{}: mean {:.4}, SD {:.4}; {} base samples{}",
            output_heading(*k),
            ix.mean,
            ix.variance.sqrt(),
            ix.used,
            if ix.excluded > 0 {
                format!(" ({} left out: failed points)", ix.excluded)
            } else {
                String::new()
            }
        );
        println!("  {:<w$}  {:<24}  {:<24}", "parameter", "S1 [95 % CI]", "ST [95 % CI]");
        for i in 0..d {
            println!(
                "  {:<w$}  {:<24}  {:<24}",
                r.names[i],
                est(&ix.first[i]),
                est(&ix.total[i])
            );
        }
    }
    r.print_end(&errors);
    Ok(())
}

/// Morris screening of each output: μ*, its bootstrap interval, μ and σ per parameter.
fn morris_report(r: &Report, des: &MorrisDesign, samples: usize, json: bool) -> Result<()> {
    let args = r.args;
    let (results, errors) = r.analyze("screening measures", |column| {
        morris::analyze(des, column, args.bootstrap, u64::from(args.seed))
    })?;
    r.plot(
        format!("Morris screening of {} ({} trajectories)", r.system, samples),
        "elementary effect",
        &results,
        |k, s| {
            let mu_star = s
                .iter()
                .map(|s| Estimate {
                    value: s.mu_star,
                    lo: s.mu_star_lo,
                    hi: s.mu_star_hi,
                })
                .collect();
            let sigma = s
                .iter()
                .map(|s| Estimate {
                    value: s.sigma,
                    lo: f64::NAN,
                    hi: f64::NAN,
                })
                .collect();
            (
                format!("{} (μ* in {} per range)", OUTPUTS[k].0, OUTPUTS[k].1),
                vec![("μ*".into(), mu_star), ("σ".into(), sigma)],
            )
        },
    )?;
    if json {
        let screening = |s: &Vec<Screening>| {
            let per: Vec<_> = r
                .names
                .iter()
                .zip(s)
                .map(|(n, s)| {
                    json!({"param": n, "mu": s.mu, "mu_star": s.mu_star, "mu_star_lo": s.mu_star_lo,
                        "mu_star_hi": s.mu_star_hi, "sigma": s.sigma, "effects": s.effects})
                })
                .collect();
            json!(per)
        };
        return r.print_json(
            [
                ("method", json!("morris")),
                ("trajectories", json!(samples)),
                ("levels", json!(args.levels)),
            ],
            (&results, "screening", screening),
            &errors,
        );
    }
    let d = r.names.len();
    println!(
        "Morris screening of {}: {samples} trajectories × ({d} + 1) = {} ({:.0} runs/s); {} levels, seed {}; effects in output units per parameter range",
        r.system,
        r.runs_text(),
        r.runs() as f64 / r.seconds,
        args.levels,
        args.seed
    );
    let w = r.name_width();
    for (k, s) in &results {
        println!("\n{}:", output_heading(*k));
        println!(
            "  {:<w$}  {:>10}  {:<22}  {:>10}  {:>10}  effects",
            "parameter", "μ*", "μ* 95 % CI", "μ", "σ"
        );
        let mut order: Vec<usize> = (0..d).collect();
        order.sort_by(|&a, &b| s[b].mu_star.total_cmp(&s[a].mu_star));
        for i in order {
            let m = &s[i];
            println!(
                "  {:<w$}  {:>10.4}  {:<22}  {:>10.4}  {:>10.4}  {}",
                r.names[i],
                m.mu_star,
                format!("[{:.4}, {:.4}]", m.mu_star_lo, m.mu_star_hi),
                m.mu,
                m.sigma,
                m.effects
            );
        }
    }
    r.print_end(&errors);
    Ok(())
}

fn est(e: &Estimate) -> String {
    format!("{:.3} [{:.3}, {:.3}]", e.value, e.lo, e.hi)
}

/// One panel of horizontal bars: a group of bars per label (one per series), each with its
/// interval as a whisker (none when NaN).
struct BarPanel {
    title: String,
    labels: Vec<String>,
    series: Vec<(String, Vec<Estimate>)>,
}

/// A tornado-style bar chart: per output a panel, parameters sorted by the first series.
struct BarFigure {
    title: String,
    x_desc: String,
    panels: Vec<BarPanel>,
}

const BAR_COLORS: [RGBColor; 2] = [RGBColor(31, 119, 180), RGBColor(255, 127, 14)];

impl BarFigure {
    fn panel_height(&self) -> u32 {
        let d = self.panels.iter().map(|p| p.labels.len()).max().unwrap_or(1) as u32;
        90 + 34 * d.max(2)
    }
}

impl Figure for BarFigure {
    fn size(&self) -> (u32, u32) {
        (1000, 50 + self.panel_height() * self.panels.len().max(1) as u32)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> std::result::Result<(), String>
    where
        DB::ErrorType: 'static,
    {
        let err = |e: DrawingAreaErrorKind<DB::ErrorType>| e.to_string();
        root.fill(&WHITE).map_err(err)?;
        let titled = root.titled(&self.title, ("sans-serif", 20)).map_err(err)?;
        let n = self.panels.len().max(1);
        for (area, panel) in titled.split_evenly((n, 1)).iter().zip(&self.panels) {
            let d = panel.labels.len();
            let first = &panel.series[0].1;
            let mut order: Vec<usize> = (0..d).collect();
            order.sort_by(|&a, &b| first[b].value.total_cmp(&first[a].value));
            let all = panel.series.iter().flat_map(|(_, e)| e.iter());
            let hi = all
                .clone()
                .flat_map(|e| [e.value, e.hi])
                .filter(|v| v.is_finite())
                .fold(0.0f64, f64::max);
            let lo = all
                .flat_map(|e| [e.value, e.lo])
                .filter(|v| v.is_finite())
                .fold(0.0f64, f64::min);
            let span = (hi - lo).max(1e-9);
            let (x0, x1) = (lo - 0.02 * span, hi + 0.05 * span);
            let mut chart = ChartBuilder::on(area)
                .caption(&panel.title, ("sans-serif", 15))
                .margin(8)
                .margin_left(150)
                .margin_right(110)
                .x_label_area_size(35)
                .y_label_area_size(0)
                .build_cartesian_2d(x0..x1, 0.0..d as f64)
                .map_err(err)?;
            chart
                .configure_mesh()
                .disable_y_mesh()
                .y_labels(0)
                .x_desc(&self.x_desc)
                .label_style(("sans-serif", 13))
                .light_line_style(RGBColor(235, 235, 235))
                .draw()
                .map_err(err)?;
            let k = panel.series.len() as f64;
            let h = 0.8 / k;
            for (row, &i) in order.iter().enumerate() {
                // The largest at the top.
                let top = (d - row) as f64 - 0.1;
                for (s, (_, est)) in panel.series.iter().enumerate() {
                    let e = est[i];
                    let (y1, y0) = (top - s as f64 * h, top - (s as f64 + 1.0) * h);
                    let c = BAR_COLORS[s % BAR_COLORS.len()];
                    if e.value.is_finite() {
                        chart
                            .draw_series(std::iter::once(Rectangle::new([(0.0, y0), (e.value, y1)], c.filled())))
                            .map_err(err)?;
                    }
                    if e.lo.is_finite() && e.hi.is_finite() {
                        let ym = 0.5 * (y0 + y1);
                        let cap = 0.25 * h;
                        for seg in [
                            vec![(e.lo, ym), (e.hi, ym)],
                            vec![(e.lo, ym - cap), (e.lo, ym + cap)],
                            vec![(e.hi, ym - cap), (e.hi, ym + cap)],
                        ] {
                            chart
                                .draw_series(std::iter::once(PathElement::new(seg, BLACK.stroke_width(1))))
                                .map_err(err)?;
                        }
                    }
                }
                let at = chart.backend_coord(&(x0, top - 0.4));
                let style = ("sans-serif", 13)
                    .into_font()
                    .color(&BLACK)
                    .pos(Pos::new(HPos::Right, VPos::Center));
                root.draw(&Text::new(panel.labels[i].clone(), (at.0 - 8, at.1), style))
                    .map_err(err)?;
            }
            let corner = chart.backend_coord(&(x1, d as f64));
            for (s, (name, _)) in panel.series.iter().enumerate() {
                let (x, y) = (corner.0 + 14, corner.1 + 10 + 20 * s as i32);
                let c = BAR_COLORS[s % BAR_COLORS.len()];
                root.draw(&Rectangle::new([(x, y - 6), (x + 18, y + 6)], c.filled()))
                    .map_err(err)?;
                root.draw(&Text::new(
                    name.clone(),
                    (x + 24, y - 7),
                    ("sans-serif", 13).into_font().color(&BLACK),
                ))
                .map_err(err)?;
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_bar_figure_draws_every_parameter_and_series() {
        let e = |v: f64| Estimate {
            value: v,
            lo: v - 0.05,
            hi: v + 0.05,
        };
        let fig = BarFigure {
            title: "t".into(),
            x_desc: "index".into(),
            panels: vec![BarPanel {
                title: "f DIDO (Hz)".into(),
                labels: vec!["p_high".into(), "tank.volume".into()],
                series: vec![("ST".into(), vec![e(0.7), e(0.3)]), ("S1".into(), vec![e(0.6), e(0.2)])],
            }],
        };
        let path = std::env::temp_dir().join(format!("airloop-sens-{}.svg", std::process::id()));
        render(&path, &fig).unwrap();
        let svg = std::fs::read_to_string(&path).unwrap();
        std::fs::remove_file(&path).unwrap();
        for want in ["p_high", "tank.volume", "\nST\n", "\nS1\n"] {
            assert!(svg.contains(want), "{want} missing");
        }
    }

    #[test]
    fn a_sobol_study_of_the_model_runs_and_reports_its_failed_points() {
        // Few points: the plumbing, not the numbers (16 points × 2 runs of the system's 60 s;
        // at 30 s the Double Bellows' IEAR is still in its tank transient, not steady).
        let (mut space, system) = space_of("double_bellows").unwrap();
        space.add("p_high=60kPa..90kPa").unwrap();
        space.add("tank.volume=0.5L..2L").unwrap();
        let des = SaltelliDesign::new(2, 4, 1).unwrap();
        let points = sobol::points_at(&space.params, &des.unit).unwrap();
        let ran = study_of(
            &system,
            StudyRunArgs {
                duration: None,
                jobs: Some(2),
            },
        )
        .run_space(&space, &points)
        .unwrap();
        let values: Vec<_> = ran.outcomes.iter().map(point_values).collect();
        assert!(values.iter().all(|v| v.is_ok()), "{:?}", failures(&values));
        let f: Vec<Option<f64>> = values.iter().map(|v| v.as_ref().ok().map(|v| v[0])).collect();
        let ix = sobol::analyze(&des, &f, 50, 1).unwrap();
        // DIDO's f rises with p_high's range and the tank: both indices are finite numbers.
        assert!(ix.total.iter().all(|e| e.value.is_finite()));
        assert!(ix.mean > 0.2 && ix.mean < 1.0, "{ix:?}");
        let bad = vec![
            Err("iear: not steady (period varies by 41.2 %)".to_string()),
            Ok([1.0; 6]),
            Err("iear: not steady (period varies by 3.5e-1 %)".to_string()),
            Err("dido: stalled".to_string()),
        ];
        assert_eq!(
            failures(&bad),
            vec![
                ("iear: not steady (period varies by 41.2 %)".to_string(), 2, 0),
                ("dido: stalled".to_string(), 1, 3)
            ]
        );
    }
}
