//! Phase-list templates for the paper's air-supply mechanisms (docs/model.md §8, INFERRED).
//!
//! Groups `g_0 … g_(G−1)` are in rhythmic order; `g_(k−1)` of `k = 0` is the last group.
//! - **DIDO**, phase k: `inlet(c)` until `p(c) >= p_high` for every c in `g_k`, and the vent
//!   of every c in `g_(k−1)` until `p(c) <= p_low` (the vent is `outlet(c)` to atmosphere).
//! - **IEAR**: before DIDO phase k, a recirculation phase: for each position j,
//!   `link(g_(k−1)[j] → g_k[j])` until `p(from) − p(to) <= Δp`.
//! - **EEAR**: DIDO whose vent is a two-step chain (the no-deadlock rule): `buffer_outlet(c)`
//!   until `p(c) <= p_low` **or** `p(c) − p(buffer) <= δ_stall`; then `outlet(c)` to
//!   atmosphere until `p(c) <= p_low` (done at once if the buffer already got it there).
//!   So a buffer that is too full to take more exhaust makes the chamber finish to
//!   atmosphere instead of waiting for the pump to empty the buffer.
//! - **IEAR+EEAR**: IEAR with EEAR's vents.
//!
//! A cycle starts with phase 0 (for IEAR: the recirculation into `g_0`).

mod dido;
mod eear;
mod iear;

use alloc::string::String;
use alloc::vec::Vec;
use core::fmt;
use core::str::FromStr;

use crate::P_ATM_PA;
use crate::error::ControlError;
use crate::phase::Phase;

/// Default δ_stall of the EEAR rule: 2 kPa.
pub const DEFAULT_BUFFER_STALL_PA: f64 = 2_000.0;

/// The valves and sensor of one chamber.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ChamberPorts {
    /// Sensor node of the chamber pressure.
    pub sensor: usize,
    /// Valve tank → chamber.
    pub inlet: usize,
    /// Valve chamber → atmosphere.
    pub outlet: usize,
    /// Valve chamber → buffer (EEAR only).
    pub buffer_outlet: Option<usize>,
}

/// A valve between two chambers (by chamber index). One entry serves both directions
/// unless the reverse ordered pair has its own entry (flow directivity, docs/model.md §5).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Link {
    pub from: usize,
    pub to: usize,
    pub valve: usize,
}

/// Where the templates find their valves and sensors.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct Layout {
    pub chambers: Vec<ChamberPorts>,
    pub links: Vec<Link>,
    /// Sensor node of the tank (the pump hysteresis reads it).
    pub tank: usize,
    /// Sensor node of the EEAR buffer.
    pub buffer: Option<usize>,
    /// Chamber groups in rhythmic order, each driven together. Empty: each chamber is its
    /// own group, in index order.
    pub groups: Vec<Vec<usize>>,
}

impl Layout {
    /// The link valve for flow `from → to`: the exact ordered pair if listed, else the
    /// reverse pair's valve.
    pub fn link_valve(&self, from: usize, to: usize) -> Option<usize> {
        let exact = self.links.iter().find(|l| l.from == from && l.to == to);
        exact
            .or_else(|| self.links.iter().find(|l| l.from == to && l.to == from))
            .map(|l| l.valve)
    }

    /// The groups the templates use ([`groups`](Layout::groups) or one per chamber).
    pub fn resolved_groups(&self) -> Vec<Vec<usize>> {
        if self.groups.is_empty() {
            (0..self.chambers.len()).map(|c| alloc::vec![c]).collect()
        } else {
            self.groups.clone()
        }
    }

    /// Number of sensor nodes the layout reads (largest index + 1).
    pub fn n_nodes(&self) -> usize {
        let chambers = self.chambers.iter().map(|c| c.sensor);
        chambers
            .chain([self.tank])
            .chain(self.buffer)
            .max()
            .map_or(0, |m| m + 1)
    }

    /// Number of valves the layout names (largest index + 1).
    pub fn n_valves(&self) -> usize {
        let ports = self
            .chambers
            .iter()
            .flat_map(|c| [Some(c.inlet), Some(c.outlet), c.buffer_outlet])
            .flatten();
        ports
            .chain(self.links.iter().map(|l| l.valve))
            .max()
            .map_or(0, |m| m + 1)
    }

    /// Checks the groups and returns them resolved.
    fn checked_groups(&self) -> Result<Vec<Vec<usize>>, ControlError> {
        let groups = self.resolved_groups();
        if groups.len() < 2 {
            return Err(ControlError::TooFewGroups { groups: groups.len() });
        }
        let n_chambers = self.chambers.len();
        let mut owner: Vec<Option<usize>> = alloc::vec![None; n_chambers];
        for (g, group) in groups.iter().enumerate() {
            if group.is_empty() {
                return Err(ControlError::EmptyGroup { group: g });
            }
            for &c in group {
                let slot = owner.get_mut(c).ok_or(ControlError::ChamberOutOfRange {
                    group: g,
                    chamber: c,
                    n_chambers,
                })?;
                if let Some(first_group) = *slot {
                    return Err(ControlError::ChamberInTwoGroups {
                        chamber: c,
                        first_group,
                        second_group: g,
                    });
                }
                *slot = Some(g);
            }
        }
        Ok(groups)
    }
}

