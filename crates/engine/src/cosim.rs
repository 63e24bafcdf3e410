//! Co-simulation: the plant driven step by step from outside (an FMU, a Python loop, a gym
//! environment, hardware in the loop).
//!
//! A [`Cosim`] handle is made from a network and [`Options`], in one of two modes:
//! - **plant only** ([`Cosim::plant_only`]): the valve and pump commands come from outside
//!   ([`Cosim::set_valve`], [`Cosim::set_pump`]) and take effect at the handle's current time;
//! - **plant + controller** ([`Cosim::with_controller`]): any [`Controller`] runs inside at the
//!   sample rate of [`Mode::Sampled`], exactly as in [`simulate`](crate::simulate).
//!
//! [`Cosim::step_to`] advances to a communication time. Inside, the loop of `simulate` is kept:
//! steps end on every valve kink (S40/S41), the method is restarted at every command change,
//! and the same integrator with the same tolerances carries the same mass and energy
//! quadratures. A communication time does **not** end an integrator step: the integrator may
//! run ahead of it and the outputs are read from its dense output. A command change at a
//! communication time truncates that step there and restarts the method, as `simulate` does
//! at a controller sample. Hence a run cut into steps of any lengths follows the very same
//! sequence of integrator steps as one long run with the same command schedule, and gives the
//! same state to round-off (the tests in `tests/cosim.rs` hold it to 1e-9 relative).
//!
//! ```
//! use airloop_control::Mechanism;
//! use airloop_engine::reference::{controller, double_bellows_s14, INLET1, OUTLET1, C1};
//! use airloop_engine::{Cosim, Options};
//!
//! let net = double_bellows_s14();
//! let opts = Options { duration_s: 10.0, ..Options::default() };
//! // Plant only, 1 kHz: a bang-bang loop written by the caller holds chamber 1 near 50 kPa.
//! let mut cs = Cosim::plant_only(&net, &opts).unwrap();
//! cs.set_pump(true).unwrap();
//! for i in 1..=3000 {
//!     let low = cs.pressures()[C1] < 101_325.0 + 50e3;
//!     cs.set_valve(INLET1, low).unwrap();
//!     cs.set_valve(OUTLET1, !low).unwrap();
//!     cs.step_to(i as f64 * 1e-3).unwrap();
//! }
//! assert!((cs.pressures()[C1] - 151_325.0).abs() < 20e3);
//! // The phase machine inside instead, stepped at 10 ms.
//! let mut ctl = controller(Mechanism::Iear);
//! let mut cs = Cosim::with_controller(&net, &mut ctl, &opts).unwrap();
//! for i in 1..=1000 {
//!     cs.step_to(i as f64 * 1e-2).unwrap();
//! }
//! assert!(cs.cycles() >= 8);
//! ```
//!
//! `step_to` does not allocate (a test counts), unless [`Options::keep_cycle_times`] is set:
//! then each completed cycle appends its time.

use airloop_control::{
    Commands, Condition, ControlError, Controller, Layout, Mechanism, PhaseController, Status, Thresholds,
};
use airloop_model::Network;
use airloop_model::dynamics;

use crate::limits::StepBudget;
use crate::ode::{Bs23, Dopri5, OdeSystem, Rk4Fixed, StepError, Stepper, Work};
use crate::plant::Plant;
use crate::record::{EnergyTotals, MassAccount};
use crate::sim::{IntegratorKind, Mode, Options, Run, SimError, StallReport};

/// A controller sample this close after a communication time `t` (times `max(1, |t|)`) is
/// taken within the step ending at `t`: an importer's clock is a running sum of step sizes,
/// some ulps off the sample grid `k / rate` (60 000 sums of 1 ms drift up to ~1e-10 s). The
/// controller's own clock slack (`T_EPS_S` in `airloop_control`) is the same 1e-9 s; a sample
/// period is 1e-3 s.
const CLOCK_SLACK_S: f64 = 1e-9;

/// The controller of the plant-only mode: it never acts (the commands come from outside).
#[derive(Clone, Copy, Debug, Default)]
pub struct External;

impl Controller for External {
    fn update(&mut self, _t_s: f64, _p_abs_pa: &[f64], _cmd: &mut Commands) {}
    fn watch(&self, _out: &mut Vec<Condition>) {}
    fn status(&self) -> Status {
        Status::default()
    }
}

