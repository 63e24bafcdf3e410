//! The subcommands. Each module holds its clap `Args` and a `run` that only parses, calls the
//! libraries, prints and plots.
//! `fit`, `rig` and `calibrate` go through `airloop-fit` (bench-data fitting, issue 5).

pub mod analyze;
pub mod calibrate;
pub mod compare;
pub mod design;
pub mod drive;
pub mod fit;
pub mod fmu;
pub mod hil;
pub mod merge;
pub mod optimize;
pub mod rig;
pub mod run;
pub mod sensitivity;
pub mod serve;
pub mod show;
pub mod study;
pub mod sweep;
pub mod uncertainty;

pub use analyze::{AnalyzeArgs, StatsArgs};
pub use calibrate::CalibrateArgs;
pub use compare::CompareArgs;
pub use design::DesignArgs;
pub use drive::{DriveArgs, EmulatorArgs};
pub use fit::FitArgs;
pub use fmu::FmuArgs;
pub use hil::HilArgs;
pub use merge::MergeArgs;
pub use optimize::OptimizeArgs;
pub use rig::RigArgs;
pub use run::RunArgs;
pub use sensitivity::SensitivityArgs;
pub use serve::ServeArgs;
pub use show::ShowArgs;
pub use sweep::SweepArgs;
pub use uncertainty::UncertaintyArgs;

use airloop_config::{Program, System};
use airloop_control::{ControlError, Mechanism, ThresholdField, ThresholdRule};
use airloop_engine::{Limits, Mode, SimError};
use airloop_lab::{Experiment, LabError, mechanisms_of};
use clap::{Args, ValueEnum};
use serde::Serialize;

use crate::units::{self, Pressure};

