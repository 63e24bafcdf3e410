//! The hybrid simulation loop: continuous pressures between discrete controller actions.
//!
//! Two ways to drive the controller (docs/model.md §8):
//! - [`Mode::Sampled`]: at a fixed rate (1 kHz by default, as the paper's dSPACE). Steps are
//!   not cut at every sample: each accepted step is scanned sample by sample through the
//!   dense output, and the controller's reaction is taken at the first sample where its
//!   commands change. There the step is truncated and the integrator restarted. A sample at
//!   which the controller could not act (no watched condition holds, its next deadline is
//!   ahead) is not passed to it (`Quiet` in this file): the same run, without 95 % of the
//!   updates. Where the dense output's bounds show that no watched condition can hold in a
//!   step ([`Stepper::enclosure`]), its samples before the deadline are not even
//!   interpolated.
//! - [`Mode::EventLocated`]: the controller acts at the exact time a watched condition becomes
//!   true, located on the dense output to [`EVENT_TIME_TOL_S`].
//!
//! In both, steps end on every valve kink (known in advance from S40/S41) and the method is
//! reset at every command change, so no step ever spans a discontinuity of the right-hand side.

use airloop_control::{Commands, Condition, Controller, Status};
use airloop_model::dynamics::{self, ModelError};
use airloop_model::{InvalidNetwork, Network};
use serde::{Deserialize, Serialize};

use crate::diagnose::{Stiffness, num, stiffest, tail};
use crate::limits::{LimitExceeded, Limits, Progress, StepBudget};
use crate::ode::{Bs23, Dopri5, Rk4Fixed, StepError, Stepper, Tolerances, Work};
use crate::plant::Plant;
use crate::record::{EnergyTotals, MassAccount, NodeMass, Trace};

/// Width to which event mode locates a threshold crossing, s.
pub const EVENT_TIME_TOL_S: f64 = 1e-10;

/// How the controller is driven.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Mode {
    /// At `rate_hz`, commands taking effect at the sample instant.
    Sampled { rate_hz: f64 },
    /// At the exact crossing of each watched condition.
    EventLocated,
}

/// Which integrator to use (see `docs/decisions/integrator.md`).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum IntegratorKind {
    Dopri5,
    Bs23,
    /// Fixed step, no error control (the paper's Simulink setting was 1 ms).
    Rk4Fixed {
        h_s: f64,
    },
}

/// Which columns of the [`Trace`] a run records.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum TraceColumns {
    /// Every column.
    #[default]
    All,
    /// What the indicators read (an `airloop_analysis::Record`): time, pressures (every
    /// node's, or those [`Options::record_pressures`] names and the pumps'; the others' columns
    /// stay empty), valve commands, pump state and power, valve power. Volumes, θ, Γ and the
    /// passage flows stay empty: they cost a volume-model and a flow-law evaluation per
    /// sample, most of a study run's recording.
    Indicators,
    /// [`Indicators`](Self::Indicators) plus what the rest of a result row reads: the node
    /// volumes (Figure S1's V) and the passage flows (the exergy account), the same values at
    /// the same samples as [`All`](Self::All). θ and Γ stay empty.
    Flows,
}

impl TraceColumns {
    /// Whether the commands, the pump state and the valve power are held over a call
    /// ([`Held`]) and the pressures are interpolated column by column.
    fn lean(self) -> bool {
        matches!(self, TraceColumns::Indicators | TraceColumns::Flows)
    }
}

/// A record that begins as late as the cycles allow: with `T` the longest cycle completed so
/// far (leaving out the first, a start-up transient, once there are two), a sample is kept
/// once the end is at most `max(base_s, widen_cycles·T) + extra_cycles·T + slack_s` away; the
/// first kept sample starts the record for good. Before any cycle completes, from
/// `record_from_s` as without a tail. A caller that needs a span it cannot bound by the
/// cycles seen (they may lengthen later) checks the record and runs again without a tail.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RecordTail {
    pub base_s: f64,
    pub widen_cycles: f64,
    pub extra_cycles: f64,
    pub slack_s: f64,
}

impl RecordTail {
    /// Span of the end to record for a longest cycle `t_s`, s.
    pub fn span_s(&self, t_s: f64) -> f64 {
        self.base_s.max(self.widen_cycles * t_s) + self.extra_cycles * t_s + self.slack_s
    }
}

/// Options of a run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Options {
    pub duration_s: f64,
    pub mode: Mode,
    pub integrator: IntegratorKind,
    pub tolerances: Tolerances,
    /// Absolute pressure tolerance, Pa.
    pub atol_pa: f64,
    /// Output rate of the trace; `None` records no trace (memory then stays constant).
    pub record_hz: Option<f64>,
    /// Start of the recorded part, s: indicators need only the trailing window.
    #[serde(default)]
    pub record_from_s: f64,
    /// Keep the time of every cycle boundary (a few bytes per cycle).
    pub keep_cycle_times: bool,
    /// Bounds on the work of the run, checked before it starts and while it runs.
    #[serde(default)]
    pub limits: Limits,
    /// Which columns the trace fills (all by default).
    #[serde(skip)]
    pub trace_columns: TraceColumns,
    /// The nodes whose pressures a [`TraceColumns::Indicators`] record keeps, besides the
    /// pumps' (its pump power reads them); the other nodes' columns stay empty
    /// ([`kept_pressures`] says which are kept). `None`: every node's. A design study's row reads the tank's pressure and no chamber's, and
    /// interpolating them was a sixth of its recording (docs/decisions/integrator.md). Any other
    /// columns' records need every pressure and refuse a selection.
    #[serde(skip)]
    pub record_pressures: Option<Vec<usize>>,
    /// Lets the record begin later than `record_from_s`, once the cycles show how much of the
    /// end a trailing window needs ([`RecordTail`]). `None`: from `record_from_s`.
    #[serde(skip)]
    pub record_tail: Option<RecordTail>,
    /// Where the run publishes the simulated time it has reached (for a progress bar).
    #[serde(skip)]
    pub progress: Progress,
}

impl Default for Options {
    fn default() -> Self {
        Options {
            duration_s: 60.0,
            mode: Mode::Sampled { rate_hz: 1000.0 },
            integrator: IntegratorKind::Dopri5,
            tolerances: Tolerances::default(),
            atol_pa: 1.0,
            record_hz: None,
            record_from_s: 0.0,
            keep_cycle_times: true,
            limits: Limits::default(),
            trace_columns: TraceColumns::All,
            record_pressures: None,
            record_tail: None,
            progress: Progress::default(),
        }
    }
}