/// Why a co-simulation call was refused or failed. The handle is unchanged by a refused call;
/// after a failed integration ([`CosimError::Sim`]) it must be [`reset`](Cosim::reset).
#[derive(Debug, thiserror::Error)]
pub enum CosimError {
    #[error(transparent)]
    Sim(#[from] SimError),
    #[error("{what} = {value}: must be a finite number")]
    NotFinite { what: &'static str, value: f64 },
    #[error("step_to({t_s} s) lies before the current time {now_s} s: a co-simulation only goes forward")]
    TimeInPast { t_s: f64, now_s: f64 },
    #[error("step_to({t_s} s) lies beyond the stop time {stop_s} s (the options' duration)")]
    BeyondStop { t_s: f64, stop_s: f64 },
    #[error("valve index {index} does not exist: the network has {n_valves} valves (0..{n_valves})")]
    ValveIndex { index: usize, n_valves: usize },
    #[error("{given} valve commands given: the network has {n_valves} valves")]
    CommandsLength { given: usize, n_valves: usize },
    #[error("the controller inside drives the valves and the pump: commands cannot be set from outside")]
    ControllerDrives,
    #[error("co-simulation needs {what}")]
    Unsupported { what: &'static str },
    #[error("the controller stalled at t = {:.6} s: {}", .0.t_s, .0.unmet_text)]
    Stalled(Box<StallReport>),
    #[error("an earlier step failed; reset the co-simulation first")]
    Failed,
    #[error("the working point was refused: {0}")]
    WorkingPoint(#[from] ControlError),
}

/// The integrators of [`IntegratorKind`] behind one type, so that the handle is not generic in
/// its method (dispatch by `match`: the arithmetic is that of the method itself). Dormand–
/// Prince is boxed: it keeps the last step's stages for its dense output, several times the
/// others' size.
pub(crate) enum AnyStepper {
    Dopri5(Box<Dopri5>),
    Bs23(Bs23),
    Rk4(Rk4Fixed),
}

impl AnyStepper {
    fn new(kind: IntegratorKind, dim: usize, opts: &Options) -> Self {
        match kind {
            IntegratorKind::Dopri5 => AnyStepper::Dopri5(Box::new(Dopri5::new(dim, opts.tolerances))),
            IntegratorKind::Bs23 => AnyStepper::Bs23(Bs23::new(dim, opts.tolerances)),
            IntegratorKind::Rk4Fixed { h_s } => AnyStepper::Rk4(Rk4Fixed::new(dim, h_s)),
        }
    }
}

macro_rules! dispatch {
    ($self:expr, $s:ident => $e:expr) => {
        match $self {
            AnyStepper::Dopri5($s) => $e,
            AnyStepper::Bs23($s) => $e,
            AnyStepper::Rk4($s) => $e,
        }
    };
}

impl Stepper for AnyStepper {
    fn name(&self) -> &'static str {
        dispatch!(self, s => s.name())
    }
    fn reset<S: OdeSystem>(&mut self, sys: &mut S, t: f64, y: &[f64]) -> Result<(), S::Error> {
        dispatch!(self, s => s.reset(sys, t, y))
    }
    fn step<S: OdeSystem>(&mut self, sys: &mut S, t_max: f64) -> Result<f64, StepError<S::Error>> {
        dispatch!(self, s => s.step(sys, t_max))
    }
    fn t(&self) -> f64 {
        dispatch!(self, s => s.t())
    }
    fn y(&self) -> &[f64] {
        dispatch!(self, s => s.y())
    }
    fn interpolate(&self, t: f64, out: &mut [f64]) {
        dispatch!(self, s => s.interpolate(t, out))
    }
    fn interpolate_columns(&self, ts: &[f64], buf: &mut [f64], cols: &mut [Vec<f64>], kept: &[bool]) {
        dispatch!(self, s => s.interpolate_columns(ts, buf, cols, kept))
    }
    fn enclosure(&self, i: usize) -> Option<(f64, f64)> {
        dispatch!(self, s => s.enclosure(i))
    }
    fn work(&self) -> Work {
        dispatch!(self, s => s.work())
    }
}

/// Outputs at the communication time, refreshed at the end of every call that moves it.
struct Outputs {
    /// Full state (pressures and quadratures) at `t`.
    y: Vec<f64>,
    volumes: Vec<f64>,
    theta: Vec<f64>,
    gamma: Vec<f64>,
    passage_flow: Vec<f64>,
    pump_flow: Vec<f64>,
    pump_power_w: f64,
    valve_power_w: f64,
    energy: EnergyTotals,
}

/// A co-simulation of one network: see the [module documentation](self).
pub struct Cosim<'a, C: Controller = External> {
    run: Run<'a, C, AnyStepper>,
    /// The controller as it was given, for [`Cosim::reset`].
    pristine: C,
    /// Sample rate of the controller inside; `None` in plant-only mode.
    rate_hz: Option<f64>,
    /// Index of the next controller sample (`k / rate_hz`).
    k: u64,
    /// Communication time reached, s.
    t: f64,
    /// The integrator was (re)started at `t` and has not stepped since: its state is at `t`.
    fresh: bool,
    started: bool,
    failed: bool,
    initial_kg: Vec<f64>,
    out: Outputs,
}

impl Cosim<'_, PhaseController> {
    /// Changes the working point of the phase controller inside between steps: `mechanism`
    /// on `layout` at `thresholds` ([`PhaseController::retune`], which checks them with
    /// [`Thresholds::validate`](airloop_control::Thresholds::validate)). A refused change
    /// leaves the handle as it was, to step on.
    ///
    /// The change acts from the first controller sample after the current time (samples up
    /// to it were taken by the step that reached it): new thresholds of the same mechanism
    /// apply to the running steps at that sample, another mechanism starts its cycle there.
    /// [`reset`](Self::reset) goes back to the controller as it was given.
    pub fn set_working_point(
        &mut self,
        mechanism: Mechanism,
        layout: &Layout,
        thresholds: &Thresholds,
    ) -> Result<(), CosimError> {
        self.run.ctrl.retune(mechanism, layout, thresholds)?;
        Ok(())
    }
}

impl<'a> Cosim<'a, External> {
    /// The plant alone: every valve and the pump start off and are commanded from outside.
    /// The handle stops at `opts.duration_s`; `opts.mode` is not used.
    pub fn plant_only(net: &'a Network, opts: &'a Options) -> Result<Self, CosimError> {
        // A zero-sized controller: leaking its box allocates nothing.
        let ctrl: &'a mut External = Box::leak(Box::new(External));
        Self::build(net, ctrl, External, opts, None)
    }
}

impl<'a, C: Controller + Clone> Cosim<'a, C> {
    /// The plant under `ctrl`, sampled at the rate of `opts.mode` (which must be
    /// [`Mode::Sampled`]). `ctrl` is cloned once, so that [`reset`](Self::reset) can start it afresh.
    pub fn with_controller(net: &'a Network, ctrl: &'a mut C, opts: &'a Options) -> Result<Self, CosimError> {
        let Mode::Sampled { rate_hz } = opts.mode else {
            return Err(CosimError::Unsupported {
                what: "a sampled controller (mode = sampled): event-located control is not offered step by step",
            });
        };
        let pristine = ctrl.clone();
        Self::build(net, ctrl, pristine, opts, Some(rate_hz))
    }