/// An error the user gets to read; `main` prints it and exits with a failure code.
#[derive(Debug, thiserror::Error)]
pub enum CliError {
    #[error("{0}")]
    Msg(String),
    #[error(transparent)]
    Analysis(#[from] airloop_analysis::AnalysisError),
}

impl From<LabError> for CliError {
    fn from(e: LabError) -> Self {
        CliError::Msg(lab_message(&e))
    }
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

/// clap value parser for the mechanism a measured log was recorded under: a template's
/// name (as [`parse_mechanism`] reads it) or `custom`, as a result row labels it.
pub fn parse_mechanism_label(s: &str) -> std::result::Result<String, String> {
    let custom = airloop_config::Program::Custom.label();
    if s.trim().eq_ignore_ascii_case(custom) {
        return Ok(custom.into());
    }
    parse_mechanism(s)
        .map(|m| m.as_str().to_string())
        .map_err(|e| format!("{e}, {custom}"))
}

/// Run settings shared by compare, run and sweep; each defaults to the system's own.
#[derive(Args, Debug, Clone, Default)]
pub struct RunSettings {
    /// Venting threshold p_low, gauge (Pa, kPa, bar), or absolute with `abs` [default: the system's]
    #[arg(long, value_name = "P", value_parser = units::pressure)]
    pub p_low: Option<Pressure>,
    /// Simulated time per run (s, ms, min); indicators average a trailing window (20 s, half a shorter run, widened to the last four cycles of a slow actuator) [default: the system's]
    #[arg(long, value_name = "T", value_parser = units::duration_s)]
    pub duration: Option<f64>,
    /// Act at the exact threshold crossings (event-located) instead of sampling at the system's rate
    #[arg(long)]
    pub events: bool,
    #[command(flatten)]
    pub limits: LimitArgs,
}

/// The engine's bounds on the work of one run (`airloop_engine::Limits`), defaulting to the
/// engine's; a run over one stops with an error that names the flag raising it.
#[derive(Args, Debug, Clone, Default)]
pub struct LimitArgs {
    /// Most integrator steps per simulated second (also bounds the sample rate); a stiffer run stops with an error [default: the file's [simulation] max_steps_per_s, else 1e5]
    #[arg(long, value_name = "N", value_parser = positive_number)]
    pub max_steps_per_s: Option<f64>,
    /// Most controller samples of a sampled run (duration × sample rate), checked before it starts [default: the file's max_control_samples, else 1e9]
    #[arg(long, value_name = "N", value_parser = count)]
    pub max_control_samples: Option<u64>,
    /// Most samples a run keeps in its trace (recorded span × 1 kHz), checked before it starts [default: the file's max_trace_samples, else 5e6]
    #[arg(long, value_name = "N", value_parser = count)]
    pub max_trace_samples: Option<u64>,
}

impl LimitArgs {
    /// The limits given as flags, over `limits` (the file's, which are the engine's defaults
    /// where the file sets none): a flag not given leaves the file's value.
    pub fn apply(&self, limits: &mut Limits) {
        if let Some(v) = self.max_steps_per_s {
            limits.max_steps_per_s = v;
        }
        if let Some(v) = self.max_control_samples {
            limits.max_control_samples = v;
        }
        if let Some(v) = self.max_trace_samples {
            limits.max_record_samples = v;
        }
    }
}

/// The flag of run, compare and sweep that raises each field of the engine's `Limits`.
pub const LIMIT_FLAGS: [(&str, &str); 3] = [
    ("limits.max_steps_per_s", "--max-steps-per-s"),
    ("limits.max_control_samples", "--max-control-samples"),
    ("limits.max_record_samples", "--max-trace-samples"),
];

/// A lab error in the command line's words: an engine limit is named by the flag that
/// raises it ([`LIMIT_FLAGS`]), not by its field.
pub fn lab_message(e: &LabError) -> String {
    match e {
        LabError::Sim(s) => sim_message(s, &LIMIT_FLAGS),
        e => e.to_string(),
    }
}

/// A simulation error with each engine limit named by its flag in `flags` (field, flag).
pub fn sim_message(e: &SimError, flags: &[(&str, &str)]) -> String {
    let flag_of = |field: &str| flags.iter().find(|(f, _)| *f == field).map(|(_, flag)| *flag);
    match e {
        SimError::Limit(l) => match flag_of(l.field) {
            Some(flag) => format!(
                "the run is too large: {}, above the limit {flag} {}; change the input, or raise the limit with {flag} N if the run is meant to be this large",
                l.what,
                units::eng(l.limit)
            ),
            None => e.to_string(),
        },
        SimError::WorkBudget { .. } => match flag_of("limits.max_steps_per_s") {
            Some(flag) => e
                .to_string()
                .replace("the budget limits.max_steps_per_s =", &format!("the budget {flag}"))
                .replace("Raise the limit if", &format!("Raise it with {flag} N if")),
            None => e.to_string(),
        },
        e => e.to_string(),
    }
}

/// clap value parser of a count: a whole number >= 1, also in exponent form (`2e7`).
pub fn count(text: &str) -> std::result::Result<u64, String> {
    let t = text.trim();
    let v: f64 = t
        .parse()
        .map_err(|_| format!("'{t}' is not a number; give a whole number >= 1, e.g. 2e7"))?;
    if !(v >= 1.0 && v.fract() == 0.0 && v <= u64::MAX as f64) {
        return Err(format!("{t} must be a whole number >= 1"));
    }
    Ok(v as u64)
}

/// clap value parser of a positive finite number (`1e6`).
pub fn positive_number(text: &str) -> std::result::Result<f64, String> {
    let t = text.trim();
    let v: f64 = t.parse().map_err(|_| format!("'{t}' is not a number"))?;
    if !(v.is_finite() && v > 0.0) {
        return Err(format!("{t} must be a positive number"));
    }
    Ok(v)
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

/// The experiment of `program` at the system's working point with the user's overrides
/// (`abs` ones converted against the system's atmosphere), checked before any simulation starts.
pub fn experiment_of(
    system: &System,
    program: Program,
    p_high: Option<Pressure>,
    dp_pa: Option<f64>,
    settings: &RunSettings,
) -> Result<Experiment> {
    let mechanism = match program {
        Program::Custom => system.controller.mechanism,
        Program::Template(m) => m,
    };
    let mut exp = Experiment::from_system(system, mechanism);
    exp.custom = program == Program::Custom;
    if let Some(p) = p_high {
        exp.p_high_pa = p.gauge_pa(exp.p_atm_pa);
    }
    if let Some(p) = settings.p_low {
        exp.p_low_pa = p.gauge_pa(exp.p_atm_pa);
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
    settings.limits.apply(&mut exp.options.limits);
    let given = Given {
        p_high: p_high.is_some(),
        p_low: settings.p_low.is_some(),
        dp: dp_pa.is_some(),
    };
    check_experiment(system, &exp, mechanism, given)?;
    exp.fit_window_to_duration();
    Ok(exp)
}

/// Which working-point values came from the command line, so that an error names the flag.
#[derive(Clone, Copy, Debug, Default)]
pub struct Given {
    pub p_high: bool,
    pub p_low: bool,
    pub dp: bool,
}

/// The working point of `exp` checked for `mechanism` by control's one threshold check
/// (`Thresholds::validate`), before any simulation starts. A custom phase list has its own
/// thresholds, so the command line's may not be given for it.
pub fn check_experiment(system: &System, exp: &Experiment, mechanism: Mechanism, given: Given) -> Result<()> {
    if exp.custom {
        if given.p_high || given.p_low || given.dp {
            return Err(format!(
                "system '{}' runs its own phase list ([[controller.phase]]), whose thresholds are in the file; \
                 --p-high, --p-low and --dp apply to the templates only (add --mechanism to run one)",
                system.name
            )
            .into());
        }
        return Ok(());
    }
    exp.thresholds(system)
        .validate(mechanism)
        .map_err(|e| threshold_error(&e, exp, given, &mechanism.as_str().to_ascii_uppercase()).into())
}

fn threshold_error(e: &ControlError, exp: &Experiment, given: Given, mechanism: &str) -> String {
    threshold_message(e, (exp.p_high_pa, exp.p_low_pa, exp.dp_pa), given, mechanism)
}

/// A threshold error in the command line's words: the flag (or the system's key when the
/// value is the system's), gauge kPa, and the rule.
fn threshold_message(e: &ControlError, (p_high, p_low, dp): (f64, f64, f64), given: Given, mechanism: &str) -> String {
    let ControlError::BadThreshold { field, rule, .. } = e else {
        return e.to_string();
    };
    // The order rule is about both: name the one the user gave.
    let order = || {
        let side = |flag: &str, key: &str, given: bool, v: f64| {
            if given {
                format!("{flag} {} kPa", units::kpa(v))
            } else {
                format!("{flag} {} kPa (the system's {key})", units::kpa(v))
            }
        };
        let high = side("--p-high", "p_high", given.p_high, p_high);
        let low = side("--p-low", "p_low", given.p_low, p_low);
        if given.p_high && !given.p_low {
            format!("{high} must be above {low}")
        } else {
            format!("{low} must be below {high}")
        }
    };
    let (flag, from_cli, value) = match field {
        ThresholdField::PHigh => ("--p-high", given.p_high, p_high),
        ThresholdField::PLow => ("--p-low", given.p_low, p_low),
        ThresholdField::Dp => ("--dp", given.dp, dp),
        ThresholdField::DpBufferStall | ThresholdField::PAtm => return e.to_string(),
    };
    let what = if from_cli {
        format!("{flag} {} kPa", units::kpa(value))
    } else {
        format!(
            "the system's {} = {} kPa (change it with {flag})",
            field.key(),
            units::kpa(value)
        )
    };
    let rule = match rule {
        ThresholdRule::Positive => "must be a positive difference".to_string(),
        ThresholdRule::AboveAtmosphere { .. } => {
            "must be above atmosphere (gauge > 0), or venting could never reach it".to_string()
        }
        ThresholdRule::BelowHigh { .. } => return order(),
        ThresholdRule::BelowSpan { span_pa } => format!(
            "must be below p_high − p_low = {} kPa for {mechanism}: recirculation starts from that difference, \
             so it would end at once and {mechanism} would run as DIDO",
            units::kpa(*span_pa)
        ),
    };
    format!("{what}: {rule}")
}

/// The worker threads of a sweep or a study: `--jobs`, else one per core.
pub fn worker_pool(jobs: Option<u16>) -> Result<rayon::ThreadPool> {
    let jobs = jobs
        .map(usize::from)
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    Ok(rayon::ThreadPoolBuilder::new()
        .num_threads(jobs)
        .build()
        .map_err(|e| format!("cannot start {jobs} worker threads: {e}"))?)
}

/// A progress bar of `len` steps on a terminal (`{bar:40} {pos}/{len} ` then `what`), hidden
/// when stderr is not one (a log file gets no bar).
pub fn progress_bar(len: u64, what: &str) -> indicatif::ProgressBar {
    if !std::io::IsTerminal::is_terminal(&std::io::stderr()) {
        return indicatif::ProgressBar::hidden();
    }
    let b = indicatif::ProgressBar::new(len);
    if let Ok(style) = indicatif::ProgressStyle::with_template(&format!("{{bar:40}} {{pos}}/{{len}} {what}")) {
        b.set_style(style);
    }
    b
}

/// A design study's simulated time per run (`--duration`, else the system's), checked
/// before any run: each design is measured over the trailing indicator window, so a shorter
/// run would only spend the study's budget on points that fail.
pub fn study_duration(system: &System, arg: Option<f64>) -> Result<f64> {
    let window_s = Experiment::from_system(system, system.controller.mechanism).window_s;
    let duration_s = arg.unwrap_or(system.simulation.duration_s);
    if duration_s < window_s {
        return Err(format!(
            "{}: a design is measured over the trailing {} s window, so each run must last at least that",
            match arg {
                Some(d) => format!("--duration {} s", units::eng(d)),
                None => format!(
                    "the system's duration {} s (change it with --duration)",
                    units::eng(duration_s)
                ),
            },
            units::eng(window_s)
        )
        .into());
    }
    Ok(duration_s)
}

/// The mechanisms asked for, each checked against what the system's layout supports.
pub fn checked_mechanisms(system: &System, asked: &[Mechanism]) -> Result<Vec<Mechanism>> {
    let supported = mechanisms_of(system);
    if asked.is_empty() {
        return Ok(supported);
    }
    for m in asked {
        system.check_mechanism(*m)?;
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
    print_pretty(&JsonOut { system, results })
}

/// `value` as indented JSON on stdout: a command's `--json` output.
pub fn print_pretty(value: &impl Serialize) -> Result<()> {
    let s = serde_json::to_string_pretty(value).map_err(|e| format!("cannot write JSON: {e}"))?;
    println!("{s}");
    Ok(())
}

/// Upper-case label of a mechanism, as the paper writes it; `custom` (a file's own phase
/// list) stays as it is.
pub fn label(m: &str) -> String {
    if m == Program::Custom.label() {
        return m.to_string();
    }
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
