//! IEAR recirculation phases (docs/model.md §8): the high group feeds the next one.

use alloc::format;
use alloc::vec::Vec;

use super::{Layout, Thresholds};
use crate::Condition;
use crate::error::ControlError;
use crate::phase::{Action, Phase};

/// Chambers of consecutive groups are paired by position, so all groups need one size.
pub(super) fn check_pairing(groups: &[Vec<usize>]) -> Result<(), ControlError> {
    let expected = groups[0].len();
    match groups.iter().enumerate().find(|(_, g)| g.len() != expected) {
        Some((group, g)) => Err(ControlError::GroupSizeMismatch {
            group,
            len: g.len(),
            expected,
        }),
        None => Ok(()),
    }
}

/// Recirculation before DIDO phase `to`: `link(groups[from][j] → groups[to][j])` until
/// `p(from) − p(to) <= Δp`.
pub(super) fn recirculation(
    layout: &Layout,
    th: &Thresholds,
    groups: &[Vec<usize>],
    from: usize,
    to: usize,
) -> Result<Phase, ControlError> {
    let mut actions = Vec::with_capacity(groups[to].len());
    for (&a, &b) in groups[from].iter().zip(&groups[to]) {
        let valve = layout
            .link_valve(a, b)
            .ok_or(ControlError::MissingLink { from: a, to: b })?;
        let equalized = Condition::DiffAtMost {
            a: layout.chambers[a].sensor,
            b: layout.chambers[b].sensor,
            dp_pa: th.dp_recirc_pa,
        };
        actions.push(Action::single(valve, equalized));
    }
    Ok(Phase::new(format!("recirculate g{from} -> g{to}"), actions))
}
