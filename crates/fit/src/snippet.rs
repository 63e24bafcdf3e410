//! TOML snippets of fit results, ready to paste into a system file.
//!
//! Scalars are written to 6 significant digits; coefficient arrays at full precision.
//! Quantities carry their unit in a string (`"3 L/min"`, `"200 kPa"` gauge, `"0.2 s"`) as the
//! config files do; dimensionless numbers are bare floats. Polynomial coefficients are in kg/s
//! (flow) or W (power) per power of the gauge pressure in units of 100 kPa, the S38 convention of
//! docs/model.md §5. The exact key names live in [`keys`]; each snippet starts with a comment giving the fit
//! quality, so a pasted block keeps its provenance.
//!
//! ```toml
//! [pump]
//! flow = { kind = "linear", free_flow = "3 L/min", zero_at = "200 kPa" }
//! power = { kind = "linear", at_zero = "4 W", slope = "0.02 W/kPa" }
//!
//! [flow_law.inlet]
//! kind = "iso6358"
//! C = "0.15 dm3/(s*bar)"
//! b = 0.3
//! m = 0.5
//! r_lam = 0.995
//!
//! [flow_law.link]
//! kind = "quartic"
//! coefficients = [0.0, -1.2e-4, 1.2e-4, ...]   # 15 values, S38 order, kg/s
//! domain = { p_high = ["2 kPa", "200 kPa"], p_low = ["0 kPa", "120 kPa"] }
//!
//! [valve.inlet]
//! tau_on = "0.2 s"
//! tau_off = "0.15 s"
//! ```

use std::fmt::Write as _;

use crate::error::FitError;
use crate::flow::{FlowDomain, Iso6358Fit, QuarticFit};
use crate::lsq::FitQuality;
use crate::pump::{CurveFit, LinearPumpFlow, LinearPumpPower, Polynomial};
use crate::units::{DM3_PER_S_BAR, abs_pa_to_gauge_kpa};
use crate::valve::ValveTimingFit;

/// The key names of the snippets, in one place for the config crate to adopt.
pub mod keys {
    /// Table of the pump: `[pump]`.
    pub const PUMP: &str = "pump";
    /// Pump flow curve (inline table) in `[pump]`.
    pub const PUMP_FLOW: &str = "flow";
    /// Pump power curve (inline table) in `[pump]`.
    pub const PUMP_POWER: &str = "power";
    /// Parent table of the flow laws: `[flow_law.NAME]`.
    pub const FLOW_LAW: &str = "flow_law";
    /// Parent table of the valves: `[valve.NAME]`.
    pub const VALVE: &str = "valve";
    /// Model kind, one of the `KIND_*` values.
    pub const KIND: &str = "kind";
    /// `Q = Q_free·(1 − p'/p'_zero)` or `P = P_0 + k·p'`.
    pub const KIND_LINEAR: &str = "linear";
    /// Polynomial in the gauge pressure / 100 kPa, coefficients ascending.
    pub const KIND_POLYNOMIAL: &str = "polynomial";
    /// ISO 6358 flow law.
    pub const KIND_ISO6358: &str = "iso6358";
    /// Constrained quartic flow function (S38).
    pub const KIND_QUARTIC: &str = "quartic";
    /// Free flow of a linear pump curve, `"… L/min"` (ANR).
    pub const FREE_FLOW: &str = "free_flow";
    /// Gauge pressure where a linear pump curve reaches zero flow, `"… kPa"`.
    pub const ZERO_AT: &str = "zero_at";
    /// Power of a linear power curve at atmosphere, `"… W"`.
    pub const AT_ZERO: &str = "at_zero";
    /// Slope of a linear power curve, `"… W/kPa"`.
    pub const SLOPE: &str = "slope";
    /// Polynomial or quartic coefficients (array of floats; kg/s or W).
    pub const COEFFICIENTS: &str = "coefficients";
    /// Unit of the coefficients, `"kg/s"` or `"W"`.
    pub const UNIT: &str = "unit";
    /// Fitted domain: `["lo kPa", "hi kPa"]` for a curve, `{ p_high = [..], p_low = [..] }` for Ψ.
    pub const DOMAIN: &str = "domain";
    /// Upstream range in a flow-law domain.
    pub const P_HIGH: &str = "p_high";
    /// Downstream range in a flow-law domain.
    pub const P_LOW: &str = "p_low";
    /// ISO 6358 sonic conductance, `"… dm3/(s*bar)"`.
    pub const SONIC_CONDUCTANCE: &str = "C";
    /// ISO 6358 critical pressure ratio (float).
    pub const CRITICAL_RATIO: &str = "b";
    /// ISO 6358 subsonic exponent (float).
    pub const SUBSONIC_EXPONENT: &str = "m";
    /// ISO 6358 laminar bound (float).
    pub const LAMINAR_RATIO: &str = "r_lam";
    /// Valve opening time, `"… s"`.
    pub const TAU_ON: &str = "tau_on";
    /// Valve closing time, `"… s"`.
    pub const TAU_OFF: &str = "tau_off";
}

