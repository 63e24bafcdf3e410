//! Trace calibration (issue 5, beyond the paper): fit chosen parameters of a [`Network`] so that
//! the simulated pressures match a measured trace.
//!
//! The residual is simulated minus measured absolute pressure of every measured node at every
//! measured time (the simulation is recorded at [`CalibrateOptions::record_hz`] and interpolated
//! linearly onto the measured times). It is minimized by Levenberg–Marquardt:
//! - parameters live in log space (`θ = ln x`), so they stay positive and the steps are relative;
//! - the Jacobian is a forward finite difference in θ (a relative step of
//!   [`CalibrateOptions::fd_step`]), each column one engine run;
//! - the damped normal equations `(JᵀJ + λ·diag JᵀJ) δ = −Jᵀr` are solved by Cholesky (nalgebra).
//!
//! The standard uncertainty of each parameter is the delta-method image of `σ²(JᵀJ)⁻¹` at the
//! optimum, `σ² = Σr²/(n − p)`: it assumes independent, equal-variance residuals (sensor noise)
//! and a model that can fit the data, so it says nothing about model error.
//!
//! The engine is run in [`Mode::EventLocated`] by default: with a 1 kHz sampled controller the
//! switching times move in 1 ms jumps as a parameter changes, which makes the residual a staircase
//! that finite differences cannot differentiate.
//!
//! Start close, or fit a short window: parameters that shift the timing of every later cycle
//! (the tank volume changes when the pump switches) make the residual of a long trace
//! multimodal. In the twin tests, a tank volume 10 % off converges on a 3 s window but ends in a
//! local minimum over 6 s.

use airloop_control::Controller;
use airloop_engine::{Mode, Options, SimError, Trace, simulate};
use airloop_model::{Curve, FlowLaw, Network, NodeKind, Reverse, ValveTiming};
use nalgebra::{DMatrix, DVector};

/// A network parameter to fit.
#[derive(Debug, Clone, PartialEq)]
pub enum FreeParam {
    /// Sonic conductance `C` (m³/(s·Pa)) of the ISO 6358 law of the passage called `passage`; a
    /// separate ISO 6358 reverse law is scaled by the same factor (directivity ratio kept).
    ValveC {
        /// Passage name.
        passage: String,
    },
    /// Free flow (kg/s) of the network's only pump, whose flow curve must be [`Curve::Linear`].
    PumpFreeFlow,
    /// Volume (m³) of the rigid node called `node`.
    TankVolume {
        /// Node name.
        node: String,
    },
    /// `τ_ON` (s) of the valve called `valve` ([`ValveTiming::Linear`]); `τ_OFF` moves with it,
    /// keeping the ratio `τ_OFF/τ_ON` (equal τ stay equal).
    ValveTau {
        /// Valve name.
        valve: String,
    },
}

impl std::fmt::Display for FreeParam {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            FreeParam::ValveC { passage } => write!(f, "C of passage \"{passage}\" [m³/(s·Pa)]"),
            FreeParam::PumpFreeFlow => write!(f, "pump free flow [kg/s]"),
            FreeParam::TankVolume { node } => write!(f, "volume of node \"{node}\" [m³]"),
            FreeParam::ValveTau { valve } => write!(f, "τ_ON of valve \"{valve}\" [s]"),
        }
    }
}

/// The measured pressure of one node.
#[derive(Debug, Clone, PartialEq)]
pub struct MeasuredNode {
    /// Node name in the network.
    pub node: String,
    /// Absolute pressure, Pa, one per measured time.
    pub p_abs_pa: Vec<f64>,
}

/// A measured trace: times and the pressures of chosen nodes.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct MeasuredTrace {
    /// Sample times, s (t = 0 is the start of the simulation), strictly increasing.
    pub t_s: Vec<f64>,
    /// The measured nodes.
    pub nodes: Vec<MeasuredNode>,
}

