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
    /// What the next `update` does about a [`retune`](PhaseController::retune).
    pending: Pending,
    n_nodes: usize,
    n_valves: usize,
}

/// A working-point change waiting for the next `update`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
enum Pending {
    None,
    /// New thresholds in the same phase list: restart the running steps' progress windows.
    Rebase,
    /// A phase list of another shape: start it at phase 0.
    Restart,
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
            pending: Pending::None,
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

    /// Changes the working point between updates: the `mechanism` template on `layout` at
    /// `thresholds`, checked as [`from_template`](Self::from_template) checks it (the one
    /// check of a working point, [`Thresholds::validate`]) and against this controller's
    /// sensor and valve counts. On an error nothing changes and the controller runs on.
    ///
    /// When it acts (all at the next [`update`](Controller::update); the pump hysteresis
    /// and the stall state are kept either way):
    /// - **the same phase list with other thresholds** (the same mechanism on the same
    ///   layout): the new conditions replace the old ones where the machine stands, so they
    ///   hold for the running steps too. A step whose new condition already holds ends at
    ///   that update (a `p_high` lowered below a filling chamber's pressure closes its inlet
    ///   there); one whose condition moved away runs on to the new value. The stall rule's
    ///   progress window of each running step starts again at that update; the phase
    ///   timeout still counts from the start of the phase.
    /// - **a list of another shape** (another mechanism): the running cycle is abandoned and
    ///   that update starts the new list at its phase 0, as a new cycle. The abandoned
    ///   cycle is not counted: [`Status::cycles`] never goes back.
    ///
    /// A stalled controller stays stalled ([`reset`](Self::reset) it). This call allocates
    /// (it builds the new list); `update` still does not.
    pub fn retune(
        &mut self,
        mechanism: Mechanism,
        layout: &Layout,
        thresholds: &Thresholds,
    ) -> Result<(), ControlError> {
        let phases = mechanism.phases(layout, thresholds)?;
        phase::validate(&phases, self.n_nodes, self.n_valves)?;
        if self.machine.same_shape(&phases) {
            self.machine.phases = phases;
            self.pending = self.pending.max(Pending::Rebase);
        } else {
            let mut m = PhaseMachine::new(phases);
            m.cycles = self.machine.cycles;
            m.cycle_start_s = self.machine.cycle_start_s;
            m.phase_start_s = self.machine.phase_start_s;
            self.machine = m;
            self.pending = Pending::Restart;
        }
        Ok(())
    }

    /// Back to the state before the first update (cycle 0, no stall).
    pub fn reset(&mut self) {
        self.started = false;
        self.pending = Pending::None;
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
            self.pending = Pending::None;
            self.machine.start(t_s, p_abs_pa);
        } else if self.pending == Pending::Restart {
            self.machine.restart(t_s, p_abs_pa);
        }
        self.machine.advance(t_s, p_abs_pa);
        if self.pending == Pending::Rebase {
            self.machine.rebase(t_s, p_abs_pa);
        }
        self.pending = Pending::None;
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{ChamberPorts, gauge_kpa_to_abs_pa as g};

    /// Two chambers (sensors 0, 1), tank 2; inlets 0, 1, outlets 2, 3, link 4.
    fn layout() -> Layout {
        Layout {
            chambers: alloc::vec![
                ChamberPorts {
                    sensor: 0,
                    inlet: 0,
                    outlet: 2,
                    buffer_outlet: None
                },
                ChamberPorts {
                    sensor: 1,
                    inlet: 1,
                    outlet: 3,
                    buffer_outlet: None
                },
            ],
            links: alloc::vec![crate::Link {
                from: 0,
                to: 1,
                valve: 4
            }],
            tank: 2,
            ..Layout::default()
        }
    }

