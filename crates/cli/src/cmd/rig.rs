//! `airloop rig pump|flow|valve --out LOG.csv`: the virtual test rig of `airloop-fit`
//! (docs/model.md §11 EXTENSION): the seed's bench procedures simulated with the engine at 1 kHz,
//! with optional sensor noise, written in the log formats `airloop fit` reads. The ground truth
//! is printed, so a fit of the log can be checked against it (a twin experiment).
//!
//! Defaults follow docs/model.md §14: pump 3 L/min (ANR) falling to zero at 200 kPa into a 1 L tank;
//! valves ISO 6358 with C = 0.15 dm³/(s·bar), b = 0.3, τ_ON = τ_OFF = 0.2 s; two-tank tests from
//! a 10 L upstream tank at p_low = 0…120 kPa in 10 kPa steps; pulses Δt = 0.05…0.25 s.

use std::path::PathBuf;

use airloop_fit::RigError;
use airloop_fit::rig::{DEFAULT_MAX_SAMPLES, flow_test, pump_test, valve_test};
use airloop_fit::units::{DM3_PER_S_BAR, RHO_N, kg_s_to_l_min_anr};
use airloop_model::flow::Iso6358;
use airloop_model::{Curve, FlowLaw, InletModel, Port, Pump, ValveTiming};
use clap::{Args, Subcommand};
use serde_json::{Value, json};

use super::fit::{critical_ratio, sonic_conductance, subsonic_exponent, volume_m3, write_text};
use super::{Result, print_pretty};
use crate::units;

const EXAMPLES: &str = "\
Examples:
  airloop rig pump --out pump.csv
  airloop rig pump --free-flow 2.75L/min --zero-at 200kPa --tank-volume 1L --noise 0.05kPa --seed 7 --out pump.csv
  airloop rig flow --C '0.15dm3/(s*bar)' --b 0.3 --upstream-volume 10L --p-low 0kPa..120kPa:10kPa --out flow.csv
  airloop rig valve --tau-on 0.2s --tau-off 0.15s --pulses 0.05s..0.25s:0.05s --out pulses.csv
  airloop rig valve --out pulses.csv && airloop fit valve pulses.csv --tank-volume 1L --C '0.15dm3/(s*bar)' --b 0.3

Logs (1 kHz; pressures gauge kPa, noise added to every logged pressure):
  pump   t_s,p_tank_kpa,power_w              a rigid tank filled from the atmosphere (S35)
  flow   test,t_s,p_high_kpa,p_low_kpa       per p_low, the upstream tank at max(130, p_low + 30) kPa
                                             vents through the open valve until within 2 kPa (S37)
  valve  test,pulse_s,t_s,p_tank_kpa         the tank at --p0 vents through the valve, ON at 0,
                                             OFF at Δt, 1 s recorded per pulse (S39–S41)";

/// Simulate a bench procedure and write its log (twin experiments for `airloop fit`).
#[derive(Args, Debug)]
#[command(after_help = EXAMPLES)]
pub struct RigArgs {
    #[command(subcommand)]
    pub kind: RigKind,
}

#[derive(Subcommand, Debug)]
pub enum RigKind {
    /// Tank-inflation test of a pump (S35): log t_s, p_tank_kpa, power_w.
    Pump(RigPumpArgs),
    /// Two-tank flow tests of a fully open valve (S37): log test, t_s, p_high_kpa, p_low_kpa.
    Flow(RigFlowArgs),
    /// Pulse tests of a valve venting a tank (S39–S41): log test, pulse_s, t_s, p_tank_kpa.
    Valve(RigValveArgs),
}

/// Noise, seed and output, common to every procedure.
#[derive(Args, Debug, Clone)]
pub struct RigCommon {
    /// Standard deviation of Gaussian sensor noise on every logged pressure (Pa, kPa)
    #[arg(long, value_name = "P", default_value = "0kPa", value_parser = units::pressure_difference_pa)]
    pub noise: f64,
    /// Seed of the noise (the same seed gives the same log)
    #[arg(long, value_name = "N", default_value_t = 1)]
    pub seed: u64,
    /// The log to write (.csv)
    #[arg(long, value_name = "LOG.csv")]
    pub out: PathBuf,
    /// Most samples the log may hold (all tests, at 1 kHz); a longer procedure is refused
    /// before it is simulated
    #[arg(long, value_name = "N", default_value_t = DEFAULT_MAX_SAMPLES)]
    pub max_samples: usize,
}