impl MeasuredTrace {
    /// The pressures of `nodes` taken from an engine trace, every `stride`-th sample.
    pub fn from_trace(trace: &Trace, nodes: &[&str], stride: usize) -> Result<Self, CalibrateError> {
        let stride = stride.max(1);
        let mut out = MeasuredTrace {
            t_s: trace.t_s.iter().step_by(stride).copied().collect(),
            nodes: Vec::with_capacity(nodes.len()),
        };
        for &name in nodes {
            let p = trace.pressure(name).ok_or_else(|| CalibrateError::UnknownNode {
                node: name.to_string(),
                known: trace.node_names.join(", "),
            })?;
            out.nodes.push(MeasuredNode {
                node: name.to_string(),
                p_abs_pa: p.iter().step_by(stride).copied().collect(),
            });
        }
        Ok(out)
    }

    /// Number of residuals (samples × nodes).
    pub fn len(&self) -> usize {
        self.t_s.len() * self.nodes.len()
    }

    /// True when there is nothing to fit.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// Options of [`calibrate`].
#[derive(Debug, Clone, PartialEq)]
pub struct CalibrateOptions {
    /// Engine options; `duration_s`, `record_hz` and `record_from_s` are set by the calibration.
    pub sim: Options,
    /// Rate the simulation is recorded at before interpolation onto the measured times, Hz. A
    /// multiple of the measurement rate makes the interpolation exact.
    pub record_hz: f64,
    /// Relative finite-difference step (a step in `ln x`).
    pub fd_step: f64,
    /// Most Levenberg–Marquardt iterations (Jacobian evaluations).
    pub max_iterations: usize,
    /// Converged when an accepted step changes every parameter by less than this, relative.
    pub x_tol: f64,
    /// Converged when an accepted step lowers the sum of squares by less than this fraction.
    pub f_tol: f64,
    /// Starting damping λ.
    pub lambda0: f64,
    /// Most samples one simulation may record (`record_hz` × the last measured time): every
    /// residual evaluation stores a dense trace that long, so a longer one is refused before
    /// any simulation (default [`DEFAULT_MAX_RECORD_SAMPLES`]).
    pub max_record_samples: usize,
}

/// Default bound on the samples of one calibration run's record: 2 million is 33 min at 1 kHz,
/// beyond what a calibration can fit (see the module docs: fit a short window), and keeps each
/// record of a network with a dozen nodes within a few hundred MB.
pub const DEFAULT_MAX_RECORD_SAMPLES: usize = 2_000_000;

impl Default for CalibrateOptions {
    fn default() -> Self {
        Self {
            sim: Options {
                mode: Mode::EventLocated,
                keep_cycle_times: false,
                ..Options::default()
            },
            record_hz: 1000.0,
            fd_step: 1e-4,
            max_iterations: 30,
            x_tol: 1e-6,
            f_tol: 1e-10,
            lambda0: 1e-3,
            max_record_samples: DEFAULT_MAX_RECORD_SAMPLES,
        }
    }
}

/// One fitted parameter.
#[derive(Debug, Clone, PartialEq)]
pub struct FittedParam {
    /// Which parameter.
    pub param: FreeParam,
    /// Its value in the network given to [`calibrate`] (SI).
    pub initial: f64,
    /// The fitted value (SI).
    pub value: f64,
    /// Standard uncertainty of `value` (SI), from `σ²(JᵀJ)⁻¹`.
    pub std_uncertainty: f64,
}

/// The result of a calibration.
#[derive(Debug, Clone)]
pub struct CalibrationResult {
    /// Fitted parameters in the order of `free`.
    pub params: Vec<FittedParam>,
    /// The network with the fitted values.
    pub network: Network,
    /// RMS residual at the start, Pa.
    pub initial_rms_pa: f64,
    /// RMS residual at the optimum, Pa.
    pub rms_pa: f64,
    /// Number of residuals.
    pub n_residuals: usize,
    /// Levenberg–Marquardt iterations done.
    pub iterations: usize,
    /// Engine runs done.
    pub simulations: usize,
    /// Whether a convergence test (step or cost change) was met.
    pub converged: bool,
    /// Correlation matrix of the (log) parameters, row-major `p × p`.
    pub correlation: Vec<f64>,
}

/// Why a calibration could not be done.
#[derive(Debug, thiserror::Error)]
pub enum CalibrateError {
    /// No parameter to fit.
    #[error("no free parameter given: name at least one (valve C, pump free flow, tank volume, valve τ)")]
    NoFreeParams,
    /// A parameter named twice.
    #[error("free parameter {param} is listed twice")]
    DuplicateParam {
        /// The parameter.
        param: FreeParam,
    },
    /// A passage name the network does not have.
    #[error("no passage called \"{passage}\"; the network has [{known}]")]
    UnknownPassage {
        /// The name given.
        passage: String,
        /// The names there are.
        known: String,
    },
    /// A node name the network (or trace) does not have.
    #[error("no node called \"{node}\"; there are [{known}]")]
    UnknownNode {
        /// The name given.
        node: String,
        /// The names there are.
        known: String,
    },
    /// A valve name the network does not have.
    #[error("no valve called \"{valve}\"; the network has [{known}]")]
    UnknownValve {
        /// The name given.
        valve: String,
        /// The names there are.
        known: String,
    },
    /// The network has no such parameter (e.g. `C` of a quartic law).
    #[error("{param}: {reason}")]
    NotInNetwork {
        /// The parameter.
        param: FreeParam,
        /// What the network has instead.
        reason: String,
    },
    /// The parameter's current value cannot start a log-space fit.
    #[error("{param} is {value}: a fitted parameter must start positive and finite")]
    NonPositiveStart {
        /// The parameter.
        param: FreeParam,
        /// Its value.
        value: f64,
    },
    /// The measured trace cannot be fitted.
    #[error("measured trace: {what}")]
    BadTrace {
        /// What is wrong, naming the column and sample.
        what: String,
    },
    /// Fewer residuals than parameters + 1.
    #[error("{n_residuals} measured values cannot determine {n_params} parameters and a residual variance")]
    TooFewSamples {
        /// Residuals.
        n_residuals: usize,
        /// Parameters.
        n_params: usize,
    },
    /// An option out of range.
    #[error("option {name} = {value}: allowed {allowed}")]
    InvalidOption {
        /// The option.
        name: &'static str,
        /// Its value.
        value: f64,
        /// What is allowed.
        allowed: &'static str,
    },
    /// The simulation would record more samples than allowed (refused before it starts).
    #[error(
        "simulating up to the last measured time {t_last_s} s at {record_hz} Hz would record {samples:.3e} samples, above the limit of {max_samples}; fit a shorter window of the log or raise the limit"
    )]
    TooLong {
        /// Last measured time, s.
        t_last_s: f64,
        /// Record rate, Hz.
        record_hz: f64,
        /// Samples it would record.
        samples: f64,
        /// The bound ([`CalibrateOptions::max_record_samples`]).
        max_samples: usize,
    },
    /// A parameter the measured pressures do not depend on.
    #[error("{param} does not affect the measured pressures (zero sensitivity): it cannot be fitted from this trace")]
    NotIdentifiable {
        /// The parameter.
        param: FreeParam,
    },
    /// The simulation at the starting parameters failed.
    #[error("simulation with the starting parameters failed: {0}")]
    Sim(#[from] SimError),
    /// The simulation at the starting parameters stopped before the last measured time.
    #[error("the simulation stopped at t = {t_end_s} s, before the last measured time {t_last_s} s{detail}")]
    ShortRun {
        /// Where it stopped, s.
        t_end_s: f64,
        /// Last measured time, s.
        t_last_s: f64,
        /// Why (a controller stall), if known.
        detail: String,
    },
}

