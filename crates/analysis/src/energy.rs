//! Pneumatic energy account (EXTENSION, docs/model.md §9): where the isothermal exergy of the air
//! goes in a cycle.
//!
//! Air of mass dm at absolute pressure p and the ambient temperature T can do at most
//! dE = dm · R_s · T · ln(p / p_a) of work when it expands isothermally to the atmosphere p_a
//! (the seed's ∫p dV energy-path argument). Through a passage the mass flow ṁ carries the
//! exergy rate ṁ·R_s·T·ln(p_up/p_a) out of its upstream node and ṁ·R_s·T·ln(p_down/p_a) into
//! its downstream node; the difference ṁ·R_s·T·ln(p_up/p_down) is destroyed by throttling.
//! The same formula holds for reverse flow (ṁ < 0): both rates change sign, and the loss stays
//! ≥ 0 as long as air flows from the higher to the lower pressure.

use serde::Serialize;

use crate::air::Air;
use crate::error::{AnalysisError, Result, RowRef};
use crate::record::{GapRule, check_time};
use crate::series;
use crate::steady::CycleWindow;

/// What a passage does in the air supply.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum PassageRole {
    /// Tank → chamber (inlet valve): upstream is the tank.
    Supply,
    /// Chamber → chamber (IEAR link): upstream is the chamber being emptied.
    Recirculation,
    /// Chamber → atmosphere or → buffer (outlet valve, DIDO/EEAR): downstream is p_a or the buffer.
    Exhaust,
}

/// The sampled flow through one passage. All series share `t_s`.
#[derive(Debug, Clone, Copy)]
pub struct PassageFlow<'a> {
    /// Name used in errors and in the breakdown.
    pub name: &'a str,
    pub role: PassageRole,
    /// Sample times, s, strictly increasing.
    pub t_s: &'a [f64],
    /// Mass flow from upstream to downstream, kg/s (negative = reverse).
    pub mass_flow_kg_s: &'a [f64],
    /// Upstream pressure, Pa absolute.
    pub p_upstream_abs_pa: &'a [f64],
    /// Downstream pressure, Pa absolute (p_a for exhaust to atmosphere).
    pub p_downstream_abs_pa: &'a [f64],
}

/// One passage's share of the account, per cycle.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PassageExergy {
    pub name: String,
    pub role: PassageRole,
    /// Net mass through the passage, kg per cycle.
    pub mass_kg_per_cycle: f64,
    /// Exergy leaving the upstream node, J per cycle.
    pub exergy_upstream_j_per_cycle: f64,
    /// Exergy arriving in the downstream node, J per cycle.
    pub exergy_downstream_j_per_cycle: f64,
    /// Exergy destroyed in the passage (upstream − downstream), J per cycle.
    pub throttling_loss_j_per_cycle: f64,
}

/// Exergy balance of the air supply per cycle over a window of whole cycles.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct EnergyAccount {
    /// The window integrated over.
    pub window: CycleWindow,
    /// Exergy drawn from the tank by the supply passages, J per cycle.
    pub supplied_by_tank_j_per_cycle: f64,
    /// Of that, the exergy that arrives in the chambers, J per cycle.
    pub supply_delivered_j_per_cycle: f64,
    /// Exergy leaving the emptied chamber through recirculation links, J per cycle.
    pub recirculated_j_per_cycle: f64,
    /// Of that, the exergy that arrives in the filled chamber (recovered), J per cycle.
    pub recirculation_delivered_j_per_cycle: f64,
    /// Exergy destroyed by throttling in the recirculation links = recirculated − delivered,
    /// J per cycle (docs/model.md §9): the link throttles from the donor's pressure down to the
    /// receiver's.
    pub recirculation_link_loss_j_per_cycle: f64,
    /// Exergy of the exhaust air at the chamber's pressure, J per cycle.
    pub exhaust_j_per_cycle: f64,
    /// Of that, the exergy kept in a buffer (zero when exhausting to atmosphere), J per cycle.
    pub exhaust_retained_j_per_cycle: f64,
    /// Exhaust exergy lost = exhaust − retained, J per cycle.
    pub exhaust_lost_j_per_cycle: f64,
    /// Exergy destroyed by throttling in all passages, J per cycle.
    pub throttling_loss_j_per_cycle: f64,
    /// Breakdown by passage, in input order.
    pub passages: Vec<PassageExergy>,
}

