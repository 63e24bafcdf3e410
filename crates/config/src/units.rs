//! Quantities with units at the edges (docs/model.md §2), converted to SI once, here.
//!
//! A quantity is a string `"<number> <unit>"` (the blank is optional): `"75 kPa"`, `"1 L"`,
//! `"3 L/min"`. Pressures are **gauge** unless followed by `abs` (`"176 kPa abs"`); every
//! function that returns a pressure returns it absolute, Pa. Volumetric flows are ANR (normal
//! conditions, 20 °C, 101.325 kPa) and become mass flows through `ρ_n` (kg/s = ρ_n·m³/s).
//!
//! Decimal prefixes are applied by shifting the decimal exponent of the number as written,
//! not by a floating-point multiplication, so `"7.35 mm"` is exactly the `f64` nearest to
//! 7.35e-3 (the value a Rust literal `7.35e-3` gives): a system file and a hand-built network
//! compare equal bit for bit.
//!
//! `³`, `²`, `·` and `µ` are accepted for `3`, `2`, `*` and `u`; blanks inside the unit are ignored.

use std::fmt;

/// What a quantity measures, with the units accepted for it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Dimension {
    /// Gauge unless marked `abs`.
    Pressure,
    /// A difference of pressures (Δp, thresholds on differences): `abs` is meaningless.
    PressureDifference,
    Volume,
    /// Mass flow, or ANR volumetric flow turned into mass flow.
    Flow,
    SonicConductance,
    Length,
    Stiffness,
    Time,
    Power,
    /// Power per pressure rise (a pump's power slope).
    PowerSlope,
    Frequency,
    /// Volume per pressure (linear chamber compliance).
    Compliance,
    Temperature,
}

/// How a unit converts: SI = number × 10^`exp10` × `factor`, plus an offset for °C.
#[derive(Clone, Copy)]
struct Unit {
    name: &'static str,
    exp10: i32,
    /// Extra non-decimal factor (1/60 for per-minute units).
    factor: f64,
    /// An ANR volumetric flow, to be multiplied by ρ_n.
    anr: bool,
    offset: f64,
}

const fn u(name: &'static str, exp10: i32) -> Unit {
    Unit {
        name,
        exp10,
        factor: 1.0,
        anr: false,
        offset: 0.0,
    }
}

const fn per_min(name: &'static str, exp10: i32) -> Unit {
    Unit {
        name,
        exp10,
        factor: 1.0 / 60.0,
        anr: true,
        offset: 0.0,
    }
}

const fn anr(name: &'static str, exp10: i32) -> Unit {
    Unit {
        name,
        exp10,
        factor: 1.0,
        anr: true,
        offset: 0.0,
    }
}

const PRESSURE: &[Unit] = &[
    u("Pa", 0),
    u("kPa", 3),
    u("MPa", 6),
    u("bar", 5),
    u("mbar", 2),
    u("hPa", 2),
];
const VOLUME: &[Unit] = &[
    u("m3", 0),
    u("L", -3),
    u("l", -3),
    u("dm3", -3),
    u("mL", -6),
    u("ml", -6),
    u("cm3", -6),
    u("cc", -6),
    u("mm3", -9),
    u("uL", -9),
];
const FLOW: &[Unit] = &[
    u("kg/s", 0),
    u("g/s", -3),
    u("mg/s", -6),
    per_min("L/min", -3),
    per_min("l/min", -3),
    per_min("mL/min", -6),
    per_min("ml/min", -6),
    anr("L/s", -3),
    anr("l/s", -3),
    anr("m3/s", 0),
];
const SONIC: &[Unit] = &[
    u("m3/(s*Pa)", 0),
    u("dm3/(s*bar)", -8),
    u("L/(s*bar)", -8),
    u("l/(s*bar)", -8),
];
const LENGTH: &[Unit] = &[u("m", 0), u("cm", -2), u("mm", -3), u("um", -6)];
const STIFFNESS: &[Unit] = &[u("N/m", 0), u("N/mm", 3), u("kN/m", 3)];
const TIME: &[Unit] = &[
    u("s", 0),
    u("ms", -3),
    u("us", -6),
    Unit {
        factor: 60.0,
        ..u("min", 0)
    },
];
const POWER: &[Unit] = &[u("W", 0), u("mW", -3), u("kW", 3)];
const POWER_SLOPE: &[Unit] = &[u("W/Pa", 0), u("W/kPa", -3), u("W/bar", -5), u("mW/kPa", -6)];
const FREQUENCY: &[Unit] = &[u("Hz", 0), u("kHz", 3), u("MHz", 6)];
const COMPLIANCE: &[Unit] = &[
    u("m3/Pa", 0),
    u("mL/kPa", -9),
    u("ml/kPa", -9),
    u("cm3/kPa", -9),
    u("L/kPa", -6),
    u("mL/bar", -11),
    u("L/bar", -8),
];
const TEMPERATURE: &[Unit] = &[
    u("K", 0),
    Unit {
        offset: 273.15,
        ..u("degC", 0)
    },
    Unit {
        offset: 273.15,
        ..u("°C", 0)
    },
    Unit {
        offset: 273.15,
        ..u("C", 0)
    },
];