    fn build(
        net: &'a Network,
        ctrl: &'a mut C,
        pristine: C,
        opts: &'a Options,
        rate_hz: Option<f64>,
    ) -> Result<Self, CosimError> {
        net.validate().map_err(SimError::from)?;
        opts.validate()?;
        if opts.record_hz.is_some() {
            return Err(CosimError::Unsupported {
                what: "record_hz = None: a trace is recorded by the caller from the outputs at each step",
            });
        }
        let dim = Plant::state_dim(net);
        let stepper = AnyStepper::new(opts.integrator, dim, opts);
        let n = net.nodes.len();
        let np = net.pumps.len();
        let nv = net.valves.len();
        let mut cs = Cosim {
            run: Run::new(net, ctrl, opts, stepper, None),
            pristine,
            rate_hz,
            k: 1,
            t: 0.0,
            fresh: true,
            started: false,
            failed: false,
            initial_kg: Vec::new(),
            out: Outputs {
                y: vec![0.0; dim],
                volumes: vec![0.0; n],
                theta: vec![0.0; net.actuators.len()],
                gamma: vec![0.0; nv],
                passage_flow: vec![0.0; net.passages.len()],
                pump_flow: vec![0.0; np],
                pump_power_w: 0.0,
                valve_power_w: 0.0,
                energy: EnergyTotals {
                    valve_on_s: vec![0.0; nv],
                    ..EnergyTotals::default()
                },
            },
        };
        cs.initial_kg = cs.run.initial_state()?;
        cs.out.y.copy_from_slice(&cs.run.ybuf);
        cs.refresh()?;
        Ok(cs)
    }

