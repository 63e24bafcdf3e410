use serde::{Deserialize, Serialize};

use super::{GeometricLimit, positive};

/// Linear compliance `V_i = V0_i + Σ_j C_ij (p_j − p_a)` (EXTENSION): a first-order model of
/// any soft chamber, with cross terms for chambers that squeeze each other.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LinearCompliance {
    /// Volume of each chamber at atmospheric pressure, m³.
    pub v0_m3: Vec<f64>,
    /// Row-major compliance matrix `C_ij`, m³/Pa (k×k).
    pub compliance_m3_per_pa: Vec<f64>,
}

impl LinearCompliance {
    /// One chamber with compliance `c` m³/Pa.
    pub fn single(v0_m3: f64, c_m3_per_pa: f64) -> Self {
        LinearCompliance {
            v0_m3: vec![v0_m3],
            compliance_m3_per_pa: vec![c_m3_per_pa],
        }
    }

    pub fn evaluate(&self, p: &[f64], p_atm: f64, v: &mut [f64], jac: &mut [f64]) -> Result<(), GeometricLimit> {
        let k = self.v0_m3.len();
        jac.copy_from_slice(&self.compliance_m3_per_pa);
        for i in 0..k {
            let mut acc = self.v0_m3[i];
            for j in 0..k {
                acc += self.compliance_m3_per_pa[i * k + j] * (p[j] - p_atm);
            }
            v[i] = acc;
        }
        Ok(())
    }

    pub fn validate(&self) -> Result<(), String> {
        let k = self.v0_m3.len();
        if k == 0 {
            return Err("v0 must list at least one chamber volume".into());
        }
        if self.compliance_m3_per_pa.len() != k * k {
            return Err(format!(
                "compliance has {} entries; {k} chambers need a {k}×{k} matrix ({} entries)",
                self.compliance_m3_per_pa.len(),
                k * k
            ));
        }
        for (i, v) in self.v0_m3.iter().enumerate() {
            positive(&format!("v0[{i}]"), *v)?;
        }
        if let Some(c) = self.compliance_m3_per_pa.iter().find(|c| !c.is_finite()) {
            return Err(format!("compliance entry {c} must be finite"));
        }
        Ok(())
    }
}
