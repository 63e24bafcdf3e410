//! Pump characterization (S35, S36): flow and power against outlet pressure.
//!
//! A rigid tank of volume `V_t` is filled by the pump; `Q_pump = V_t/(R_s T) · dp_t/dt` (S36).
//! Two curves are fitted to the samples: the linear datasheet form
//! `Q = Q_free·(1 − p'/p'_zero)` (p' gauge) and a polynomial of chosen degree.

use crate::derivative::{SavitzkyGolay, SgConfig};
use crate::error::FitError;
use crate::log::PumpLog;
use crate::lsq::{FitQuality, Lsq, QualityAcc, check_pairs, min_max};
use crate::units::{P_ATM_PA, POLY_PRESSURE_SCALE_PA, R_S_T, kg_s_to_l_min_anr, poly_variable};

/// Options of the pump-flow fit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PumpFitOptions {
    /// Differentiation filter. The default (501 samples, order 2) spans 0.5 s at 1 kHz: a tank
    /// filling takes tens of seconds, so the curvature bias is negligible and the noise gain small.
    pub sg: SgConfig,
    /// Degree of the polynomial curve.
    pub poly_degree: usize,
}

impl Default for PumpFitOptions {
    fn default() -> Self {
        Self {
            sg: SgConfig {
                half_window: 250,
                order: 2,
            },
            poly_degree: 3,
        }
    }
}

/// Pump flow samples (S36).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct PumpSamples {
    /// Smoothed tank (= pump outlet) pressure, absolute Pa.
    pub p_tank_pa: Vec<f64>,
    /// Pump mass flow, kg/s.
    pub mass_flow_kg_s: Vec<f64>,
}

/// A polynomial in the gauge pressure `x = (p − p_a)/1e5` (units of 100 kPa), coefficients ascending.
#[derive(Debug, Clone, PartialEq)]
pub struct Polynomial {
    /// `c_0 … c_d`, multiplying `x^0 … x^d`.
    pub coefficients: Vec<f64>,
}

impl Polynomial {
    /// Value at absolute pressure `p_pa`.
    pub fn eval(&self, p_pa: f64) -> f64 {
        let x = poly_variable(p_pa);
        self.coefficients.iter().rev().fold(0.0, |acc, c| acc * x + c)
    }
}

/// A fitted model with its quality and the pressure range of its samples.
#[derive(Debug, Clone, PartialEq)]
pub struct CurveFit<M> {
    /// The model.
    pub model: M,
    /// Fit quality on the samples.
    pub quality: FitQuality,
    /// Lowest and highest sample pressure, absolute Pa: the model is trusted only here.
    pub domain_pa: (f64, f64),
}

/// Linear pump curve `Q = Q_free·(1 − p'/p'_zero)`, p' gauge (docs/model.md §14).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LinearPumpFlow {
    /// Flow against atmosphere, kg/s.
    pub free_flow_kg_s: f64,
    /// Outlet pressure at which the flow reaches zero, absolute Pa.
    pub zero_flow_p_pa: f64,
}

impl LinearPumpFlow {
    /// Mass flow at absolute outlet pressure `p_pa`, kg/s (not clamped: negative above `zero_flow_p_pa`).
    pub fn eval(&self, p_pa: f64) -> f64 {
        self.free_flow_kg_s * (1.0 - (p_pa - P_ATM_PA) / (self.zero_flow_p_pa - P_ATM_PA))
    }

    /// Free flow in L/min ANR, the datasheet unit.
    pub fn free_flow_l_min_anr(&self) -> f64 {
        kg_s_to_l_min_anr(self.free_flow_kg_s)
    }
}

/// Both pump-flow curves.
#[derive(Debug, Clone, PartialEq)]
pub struct PumpFlowFit {
    /// The linear datasheet form.
    pub linear: CurveFit<LinearPumpFlow>,
    /// The polynomial form.
    pub polynomial: CurveFit<Polynomial>,
}

/// Linear power curve `P = P_0 + k·p'`, p' gauge.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LinearPumpPower {
    /// Power against atmosphere, W.
    pub power_at_ambient_w: f64,
    /// Rise of power with outlet pressure, W/Pa.
    pub slope_w_per_pa: f64,
}

impl LinearPumpPower {
    /// Power at absolute outlet pressure `p_pa`, W.
    pub fn eval(&self, p_pa: f64) -> f64 {
        self.power_at_ambient_w + self.slope_w_per_pa * (p_pa - P_ATM_PA)
    }
}

/// Both pump-power curves (docs/model.md §7, Fig. S2c).
#[derive(Debug, Clone, PartialEq)]
pub struct PumpPowerFit {
    /// The linear form.
    pub linear: CurveFit<LinearPumpPower>,
    /// The polynomial form.
    pub polynomial: CurveFit<Polynomial>,
}

fn check_volume(v: f64) -> Result<(), FitError> {
    if !(v > 0.0 && v.is_finite()) {
        return Err(FitError::InvalidParameter {
            name: "tank_volume_m3",
            value: v,
            allowed: "> 0 m³, finite",
        });
    }
    Ok(())
}

