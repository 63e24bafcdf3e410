//! Hybrid simulation of an air-supply network under a controller.
//!
//! - [`ode`]: integrators with dense output behind the [`ode::Stepper`] trait;
//! - [`plant`]: the network of `airloop-model` as an ODE system with mass and energy
//!   quadratures;
//! - [`sim`]: the loop that interleaves integration with controller actions, in sampled or
//!   event-located mode, stepping onto every valve kink;
//! - [`cosim`]: the same loop driven step by step from outside (co-simulation, FMU);
//! - [`record`]: the trace, mass account and energy totals a run leaves;
//! - [`limits`]: the work a run may do (samples to take and keep, steps per simulated second),
//!   and the progress it publishes;
//! - [`diagnose`]: the stiffest passage–node pair, named in numerical failures;
//! - [`reference`](mod@reference): the docs/model.md §14 Double Bellows built in Rust, for tests and benchmarks.
//!
//! ```
//! use airloop_control::Mechanism;
//! use airloop_engine::reference::{controller, double_bellows_s14};
//! use airloop_engine::{Mode, Options, simulate};
//!
//! // 10 s of the §14 Double Bellows under IEAR, the controller acting at the exact
//! // threshold crossings, with a 100 Hz trace.
//! let net = double_bellows_s14();
//! let mut ctl = controller(Mechanism::Iear);
//! let opts = Options { duration_s: 10.0, mode: Mode::EventLocated, record_hz: Some(100.0), ..Options::default() };
//! let out = simulate(&net, &mut ctl, &opts).unwrap();
//! assert!(out.cycles >= 8);
//! // Air is only pumped in or vented out: the books balance to the integration tolerance
//! // (5e-6 at the default rtol = 1e-6; the air mass p·V(p) is not linear in the state).
//! assert!(out.mass.relative_imbalance().abs() < 2e-5);
//! assert_eq!(out.trace.unwrap().len(), 1001);
//! ```

pub mod cosim;
pub mod diagnose;
pub mod limits;
pub mod ode;
pub mod plant;
pub mod record;
pub mod reference;
pub mod sim;

pub use cosim::{Cosim, CosimError, External};
pub use diagnose::Stiffness;
pub use limits::{LimitExceeded, Limits, Progress};
pub use record::{EnergyTotals, MassAccount, Trace};
pub use sim::{
    IntegratorKind, Mode, Options, Outcome, RecordTail, SimError, StallReport, TraceColumns, kept_pressures, simulate,
    simulate_reusing,
};