    /// Back to t = 0: initial pressures, all commands off, the controller as it was given,
    /// the accounts at zero, a fresh integrator. The network is not rebuilt.
    pub fn reset(&mut self) -> Result<(), CosimError> {
        let r = &mut self.run;
        let net = r.net;
        *r.ctrl = self.pristine.clone();
        r.plant = Plant::new(net, r.opts.atol_pa);
        r.stepper = AnyStepper::new(r.opts.integrator, Plant::state_dim(net), r.opts);
        r.cmd.valves.fill(false);
        r.cmd.pump = false;
        r.applied.clone_from(&r.cmd);
        r.last_change_s.fill(0.0);
        r.pump_last_change_s = 0.0;
        r.energy.valve_on_s.fill(0.0);
        r.energy.pump_on_s = 0.0;
        r.energy.valve_energy_j = 0.0;
        r.energy.pump_energy_j = 0.0;
        r.cycles = 0;
        r.cycle_ends.clear();
        r.stall = None;
        r.switches = 0;
        r.events = 0;
        r.budget = StepBudget::new(&r.opts.limits);
        self.k = 1;
        self.t = 0.0;
        self.fresh = true;
        self.started = false;
        self.failed = false;
        self.run.ybuf.fill(0.0);
        self.initial_kg = self.run.initial_state()?;
        self.out.y.copy_from_slice(&self.run.ybuf);
        self.refresh()?;
        Ok(())
    }

    /// Commands valve `index` on (energized) or off, from the current time on (plant-only mode).
    pub fn set_valve(&mut self, index: usize, on: bool) -> Result<(), CosimError> {
        self.check_external()?;
        let n_valves = self.run.cmd.valves.len();
        let slot = self
            .run
            .cmd
            .valves
            .get_mut(index)
            .ok_or(CosimError::ValveIndex { index, n_valves })?;
        *slot = on;
        Ok(())
    }

    /// Commands the pump (plant-only mode).
    pub fn set_pump(&mut self, on: bool) -> Result<(), CosimError> {
        self.check_external()?;
        self.run.cmd.pump = on;
        Ok(())
    }

    /// Sets every command at once (plant-only mode); `cmd.valves` must have one entry per valve.
    pub fn set_commands(&mut self, cmd: &Commands) -> Result<(), CosimError> {
        self.check_external()?;
        let n_valves = self.run.cmd.valves.len();
        if cmd.valves.len() != n_valves {
            return Err(CosimError::CommandsLength {
                given: cmd.valves.len(),
                n_valves,
            });
        }
        self.run.cmd.valves.copy_from_slice(&cmd.valves);
        self.run.cmd.pump = cmd.pump;
        Ok(())
    }

    fn check_external(&self) -> Result<(), CosimError> {
        if self.rate_hz.is_some() {
            return Err(CosimError::ControllerDrives);
        }
        Ok(())
    }

    /// The controller inside, to change its settings between steps; the change acts from
    /// the first sample after the current time.
    pub fn controller_mut(&mut self) -> &mut C {
        self.run.ctrl
    }

    pub fn controller(&self) -> &C {
        self.run.ctrl
    }

    /// Advances to `t_s` (≥ the current time, ≤ the stop time).
    pub fn step_to(&mut self, t_s: f64) -> Result<(), CosimError> {
        if !t_s.is_finite() {
            return Err(CosimError::NotFinite {
                what: "step_to time",
                value: t_s,
            });
        }
        if t_s < self.t {
            return Err(CosimError::TimeInPast { t_s, now_s: self.t });
        }
        let stop = self.run.opts.duration_s;
        if t_s > stop {
            return Err(CosimError::BeyondStop { t_s, stop_s: stop });
        }
        if self.failed {
            return Err(CosimError::Failed);
        }
        if let Some(s) = &self.run.stall {
            return Err(CosimError::Stalled(Box::new(s.clone())));
        }
        self.failed = true;
        // A numerical failure names the input most likely at fault, as in `simulate`.
        let advanced = self.advance(t_s);
        advanced.map_err(|e| self.run.diagnosed(e))?;
        self.failed = false;
        if let Some(s) = &self.run.stall {
            return Err(CosimError::Stalled(Box::new(s.clone())));
        }
        Ok(())
    }

