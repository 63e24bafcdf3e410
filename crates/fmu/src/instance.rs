//! One FMU instance: the system read from the resources, its parameters, and the
//! co-simulation handle, behind the FMI 2.0 state machine. Safe Rust except for the handle's
//! borrow of the system it owns (see [`Instance`]).

use std::ffi::CString;
use std::path::{Path, PathBuf};
use std::ptr::NonNull;

use airloop_config::System;
use airloop_control::{Mechanism, PhaseController, Thresholds};
use airloop_engine::{Cosim, CosimError, External, Mode, Options};

use crate::description::{self, Base, Causality, NO_STOP_S, SETTINGS_FILE, SYSTEM_FILE, Settings, Source, Var};

/// FMI 2.0 states (§4.2.4) this FMU distinguishes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum State {
    Instantiated,
    Initialization,
    Stepping,
    Terminated,
    /// A step failed inside the engine: only `fmi2Reset` and `fmi2FreeInstance` help.
    Error,
}

/// Outcome of a call, mapped to `fmi2Status` at the FFI: `Err` is `fmi2Error` with the
/// message logged.
pub type Res<T> = Result<T, String>;

/// What `fmi2DoStep` achieved.
#[derive(Debug, PartialEq, Eq)]
pub enum StepOutcome {
    Done,
    /// The controller stalled: the step ended early (`fmi2Discard`), with this message.
    Stalled(String),
}

/// What the handle borrows: allocated once, freed after the handle (see [`Instance`]'s Drop).
struct Owned {
    sys: System,
    opts: Options,
    ctl: PhaseController,
}

