//! Hybrid simulation of an air-supply network under a controller.
//!
//! - [`ode`]: integrators with dense output behind the [`ode::Stepper`] trait;
//! - [`plant`]: the network of `airloop-model` as an ODE system with mass and energy
//!   quadratures;
//! - [`sim`]: the loop that interleaves integration with controller actions, in sampled or
//!   event-located mode, stepping onto every valve kink;
//! - [`record`]: the trace, mass account and energy totals a run leaves.

pub mod ode;
pub mod plant;
pub mod record;
pub mod reference;
pub mod sim;

pub use record::{EnergyTotals, MassAccount, Trace};
pub use sim::{IntegratorKind, Mode, Options, Outcome, SimError, StallReport, simulate};
