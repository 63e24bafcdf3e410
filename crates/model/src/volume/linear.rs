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
        // Not `not_spd()`: a hand-built network may hold any finite matrix, and the run then
        // stops with the singular-matrix error naming the actuator and chamber (engine tests
        // rely on it); the system-file loader refuses a matrix that is not SPD.
        Ok(())
    }

    /// Why the compliance matrix is not symmetric positive definite, if it is not.
    ///
    /// Symmetric: `C = ∂V/∂p` of a conservative elastic body is a Hessian (of the stored
    /// energy's complement), so `C_ij = C_ji`. Positive definite: `xᵀ C x > 0` for every
    /// pressure change `x`, or some combination of pressures would shrink the chambers as they
    /// rise — the S11 system `(V/p + C) ṗ = …` then loses its positive mass matrix and the run
    /// diverges or stalls. Relative tolerance 1e-9 of the largest entry: entries written in
    /// decimal units convert to bit-different but equal values.
    pub fn not_spd(&self) -> Option<NotSpd> {
        let k = self.v0_m3.len();
        let c = &self.compliance_m3_per_pa;
        if c.len() != k * k {
            return None;
        }
        let scale = c.iter().fold(0.0_f64, |m, x| m.max(x.abs()));
        let tol = 1e-9 * scale;
        for i in 0..k {
            for j in i + 1..k {
                if (c[i * k + j] - c[j * k + i]).abs() > tol {
                    return Some(NotSpd::Asymmetric { row: j, col: i });
                }
            }
        }
        // Cholesky: a pivot ≤ 0 at k is the first leading minor that is not positive.
        let mut l = vec![0.0; k * k];
        for j in 0..k {
            let mut d = c[j * k + j];
            for m in 0..j {
                d -= l[j * k + m] * l[j * k + m];
            }
            if !(d > tol) {
                return Some(NotSpd::NotPositive { diagonal: j });
            }
            let d = d.sqrt();
            l[j * k + j] = d;
            for i in j + 1..k {
                let mut x = c[i * k + j];
                for m in 0..j {
                    x -= l[i * k + m] * l[j * k + m];
                }
                l[i * k + j] = x / d;
            }
        }
        None
    }
}

/// How a compliance matrix fails to be symmetric positive definite.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum NotSpd {
    /// `C[row][col] ≠ C[col][row]`.
    Asymmetric { row: usize, col: usize },
    /// The leading minor up to `diagonal` is not positive (a negative or too small diagonal
    /// entry, or cross terms larger than the chambers' own compliances).
    NotPositive { diagonal: usize },
}

impl std::fmt::Display for NotSpd {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match *self {
            NotSpd::Asymmetric { row, col } => write!(
                f,
                "compliance[{row}][{col}] differs from compliance[{col}][{row}]; the compliance matrix must be \
                 symmetric (∂V_i/∂p_j = ∂V_j/∂p_i for an elastic body)"
            ),
            NotSpd::NotPositive { diagonal } => write!(
                f,
                "the compliance matrix is not positive definite at compliance[{diagonal}][{diagonal}]: every \
                 chamber's own compliance must be > 0 and larger than its cross terms, or some pressures \
                 would shrink the chambers as they rise"
            ),
        }
    }
}

#[cfg(test)]
mod spd_tests {
    use super::*;

    fn m(c: [f64; 4]) -> LinearCompliance {
        LinearCompliance {
            v0_m3: vec![15e-6; 2],
            compliance_m3_per_pa: c.to_vec(),
        }
    }

    #[test]
    fn a_compliance_matrix_must_be_symmetric_positive_definite() {
        assert_eq!(m([5e-11, 1e-11, 1e-11, 5e-11]).not_spd(), None);
        assert_eq!(
            m([5e-11, -1e-9, 0.0, 5e-11]).not_spd(),
            Some(NotSpd::Asymmetric { row: 1, col: 0 })
        );
        assert_eq!(
            m([-5e-11, 0.0, 0.0, 5e-11]).not_spd(),
            Some(NotSpd::NotPositive { diagonal: 0 })
        );
        assert_eq!(
            m([5e-11, 0.0, 0.0, -5e-11]).not_spd(),
            Some(NotSpd::NotPositive { diagonal: 1 })
        );
        // Symmetric with positive diagonal, but the cross terms dominate: indefinite.
        assert_eq!(
            m([5e-11, 6e-11, 6e-11, 5e-11]).not_spd(),
            Some(NotSpd::NotPositive { diagonal: 1 })
        );
    }
}