// Both variants are near 2 kB and one exists per instance: boxing would buy nothing.
#[allow(clippy::large_enum_variant)]
enum Sim {
    Plant(Cosim<'static, External>),
    Controlled(Cosim<'static, PhaseController>),
}

macro_rules! on_sim {
    ($sim:expr, $s:ident => $e:expr) => {
        match $sim {
            Sim::Plant($s) => $e,
            Sim::Controlled($s) => $e,
        }
    };
}

/// The working point the controller is built from.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Params {
    thresholds: Thresholds,
    mechanism: Mechanism,
}

/// An FMU instance.
///
/// The co-simulation handle borrows the network, the options and the controller. They live in
/// one heap allocation (`owned`, from `Box::into_raw`) that is only read or changed while no
/// handle exists, and freed in `Drop` after the handle: so the `'static` borrows the handle is
/// given never outlive what they point to.
pub struct Instance {
    pub name: String,
    pub state: State,
    pub logging_on: bool,
    pub settings: Settings,
    vars: Vec<Var>,
    defaults: Params,
    params: Params,
    /// Parameters the handle was built with; `None`: no handle.
    built_with: Option<Params>,
    /// The working point of the handle's controller was changed while stepping: its
    /// controller no longer is the one it was built with, which `Cosim::reset` returns to.
    tuned: bool,
    start_s: f64,
    stop_s: Option<f64>,
    rtol: Option<f64>,
    stalled: bool,
    sim: Option<Sim>,
    owned: NonNull<Owned>,
    /// Storage behind the pointers `fmi2GetString` hands out (valid until the next call).
    strings: Vec<CString>,
}

// SAFETY: an instance is used from one thread at a time (FMI 2.0 §2.1.4 leaves synchronising
// calls on one instance to the importer); nothing in it is tied to a thread.
unsafe impl Send for Instance {}

impl Drop for Instance {
    fn drop(&mut self) {
        self.sim = None;
        // SAFETY: allocated by `Box::into_raw` in `new`; the handle borrowing it is gone.
        drop(unsafe { Box::from_raw(self.owned.as_ptr()) });
    }
}

/// The directory an `fmuResourceLocation` URI names (`file:///a/b`, `file:/a/b`,
/// `file://localhost/a/b`, percent-encoded), or a plain path.
pub fn resource_dir(uri: &str) -> Res<PathBuf> {
    let rest = if let Some(r) = uri.strip_prefix("file://") {
        let r = r.strip_prefix("localhost").unwrap_or(r);
        if !r.starts_with('/') {
            return Err(format!(
                "fmuResourceLocation {uri:?}: a file URI on another host is not supported"
            ));
        }
        r
    } else if let Some(r) = uri.strip_prefix("file:") {
        r
    } else if uri.contains("://") {
        return Err(format!("fmuResourceLocation {uri:?}: only file: URIs are supported"));
    } else {
        uri
    };
    let bytes = rest.as_bytes();
    let mut out = Vec::with_capacity(bytes.len());
    let mut i = 0;
    while i < bytes.len() {
        if bytes[i] == b'%' {
            let hex = bytes
                .get(i + 1..i + 3)
                .and_then(|h| std::str::from_utf8(h).ok())
                .and_then(|h| u8::from_str_radix(h, 16).ok())
                .ok_or_else(|| format!("fmuResourceLocation {uri:?}: bad percent escape at byte {i}"))?;
            out.push(hex);
            i += 3;
        } else {
            out.push(bytes[i]);
            i += 1;
        }
    }
    let s = String::from_utf8(out).map_err(|_| format!("fmuResourceLocation {uri:?}: not UTF-8 once decoded"))?;
    Ok(PathBuf::from(s))
}

fn read(dir: &Path, file: &str) -> Res<String> {
    let p = dir.join(file);
    std::fs::read_to_string(&p).map_err(|e| format!("cannot read {}: {e}", p.display()))
}

/// The stop time of an experiment the importer gave none: [`NO_STOP_S`], or as long as the
/// run's bound on controller samples allows (1e9 samples: 11.6 days at 1 kHz), whichever is
/// shorter. The engine checks that bound before a run starts, so a longer "no stop" would
/// make fmi2ExitInitializationMode fail.
fn no_stop_s(o: &Options) -> f64 {
    match o.mode {
        Mode::Sampled { rate_hz } => NO_STOP_S.min(o.limits.max_control_samples as f64 / rate_hz),
        Mode::EventLocated => NO_STOP_S,
    }
}

impl Instance {
    /// `fmi2Instantiate`: reads the system and the settings from `resource_dir` and checks
    /// them against `guid`.
    pub fn new(name: &str, guid: &str, resource_dir: &Path, logging_on: bool) -> Res<Self> {
        let text = read(resource_dir, SYSTEM_FILE)?;
        let settings = Settings::from_toml(&read(resource_dir, SETTINGS_FILE)?)?;
        let expected = description::guid(&text, settings);
        if guid != expected {
            return Err(format!(
                "GUID {guid} does not match the resources ({expected}): the model description and {SYSTEM_FILE} come from different exports"
            ));
        }
        let sys = airloop_config::parse(&text, SYSTEM_FILE).map_err(|e| e.to_string())?;
        let defaults = Params {
            thresholds: sys.controller.thresholds,
            mechanism: sys.controller.mechanism,
        };
        let ctl = sys
            .controller_for(defaults.mechanism, &defaults.thresholds)
            .map_err(|e| e.to_string())?;
        let vars = description::variables(&sys, settings);
        let owned = Box::new(Owned {
            opts: sys.simulation.clone(),
            sys,
            ctl,
        });
        Ok(Instance {
            name: name.to_string(),
            state: State::Instantiated,
            logging_on,
            settings,
            vars,
            defaults,
            params: defaults,
            built_with: None,
            tuned: false,
            start_s: 0.0,
            stop_s: None,
            rtol: None,
            stalled: false,
            sim: None,
            // SAFETY: `Box::into_raw` never returns null.
            owned: unsafe { NonNull::new_unchecked(Box::into_raw(owned)) },
            strings: Vec::new(),
        })
    }

    fn var(&self, vr: u32, base: Base) -> Res<&Var> {
        let v = vr
            .checked_sub(1)
            .and_then(|i| self.vars.get(i as usize))
            .ok_or_else(|| format!("value reference {vr} does not exist (1..={})", self.vars.len()))?;
        if v.base != base {
            return Err(format!(
                "value reference {vr} ({}) is a {:?}, not a {base:?}",
                v.name, v.base
            ));
        }
        Ok(v)
    }

    /// `fmi2SetupExperiment`.
    pub fn setup(&mut self, tolerance: Option<f64>, start_s: f64, stop_s: Option<f64>) -> Res<()> {
        if self.state != State::Instantiated {
            return Err(format!(
                "fmi2SetupExperiment in state {:?}: only after fmi2Instantiate",
                self.state
            ));
        }
        if !start_s.is_finite() {
            return Err(format!("startTime = {start_s}: must be finite"));
        }
        if let Some(s) = stop_s
            && !(s.is_finite() && s > start_s)
        {
            return Err(format!(
                "stopTime = {s}: must be finite and after startTime = {start_s}"
            ));
        }
        if let Some(t) = tolerance
            && !(t > 0.0 && t < 1.0)
        {
            return Err(format!("tolerance = {t}: must lie in (0, 1) (the integrator's rtol)"));
        }
        self.start_s = start_s;
        self.stop_s = stop_s;
        self.rtol = tolerance;
        self.built_with = None;
        self.sim = None;
        Ok(())
    }