impl Options {
    pub fn validate(&self) -> Result<(), SimError> {
        let bad = |field: &str, value: f64, allowed: &str| {
            Err(SimError::Options(format!("{field} = {}: {allowed}", num(value))))
        };
        if !(self.duration_s.is_finite() && self.duration_s > 0.0) {
            return bad("duration", self.duration_s, "must be a positive number of seconds");
        }
        if let Mode::Sampled { rate_hz } = self.mode
            && !(rate_hz.is_finite() && rate_hz > 0.0)
        {
            return bad("sample rate", rate_hz, "must be positive (Hz)");
        }
        if let Some(r) = self.record_hz
            && !(r.is_finite() && r > 0.0)
        {
            return bad("record rate", r, "must be positive (Hz)");
        }
        if let IntegratorKind::Rk4Fixed { h_s } = self.integrator
            && !(h_s.is_finite() && h_s > 0.0)
        {
            return bad("fixed step", h_s, "must be positive (s)");
        }
        let t = &self.tolerances;
        if !(t.rtol > 0.0 && t.rtol < 1.0) {
            return bad("rtol", t.rtol, "must lie in (0, 1)");
        }
        if !(self.atol_pa > 0.0) {
            return bad("atol", self.atol_pa, "must be positive (Pa)");
        }
        // Each bound on its own, so that the message names the one that is wrong (report U5).
        if !(t.h_min_s > 0.0 && t.h_min_s.is_finite()) {
            return bad("h_min", t.h_min_s, "must be positive (s)");
        }
        if !(t.h_max_s > 0.0) {
            return bad("h_max", t.h_max_s, "must be positive (s)");
        }
        if t.h_min_s >= t.h_max_s {
            return Err(SimError::Options(format!(
                "h_min = {} s is not below h_max = {} s",
                num(t.h_min_s),
                num(t.h_max_s)
            )));
        }
        if let Some(chosen) = &self.record_pressures
            && self.trace_columns != TraceColumns::Indicators
        {
            return Err(SimError::Options(format!(
                "record_pressures = {chosen:?}: a choice of nodes applies to an indicators record \
                 (trace_columns = Indicators), not to {:?}, whose columns read every pressure",
                self.trace_columns
            )));
        }
        self.limits.validate().map_err(SimError::Options)?;
        self.limits.check(self).map_err(SimError::Limit)
    }
}

/// A controller phase that could not complete, with the pressures at that time.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct StallReport {
    pub phase: usize,
    #[serde(skip)]
    pub unmet: Condition,
    /// The unmet condition in words, gauge kPa.
    pub unmet_text: String,
    pub t_s: f64,
    /// Gauge pressure of every node then, kPa.
    pub pressures_gauge_kpa: Vec<(String, f64)>,
}

/// Everything a run produced.
#[derive(Clone, Debug, Serialize)]
pub struct Outcome {
    pub t_end_s: f64,
    /// Absolute pressure of each node at the end, Pa.
    pub final_p_abs_pa: Vec<f64>,
    pub mass: MassAccount,
    pub energy: EnergyTotals,
    /// Times at which a cycle ended and the next began, s.
    pub cycle_ends_s: Vec<f64>,
    pub cycles: u64,
    #[serde(skip)]
    pub status: Status,
    /// Set when the run stopped early because a phase could not complete.
    pub stall: Option<StallReport>,
    pub trace: Option<Trace>,
    pub work: Work,
    /// Controller updates that changed a command.
    pub switches: u64,
    /// Located threshold crossings (event mode).
    pub events: u64,
    /// Evaluations of a fitted flow law outside its fitted domain by the integration (docs/model.md
    /// §5 asks to warn); the record's evaluations at its samples are not counted, so the
    /// count does not depend on which columns are recorded, or from when.
    pub out_of_domain_evaluations: u64,
    /// The passage of the latest such evaluation.
    pub out_of_domain_passage: Option<String>,
    /// The most integrator steps (accepted and rejected) in one simulated second: compare with
    /// `Options::limits.max_steps_per_s`.
    pub peak_steps_per_s: f64,
}

/// Why a run could not be carried out.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    #[error("invalid network: {0}")]
    Network(#[from] InvalidNetwork),
    #[error("invalid options: {0}")]
    Options(String),
    #[error(
        "the controller drives {controller} valves and reads {sensors} sensors, but the network has {valves} valves and {nodes} nodes"
    )]
    Mismatch {
        controller: usize,
        sensors: usize,
        valves: usize,
        nodes: usize,
    },
    #[error(transparent)]
    Model(#[from] ModelError),
    #[error("t = {t_s:.6} s: the integrator's step fell to {} s, below h_min = {} s; the system is too stiff or discontinuous here{}", num(*h_s), num(*h_min_s), tail(stiffest))]
    StepTooSmall {
        t_s: f64,
        h_s: f64,
        h_min_s: f64,
        stiffest: Option<Box<Stiffness>>,
    },
    /// A node's pressure left the physical range during a step (from the integrator's trial
    /// stages, even at the smallest step): the system is stiffer than any step can follow.
    #[error("t = {t_s:.6} s: the pressure of node \"{node}\" became {} Pa (absolute), not a finite positive number, even at the smallest step{}", num(*p_abs_pa), tail(stiffest))]
    Diverged {
        node: String,
        t_s: f64,
        p_abs_pa: f64,
        stiffest: Option<Box<Stiffness>>,
    },
    #[error("t = {t_s:.6} s: the integrator took {steps} steps within {} s of simulated time, above the budget limits.max_steps_per_s = {} per simulated second; the run cannot make progress{}. Raise the limit if the system is meant to be this stiff", num(*span_s), num(*max_steps_per_s), tail(stiffest))]
    WorkBudget {
        t_s: f64,
        steps: u64,
        span_s: f64,
        max_steps_per_s: f64,
        stiffest: Option<Box<Stiffness>>,
    },
    /// A bound known before the run starts (nothing was simulated or allocated).
    #[error("the run is too large: {0}")]
    Limit(LimitExceeded),
    /// The caller stopped the run through its [`Progress::cancellable`] flag.
    #[error("t = {t_s:.6} s: the run was cancelled")]
    Cancelled { t_s: f64 },
}

impl From<StepError<ModelError>> for SimError {
    fn from(e: StepError<ModelError>) -> Self {
        match e {
            StepError::System(m) => SimError::Model(m),
            StepError::StepTooSmall { t, h } => SimError::StepTooSmall {
                t_s: t,
                h_s: h,
                h_min_s: 0.0,
                stiffest: None,
            },
        }
    }
}

/// Samples a run records at `rate` Hz from `record_from_s` to the end (the bound
/// `Limits::check` holds the run to before it starts), so that the trace is allocated once.
fn record_samples(opts: &Options, rate: f64) -> usize {
    let span = opts.duration_s - opts.record_from_s.clamp(0.0, opts.duration_s);
    let bound = opts.limits.max_record_samples as f64;
    ((span * rate).floor() + 2.0).clamp(0.0, bound) as usize
}

/// Simulates `net` under `ctrl`.
pub fn simulate<C: Controller>(net: &Network, ctrl: &mut C, opts: &Options) -> Result<Outcome, SimError> {
    simulate_reusing(net, ctrl, opts, None)
}

/// [`simulate`], recording into the memory of `spare` (a trace an earlier run left, see
/// [`Trace::recycled`]): the same outcome to the bit.
// Inlined into its callers: a compilation of the run loop in the caller's unit ran 3 % faster
// (1.66 against 1.72 ms) than one shared copy, for the engine bench and a study's run alike.
#[inline]
pub fn simulate_reusing<C: Controller>(
    net: &Network,
    ctrl: &mut C,
    opts: &Options,
    spare: Option<Trace>,
) -> Result<Outcome, SimError> {
    net.validate()?;
    opts.validate()?;
    let dim = Plant::state_dim(net);
    match opts.integrator {
        IntegratorKind::Dopri5 => Run::new(net, ctrl, opts, Dopri5::new(dim, opts.tolerances), spare).go(),
        IntegratorKind::Bs23 => Run::new(net, ctrl, opts, Bs23::new(dim, opts.tolerances), spare).go(),
        IntegratorKind::Rk4Fixed { h_s } => Run::new(net, ctrl, opts, Rk4Fixed::new(dim, h_s), spare).go(),
    }
}

