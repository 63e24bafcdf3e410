//! Plain-data phase lists (docs/model.md §8, INFERRED) and the machine that steps through them.

use alloc::string::String;
use alloc::vec::Vec;

use crate::Condition;
use crate::error::ControlError;

/// "Hold `valve` open until any of `until` holds."
#[derive(Clone, Debug, PartialEq)]
pub struct Step {
    /// Valve index in [`Commands::valves`](crate::Commands::valves).
    pub valve: usize,
    /// The step ends as soon as any of these holds. Never empty in a validated controller.
    pub until: Vec<Condition>,
}

impl Step {
    /// A step ending on any of `until`.
    pub fn new(valve: usize, until: Vec<Condition>) -> Self {
        Step { valve, until }
    }

    /// A step ending on one condition.
    pub fn until(valve: usize, condition: Condition) -> Self {
        Step {
            valve,
            until: alloc::vec![condition],
        }
    }

    /// True when the step is over: any of its conditions holds.
    #[inline]
    pub fn is_met(&self, p_abs_pa: &[f64]) -> bool {
        self.until.iter().any(|c| c.holds(p_abs_pa))
    }

    /// Distance to the end of the step, Pa: the largest margin of its conditions
    /// (`>= 0` exactly when [`is_met`](Step::is_met)). `-inf` if no condition can be evaluated.
    #[inline]
    pub fn margin(&self, p_abs_pa: &[f64]) -> f64 {
        self.until
            .iter()
            .map(|c| c.margin(p_abs_pa))
            .fold(f64::NEG_INFINITY, f64::max)
    }

    /// The condition closest to holding (the one a stall report names).
    pub fn closest(&self, p_abs_pa: &[f64]) -> Option<Condition> {
        let mut best: Option<(f64, Condition)> = None;
        for c in &self.until {
            let m = c.margin(p_abs_pa);
            match best {
                Some((bm, _)) if m <= bm || m.is_nan() => {}
                _ => best = Some((m, *c)),
            }
        }
        best.map(|(_, c)| c)
    }
}

/// A chain of steps run one after the other (EEAR vents first into the buffer, then to
/// atmosphere). An action with no steps is done at once.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct Action {
    pub steps: Vec<Step>,
}

impl Action {
    /// A one-step action: hold `valve` open until `condition` holds.
    pub fn single(valve: usize, condition: Condition) -> Self {
        Action {
            steps: alloc::vec![Step::until(valve, condition)],
        }
    }

    /// A chain of steps.
    pub fn chain(steps: Vec<Step>) -> Self {
        Action { steps }
    }
}

/// A set of actions run together; the phase ends when all of them are done.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct Phase {
    /// Human-readable name (for logs and reports), e.g. `"inflate g0 / vent g1"`.
    pub label: String,
    pub actions: Vec<Action>,
}

impl Phase {
    pub fn new(label: impl Into<String>, actions: Vec<Action>) -> Self {
        Phase {
            label: label.into(),
            actions,
        }
    }
}

/// Checks every index and threshold of a phase list against the plant's sizes.
pub(crate) fn validate(phases: &[Phase], n_nodes: usize, n_valves: usize) -> Result<(), ControlError> {
    if phases.is_empty() {
        return Err(ControlError::NoPhases);
    }
    for (phase, ph) in phases.iter().enumerate() {
        // An action without steps is done at once; a phase of only such actions would be too.
        if ph.actions.iter().all(|a| a.steps.is_empty()) {
            return Err(ControlError::EmptyPhase { phase });
        }
        for (action, act) in ph.actions.iter().enumerate() {
            for (step, st) in act.steps.iter().enumerate() {
                if st.until.is_empty() {
                    return Err(ControlError::EmptyStep { phase, action, step });
                }
                if st.valve >= n_valves {
                    return Err(ControlError::ValveOutOfRange {
                        phase,
                        action,
                        step,
                        valve: st.valve,
                        n_valves,
                    });
                }
                for c in &st.until {
                    let (a, b) = c.nodes();
                    for node in core::iter::once(a).chain(b) {
                        if node >= n_nodes {
                            return Err(ControlError::NodeOutOfRange {
                                phase,
                                action,
                                step,
                                node,
                                n_nodes,
                            });
                        }
                    }
                    let value = match *c {
                        Condition::AtLeast { p_pa, .. } | Condition::AtMost { p_pa, .. } => p_pa,
                        Condition::DiffAtMost { dp_pa, .. } => dp_pa,
                    };
                    if !value.is_finite() {
                        return Err(ControlError::ThresholdNotFinite {
                            phase,
                            action,
                            step,
                            value,
                        });
                    }
                }
            }
        }
    }
    Ok(())
}

/// When a running step last showed progress: the stall rule compares its margin with this.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Checkpoint {
    pub t_s: f64,
    pub margin_pa: f64,
}

/// Steps through a cyclic phase list. All buffers are sized in [`PhaseMachine::new`], so
/// [`advance`](PhaseMachine::advance) does not allocate.
#[derive(Clone, Debug)]
pub(crate) struct PhaseMachine {
    pub phases: Vec<Phase>,
    pub phase: usize,
    /// Per action of the current phase: index of its running step (`== steps.len()`: done).
    pub cursor: Vec<usize>,
    /// Per action of the current phase: stall checkpoint of its running step.
    pub checkpoint: Vec<Checkpoint>,
    pub cycles: u64,
    pub cycle_start_s: f64,
    pub phase_start_s: f64,
    /// The last `advance` stopped at the one-cycle guard: the current phase's steps were
    /// not evaluated and may already hold.
    pub guarded: bool,
}