/// Where a free parameter sits in the network.
#[derive(Debug, Clone, Copy)]
enum Slot {
    PassageC(usize),
    PumpFlow(usize),
    NodeVolume(usize),
    ValveTau(usize),
}

fn known<'a>(names: impl Iterator<Item = &'a String>) -> String {
    names.map(String::as_str).collect::<Vec<_>>().join(", ")
}

fn locate(net: &Network, param: &FreeParam) -> Result<(Slot, f64), CalibrateError> {
    let not_in = |reason: String| CalibrateError::NotInNetwork {
        param: param.clone(),
        reason,
    };
    match param {
        FreeParam::ValveC { passage } => {
            let i =
                net.passages
                    .iter()
                    .position(|p| &p.name == passage)
                    .ok_or_else(|| CalibrateError::UnknownPassage {
                        passage: passage.clone(),
                        known: known(net.passages.iter().map(|p| &p.name)),
                    })?;
            match &net.passages[i].forward {
                FlowLaw::Iso6358(l) => Ok((Slot::PassageC(i), l.c_m3_per_s_pa)),
                FlowLaw::Quartic(_) => Err(not_in("the passage has a quartic law (S38), not ISO 6358: no C".into())),
                FlowLaw::Tabulated(_) => Err(not_in("the passage has a tabulated law, not ISO 6358: no C".into())),
            }
        }
        FreeParam::PumpFreeFlow => {
            if net.pumps.len() != 1 {
                return Err(not_in(format!(
                    "the network has {} pumps; this parameter needs exactly one",
                    net.pumps.len()
                )));
            }
            match &net.pumps[0].flow {
                Curve::Linear { at_zero, .. } => Ok((Slot::PumpFlow(0), *at_zero)),
                _ => Err(not_in(
                    "the pump's flow curve is not linear (free flow falling to zero)".into(),
                )),
            }
        }
        FreeParam::TankVolume { node } => {
            let i = net.node(node).ok_or_else(|| CalibrateError::UnknownNode {
                node: node.clone(),
                known: known(net.nodes.iter().map(|n| &n.name)),
            })?;
            match net.nodes[i].kind {
                NodeKind::Rigid { volume_m3 } => Ok((Slot::NodeVolume(i), volume_m3)),
                NodeKind::Chamber => Err(not_in(
                    "the node is an actuator chamber (volume from its model), not a rigid tank".into(),
                )),
            }
        }
        FreeParam::ValveTau { valve } => {
            let i = net.valve(valve).ok_or_else(|| CalibrateError::UnknownValve {
                valve: valve.clone(),
                known: known(net.valves.iter().map(|v| &v.name)),
            })?;
            match net.valves[i].timing {
                ValveTiming::Linear { tau_on_s, .. } => Ok((Slot::ValveTau(i), tau_on_s)),
                ValveTiming::Ideal => Err(not_in("the valve is ideal (instant): it has no τ".into())),
            }
        }
    }
}

