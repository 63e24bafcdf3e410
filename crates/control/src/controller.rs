//! The phase controller: phase machine + pump hysteresis + stall detection.

use alloc::vec::Vec;

use crate::error::ControlError;
use crate::mechanism::{Layout, Mechanism, Thresholds};
use crate::phase::{self, Phase, PhaseMachine};
use crate::pump::PumpHysteresis;
use crate::stall::StallConfig;
use crate::{Commands, Condition, Controller, Stall, Status};

/// Slack on time comparisons so that an update called at a deadline computed by
/// [`Controller::next_deadline`] acts on it despite round-off in the engine's clock.
const T_EPS_S: f64 = 1e-9;

/// Runs a cyclic phase list (docs/model.md §8), a [`PumpHysteresis`] (§7) and the stall rule
/// ([`crate::stall`]). Build it from a template ([`from_template`](Self::from_template)) or
/// from any phase list ([`new`](Self::new)).
///
/// A valve is commanded open exactly while a running step of the current phase holds it.
#[derive(Clone, Debug)]
pub struct PhaseController {
    machine: PhaseMachine,
    pump: Option<PumpHysteresis>,
    stall_cfg: StallConfig,
    stall: Option<Stall>,
    started: bool,
    n_nodes: usize,
    n_valves: usize,
}

impl PhaseController {
    /// A controller for a custom phase list over `n_nodes` sensor nodes and `n_valves`
    /// valves, with no pump control and the default [`StallConfig`]. Every valve and node
    /// index, and every threshold, is checked.
    pub fn new(phases: Vec<Phase>, n_nodes: usize, n_valves: usize) -> Result<Self, ControlError> {
        phase::validate(&phases, n_nodes, n_valves)?;
        Ok(PhaseController {
            machine: PhaseMachine::new(phases),
            pump: None,
            stall_cfg: StallConfig::default(),
            stall: None,
            started: false,
            n_nodes,
            n_valves,
        })
    }

    /// The `mechanism` template on `layout`, with the paper's pump hysteresis (120 / 125 kPa
    /// gauge) on `layout.tank` and the default [`StallConfig`]. Node and valve counts are
    /// taken from the layout ([`Layout::n_nodes`], [`Layout::n_valves`]).
    pub fn from_template(mechanism: Mechanism, layout: &Layout, thresholds: &Thresholds) -> Result<Self, ControlError> {
        let phases = mechanism.phases(layout, thresholds)?;
        let c = Self::new(phases, layout.n_nodes(), layout.n_valves())?;
        c.with_pump(Some(PumpHysteresis::paper_default(layout.tank)))
    }

    /// Replaces the pump control (`None`: the pump is always commanded off).
    pub fn with_pump(mut self, pump: Option<PumpHysteresis>) -> Result<Self, ControlError> {
        if let Some(node) = pump.as_ref().map(PumpHysteresis::tank).filter(|&n| n >= self.n_nodes) {
            return Err(ControlError::TankNodeOutOfRange {
                node,
                n_nodes: self.n_nodes,
            });
        }
        self.pump = pump;
        Ok(self)
    }

    /// Replaces the stall thresholds.
    pub fn with_stall(mut self, cfg: StallConfig) -> Result<Self, ControlError> {
        cfg.validate()?;
        self.stall_cfg = cfg;
        Ok(self)
    }

    /// Back to the state before the first update (cycle 0, no stall).
    pub fn reset(&mut self) {
        self.started = false;
        self.stall = None;
        if let Some(p) = &mut self.pump {
            p.reset();
        }
    }

    pub fn phases(&self) -> &[Phase] {
        &self.machine.phases
    }
    /// Sensor nodes the controller reads: `update` needs `p_abs_pa.len() >= n_nodes()`.
    pub fn n_nodes(&self) -> usize {
        self.n_nodes
    }
    /// Valves the controller commands.
    pub fn n_valves(&self) -> usize {
        self.n_valves
    }
    pub fn pump(&self) -> Option<&PumpHysteresis> {
        self.pump.as_ref()
    }
    pub fn stall_config(&self) -> &StallConfig {
        &self.stall_cfg
    }
    /// All-closed commands of the right size, to pass to `update`.
    pub fn commands(&self) -> Commands {
        Commands::new(self.n_valves)
    }