    /// Same as `step_to(time() + h_s)`.
    pub fn step(&mut self, h_s: f64) -> Result<(), CosimError> {
        if !h_s.is_finite() {
            return Err(CosimError::NotFinite {
                what: "step length",
                value: h_s,
            });
        }
        self.step_to(self.t + h_s)
    }

    fn advance(&mut self, target: f64) -> Result<(), SimError> {
        if !self.started {
            // As `simulate` at t = 0: the commands act, then the method starts.
            match self.rate_hz {
                Some(_) => {
                    self.run.control(0.0);
                }
                None => {
                    self.run.apply(0.0);
                }
            }
            let r = &mut self.run;
            r.stepper.reset(&mut r.plant, 0.0, &r.ybuf)?;
            self.started = true;
            self.fresh = true;
        } else if self.rate_hz.is_none() && self.run.cmd != self.run.applied {
            // Commands set from outside act now: truncate the step here, as at a sample.
            if self.fresh {
                self.run.ybuf.copy_from_slice(self.run.stepper.y());
            } else {
                self.run.stepper.interpolate(self.t, &mut self.run.ybuf);
            }
            self.run.apply(self.t);
            self.run.restart(self.t)?;
            self.fresh = true;
        }
        let stop = self.run.opts.duration_s;
        // Samples up to here belong to this step: an importer's clock is a running sum of
        // step sizes, a few ulps off the sample grid `k / rate`.
        let reach = (target + CLOCK_SLACK_S * target.abs().max(1.0)).min(stop);
        loop {
            if let Some(rate) = self.rate_hz {
                // The controller samples within the step taken, as far as the target.
                let t1 = self.run.stepper.t();
                loop {
                    let tk = self.k as f64 / rate;
                    if tk > t1 || tk > reach {
                        break;
                    }
                    // As `simulate`: the pressures for the controller, the whole state
                    // where the method restarts.
                    let n = self.run.net.nodes.len();
                    self.run.stepper.interpolate(tk, &mut self.run.ybuf[..n]);
                    self.k += 1;
                    if self.run.control(tk) || self.run.stall.is_some() {
                        self.run.stepper.interpolate(tk, &mut self.run.ybuf);
                        self.run.restart(tk)?;
                        self.fresh = true;
                        break;
                    }
                }
                if self.run.stall.is_some() {
                    // `simulate` stops at a stall; so does the handle, at the sample that
                    // found it (where the integrator was just restarted).
                    self.t = self.run.stepper.t();
                    return self.refresh();
                }
            }
            // A sample within the slack after the target still needs the integrator there.
            let due = self.rate_hz.map(|r| self.k as f64 / r).filter(|tk| *tk <= reach);
            if self.run.stepper.t() >= target && due.is_none_or(|tk| self.run.stepper.t() >= tk) {
                break;
            }
            let r = &mut self.run;
            let t0 = r.stepper.t();
            let t_lim = stop.min(r.plant.next_kink(t0));
            let t1 = r.stepper.step(&mut r.plant, t_lim)?;
            // The same step budget as `simulate`: a stiff input stops instead of crawling.
            r.after_step(t1)?;
            self.fresh = false;
        }
        self.t = target;
        self.refresh()
    }

