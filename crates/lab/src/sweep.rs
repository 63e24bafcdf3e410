use airloop_config::System;
use airloop_control::Mechanism;
#[cfg(feature = "rayon")]
use rayon::prelude::*;

use crate::experiment::{Experiment, LabError, ResultRow, RunResult, run, run_row};

/// Without rayon (the wasm build) `par_iter` is `iter`: the same runs, one after the other.
#[cfg(not(feature = "rayon"))]
pub(crate) trait Sequential<T> {
    fn par_iter(&self) -> std::slice::Iter<'_, T>;
}
#[cfg(not(feature = "rayon"))]
impl<T> Sequential<T> for [T] {
    fn par_iter(&self) -> std::slice::Iter<'_, T> {
        self.iter()
    }
}

/// The most runs a sweep has unless raised (`airloop sweep --max-runs`; the playground has
/// no way to raise it): a typo in a step (`1Pa` for `1kPa`) should fail loudly instead of
/// queueing a day of runs, or allocating gigabytes for their list.
pub const DEFAULT_MAX_SWEEP_RUNS: usize = 10_000;

/// The points of a sweep axis `LO..HI:STEP` (`range` is its text, for the messages): the
/// step positive, the end not below the start, and at most `max_points`, counted in f64
/// before any list is built. Round-off of `(hi − lo)/step` must not drop the end point the
/// user wrote (the 1e-9); a step of 1e-300 Pa gives 5e304 points, which `as usize` would
/// saturate and `+ 1` wrap to an empty sweep. The axis is `lo + i·step` for `i` below the
/// count.
pub fn range_points(range: &str, lo: f64, hi: f64, step: f64, max_points: usize) -> Result<usize, String> {
    if !(step > 0.0) {
        return Err(format!("range '{range}': the step must be positive"));
    }
    if hi < lo {
        return Err(format!("range '{range}': the end is below the start"));
    }
    let n = ((hi - lo) / step + 1e-9).floor() + 1.0;
    if !(n.is_finite() && n <= max_points as f64) {
        return Err(format!(
            "range '{range}' has {} points (step {} Pa); at most {max_points} are allowed: use a larger step",
            airloop_analysis::eng(n),
            airloop_analysis::eng(step)
        ));
    }
    Ok(n as usize)
}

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
    /// Number of runs of the grid (what [`SweepGrid::experiments`] would allocate), or `None`
    /// when it overflows: computed without building the grid, so a caller can bound it first
    /// (a 9,901 × 9,901 grid used to abort on a 5.1 GB allocation).
    pub fn runs(&self) -> Option<usize> {
        self.mechanisms.iter().try_fold(0usize, |sum, m| {
            let dps = if m.recirculates() {
                self.dp_pa.len()
            } else {
                self.dp_pa.len().min(1)
            };
            sum.checked_add(self.p_high_pa.len().checked_mul(dps.max(1))?)
        })
    }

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

impl SweepGrid {
    /// Which runs of a grid slice `index` of `count` holds (1-based, as `--shard I/N` and a Slurm
    /// array number them): every `count`-th run of the grid's order starting at `index − 1`, so
    /// that each slice gets a like mix of mechanisms and pressures (and cost), the slices never
    /// overlap and together hold every run. `Err` says which of the two numbers is wrong.
    pub fn shard_runs(runs: usize, index: usize, count: usize) -> Result<Vec<usize>, String> {
        if count == 0 {
            return Err(format!("the shard count N = {count} must be at least 1"));
        }
        if index == 0 || index > count {
            return Err(format!(
                "the shard number I = {index} must be between 1 and N = {count} (shards are numbered from 1)"
            ));
        }
        Ok((index - 1..runs).step_by(count).collect())
    }

