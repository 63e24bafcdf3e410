//! Two-point (hysteresis) pump control on the tank pressure (docs/model.md §7).

use crate::error::ControlError;
use crate::{Condition, P_ATM_PA};

/// Default switch-on tank pressure, 120 kPa gauge (all the paper's experiments).
pub const DEFAULT_P_TANK_LOW_PA: f64 = 120_000.0 + P_ATM_PA;
/// Default switch-off tank pressure, 125 kPa gauge.
pub const DEFAULT_P_TANK_HIGH_PA: f64 = 125_000.0 + P_ATM_PA;

/// Runs the pump while the tank is low: on when `p(tank) <= p_tank_low`, off when
/// `p(tank) >= p_tank_high`, unchanged in between (docs/model.md §7).
///
/// The bounds are inclusive so that an event-located crossing (margin exactly 0) switches.
/// At the first update the pump starts on unless the tank is already at `p_tank_high`.
#[derive(Clone, Debug, PartialEq)]
pub struct PumpHysteresis {
    tank: usize,
    p_on_below_pa: f64,
    p_off_above_pa: f64,
    on: bool,
    started: bool,
}

impl PumpHysteresis {
    /// Hysteresis on sensor node `tank`, absolute Pa.
    pub fn new(tank: usize, p_tank_low_pa: f64, p_tank_high_pa: f64) -> Result<Self, ControlError> {
        crate::error::positive("p_tank_low", p_tank_low_pa)?;
        crate::error::positive("p_tank_high", p_tank_high_pa)?;
        if p_tank_low_pa >= p_tank_high_pa {
            return Err(ControlError::PumpThresholdOrder {
                p_on_below_pa: p_tank_low_pa,
                p_off_above_pa: p_tank_high_pa,
            });
        }
        Ok(PumpHysteresis {
            tank,
            p_on_below_pa: p_tank_low_pa,
            p_off_above_pa: p_tank_high_pa,
            on: false,
            started: false,
        })
    }

    /// Hysteresis from gauge kPa (as config files and the paper give it).
    pub fn from_gauge_kpa(tank: usize, low_kpa: f64, high_kpa: f64) -> Result<Self, ControlError> {
        Self::new(
            tank,
            crate::gauge_kpa_to_abs_pa(low_kpa),
            crate::gauge_kpa_to_abs_pa(high_kpa),
        )
    }

    /// The paper's 120 / 125 kPa gauge.
    pub fn paper_default(tank: usize) -> Self {
        PumpHysteresis {
            tank,
            p_on_below_pa: DEFAULT_P_TANK_LOW_PA,
            p_off_above_pa: DEFAULT_P_TANK_HIGH_PA,
            on: false,
            started: false,
        }
    }

    pub fn tank(&self) -> usize {
        self.tank
    }
    pub fn p_tank_low_pa(&self) -> f64 {
        self.p_on_below_pa
    }
    pub fn p_tank_high_pa(&self) -> f64 {
        self.p_off_above_pa
    }
    pub fn is_on(&self) -> bool {
        self.on
    }

    /// Forgets the state: the next update starts afresh.
    pub fn reset(&mut self) {
        self.on = false;
        self.started = false;
    }

    /// Reads the tank pressure and returns whether the pump runs.
    #[inline]
    pub fn update(&mut self, p_abs_pa: &[f64]) -> bool {
        let p = p_abs_pa[self.tank];
        if !self.started {
            self.started = true;
            // NaN compares false: an unreadable tank starts the pump, as a low one would.
            self.on = p < self.p_off_above_pa || p.is_nan();
        } else if self.on && p >= self.p_off_above_pa {
            self.on = false;
        } else if !self.on && p <= self.p_on_below_pa {
            self.on = true;
        }
        self.on
    }

    /// The condition whose becoming true switches the pump next.
    pub fn next_switch(&self) -> Condition {
        if self.on {
            Condition::AtLeast {
                node: self.tank,
                p_pa: self.p_off_above_pa,
            }
        } else {
            Condition::AtMost {
                node: self.tank,
                p_pa: self.p_on_below_pa,
            }
        }
    }
}