/// The chamber thresholds of the templates, absolute Pa, with the atmosphere they are
/// judged against (the system's `[air] p_atm`, not a fixed constant: a lab at altitude vents
/// towards its own atmosphere).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Thresholds {
    /// Inflation ends at `p >= p_high`.
    pub p_high_pa: f64,
    /// Venting ends at `p <= p_low`.
    pub p_low_pa: f64,
    /// IEAR recirculation ends at `p(from) − p(to) <= Δp` (a difference, Pa).
    pub dp_recirc_pa: f64,
    /// EEAR buffer venting gives up at `p(c) − p(buffer) <= δ_stall` (a difference, Pa).
    pub dp_buffer_stall_pa: f64,
    /// The atmosphere, absolute Pa: venting to it can only reach `p_low` if `p_low` is above.
    pub p_atm_pa: f64,
}

/// Which of the [`Thresholds`] a [`ControlError::BadThreshold`] is about.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ThresholdField {
    PHigh,
    PLow,
    Dp,
    DpBufferStall,
    PAtm,
}

impl ThresholdField {
    /// The key of the system file's `[controller]` table (`p_atm` is `[air] p_atm`).
    pub fn key(&self) -> &'static str {
        match self {
            ThresholdField::PHigh => "p_high",
            ThresholdField::PLow => "p_low",
            ThresholdField::Dp => "dp",
            ThresholdField::DpBufferStall => "dp_buffer_stall",
            ThresholdField::PAtm => "p_atm",
        }
    }

    /// Whether the value is a pressure (shown gauge and absolute) or a difference.
    pub fn is_pressure(&self) -> bool {
        matches!(
            self,
            ThresholdField::PHigh | ThresholdField::PLow | ThresholdField::PAtm
        )
    }
}

/// What a threshold must satisfy, with the numbers the rule compares against.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ThresholdRule {
    /// A finite number > 0 (the atmosphere, a difference).
    Positive,
    /// Above the atmosphere, or venting could never reach it.
    AboveAtmosphere { p_atm_pa: f64 },
    /// `p_low` below `p_high`, or a chamber could never be both filled and vented.
    BelowHigh { p_high_pa: f64 },
    /// IEAR's `Δp` below `p_high − p_low`: recirculation starts from that difference and
    /// stops at `Δp`, so a larger `Δp` ends it at once and IEAR becomes DIDO.
    BelowSpan { span_pa: f64 },
}

impl Thresholds {
    /// From gauge kPa (`p_high`, `p_low`) and a difference in kPa (`Δp`) against the standard
    /// atmosphere [`P_ATM_PA`], with the default δ_stall of 2 kPa. E.g. the paper's Double
    /// Bellows: `from_gauge_kpa(75.0, 10.0, 10.0)`.
    pub fn from_gauge_kpa(p_high_kpa: f64, p_low_kpa: f64, dp_recirc_kpa: f64) -> Self {
        Thresholds {
            p_high_pa: crate::gauge_kpa_to_abs_pa(p_high_kpa),
            p_low_pa: crate::gauge_kpa_to_abs_pa(p_low_kpa),
            dp_recirc_pa: dp_recirc_kpa * 1e3,
            dp_buffer_stall_pa: DEFAULT_BUFFER_STALL_PA,
            p_atm_pa: P_ATM_PA,
        }
    }

    /// These thresholds with `p_high` and `p_low` given as gauge Pa against their own
    /// atmosphere [`p_atm_pa`](Self::p_atm_pa): the one gauge → absolute conversion of a
    /// working point (the command line's `--p-high 75kPa`, a sweep's grid).
    pub fn with_gauge_pa(&self, p_high_gauge_pa: f64, p_low_gauge_pa: f64, dp_recirc_pa: f64) -> Self {
        Thresholds {
            p_high_pa: self.p_atm_pa + p_high_gauge_pa,
            p_low_pa: self.p_atm_pa + p_low_gauge_pa,
            dp_recirc_pa,
            ..*self
        }
    }

    /// `p_high` gauge, Pa.
    pub fn p_high_gauge_pa(&self) -> f64 {
        self.p_high_pa - self.p_atm_pa
    }

    /// `p_low` gauge, Pa.
    pub fn p_low_gauge_pa(&self) -> f64 {
        self.p_low_pa - self.p_atm_pa
    }

