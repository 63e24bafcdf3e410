//! The pump: flow and electric power against pressure (docs/model.md §7, S35, S36).

use serde::{Deserialize, Serialize};

use crate::network::Port;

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
    #[inline]
    pub fn eval(&self, rise_pa: f64) -> f64 {
        match self {
            Curve::Linear { at_zero, zero_at_pa } => at_zero * (1.0 - rise_pa / zero_at_pa).max(0.0),
            Curve::Polynomial { coefficients } => {
                coefficients.iter().rev().fold(0.0, |acc, c| acc * rise_pa + c).max(0.0)
            }
            Curve::Table { rise_pa: x, values: y } => {
                let n = x.len();
                if rise_pa <= x[0] {
                    return y[0];
                }
                if rise_pa >= x[n - 1] {
                    return y[n - 1];
                }
                let i = x.partition_point(|v| *v <= rise_pa) - 1;
                let t = (rise_pa - x[i]) / (x[i + 1] - x[i]);
                y[i] + t * (y[i + 1] - y[i])
            }
        }
    }

    pub fn validate(&self, what: &str) -> Result<(), String> {
        match self {
            Curve::Linear { at_zero, zero_at_pa } => {
                if !(at_zero.is_finite() && *at_zero >= 0.0) {
                    return Err(format!(
                        "{what}: value at zero pressure {at_zero} must be finite and ≥ 0"
                    ));
                }
                if !(zero_at_pa.is_finite() && *zero_at_pa > 0.0) {
                    return Err(format!("{what}: zero_at = {zero_at_pa} Pa must be positive"));
                }
            }
            Curve::Polynomial { coefficients } => {
                if coefficients.is_empty() || coefficients.iter().any(|c| !c.is_finite()) {
                    return Err(format!("{what}: polynomial needs at least one finite coefficient"));
                }
            }
            Curve::Table { rise_pa, values } => {
                if rise_pa.len() < 2 || rise_pa.len() != values.len() {
                    return Err(format!(
                        "{what}: a table needs ≥ 2 points and as many values as pressures ({} vs {})",
                        rise_pa.len(),
                        values.len()
                    ));
                }
                if let Some(w) = rise_pa.windows(2).find(|w| !(w[1] > w[0])) {
                    return Err(format!(
                        "{what}: table pressures must increase strictly ({} then {})",
                        w[0], w[1]
                    ));
                }
                if let Some(v) = values.iter().find(|v| !(v.is_finite() && **v >= 0.0)) {
                    return Err(format!("{what}: table value {v} must be finite and ≥ 0"));
                }
            }
        }
        Ok(())
    }
}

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
}

#[cfg(test)]
mod tests {
    use super::*;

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