impl Dimension {
    fn units(self) -> &'static [Unit] {
        match self {
            Dimension::Pressure | Dimension::PressureDifference => PRESSURE,
            Dimension::Volume => VOLUME,
            Dimension::Flow => FLOW,
            Dimension::SonicConductance => SONIC,
            Dimension::Length => LENGTH,
            Dimension::Stiffness => STIFFNESS,
            Dimension::Time => TIME,
            Dimension::Power => POWER,
            Dimension::PowerSlope => POWER_SLOPE,
            Dimension::Frequency => FREQUENCY,
            Dimension::Compliance => COMPLIANCE,
            Dimension::Temperature => TEMPERATURE,
        }
    }

    /// The name used in messages.
    pub fn name(self) -> &'static str {
        match self {
            Dimension::Pressure => "pressure",
            Dimension::PressureDifference => "pressure difference",
            Dimension::Volume => "volume",
            Dimension::Flow => "flow",
            Dimension::SonicConductance => "sonic conductance",
            Dimension::Length => "length",
            Dimension::Stiffness => "stiffness",
            Dimension::Time => "time",
            Dimension::Power => "power",
            Dimension::PowerSlope => "power per pressure",
            Dimension::Frequency => "frequency",
            Dimension::Compliance => "compliance",
            Dimension::Temperature => "temperature",
        }
    }

    /// The accepted units, for messages and docs.
    pub fn accepted(self) -> String {
        let mut names: Vec<&str> = self.units().iter().map(|u| u.name).collect();
        if self == Dimension::Flow {
            names.push("(volumetric flows are ANR)");
        }
        if self == Dimension::Pressure {
            names.push("(gauge; append `abs` for absolute)");
        }
        names.join(", ")
    }
}

/// A quantity that could not be read.
#[derive(Clone, Debug, PartialEq)]
pub struct UnitError {
    /// The text as written.
    pub value: String,
    pub dimension: Dimension,
    /// What is wrong with it.
    pub reason: String,
}

impl fmt::Display for UnitError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{:?} is not a valid {}: {}; accepted units: {}",
            self.value,
            self.dimension.name(),
            self.reason,
            self.dimension.accepted()
        )
    }
}

impl std::error::Error for UnitError {}

fn normalize_unit(s: &str) -> String {
    s.chars()
        .filter(|c| !c.is_whitespace())
        .map(|c| match c {
            '³' => '3',
            '²' => '2',
            '·' | '×' | '⋅' => '*',
            'µ' | 'μ' => 'u',
            c => c,
        })
        .collect()
}

/// `mantissa × 10^shift`, computed by rewriting the decimal exponent so that the result is
/// the correctly rounded value of the decimal number (no double rounding).
fn shift_decimal(number: &str, shift: i32) -> Option<f64> {
    let (mantissa, exp) = match number.find(['e', 'E']) {
        Some(i) => (&number[..i], number[i + 1..].parse::<i32>().ok()?),
        None => (number, 0),
    };
    let e = exp.checked_add(shift)?;
    format!("{mantissa}e{e}").parse().ok()
}

