//! What `airloop sensitivity` and `airloop uncertainty` share: a system's parameter space,
//! the bound on a study's runs, its --duration and --jobs, running its points (announced, on
//! worker threads, timed), why a run counts as failed, and a point's values as the file would
//! hold them.

use std::sync::atomic::AtomicBool;

use airloop_config::System;
use airloop_control::Mechanism;
use airloop_lab::ResultRow;
use airloop_lab::study::{Param, PointOutcome, Prior, Runs, Space, evaluate_systems};
use clap::Args;
use serde_json::json;

use super::Result;
use crate::{systems, units};

/// The space of SYSTEM (its file's text, or the embedded one's) and the resolved system.
pub(crate) fn space_of(name_or_path: &str) -> Result<(Space, System)> {
    let system = systems::load(name_or_path)?;
    let (text, label) = airloop_config::load_text(name_or_path).map_err(|e| e.to_string())?;
    let space = Space::new(&text, &label).map_err(|e| e.to_string())?;
    Ok((space, system))
}

/// The `--max-runs` bound, checked before any run: `needed` runs (`None`: more than a
/// `usize` counts), `how` says what they are made of.
pub(crate) fn check_runs(needed: Option<usize>, max_runs: u64, how: &str) -> Result<()> {
    if needed.is_none_or(|n| n as u64 > max_runs) {
        return Err(format!(
            "the study needs {} runs ({how}); at most {max_runs} are allowed: use fewer samples or raise the limit with --max-runs N",
            needed.map_or("more than 2^64".into(), |n| n.to_string()),
        )
        .into());
    }
    Ok(())
}

/// How a study runs, as both studies take it.
#[derive(Args, Debug, Clone, Copy)]
pub struct StudyRunArgs {
    /// Simulated time per run (s, ms, min) [default: the system's]
    #[arg(long, value_name = "T", value_parser = units::duration_s)]
    pub duration: Option<f64>,
    /// Worker threads [default: the number of cores]
    #[arg(long, short = 'j', value_name = "N", value_parser = clap::value_parser!(u16).range(1..))]
    pub jobs: Option<u16>,
}

/// A study's runs: every point runs each of `mechanisms`, as `run` says.
pub(crate) struct Study<'a> {
    /// The command, as the announcement names it.
    pub what: &'static str,
    /// What a point is called: `points`, `draws`.
    pub noun: &'static str,
    pub system: &'a System,
    pub mechanisms: &'a [Mechanism],
    pub run: StudyRunArgs,
}

/// The outcomes of a study's points (in their order), the simulated time of a run and the
/// wall-clock seconds the runs took.
pub(crate) struct Ran {
    pub outcomes: Vec<PointOutcome>,
    pub duration_s: f64,
    pub seconds: f64,
}

impl Study<'_> {
    /// Runs `points`, each point's system made by `system_at`, after checking the duration
    /// ([`super::study_duration`]) and announcing the runs on stderr; a progress bar on a
    /// terminal counts the points started.
    pub fn run<F>(&self, points: &[Vec<f64>], system_at: F) -> Result<Ran>
    where
        F: Fn(&[f64]) -> std::result::Result<System, String> + Sync,
    {
        let runs = Runs {
            mechanisms: self.mechanisms.to_vec(),
            duration_s: self.run.duration,
            core_only: true,
        };
        let duration_s = super::study_duration(self.system, self.run.duration)?;
        eprintln!(
            "{} of {}: {} {} × {} mechanisms = {} runs of {} s",
            self.what,
            self.system.name,
            points.len(),
            self.noun,
            self.mechanisms.len(),
            points.len() * self.mechanisms.len(),
            units::eng(duration_s)
        );
        let started = std::time::Instant::now();
        let pool = super::worker_pool(self.run.jobs)?;
        let bar = super::progress_bar(points.len() as u64, "points, {elapsed} elapsed, ~{eta} left");
        let cancel = AtomicBool::new(false);
        let outcomes = pool.install(|| evaluate_systems(points, &runs, &cancel, &|| bar.inc(1), &system_at));
        bar.finish_and_clear();
        Ok(Ran {
            outcomes,
            duration_s,
            seconds: started.elapsed().as_secs_f64(),
        })
    }

    /// [`Study::run`] over the points of `space`.
    pub fn run_space(&self, space: &Space, points: &[Vec<f64>]) -> Result<Ran> {
        self.run(points, |x| space.system_at(x).map_err(|e| e.to_string()))
    }
}

