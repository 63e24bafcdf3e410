//! Quantities with units at the command line's edge: `75kPa`, `0.75 bar`, `60s`, `2.5W`,
//! ranges `50kPa..100kPa:10kPa` and lists `5kPa,10kPa`. Everything is returned in SI (Pa, s,
//! W); pressures stay as the user wrote them (gauge, as in the paper).
//!
//! Kept here, not in the config crate, only until `airloop_config::units` lands; the parsers
//! are the clap value parsers of the CLI, so their error text is what a user reads.

/// Largest number of points a range may expand to: a typo in the step (`1Pa`) should fail
/// loudly instead of queueing millions of runs.
pub const MAX_RANGE_POINTS: usize = 10_000;

struct Unit {
    names: &'static [&'static str],
    /// SI value of one unit.
    scale: f64,
}

const PRESSURE: &[Unit] = &[
    Unit {
        names: &["pa"],
        scale: 1.0,
    },
    Unit {
        names: &["kpa"],
        scale: 1e3,
    },
    Unit {
        names: &["mpa"],
        scale: 1e6,
    },
    Unit {
        names: &["mbar"],
        scale: 1e2,
    },
    Unit {
        names: &["bar"],
        scale: 1e5,
    },
];
const TIME: &[Unit] = &[
    Unit {
        names: &["s", "sec"],
        scale: 1.0,
    },
    Unit {
        names: &["ms"],
        scale: 1e-3,
    },
    Unit {
        names: &["min"],
        scale: 60.0,
    },
];
const POWER: &[Unit] = &[
    Unit {
        names: &["w"],
        scale: 1.0,
    },
    Unit {
        names: &["mw"],
        scale: 1e-3,
    },
];

fn quantity(text: &str, what: &str, units: &[Unit], allowed: &str) -> Result<f64, String> {
    let t = text.trim();
    let split = t
        .find(|c: char| !(c.is_ascii_digit() || matches!(c, '.' | '-' | '+' | 'e' | 'E')))
        .unwrap_or(t.len());
    // An exponent `e` directly before a unit letter would be eaten by the number: back off
    // to the last digit so `5e3Pa` and `10 s` both split right.
    let (mut num, mut unit) = t.split_at(split);
    while num.ends_with(['e', 'E']) {
        let cut = num.len() - 1;
        (num, unit) = t.split_at(cut);
    }
    let unit = unit.trim();
    let value: f64 = num.parse().map_err(|_| {
        format!(
            "'{text}' is not a {what}: expected a number with a unit ({allowed}), e.g. {}",
            example(what)
        )
    })?;
    if unit.is_empty() {
        return Err(format!(
            "'{text}' has no unit: write the {what} with one of {allowed}, e.g. {}",
            example(what)
        ));
    }
    let u = units
        .iter()
        .find(|u| u.names.iter().any(|n| n.eq_ignore_ascii_case(unit)))
        .ok_or_else(|| format!("'{text}': unknown {what} unit '{unit}'; allowed: {allowed}"))?;
    let si = value * u.scale;
    if !si.is_finite() {
        return Err(format!("'{text}' is not a finite {what}"));
    }
    Ok(si)
}

fn example(what: &str) -> &'static str {
    match what {
        "pressure" => "75kPa",
        "duration" => "60s",
        _ => "2.5W",
    }
}

/// A gauge pressure, Pa: `75kPa`, `0.75bar`, `75000Pa`, `750mbar`.
pub fn pressure_pa(text: &str) -> Result<f64, String> {
    quantity(text, "pressure", PRESSURE, "Pa, kPa, MPa, mbar, bar")
}

/// A duration, s: `60s`, `500ms`, `2min`. Must be positive.
pub fn duration_s(text: &str) -> Result<f64, String> {
    let s = quantity(text, "duration", TIME, "s, ms, min")?;
    if s <= 0.0 {
        return Err(format!("duration '{text}' must be positive"));
    }
    Ok(s)
}

/// An electric power, W: `2.5W`, `500mW`. Must not be negative.
pub fn power_w(text: &str) -> Result<f64, String> {
    let w = quantity(text, "power", POWER, "W, mW")?;
    if w < 0.0 {
        return Err(format!("power '{text}' must not be negative"));
    }
    Ok(w)
}