pub(crate) struct Run<'a, C, S> {
    pub(crate) net: &'a Network,
    pub(crate) ctrl: &'a mut C,
    pub(crate) opts: &'a Options,
    pub(crate) stepper: S,
    pub(crate) plant: Plant<'a>,
    pub(crate) cmd: Commands,
    pub(crate) applied: Commands,
    pub(crate) last_change_s: Vec<f64>,
    pub(crate) pump_last_change_s: f64,
    pub(crate) energy: EnergyTotals,
    pub(crate) cycles: u64,
    pub(crate) cycle_ends: Vec<f64>,
    pub(crate) stall: Option<StallReport>,
    pub(crate) trace: Option<Trace>,
    pub(crate) next_out: u64,
    pub(crate) ybuf: Vec<f64>,
    /// Pressures of the trace sample being recorded (never `ybuf`, which holds the state the
    /// controller reads).
    pub(crate) rbuf: Vec<f64>,
    /// Pressures of one actuator's chambers, for its bending angle.
    pub(crate) chamber_p: Vec<f64>,
    pub(crate) switches: u64,
    pub(crate) events: u64,
    pub(crate) budget: StepBudget,
    /// Cycles as the controller reports them, for a [`RecordTail`]: when the running one
    /// began, the first period, the longest later one, how many completed, s.
    pub(crate) cycle_began_s: f64,
    pub(crate) first_period_s: f64,
    pub(crate) longest_period_s: f64,
    pub(crate) periods: u64,
    /// The record has kept a sample: a tail no longer moves its start.
    pub(crate) recording: bool,
    /// What a lean record's held columns hold since they last caught up ([`Held`]).
    pub(crate) held: Option<Held>,
    /// Whether the record keeps each node's pressure ([`Options::record_pressures`]).
    pub(crate) kept: Vec<bool>,
}

/// The values a lean record ([`TraceColumns::Indicators`]) holds from sample to sample while
/// the commands stay the same: the valve commands, the pump state, the valve power and, for a
/// pump that is off, its power. Their columns lag behind the time column and catch up (with
/// these values) when one changes, and when the run ends ([`catch_up`]): a step records a
/// few samples, and extending nine columns at each was most of a lean record's cost.
pub(crate) struct Held {
    valves: Vec<bool>,
    pump: bool,
    pump_running: bool,
    valve_w: f64,
}

/// Brings the held columns of `tr` up to its time column.
fn catch_up(tr: &mut Trace, held: &Option<Held>) {
    let Some(h) = held else { return };
    let n = tr.t_s.len();
    for (col, &on) in tr.command.iter_mut().zip(&h.valves) {
        col.resize(n, on);
    }
    tr.pump_on.resize(n, h.pump);
    tr.valve_power_w.resize(n, h.valve_w);
    if !h.pump_running {
        tr.pump_power_w.resize(n, 0.0);
    }
}

impl<'a, C: Controller, S: Stepper> Run<'a, C, S> {
    pub(crate) fn new(net: &'a Network, ctrl: &'a mut C, opts: &'a Options, stepper: S, spare: Option<Trace>) -> Self {
        let nv = net.valves.len();
        Run {
            net,
            ctrl,
            opts,
            stepper,
            plant: Plant::new(net, opts.atol_pa),
            cmd: Commands::new(nv),
            applied: Commands::new(nv),
            last_change_s: vec![0.0; nv],
            pump_last_change_s: 0.0,
            energy: EnergyTotals {
                valve_on_s: vec![0.0; nv],
                ..EnergyTotals::default()
            },
            cycles: 0,
            cycle_ends: Vec::new(),
            stall: None,
            trace: opts.record_hz.map(|r| {
                let samples = record_samples(opts, r);
                let derived = match opts.trace_columns {
                    TraceColumns::All | TraceColumns::Flows => samples,
                    TraceColumns::Indicators => 0,
                };
                spare.unwrap_or_default().recycled(net, samples, derived)
            }),
            next_out: opts
                .record_hz
                .map_or(0, |r| (opts.record_from_s.max(0.0) * r).ceil() as u64),
            ybuf: vec![0.0; Plant::state_dim(net)],
            rbuf: vec![0.0; net.nodes.len()],
            chamber_p: vec![0.0; net.actuators.iter().map(|a| a.chambers.len()).max().unwrap_or(0)],
            switches: 0,
            events: 0,
            budget: StepBudget::new(&opts.limits),
            cycle_began_s: f64::NAN,
            first_period_s: 0.0,
            longest_period_s: 0.0,
            periods: 0,
            recording: false,
            held: None,
            kept: kept_pressures(net, opts),
        }
    }

    fn n(&self) -> usize {
        self.net.nodes.len()
    }

    /// Applies the controller's commands at `t`; `true` if any changed.
    pub(crate) fn apply(&mut self, t: f64) -> bool {
        let mut changed = false;
        for v in 0..self.cmd.valves.len() {
            let on = self.cmd.valves[v];
            if on != self.applied.valves[v] {
                if self.applied.valves[v] {
                    self.energy.valve_on_s[v] += t - self.last_change_s[v];
                }
                self.last_change_s[v] = t;
                self.applied.valves[v] = on;
                self.plant.set_command(v, t, on);
                changed = true;
            }
        }
        if self.cmd.pump != self.applied.pump {
            if self.applied.pump {
                self.energy.pump_on_s += t - self.pump_last_change_s;
            }
            self.pump_last_change_s = t;
            self.applied.pump = self.cmd.pump;
            self.plant.pump_on = self.cmd.pump;
            changed = true;
        }
        if changed {
            self.switches += 1;
        }
        changed
    }

    /// Calls the controller at `t` with the state in `ybuf`; `true` if a command changed.
    pub(crate) fn control(&mut self, t: f64) -> bool {
        let n = self.n();
        self.ctrl.update(t, &self.ybuf[..n], &mut self.cmd);
        let st = self.ctrl.status();
        while self.cycles < st.cycles {
            self.cycles += 1;
            if self.opts.keep_cycle_times {
                self.cycle_ends.push(st.cycle_start_s);
            }
            let period = st.cycle_start_s - self.cycle_began_s;
            if period.is_finite() {
                self.periods += 1;
                if self.periods == 1 {
                    self.first_period_s = period;
                } else {
                    self.longest_period_s = self.longest_period_s.max(period);
                }
            }
        }
        self.cycle_began_s = st.cycle_start_s;
        if let Some(s) = &st.stall
            && self.stall.is_none()
        {
            self.stall = Some(self.stall_report(s.phase, s.unmet, s.t_s));
        }
        self.apply(t)
    }

    fn stall_report(&self, phase: usize, unmet: Condition, t_s: f64) -> StallReport {
        let n = self.n();
        let atm = self.net.air.p_atm_pa;
        let name = |i: usize| self.net.nodes[i].name.clone();
        let unmet_text = match unmet {
            Condition::AtLeast { node, p_pa } => format!("p({}) ≥ {:.1} kPa", name(node), (p_pa - atm) / 1e3),
            Condition::AtMost { node, p_pa } => format!("p({}) ≤ {:.1} kPa", name(node), (p_pa - atm) / 1e3),
            Condition::DiffAtMost { a, b, dp_pa } => {
                format!("p({}) − p({}) ≤ {:.1} kPa", name(a), name(b), dp_pa / 1e3)
            }
        };
        StallReport {
            phase,
            unmet,
            unmet_text,
            t_s,
            pressures_gauge_kpa: (0..n).map(|i| (name(i), (self.ybuf[i] - atm) / 1e3)).collect(),
        }
    }

