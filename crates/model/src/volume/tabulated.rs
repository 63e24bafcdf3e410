use serde::{Deserialize, Serialize};

use super::GeometricLimit;

/// A single chamber with a measured pressure–volume curve (EXTENSION), interpolated by a
/// monotone cubic (Fritsch–Carlson), so that `∂V/∂p ≥ 0` everywhere the data are monotone and
/// the S11 matrix cannot lose positivity between samples.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "TableData", into = "TableData")]
pub struct Tabulated {
    /// Absolute pressures, Pa, strictly increasing.
    pub p_abs_pa: Vec<f64>,
    /// Volumes, m³, non-decreasing.
    pub v_m3: Vec<f64>,
    /// Hermite slopes at the knots, m³/Pa (computed by [`Tabulated::new`]).
    slopes: Vec<f64>,
}

#[derive(Serialize, Deserialize)]
struct TableData {
    p_abs_pa: Vec<f64>,
    v_m3: Vec<f64>,
}

impl TryFrom<TableData> for Tabulated {
    type Error = String;
    fn try_from(d: TableData) -> Result<Self, String> {
        Tabulated::new(d.p_abs_pa, d.v_m3)
    }
}

impl From<Tabulated> for TableData {
    fn from(t: Tabulated) -> Self {
        TableData {
            p_abs_pa: t.p_abs_pa,
            v_m3: t.v_m3,
        }
    }
}

impl Tabulated {
    /// Builds the interpolant; `Err` names the first bad sample.
    pub fn new(p_abs_pa: Vec<f64>, v_m3: Vec<f64>) -> Result<Self, String> {
        let mut t = Tabulated {
            p_abs_pa,
            v_m3,
            slopes: Vec::new(),
        };
        t.validate()?;
        t.slopes = fritsch_carlson(&t.p_abs_pa, &t.v_m3);
        Ok(t)
    }

    pub fn validate(&self) -> Result<(), String> {
        let (p, v) = (&self.p_abs_pa, &self.v_m3);
        if p.len() != v.len() {
            return Err(format!("the table has {} pressures but {} volumes", p.len(), v.len()));
        }
        if p.len() < 2 {
            return Err("a volume table needs at least 2 points".into());
        }
        for i in 0..p.len() {
            if !p[i].is_finite() || !v[i].is_finite() || v[i] <= 0.0 {
                return Err(format!(
                    "point {i}: p = {} Pa, V = {} m³ must be finite with V > 0",
                    p[i], v[i]
                ));
            }
            if i > 0 && p[i] <= p[i - 1] {
                return Err(format!(
                    "point {i}: pressures must increase strictly ({} after {})",
                    p[i],
                    p[i - 1]
                ));
            }
            if i > 0 && v[i] < v[i - 1] {
                return Err(format!(
                    "point {i}: volume decreases with pressure ({} after {}): the chamber would be unstable",
                    v[i],
                    v[i - 1]
                ));
            }
        }
        Ok(())
    }

    pub fn evaluate(&self, p: f64, v: &mut [f64], jac: &mut [f64]) -> Result<(), GeometricLimit> {
        let (ps, vs) = (&self.p_abs_pa, &self.v_m3);
        let n = ps.len();
        if !(p >= ps[0] && p <= ps[n - 1]) {
            return Err(GeometricLimit::OutsideTable {
                p_abs_pa: p,
                min_pa: ps[0],
                max_pa: ps[n - 1],
            });
        }
        let i = match ps.binary_search_by(|x| x.total_cmp(&p)) {
            Ok(i) => i.min(n - 2),
            Err(i) => i - 1,
        };
        let h = ps[i + 1] - ps[i];
        let t = (p - ps[i]) / h;
        let (m0, m1) = (self.slopes[i], self.slopes[i + 1]);
        let (t2, t3) = (t * t, t * t * t);
        v[0] = (2.0 * t3 - 3.0 * t2 + 1.0) * vs[i]
            + (t3 - 2.0 * t2 + t) * h * m0
            + (-2.0 * t3 + 3.0 * t2) * vs[i + 1]
            + (t3 - t2) * h * m1;
        jac[0] = ((6.0 * t2 - 6.0 * t) * vs[i]
            + (3.0 * t2 - 4.0 * t + 1.0) * h * m0
            + (-6.0 * t2 + 6.0 * t) * vs[i + 1]
            + (3.0 * t2 - 2.0 * t) * h * m1)
            / h;
        Ok(())
    }
}

fn fritsch_carlson(x: &[f64], y: &[f64]) -> Vec<f64> {
    let n = x.len();
    let d: Vec<f64> = (0..n - 1).map(|i| (y[i + 1] - y[i]) / (x[i + 1] - x[i])).collect();
    let mut m = vec![0.0; n];
    m[0] = d[0];
    m[n - 1] = d[n - 2];
    for i in 1..n - 1 {
        m[i] = if d[i - 1] * d[i] <= 0.0 {
            0.0
        } else {
            0.5 * (d[i - 1] + d[i])
        };
    }
    for i in 0..n - 1 {
        if d[i] == 0.0 {
            m[i] = 0.0;
            m[i + 1] = 0.0;
            continue;
        }
        let (a, b) = (m[i] / d[i], m[i + 1] / d[i]);
        let s = a * a + b * b;
        if s > 9.0 {
            let tau = 3.0 / s.sqrt();
            m[i] = tau * a * d[i];
            m[i + 1] = tau * b * d[i];
        }
    }
    m
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tabulated_volume_passes_through_samples_and_stays_monotone() {
        let p = vec![100e3, 120e3, 140e3, 160e3, 200e3];
        let vv = vec![20e-6, 24e-6, 25e-6, 25.1e-6, 30e-6];
        let t = Tabulated::new(p.clone(), vv.clone()).unwrap();
        let mut v = [0.0];
        let mut j = [0.0];
        for (pi, vi) in p.iter().zip(&vv) {
            t.evaluate(*pi, &mut v, &mut j).unwrap();
            assert!((v[0] - vi).abs() < 1e-15);
        }
        let mut last = 0.0;
        for k in 0..=1000 {
            let pk = 100e3 + 100.0 * k as f64;
            t.evaluate(pk, &mut v, &mut j).unwrap();
            assert!(v[0] >= last - 1e-18 && j[0] >= -1e-18, "not monotone at {pk}");
            // The slope is the derivative of the value.
            let mut v2 = [0.0];
            t.evaluate((pk + 1.0).min(200e3), &mut v2, &mut [0.0]).unwrap();
            if pk + 1.0 <= 200e3 {
                assert!(((v2[0] - v[0]) - j[0]).abs() < 1e-3 * j[0].abs() + 1e-16);
            }
            last = v[0];
        }
        assert!(t.evaluate(99e3, &mut v, &mut j).is_err());
    }

    #[test]
    fn decreasing_volume_table_is_rejected_with_the_point() {
        let e = Tabulated::new(vec![1e5, 2e5, 3e5], vec![1e-6, 2e-6, 1.5e-6]).unwrap_err();
        assert!(e.contains("point 2"), "{e}");
    }
}
