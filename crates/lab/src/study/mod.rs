//! Design studies over a system's parameters: the space they vary ([`space`]) and the
//! batched, parallel evaluation of its points.

pub mod morris;
#[cfg(feature = "optimize")]
pub mod nsga2;
// The wasm build of crates/web has no optimiser (see the `optimize` feature).
#[cfg(feature = "optimize")]
pub mod optimize;
pub mod sobol;
pub mod space;
pub mod uncertainty;

pub use space::{Param, Prior, Space, StudyError};

use std::sync::atomic::{AtomicBool, Ordering};

use airloop_control::Mechanism;

use crate::experiment::{Experiment, ResultRow, run_row};

/// How a study runs each point: which mechanisms (none = the point's own
/// `controller.mechanism`) and what changes from the system's own run options.
#[derive(Clone, Debug, Default)]
pub struct Runs {
    pub mechanisms: Vec<Mechanism>,
    /// Overrides the system's duration, s.
    pub duration_s: Option<f64>,
    /// Only the indicators f, p_tank, N, P, e (and strokes and walk) at about 1.3× the
    /// engine's cost ([`Experiment::core_only`]); the exergy and Figure S1 fields are NaN.
    /// For studies that read nothing else (sensitivity, uncertainty); `optimize` keeps full
    /// rows, since a constraint may name any field and its table is written whole.
    pub core_only: bool,
}

/// The outcome of one point: one row per mechanism of [`Runs`] (in its order), or the reason
/// the point could not run (a system that does not resolve, a stall: the message the CLI
/// gives). A study reports failed points; it never drops them.
pub type PointOutcome = Result<Vec<ResultRow>, String>;

/// Runs every point of `points` in parallel (rayon's pool), in a stable order: the result of
/// point `i` is at `i` whatever the scheduling. When `cancel` becomes true, points not yet
/// started end as `Err("cancelled")`.
pub fn evaluate(space: &Space, points: &[Vec<f64>], runs: &Runs, cancel: &AtomicBool) -> Vec<PointOutcome> {
    evaluate_with(space, points, runs, cancel, &|| {})
}

/// [`evaluate`], calling `tick` after each point that ran (a progress bar).
pub fn evaluate_with(
    space: &Space,
    points: &[Vec<f64>],
    runs: &Runs,
    cancel: &AtomicBool,
    tick: &(dyn Fn() + Sync),
) -> Vec<PointOutcome> {
    evaluate_systems(points, runs, cancel, tick, |x| {
        space.system_at(x).map_err(|e| e.to_string())
    })
}

/// [`evaluate_with`] with the system of a point made by `system_at` (e.g. a calibration's
/// parameters set on a network rather than in its file).
pub fn evaluate_systems<F>(
    points: &[Vec<f64>],
    runs: &Runs,
    cancel: &AtomicBool,
    tick: &(dyn Fn() + Sync),
    system_at: F,
) -> Vec<PointOutcome>
where
    F: Fn(&[f64]) -> Result<airloop_config::System, String> + Sync,
{
    crate::parallel_map(points.len(), |k| {
        if cancel.load(Ordering::Relaxed) {
            return Err("cancelled".into());
        }
        let outcome = system_at(&points[k]).and_then(|system| run_system(&system, runs));
        tick();
        outcome
    })
}

/// One point of a study, on the calling thread.
pub fn evaluate_one(space: &Space, x: &[f64], runs: &Runs) -> PointOutcome {
    run_system(&space.system_at(x).map_err(|e| e.to_string())?, runs)
}

/// The runs of one point's system.
pub fn run_system(system: &airloop_config::System, runs: &Runs) -> PointOutcome {
    let mechanisms = if runs.mechanisms.is_empty() {
        vec![system.controller.mechanism]
    } else {
        runs.mechanisms.clone()
    };
    mechanisms
        .iter()
        .map(|m| {
            let mut exp = Experiment::from_system(system, *m);
            // A study varies the templates' working point; a custom list has its own.
            exp.custom = false;
            if let Some(d) = runs.duration_s {
                exp.options.duration_s = d;
            }
            exp.core_only = runs.core_only;
            run_row(system, &exp).map_err(|e| format!("{m}: {e}"))
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::experiment::run;

    #[test]
    fn a_study_point_equals_the_run_of_its_system_file() {
        let mut s = Space::new(airloop_config::embedded()[0].1, "double_bellows").unwrap();
        s.add("p_high=50kPa..100kPa").unwrap();
        let x = vec![60e3];
        let runs = Runs {
            mechanisms: vec![Mechanism::Dido, Mechanism::Iear],
            duration_s: None,
            core_only: false,
        };
        let rows = evaluate(&s, &[x.clone(), vec![90e3]], &runs, &AtomicBool::new(false));
        let rows = rows[0].as_ref().unwrap();
        let file = airloop_config::parse(&s.toml_at(&x).unwrap(), "point").unwrap();
        for (row, m) in rows.iter().zip([Mechanism::Dido, Mechanism::Iear]) {
            let direct = run(&file, &Experiment::from_system(&file, m)).unwrap().row;
            assert_eq!(row.frequency_hz.to_bits(), direct.frequency_hz.to_bits());
            assert_eq!(
                row.energy_mwh_per_cycle.to_bits(),
                direct.energy_mwh_per_cycle.to_bits()
            );
        }
        let cancelled = evaluate(&s, &[x], &runs, &AtomicBool::new(true));
        assert_eq!(cancelled[0], Err("cancelled".to_string()));
    }
}