/// The valve's full-open ISO 6358 law.
#[derive(Args, Debug, Clone)]
pub struct RigLaw {
    /// ISO 6358 sonic conductance (dm3/(s*bar), m3/(s*Pa))
    #[arg(long = "C", visible_alias = "c", value_name = "C", default_value = "0.15dm3/(s*bar)", value_parser = sonic_conductance)]
    pub c: f64,
    /// ISO 6358 critical pressure ratio
    #[arg(long, value_name = "B", default_value = "0.3", value_parser = critical_ratio)]
    pub b: f64,
    /// ISO 6358 subsonic exponent
    #[arg(long, value_name = "M", default_value_t = 0.5, value_parser = subsonic_exponent)]
    pub m: f64,
}

impl RigLaw {
    fn law(&self) -> Result<Iso6358> {
        Ok(Iso6358 {
            m: self.m,
            ..Iso6358::new(self.c, self.b)
        })
    }
}

#[derive(Args, Debug)]
#[command(after_help = EXAMPLES)]
pub struct RigPumpArgs {
    /// Free flow (against atmosphere) of the linear pump curve (L/min ANR, g/s)
    #[arg(long, value_name = "Q", default_value = "3L/min", value_parser = mass_flow_kg_s)]
    pub free_flow: f64,
    /// Pressure rise at which the flow reaches zero (kPa, bar)
    #[arg(long, value_name = "P", default_value = "200kPa", value_parser = units::pressure_difference_pa)]
    pub zero_at: f64,
    /// Power at zero pressure rise (W)
    #[arg(long, value_name = "W", default_value = "8.2W", value_parser = units::power_w)]
    pub power_at_zero: f64,
    /// Rise of power with pressure (W/kPa)
    #[arg(long, value_name = "W/kPa", default_value = "0.04W/kPa", value_parser = power_slope)]
    pub power_slope: f64,
    /// Volume of the rigid tank (L, m3)
    #[arg(long, value_name = "V", default_value = "1L", value_parser = volume_m3)]
    pub tank_volume: f64,
    /// Length of the inflation record (s, min)
    #[arg(long, value_name = "T", default_value = "60s", value_parser = units::duration_s)]
    pub duration: f64,
    #[command(flatten)]
    pub common: RigCommon,
}

#[derive(Args, Debug)]
#[command(after_help = EXAMPLES)]
pub struct RigFlowArgs {
    #[command(flatten)]
    pub law: RigLaw,
    /// Volume of the upstream tank (L, m3)
    #[arg(long, value_name = "V", default_value = "10L", value_parser = volume_m3)]
    pub upstream_volume: f64,
    /// Downstream pressures, one test each: LO..HI:STEP or a list (kPa, bar; gauge)
    #[arg(long, value_name = "P", default_value = "0kPa..120kPa:10kPa", value_parser = units::pressure_set)]
    pub p_low: units::PressureSet,
    #[command(flatten)]
    pub common: RigCommon,
}

#[derive(Args, Debug)]
#[command(after_help = EXAMPLES)]
pub struct RigValveArgs {
    #[command(flatten)]
    pub law: RigLaw,
    /// Opening time τ_ON (s, ms)
    #[arg(long, value_name = "T", default_value = "0.2s", value_parser = units::duration_s)]
    pub tau_on: f64,
    /// Closing time τ_OFF (s, ms)
    #[arg(long, value_name = "T", default_value = "0.2s", value_parser = units::duration_s)]
    pub tau_off: f64,
    /// Volume of the rigid tank that vents (L, m3)
    #[arg(long, value_name = "V", default_value = "1L", value_parser = volume_m3)]
    pub tank_volume: f64,
    /// Tank pressure at the start of every pulse (kPa, bar; gauge)
    #[arg(long, value_name = "P", default_value = "60kPa", value_parser = units::pressure_pa)]
    pub p0: f64,
    /// Pulse lengths Δt: LO..HI:STEP or a list (s, ms), each shorter than the 1 s record
    #[arg(long, value_name = "T", default_value = "0.05s..0.25s:0.05s", value_parser = duration_set)]
    pub pulses: DurationSet,
    #[command(flatten)]
    pub common: RigCommon,
}

/// A mass flow, kg/s: `3L/min` (ANR), `0.06g/s`; must be positive.
fn mass_flow_kg_s(text: &str) -> std::result::Result<f64, String> {
    let q = airloop_config::units::mass_flow(text.trim(), RHO_N).map_err(|e| e.to_string())?;
    if !(q > 0.0) {
        return Err(format!("flow '{text}' must be positive"));
    }
    Ok(q)
}

/// A power slope, W/Pa: `0.04W/kPa`; must not be negative.
fn power_slope(text: &str) -> std::result::Result<f64, String> {
    let k = airloop_config::units::power_slope(text.trim()).map_err(|e| e.to_string())?;
    if k < 0.0 {
        return Err(format!("power slope '{text}' must not be negative"));
    }
    Ok(k)
}

