//! DIDO phases (docs/model.md §8): inflate group k from the tank, vent group k−1.

use alloc::format;
use alloc::vec::Vec;

use super::{Layout, Thresholds};
use crate::Condition;
use crate::phase::{Action, Phase};

/// Where a vented chamber's air goes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum Vent {
    Atmosphere,
    /// EEAR: into the buffer first (see [`super::eear`]).
    Buffered {
        buffer: usize,
    },
}

/// DIDO phase k: `inlet(c)` until `p(c) >= p_high` for c in `groups[fill]`; the vent of
/// c in `groups[vent_group]` until `p(c) <= p_low`.
pub(super) fn inflate_vent(
    layout: &Layout,
    th: &Thresholds,
    groups: &[Vec<usize>],
    fill: usize,
    vent_group: usize,
    vent: Vent,
) -> Phase {
    let mut actions = Vec::with_capacity(groups[fill].len() + groups[vent_group].len());
    for &c in &groups[fill] {
        let ch = &layout.chambers[c];
        let full = Condition::AtLeast {
            node: ch.sensor,
            p_pa: th.p_high_pa,
        };
        actions.push(Action::single(ch.inlet, full));
    }
    for &c in &groups[vent_group] {
        let ch = &layout.chambers[c];
        let low = Condition::AtMost {
            node: ch.sensor,
            p_pa: th.p_low_pa,
        };
        actions.push(match vent {
            Vent::Atmosphere => Action::single(ch.outlet, low),
            Vent::Buffered { buffer } => super::eear::buffered_vent(ch, buffer, th),
        });
    }
    Phase::new(format!("inflate g{fill} / vent g{vent_group}"), actions)
}
