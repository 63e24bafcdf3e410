//! Controller logic for an air-supply valve island: what to switch, and when.
//!
//! This crate knows nothing of the physics or of the simulator. A controller sees sensor
//! pressures and time and sets valve commands and the pump, so the same code can run on a
//! real valve island (it is `no_std` with `alloc`). The simulator (`airloop-engine`) drives it
//! either at a fixed sample rate or at the exact time a watched [`Condition`] becomes true.
//!
//! All pressures are absolute, in Pa; all times in s.
#![no_std]
extern crate alloc;

use alloc::vec::Vec;

/// A threshold on sensor pressures, true when its [`margin`](Condition::margin) is `>= 0`.
///
/// The engine locates events on the very same `margin` function, so a condition located by
/// the event-mode integrator is guaranteed to hold when the controller evaluates it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Condition {
    /// `p(node) >= p_pa`.
    AtLeast { node: usize, p_pa: f64 },
    /// `p(node) <= p_pa`.
    AtMost { node: usize, p_pa: f64 },
    /// `p(a) - p(b) <= dp_pa`.
    DiffAtMost { a: usize, b: usize, dp_pa: f64 },
}

impl Condition {
    /// Signed distance to the threshold in Pa: `>= 0` when the condition holds.
    #[inline]
    pub fn margin(&self, p_abs_pa: &[f64]) -> f64 {
        match *self {
            Condition::AtLeast { node, p_pa } => p_abs_pa[node] - p_pa,
            Condition::AtMost { node, p_pa } => p_pa - p_abs_pa[node],
            Condition::DiffAtMost { a, b, dp_pa } => dp_pa - (p_abs_pa[a] - p_abs_pa[b]),
        }
    }

    #[inline]
    pub fn holds(&self, p_abs_pa: &[f64]) -> bool {
        self.margin(p_abs_pa) >= 0.0
    }

    /// The sensor nodes this condition reads.
    pub fn nodes(&self) -> (usize, Option<usize>) {
        match *self {
            Condition::AtLeast { node, .. } | Condition::AtMost { node, .. } => (node, None),
            Condition::DiffAtMost { a, b, .. } => (a, Some(b)),
        }
    }
}

/// What a controller commands: each valve energized (open, for the normally closed 2/2
/// valves of the paper) or not, and the pump on or off.
#[derive(Clone, Debug, PartialEq, Eq, Default)]
pub struct Commands {
    pub valves: Vec<bool>,
    pub pump: bool,
}

impl Commands {
    pub fn new(n_valves: usize) -> Self {
        Commands { valves: alloc::vec![false; n_valves], pump: false }
    }

    /// Number of energized valves (each draws `P_valve`).
    pub fn energized(&self) -> usize {
        self.valves.iter().filter(|v| **v).count()
    }
}

/// Why a controller cannot go on: a phase whose conditions cannot be met.
#[derive(Clone, Debug, PartialEq)]
pub struct Stall {
    /// Index of the phase in the cycle.
    pub phase: usize,
    /// The condition that stayed unmet.
    pub unmet: Condition,
    /// When the controller gave up, s.
    pub t_s: f64,
}

/// Progress a controller reports, used by the recorder and the indicators.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct Status {
    /// Completed cycles (a cycle is one pass through all phases).
    pub cycles: u64,
    /// Index of the running phase.
    pub phase: usize,
    /// Set once the controller detected that it cannot complete a phase.
    pub stall: Option<Stall>,
}

/// A real-time controller.
///
/// `update` must not allocate: it runs at every sample (1 kHz by default).
pub trait Controller {
    /// Reads the sensors at time `t_s` and writes the commands. Called once at `t = 0`, then
    /// at every sample (sampled mode) or whenever a watched condition becomes true (event mode).
    fn update(&mut self, t_s: f64, p_abs_pa: &[f64], cmd: &mut Commands);

    /// Appends the conditions whose becoming true would make `update` change its commands.
    /// The event-located engine steps exactly onto the first of them to become true.
    fn watch(&self, out: &mut Vec<Condition>);

    /// Progress and health.
    fn status(&self) -> Status;

    /// Earliest time after `t_s` at which `update` would act on time alone (a timeout, say),
    /// so that event mode does not miss it. `None` if the controller acts on pressures only.
    fn next_deadline(&self, _t_s: f64) -> Option<f64> {
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn margin_sign_tells_whether_condition_holds() {
        let p = [150_000.0, 120_000.0];
        let c = Condition::AtLeast { node: 0, p_pa: 140_000.0 };
        assert_eq!(c.margin(&p), 10_000.0);
        assert!(c.holds(&p));
        let c = Condition::AtMost { node: 1, p_pa: 110_000.0 };
        assert!(!c.holds(&p));
        let c = Condition::DiffAtMost { a: 0, b: 1, dp_pa: 30_000.0 };
        assert!(c.holds(&p));
        assert_eq!(c.margin(&p), 0.0);
    }
}
