//! Plausibility ranges of physical parameters: far beyond any real soft actuator, its valves
//! and its air supply, but excluding absurd values (`1e300 m`) that load and then fail deep in
//! a run (a NaN volume, an overflowing angle) naming neither the parameter nor its owner.
//!
//! Each range is one constant here; the system-file loader checks every parameter against
//! its range at load and reports the field, the value as written and the range
//! (crates/config/SCHEMA.md, "Plausibility ranges").

use crate::pump::InvalidValue;

/// An open-closed range `min < x ≤ max` (or closed at `min` when `min_inclusive`), SI.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Plausible {
    /// What is measured, for messages (`a length`).
    pub what: &'static str,
    pub min: f64,
    pub min_inclusive: bool,
    pub max: f64,
    /// The SI unit of `min` and `max`, for messages.
    pub unit: &'static str,
}

impl Plausible {
    pub fn contains(&self, x: f64) -> bool {
        let above = if self.min_inclusive {
            x >= self.min
        } else {
            x > self.min
        };
        above && x <= self.max
    }

    /// `> 0 m and ≤ 10 m (a length …)`, for messages.
    pub fn allowed(&self) -> String {
        let op = if self.min_inclusive { "≥" } else { ">" };
        format!(
            "{op} {} {unit} and ≤ {} {unit} ({} plausible for a soft actuator's air supply)",
            eng(self.min),
            eng(self.max),
            self.what,
            unit = self.unit,
        )
    }

    /// `Ok` inside the range, else the structured error for `field`.
    pub fn check(&self, field: &str, x: f64) -> Result<f64, InvalidValue> {
        if self.contains(x) {
            Ok(x)
        } else {
            Err(InvalidValue::new(field, x, self.allowed()))
        }
    }
}

/// A bound for a message: `10`, `1e-6`, `1e4`.
fn eng(x: f64) -> String {
    if x == 0.0 || (1e-3..1e4).contains(&x.abs()) {
        format!("{x}")
    } else {
        format!("{x:e}")
    }
}

const fn positive(what: &'static str, max: f64, unit: &'static str) -> Plausible {
    Plausible {
        what,
        min: 0.0,
        min_inclusive: false,
        max,
        unit,
    }
}

/// Lengths (bellows radius `r`, eccentricity `s`, axis length `L`): 10 m. The shipped tubes
/// are 7.35 mm to 150 mm.
pub const LENGTH_M: Plausible = positive("a length", 10.0, "m");
/// Volumes (tanks, buffers, chamber volumes at atmosphere): 1 m³, a hundred times the rig's
/// largest tank (10 L); the shipped tanks are 1 L.
pub const VOLUME_M3: Plausible = positive("a volume", 1.0, "m³");
/// Absolute pressures (initial pressures, thresholds, table pressures): 10 MPa, a hundred
/// times the atmosphere; soft actuators work below 0.5 MPa gauge.
pub const PRESSURE_ABS_PA: Plausible = positive("an absolute pressure", 10e6, "Pa");
/// Sonic conductance `C` of ISO 6358: 1e3 dm³/(s·bar) = 1e-5 m³/(s·Pa), a pipe of several
/// centimetres; the shipped solenoids are 0.15 dm³/(s·bar).
pub const SONIC_CONDUCTANCE_M3_PER_S_PA: Plausible = positive("a sonic conductance", 1e-5, "m³/(s·Pa)");
/// Pump free flow, as a mass flow: 0.2 kg/s ≈ 1e4 L/min ANR (ρ_n = 1.204 kg/m³), an
/// industrial compressor; the shipped diaphragm pumps give a few L/min.
pub const PUMP_FLOW_KG_S: Plausible = positive("a pump flow", 0.2, "kg/s");
/// Electric powers (valves, pump): 10 kW; the shipped valves draw 2.5 W, the pump 8 W.
pub const POWER_W: Plausible = Plausible {
    min_inclusive: true,
    ..positive("an electric power", 10e3, "W")
};
/// Time constants (valve opening and closing, S40/S41): 1 µs to 1000 s; the shipped valves
/// take 0.2 s.
pub const TIME_CONSTANT_S: Plausible = Plausible {
    what: "a time constant",
    min: 1e-6,
    min_inclusive: true,
    max: 1e3,
    unit: "s",
};
/// Tube stiffness `k` of the bellows models: 1e7 N/m; the shipped tubes are 400 N/m.
pub const STIFFNESS_N_PER_M: Plausible = positive("a stiffness", 1e7, "N/m");
/// Linear chamber compliance entries |c|: 1e-3 m³/Pa (1 m³ per kPa); the shipped silicone
/// chambers are about 1e-10 m³/Pa.
/// A zero entry is allowed (decoupled chambers); whether the matrix is usable is
/// [`crate::volume::LinearCompliance::not_spd`]'s question.
pub const COMPLIANCE_M3_PER_PA: Plausible = Plausible {
    min_inclusive: true,
    ..positive("a compliance", 1e-3, "m³/Pa")
};

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ranges_hold_the_shipped_values_and_exclude_absurd_ones() {
        assert!(LENGTH_M.contains(7.35e-3) && !LENGTH_M.contains(1e300) && !LENGTH_M.contains(0.0));
        assert!(VOLUME_M3.contains(10e-3) && !VOLUME_M3.contains(1e300));
        assert!(PRESSURE_ABS_PA.contains(226_325.0) && !PRESSURE_ABS_PA.contains(1e300));
        assert!(SONIC_CONDUCTANCE_M3_PER_S_PA.contains(0.15e-8));
        assert!(PUMP_FLOW_KG_S.contains(1e-4) && !PUMP_FLOW_KG_S.contains(f64::NAN));
        assert!(POWER_W.contains(0.0) && !POWER_W.contains(-1.0));
        assert!(TIME_CONSTANT_S.contains(0.2) && !TIME_CONSTANT_S.contains(1e-9));
        let e = LENGTH_M.check("r", 1e300).unwrap_err();
        assert_eq!(e.field, "r");
        assert!(e.allowed.starts_with("> 0 m and ≤ 10 m"), "{}", e.allowed);
    }
}