/// Writes `value` into `slot`; `start` is the network's starting value (for ratios kept fixed).
fn apply(net: &mut Network, slot: Slot, start: f64, value: f64) {
    match slot {
        Slot::PassageC(i) => {
            let p = &mut net.passages[i];
            if let FlowLaw::Iso6358(l) = &mut p.forward {
                l.c_m3_per_s_pa = value;
            }
            if let Reverse::Law(FlowLaw::Iso6358(l)) = &mut p.reverse {
                l.c_m3_per_s_pa *= value / start;
            }
        }
        Slot::PumpFlow(i) => {
            if let Curve::Linear { at_zero, .. } = &mut net.pumps[i].flow {
                *at_zero = value;
            }
        }
        Slot::NodeVolume(i) => net.nodes[i].kind = NodeKind::Rigid { volume_m3: value },
        Slot::ValveTau(i) => {
            if let ValveTiming::Linear { tau_on_s, tau_off_s } = &mut net.valves[i].timing {
                *tau_off_s *= value / start;
                *tau_on_s = value;
            }
        }
    }
}

/// The current value (SI) of `param` in `net`: the value a calibration would start from.
pub fn param_value(net: &Network, param: &FreeParam) -> Result<f64, CalibrateError> {
    locate(net, param).map(|(_, v)| v)
}

/// Sets `param` of `net` to `value` (SI), as the calibration does at every step: a separate
/// ISO 6358 reverse law keeps its ratio to the forward `C`, and `τ_OFF` its ratio to `τ_ON`.
/// A value that is not positive and finite is refused (the fit works in `ln x`).
pub fn set_param(net: &mut Network, param: &FreeParam, value: f64) -> Result<(), CalibrateError> {
    let (slot, current) = locate(net, param)?;
    if !(value > 0.0 && value.is_finite()) {
        return Err(CalibrateError::NonPositiveStart {
            param: param.clone(),
            value,
        });
    }
    if !(current > 0.0 && current.is_finite()) {
        return Err(CalibrateError::NonPositiveStart {
            param: param.clone(),
            value: current,
        });
    }
    apply(net, slot, current, value);
    Ok(())
}