    /// Builds the handle if there is none or the parameters changed.
    fn ensure_sim(&mut self) -> Res<&mut Sim> {
        if self.built_with != Some(self.params) || self.sim.is_none() {
            self.sim = None;
            let p = self.owned.as_ptr();
            // SAFETY: no handle exists (dropped just above), so nothing else borrows `*p`.
            let (net, opts, ctl) = unsafe {
                let o = &mut (*p).opts;
                *o = (*p).sys.simulation.clone();
                o.record_hz = None;
                o.record_from_s = 0.0;
                o.keep_cycle_times = false;
                if let Some(r) = self.rtol {
                    o.tolerances.rtol = r;
                }
                if let Mode::EventLocated = o.mode {
                    // The stepping API samples the controller; event location is not offered.
                    o.mode = Mode::Sampled { rate_hz: 1000.0 };
                }
                o.duration_s = match self.stop_s {
                    Some(s) => s - self.start_s,
                    None => no_stop_s(o),
                };
                if self.settings.with_controller {
                    (*p).ctl = (*p)
                        .sys
                        .controller_for(self.params.mechanism, &self.params.thresholds)
                        .map_err(|e| e.to_string())?;
                }
                (&(*p).sys.network, &(*p).opts, &mut (*p).ctl)
            };
            let sim = if self.settings.with_controller {
                Sim::Controlled(Cosim::with_controller(net, ctl, opts).map_err(|e| e.to_string())?)
            } else {
                Sim::Plant(Cosim::plant_only(net, opts).map_err(|e| e.to_string())?)
            };
            self.sim = Some(sim);
            self.built_with = Some(self.params);
            self.tuned = false;
            self.stalled = false;
        }
        Ok(self.sim.as_mut().expect("built above"))
    }

    /// `fmi2EnterInitializationMode`.
    pub fn enter_initialization(&mut self) -> Res<()> {
        if self.state != State::Instantiated {
            return Err(format!("fmi2EnterInitializationMode in state {:?}", self.state));
        }
        self.state = State::Initialization;
        Ok(())
    }

    /// `fmi2ExitInitializationMode`: the handle is built with the parameters set so far.
    pub fn exit_initialization(&mut self) -> Res<()> {
        if self.state != State::Initialization {
            return Err(format!("fmi2ExitInitializationMode in state {:?}", self.state));
        }
        self.ensure_sim()?;
        self.state = State::Stepping;
        Ok(())
    }

    /// `fmi2Terminate`.
    pub fn terminate(&mut self) -> Res<()> {
        match self.state {
            State::Stepping | State::Error => {
                self.state = State::Terminated;
                Ok(())
            }
            s => Err(format!("fmi2Terminate in state {s:?}")),
        }
    }

    /// `fmi2Reset`: back to the instantiated state with the start values, reusing the handle
    /// when the parameters it was built with are the defaults.
    pub fn reset(&mut self) -> Res<()> {
        self.params = self.defaults;
        self.stalled = false;
        self.state = State::Instantiated;
        if self.built_with == Some(self.defaults)
            && !self.tuned
            && let Some(sim) = &mut self.sim
        {
            return on_sim!(sim, s => s.reset()).map_err(|e| e.to_string());
        }
        self.sim = None;
        self.built_with = None;
        Ok(())
    }

    /// Current time of the importer's clock, s.
    pub fn time(&self) -> f64 {
        self.start_s + self.sim.as_ref().map_or(0.0, |s| on_sim!(s, c => c.time()))
    }

    pub fn stalled(&self) -> bool {
        self.stalled
    }