/// A set of pressures, Pa (a newtype so clap takes it as one value, not as repeats).
#[derive(Clone, Debug, PartialEq)]
pub struct PressureSet(pub Vec<f64>);

/// clap value parser of a [`PressureSet`]; see [`pressure_set_pa`].
pub fn pressure_set(text: &str) -> Result<PressureSet, String> {
    pressure_set_pa(text).map(PressureSet)
}

/// Pressures for a sweep, Pa: a range `LO..HI:STEP` (HI included when the steps land on it),
/// a comma list `5kPa,10kPa`, or a single value.
pub fn pressure_set_pa(text: &str) -> Result<Vec<f64>, String> {
    if let Some((lo, rest)) = text.split_once("..") {
        let (hi, step) = rest
            .split_once(':')
            .ok_or_else(|| format!("range '{text}' needs a step: LO..HI:STEP, e.g. 50kPa..100kPa:10kPa"))?;
        let (lo, hi, step) = (pressure_pa(lo)?, pressure_pa(hi)?, pressure_pa(step)?);
        if step <= 0.0 {
            return Err(format!("range '{text}': the step must be positive"));
        }
        if hi < lo {
            return Err(format!("range '{text}': the end is below the start"));
        }
        // Round-off of (hi − lo)/step must not drop the end point the user wrote.
        let n = ((hi - lo) / step + 1e-9).floor() as usize + 1;
        if n > MAX_RANGE_POINTS {
            return Err(format!(
                "range '{text}' has {n} points; at most {MAX_RANGE_POINTS} are allowed"
            ));
        }
        return Ok((0..n).map(|i| lo + i as f64 * step).collect());
    }
    let v: Vec<f64> = text.split(',').map(pressure_pa).collect::<Result<_, _>>()?;
    Ok(v)
}

/// Pressure in kPa for printing: `75`, `7.5`, never `75.00000001`.
pub fn kpa(p_pa: f64) -> String {
    let k = p_pa / 1e3;
    let r = (k * 1e6).round() / 1e6;
    format!("{r}")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pressures_in_each_unit_agree() {
        for t in [
            "75kPa", "75 kPa", "0.75bar", "75000Pa", "750mbar", "0.075MPa", "7.5e4Pa", "75KPA",
        ] {
            let p = pressure_pa(t).unwrap();
            assert!((p - 75e3).abs() < 1e-6, "{t} gave {p}");
        }
    }

    #[test]
    fn a_bare_number_or_unknown_unit_is_refused_with_the_allowed_units() {
        let e = pressure_pa("75").unwrap_err();
        assert!(e.contains("no unit") && e.contains("kPa"), "{e}");
        let e = pressure_pa("75psi").unwrap_err();
        assert!(e.contains("'psi'") && e.contains("bar"), "{e}");
        let e = pressure_pa("fastkPa").unwrap_err();
        assert!(e.contains("not a pressure"), "{e}");
    }

    #[test]
    fn durations_and_powers_convert_to_si() {
        assert_eq!(duration_s("500ms").unwrap(), 0.5);
        assert_eq!(duration_s("2min").unwrap(), 120.0);
        assert!(duration_s("0s").is_err());
        assert_eq!(power_w("500mW").unwrap(), 0.5);
        assert!(power_w("-1W").is_err());
    }

    #[test]
    fn a_range_includes_its_end_despite_round_off() {
        let v = pressure_set_pa("50kPa..100kPa:10kPa").unwrap();
        assert_eq!(v.len(), 6);
        assert!((v[5] - 100e3).abs() < 1e-6);
        let v = pressure_set_pa("0.1bar..0.3bar:0.1bar").unwrap();
        assert_eq!(v.len(), 3);
        assert_eq!(pressure_set_pa("5kPa,10kPa,15kPa").unwrap(), vec![5e3, 10e3, 15e3]);
    }

    #[test]
    fn a_bad_range_says_what_is_wrong() {
        assert!(pressure_set_pa("50kPa..100kPa").unwrap_err().contains("needs a step"));
        assert!(
            pressure_set_pa("100kPa..50kPa:10kPa")
                .unwrap_err()
                .contains("below the start")
        );
        assert!(pressure_set_pa("50kPa..100kPa:0kPa").unwrap_err().contains("positive"));
        assert!(pressure_set_pa("0Pa..1MPa:1Pa").unwrap_err().contains("at most"));
    }
}