    #[test]
    fn new_thresholds_keep_the_machine_where_it_stands() {
        let th = Thresholds::from_gauge_kpa(75.0, 10.0, 10.0);
        let mut c = PhaseController::from_template(Mechanism::Dido, &layout(), &th).unwrap();
        let mut cmd = c.commands();
        // Phase 0 fills chamber 0; halfway there, the phase and the inlet stay.
        c.update(0.0, &[g(40.0), g(0.0), g(122.0)], &mut cmd);
        assert!(cmd.valves[0]);
        c.retune(Mechanism::Dido, &layout(), &th.with_gauge_pa(50e3, 10e3, 10e3))
            .unwrap();
        c.update(1e-3, &[g(45.0), g(0.0), g(122.0)], &mut cmd);
        assert_eq!((c.status().phase, cmd.valves[0]), (0, true));
        // 50 kPa now ends the step: it would not have at 75.
        c.update(2e-3, &[g(50.0), g(0.0), g(122.0)], &mut cmd);
        assert_eq!(c.status().phase, 1);
        assert!(!cmd.valves[0] && cmd.valves[1]);
    }

    #[test]
    fn a_raised_threshold_restarts_the_progress_window_instead_of_stalling() {
        // Filling at 0.1 kPa/s: over the 3 s window the margin gains 0.3 kPa, above the
        // 0.2 kPa of progress the stall rule asks for. Raising p_high by 10 kPa mid-window
        // drops the margin by 10 kPa: judged against the old checkpoint that is a stall.
        let th = Thresholds::from_gauge_kpa(75.0, 10.0, 10.0);
        let mut c = PhaseController::from_template(Mechanism::Dido, &layout(), &th).unwrap();
        let mut cmd = c.commands();
        for i in 0..8000u32 {
            let t = f64::from(i) * 1e-3;
            if i == 1500 {
                c.retune(Mechanism::Dido, &layout(), &th.with_gauge_pa(85e3, 10e3, 10e3))
                    .unwrap();
            }
            c.update(t, &[g(40.0 + 0.1 * t), g(0.0), g(122.0)], &mut cmd);
        }
        assert_eq!(c.status().stall, None);
        assert!(cmd.valves[0]);
    }

    #[test]
    fn another_mechanism_starts_its_cycle_and_keeps_count_and_pump() {
        let th = Thresholds::from_gauge_kpa(75.0, 10.0, 10.0);
        let mut c = PhaseController::from_template(Mechanism::Dido, &layout(), &th).unwrap();
        let mut cmd = c.commands();
        let full = [g(75.0), g(10.0), g(122.0)];
        let empty = [g(10.0), g(75.0), g(122.0)];
        c.update(0.0, &full, &mut cmd);
        c.update(1e-3, &empty, &mut cmd);
        c.update(2e-3, &full, &mut cmd);
        assert_eq!(c.status().cycles, 1);
        // The tank between the pump's thresholds: the hysteresis keeps it on.
        assert!(cmd.pump);
        c.retune(Mechanism::Iear, &layout(), &th).unwrap();
        assert_eq!(c.phases().len(), 4);
        // Chamber 1 full, chamber 0 empty: IEAR's phase 0 recirculates g1 -> g0 on the link
        // (were the DIDO machine still running, phase 1 would fill chamber 1 instead).
        c.update(3e-3, &empty, &mut cmd);
        let st = c.status();
        assert_eq!((st.cycles, st.phase, st.cycle_start_s), (1, 0, 3e-3));
        assert!(cmd.valves[4] && cmd.pump);
    }

    #[test]
    fn a_refused_working_point_changes_nothing() {
        let th = Thresholds::from_gauge_kpa(75.0, 10.0, 10.0);
        let mut c = PhaseController::from_template(Mechanism::Dido, &layout(), &th).unwrap();
        let before = c.phases().to_vec();
        let e = c
            .retune(Mechanism::Dido, &layout(), &th.with_gauge_pa(5e3, 10e3, 10e3))
            .unwrap_err();
        assert!(matches!(
            e,
            ControlError::BadThreshold {
                field: crate::ThresholdField::PLow,
                ..
            }
        ));
        // A layout naming a valve this controller does not drive.
        let mut wide = layout();
        wide.chambers[0].inlet = 9;
        assert!(matches!(
            c.retune(Mechanism::Dido, &wide, &th),
            Err(ControlError::ValveOutOfRange { valve: 9, .. })
        ));
        assert_eq!(c.phases(), &before[..]);
        assert_eq!(c.pending, Pending::None);
    }
}
