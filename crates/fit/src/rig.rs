//! Virtual test rig (docs/model.md §11 EXTENSION): the seed's bench procedures (Supplementary Notes
//! 10–12) simulated with the real engine, sampled at 1 kHz, with optional Gaussian sensor noise,
//! written out as CSV in exactly the log formats of [`crate::log`]. Fitting a rig log and
//! recovering the parameters the rig used is a twin experiment. The fits share the model's flow
//! and valve laws with the engine, but not its integration: they recover flows from sampled
//! pressures by differentiation (S36, S37, S39), so a pass also tests the engine's integration,
//! event location and recording.
//!
//! | procedure | function | log | reader |
//! | --- | --- | --- | --- |
//! | rigid tank inflated from the atmosphere by the pump (S35) | [`pump_test`] | `t_s,p_tank_kpa,power_w` | [`crate::read_pump_log`] |
//! | two-tank test, valve fully open, one test per `p_low` (S37) | [`flow_test`] | `test,t_s,p_high_kpa,p_low_kpa` | [`crate::read_flow_log`] |
//! | tank venting through a pulsed valve (S39–S41) | [`valve_test`] | `test,pulse_s,t_s,p_tank_kpa` | [`crate::read_valve_pulse_log`] |
//!
//! Noise is added to every logged pressure (σ in kPa); power is logged exactly.

use airloop_control::{Commands, Condition, Controller, Status};
use airloop_engine::{Mode, Options, SimError, Trace, simulate};
use airloop_model::{Air, FlowLaw, Network, Node, NodeKind, Passage, Port, Pump, Reverse, Valve, ValveTiming};
use std::fmt::Write as _;

/// Sample rate of every rig log, Hz (the seed's dSPACE rate).
pub const SAMPLE_HZ: f64 = 1000.0;
/// Upstream tank start of a flow test, gauge Pa (Supplementary Note 11: about 130 kPa) …
pub const FLOW_START_GAUGE_PA: f64 = 130e3;
/// … but at least this far above `p_low`, Pa, so every test spans a useful pressure range.
pub const FLOW_START_MARGIN_PA: f64 = 30e3;
/// A flow test ends at the first sample with `p_high − p_low` below this, Pa (the seed's procedure).
pub const FLOW_STOP_DIFFERENCE_PA: f64 = 2e3;
/// Volume of the downstream tank that holds `p_low` in a flow test, m³: large enough that the
/// air from a 10 L tank raises it by about a pascal.
pub const FLOW_LOW_TANK_M3: f64 = 1e3;
/// Longest flow test before the rig gives up, s.
pub const FLOW_MAX_DURATION_S: f64 = 3600.0;
/// Length of a valve pulse test record, s (command ON at 0, OFF at Δt).
pub const VALVE_RECORD_S: f64 = 1.0;

/// Default bound on the samples one rig log may hold (all its tests together): 2 million
/// samples is 33 min at 1 kHz, far beyond any bench procedure of the seed (a pump test is a
/// minute), and keeps the record and the CSV text of a log within a few hundred MB.
pub const DEFAULT_MAX_SAMPLES: usize = 2_000_000;

/// Length of one engine run in a flow test, s; runs are chained until the tanks equalize.
const FLOW_CHUNK_S: f64 = 40.0;

/// A bench setup the rig cannot simulate.
#[derive(Debug, thiserror::Error)]
pub enum RigError {
    /// A parameter outside its allowed range.
    #[error("{name} = {value}: allowed {allowed}")]
    InvalidParameter {
        /// The parameter.
        name: &'static str,
        /// Its value.
        value: f64,
        /// What is allowed.
        allowed: &'static str,
    },
    /// A flow test did not reach `p_high − p_low < 2 kPa` in [`FLOW_MAX_DURATION_S`].
    #[error(
        "flow test at p_low = {p_low_gauge_kpa} kPa: p_high − p_low still {difference_kpa:.3} kPa after {duration_s} s (the passage conducts too little)"
    )]
    NotEqualized {
        /// The test's downstream pressure, gauge kPa.
        p_low_gauge_kpa: f64,
        /// Pressure difference at the end, kPa.
        difference_kpa: f64,
        /// Simulated time, s.
        duration_s: f64,
    },
    /// The log would hold more samples than allowed: the work is refused before it starts
    /// (or, for flow tests whose length is not known in advance, when the bound is reached).
    #[error(
        "{what} would log {samples:.3e} samples at {rate_hz} Hz, above the limit of {max_samples} samples; shorten it or raise the limit"
    )]
    TooManySamples {
        /// What is too long (e.g. "a pump test of 1e5 s").
        what: String,
        /// Samples it would log (at least).
        samples: f64,
        /// The sample rate, Hz.
        rate_hz: f64,
        /// The bound.
        max_samples: usize,
    },
    /// The engine refused or failed the run.
    #[error("engine: {0}")]
    Sim(#[from] SimError),
}