/// Splits `"75 kPa abs"` into the number text, the unit text and whether `abs` was given.
fn split(text: &str) -> Option<(&str, &str, bool)> {
    let t = text.trim();
    let end = t
        .char_indices()
        .find(|&(i, c)| {
            !(c.is_ascii_digit()
                || c == '.'
                || ((c == '+' || c == '-') && (i == 0 || matches!(t.as_bytes()[i - 1], b'e' | b'E')))
                || ((c == 'e' || c == 'E')
                    && i > 0
                    && t[i + 1..].starts_with(|d: char| d.is_ascii_digit() || d == '-' || d == '+')))
        })
        .map_or(t.len(), |(i, _)| i);
    let (number, rest) = t.split_at(end);
    let rest = rest.trim();
    let (unit, abs) = match rest.strip_suffix("abs") {
        Some(u) if u.is_empty() || u.ends_with(char::is_whitespace) => (u.trim_end(), true),
        _ => match rest.strip_suffix("gauge") {
            Some(u) if u.is_empty() || u.ends_with(char::is_whitespace) => (u.trim_end(), false),
            _ => (rest, false),
        },
    };
    if number.is_empty() {
        return None;
    }
    Some((number, unit, abs))
}

/// A quantity read from text: its SI value and, for pressures, whether it was marked `abs`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Reading {
    /// SI value; for pressures the value as written (gauge or absolute), Pa; for flows kg/s.
    pub si: f64,
    pub absolute: bool,
}

/// Reads `text` as a quantity of `dimension`. `rho_n` converts ANR volumetric flows.
pub fn read(text: &str, dimension: Dimension, rho_n: f64) -> Result<Reading, UnitError> {
    let err = |reason: String| UnitError {
        value: text.to_string(),
        dimension,
        reason,
    };
    let (number, unit_text, absolute) = split(text).ok_or_else(|| err("it does not start with a number".into()))?;
    let plain: f64 = number.parse().map_err(|_| err(format!("`{number}` is not a number")))?;
    if !plain.is_finite() {
        return Err(err(format!("`{number}` is not a finite number")));
    }
    if unit_text.is_empty() {
        return Err(err("the unit is missing".into()));
    }
    let unit_norm = normalize_unit(unit_text);
    let unit = dimension
        .units()
        .iter()
        .find(|u| u.name == unit_norm)
        .ok_or_else(|| err(format!("unknown unit `{unit_text}`")))?;
    if absolute && dimension != Dimension::Pressure {
        return Err(err(if dimension == Dimension::PressureDifference {
            "a pressure difference cannot be absolute (drop `abs`)".into()
        } else {
            "only pressures may be marked `abs`".into()
        }));
    }
    let mut si = shift_decimal(number, unit.exp10).ok_or_else(|| err(format!("`{number}` is out of range")))?;
    if unit.factor != 1.0 {
        si *= unit.factor;
    }
    if unit.anr {
        si *= rho_n;
    }
    si += unit.offset;
    if !si.is_finite() {
        return Err(err("the value overflows".into()));
    }
    Ok(Reading { si, absolute })
}

/// Absolute pressure, Pa, from `"75 kPa"` (gauge, relative to `p_atm_pa`) or `"176 kPa abs"`.
pub fn pressure_abs(text: &str, p_atm_pa: f64) -> Result<f64, UnitError> {
    let r = read(text, Dimension::Pressure, 0.0)?;
    Ok(if r.absolute { r.si } else { p_atm_pa + r.si })
}

/// Gauge pressure, Pa (an absolute one is converted with `p_atm_pa`).
pub fn pressure_gauge(text: &str, p_atm_pa: f64) -> Result<f64, UnitError> {
    let r = read(text, Dimension::Pressure, 0.0)?;
    Ok(if r.absolute { r.si - p_atm_pa } else { r.si })
}

/// A pressure difference, Pa (`abs` rejected).
pub fn pressure_difference(text: &str) -> Result<f64, UnitError> {
    Ok(read(text, Dimension::PressureDifference, 0.0)?.si)
}