    /// Runs the experiments of the grid at positions `runs` (grid order, as [`SweepGrid::shard_runs`]
    /// gives them) in parallel on the current rayon pool; results in the order of `runs`.
    pub fn sweep_runs(
        &self,
        system: &System,
        base: &Experiment,
        runs: &[usize],
        progress: &(dyn Fn() + Sync),
    ) -> Vec<Result<ResultRow, LabError>> {
        let all = self.experiments(base);
        parallel_map(runs.len(), |k| {
            let r = run_row(system, &all[runs[k]]);
            progress();
            r
        })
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
    let all = grid.experiments(base);
    parallel_map(all.len(), |k| {
        let r = run_row(system, &all[k]);
        progress();
        r
    })
}

/// `f` at each of `0..n` on the current rayon pool (in turn, in order, without rayon), the
/// results in the order of `0..n`: how a sweep, `sweep_runs` and a study's batch of designs
/// spread their runs over the threads (`compare`'s handful of mechanisms and the optimiser's
/// few local starts are plain `par_iter`s: too few for the order to matter). Two rules,
/// each for a way a 2-thread sweep lost a fifth or more of its speed:
/// - *Each run its own task* (`with_max_len(1)`). rayon splits a range only as far as its
///   threads ask, and a part its owner takes back is not split again: of a 208-run grid whose
///   second half failed at once (EEAR on a system without a buffer), one thread ran the whole
///   first half (127 ms) while the other sat idle after 40 ms.
/// - *In [`spread_order`].* A grid's neighbouring runs cost alike (one mechanism, near
///   pressures), and each thread starts on a contiguous half: in grid order one thread of two
///   ran the 7 DIDO runs of the bench's 14-run sweep and the other the 7 IEAR runs, a sixth
///   costlier, and the last run went to the thread that was idle first. The sweep scaled
///   1.85× where 14 equal runs scale 1.98×.
pub fn parallel_map<T: Send>(n: usize, f: impl Fn(usize) -> T + Sync + Send) -> Vec<T> {
    #[cfg(feature = "rayon")]
    {
        let mut done: Vec<(usize, T)> = spread_order(n).par_iter().with_max_len(1).map(|&k| (k, f(k))).collect();
        done.sort_unstable_by_key(|(k, _)| *k);
        done.into_iter().map(|(_, r)| r).collect()
    }
    #[cfg(not(feature = "rayon"))]
    {
        (0..n).map(f).collect()
    }
}

/// `0..n` in bit-reversed order (of the next power of two, the values from `n` on left out):
/// every half of it, and every half of a half, takes positions from the whole range.
#[cfg_attr(not(feature = "rayon"), allow(dead_code))]
fn spread_order(n: usize) -> Vec<usize> {
    let bits = n.next_power_of_two().trailing_zeros();
    if bits == 0 {
        return (0..n).collect();
    }
    (0..1usize << bits)
        .map(|k| k.reverse_bits() >> (usize::BITS - bits))
        .filter(|&k| k < n)
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The spread order holds each position once, and the halves of it that two threads take
    /// are alike: for runs whose cost climbs along the grid, the halves' costs differ by less
    /// than one and a half of the costliest run (one for an even count), where the grid's own
    /// halves differ by about half the whole (n²/4 of n²/2).
    #[test]
    fn the_spread_order_is_a_permutation_whose_halves_cost_alike() {
        for n in 0..300 {
            let order = spread_order(n);
            let mut sorted = order.clone();
            sorted.sort_unstable();
            assert_eq!(sorted, (0..n).collect::<Vec<_>>(), "{n}");
            if n >= 2 {
                let cost = |k: usize| 1.0 + k as f64;
                let half = |ks: &[usize]| ks.iter().map(|&k| cost(k)).sum::<f64>();
                let (a, b) = order.split_at(n / 2);
                let gap = (half(a) - half(b)).abs();
                let bound = if n % 2 == 0 { 1.0 } else { 1.5 };
                assert!(gap <= bound * cost(n - 1), "{n}: {gap}");
            }
        }
        assert_eq!(spread_order(14), [0, 8, 4, 12, 2, 10, 6, 1, 9, 5, 13, 3, 11, 7]);
        assert_eq!(
            parallel_map(13, |k| k * k),
            (0..13).map(|k| k * k).collect::<Vec<_>>(),
            "results in the order of the positions"
        );
    }

    #[test]
    fn shards_partition_the_grid_and_bad_numbers_are_refused() {
        for runs in [0, 1, 7, 9, 10] {
            for count in 1..=4 {
                let mut all: Vec<usize> = (1..=count)
                    .flat_map(|i| SweepGrid::shard_runs(runs, i, count).unwrap())
                    .collect();
                all.sort_unstable();
                assert_eq!(all, (0..runs).collect::<Vec<_>>(), "{runs} runs in {count} shards");
            }
        }
        assert_eq!(SweepGrid::shard_runs(7, 2, 3).unwrap(), vec![1, 4]);
        assert!(SweepGrid::shard_runs(7, 0, 3).unwrap_err().contains("I = 0"));
        assert!(SweepGrid::shard_runs(7, 4, 3).unwrap_err().contains("I = 4"));
        assert!(SweepGrid::shard_runs(7, 1, 0).unwrap_err().contains("N = 0"));
    }

    #[test]
    fn the_run_count_is_the_length_of_the_grid_and_overflow_is_none() {
        let grid = SweepGrid {
            mechanisms: vec![Mechanism::Dido, Mechanism::Iear],
            p_high_pa: vec![50e3, 60e3, 70e3],
            dp_pa: vec![5e3, 10e3],
        };
        let base = Experiment::from_system(&crate::reference_system(), Mechanism::Dido);
        // DIDO once per p_high, IEAR per p_high × Δp
        assert_eq!(grid.runs(), Some(3 + 3 * 2));
        assert_eq!(grid.runs(), Some(grid.experiments(&base).len()));
        let no_dp = SweepGrid {
            dp_pa: vec![],
            ..grid.clone()
        };
        assert_eq!(no_dp.runs(), Some(no_dp.experiments(&base).len()));
        let huge = SweepGrid {
            mechanisms: vec![Mechanism::Iear],
            p_high_pa: vec![0.0; 1 << 20],
            dp_pa: vec![0.0; 1 << 20],
        };
        assert_eq!(huge.runs(), Some(1 << 40));
    }
}