/// A rig log and the truth it was simulated with.
#[derive(Debug, Clone, PartialEq)]
pub struct RigLog<T> {
    /// The log, CSV text in the documented format.
    pub csv: String,
    /// What the rig used.
    pub truth: T,
}

/// Truth of a [`pump_test`].
#[derive(Debug, Clone, PartialEq)]
pub struct PumpTruth {
    /// The pump as simulated (inlet the atmosphere, outlet the tank).
    pub pump: Pump,
    /// Tank volume, m³.
    pub tank_volume_m3: f64,
}

/// Truth of a [`flow_test`].
#[derive(Debug, Clone, PartialEq)]
pub struct FlowTruth {
    /// The passage's full-open flow law.
    pub law: FlowLaw,
    /// Upstream tank volume, m³.
    pub v_high_m3: f64,
    /// Per test: `(p_low, p_high at the start)`, gauge kPa.
    pub tests_gauge_kpa: Vec<(f64, f64)>,
}

/// Truth of a [`valve_test`].
#[derive(Debug, Clone, PartialEq)]
pub struct ValveTruth {
    /// The valve's full-open flow law.
    pub law: FlowLaw,
    /// The valve's timing.
    pub timing: ValveTiming,
    /// Tank volume, m³.
    pub tank_volume_m3: f64,
    /// Tank pressure at the start of every pulse, gauge kPa.
    pub p0_gauge_kpa: f64,
    /// Pulse lengths Δt, s.
    pub pulse_lengths_s: Vec<f64>,
}

/// Deterministic Gaussian sensor noise (splitmix64 and Box–Muller): the same seed gives the same
/// log on every machine, without a random-number dependency.
#[derive(Debug, Clone)]
pub struct SensorNoise {
    state: u64,
    spare: Option<f64>,
    sigma: f64,
}

impl SensorNoise {
    /// Noise of standard deviation `sigma` (any unit; 0 gives exact zeros).
    pub fn new(seed: u64, sigma: f64) -> Self {
        Self {
            state: seed,
            spare: None,
            sigma,
        }
    }