/// Why a run that ended counts as failed: it never reached a steady state.
pub(crate) fn unsteady_reason(row: &ResultRow) -> String {
    format!(
        "{}: not steady ({})",
        row.mechanism,
        row.note.as_deref().unwrap_or("no steady window")
    )
}

/// A prior as the user would write it, in SI.
pub(crate) fn prior_text(p: &Param) -> String {
    match &p.prior {
        Prior::Uniform { lo, hi } => format!("{}..{}", value_text(p, *lo), value_text(p, *hi)),
        Prior::Normal { mean, sd } => format!("normal({}, {sd:e} SI)", value_text(p, *mean)),
        Prior::Choice(o) => o.join("|"),
    }
}

/// `x` as a file could hold it, to 6 significant digits (a design's values carry the
/// sequence's 24 bits, which a reader does not need), in the unit people write it in:
/// pressures in kPa, volumes in L or mL, times in ms below a second; other quantities in SI.
fn value_text(p: &Param, x: f64) -> String {
    use airloop_config::units::Dimension;
    let round6 = |v: f64| {
        if v != 0.0 && v.is_finite() {
            let scale = 10f64.powi(5 - v.abs().log10().floor() as i32);
            (v * scale).round() / scale
        } else {
            v
        }
    };
    let scaled = match p.dimension {
        Some(Dimension::Pressure | Dimension::PressureDifference) => Some((1e3, "kPa")),
        Some(Dimension::Volume) if x.abs() >= 1e-4 => Some((1e-3, "L")),
        Some(Dimension::Volume) => Some((1e-6, "mL")),
        Some(Dimension::Time) if x.abs() < 1.0 => Some((1e-3, "ms")),
        _ => None,
    };
    match scaled {
        Some((per, unit)) => {
            let abs = if p.absolute { " abs" } else { "" };
            format!("{} {unit}{abs}", round6(x / per))
        }
        None if p.dimension.is_some() => p.text(round6(x)).unwrap_or_else(|_| format!("{x}")),
        None => p.text(x).unwrap_or_else(|_| format!("{x}")),
    }
}

/// `name = value, ...` of a point, as the file would hold the values.
pub(crate) fn point_text(space: &Space, x: &[f64]) -> String {
    space
        .params
        .iter()
        .zip(x)
        .map(|(p, &v)| format!("{} = {}", p.name, value_text(p, v)))
        .collect::<Vec<_>>()
        .join(", ")
}

/// `{"name": "value", ...}` of a point, the values as [`point_text`] writes them.
pub(crate) fn point_json(space: &Space, x: &[f64]) -> serde_json::Value {
    let m: serde_json::Map<String, serde_json::Value> = space
        .params
        .iter()
        .zip(x)
        .map(|(p, &v)| (p.name.clone(), json!(value_text(p, v))))
        .collect();
    serde_json::Value::Object(m)
}

/// The kind of a failure: its message with every number replaced by `#`, so that failures
/// that differ only in their values group together.
fn failure_kind(reason: &str) -> String {
    let mut out = String::with_capacity(reason.len());
    let mut in_number = false;
    for c in reason.chars() {
        let numeric = c.is_ascii_digit() || (in_number && (c == '.' || c == 'e' || c == '-'));
        if numeric {
            if !in_number {
                out.push('#');
            }
        } else {
            out.push(c);
        }
        in_number = numeric;
    }
    out
}

/// Failures `(index, message)` grouped by kind ([`failure_kind`]), most frequent first (ties
/// in order of appearance): the first one's message, the count and its index. A study of
/// thousands of runs that fail the same way says so in one line.
pub fn group_failures<'a>(failed: impl IntoIterator<Item = (usize, &'a str)>) -> Vec<(String, usize, usize)> {
    let mut groups: Vec<(String, String, usize, usize)> = Vec::new();
    for (i, reason) in failed {
        let kind = failure_kind(reason);
        match groups.iter_mut().find(|g| g.0 == kind) {
            Some(g) => g.2 += 1,
            None => groups.push((kind, reason.to_string(), 1, i)),
        }
    }
    let mut groups: Vec<(String, usize, usize)> = groups.into_iter().map(|g| (g.1, g.2, g.3)).collect();
    groups.sort_by_key(|g| std::cmp::Reverse(g.1));
    groups
}