macro_rules! simple {
    ($(#[$doc:meta])* $name:ident, $dim:ident) => {
        $(#[$doc])*
        pub fn $name(text: &str) -> Result<f64, UnitError> {
            Ok(read(text, Dimension::$dim, 0.0)?.si)
        }
    };
}

simple!(
    /// Volume, m³.
    volume, Volume
);
simple!(
    /// Sonic conductance, m³/(s·Pa) (ANR); 1 dm³/(s·bar) = 1e-8 m³/(s·Pa).
    sonic_conductance, SonicConductance
);
simple!(
    /// Length, m.
    length, Length
);
simple!(
    /// Stiffness, N/m.
    stiffness, Stiffness
);
simple!(
    /// Time, s.
    time, Time
);
simple!(
    /// Power, W.
    power, Power
);
simple!(
    /// Power per pressure rise, W/Pa.
    power_slope, PowerSlope
);
simple!(
    /// Frequency, Hz.
    frequency, Frequency
);
simple!(
    /// Compliance, m³/Pa.
    compliance, Compliance
);
simple!(
    /// Temperature, K.
    temperature, Temperature
);

/// Mass flow, kg/s: `"0.05 g/s"`, or an ANR volumetric flow `"3 L/min"` times `rho_n`.
pub fn mass_flow(text: &str, rho_n: f64) -> Result<f64, UnitError> {
    Ok(read(text, Dimension::Flow, rho_n)?.si)
}

/// Writes an SI value with the SI unit of `dimension` so that [`read`] gives it back exactly
/// (`{:?}` prints the shortest text that parses to the same `f64`). Pressures are written
/// absolute (`"176325 Pa abs"`); flows as mass flows.
pub fn write_si(si: f64, dimension: Dimension) -> String {
    let unit = match dimension {
        Dimension::Pressure => return format!("{si:?} Pa abs"),
        Dimension::PressureDifference => "Pa",
        Dimension::Volume => "m3",
        Dimension::Flow => "kg/s",
        Dimension::SonicConductance => "m3/(s*Pa)",
        Dimension::Length => "m",
        Dimension::Stiffness => "N/m",
        Dimension::Time => "s",
        Dimension::Power => "W",
        Dimension::PowerSlope => "W/Pa",
        Dimension::Frequency => "Hz",
        Dimension::Compliance => "m3/Pa",
        Dimension::Temperature => "K",
    };
    format!("{si:?} {unit}")
}

#[cfg(test)]
mod tests {
    use super::*;

    const ATM: f64 = 101_325.0;
    const RHO_N: f64 = ATM / (287.05 * 293.15);

    #[test]
    fn pressures_are_gauge_by_default_and_absolute_when_marked() {
        assert_eq!(pressure_abs("75 kPa", ATM).unwrap(), ATM + 75e3);
        assert_eq!(pressure_abs("0.75 bar", ATM).unwrap(), ATM + 75e3);
        assert_eq!(pressure_abs("75000 Pa", ATM).unwrap(), ATM + 75e3);
        assert_eq!(pressure_abs("75kPa", ATM).unwrap(), ATM + 75e3);
        assert_eq!(pressure_abs("176 kPa abs", ATM).unwrap(), 176e3);
        assert_eq!(pressure_abs("75 kPa gauge", ATM).unwrap(), ATM + 75e3);
        assert_eq!(pressure_gauge("176 kPa abs", ATM).unwrap(), 176e3 - ATM);
        assert_eq!(pressure_abs("-20 kPa", ATM).unwrap(), ATM - 20e3);
        assert_eq!(pressure_difference("10 kPa").unwrap(), 10e3);
        assert!(
            pressure_difference("10 kPa abs")
                .unwrap_err()
                .reason
                .contains("cannot be absolute")
        );
    }

    #[test]
    fn volumes_in_litres_millilitres_and_cubic_units() {
        assert_eq!(volume("1 L").unwrap(), 1e-3);
        assert_eq!(volume("100 mL").unwrap(), 100e-6);
        assert_eq!(volume("25 cm3").unwrap(), 25e-6);
        assert_eq!(volume("25 cm³").unwrap(), 25e-6);
        assert_eq!(volume("1e-3 m3").unwrap(), 1e-3);
    }

    #[test]
    fn anr_volumetric_flow_becomes_mass_flow_through_normal_density() {
        // docs/model.md §14's pump, as engine::reference builds it.
        assert_eq!(mass_flow("3 L/min", RHO_N).unwrap(), RHO_N * 3.0e-3 / 60.0);
        assert!((mass_flow("3 L/min", RHO_N).unwrap() - 6.0206e-5).abs() < 1e-8);
        assert_eq!(mass_flow("0.05 g/s", RHO_N).unwrap(), 0.05e-3);
        assert_eq!(mass_flow("1 L/s", RHO_N).unwrap(), 1e-3 * RHO_N);
    }

    #[test]
    fn sonic_conductance_in_datasheet_and_si_units() {
        assert_eq!(sonic_conductance("0.15 dm3/(s*bar)").unwrap(), 0.15e-8);
        assert_eq!(sonic_conductance("0.15 dm³/(s·bar)").unwrap(), 0.15e-8);
        assert_eq!(sonic_conductance("1.5e-9 m3/(s*Pa)").unwrap(), 1.5e-9);
        // The unit table's entry is the model's one conversion (fit prints snippets with it).
        assert_eq!(
            sonic_conductance("1 dm3/(s*bar)").unwrap(),
            airloop_model::air::DM3_PER_S_BAR
        );
        assert_eq!(sonic_conductance("1.5e-9 m3/(s * Pa)").unwrap(), 1.5e-9);
    }

    #[test]
    fn decimal_prefixes_give_the_literal_value_bit_for_bit() {
        // 7.35 * 1e-3 != 7.35e-3 in f64; the exponent shift must not double-round.
        assert_eq!(length("7.35 mm").unwrap(), 7.35e-3);
        assert_eq!(length("0.735 cm").unwrap(), 7.35e-3);
        assert_eq!(length("0.15 m").unwrap(), 0.15);
        assert_eq!(length("1.5e2 mm").unwrap(), 0.15);
    }

    #[test]
    fn stiffness_time_power_frequency_compliance() {
        assert_eq!(stiffness("400 N/m").unwrap(), 400.0);
        assert_eq!(time("0.2 s").unwrap(), 0.2);
        assert_eq!(time("200 ms").unwrap(), 0.2);
        assert_eq!(power("2 W").unwrap(), 2.0);
        assert_eq!(frequency("1 kHz").unwrap(), 1000.0);
        assert_eq!(frequency("1000 Hz").unwrap(), 1000.0);
        assert_eq!(compliance("1 mL/kPa").unwrap(), 1e-9);
        assert_eq!(compliance("-0.05 mL/kPa").unwrap(), -0.05e-9);
        assert_eq!(power_slope("0.02 W/kPa").unwrap(), 0.02e-3);
        assert!((temperature("20 °C").unwrap() - 293.15).abs() < 1e-12);
    }

    #[test]
    fn errors_name_the_value_the_dimension_and_the_accepted_units() {
        let e = pressure_abs("75 kpa", ATM).unwrap_err();
        let msg = e.to_string();
        assert!(msg.contains("\"75 kpa\""), "{msg}");
        assert!(msg.contains("pressure"), "{msg}");
        assert!(msg.contains("kPa, MPa, bar"), "{msg}");
        assert!(volume("1").unwrap_err().reason.contains("missing"));
        assert!(volume("L").unwrap_err().reason.contains("number"));
        assert!(volume("1 L abs").unwrap_err().reason.contains("only pressures"));
        assert!(time("1e999 s").is_err());
        assert!(time("nan s").is_err());
        assert!(
            length("1 kg")
                .unwrap_err()
                .to_string()
                .contains("accepted units: m, cm, mm")
        );
    }

    #[test]
    fn si_text_round_trips_exactly() {
        let cases = [
            (176_325.0, Dimension::Pressure),
            (1.234_567_890_123e-5, Dimension::Flow),
            (0.15e-8, Dimension::SonicConductance),
            (7.35e-3, Dimension::Length),
            (-5e-11, Dimension::Compliance),
            (1e-3, Dimension::Volume),
            (0.2, Dimension::Time),
            (2e-5, Dimension::PowerSlope),
            (1e3, Dimension::Frequency),
            (293.15, Dimension::Temperature),
            (400.0, Dimension::Stiffness),
            (6.0, Dimension::Power),
            (10e3, Dimension::PressureDifference),
        ];
        for (x, d) in cases {
            let text = write_si(x, d);
            let r = read(&text, d, RHO_N).unwrap();
            assert_eq!(r.si, x, "{text}");
            assert_eq!(r.absolute, d == Dimension::Pressure);
        }
    }
}