fn check_trace(net: &Network, m: &MeasuredTrace) -> Result<Vec<usize>, CalibrateError> {
    let bad = |what: String| Err(CalibrateError::BadTrace { what });
    if m.t_s.is_empty() {
        return bad("no samples (t_s is empty)".into());
    }
    if m.nodes.is_empty() {
        return bad("no measured node".into());
    }
    for (k, &t) in m.t_s.iter().enumerate() {
        if !(t.is_finite() && t >= 0.0) {
            return bad(format!("t_s[{k}] = {t}: times must be finite and >= 0 s"));
        }
        if k > 0 && !(t > m.t_s[k - 1]) {
            return bad(format!(
                "t_s[{k}] = {t} s after {} s: times must strictly increase",
                m.t_s[k - 1]
            ));
        }
    }
    let mut idx = Vec::with_capacity(m.nodes.len());
    for s in &m.nodes {
        let i = net.node(&s.node).ok_or_else(|| CalibrateError::UnknownNode {
            node: s.node.clone(),
            known: known(net.nodes.iter().map(|n| &n.name)),
        })?;
        if idx.contains(&i) {
            return bad(format!("node \"{}\" is measured twice", s.node));
        }
        if s.p_abs_pa.len() != m.t_s.len() {
            return bad(format!(
                "node \"{}\" has {} pressures for {} times",
                s.node,
                s.p_abs_pa.len(),
                m.t_s.len()
            ));
        }
        if let Some((k, p)) = s
            .p_abs_pa
            .iter()
            .enumerate()
            .find(|(_, p)| !(p.is_finite() && **p > 0.0))
        {
            return bad(format!(
                "node \"{}\" p_abs_pa[{k}] = {p}: absolute pressure must be finite and > 0 Pa",
                s.node
            ));
        }
        idx.push(i);
    }
    Ok(idx)
}

fn check_options(o: &CalibrateOptions) -> Result<(), CalibrateError> {
    let bad = |name, value, allowed| Err(CalibrateError::InvalidOption { name, value, allowed });
    if !(o.record_hz > 0.0 && o.record_hz.is_finite()) {
        return bad("record_hz", o.record_hz, "> 0 Hz, finite");
    }
    if !(o.fd_step > 0.0 && o.fd_step < 0.1) {
        return bad("fd_step", o.fd_step, "in (0, 0.1)");
    }
    if o.max_iterations == 0 {
        return bad("max_iterations", 0.0, ">= 1");
    }
    if !(o.x_tol >= 0.0 && o.f_tol >= 0.0) {
        return bad("x_tol / f_tol", o.x_tol.min(o.f_tol), ">= 0");
    }
    if !(o.lambda0 > 0.0 && o.lambda0.is_finite()) {
        return bad("lambda0", o.lambda0, "> 0, finite");
    }
    Ok(())
}

/// Everything one residual evaluation needs.
struct Problem<'a, F> {
    base: &'a Network,
    slots: Vec<Slot>,
    start: Vec<f64>,
    factory: F,
    measured: &'a MeasuredTrace,
    node_idx: Vec<usize>,
    opts: Options,
    runs: usize,
}

/// Why a residual could not be evaluated.
enum EvalError {
    Sim(SimError),
    Short { t_end_s: f64, detail: String },
}