impl PhaseMachine {
    pub fn new(phases: Vec<Phase>) -> Self {
        let max_actions = phases.iter().map(|p| p.actions.len()).max().unwrap_or(0);
        PhaseMachine {
            phases,
            phase: 0,
            cursor: alloc::vec![0; max_actions],
            checkpoint: alloc::vec![Checkpoint { t_s: 0.0, margin_pa: 0.0 }; max_actions],
            cycles: 0,
            cycle_start_s: 0.0,
            phase_start_s: 0.0,
            guarded: false,
        }
    }

    /// Restarts at phase 0, cycle 0, at time `t_s`.
    pub fn start(&mut self, t_s: f64, p_abs_pa: &[f64]) {
        self.cycles = 0;
        self.cycle_start_s = t_s;
        self.enter(0, t_s, p_abs_pa);
    }

    /// Starts a new cycle at phase 0 at time `t_s`, keeping the count of completed cycles
    /// (the running one is abandoned, not completed): a host counting cycles from
    /// [`Status::cycles`](crate::Status::cycles) never sees it go back.
    pub fn restart(&mut self, t_s: f64, p_abs_pa: &[f64]) {
        self.cycle_start_s = t_s;
        self.guarded = false;
        self.enter(0, t_s, p_abs_pa);
    }

    /// Whether `phases` differs from the running list in threshold values only: the same
    /// phases, actions and steps, on the same valves, with conditions of the same kinds on the
    /// same nodes. Such a list can replace the running one without moving the machine.
    pub fn same_shape(&self, phases: &[Phase]) -> bool {
        let same_condition = |a: &Condition, b: &Condition| {
            core::mem::discriminant(a) == core::mem::discriminant(b) && a.nodes() == b.nodes()
        };
        let same_step = |a: &Step, b: &Step| {
            a.valve == b.valve
                && a.until.len() == b.until.len()
                && a.until.iter().zip(&b.until).all(|(x, y)| same_condition(x, y))
        };
        let same_action = |a: &Action, b: &Action| {
            a.steps.len() == b.steps.len() && a.steps.iter().zip(&b.steps).all(|(x, y)| same_step(x, y))
        };
        self.phases.len() == phases.len()
            && self.phases.iter().zip(phases).all(|(a, b)| {
                a.actions.len() == b.actions.len() && a.actions.iter().zip(&b.actions).all(|(x, y)| same_action(x, y))
            })
    }

    /// Restarts the stall rule's progress window of every running step at `t_s`, from its
    /// margin now (after its thresholds changed, the old margin says nothing of progress).
    pub fn rebase(&mut self, t_s: f64, p_abs_pa: &[f64]) {
        for (a, action) in self.phases[self.phase].actions.iter().enumerate() {
            if let Some(step) = action.steps.get(self.cursor[a]) {
                self.checkpoint[a] = Checkpoint {
                    t_s,
                    margin_pa: step.margin(p_abs_pa),
                };
            }
        }
    }

    fn enter(&mut self, phase: usize, t_s: f64, p_abs_pa: &[f64]) {
        self.phase = phase;
        self.phase_start_s = t_s;
        for (a, action) in self.phases[phase].actions.iter().enumerate() {
            self.cursor[a] = 0;
            if let Some(step) = action.steps.first() {
                self.checkpoint[a] = Checkpoint {
                    t_s,
                    margin_pa: step.margin(p_abs_pa),
                };
            }
        }
    }

    /// Ends every step whose condition holds, and every phase whose actions are all done,
    /// entering the next phase in the same call. At most one full cycle of phase changes
    /// happens per call, so a list whose conditions all hold cannot spin forever: it moves
    /// on by one cycle per call instead.
    pub fn advance(&mut self, t_s: f64, p_abs_pa: &[f64]) {
        let n_phases = self.phases.len();
        let mut completed = 0;
        self.guarded = false;
        loop {
            let mut all_done = true;
            for (a, action) in self.phases[self.phase].actions.iter().enumerate() {
                let start = self.cursor[a];
                while self.cursor[a] < action.steps.len() && action.steps[self.cursor[a]].is_met(p_abs_pa) {
                    self.cursor[a] += 1;
                }
                if let Some(step) = action.steps.get(self.cursor[a]) {
                    all_done = false;
                    if self.cursor[a] != start {
                        self.checkpoint[a] = Checkpoint {
                            t_s,
                            margin_pa: step.margin(p_abs_pa),
                        };
                    }
                }
            }
            if !all_done {
                return;
            }
            completed += 1;
            let next = (self.phase + 1) % n_phases;
            if next == 0 {
                self.cycles += 1;
                self.cycle_start_s = t_s;
            }
            self.enter(next, t_s, p_abs_pa);
            if completed >= n_phases {
                self.guarded = true;
                return;
            }
        }
    }

    /// The running steps of the current phase, with their action index.
    pub fn running(&self) -> impl Iterator<Item = (usize, &Step)> + '_ {
        self.phases[self.phase]
            .actions
            .iter()
            .enumerate()
            .filter_map(|(a, action)| action.steps.get(self.cursor[a]).map(|s| (a, s)))
    }
}