    fn uniform(&mut self) -> f64 {
        self.state = self.state.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.state;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^= z >> 31;
        // In (0, 1): the logarithm of Box–Muller never sees 0.
        ((z >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    }

    /// One sample.
    pub fn sample(&mut self) -> f64 {
        if self.sigma == 0.0 {
            return 0.0;
        }
        if let Some(s) = self.spare.take() {
            return s * self.sigma;
        }
        let (u1, u2) = (self.uniform(), self.uniform());
        let r = (-2.0 * u1.ln()).sqrt();
        let a = std::f64::consts::TAU * u2;
        self.spare = Some(r * a.sin());
        r * a.cos() * self.sigma
    }
}

/// Runs the pump all the time; no valves.
struct PumpOn;

impl Controller for PumpOn {
    fn update(&mut self, _t_s: f64, _p: &[f64], cmd: &mut Commands) {
        cmd.pump = true;
    }
    fn watch(&self, _out: &mut Vec<Condition>) {}
    fn status(&self) -> Status {
        Status::default()
    }
}

/// Valve 0 commanded ON at t = 0 and OFF at `off_s` (never, when `None`).
struct Pulse {
    off_s: Option<f64>,
}

/// Slack on the OFF time so that an update at the deadline acts despite clock round-off.
const T_EPS_S: f64 = 1e-9;

impl Controller for Pulse {
    fn update(&mut self, t_s: f64, _p: &[f64], cmd: &mut Commands) {
        cmd.valves[0] = self.off_s.is_none_or(|off| t_s + T_EPS_S < off);
    }
    fn watch(&self, _out: &mut Vec<Condition>) {}
    fn status(&self) -> Status {
        Status::default()
    }
    fn next_deadline(&self, t_s: f64) -> Option<f64> {
        self.off_s.filter(|off| t_s + T_EPS_S < *off)
    }
}

fn check(name: &'static str, value: f64, ok: bool, allowed: &'static str) -> Result<(), RigError> {
    if ok {
        Ok(())
    } else {
        Err(RigError::InvalidParameter { name, value, allowed })
    }
}

fn check_noise(noise_kpa: f64) -> Result<(), RigError> {
    check(
        "noise_kpa",
        noise_kpa,
        noise_kpa >= 0.0 && noise_kpa.is_finite(),
        ">= 0 kPa, finite",
    )
}

/// Refuses a log of `seconds` at [`SAMPLE_HZ`] above `max_samples`, before any work is done.
fn check_samples(what: impl FnOnce() -> String, seconds: f64, max_samples: usize) -> Result<(), RigError> {
    let samples = seconds * SAMPLE_HZ;
    if samples > max_samples as f64 {
        return Err(RigError::TooManySamples {
            what: what(),
            samples,
            rate_hz: SAMPLE_HZ,
            max_samples,
        });
    }
    Ok(())
}

fn check_volume(name: &'static str, v: f64) -> Result<(), RigError> {
    check(name, v, v > 0.0 && v.is_finite(), "> 0 m³, finite")
}

/// Exact event location: the pulse edges and valve kinks land on their true times, not on the
/// next 1 kHz tick, so the rig's Γ(t) is the S40/S41 one.
fn rig_options(duration_s: f64) -> Options {
    Options {
        duration_s,
        mode: Mode::EventLocated,
        record_hz: Some(SAMPLE_HZ),
        keep_cycle_times: false,
        ..Options::default()
    }
}

fn rigid(name: &str, volume_m3: f64, p0_abs_pa: f64) -> Node {
    Node {
        name: name.into(),
        kind: NodeKind::Rigid { volume_m3 },
        p0_abs_pa,
    }
}

fn run(net: &Network, ctrl: &mut impl Controller, duration_s: f64) -> Result<Trace, RigError> {
    let out = simulate(net, ctrl, &rig_options(duration_s))?;
    Ok(out.trace.unwrap_or_default())
}

fn gauge_kpa(air: &Air, p_abs_pa: f64) -> f64 {
    (p_abs_pa - air.p_atm_pa) * 1e-3
}

/// Pump characterization (S35): a rigid tank of `tank_volume_m3` starts at the atmosphere and is
/// filled by `pump` (drawing from the atmosphere) for `duration_s`. Log `t_s,p_tank_kpa,power_w`.
/// At most `max_samples` samples ([`DEFAULT_MAX_SAMPLES`]): a longer test is refused before it
/// is simulated.
pub fn pump_test(
    pump: &Pump,
    tank_volume_m3: f64,
    duration_s: f64,
    noise_kpa: f64,
    seed: u64,
    max_samples: usize,
) -> Result<RigLog<PumpTruth>, RigError> {
    check_volume("tank_volume_m3", tank_volume_m3)?;
    check(
        "duration_s",
        duration_s,
        duration_s > 0.0 && duration_s.is_finite(),
        "> 0 s, finite",
    )?;
    check_samples(|| format!("a pump test of {duration_s} s"), duration_s, max_samples)?;
    check_noise(noise_kpa)?;
    let air = Air::default();
    let pump = Pump {
        inlet: Port::Atmosphere,
        outlet: 0,
        ..pump.clone()
    };
    let net = Network {
        air,
        nodes: vec![rigid("tank", tank_volume_m3, air.p_atm_pa)],
        actuators: vec![],
        passages: vec![],
        valves: vec![],
        pumps: vec![pump.clone()],
    };
    let trace = run(&net, &mut PumpOn, duration_s)?;
    let mut noise = SensorNoise::new(seed, noise_kpa);
    let mut csv = String::with_capacity(trace.len() * 32 + 32);
    csv.push_str("t_s,p_tank_kpa,power_w\n");
    for (k, &t) in trace.t_s.iter().enumerate() {
        let p = gauge_kpa(&air, trace.p_abs_pa[0][k]) + noise.sample();
        let _ = writeln!(csv, "{t:.3},{p:.6},{:.6}", trace.pump_power_w[k]);
    }
    Ok(RigLog {
        csv,
        truth: PumpTruth { pump, tank_volume_m3 },
    })
}

/// Two-tank flow characterization (S37): per `p_low` (gauge kPa), a rigid upstream tank of
/// `v_high_m3` at `max(130, p_low + 30)` kPa gauge vents through the passage `law` (valve ideal and
/// fully open from t = 0: the seed records with the valve fully open) into a downstream held at
/// `p_low` — the atmosphere for `p_low = 0`, else a [`FLOW_LOW_TANK_M3`] rigid tank — until
/// `p_high − p_low < 2 kPa`. One CSV `test,t_s,p_high_kpa,p_low_kpa`, tests labelled `low<k>kPa`.
/// The length of a test is known only once it equalizes, so the `max_samples` bound is checked
/// as the log grows, one 40 s engine run at a time.
pub fn flow_test(
    law: &FlowLaw,
    v_high_m3: f64,
    p_low_gauge_kpa_list: &[f64],
    noise_kpa: f64,
    seed: u64,
    max_samples: usize,
) -> Result<RigLog<FlowTruth>, RigError> {
    check_volume("v_high_m3", v_high_m3)?;
    check_noise(noise_kpa)?;
    check(
        "number of p_low pressures",
        p_low_gauge_kpa_list.len() as f64,
        !p_low_gauge_kpa_list.is_empty(),
        "at least one downstream pressure",
    )?;
    for &p in p_low_gauge_kpa_list {
        check(
            "p_low_gauge_kpa",
            p,
            p >= 0.0 && p.is_finite(),
            ">= 0 kPa gauge, finite (the rig vents down to the atmosphere at least)",
        )?;
    }
    let air = Air::default();
    let mut noise = SensorNoise::new(seed, noise_kpa);
    let mut csv = String::from("test,t_s,p_high_kpa,p_low_kpa\n");
    let mut tests = Vec::with_capacity(p_low_gauge_kpa_list.len());
    let mut rows = 0usize;
    for &p_low_kpa in p_low_gauge_kpa_list {
        let p_low = air.p_atm_pa + p_low_kpa * 1e3;
        let p_start = air.p_atm_pa + (p_low_kpa * 1e3 + FLOW_START_MARGIN_PA).max(FLOW_START_GAUGE_PA);
        tests.push((p_low_kpa, gauge_kpa(&air, p_start)));
        let label = format!("low{p_low_kpa}kPa");
        let (mut hi, mut lo) = (p_start, p_low);
        let mut offset = 0.0;
        let mut last_t = f64::NEG_INFINITY;
        // Chained runs restart exactly: the valve is ideal and fully open, the state is the
        // two pressures.
        'test: loop {
            let mut nodes = vec![rigid("high", v_high_m3, hi)];
            let to = if p_low_kpa == 0.0 {
                Port::Atmosphere
            } else {
                nodes.push(rigid("low", FLOW_LOW_TANK_M3, lo));
                Port::Node(1)
            };
            let net = Network {
                air,
                nodes,
                actuators: vec![],
                passages: vec![Passage {
                    name: "dut".into(),
                    from: Port::Node(0),
                    to,
                    valve: Some(0),
                    forward: law.clone(),
                    reverse: Reverse::Same,
                }],
                valves: vec![Valve {
                    name: "dut".into(),
                    timing: ValveTiming::Ideal,
                    power_w: 0.0,
                }],
                pumps: vec![],
            };
            check_samples(
                || format!("the flow tests up to p_low = {p_low_kpa} kPa"),
                rows as f64 / SAMPLE_HZ + FLOW_CHUNK_S,
                max_samples,
            )?;
            let trace = run(&net, &mut Pulse { off_s: None }, FLOW_CHUNK_S)?;
            for k in 0..trace.len() {
                let t = offset + trace.t_s[k];
                if t <= last_t + 0.5 / SAMPLE_HZ {
                    continue; // the first sample of a chained run repeats the last one
                }
                last_t = t;
                hi = trace.p_abs_pa[0][k];
                lo = trace.p_abs_pa.get(1).map_or(air.p_atm_pa, |p| p[k]);
                let h = gauge_kpa(&air, hi) + noise.sample();
                let l = gauge_kpa(&air, lo) + noise.sample();
                let _ = writeln!(csv, "{label},{t:.3},{h:.6},{l:.6}");
                rows += 1;
                if hi - lo < FLOW_STOP_DIFFERENCE_PA {
                    break 'test;
                }
            }
            offset += FLOW_CHUNK_S;
            if offset >= FLOW_MAX_DURATION_S {
                return Err(RigError::NotEqualized {
                    p_low_gauge_kpa: p_low_kpa,
                    difference_kpa: (hi - lo) * 1e-3,
                    duration_s: offset,
                });
            }
        }
    }
    Ok(RigLog {
        csv,
        truth: FlowTruth {
            law: law.clone(),
            v_high_m3,
            tests_gauge_kpa: tests,
        },
    })
}

/// Valve timing characterization (S39–S41): per pulse length Δt, a rigid tank of `tank_volume_m3`
/// at `p0_gauge_kpa` vents to the atmosphere through a valve of full-open law `law` and `timing`,
/// commanded ON at t = 0 and OFF at Δt, recorded until [`VALVE_RECORD_S`]. One CSV
/// `test,pulse_s,t_s,p_tank_kpa`, tests labelled `pulse<k>`. At most `max_samples` samples in
/// all (one [`VALVE_RECORD_S`] record per pulse), refused before any is simulated.
#[allow(clippy::too_many_arguments)] // each is one physical input of the bench procedure
pub fn valve_test(
    law: &FlowLaw,
    timing: ValveTiming,
    tank_volume_m3: f64,
    p0_gauge_kpa: f64,
    pulse_lengths_s: &[f64],
    noise_kpa: f64,
    seed: u64,
    max_samples: usize,
) -> Result<RigLog<ValveTruth>, RigError> {
    check_volume("tank_volume_m3", tank_volume_m3)?;
    check_noise(noise_kpa)?;
    check(
        "p0_gauge_kpa",
        p0_gauge_kpa,
        p0_gauge_kpa > 0.0 && p0_gauge_kpa.is_finite(),
        "> 0 kPa gauge, finite (the tank vents to the atmosphere)",
    )?;
    check(
        "number of pulses",
        pulse_lengths_s.len() as f64,
        !pulse_lengths_s.is_empty(),
        "at least one pulse",
    )?;
    for &dt in pulse_lengths_s {
        check(
            "pulse_length_s",
            dt,
            dt > 0.0 && dt < VALVE_RECORD_S,
            "> 0 s and shorter than the 1 s record",
        )?;
    }
    check_samples(
        || format!("{} pulse tests of {VALVE_RECORD_S} s", pulse_lengths_s.len()),
        pulse_lengths_s.len() as f64 * VALVE_RECORD_S,
        max_samples,
    )?;
    let air = Air::default();
    let net = Network {
        air,
        nodes: vec![rigid("tank", tank_volume_m3, air.p_atm_pa + p0_gauge_kpa * 1e3)],
        actuators: vec![],
        passages: vec![Passage {
            name: "dut".into(),
            from: Port::Node(0),
            to: Port::Atmosphere,
            valve: Some(0),
            forward: law.clone(),
            reverse: Reverse::Same,
        }],
        valves: vec![Valve {
            name: "dut".into(),
            timing,
            power_w: 0.0,
        }],
        pumps: vec![],
    };
    let mut noise = SensorNoise::new(seed, noise_kpa);
    let mut csv = String::from("test,pulse_s,t_s,p_tank_kpa\n");
    for (i, &dt) in pulse_lengths_s.iter().enumerate() {
        let trace = run(&net, &mut Pulse { off_s: Some(dt) }, VALVE_RECORD_S)?;
        for (k, &t) in trace.t_s.iter().enumerate() {
            let p = gauge_kpa(&air, trace.p_abs_pa[0][k]) + noise.sample();
            let _ = writeln!(csv, "pulse{i},{dt},{t:.3},{p:.6}");
        }
    }
    Ok(RigLog {
        csv,
        truth: ValveTruth {
            law: law.clone(),
            timing,
            tank_volume_m3,
            p0_gauge_kpa,
            pulse_lengths_s: pulse_lengths_s.to_vec(),
        },
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sensor_noise_has_the_requested_spread_and_is_reproducible() {
        let mut a = SensorNoise::new(42, 2.0);
        let xs: Vec<f64> = (0..20_000).map(|_| a.sample()).collect();
        let mean = xs.iter().sum::<f64>() / xs.len() as f64;
        let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (xs.len() - 1) as f64;
        assert!(mean.abs() < 0.05, "mean {mean}");
        assert!((var.sqrt() - 2.0).abs() < 0.05, "sd {}", var.sqrt());
        let mut b = SensorNoise::new(42, 2.0);
        assert_eq!(b.sample(), xs[0]);
    }
}