impl<C: Controller, F: Fn() -> C> Problem<'_, F> {
    fn network(&self, theta: &DVector<f64>) -> Network {
        let mut net = self.base.clone();
        for (j, &slot) in self.slots.iter().enumerate() {
            apply(&mut net, slot, self.start[j], theta[j].exp());
        }
        net
    }

    fn residual(&mut self, theta: &DVector<f64>) -> Result<DVector<f64>, EvalError> {
        let net = self.network(theta);
        let mut ctrl = (self.factory)();
        self.runs += 1;
        let out = simulate(&net, &mut ctrl, &self.opts).map_err(EvalError::Sim)?;
        let t_last = *self.measured.t_s.last().unwrap_or(&0.0);
        let trace = out.trace.unwrap_or_default();
        if out.t_end_s < t_last || trace.t_s.last().is_none_or(|&t| t < t_last - 1e-9) {
            return Err(EvalError::Short {
                t_end_s: out.t_end_s,
                detail: out
                    .stall
                    .map(|s| format!(": controller stalled in phase {} ({})", s.phase, s.unmet_text))
                    .unwrap_or_default(),
            });
        }
        let m = self.measured;
        let n_t = m.t_s.len();
        let mut r = DVector::zeros(m.len());
        let ts = &trace.t_s;
        let last = ts.len() - 1;
        for (i, &t) in m.t_s.iter().enumerate() {
            // Linear interpolation between the record samples around t.
            let k1 = ts.partition_point(|&x| x < t).min(last);
            let k0 = k1.saturating_sub(1);
            let w = if ts[k1] > ts[k0] {
                ((t - ts[k0]) / (ts[k1] - ts[k0])).clamp(0.0, 1.0)
            } else {
                0.0
            };
            for (s, series) in m.nodes.iter().enumerate() {
                let sim = &trace.p_abs_pa[self.node_idx[s]];
                r[s * n_t + i] = sim[k0] + w * (sim[k1] - sim[k0]) - series.p_abs_pa[i];
            }
        }
        Ok(r)
    }
}

/// Fits the `free` parameters of `network` so that simulations under a fresh controller from
/// `controller_factory` (one per run) reproduce `measured`. See the module docs for the method.
pub fn calibrate<C: Controller>(
    network: &Network,
    controller_factory: impl Fn() -> C,
    measured: &MeasuredTrace,
    free: &[FreeParam],
    options: &CalibrateOptions,
) -> Result<CalibrationResult, CalibrateError> {
    check_options(options)?;
    if free.is_empty() {
        return Err(CalibrateError::NoFreeParams);
    }
    for (j, p) in free.iter().enumerate() {
        if free[..j].contains(p) {
            return Err(CalibrateError::DuplicateParam { param: p.clone() });
        }
    }
    let mut slots = Vec::with_capacity(free.len());
    let mut start = Vec::with_capacity(free.len());
    for p in free {
        let (slot, value) = locate(network, p)?;
        if !(value > 0.0 && value.is_finite()) {
            return Err(CalibrateError::NonPositiveStart {
                param: p.clone(),
                value,
            });
        }
        slots.push(slot);
        start.push(value);
    }
    let node_idx = check_trace(network, measured)?;
    let n = measured.len();
    let np = free.len();
    if n <= np {
        return Err(CalibrateError::TooFewSamples {
            n_residuals: n,
            n_params: np,
        });
    }
    let t_last = *measured.t_s.last().unwrap_or(&0.0);
    let samples = (t_last * options.record_hz).ceil() + 2.0;
    if samples > options.max_record_samples as f64 {
        return Err(CalibrateError::TooLong {
            t_last_s: t_last,
            record_hz: options.record_hz,
            samples,
            max_samples: options.max_record_samples,
        });
    }
    let sim = Options {
        // One record interval past the last measured time, so interpolation never extrapolates.
        duration_s: t_last + 1.0 / options.record_hz,
        record_hz: Some(options.record_hz),
        record_from_s: 0.0,
        ..options.sim.clone()
    };
    let mut prob = Problem {
        base: network,
        slots,
        start: start.clone(),
        factory: controller_factory,
        measured,
        node_idx,
        opts: sim,
        runs: 0,
    };

    let mut theta = DVector::from_iterator(np, start.iter().map(|v| v.ln()));
    let mut r = match prob.residual(&theta) {
        Ok(r) => r,
        Err(EvalError::Sim(e)) => return Err(CalibrateError::Sim(e)),
        Err(EvalError::Short { t_end_s, detail }) => {
            return Err(CalibrateError::ShortRun {
                t_end_s,
                t_last_s: t_last,
                detail,
            });
        }
    };
    let mut cost = r.norm_squared();
    let initial_rms_pa = (cost / n as f64).sqrt();
    let mut lambda = options.lambda0;
    let mut converged = cost == 0.0;
    let mut iterations = 0;
    let mut jac = DMatrix::zeros(n, np);
    let mut jac_at_theta = false;
    while !converged && iterations < options.max_iterations {
        iterations += 1;
        jacobian(&mut prob, &theta, &r, options.fd_step, &mut jac, free)?;
        jac_at_theta = true;
        let a = jac.transpose() * &jac;
        let g = jac.transpose() * &r;
        let mut accepted = false;
        while lambda < 1e12 {
            let mut damped = a.clone();
            for j in 0..np {
                damped[(j, j)] += lambda * a[(j, j)];
            }
            let Some(chol) = damped.cholesky() else {
                lambda *= 10.0;
                continue;
            };
            let mut delta = -chol.solve(&g);
            // At most a factor e per step: a wild trial point may not even simulate.
            let big = delta.amax();
            if big > 1.0 {
                delta /= big;
            }
            let trial = &theta + &delta;
            match prob.residual(&trial) {
                Ok(rt) => {
                    let ct = rt.norm_squared();
                    if ct < cost {
                        let drop = (cost - ct) / cost;
                        theta = trial;
                        r = rt;
                        cost = ct;
                        lambda = (lambda / 10.0).max(1e-12);
                        accepted = true;
                        jac_at_theta = false;
                        converged = delta.amax() < options.x_tol || drop < options.f_tol || cost == 0.0;
                        break;
                    }
                    lambda *= 10.0;
                }
                // A trial the engine cannot run (or whose controller stalls) is a bad step.
                Err(_) => lambda *= 10.0,
            }
        }
        if !accepted {
            // No step lowers the cost: the gradient is at the finite-difference noise floor.
            converged = g.amax() <= 1e-8 * cost.max(f64::MIN_POSITIVE) || lambda >= 1e12;
            break;
        }
    }
    if !jac_at_theta {
        jacobian(&mut prob, &theta, &r, options.fd_step, &mut jac, free)?;
    }
    let a = jac.transpose() * &jac;
    let sigma2 = cost / (n - np) as f64;
    let cov = a
        .clone()
        .try_inverse()
        .unwrap_or_else(|| DMatrix::from_element(np, np, f64::NAN))
        * sigma2;
    let network = prob.network(&theta);
    let params = free
        .iter()
        .enumerate()
        .map(|(j, p)| {
            let value = theta[j].exp();
            FittedParam {
                param: p.clone(),
                initial: start[j],
                value,
                // d x = x dθ: the log-space variance maps to a relative one.
                std_uncertainty: value * cov[(j, j)].max(0.0).sqrt(),
            }
        })
        .collect();
    let mut correlation = vec![0.0; np * np];
    for i in 0..np {
        for j in 0..np {
            correlation[i * np + j] = cov[(i, j)] / (cov[(i, i)] * cov[(j, j)]).sqrt();
        }
    }
    Ok(CalibrationResult {
        params,
        network,
        initial_rms_pa,
        rms_pa: (cost / n as f64).sqrt(),
        n_residuals: n,
        iterations,
        simulations: prob.runs,
        converged,
        correlation,
    })
}