/// Which pump-flow curve to write.
#[derive(Debug, Clone, Copy)]
pub enum PumpFlowCurve<'a> {
    /// The linear datasheet form.
    Linear(&'a CurveFit<LinearPumpFlow>),
    /// The polynomial form.
    Polynomial(&'a CurveFit<Polynomial>),
}

/// Which pump-power curve to write.
#[derive(Debug, Clone, Copy)]
pub enum PumpPowerCurve<'a> {
    /// The linear form.
    Linear(&'a CurveFit<LinearPumpPower>),
    /// The polynomial form.
    Polynomial(&'a CurveFit<Polynomial>),
}

/// A TOML float with 6 significant digits, always with a decimal point or exponent.
fn float(x: f64) -> String {
    if !x.is_finite() {
        return if x.is_nan() {
            "nan".into()
        } else if x > 0.0 {
            "inf".into()
        } else {
            "-inf".into()
        };
    }
    let rounded: f64 = format!("{x:.5e}").parse().unwrap_or(x);
    let s = format!("{rounded:?}");
    if s.contains(['.', 'e', 'E']) {
        s
    } else {
        format!("{s}.0")
    }
}

/// A number with 6 significant digits for a unit string.
fn num(x: f64) -> String {
    let rounded: f64 = format!("{x:.5e}").parse().unwrap_or(x);
    format!("{rounded}")
}

fn kpa(p_pa: f64) -> String {
    format!("\"{} kPa\"", num(abs_pa_to_gauge_kpa(p_pa)))
}

fn range(r: (f64, f64)) -> String {
    format!("[{}, {}]", kpa(r.0), kpa(r.1))
}

/// Coefficients keep full (round-trip) precision: polynomial terms cancel, so rounding each to a
/// few digits could move the sum by far more than the fit's error.
fn array(v: &[f64]) -> String {
    let items: Vec<String> = v
        .iter()
        .map(|&c| if c.is_finite() { format!("{c:?}") } else { float(c) })
        .collect();
    format!("[{}]", items.join(", "))
}

fn quality_comment(what: &str, q: &FitQuality, unit: &str) -> String {
    format!(
        "# airloop-fit {what}: R² = {:.6}, RMS = {:.3e} {unit}, {} samples\n",
        q.r_squared, q.rms, q.n_samples
    )
}

fn check_name(name: &str) -> Result<(), FitError> {
    let ok = !name.is_empty() && name.chars().all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-');
    if ok {
        Ok(())
    } else {
        Err(FitError::InvalidName { name: name.to_string() })
    }
}

fn domain_table(d: &FlowDomain) -> String {
    use keys::*;
    format!(
        "{{ {P_HIGH} = {}, {P_LOW} = {} }}",
        range(d.p_high_pa),
        range(d.p_low_pa)
    )
}

/// `[pump]` with the chosen flow curve and, optionally, a power curve.
pub fn pump_snippet(flow: PumpFlowCurve<'_>, power: Option<PumpPowerCurve<'_>>) -> String {
    use keys::*;
    let mut s = String::new();
    let flow_line = match flow {
        PumpFlowCurve::Linear(fit) => {
            s += &quality_comment("pump flow (linear)", &fit.quality, "kg/s");
            format!(
                "{PUMP_FLOW} = {{ {KIND} = \"{KIND_LINEAR}\", {FREE_FLOW} = \"{} L/min\", {ZERO_AT} = {} }}",
                num(fit.model.free_flow_l_min_anr()),
                kpa(fit.model.zero_flow_p_pa)
            )
        }
        PumpFlowCurve::Polynomial(fit) => {
            s += &quality_comment("pump flow (polynomial)", &fit.quality, "kg/s");
            format!(
                "{PUMP_FLOW} = {{ {KIND} = \"{KIND_POLYNOMIAL}\", {UNIT} = \"kg/s\", {COEFFICIENTS} = {}, {DOMAIN} = {} }}",
                array(&fit.model.coefficients),
                range(fit.domain_pa)
            )
        }
    };
    let power_line = power.map(|power| match power {
        PumpPowerCurve::Linear(fit) => {
            s += &quality_comment("pump power (linear)", &fit.quality, "W");
            format!(
                "{PUMP_POWER} = {{ {KIND} = \"{KIND_LINEAR}\", {AT_ZERO} = \"{} W\", {SLOPE} = \"{} W/kPa\" }}",
                num(fit.model.power_at_ambient_w),
                num(fit.model.slope_w_per_pa * 1e3)
            )
        }
        PumpPowerCurve::Polynomial(fit) => {
            s += &quality_comment("pump power (polynomial)", &fit.quality, "W");
            format!(
                "{PUMP_POWER} = {{ {KIND} = \"{KIND_POLYNOMIAL}\", {UNIT} = \"W\", {COEFFICIENTS} = {}, {DOMAIN} = {} }}",
                array(&fit.model.coefficients),
                range(fit.domain_pa)
            )
        }
    });
    let _ = writeln!(s, "[{PUMP}]");
    let _ = writeln!(s, "{flow_line}");
    if let Some(line) = power_line {
        let _ = writeln!(s, "{line}");
    }
    s
}

/// `[flow_law.NAME]` for an ISO 6358 fit.
pub fn iso6358_snippet(name: &str, fit: &Iso6358Fit) -> Result<String, FitError> {
    use keys::*;
    check_name(name)?;
    let m = &fit.model;
    let mut s = quality_comment("flow law (ISO 6358)", &fit.quality, "kg/s");
    let _ = writeln!(s, "[{FLOW_LAW}.{name}]");
    let _ = writeln!(s, "{KIND} = \"{KIND_ISO6358}\"");
    let _ = writeln!(
        s,
        "{SONIC_CONDUCTANCE} = \"{} dm3/(s*bar)\"",
        num(m.c_m3_per_s_pa / DM3_PER_S_BAR)
    );
    let _ = writeln!(s, "{CRITICAL_RATIO} = {}", float(m.b));
    let _ = writeln!(s, "{SUBSONIC_EXPONENT} = {}", float(m.m));
    let _ = writeln!(s, "{LAMINAR_RATIO} = {}", float(m.r_lam));
    let _ = writeln!(s, "{DOMAIN} = {}", domain_table(&fit.domain));
    Ok(s)
}

/// `[flow_law.NAME]` for a quartic fit (coefficients in the S38 order of docs/model.md §5, kg/s).
pub fn quartic_snippet(name: &str, fit: &QuarticFit) -> Result<String, FitError> {
    use keys::*;
    check_name(name)?;
    let mut s = quality_comment("flow law (quartic, S38)", &fit.quality, "kg/s");
    let _ = writeln!(s, "[{FLOW_LAW}.{name}]");
    let _ = writeln!(s, "{KIND} = \"{KIND_QUARTIC}\"");
    let _ = writeln!(s, "{UNIT} = \"kg/s\"");
    let _ = writeln!(s, "{COEFFICIENTS} = {}", array(&fit.model.coefficients));
    let _ = writeln!(s, "{DOMAIN} = {}", domain_table(&fit.domain));
    Ok(s)
}

/// `[valve.NAME]` for a timing fit.
pub fn valve_snippet(name: &str, fit: &ValveTimingFit) -> Result<String, FitError> {
    use keys::*;
    check_name(name)?;
    let mut s = quality_comment("valve timing (S40, S41)", &fit.quality, "(open degree)");
    let _ = writeln!(s, "[{VALVE}.{name}]");
    let _ = writeln!(s, "{TAU_ON} = \"{} s\"", num(fit.timing.tau_on_s));
    let _ = writeln!(s, "{TAU_OFF} = \"{} s\"", num(fit.timing.tau_off_s));
    Ok(s)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn floats_are_written_as_toml_floats_with_six_significant_digits() {
        assert_eq!(float(0.3), "0.3");
        assert_eq!(float(2.0), "2.0");
        assert_eq!(float(1.234_567_89e-7), "1.23457e-7");
        assert_eq!(num(199.999_999_9), "200");
    }

    #[test]
    fn table_names_must_be_bare_keys() {
        assert!(check_name("inlet_1").is_ok());
        assert!(matches!(check_name("a.b"), Err(FitError::InvalidName { .. })));
        assert!(check_name("").is_err());
    }
}
