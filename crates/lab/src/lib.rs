//! Experiments on a system: run one mechanism at one working point, compare mechanisms, sweep
//! working points, and compute the paper's indicators (main-text Table 1) from the run.
//!
//! This is the layer between the engine and the command line. A simulated run is turned into
//! the same [`airloop_analysis::Record`] a measured log becomes, so simulated and measured
//! indicators come from the same code.
//!
//! ```
//! use airloop_control::Mechanism;
//! use airloop_lab::{Experiment, run};
//! let system = airloop_lab::reference_system();
//! let exp = Experiment::from_system(&system, Mechanism::Iear);
//! let r = run(&system, &exp).unwrap();
//! assert!(r.row.steady && r.row.frequency_hz > 0.3);
//! ```

pub mod design;
mod experiment;
pub mod study;
mod sweep;

pub use experiment::{
    Experiment, LabError, ResultRow, RowContent, RunResult, mechanisms_of, record_from_trace, reference_system, run,
    run_late_record, run_row,
};
pub use sweep::{DEFAULT_MAX_SWEEP_RUNS, SweepGrid, compare, parallel_map, range_points, sweep};
