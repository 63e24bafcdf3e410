//! The pump: flow and electric power against pressure (docs/model.md §7, S35, S36).

use serde::{Deserialize, Serialize};

use crate::network::Port;

/// [`Curve::Linear`] at a rise `r`.
#[inline(always)]
fn linear(at_zero: f64, zero_at_pa: f64, r: f64) -> f64 {
    at_zero * (1.0 - r / zero_at_pa).max(0.0)
}

/// A two-coefficient [`Curve::Polynomial`] (the usual power curve): [`polynomial`]'s two
/// Horner steps, unrolled.
#[inline(always)]
fn line(c0: f64, c1: f64, r: f64) -> f64 {
    ((0.0 * r + c1) * r + c0).max(0.0)
}

/// [`Curve::Polynomial`] at a rise `r`, by Horner's rule.
#[inline(always)]
fn polynomial(c: &[f64], r: f64) -> f64 {
    c.iter().rev().fold(0.0, |acc, c| acc * r + c).max(0.0)
}

/// [`Curve::Table`] at a rise `r`.
#[inline(always)]
fn table(x: &[f64], y: &[f64], r: f64) -> f64 {
    let n = x.len();
    if r <= x[0] {
        return y[0];
    }
    if r >= x[n - 1] {
        return y[n - 1];
    }
    let i = x.partition_point(|v| *v <= r) - 1;
    let t = (r - x[i]) / (x[i + 1] - x[i]);
    y[i] + t * (y[i + 1] - y[i])
}

/// A curve `y(Δp)` against the pump's pressure rise (gauge outlet pressure for a pump that
/// draws from the atmosphere).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Curve {
    /// `y = y0·max(0, 1 − Δp/Δp_zero)`: the datasheet line from free flow to dead head.
    Linear { at_zero: f64, zero_at_pa: f64 },
    /// `y = Σ c_i Δp^i` (Δp in Pa), clamped at 0.
    Polynomial { coefficients: Vec<f64> },
    /// Piecewise-linear through `(Δp, y)` points, constant beyond the ends.
    Table { rise_pa: Vec<f64>, values: Vec<f64> },
}

impl Curve {
    #[inline(always)]
    pub fn eval(&self, rise_pa: f64) -> f64 {
        match self {
            Curve::Linear { at_zero, zero_at_pa } => linear(*at_zero, *zero_at_pa, rise_pa),
            Curve::Polynomial { coefficients } => match coefficients.as_slice() {
                &[c0, c1] => line(c0, c1, rise_pa),
                c => polynomial(c, rise_pa),
            },
            Curve::Table { rise_pa: x, values: y } => table(x, y, rise_pa),
        }
    }

    /// [`eval`](Self::eval) at `rise(j)`, added to each `out[j]`: the same values, with the
    /// curve's case chosen once rather than at every sample (a record's pump power).
    #[inline]
    pub fn add_each(&self, out: &mut [f64], rise: impl Fn(usize) -> f64) {
        #[inline(always)]
        fn add(out: &mut [f64], rise: impl Fn(usize) -> f64, y: impl Fn(f64) -> f64) {
            for (j, o) in out.iter_mut().enumerate() {
                *o += y(rise(j));
            }
        }
        match self {
            Curve::Linear { at_zero, zero_at_pa } => add(out, rise, |r| linear(*at_zero, *zero_at_pa, r)),
            Curve::Polynomial { coefficients } => match coefficients.as_slice() {
                &[c0, c1] => add(out, rise, |r| line(c0, c1, r)),
                c => add(out, rise, |r| polynomial(c, r)),
            },
            Curve::Table { rise_pa: x, values: y } => add(out, rise, |r| table(x, y, r)),
        }
    }

