use airloop_config::System;
use airloop_control::Mechanism;
use rayon::prelude::*;

use crate::experiment::{Experiment, LabError, ResultRow, RunResult, run};

/// Runs each mechanism at the working point of `base`, in parallel.
pub fn compare(system: &System, mechanisms: &[Mechanism], base: &Experiment) -> Vec<Result<RunResult, LabError>> {
    mechanisms
        .par_iter()
        .map(|m| {
            run(
                system,
                &Experiment {
                    mechanism: *m,
                    ..base.clone()
                },
            )
        })
        .collect()
}

/// A grid of working points: every mechanism × p_high × Δp (Δp only varies for mechanisms
/// that recirculate; the others run once per p_high).
#[derive(Clone, Debug)]
pub struct SweepGrid {
    pub mechanisms: Vec<Mechanism>,
    /// Gauge, Pa.
    pub p_high_pa: Vec<f64>,
    pub dp_pa: Vec<f64>,
}

impl SweepGrid {
    /// The experiments of the grid, in a stable order.
    pub fn experiments(&self, base: &Experiment) -> Vec<Experiment> {
        let mut out = Vec::new();
        for m in &self.mechanisms {
            for p in &self.p_high_pa {
                let dps: &[f64] = if m.recirculates() {
                    &self.dp_pa
                } else {
                    &self.dp_pa[..self.dp_pa.len().min(1)]
                };
                for dp in dps {
                    out.push(Experiment {
                        mechanism: *m,
                        p_high_pa: *p,
                        dp_pa: *dp,
                        ..base.clone()
                    });
                }
                if dps.is_empty() {
                    out.push(Experiment {
                        mechanism: *m,
                        p_high_pa: *p,
                        ..base.clone()
                    });
                }
            }
        }
        out
    }
}

/// Runs the grid in parallel on the current rayon pool; `progress` is called once per run
/// finished. Results keep the grid's order.
pub fn sweep(
    system: &System,
    grid: &SweepGrid,
    base: &Experiment,
    progress: &(dyn Fn() + Sync),
) -> Vec<Result<ResultRow, LabError>> {
    grid.experiments(base)
        .par_iter()
        .map(|e| {
            let r = run(system, e).map(|r| r.row);
            progress();
            r
        })
        .collect()
}