/// A set of durations, s (a newtype so clap takes it as one value).
#[derive(Clone, Debug, PartialEq)]
pub struct DurationSet(pub Vec<f64>);

/// Most pulse lengths in one `--pulses` set.
const MAX_PULSES: usize = 1000;

/// Durations: a range `LO..HI:STEP` (HI included when the steps land on it) or a comma list.
fn duration_set(text: &str) -> std::result::Result<DurationSet, String> {
    if let Some((lo, rest)) = text.split_once("..") {
        let (hi, step) = rest
            .split_once(':')
            .ok_or_else(|| format!("range '{text}' needs a step: LO..HI:STEP, e.g. 0.05s..0.25s:0.05s"))?;
        let (lo, hi, step) = (units::duration_s(lo)?, units::duration_s(hi)?, units::duration_s(step)?);
        if hi < lo {
            return Err(format!("range '{text}': the end is below the start"));
        }
        if !(step > 0.0) {
            return Err(format!("range '{text}': the step must be positive"));
        }
        // Counted in floating point and bounded before the conversion: a step of 1e-300 s
        // would make the count overflow `usize` and wrap to zero pulses.
        let n = ((hi - lo) / step + 1e-9).floor() + 1.0;
        if !(n <= MAX_PULSES as f64) {
            return Err(format!(
                "range '{text}' has {n:.3e} pulses; at most {MAX_PULSES} are allowed (a larger step gives fewer)"
            ));
        }
        let n = n as usize;
        // Rounded to the microsecond so 0.15 is written 0.15, not 0.15000000000000002.
        return Ok(DurationSet(
            (0..n).map(|i| ((lo + i as f64 * step) * 1e6).round() / 1e6).collect(),
        ));
    }
    text.split(',')
        .map(units::duration_s)
        .collect::<std::result::Result<Vec<f64>, String>>()
        .map(DurationSet)
}

fn check_out(out: &std::path::Path) -> Result<()> {
    match out.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase) {
        Some(e) if e == "csv" => Ok(()),
        _ => Err(format!("--out '{}': the log must be a .csv file", out.display()).into()),
    }
}

fn finish(common: &RigCommon, csv: &str, truth: Value, text: &str, json_out: bool) -> Result<()> {
    write_text(&common.out, csv)?;
    let rows = csv.lines().count().saturating_sub(1);
    if json_out {
        let v = json!({
            "out": common.out.display().to_string(),
            "rows": rows,
            "noise_kpa": common.noise * 1e-3,
            "seed": common.seed,
            "truth": truth,
        });
        print_pretty(&v)?;
    } else {
        println!("{text}");
        println!("  sensor noise σ = {} kPa (seed {})", common.noise * 1e-3, common.seed);
        println!("wrote {} ({rows} rows)", common.out.display());
    }
    Ok(())
}

pub fn run(args: &RigArgs, json: bool) -> Result<()> {
    match &args.kind {
        RigKind::Pump(a) => pump(a, json),
        RigKind::Flow(a) => flow(a, json),
        RigKind::Valve(a) => valve(a, json),
    }
}

fn rig_err(e: RigError) -> super::CliError {
    match e {
        RigError::TooManySamples { .. } => format!("rig: {e} with --max-samples N").into(),
        e => format!("rig: {e}").into(),
    }
}

fn pump(a: &RigPumpArgs, json_out: bool) -> Result<()> {
    check_out(&a.common.out)?;
    let pump = Pump {
        name: "pump".into(),
        inlet: Port::Atmosphere,
        outlet: 0,
        flow: Curve::Linear {
            at_zero: a.free_flow,
            zero_at_pa: a.zero_at,
        },
        power: Curve::Polynomial {
            coefficients: vec![a.power_at_zero, a.power_slope],
        },
        inlet_model: InletModel::DensityAndRise,
    };
    let rig = pump_test(
        &pump,
        a.tank_volume,
        a.duration,
        a.common.noise * 1e-3,
        a.common.seed,
        a.common.max_samples,
    )
    .map_err(rig_err)?;
    let free = kg_s_to_l_min_anr(a.free_flow);
    let truth = json!({
        "free_flow_l_min": free,
        "free_flow_kg_s": a.free_flow,
        "zero_at_kpa": a.zero_at * 1e-3,
        "power_at_zero_w": a.power_at_zero,
        "power_slope_w_per_kpa": a.power_slope * 1e3,
        "tank_volume_m3": a.tank_volume,
        "duration_s": a.duration,
    });
    let text = format!(
        "rig pump: {} L tank filled from the atmosphere for {} s\n  truth: free flow {free} L/min (ANR), zero at {} kPa; power {} W + {} W/kPa",
        a.tank_volume * 1e3,
        a.duration,
        a.zero_at * 1e-3,
        a.power_at_zero,
        a.power_slope * 1e3
    );
    finish(&a.common, &rig.csv, truth, &text, json_out)
}