    /// Checks the curve's parameters; the error names the field (relative to the curve:
    /// `at_zero`, `coefficients[1]`, `values[2]`), its value and what is allowed.
    pub fn validate(&self) -> Result<(), InvalidValue> {
        let bad = |field: String, value: f64, allowed: &str| Err(InvalidValue::new(field, value, allowed));
        match self {
            Curve::Linear { at_zero, zero_at_pa } => {
                if !(at_zero.is_finite() && *at_zero >= 0.0) {
                    return bad("at_zero".into(), *at_zero, "finite and ≥ 0");
                }
                if !(zero_at_pa.is_finite() && *zero_at_pa > 0.0) {
                    return bad("zero_at".into(), *zero_at_pa, "finite and > 0 Pa (gauge)");
                }
            }
            Curve::Polynomial { coefficients } => {
                if coefficients.is_empty() {
                    return bad("coefficients".into(), f64::NAN, "at least one coefficient");
                }
                if let Some((i, c)) = coefficients.iter().enumerate().find(|(_, c)| !c.is_finite()) {
                    return bad(format!("coefficients[{i}]"), *c, "finite");
                }
            }
            Curve::Table { rise_pa, values } => {
                if rise_pa.len() < 2 || rise_pa.len() != values.len() {
                    return bad(
                        "values".into(),
                        values.len() as f64,
                        &format!("≥ 2 points, as many values as pressures ({})", rise_pa.len()),
                    );
                }
                if let Some(i) = (1..rise_pa.len()).find(|&i| !(rise_pa[i] > rise_pa[i - 1])) {
                    return bad(
                        format!("rise_pa[{i}]"),
                        rise_pa[i],
                        &format!(
                            "above the pressure before it ({} Pa): pressures increase strictly",
                            rise_pa[i - 1]
                        ),
                    );
                }
                if let Some((i, v)) = values.iter().enumerate().find(|(_, v)| !(v.is_finite() && **v >= 0.0)) {
                    return bad(format!("values[{i}]"), *v, "finite and ≥ 0");
                }
            }
        }
        Ok(())
    }

    /// The largest pressure rise the curve describes a delivery at: the dead head of a
    /// line, the last point of a table; `None` for a polynomial.
    fn dead_head_pa(&self) -> Option<f64> {
        match self {
            Curve::Linear { zero_at_pa, .. } => Some(*zero_at_pa),
            Curve::Table { rise_pa, .. } => rise_pa.last().copied(),
            Curve::Polynomial { .. } => None,
        }
    }
}

/// A parameter outside what the model allows: which one, its value, what is allowed. The
/// config crate maps `field` back to the file's key and its line and column.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("{field} = {} is not allowed; allowed: {allowed}", short(*value))]
pub struct InvalidValue {
    /// Path of the parameter relative to the validated item, e.g. `power.coefficients[1]`.
    pub field: String,
    pub value: f64,
    pub allowed: String,
}

impl InvalidValue {
    pub fn new(field: impl Into<String>, value: f64, allowed: impl Into<String>) -> Self {
        InvalidValue {
            field: field.into(),
            value,
            allowed: allowed.into(),
        }
    }

    /// The same error with `prefix.` before its field.
    pub fn within(self, prefix: &str) -> Self {
        InvalidValue {
            field: format!("{prefix}.{}", self.field),
            ..self
        }
    }
}

/// A number for a message: positional when short, else engineering form (`1e300`).
fn short(x: f64) -> String {
    if x == 0.0 || !x.is_finite() || (1e-4..1e7).contains(&x.abs()) {
        format!("{x}")
    } else {
        format!("{x:e}")
    }
}

/// Pressure rise up to which a power polynomial must stay ≥ 0 when the flow curve gives no
/// dead head: 1 MPa, beyond any pump the model is used for.
const POWER_CHECK_MAX_RISE_PA: f64 = 1e6;

/// How the pump's flow and power depend on its inlet pressure when it draws from a buffer
/// (EEAR). INFERRED (docs/model.md §7), configurable.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum InletModel {
    /// A displacement pump: the volumetric flow depends on the pressure rise `p_out − p_in`,
    /// the mass flow scales with inlet density `p_in/p_a`; the power depends on the rise.
    #[default]
    DensityAndRise,
    /// The curves depend on the outlet gauge pressure only and the mass flow scales with inlet
    /// density.
    DensityOnly,
}