/// Forward-difference Jacobian of the residual in log space.
fn jacobian<C: Controller, F: Fn() -> C>(
    prob: &mut Problem<'_, F>,
    theta: &DVector<f64>,
    r: &DVector<f64>,
    h: f64,
    jac: &mut DMatrix<f64>,
    free: &[FreeParam],
) -> Result<(), CalibrateError> {
    for j in 0..theta.len() {
        let mut tp = theta.clone();
        tp[j] += h;
        // A one-sided step that the engine cannot run is retried on the other side.
        let (rp, step) = match prob.residual(&tp) {
            Ok(rp) => (rp, h),
            Err(_) => {
                tp[j] = theta[j] - h;
                match prob.residual(&tp) {
                    Ok(rp) => (rp, -h),
                    Err(EvalError::Sim(e)) => return Err(CalibrateError::Sim(e)),
                    Err(EvalError::Short { t_end_s, detail }) => {
                        return Err(CalibrateError::ShortRun {
                            t_end_s,
                            t_last_s: *prob.measured.t_s.last().unwrap_or(&0.0),
                            detail,
                        });
                    }
                }
            }
        };
        let col = (rp - r) / step;
        if col.amax() == 0.0 {
            return Err(CalibrateError::NotIdentifiable { param: free[j].clone() });
        }
        jac.set_column(j, &col);
    }
    Ok(())
}