    /// Records trace samples with times before `t_end` (or up to it, if `inclusive`).
    fn record_until(&mut self, t_end: f64, inclusive: bool) -> Result<(), SimError> {
        let Some(rate) = self.opts.record_hz else { return Ok(()) };
        let due_at = Due::new(self.opts.duration_s, t_end, inclusive);
        let last = due_at.last;
        let due = |k: u64| due_at.holds(k as f64 / rate);
        if !due(self.next_out) {
            return Ok(());
        }
        if !self.recording
            && let Some(tail) = self.opts.record_tail
            && self.periods > 0
        {
            let t_cycle = if self.periods >= 2 {
                self.longest_period_s
            } else {
                self.first_period_s
            };
            let start = self.opts.duration_s - tail.span_s(t_cycle);
            // Samples before the tail's start are passed over, not kept. The first one at or
            // after it (or past this call's end) is near `start·rate`: two tests where it is,
            // where a search from `next_out` would test a dozen samples at every step.
            let guess = (start.min(last) * rate).ceil() as u64;
            self.next_out = first_failing_near(self.next_out, guess, |k| due(k) && (k as f64 / rate) < start);
            if !due(self.next_out) {
                return Ok(());
            }
        }
        self.recording = true;
        let n = self.n();
        let net = self.net;
        let atm = net.air.p_atm_pa;
        let columns = self.opts.trace_columns;
        let lean = columns.lean();
        let Run {
            trace,
            stepper,
            plant,
            applied,
            chamber_p,
            next_out,
            rbuf,
            held,
            kept,
            ..
        } = self;
        let tr = trace.as_mut().expect("trace exists when recording");
        // Held over the samples of this call: commands change only between calls.
        let valve_w = |applied: &Commands| -> f64 {
            net.valves
                .iter()
                .zip(&applied.valves)
                .filter(|(_, on)| **on)
                .fold(0.0, |w, (v, _)| w + v.power_w)
        };
        if lean {
            let same = held.as_ref().is_some_and(|h| {
                h.pump == applied.pump && h.pump_running == plant.pump_on && h.valves == applied.valves
            });
            if !same {
                catch_up(tr, held);
                *held = Some(Held {
                    valves: applied.valves.clone(),
                    pump: applied.pump,
                    pump_running: plant.pump_on,
                    valve_w: valve_w(applied),
                });
            }
            let from = tr.t_s.len();
            let recorded = record_lean(tr, net, &*stepper, plant, &mut rbuf[..n], kept, next_out, rate, due_at);
            if columns == TraceColumns::Flows {
                // After the lean columns, whose first failing sample is not recorded: the
                // samples kept are those a full record keeps.
                // Up to the lean record's failing sample, if any, whose error comes second: a
                // full record meets the samples in order, and its volume error first.
                let derived = record_flows(tr, net, plant, &mut rbuf[..n], from);
                return derived.and(recorded);
            }
            return recorded;
        }
        let valve_w = valve_w(applied);
        let mut result = Ok(());
        // The warning counts the integration's evaluations only.
        let counted = (plant.ws.out_of_domain, plant.ws.out_of_domain_passage);
        while due(*next_out) {
            let t = *next_out as f64 / rate;
            // Only the pressures: the trace records no quadrature.
            let p = &mut rbuf[..n];
            stepper.interpolate(t, p);
            plant.update_gamma(t);
            let ws = &mut plant.ws;
            if let Err(e) = dynamics::volumes(net, t, p, ws) {
                result = Err(e.into());
                break;
            }
            let drive = dynamics::Drive {
                gamma: &plant.gamma,
                pump_on: plant.pump_on,
            };
            dynamics::flows(net, p, &drive, ws);
            tr.t_s.push(t);
            for ((col, vcol), (&pi, &vi)) in tr
                .p_abs_pa
                .iter_mut()
                .zip(tr.volume_m3.iter_mut())
                .zip(p.iter().zip(&ws.volumes))
            {
                col.push(pi);
                vcol.push(vi);
            }
            for (col, act) in tr.theta_rad.iter_mut().zip(&net.actuators) {
                let pa = &mut chamber_p[..act.chambers.len()];
                for (x, &c) in pa.iter_mut().zip(&act.chambers) {
                    *x = p[c];
                }
                col.push(act.model.bending(pa, atm).theta_rad);
            }
            for (col, &g) in tr.gamma.iter_mut().zip(&plant.gamma) {
                col.push(g);
            }
            for (col, &on) in tr.command.iter_mut().zip(&applied.valves) {
                col.push(on);
            }
            for (col, &q) in tr.passage_flow_kg_s.iter_mut().zip(&ws.passage_flow) {
                col.push(q);
            }
            tr.pump_on.push(applied.pump);
            tr.pump_power_w.push(ws.pump_power_w);
            tr.valve_power_w.push(valve_w);
            *next_out += 1;
        }
        (plant.ws.out_of_domain, plant.ws.out_of_domain_passage) = counted;
        result
    }

    fn go(mut self) -> Result<Outcome, SimError> {
        let n = self.n();
        let initial = self.initial_state()?;
        self.control(0.0);
        let y0 = self.ybuf.clone();
        if let Err(e) = self.stepper.reset(&mut self.plant, 0.0, &y0) {
            return Err(self.diagnosed(e.into()));
        }
        let ran = match self.opts.mode {
            Mode::Sampled { rate_hz } => self.run_sampled(rate_hz),
            Mode::EventLocated => self.run_events(),
        };
        ran.map_err(|e| self.diagnosed(e))?;
        let w = self.stepper.work();
        self.budget.finish(w.steps + w.rejected);
        let t_end = self.stepper.t();
        self.record_until(t_end, true)?;
        if let Some(tr) = &mut self.trace {
            catch_up(tr, &self.held);
        }
        let y = self.stepper.y().to_vec();
        let mut energy = EnergyTotals::default();
        self.energy_at(t_end, &y, &mut energy);
        self.energy = energy;
        let mass = self.mass_account(t_end, &y, &initial)?;
        Ok(Outcome {
            t_end_s: t_end,
            final_p_abs_pa: y[..n].to_vec(),
            mass,
            energy: self.energy,
            cycle_ends_s: self.cycle_ends,
            cycles: self.cycles,
            status: self.ctrl.status(),
            stall: self.stall,
            trace: self.trace,
            work: self.stepper.work(),
            switches: self.switches,
            events: self.events,
            out_of_domain_evaluations: self.plant.ws.out_of_domain,
            out_of_domain_passage: self
                .plant
                .ws
                .out_of_domain_passage
                .map(|k| self.net.passages[k].name.clone()),
            peak_steps_per_s: self.budget.peak_per_s,
        })
    }

    /// After each step: publishes progress and holds the run to its step budget.
    #[inline]
    pub(crate) fn after_step(&mut self, t: f64) -> Result<(), SimError> {
        self.opts.progress.publish(t);
        if self.opts.progress.cancelled() {
            return Err(SimError::Cancelled { t_s: t });
        }
        let w = self.stepper.work();
        self.budget
            .check(t, w.steps + w.rejected)
            .map_err(|o| SimError::WorkBudget {
                t_s: t,
                steps: o.steps,
                span_s: o.span_s,
                max_steps_per_s: self.opts.limits.max_steps_per_s,
                stiffest: None,
            })
    }

    /// A numerical failure with the input most likely at fault: the stiffest element at the
    /// last accepted state.
    pub(crate) fn diagnosed(&self, e: SimError) -> SimError {
        // At the last state, or at the initial one if that is already unphysical.
        let here = || {
            let gamma = Some(self.plant.gamma.as_slice());
            stiffest(self.net, self.stepper.t(), self.stepper.y(), gamma)
                .or_else(|| {
                    let p0: Vec<f64> = self.net.nodes.iter().map(|n| n.p0_abs_pa).collect();
                    stiffest(self.net, 0.0, &p0, gamma)
                })
                .map(Box::new)
        };
        match e {
            SimError::StepTooSmall { t_s, h_s, .. } => SimError::StepTooSmall {
                t_s,
                h_s,
                h_min_s: self.opts.tolerances.h_min_s,
                stiffest: here(),
            },
            SimError::Model(ModelError::BadPressure { node, t_s, p_abs_pa }) => SimError::Diverged {
                node,
                t_s,
                p_abs_pa,
                stiffest: here(),
            },
            SimError::WorkBudget {
                t_s,
                steps,
                span_s,
                max_steps_per_s,
                ..
            } => SimError::WorkBudget {
                t_s,
                steps,
                span_s,
                max_steps_per_s,
                stiffest: here(),
            },
            other => other,
        }
    }