fn check_series(name: &str, field: &str, y: &[f64], n: usize, positive: bool) -> Result<()> {
    let column = format!("{name}.{field}");
    if y.len() != n {
        return Err(AnalysisError::LengthMismatch {
            column,
            len: y.len(),
            expected: n,
        });
    }
    for (i, &v) in y.iter().enumerate() {
        if !v.is_finite() {
            return Err(AnalysisError::NotFinite {
                column,
                row: RowRef::Sample(i),
                value: v,
            });
        }
        if positive && v <= 0.0 {
            return Err(AnalysisError::PressureNotPositive {
                column,
                row: RowRef::Sample(i),
                value: v,
            });
        }
    }
    Ok(())
}

/// Integrate the exergy flows of every passage over `window` (trapezoidal rule on the sampled
/// exergy rates) and divide by the window's cycles. A pure function of its inputs.
pub fn energy_account(passages: &[PassageFlow<'_>], window: &CycleWindow, air: &Air) -> Result<EnergyAccount> {
    if window.cycles == 0 || window.end_s <= window.start_s {
        return Err(AnalysisError::InvalidParameter {
            name: "window.cycles",
            value: window.cycles as f64,
            allowed: "at least one cycle over a window with end_s > start_s",
        });
    }
    let rt = air.r_s_j_per_kg_k * air.temperature_k;
    let cycles = window.cycles as f64;
    let mut account = EnergyAccount {
        window: *window,
        supplied_by_tank_j_per_cycle: 0.0,
        supply_delivered_j_per_cycle: 0.0,
        recirculated_j_per_cycle: 0.0,
        recirculation_delivered_j_per_cycle: 0.0,
        recirculation_link_loss_j_per_cycle: 0.0,
        exhaust_j_per_cycle: 0.0,
        exhaust_retained_j_per_cycle: 0.0,
        exhaust_lost_j_per_cycle: 0.0,
        throttling_loss_j_per_cycle: 0.0,
        passages: Vec::with_capacity(passages.len()),
    };
    // Passages share their time base and their nodes' pressure series: a series that passed
    // a check passes it again, so each is checked once (the first error is the same).
    let mut checked: Vec<(*const f64, usize, bool)> = Vec::new();
    let mut check_once = |name: &str, field: &str, y: &[f64], n: usize, positive: bool| -> Result<bool> {
        let key = (y.as_ptr(), y.len(), positive);
        if checked.contains(&key) {
            return Ok(false);
        }
        check_series(name, field, y, n, positive)?;
        checked.push(key);
        Ok(true)
    };
    for p in passages {
        let n = p.t_s.len();
        if n < 2 {
            return Err(AnalysisError::TooFewSamples { found: n, needed: 2 });
        }
        if check_once(p.name, "t_s", p.t_s, n, false)? {
            check_time(p.t_s, GapRule::None)?;
        }
        check_series(p.name, "mass_flow_kg_s", p.mass_flow_kg_s, n, false)?;
        check_once(p.name, "p_upstream_abs_pa", p.p_upstream_abs_pa, n, true)?;
        check_once(p.name, "p_downstream_abs_pa", p.p_downstream_abs_pa, n, true)?;
        if window.start_s < p.t_s[0] || window.end_s > p.t_s[n - 1] {
            return Err(AnalysisError::WindowOutsideSeries {
                series: p.name.to_string(),
                start_s: window.start_s,
                end_s: window.end_s,
                t_first_s: p.t_s[0],
                t_last_s: p.t_s[n - 1],
            });
        }
        // The exergy rate m·R_s·T·ln(p/p_a). Without flow it is zero (of either sign, which
        // the sums cannot tell apart), and the logarithm is skipped: a valve is closed most
        // of a cycle.
        let rate = |m: f64, pr: f64| {
            let x = pr / air.atmosphere_pa;
            if m == 0.0 && x.is_finite() && x > 0.0 {
                0.0
            } else if x == 1.0 {
                // Air at the atmosphere's pressure (an exhaust's downstream end): ln 1 is +0
                // exactly, without the call.
                m * rt * 0.0
            } else {
                m * rt * x.ln()
            }
        };
        // `rate` is +0 exactly where this holds. A quotient of two numbers within 1e±150 is
        // within 1e±300, finite and positive: the division is needed only outside.
        let within = |v: f64| (1e-150..=1e150).contains(&v);
        let atmosphere_within = within(air.atmosphere_pa);
        let positive = |pr: f64| {
            (atmosphere_within && within(pr)) || {
                let x = pr / air.atmosphere_pa;
                x.is_finite() && x > 0.0
            }
        };
        let no_flow = |i: usize| {
            p.mass_flow_kg_s[i] == 0.0 && positive(p.p_upstream_abs_pa[i]) && positive(p.p_downstream_abs_pa[i])
        };
        let [up, down, mass] =
            series::integrate_linear_many_sparse(p.t_s, window.start_s, window.end_s, no_flow, |i| {
                let m = p.mass_flow_kg_s[i];
                [rate(m, p.p_upstream_abs_pa[i]), rate(m, p.p_downstream_abs_pa[i]), m]
            })
            .map(|v| v / cycles);
        match p.role {
            PassageRole::Supply => {
                account.supplied_by_tank_j_per_cycle += up;
                account.supply_delivered_j_per_cycle += down;
            }
            PassageRole::Recirculation => {
                account.recirculated_j_per_cycle += up;
                account.recirculation_delivered_j_per_cycle += down;
            }
            PassageRole::Exhaust => {
                account.exhaust_j_per_cycle += up;
                account.exhaust_retained_j_per_cycle += down;
            }
        }
        account.throttling_loss_j_per_cycle += up - down;
        account.passages.push(PassageExergy {
            name: p.name.to_string(),
            role: p.role,
            mass_kg_per_cycle: mass,
            exergy_upstream_j_per_cycle: up,
            exergy_downstream_j_per_cycle: down,
            throttling_loss_j_per_cycle: up - down,
        });
    }
    account.exhaust_lost_j_per_cycle = account.exhaust_j_per_cycle - account.exhaust_retained_j_per_cycle;
    account.recirculation_link_loss_j_per_cycle =
        account.recirculated_j_per_cycle - account.recirculation_delivered_j_per_cycle;
    Ok(account)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The account skips the logarithm where no air flows and integrates only the window's
    /// samples; it must give the straightforward formula's numbers to the last bit, with
    /// flows that stop (zeros of both signs) and reverse, on a window cutting intervals.
    #[test]
    fn the_fast_account_is_the_plain_trapezoid_of_the_exergy_rates_exactly() {
        let n = 3000;
        let t: Vec<f64> = (0..n).map(|i| i as f64 * 1e-3).collect();
        let q: Vec<f64> = (0..n)
            .map(|i| match (i / 200) % 4 {
                0 => 0.0,
                1 => 2e-4 * ((i as f64) * 0.01).sin(),
                2 => -0.0,
                _ => -1e-4,
            })
            .collect();
        let up: Vec<f64> = (0..n).map(|i| 180e3 + 1e3 * (i as f64 * 0.003).cos()).collect();
        let down: Vec<f64> = (0..n).map(|i| 101_325.0 + 10.0 * i as f64).collect();
        let air = Air::default();
        let window = CycleWindow {
            start_s: 0.3337,
            end_s: 2.7771,
            cycles: 3,
        };
        let flow = PassageFlow {
            name: "p",
            role: PassageRole::Supply,
            t_s: &t,
            mass_flow_kg_s: &q,
            p_upstream_abs_pa: &up,
            p_downstream_abs_pa: &down,
        };
        let acc = energy_account(&[flow, flow], &window, &air).unwrap();
        let rt = air.r_s_j_per_kg_k * air.temperature_k;
        let plain = |p: &[f64]| {
            let rate: Vec<f64> = q
                .iter()
                .zip(p)
                .map(|(&m, &pr)| m * rt * (pr / air.atmosphere_pa).ln())
                .collect();
            series::integrate_linear(&t, &rate, window.start_s, window.end_s) / 3.0
        };
        let (u, d) = (plain(&up), plain(&down));
        let m = series::integrate_linear(&t, &q, window.start_s, window.end_s) / 3.0;
        for e in &acc.passages {
            assert_eq!(e.exergy_upstream_j_per_cycle.to_bits(), u.to_bits());
            assert_eq!(e.exergy_downstream_j_per_cycle.to_bits(), d.to_bits());
            assert_eq!(e.mass_kg_per_cycle.to_bits(), m.to_bits());
        }
        assert!(u != 0.0 && d != 0.0 && m != 0.0);
    }
}
