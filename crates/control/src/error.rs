//! Errors of controller construction. `update` itself never fails: everything that could
//! go wrong is checked when the controller is built.

use core::fmt;

use crate::mechanism::{ThresholdField, ThresholdRule};

/// A number in messages: positional when short (`176325`, `0.05`), engineering form
/// otherwise (`1.0e300`, `-4.2e-12`), never hundreds of digits.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Num(pub f64);

impl fmt::Display for Num {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let x = self.0;
        let a = x.abs();
        if !x.is_finite() || a == 0.0 || (1e-4..1e7).contains(&a) {
            return write!(f, "{x}");
        }
        // `{:e}` is the shortest round-trip mantissa; write `1e300` as `1.0e300`.
        let mut buf = [0u8; 40];
        let mut w = Buf { buf: &mut buf, len: 0 };
        fmt::write(&mut w, format_args!("{x:e}"))?;
        let s = core::str::from_utf8(&w.buf[..w.len]).map_err(|_| fmt::Error)?;
        match s.split_once('e') {
            Some((m, e)) if !m.contains('.') => write!(f, "{m}.0e{e}"),
            _ => f.write_str(s),
        }
    }
}

struct Buf<'a> {
    buf: &'a mut [u8],
    len: usize,
}

impl fmt::Write for Buf<'_> {
    fn write_str(&mut self, s: &str) -> fmt::Result {
        let end = self.len + s.len();
        if end > self.buf.len() {
            return Err(fmt::Error);
        }
        self.buf[self.len..end].copy_from_slice(s.as_bytes());
        self.len = end;
        Ok(())
    }
}

/// A controller or template that cannot be built, naming the offending item and what is allowed.
#[derive(Clone, Debug, PartialEq)]
pub enum ControlError {
    /// The phase list is empty: a cycle needs at least one phase.
    NoPhases,
    /// A step has no condition, so it could never end.
    EmptyStep { phase: usize, action: usize, step: usize },
    /// A step holds a valve the controller does not command.
    ValveOutOfRange {
        phase: usize,
        action: usize,
        step: usize,
        valve: usize,
        n_valves: usize,
    },
    /// A condition reads a sensor node that does not exist.
    NodeOutOfRange {
        phase: usize,
        action: usize,
        step: usize,
        node: usize,
        n_nodes: usize,
    },
    /// A condition threshold is NaN or infinite.
    ThresholdNotFinite {
        phase: usize,
        action: usize,
        step: usize,
        value: f64,
    },
    /// A numeric parameter is NaN, infinite where not allowed, or out of its range.
    BadParameter {
        field: &'static str,
        value: f64,
        allowed: &'static str,
    },
    /// A working-point threshold breaks its rule ([`crate::Thresholds::validate`]).
    BadThreshold {
        field: ThresholdField,
        value_pa: f64,
        rule: ThresholdRule,
    },
    /// A phase with no action would end at once: a cycle of such phases takes no time.
    EmptyPhase { phase: usize },
    /// Pump hysteresis with `p_on_below >= p_off_above`.
    PumpThresholdOrder { p_on_below_pa: f64, p_off_above_pa: f64 },
    /// The pump's tank sensor node does not exist.
    TankNodeOutOfRange { node: usize, n_nodes: usize },
    /// The templates alternate groups, so they need at least two.
    TooFewGroups { groups: usize },
    /// A chamber group with no chamber.
    EmptyGroup { group: usize },
    /// A group names a chamber the layout does not have.
    ChamberOutOfRange {
        group: usize,
        chamber: usize,
        n_chambers: usize,
    },
    /// A chamber listed in two groups would be filled and vented in the same phase.
    ChamberInTwoGroups {
        chamber: usize,
        first_group: usize,
        second_group: usize,
    },
    /// IEAR pairs chambers of consecutive groups by position, so group sizes must match.
    GroupSizeMismatch { group: usize, len: usize, expected: usize },
    /// IEAR needs a link valve from one chamber to the other.
    MissingLink { from: usize, to: usize },
    /// EEAR needs a buffer node.
    MissingBuffer,
    /// EEAR needs an outlet-to-buffer valve on every driven chamber.
    MissingBufferOutlet { chamber: usize },
}