    /// Recomputes the outputs at the current time from the integrator's state.
    fn refresh(&mut self) -> Result<(), SimError> {
        let r = &mut self.run;
        let net = r.net;
        let n = net.nodes.len();
        let t = self.t;
        let o = &mut self.out;
        if self.started {
            if self.fresh {
                o.y.copy_from_slice(r.stepper.y());
            } else {
                r.stepper.interpolate(t, &mut o.y);
            }
        }
        r.plant.update_gamma(t);
        let p = &o.y[..n];
        dynamics::volumes(net, t, p, &mut r.plant.ws)?;
        let drive = dynamics::Drive {
            gamma: &r.plant.gamma,
            pump_on: r.plant.pump_on,
        };
        dynamics::flows(net, p, &drive, &mut r.plant.ws);
        o.volumes.copy_from_slice(&r.plant.ws.volumes);
        o.gamma.copy_from_slice(&r.plant.gamma);
        o.passage_flow.copy_from_slice(&r.plant.ws.passage_flow);
        o.pump_flow.copy_from_slice(&r.plant.ws.pump_flow);
        o.pump_power_w = r.plant.ws.pump_power_w;
        for (a, act) in net.actuators.iter().enumerate() {
            let pa = &mut r.chamber_p[..act.chambers.len()];
            for (x, &c) in pa.iter_mut().zip(&act.chambers) {
                *x = p[c];
            }
            o.theta[a] = act.model.bending(pa, net.air.p_atm_pa).theta_rad;
        }
        o.valve_power_w = net
            .valves
            .iter()
            .zip(&r.applied.valves)
            .filter(|(_, on)| **on)
            .map(|(v, _)| v.power_w)
            .sum();
        r.energy_at(t, &o.y, &mut o.energy);
        Ok(())
    }

    /// Whether a controller runs inside (else the commands come from outside).
    pub fn controller_inside(&self) -> bool {
        self.rate_hz.is_some()
    }

    /// Current communication time, s.
    pub fn time(&self) -> f64 {
        self.t
    }
    /// Stop time (the options' duration), s.
    pub fn stop_time(&self) -> f64 {
        self.run.opts.duration_s
    }
    pub fn network(&self) -> &'a Network {
        self.run.net
    }
    /// Absolute pressure of each node, Pa.
    pub fn pressures(&self) -> &[f64] {
        &self.out.y[..self.run.net.nodes.len()]
    }
    /// Volume of each node, m³.
    pub fn volumes(&self) -> &[f64] {
        &self.out.volumes
    }
    /// Bending angle of each actuator, rad.
    pub fn bending_angles(&self) -> &[f64] {
        &self.out.theta
    }
    /// Open degree Γ of each valve (S40, S41).
    pub fn open_degrees(&self) -> &[f64] {
        &self.out.gamma
    }
    /// Signed mass flow of each passage, kg/s (positive from `from` to `to`).
    pub fn passage_flows(&self) -> &[f64] {
        &self.out.passage_flow
    }
    /// Mass flow of each pump, kg/s.
    pub fn pump_flows(&self) -> &[f64] {
        &self.out.pump_flow
    }
    /// The commands in force (those set since the last step act at the next `step_to`).
    pub fn commands(&self) -> &Commands {
        &self.run.applied
    }
    /// The commands as last set from outside (plant-only mode), in force from the next
    /// `step_to` on; with the controller inside, those it gave at its latest sample.
    pub fn commands_set(&self) -> &Commands {
        &self.run.cmd
    }
    pub fn pump_on(&self) -> bool {
        self.run.applied.pump
    }
    /// Electric power of the pumps, W.
    pub fn pump_power_w(&self) -> f64 {
        self.out.pump_power_w
    }
    /// Electric power of the energized valves, W.
    pub fn valve_power_w(&self) -> f64 {
        self.out.valve_power_w
    }
    /// Energy and energized-time totals since t = 0.
    pub fn energy(&self) -> &EnergyTotals {
        &self.out.energy
    }
    /// Mass account since t = 0 (allocates: names and columns are copied).
    pub fn mass_account(&mut self) -> Result<MassAccount, CosimError> {
        let y = std::mem::take(&mut self.out.y);
        let m = self.run.mass_account(self.t, &y, &self.initial_kg);
        self.out.y = y;
        Ok(m?)
    }
    /// Cycles completed by the controller inside (0 in plant-only mode).
    pub fn cycles(&self) -> u64 {
        self.run.cycles
    }
    /// Cycle boundaries, if `keep_cycle_times` was set.
    pub fn cycle_ends(&self) -> &[f64] {
        &self.run.cycle_ends
    }
    pub fn status(&self) -> Status {
        self.run.ctrl.status()
    }
    pub fn stall(&self) -> Option<&StallReport> {
        self.run.stall.as_ref()
    }
    /// Command changes so far.
    pub fn switches(&self) -> u64 {
        self.run.switches
    }
    pub fn work(&self) -> Work {
        self.run.stepper.work()
    }
}