/// A pump from atmosphere or a buffer into a node.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Pump {
    pub name: String,
    pub inlet: Port,
    /// Index of the node it fills.
    pub outlet: usize,
    /// Mass flow from the atmosphere at 101.325 kPa, kg/s, against the pressure rise, Pa.
    pub flow: Curve,
    /// Electric power while running, W, against the pressure rise, Pa.
    pub power: Curve,
    #[serde(default)]
    pub inlet_model: InletModel,
}

impl Pump {
    /// Checks both curves, and that the electric power is ≥ 0 over the pressure rises the
    /// pump delivers at (0 to the flow curve's dead head): [`Curve::eval`] clamps a
    /// polynomial at 0, so a negative power would silently count as no power at all.
    pub fn validate(&self) -> Result<(), InvalidValue> {
        self.flow.validate().map_err(|e| e.within("flow"))?;
        self.power.validate().map_err(|e| e.within("power"))?;
        if let Curve::Polynomial { coefficients: c } = &self.power {
            let raw = |r: f64| c.iter().rev().fold(0.0, |acc, k| acc * r + k);
            if raw(0.0) < 0.0 {
                return Err(InvalidValue::new(
                    "power.coefficients[0]",
                    c[0],
                    "≥ 0 W: the power at zero pressure rise",
                ));
            }
            let r_max = self.flow.dead_head_pa().unwrap_or(POWER_CHECK_MAX_RISE_PA);
            // Ends and 256 points between: exact for a line, dense enough for a fitted cubic.
            let n = 256;
            if let Some(r) = (0..=n)
                .map(|i| r_max * f64::from(i) / f64::from(n))
                .find(|r| raw(*r) < 0.0)
            {
                return Err(match c.as_slice() {
                    [p0, slope] => InvalidValue::new(
                        "power.coefficients[1]",
                        *slope,
                        format!(
                            "a slope ≥ {:e} W/Pa, so that the power stays ≥ 0 up to the dead head at {r_max:e} Pa",
                            -p0 / r_max
                        ),
                    ),
                    _ => InvalidValue::new(
                        "power.coefficients",
                        raw(r),
                        format!("a power ≥ 0 W at every rise from 0 to {r_max:e} Pa (it is negative at {r:e} Pa)"),
                    ),
                });
            }
        }
        Ok(())
    }

    /// Pressure rise the curves are read at.
    #[inline]
    fn rise(&self, p_in: f64, p_out: f64, p_atm: f64) -> f64 {
        match self.inlet_model {
            InletModel::DensityAndRise => p_out - p_in,
            InletModel::DensityOnly => p_out - p_atm,
        }
    }

    /// Mass flow when running (S35, S36 characterize it), kg/s.
    #[inline]
    pub fn mass_flow(&self, p_in: f64, p_out: f64, p_atm: f64) -> f64 {
        self.flow.eval(self.rise(p_in, p_out, p_atm)) * (p_in / p_atm).max(0.0)
    }

    /// Electric power when running, W.
    #[inline]
    pub fn power(&self, p_in: f64, p_out: f64, p_atm: f64) -> f64 {
        self.power.eval(self.rise(p_in, p_out, p_atm))
    }