fn flow(a: &RigFlowArgs, json_out: bool) -> Result<()> {
    check_out(&a.common.out)?;
    let law = a.law.law()?;
    let p_low_kpa: Vec<f64> = a.p_low.0.iter().map(|p| p * 1e-3).collect();
    let rig = flow_test(
        &FlowLaw::Iso6358(law),
        a.upstream_volume,
        &p_low_kpa,
        a.common.noise * 1e-3,
        a.common.seed,
        a.common.max_samples,
    )
    .map_err(rig_err)?;
    let tests: Vec<Value> = rig
        .truth
        .tests_gauge_kpa
        .iter()
        .map(|(lo, hi)| json!({ "p_low_kpa": lo, "p_high_start_kpa": hi }))
        .collect();
    let truth = json!({
        "C_dm3_per_s_bar": law.c_m3_per_s_pa / DM3_PER_S_BAR,
        "b": law.b,
        "m": law.m,
        "r_lam": law.r_lam,
        "upstream_volume_m3": a.upstream_volume,
        "tests": tests,
    });
    let text = format!(
        "rig flow: {} L upstream tank, {} tests at p_low = {:?} kPa\n  truth: ISO 6358 C = {} dm3/(s*bar), b = {}, m = {}, r_lam = {}",
        a.upstream_volume * 1e3,
        p_low_kpa.len(),
        p_low_kpa,
        law.c_m3_per_s_pa / DM3_PER_S_BAR,
        law.b,
        law.m,
        law.r_lam
    );
    finish(&a.common, &rig.csv, truth, &text, json_out)
}

fn valve(a: &RigValveArgs, json_out: bool) -> Result<()> {
    check_out(&a.common.out)?;
    let law = a.law.law()?;
    let timing = ValveTiming::Linear {
        tau_on_s: a.tau_on,
        tau_off_s: a.tau_off,
    };
    let rig = valve_test(
        &FlowLaw::Iso6358(law),
        timing,
        a.tank_volume,
        a.p0 * 1e-3,
        &a.pulses.0,
        a.common.noise * 1e-3,
        a.common.seed,
        a.common.max_samples,
    )
    .map_err(rig_err)?;
    let truth = json!({
        "tau_on_s": a.tau_on,
        "tau_off_s": a.tau_off,
        "C_dm3_per_s_bar": law.c_m3_per_s_pa / DM3_PER_S_BAR,
        "b": law.b,
        "m": law.m,
        "tank_volume_m3": a.tank_volume,
        "p0_kpa": a.p0 * 1e-3,
        "pulses_s": a.pulses.0,
    });
    let text = format!(
        "rig valve: {} L tank at {} kPa vents through the valve, pulses Δt = {:?} s\n  truth: τ_ON = {} s, τ_OFF = {} s; ISO 6358 C = {} dm3/(s*bar), b = {}, m = {}",
        a.tank_volume * 1e3,
        a.p0 * 1e-3,
        a.pulses.0,
        a.tau_on,
        a.tau_off,
        law.c_m3_per_s_pa / DM3_PER_S_BAR,
        law.b,
        law.m
    );
    finish(&a.common, &rig.csv, truth, &text, json_out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_pulse_range_includes_its_end_and_prints_clean_numbers() {
        let d = duration_set("0.05s..0.25s:0.05s").unwrap();
        assert_eq!(d.0, vec![0.05, 0.1, 0.15, 0.2, 0.25]);
        assert_eq!(duration_set("50ms,0.1s").unwrap().0, vec![0.05, 0.1]);
        assert!(duration_set("0.05s..0.25s").unwrap_err().contains("needs a step"));
        assert!(duration_set("0.3s..0.1s:0.1s").unwrap_err().contains("below"));
    }

    /// U6b of the robustness report: a step of 1e-300 s overflowed the pulse count to zero and
    /// the rig then said "pulse_lengths_s.len() = 0". Now the range is refused, with its count.
    #[test]
    fn a_pulse_range_with_a_vanishing_step_is_refused_with_its_count() {
        let e = duration_set("0.05s..0.25s:1e-300s").unwrap_err();
        assert!(e.contains("0.05s..0.25s:1e-300s") && e.contains("at most 1000"), "{e}");
        assert!(e.contains("e299") || e.contains("e+299"), "{e}");
        assert!(duration_set("0.05s..0.25s:0s").unwrap_err().contains("positive"));
        assert_eq!(duration_set("0.1s..0.1s:1e-300s").unwrap().0, vec![0.1]);
    }
}