    fn check_stall(&mut self, t_s: f64, p_abs_pa: &[f64]) -> Option<Stall> {
        let m = &mut self.machine;
        let cfg = &self.stall_cfg;
        let phase = m.phase;
        let mut first_unmet: Option<Condition> = None;
        for (a, action) in m.phases[phase].actions.iter().enumerate() {
            let Some(step) = action.steps.get(m.cursor[a]) else {
                continue;
            };
            if first_unmet.is_none() {
                first_unmet = step.closest(p_abs_pa);
            }
            let ck = &mut m.checkpoint[a];
            if t_s >= ck.t_s + cfg.window_s - T_EPS_S {
                let margin = step.margin(p_abs_pa);
                if margin >= ck.margin_pa + cfg.min_progress_pa {
                    ck.t_s = t_s;
                    ck.margin_pa = margin;
                } else if let Some(unmet) = step.closest(p_abs_pa) {
                    return Some(Stall { phase, unmet, t_s });
                }
            }
        }
        if t_s >= m.phase_start_s + cfg.phase_timeout_s - T_EPS_S {
            return first_unmet.map(|unmet| Stall { phase, unmet, t_s });
        }
        None
    }
}

impl Controller for PhaseController {
    fn sizes(&self) -> Option<(usize, usize)> {
        Some((self.n_nodes(), self.n_valves()))
    }

    fn update(&mut self, t_s: f64, p_abs_pa: &[f64], cmd: &mut Commands) {
        cmd.valves.fill(false);
        if self.stall.is_some() {
            cmd.pump = false;
            return;
        }
        if !self.started {
            self.started = true;
            self.machine.start(t_s, p_abs_pa);
        }
        self.machine.advance(t_s, p_abs_pa);
        if let Some(stall) = self.check_stall(t_s, p_abs_pa) {
            self.stall = Some(stall);
            cmd.pump = false;
            return;
        }
        cmd.pump = match &mut self.pump {
            Some(p) => p.update(p_abs_pa),
            None => false,
        };
        // A step can still hold here only if the one-cycle guard stopped `advance`; it is
        // done in spirit, so its valve stays closed.
        for (_, step) in self.machine.running().filter(|(_, s)| !s.is_met(p_abs_pa)) {
            if let Some(v) = cmd.valves.get_mut(step.valve) {
                *v = true;
            }
        }
    }

    /// The conditions of the running steps of the current phase, then the pump's next
    /// switching condition. Nothing once stalled. After a whole cycle completed within one
    /// `update` (a degenerate list whose conditions all hold) the phase conditions are left
    /// out, as they may already hold: event mode then stops cycling rather than spin.
    fn watch(&self, out: &mut Vec<Condition>) {
        if self.stall.is_some() {
            return;
        }
        for (_, step) in self.machine.running().filter(|_| !self.machine.guarded) {
            out.extend_from_slice(&step.until);
        }
        if let Some(p) = &self.pump {
            out.push(p.next_switch());
        }
    }

    fn status(&self) -> Status {
        Status {
            cycles: self.machine.cycles,
            phase: self.machine.phase,
            stall: self.stall.clone(),
            cycle_start_s: self.machine.cycle_start_s,
            phase_start_s: self.machine.phase_start_s,
        }
    }

    /// The next stall check: the earliest end of a running step's progress window, or the
    /// phase timeout. `None` before the first update, once stalled, or with the rule off.
    fn next_deadline(&self, t_s: f64) -> Option<f64> {
        if !self.started || self.stall.is_some() || self.machine.guarded {
            return None;
        }
        let m = &self.machine;
        let windows = m.running().map(|(a, _)| m.checkpoint[a].t_s + self.stall_cfg.window_s);
        let timeout = m.phase_start_s + self.stall_cfg.phase_timeout_s;
        let has_running = m.running().next().is_some();
        windows
            .chain(has_running.then_some(timeout))
            .filter(|d| d.is_finite() && *d > t_s)
            .fold(None, |acc: Option<f64>, d| Some(acc.map_or(d, |a| a.min(d))))
    }
}