    /// `fmi2DoStep`.
    pub fn do_step(&mut self, current_s: f64, h_s: f64) -> Res<StepOutcome> {
        if self.state != State::Stepping {
            return Err(format!(
                "fmi2DoStep in state {:?}: only after fmi2ExitInitializationMode",
                self.state
            ));
        }
        if !(h_s.is_finite() && h_s >= 0.0) {
            return Err(format!("communicationStepSize = {h_s}: must be finite and >= 0"));
        }
        if self.stalled {
            return Err("the controller has stalled; fmi2Reset to start over".into());
        }
        let now = self.time();
        if !current_s.is_finite() || (current_s - now).abs() > 1e-9 * now.abs().max(1.0) {
            return Err(format!(
                "currentCommunicationPoint = {current_s} s, but the FMU is at {now} s"
            ));
        }
        let start = self.start_s;
        let sim = self.ensure_sim()?;
        let stop = on_sim!(sim, s => s.stop_time());
        // The importer's own clock sets the target (its `t + h` is the next communication
        // point it will name), never before the FMU's time.
        let mut target = (current_s - start + h_s).max(now - start);
        // The importer's clock accumulates steps: tolerate its round-off at the stop time.
        if target > stop && target - stop <= 1e-9 * stop.max(1.0) {
            target = stop;
        }
        match on_sim!(sim, s => s.step_to(target)) {
            Ok(()) => Ok(StepOutcome::Done),
            Err(CosimError::Stalled(r)) => {
                self.stalled = true;
                Ok(StepOutcome::Stalled(format!(
                    "the controller stalled at t = {:.6} s: {}",
                    r.t_s + start,
                    r.unmet_text
                )))
            }
            Err(e @ (CosimError::Sim(_) | CosimError::Failed)) => {
                self.state = State::Error;
                Err(e.to_string())
            }
            Err(e) => Err(e.to_string()),
        }
    }

    fn check_readable(&self) -> Res<()> {
        if self.state == State::Error {
            return Err("the FMU is in the error state after a failed step; fmi2Reset it".into());
        }
        Ok(())
    }

    /// `fmi2GetReal` of one variable.
    pub fn get_real(&mut self, vr: u32) -> Res<f64> {
        self.check_readable()?;
        let v = self.var(vr, Base::Real)?.source;
        let params = self.params;
        let sim = self.ensure_sim()?;
        Ok(on_sim!(sim, s => {
            let e = s.energy();
            match v {
                Source::Pressure(i) => s.pressures()[i],
                Source::Volume(i) => s.volumes()[i],
                Source::Angle(a) => s.bending_angles()[a],
                Source::OpenDegree(k) => s.open_degrees()[k],
                Source::PassageFlow(k) => s.passage_flows()[k],
                Source::PumpPower => s.pump_power_w(),
                Source::ValvePower => s.valve_power_w(),
                Source::Power => s.pump_power_w() + s.valve_power_w(),
                Source::PumpEnergy => e.pump_energy_j,
                Source::ValveEnergy => e.valve_energy_j,
                Source::Energy => e.pump_energy_j + e.valve_energy_j,
                Source::CycleStart => s.status().cycle_start_s,
                Source::PHigh => params.thresholds.p_high_pa,
                Source::PLow => params.thresholds.p_low_pa,
                Source::Dp => params.thresholds.dp_recirc_pa,
                _ => unreachable!("every Real source is listed"),
            }
        }))
    }

    /// `fmi2GetInteger` of one variable.
    pub fn get_integer(&mut self, vr: u32) -> Res<i32> {
        self.check_readable()?;
        let v = self.var(vr, Base::Integer)?.source;
        let sim = self.ensure_sim()?;
        match v {
            Source::Cycles => {
                let c = on_sim!(sim, s => s.cycles());
                i32::try_from(c).map_err(|_| format!("cycles = {c} exceeds an fmi2Integer"))
            }
            _ => unreachable!("every Integer source is listed"),
        }
    }

    /// `fmi2GetBoolean` of one variable: an input reads back as set (FMI 2.0 §2.1.7), a
    /// command of the controller inside as in force.
    pub fn get_boolean(&mut self, vr: u32) -> Res<bool> {
        self.check_readable()?;
        let v = self.var(vr, Base::Boolean)?.source;
        let sim = self.ensure_sim()?;
        Ok(on_sim!(sim, s => {
            let cmd = if s.controller_inside() { s.commands() } else { s.commands_set() };
            match v {
                Source::ValveCommand(i) => cmd.valves[i],
                Source::PumpCommand => cmd.pump,
                _ => unreachable!("every Boolean source is listed"),
            }
        }))
    }

    /// `fmi2GetString` of one variable: a pointer valid until the next call.
    pub fn get_string(&mut self, vr: u32) -> Res<*const std::ffi::c_char> {
        let v = self.var(vr, Base::String)?.source;
        let s = match v {
            Source::Mechanism => self.params.mechanism.as_str(),
            _ => unreachable!("every String source is listed"),
        };
        let c = CString::new(s).expect("mechanism names have no NUL");
        self.strings.push(c);
        Ok(self.strings.last().expect("pushed").as_ptr())
    }