    /// Checks the controller against the network and puts the initial pressures in `ybuf`;
    /// returns the air mass of each node then, kg.
    pub(crate) fn initial_state(&mut self) -> Result<Vec<f64>, SimError> {
        let n = self.n();
        if let Some((sensors, valves)) = self.ctrl.sizes()
            && (sensors > n || valves > self.net.valves.len())
        {
            return Err(SimError::Mismatch {
                controller: valves,
                sensors,
                valves: self.net.valves.len(),
                nodes: n,
            });
        }
        // Which columns may take a choice is checked with the other options; which nodes
        // exist, here, with the network.
        if let Some(chosen) = &self.opts.record_pressures
            && let Some(&i) = chosen.iter().find(|&&i| i >= n)
        {
            return Err(SimError::Options(format!(
                "record_pressures = {chosen:?}: node {i} is not one of this network's {n} nodes (0 to {})",
                n.saturating_sub(1)
            )));
        }
        for (i, node) in self.net.nodes.iter().enumerate() {
            self.ybuf[i] = node.p0_abs_pa;
        }
        dynamics::volumes(self.net, 0.0, &self.ybuf[..n], &mut self.plant.ws)?;
        let mut initial = vec![0.0; n];
        dynamics::masses(self.net, &self.ybuf[..n], &self.plant.ws, &mut initial);
        Ok(initial)
    }

    /// The energy books closed at `t` with the state `y` then, into `out` (reusing its
    /// storage: no allocation once `out` has held a run's totals).
    pub(crate) fn energy_at(&self, t: f64, y: &[f64], out: &mut EnergyTotals) {
        // Field by field: a derived `clone_from` would allocate a new vector.
        out.valve_on_s.clone_from(&self.energy.valve_on_s);
        out.pump_on_s = self.energy.pump_on_s;
        for v in 0..self.applied.valves.len() {
            if self.applied.valves[v] {
                out.valve_on_s[v] += t - self.last_change_s[v];
            }
        }
        if self.applied.pump {
            out.pump_on_s += t - self.pump_last_change_s;
        }
        out.valve_energy_j = out
            .valve_on_s
            .iter()
            .zip(&self.net.valves)
            .map(|(s, v)| s * v.power_w)
            .sum();
        out.pump_energy_j = y[self.plant.energy_index()];
    }

    /// The mass account at `t` with the state `y` then, from the `initial` node masses.
    pub(crate) fn mass_account(&mut self, t: f64, y: &[f64], initial: &[f64]) -> Result<MassAccount, SimError> {
        let n = self.n();
        dynamics::volumes(self.net, t, &y[..n], &mut self.plant.ws)?;
        let mut fin = vec![0.0; n];
        dynamics::masses(self.net, &y[..n], &self.plant.ws, &mut fin);
        let np = self.net.pumps.len();
        Ok(MassAccount {
            nodes: (0..n)
                .map(|i| NodeMass {
                    name: self.net.nodes[i].name.clone(),
                    initial_kg: initial[i],
                    final_kg: fin[i],
                    from_atmosphere_kg: y[n + i],
                    to_atmosphere_kg: y[2 * n + i],
                })
                .collect(),
            pumped_kg: y[3 * n..3 * n + np].to_vec(),
        })
    }

    /// Restarts the integrator from the state in `ybuf` at `t`.
    pub(crate) fn restart(&mut self, t: f64) -> Result<(), SimError> {
        let y = std::mem::take(&mut self.ybuf);
        let r = self.stepper.reset(&mut self.plant, t, &y);
        self.ybuf = y;
        Ok(r?)
    }

    fn run_sampled(&mut self, rate_hz: f64) -> Result<(), SimError> {
        let n = self.n();
        let t_end = self.opts.duration_s;
        let mut k: u64 = 1;
        let mut quiet = Quiet::default();
        quiet.refresh(&*self.ctrl, 0.0);
        while self.stepper.t() < t_end && self.stall.is_none() {
            let t0 = self.stepper.t();
            let t_lim = t_end.min(self.plant.next_kink(t0));
            let t1 = self.stepper.step(&mut self.plant, t_lim)?;
            self.after_step(t1)?;
            let mut restarted = false;
            // Samples where the controller is sure to be quiet are passed over, not
            // interpolated (a record interpolates its own samples).
            let mut clear = quiet.clear_over(&self.stepper);
            loop {
                let mut tk = k as f64 / rate_hz;
                if tk > t1 {
                    break;
                }
                if clear && tk < quiet.until_s {
                    let until = quiet.until_s;
                    let due = |j: u64| {
                        let t = j as f64 / rate_hz;
                        t <= t1 && t < until
                    };
                    k = first_failing_near(k, (t1.min(until) * rate_hz) as u64, due);
                    tk = k as f64 / rate_hz;
                    if tk > t1 {
                        break;
                    }
                }
                // The controller reads the pressures only; the whole state is interpolated
                // where the method restarts from it.
                self.stepper.interpolate(tk, &mut self.ybuf[..n]);
                k += 1;
                if quiet.holds(tk, &self.ybuf[..n]) {
                    continue;
                }
                // The trace up to here, before the commands (and Γ) may change.
                self.record_until(tk, false)?;
                let changed = self.control(tk);
                quiet.refresh(&*self.ctrl, tk);
                if changed || self.stall.is_some() {
                    self.stepper.interpolate(tk, &mut self.ybuf);
                    self.restart(tk)?;
                    restarted = true;
                    break;
                }
                clear = quiet.clear_over(&self.stepper);
            }
            if !restarted {
                self.record_until(t1, false)?;
            }
        }
        Ok(())
    }

    fn run_events(&mut self) -> Result<(), SimError> {
        let n = self.n();
        let t_end = self.opts.duration_s;
        let mut watch: Vec<Condition> = Vec::new();
        self.ctrl.watch(&mut watch);
        let mut p_start = vec![0.0; n];
        // The conditions read pressures only: the scan interpolates those.
        let mut yb = vec![0.0; n];
        while self.stepper.t() < t_end && self.stall.is_none() {
            let t0 = self.stepper.t();
            p_start.copy_from_slice(&self.stepper.y()[..n]);
            let deadline = self.ctrl.next_deadline(t0).filter(|d| *d > t0).unwrap_or(f64::INFINITY);
            let t_lim = t_end.min(self.plant.next_kink(t0)).min(deadline);
            let t1 = self.stepper.step(&mut self.plant, t_lim)?;
            self.after_step(t1)?;
            // Earliest crossing among the watched conditions, scanning a few interior points
            // so that a threshold crossed and re-crossed within one step is not missed.
            let mut first: Option<f64> = None;
            for c in &watch {
                // A condition that holds nowhere in the step has no crossing in it: the scan
                // below would find none.
                if c.margin(&p_start) >= 0.0 || cannot_hold(c, &self.stepper) {
                    continue;
                }
                let (mut a, mut ga) = (t0, c.margin(&p_start));
                const SCAN: usize = 4;
                for j in 1..=SCAN {
                    let b = if j == SCAN {
                        t1
                    } else {
                        t0 + (t1 - t0) * j as f64 / SCAN as f64
                    };
                    if first.is_some_and(|f| a >= f) {
                        break;
                    }
                    self.stepper.interpolate(b, &mut yb);
                    let gb = c.margin(&yb[..n]);
                    if gb >= 0.0 {
                        let te = locate(&self.stepper, c, a, ga, b, &mut yb, n);
                        if first.is_none_or(|f| te < f) {
                            first = Some(te);
                        }
                        break;
                    }
                    (a, ga) = (b, gb);
                }
            }
            let act_at = match first {
                Some(te) => {
                    self.events += 1;
                    Some(te)
                }
                None if t1 >= deadline => Some(t1),
                None => None,
            };
            if let Some(te) = act_at {
                self.record_until(te, false)?;
                self.stepper.interpolate(te, &mut self.ybuf);
                self.control(te);
                // Restart even without a change: the step beyond te was computed past a
                // controller action and is discarded.
                self.restart(te)?;
                watch.clear();
                self.ctrl.watch(&mut watch);
            } else {
                self.record_until(t1, false)?;
            }
        }
        Ok(())
    }
}