    /// [`power`](Self::power) at each sample `j`, added to `w[j]`: the outlet at `p_out[j]`,
    /// the inlet at `p_in[j]` (`None`: the atmosphere). The same values as sample by sample.
    pub fn add_power_each(&self, w: &mut [f64], p_in: Option<&[f64]>, p_out: &[f64], p_atm: f64) {
        let w = &mut w[..p_out.len()];
        match p_in {
            None => self.power.add_each(w, |j| self.rise(p_atm, p_out[j], p_atm)),
            Some(p_in) => {
                let p_in = &p_in[..p_out.len()];
                self.power.add_each(w, |j| self.rise(p_in[j], p_out[j], p_atm))
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The curve's column form gives `eval`'s values to the bit, added to what is there, for
    /// every kind of curve, and a pump's power over a column is `power` at each sample, from
    /// the atmosphere and from a node, under both inlet models.
    #[test]
    fn the_column_forms_are_the_sample_forms_to_the_bit() {
        let curves = [
            Curve::Linear {
                at_zero: 6e-5,
                zero_at_pa: 200e3,
            },
            Curve::Polynomial {
                coefficients: vec![3.1, 1.7e-5],
            },
            Curve::Polynomial {
                coefficients: vec![2.0, 1e-5, -3e-11, 1e-16],
            },
            Curve::Table {
                rise_pa: vec![0.0, 5e4, 1.2e5],
                values: vec![1.0, 2.5, 0.5],
            },
        ];
        let rise: Vec<f64> = (0..300)
            .map(|j| -2e4 + 1e3 * j as f64 + 0.37 * (j as f64).sin())
            .collect();
        for c in &curves {
            let mut out: Vec<f64> = (0..300).map(|j| 0.1 * j as f64).collect();
            c.add_each(&mut out, |j| rise[j]);
            for (j, o) in out.iter().enumerate() {
                assert_eq!(
                    o.to_bits(),
                    (0.1 * j as f64 + c.eval(rise[j])).to_bits(),
                    "{c:?} at {}",
                    rise[j]
                );
            }
        }
        let p_out: Vec<f64> = (0..300).map(|j| 101_325.0 + 500.0 * j as f64).collect();
        let p_in: Vec<f64> = (0..300).map(|j| 101_325.0 + 90.0 * j as f64).collect();
        for model in [InletModel::DensityAndRise, InletModel::DensityOnly] {
            let pump = Pump {
                name: "pump".into(),
                inlet: Port::Atmosphere,
                outlet: 0,
                flow: curves[0].clone(),
                power: curves[2].clone(),
                inlet_model: model,
            };
            for inlet in [None, Some(&p_in[..])] {
                let mut w = vec![0.0; 300];
                pump.add_power_each(&mut w, inlet, &p_out, 101_325.0);
                for j in 0..300 {
                    let pin = inlet.map_or(101_325.0, |p| p[j]);
                    assert_eq!(w[j].to_bits(), (0.0 + pump.power(pin, p_out[j], 101_325.0)).to_bits());
                }
            }
        }
    }

    #[test]
    fn linear_pump_curve_falls_to_zero_at_dead_head() {
        let c = Curve::Linear {
            at_zero: 6e-5,
            zero_at_pa: 200e3,
        };
        assert_eq!(c.eval(0.0), 6e-5);
        assert!((c.eval(100e3) - 3e-5).abs() < 1e-18);
        assert_eq!(c.eval(250e3), 0.0);
    }

    #[test]
    fn pump_from_a_pressurized_buffer_moves_more_mass() {
        let p = Pump {
            name: "pump".into(),
            inlet: Port::Node(1),
            outlet: 0,
            flow: Curve::Linear {
                at_zero: 6e-5,
                zero_at_pa: 200e3,
            },
            power: Curve::Linear {
                at_zero: 5.0,
                zero_at_pa: 1e9,
            },
            inlet_model: InletModel::DensityAndRise,
        };
        let atm = 101_325.0;
        let from_atm = Pump {
            inlet: Port::Atmosphere,
            ..p.clone()
        };
        assert!(p.mass_flow(atm + 20e3, atm + 120e3, atm) > from_atm.mass_flow(atm, atm + 120e3, atm));
    }

    #[test]
    fn table_curve_interpolates_linearly() {
        let c = Curve::Table {
            rise_pa: vec![0.0, 100e3, 200e3],
            values: vec![4.0, 6.0, 7.0],
        };
        assert_eq!(c.eval(50e3), 5.0);
        assert_eq!(c.eval(300e3), 7.0);
    }
}