impl fmt::Display for ControlError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        use ControlError::*;
        match *self {
            NoPhases => write!(f, "the phase list is empty; a cycle needs at least one phase"),
            EmptyStep { phase, action, step } => write!(
                f,
                "phase {phase}, action {action}, step {step} has no condition; \
                 a step needs at least one condition to end"
            ),
            ValveOutOfRange {
                phase,
                action,
                step,
                valve,
                n_valves,
            } => write!(
                f,
                "phase {phase}, action {action}, step {step}: valve {valve} does not exist; \
                 valves are 0..{n_valves}"
            ),
            NodeOutOfRange {
                phase,
                action,
                step,
                node,
                n_nodes,
            } => write!(
                f,
                "phase {phase}, action {action}, step {step}: sensor node {node} does not exist; \
                 nodes are 0..{n_nodes}"
            ),
            ThresholdNotFinite {
                phase,
                action,
                step,
                value,
            } => write!(
                f,
                "phase {phase}, action {action}, step {step}: threshold {value} Pa is not a \
                 finite number"
            ),
            BadParameter { field, value, allowed } => {
                write!(f, "{field} = {} is not allowed; it must be {allowed}", Num(value))
            }
            BadThreshold { field, value_pa, rule } => {
                let v = Num(value_pa);
                let key = field.key();
                let kind = if field.is_pressure() { " (absolute)" } else { "" };
                write!(f, "{key} = {v} Pa{kind} is not allowed; it must be ")?;
                match rule {
                    ThresholdRule::Positive => write!(f, "a finite number > 0"),
                    ThresholdRule::AboveAtmosphere { p_atm_pa } => write!(
                        f,
                        "above the atmosphere ({} Pa absolute), or venting could never reach it",
                        Num(p_atm_pa)
                    ),
                    ThresholdRule::BelowHigh { p_high_pa } => write!(
                        f,
                        "below p_high = {} Pa (absolute), or a chamber could never be both filled and vented",
                        Num(p_high_pa)
                    ),
                    ThresholdRule::BelowSpan { span_pa } => write!(
                        f,
                        "below p_high − p_low = {} Pa, or recirculation would end at once and IEAR be DIDO",
                        Num(span_pa)
                    ),
                }
            }
            EmptyPhase { phase } => write!(
                f,
                "phase {phase} has no action; a phase needs at least one action \
                 (`open` a valve `until` a condition), or it would end at once"
            ),
            PumpThresholdOrder {
                p_on_below_pa,
                p_off_above_pa,
            } => write!(
                f,
                "pump hysteresis: p_tank_low = {p_on_below_pa} Pa must be below \
                 p_tank_high = {p_off_above_pa} Pa (absolute)"
            ),
            TankNodeOutOfRange { node, n_nodes } => write!(
                f,
                "pump hysteresis: tank node {node} does not exist; nodes are 0..{n_nodes}"
            ),
            TooFewGroups { groups } => write!(
                f,
                "{groups} chamber group(s) given; the mechanism templates alternate groups and \
                 need at least 2 (use a custom phase list for a single chamber)"
            ),
            EmptyGroup { group } => write!(f, "chamber group {group} is empty"),
            ChamberOutOfRange {
                group,
                chamber,
                n_chambers,
            } => write!(
                f,
                "chamber group {group} names chamber {chamber}; chambers are 0..{n_chambers}"
            ),
            ChamberInTwoGroups {
                chamber,
                first_group,
                second_group,
            } => write!(
                f,
                "chamber {chamber} is in groups {first_group} and {second_group}; \
                 a chamber may be in one group only"
            ),
            GroupSizeMismatch { group, len, expected } => write!(
                f,
                "chamber group {group} has {len} chambers but group 0 has {expected}; IEAR pairs \
                 chambers of consecutive groups by position, so all groups need the same size"
            ),
            MissingLink { from, to } => write!(
                f,
                "IEAR needs a link valve from chamber {from} to chamber {to}; none is in the layout"
            ),
            MissingBuffer => write!(f, "EEAR needs a buffer node; the layout has none"),
            MissingBufferOutlet { chamber } => write!(
                f,
                "EEAR needs an outlet-to-buffer valve on chamber {chamber}; it has none"
            ),
        }
    }
}

impl core::error::Error for ControlError {}

/// Checks that `value` is finite and `> 0`.
pub(crate) fn positive(field: &'static str, value: f64) -> Result<f64, ControlError> {
    if value.is_finite() && value > 0.0 {
        Ok(value)
    } else {
        Err(ControlError::BadParameter {
            field,
            value,
            allowed: "a finite number > 0",
        })
    }
}