/// The first `k ≥ from` where `holds` fails, for a `holds` that is true up to some `k` and
/// false after: where `while holds(k) { k += 1 }` stops, in a number of tests logarithmic in
/// the distance (a record's tail passes over tens of thousands of samples).
fn first_failing(from: u64, holds: impl Fn(u64) -> bool) -> u64 {
    if !holds(from) {
        return from;
    }
    // `holds(lo)`; gallop to a failing `hi`, then halve the interval.
    let (mut lo, mut step) = (from, 1u64);
    let mut hi = loop {
        let k = lo.saturating_add(step);
        if k == lo || !holds(k) {
            break k;
        }
        lo = k;
        step = step.saturating_mul(2);
    };
    while hi - lo > 1 {
        let mid = lo + (hi - lo) / 2;
        if holds(mid) {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    hi
}

/// [`first_failing`] from a `guess` near the answer: two tests where the guess is right (the
/// one before holds, it fails), the galloping search from the guess or from `from` where
/// not. The same answer for any guess. (A plain walk from the guess was turned into a
/// 16-wide vector loop, ten times the two tests.)
fn first_failing_near(from: u64, guess: u64, holds: impl Fn(u64) -> bool) -> u64 {
    let k = guess.max(from);
    if k > from && !holds(k - 1) {
        return first_failing(from, holds);
    }
    first_failing(k, holds)
}

/// Which samples a call of [`Run::record_until`] records: those at or before `last` (the
/// call's end, or the run's if that comes first), and only before the call's end `t_end`
/// unless the call is `inclusive`.
#[derive(Clone, Copy, Debug)]
struct Due {
    last: f64,
    t_end: f64,
    inclusive: bool,
}

impl Due {
    fn new(duration_s: f64, t_end: f64, inclusive: bool) -> Due {
        Due {
            last: duration_s.min(t_end),
            t_end,
            inclusive,
        }
    }

    #[inline(always)]
    fn holds(&self, t: f64) -> bool {
        t <= self.last && (self.inclusive || t < self.t_end)
    }

    /// A guess at the first sample at `rate` Hz not due, right unless the division of a
    /// sample's time rounds across `last` or `t_end`: the one after `last` where that is
    /// recorded, else the one at `t_end`. Saturating, for a `last` beyond any sample.
    fn end_guess(&self, rate: f64) -> u64 {
        if self.inclusive || self.last < self.t_end {
            ((self.last * rate).floor() as u64).saturating_add(1)
        } else {
            (self.t_end * rate).ceil() as u64
        }
    }
}

/// The samples of a [`TraceColumns::Indicators`] record from `next_out` on while `due` (at
/// `rate` Hz; [`Due::end_guess`] finds their count with two tests where it is right), for
/// [`Run::record_until`]: the times first, then the pressures of the `kept` nodes column by
/// column ([`Stepper::interpolate_columns`]), then a running pump's power; the columns of the
/// values held over the call ([`Held`]) catch up later. The same values as sample by sample,
/// at a fraction of the work.
#[allow(clippy::too_many_arguments)]
fn record_lean<S: Stepper>(
    tr: &mut Trace,
    net: &Network,
    stepper: &S,
    plant: &mut Plant<'_>,
    buf: &mut [f64],
    kept: &[bool],
    next_out: &mut u64,
    rate: f64,
    due: Due,
) -> Result<(), SimError> {
    let atm = net.air.p_atm_pa;
    let from = tr.t_s.len();
    let first_out = *next_out;
    // The due samples first (two tests where the guess from the call's end is right), then
    // their times in a loop without a test, whose divisions the compiler pairs. `k as f64`
    // by way of i32 or i64, conversions without the longer one of a u64 (the same value).
    let time = |k: u64| (k as i64) as f64 / rate;
    let end = first_failing_near(first_out, due.end_guess(rate), |k| due.holds(time(k)));
    if end <= i32::MAX as u64 {
        tr.t_s
            .extend((first_out as i32..end as i32).map(|k| f64::from(k) / rate));
    } else {
        tr.t_s.extend((first_out..end).map(time));
    }
    // Only the pressures: the trace records no quadrature.
    let n = buf.len();
    stepper.interpolate_columns(&tr.t_s[from..], buf, &mut tr.p_abs_pa[..n], kept);
    // A sample whose pressures (kept or not) are not all finite and positive gets the error
    // the full record gives, where `dynamics::volumes` refuses it; the record ends before it.
    // Where the step's enclosures hold every pressure above 0 and below ∞, no sample can be
    // one, and none is tested: nearly every Dormand–Prince step.
    let mut result = Ok(());
    let mut kept_samples = tr.t_s.len();
    let enclosed = (0..n).all(|i| {
        stepper
            .enclosure(i)
            .is_some_and(|(lo, hi)| lo > 0.0 && hi < f64::INFINITY)
    });
    if !enclosed {
        let mut j = from;
        while let Some(bad) = first_unusable(stepper, &tr.t_s, &tr.p_abs_pa[..n], kept, j, buf) {
            if let Err(e) = dynamics::volumes(net, tr.t_s[bad], buf, &mut plant.ws) {
                result = Err(e.into());
                kept_samples = bad;
                break;
            }
            // `volumes` refuses what `first_unusable` finds, so this is not reached today;
            // were it to accept a sample, the full record would keep it, and so does this.
            j = bad + 1;
        }
    }
    tr.t_s.truncate(kept_samples);
    for col in &mut tr.p_abs_pa[..n] {
        col.truncate(kept_samples);
    }
    if plant.pump_on {
        // As `dynamics::flows` sums it: from 0, pump by pump.
        let w0 = tr.pump_power_w.len();
        tr.pump_power_w.resize(w0 + (kept_samples - from), 0.0);
        let w = &mut tr.pump_power_w[w0..];
        for pump in &net.pumps {
            let p_in = pump.inlet.node().map(|i| &tr.p_abs_pa[i][from..kept_samples]);
            pump.add_power_each(w, p_in, &tr.p_abs_pa[pump.outlet][from..kept_samples], atm);
        }
    }
    *next_out = first_out + (kept_samples - from) as u64;
    result
}

/// The first of the samples at `ts[from..]` at which a node's pressure is not finite and
/// positive (`x·0` is NaN for an infinite or NaN `x`), if any, with every node's pressure
/// there in `p`. Where the record keeps every node's, its columns `cols` are searched and the
/// sample's pressures copied from them; else [`Stepper::interpolate`] gives each sample's
/// (the values the kept columns hold, and those of the nodes not kept). Off the hot path: a
/// step whose enclosures prove its pressures usable (Dormand–Prince's, nearly every step) is
/// not searched.
fn first_unusable<S: Stepper>(
    stepper: &S,
    ts: &[f64],
    cols: &[Vec<f64>],
    kept: &[bool],
    from: usize,
    p: &mut [f64],
) -> Option<usize> {
    let usable = |x: f64| x > 0.0 && x * 0.0 == 0.0;
    if kept.iter().all(|&k| k) {
        let bad = cols
            .iter()
            .filter_map(|c| c[from..].iter().position(|&x| !usable(x)).map(|j| from + j))
            .min()?;
        for (x, col) in p.iter_mut().zip(cols) {
            *x = col[bad];
        }
        return Some(bad);
    }
    (from..ts.len()).find(|&j| {
        stepper.interpolate(ts[j], p);
        !p.iter().all(|&x| usable(x))
    })
}

/// Which nodes' pressures a record of `net` under `opts` keeps ([`Options::record_pressures`]):
/// the chosen ones and the pumps', or every one; a reader of the record asks this rather than
/// deciding it again. An index beyond the network is refused when the run starts.
pub fn kept_pressures(net: &Network, opts: &Options) -> Vec<bool> {
    let n = net.nodes.len();
    let Some(chosen) = &opts.record_pressures else {
        return vec![true; n];
    };
    let mut kept = vec![false; n];
    let pumps = net
        .pumps
        .iter()
        .flat_map(|p| std::iter::once(p.outlet).chain(p.inlet.node()));
    for i in chosen.iter().copied().chain(pumps) {
        if let Some(k) = kept.get_mut(i) {
            *k = true;
        }
    }
    kept
}

/// The volumes and passage flows of a [`TraceColumns::Flows`] record at its samples from
/// `from` on, from their recorded pressures: the evaluations of a full record at the same
/// samples, so the same values.
fn record_flows(
    tr: &mut Trace,
    net: &Network,
    plant: &mut Plant<'_>,
    p: &mut [f64],
    from: usize,
) -> Result<(), SimError> {
    for j in from..tr.t_s.len() {
        let t = tr.t_s[j];
        for (x, col) in p.iter_mut().zip(&tr.p_abs_pa) {
            *x = col[j];
        }
        plant.update_gamma(t);
        dynamics::volumes(net, t, p, &mut plant.ws)?;
        let drive = dynamics::Drive {
            gamma: &plant.gamma,
            pump_on: plant.pump_on,
        };
        dynamics::passage_flows(p, &drive, &mut plant.ws);
        for (col, &v) in tr.volume_m3.iter_mut().zip(&plant.ws.volumes) {
            col.push(v);
        }
        for (col, &q) in tr.passage_flow_kg_s.iter_mut().zip(&plant.ws.passage_flow) {
            col.push(q);
        }
    }
    Ok(())
}

/// Samples at which a sampled controller would do nothing, so that `update` is not called:
/// by the [`Controller`] contract, `update` acts only when one of its [`watch`]ed conditions
/// holds or at its [`next_deadline`]. Between its last update and (a margin before) that
/// deadline, a sample at which no watched condition holds is skipped. A controller that names
/// no deadline is called at every sample (it may act on time alone), so the skip is taken
/// only where a controller has said when its next timed action is. For the phase controller
/// the skip is exact: such an update changes neither its commands nor its state (no step
/// ends, no phase changes, the pump holds, no stall checkpoint is due), and the engine's
/// margins are the ones the controller evaluates.
///
/// [`watch`]: Controller::watch
/// [`next_deadline`]: Controller::next_deadline
#[derive(Default)]
struct Quiet {
    watch: Vec<Condition>,
    /// Samples before this time may be skipped, s.
    until_s: f64,
}

/// How long before a controller's deadline every sample is passed to it again, s: far
/// above the round-off slack a controller allows on its own deadlines (1 ns for the phase
/// controller), far below a sample period.
const QUIET_SLACK_S: f64 = 1e-6;

impl Quiet {
    /// After an update at `t`: what the controller now waits for.
    fn refresh<C: Controller>(&mut self, ctrl: &C, t: f64) {
        self.watch.clear();
        ctrl.watch(&mut self.watch);
        self.until_s = ctrl.next_deadline(t).map_or(f64::NEG_INFINITY, |d| d - QUIET_SLACK_S);
    }

    /// Whether the sample at `t` with pressures `p` can be left out.
    #[inline]
    fn holds(&self, t: f64, p: &[f64]) -> bool {
        t < self.until_s && !self.watch.iter().any(|c| c.holds(p))
    }

    /// Whether no watched condition can hold anywhere in the last step of `st`, by its
    /// [`Stepper::enclosure`]s of the pressures: then [`holds`](Self::holds) is true at every
    /// sample of the step before `until_s`, and those samples need not be interpolated.
    /// Exact: a bound shows a condition false at every value the interpolation can give,
    /// and `margin`'s subtraction has the sign of the exact difference (for `DiffAtMost`,
    /// `fl(p_a − p_b)` is at least `fl(lo_a − hi_b)`, rounding being monotone). A NaN bound
    /// compares false and holds nothing out.
    fn clear_over<S: Stepper>(&self, st: &S) -> bool {
        self.watch.iter().all(|c| cannot_hold(c, st))
    }
}

/// Whether `c` holds nowhere in the last step of `st`, by its enclosures ([`Quiet::clear_over`]
/// says why this is exact).
#[inline(always)]
fn cannot_hold<S: Stepper>(c: &Condition, st: &S) -> bool {
    match *c {
        Condition::AtLeast { node, p_pa } => st.enclosure(node).is_some_and(|(_, hi)| hi < p_pa),
        Condition::AtMost { node, p_pa } => st.enclosure(node).is_some_and(|(lo, _)| lo > p_pa),
        Condition::DiffAtMost { a, b, dp_pa } => match (st.enclosure(a), st.enclosure(b)) {
            (Some((lo_a, _)), Some((_, hi_b))) => lo_a - hi_b > dp_pa,
            _ => false,
        },
    }
}

/// Illinois (modified regula falsi) on the dense output: the crossing of `c` in `(a, b]`,
/// returned as the right end of a bracket narrower than [`EVENT_TIME_TOL_S`], so the condition
/// holds there.
fn locate<S: Stepper>(st: &S, c: &Condition, mut a: f64, mut ga: f64, mut b: f64, y: &mut [f64], n: usize) -> f64 {
    st.interpolate(b, y);
    let mut gb = c.margin(&y[..n]);
    let mut side = 0i8;
    for _ in 0..200 {
        if b - a <= EVENT_TIME_TOL_S {
            break;
        }
        let mut t = (a * gb - b * ga) / (gb - ga);
        if !(t > a && t < b) {
            t = 0.5 * (a + b);
        }
        st.interpolate(t, y);
        let g = c.margin(&y[..n]);
        if g >= 0.0 {
            b = t;
            gb = g;
            if side == 1 {
                ga *= 0.5;
            }
            side = 1;
        } else {
            a = t;
            ga = g;
            if side == -1 {
                gb *= 0.5;
            }
            side = -1;
        }
    }
    b
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The galloping search stops where the loop does, wherever that is from the start.
    #[test]
    fn the_first_failing_sample_is_the_loops() {
        for from in [0u64, 1, 7, 20_000] {
            for end in [0u64, 1, 2, 3, 5, 8, 100, 16_385, 40_000] {
                let holds = |k: u64| k < end && (k as f64 / 1000.0) < 36.123;
                let mut k = from;
                while holds(k) {
                    k += 1;
                }
                assert_eq!(first_failing(from, holds), k, "from {from}, end {end}");
            }
        }
    }

    /// From any guess, near or not, the search from a guess stops where the loop does.
    #[test]
    fn the_first_failing_sample_from_a_guess_is_the_loops() {
        for from in [0u64, 1, 7, 20_000] {
            for end in [0u64, 1, 2, 3, 5, 8, 100, 20_003] {
                let holds = |k: u64| k < end && (k as f64 / 1000.0) < 20.0015;
                let mut k = from;
                while holds(k) {
                    k += 1;
                }
                for guess in [0, from, k.saturating_sub(2), k.saturating_sub(1), k, k + 1, k + 3] {
                    assert_eq!(
                        first_failing_near(from, guess, holds),
                        k,
                        "from {from}, end {end}, guess {guess}"
                    );
                }
            }
        }
    }

    /// A stepper whose "step" is a table: pressures as a function of time, one of them bad
    /// from `bad_from_s` on, and an enclosure as given (`None`, or a truthful one).
    struct Scripted {
        bad: f64,
        bad_from_s: f64,
        enclosure: Option<(f64, f64)>,
    }

    impl Stepper for Scripted {
        fn name(&self) -> &'static str {
            "scripted"
        }
        fn reset<S: crate::ode::OdeSystem>(&mut self, _: &mut S, _: f64, _: &[f64]) -> Result<(), S::Error> {
            Ok(())
        }
        fn step<S: crate::ode::OdeSystem>(
            &mut self,
            _: &mut S,
            t_max: f64,
        ) -> Result<f64, crate::ode::StepError<S::Error>> {
            Ok(t_max)
        }
        fn t(&self) -> f64 {
            1.0
        }
        fn y(&self) -> &[f64] {
            &[]
        }
        fn interpolate(&self, t: f64, out: &mut [f64]) {
            for (i, o) in out.iter_mut().enumerate() {
                *o = 1.2e5 + 1e3 * i as f64 + 50.0 * t;
            }
            if t >= self.bad_from_s {
                out[1] = self.bad;
            }
        }
        fn enclosure(&self, _: usize) -> Option<(f64, f64)> {
            self.enclosure
        }
        fn work(&self) -> crate::ode::Work {
            crate::ode::Work::default()
        }
    }

    /// The first sample from `from` on at which a pressure is not finite and positive, with
    /// every pressure there: from the columns of a record that keeps every node's, and
    /// interpolated where it keeps some, whether or not the bad one is among them.
    #[test]
    fn the_first_unusable_sample_is_found_with_its_pressures() {
        let ts: Vec<f64> = (0..23).map(|k| 0.1 + f64::from(k) / 1000.0).collect();
        let mut p = vec![0.0; 3];
        let masks = [vec![true; 3], vec![true, false, false], vec![false, true, true]];
        // The columns a record with `kept` holds: each kept node's values at every sample.
        let columns = |st: &Scripted, kept: &[bool]| {
            let mut cols = vec![Vec::new(); 3];
            let mut x = vec![0.0; 3];
            for &t in &ts {
                st.interpolate(t, &mut x);
                for ((col, &v), &k) in cols.iter_mut().zip(&x).zip(kept) {
                    if k {
                        col.push(v);
                    }
                }
            }
            cols
        };
        let good = Scripted {
            bad: f64::NAN,
            bad_from_s: f64::INFINITY,
            enclosure: None,
        };
        for kept in &masks {
            let cols = columns(&good, kept);
            assert_eq!(first_unusable(&good, &ts, &cols, kept, 0, &mut p), None);
            assert_eq!(first_unusable(&good, &ts, &cols, kept, 23, &mut p), None);
        }
        for bad in [0.0, -1.0, -0.0, f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            for at in [0, 9, 22] {
                let st = Scripted {
                    bad,
                    bad_from_s: ts[at],
                    enclosure: None,
                };
                for kept in &masks {
                    let cols = columns(&st, kept);
                    for from in [0, at, at + 1] {
                        let found = first_unusable(&st, &ts, &cols, kept, from, &mut p);
                        let expect = (from..23).find(|&j| j >= at);
                        assert_eq!(found, expect, "{bad} from {at}, searched from {from}, {kept:?}");
                        if let Some(j) = found {
                            let mut want = vec![0.0; 3];
                            st.interpolate(ts[j], &mut want);
                            assert_eq!(format!("{p:?}"), format!("{want:?}"), "{kept:?}");
                        }
                    }
                }
            }
        }
    }

    /// A lean record whose pressures turn bad at a sample ends before it with the error the
    /// model gives there (the full record's), every column cut at the same sample and the
    /// next sample to record at it; without a bad sample it records them all. The same when
    /// it keeps only the tank's pressure (and so the pump's): the bad chamber pressure it does
    /// not keep still ends it, and the chambers' columns stay empty.
    #[test]
    fn a_lean_record_stops_at_its_first_unusable_sample_with_the_models_error() {
        let net = crate::reference::double_bellows_s14();
        let rate = 1000.0;
        let tank_only = kept_pressures(
            &net,
            &Options {
                record_pressures: Some(vec![0]),
                ..Options::default()
            },
        );
        assert_eq!(
            tank_only,
            [true, false, false],
            "the pump fills the tank from the atmosphere"
        );
        for kept in [vec![true; 3], tank_only] {
            let record = |stepper: &Scripted| {
                let mut plant = Plant::new(&net, 1.0);
                plant.pump_on = true;
                let mut tr = Trace::with_capacity_of(&net, 64, 0);
                let mut buf = vec![0.0; net.nodes.len()];
                let mut next_out = 100u64;
                // Samples before 0.120 s, of a run that goes on.
                let due = Due::new(60.0, 0.120, false);
                let r = record_lean(
                    &mut tr,
                    &net,
                    stepper,
                    &mut plant,
                    &mut buf,
                    &kept,
                    &mut next_out,
                    rate,
                    due,
                );
                (r, tr, next_out)
            };
            let lengths = |tr: &Trace, len: usize| {
                let want: Vec<usize> = kept.iter().map(|&k| if k { len } else { 0 }).collect();
                tr.p_abs_pa.iter().map(Vec::len).collect::<Vec<_>>() == want
            };
            let (ok, tr, next) = record(&Scripted {
                bad: f64::NAN,
                bad_from_s: f64::INFINITY,
                enclosure: Some((1e5, 2e5)),
            });
            assert!(ok.is_ok());
            assert_eq!((tr.t_s.len(), next), (20, 120));
            assert_eq!(tr.pump_power_w.len(), 20);
            assert!(lengths(&tr, 20), "{kept:?}");
            for bad in [0.0, -1.0, f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
                let stepper = Scripted {
                    bad,
                    bad_from_s: 0.107,
                    enclosure: None,
                };
                let (err, tr, next) = record(&stepper);
                let got = err.expect_err("a bad pressure is refused").to_string();
                // The model's own error at that sample, as a full record meets it.
                let mut p = vec![0.0; net.nodes.len()];
                stepper.interpolate(0.107, &mut p);
                let mut plant = Plant::new(&net, 1.0);
                let want = dynamics::volumes(&net, 0.107, &p, &mut plant.ws).expect_err("the model refuses it");
                assert_eq!(got, SimError::from(want).to_string(), "{bad}");
                assert_eq!((tr.t_s.len(), next), (7, 107), "{bad}");
                assert_eq!(tr.pump_power_w.len(), 7);
                assert!(lengths(&tr, 7), "{bad}, {kept:?}");
            }
        }
    }
}