    /// The one check of a working point, for `mechanism`: the atmosphere positive,
    /// `p_atm < p_low < p_high`, every difference finite and > 0, and, for a recirculating
    /// mechanism, `Δp < p_high − p_low` (else IEAR would silently be DIDO). The differences
    /// a mechanism does not use are not checked (DIDO ignores `Δp`).
    pub fn validate(&self, mechanism: Mechanism) -> Result<(), ControlError> {
        use ThresholdField as F;
        let bad = |field, value_pa, rule| Err(ControlError::BadThreshold { field, value_pa, rule });
        let finite_positive = |x: f64| x.is_finite() && x > 0.0;
        if !finite_positive(self.p_atm_pa) {
            return bad(F::PAtm, self.p_atm_pa, ThresholdRule::Positive);
        }
        if !(self.p_low_pa.is_finite() && self.p_low_pa > self.p_atm_pa) {
            return bad(
                F::PLow,
                self.p_low_pa,
                ThresholdRule::AboveAtmosphere {
                    p_atm_pa: self.p_atm_pa,
                },
            );
        }
        if !finite_positive(self.p_high_pa) {
            return bad(F::PHigh, self.p_high_pa, ThresholdRule::Positive);
        }
        if self.p_low_pa >= self.p_high_pa {
            return bad(
                F::PLow,
                self.p_low_pa,
                ThresholdRule::BelowHigh {
                    p_high_pa: self.p_high_pa,
                },
            );
        }
        if mechanism.recirculates() {
            if !finite_positive(self.dp_recirc_pa) {
                return bad(F::Dp, self.dp_recirc_pa, ThresholdRule::Positive);
            }
            let span_pa = self.p_high_pa - self.p_low_pa;
            if self.dp_recirc_pa >= span_pa {
                return bad(F::Dp, self.dp_recirc_pa, ThresholdRule::BelowSpan { span_pa });
            }
        }
        if mechanism.uses_buffer() && !finite_positive(self.dp_buffer_stall_pa) {
            return bad(F::DpBufferStall, self.dp_buffer_stall_pa, ThresholdRule::Positive);
        }
        Ok(())
    }
}

/// The paper's air-supply mechanisms (docs/model.md §1, §8).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Mechanism {
    Dido,
    Iear,
    Eear,
    IearEear,
}

impl Mechanism {
    pub const ALL: [Mechanism; 4] = [Mechanism::Dido, Mechanism::Iear, Mechanism::Eear, Mechanism::IearEear];

    /// `"dido"`, `"iear"`, `"eear"`, `"iear+eear"`.
    pub fn as_str(&self) -> &'static str {
        match self {
            Mechanism::Dido => "dido",
            Mechanism::Iear => "iear",
            Mechanism::Eear => "eear",
            Mechanism::IearEear => "iear+eear",
        }
    }

    /// Whether the mechanism has IEAR recirculation phases (needs link valves).
    pub fn recirculates(&self) -> bool {
        matches!(self, Mechanism::Iear | Mechanism::IearEear)
    }

    /// Whether the mechanism vents into the buffer (needs a buffer and buffer outlets).
    pub fn uses_buffer(&self) -> bool {
        matches!(self, Mechanism::Eear | Mechanism::IearEear)
    }

    /// The mechanism's phase list for `layout`.
    pub fn phases(&self, layout: &Layout, th: &Thresholds) -> Result<Vec<Phase>, ControlError> {
        th.validate(*self)?;
        let groups = layout.checked_groups()?;
        let vent = if self.uses_buffer() {
            let buffer = layout.buffer.ok_or(ControlError::MissingBuffer)?;
            for &c in groups.iter().flatten() {
                if layout.chambers[c].buffer_outlet.is_none() {
                    return Err(ControlError::MissingBufferOutlet { chamber: c });
                }
            }
            dido::Vent::Buffered { buffer }
        } else {
            dido::Vent::Atmosphere
        };
        let n = groups.len();
        let mut phases = Vec::with_capacity(if self.recirculates() { 2 * n } else { n });
        if self.recirculates() {
            iear::check_pairing(&groups)?;
        }
        for k in 0..n {
            let prev = (k + n - 1) % n;
            if self.recirculates() {
                phases.push(iear::recirculation(layout, th, &groups, prev, k)?);
            }
            phases.push(dido::inflate_vent(layout, th, &groups, k, prev, vent));
        }
        Ok(phases)
    }
}

impl fmt::Display for Mechanism {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

/// A mechanism name that is none of `dido`, `iear`, `eear`, `iear+eear`.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct UnknownMechanism(pub String);

impl fmt::Display for UnknownMechanism {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "unknown mechanism {:?}; expected one of dido, iear, eear, iear+eear",
            self.0
        )
    }
}

impl core::error::Error for UnknownMechanism {}

impl FromStr for Mechanism {
    type Err = UnknownMechanism;

    /// Case-insensitive; surrounding blanks are ignored.
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let t = s.trim();
        Mechanism::ALL
            .into_iter()
            .find(|m| m.as_str().eq_ignore_ascii_case(t))
            .ok_or_else(|| UnknownMechanism(String::from(s)))
    }
}