    /// Clears the storage of strings handed out by earlier `fmi2GetString` calls.
    pub fn begin_get_strings(&mut self) {
        self.strings.clear();
    }

    fn check_parameter(&self, v: &Var) -> Res<()> {
        if v.causality != Causality::Parameter {
            return Err(format!("{} is an output: it cannot be set", v.name));
        }
        if !matches!(
            self.state,
            State::Instantiated | State::Initialization | State::Stepping
        ) {
            return Err(format!("{} cannot be set in state {:?}", v.name, self.state));
        }
        // SAFETY: a shared read of the system, which the handle only borrows shared.
        if unsafe { (*self.owned.as_ptr()).sys.controller.phases.is_some() } {
            return Err(format!(
                "{}: the system's controller is its own phase list ([[controller.phase]]), \
                 which the working-point parameters do not apply to",
                v.name
            ));
        }
        Ok(())
    }

    /// Takes the working point `new`: before stepping it is only stored (checked as a whole
    /// at fmi2ExitInitializationMode, so the order of the sets is free); while stepping it
    /// is checked now and handed to the controller inside, acting from its next sample
    /// ([`Cosim::set_working_point`]). A refused one changes nothing.
    fn take_params(&mut self, new: Params) -> Res<()> {
        if self.state == State::Stepping
            && let Some(Sim::Controlled(s)) = &mut self.sim
        {
            // SAFETY: a shared read of the layout; the handle borrows other fields.
            let layout = unsafe { &(*self.owned.as_ptr()).sys.layout };
            s.set_working_point(new.mechanism, layout, &new.thresholds)
                .map_err(|e| e.to_string())?;
            self.built_with = Some(new);
            self.tuned = true;
        }
        self.params = new;
        Ok(())
    }

    /// `fmi2SetReal` of one variable.
    pub fn set_real(&mut self, vr: u32, x: f64) -> Res<()> {
        self.set_reals(&[vr], &[x])
    }

    /// `fmi2SetReal`: the values of one call are taken together, so that a working point
    /// moved as a whole (p_high and p_low both up) is checked as a whole while stepping.
    pub fn set_reals(&mut self, vrs: &[u32], xs: &[f64]) -> Res<()> {
        let mut new = self.params;
        for (&vr, &x) in vrs.iter().zip(xs) {
            let v = self.var(vr, Base::Real)?;
            self.check_parameter(v)?;
            if !x.is_finite() {
                return Err(format!("{} = {x}: must be a finite number of Pa", v.name));
            }
            let th = &mut new.thresholds;
            match v.source {
                Source::PHigh => th.p_high_pa = x,
                Source::PLow => th.p_low_pa = x,
                Source::Dp => th.dp_recirc_pa = x,
                _ => unreachable!("every Real parameter is listed"),
            }
        }
        self.take_params(new)
    }

    /// `fmi2SetInteger`: this FMU has no Integer inputs or parameters.
    pub fn set_integer(&mut self, vr: u32, _x: i32) -> Res<()> {
        let v = self.var(vr, Base::Integer)?;
        Err(format!("{} is an output: it cannot be set", v.name))
    }

    /// `fmi2SetBoolean` of one variable.
    pub fn set_boolean(&mut self, vr: u32, on: bool) -> Res<()> {
        let v = self.var(vr, Base::Boolean)?;
        if v.causality != Causality::Input {
            return Err(format!(
                "{} is commanded by the controller inside (an output): it cannot be set",
                v.name
            ));
        }
        if matches!(self.state, State::Terminated | State::Error) {
            return Err(format!("{} cannot be set in state {:?}", v.name, self.state));
        }
        let source = v.source;
        let sim = self.ensure_sim()?;
        let Sim::Plant(s) = sim else {
            unreachable!("inputs exist in plant-only mode only")
        };
        match source {
            Source::ValveCommand(i) => s.set_valve(i, on),
            Source::PumpCommand => s.set_pump(on),
            _ => unreachable!("every Boolean input is listed"),
        }
        .map_err(|e| e.to_string())
    }

    /// `fmi2SetString` of one variable.
    pub fn set_string(&mut self, vr: u32, text: &str) -> Res<()> {
        let v = self.var(vr, Base::String)?;
        self.check_parameter(v)?;
        let name = v.name.clone();
        let m: Mechanism = text.parse().map_err(|e| format!("{name} = {text:?}: {e}"))?;
        let new = Params {
            mechanism: m,
            ..self.params
        };
        self.take_params(new).map_err(|e| format!("{name} = {text:?}: {e}"))
    }
}