/// Pump flow samples from a tank-filling log (S36). The first and last half-window are dropped:
/// there the filter fits off-centre and its noise gain is several times larger.
pub fn pump_flow_samples(log: &PumpLog, tank_volume_m3: f64, sg: SgConfig) -> Result<PumpSamples, FitError> {
    check_volume(tank_volume_m3)?;
    let filter = SavitzkyGolay::new(sg)?;
    let dpdt = filter.derivative(&log.t_s, &log.p_tank_pa)?;
    let p = filter.smooth(&log.p_tank_pa)?;
    let m = sg.half_window;
    let keep = m..log.t_s.len() - m;
    let gain = tank_volume_m3 / R_S_T;
    Ok(PumpSamples {
        p_tank_pa: p[keep.clone()].to_vec(),
        mass_flow_kg_s: dpdt[keep].iter().map(|d| gain * d).collect(),
    })
}

/// Least-squares polynomial of `degree` in `x = (p − p_a)/1e5`.
pub(crate) fn fit_polynomial(
    what: &'static str,
    p_pa: &[f64],
    y: &[f64],
    degree: usize,
) -> Result<CurveFit<Polynomial>, FitError> {
    if degree > 8 {
        return Err(FitError::InvalidParameter {
            name: "poly_degree",
            value: degree as f64,
            allowed: "0 ..= 8",
        });
    }
    let k = degree + 1;
    let mut lsq = Lsq::new(k);
    let mut row = vec![0.0; k];
    for (&p, &q) in p_pa.iter().zip(y) {
        let x = poly_variable(p);
        let mut xp = 1.0;
        for r in row.iter_mut() {
            *r = xp;
            xp *= x;
        }
        lsq.add_row(&mut row, q);
    }
    let model = Polynomial {
        coefficients: lsq.solve(what)?,
    };
    let mut acc = QualityAcc::default();
    for (&p, &q) in p_pa.iter().zip(y) {
        acc.push(q, model.eval(p));
    }
    Ok(CurveFit {
        model,
        quality: acc.finish(),
        domain_pa: min_max(p_pa),
    })
}

fn quality_of(p_pa: &[f64], y: &[f64], f: impl Fn(f64) -> f64) -> FitQuality {
    let mut acc = QualityAcc::default();
    for (&p, &q) in p_pa.iter().zip(y) {
        acc.push(q, f(p));
    }
    acc.finish()
}

/// Fits the linear and the polynomial pump-flow curve to samples.
pub fn fit_pump_flow(samples: &PumpSamples, poly_degree: usize) -> Result<PumpFlowFit, FitError> {
    const WHAT: &str = "pump flow fit";
    check_pairs(
        WHAT,
        "p_tank_pa",
        &samples.p_tank_pa,
        "mass_flow_kg_s",
        &samples.mass_flow_kg_s,
    )?;
    let (p, q) = (&samples.p_tank_pa, &samples.mass_flow_kg_s);
    let line = fit_polynomial(WHAT, p, q, 1)?;
    let (c0, c1) = (line.model.coefficients[0], line.model.coefficients[1]);
    if !(c0 > 0.0 && c1 < 0.0) {
        return Err(FitError::NonPhysical {
            what: WHAT,
            detail: format!(
                "the fitted line has flow {c0:.4e} kg/s at atmosphere and slope {:.4e} kg/s per kPa; a pump curve needs positive free flow falling with pressure",
                c1 / POLY_PRESSURE_SCALE_PA * 1e3
            ),
        });
    }
    let model = LinearPumpFlow {
        free_flow_kg_s: c0,
        zero_flow_p_pa: P_ATM_PA - c0 / c1 * POLY_PRESSURE_SCALE_PA,
    };
    let linear = CurveFit {
        model,
        quality: quality_of(p, q, |p| model.eval(p)),
        domain_pa: line.domain_pa,
    };
    let polynomial = fit_polynomial(WHAT, p, q, poly_degree)?;
    Ok(PumpFlowFit { linear, polynomial })
}

/// Samples and both flow curves from a pump log in one call.
pub fn fit_pump_log(
    log: &PumpLog,
    tank_volume_m3: f64,
    options: PumpFitOptions,
) -> Result<(PumpSamples, PumpFlowFit), FitError> {
    let samples = pump_flow_samples(log, tank_volume_m3, options.sg)?;
    let fit = fit_pump_flow(&samples, options.poly_degree)?;
    Ok((samples, fit))
}

/// Fits the linear and polynomial power curves to `(pressure, power)` samples.
pub fn fit_pump_power(p_pa: &[f64], power_w: &[f64], poly_degree: usize) -> Result<PumpPowerFit, FitError> {
    const WHAT: &str = "pump power fit";
    check_pairs(WHAT, "p_pa", p_pa, "power_w", power_w)?;
    let line = fit_polynomial(WHAT, p_pa, power_w, 1)?;
    let model = LinearPumpPower {
        power_at_ambient_w: line.model.coefficients[0],
        slope_w_per_pa: line.model.coefficients[1] / POLY_PRESSURE_SCALE_PA,
    };
    let linear = CurveFit {
        model,
        quality: line.quality,
        domain_pa: line.domain_pa,
    };
    let polynomial = fit_polynomial(WHAT, p_pa, power_w, poly_degree)?;
    Ok(PumpPowerFit { linear, polynomial })
}
