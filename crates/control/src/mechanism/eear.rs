//! EEAR vents (docs/model.md §8) with the no-deadlock rule.
//!
//! The buffer feeds the pump inlet, so it only empties as fast as the pump draws. A
//! chamber venting into a buffer whose pressure is above `p_low` would wait forever, so
//! the vent is a chain: into the buffer until `p(c) <= p_low` or
//! `p(c) − p(buffer) <= δ_stall`, then to atmosphere until `p(c) <= p_low`.

use alloc::vec;

use super::{ChamberPorts, Thresholds};
use crate::Condition;
use crate::phase::{Action, Step};

/// The two-step EEAR vent of one chamber. The caller checked `buffer_outlet` is present.
pub(super) fn buffered_vent(ch: &ChamberPorts, buffer: usize, th: &Thresholds) -> Action {
    let low = Condition::AtMost {
        node: ch.sensor,
        p_pa: th.p_low_pa,
    };
    let buffer_full = Condition::DiffAtMost {
        a: ch.sensor,
        b: buffer,
        dp_pa: th.dp_buffer_stall_pa,
    };
    let into_buffer = ch.buffer_outlet.unwrap_or(ch.outlet);
    Action::chain(vec![
        Step::new(into_buffer, vec![low, buffer_full]),
        Step::until(ch.outlet, low),
    ])
}
