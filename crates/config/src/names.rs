//! Controller errors in the system file's words: names of chambers, valves, nodes and phases
//! instead of the indices the controller works with (a user never sees index 0).

use airloop_control::ControlError;

use crate::system::System;

/// `ControlError` as a message naming the file's items.
pub(crate) fn control_message(e: &ControlError, sys: &System) -> String {
    let node = |i: usize| {
        sys.network
            .nodes
            .get(i)
            .map_or_else(|| format!("#{i}"), |n| format!("`{}`", n.name))
    };
    let chamber = |c: usize| {
        sys.layout
            .chambers
            .get(c)
            .map_or_else(|| format!("#{c}"), |p| node(p.sensor))
    };
    let valve = |v: usize| {
        sys.network
            .valves
            .get(v)
            .map_or_else(|| format!("#{v}"), |v| format!("`{}`", v.name))
    };
    let phase = |p: usize| {
        let label = sys
            .controller
            .phases
            .as_ref()
            .and_then(|ph| ph.get(p))
            .map(|ph| ph.label.clone())
            .unwrap_or_default();
        format!("phase `{label}` (controller.phase[{p}])")
    };
    use ControlError::*;
    match *e {
        EmptyPhase { phase: p } => format!(
            "{} has no action; allowed: at least one action {{ open = PASSAGE, until = [conditions] }}, \
             or the phase would end at once",
            phase(p)
        ),
        EmptyStep { phase: p, action, step } => format!(
            "{}, actions[{action}], step {step} has no condition; a step needs at least one to end",
            phase(p)
        ),
        ValveOutOfRange {
            phase: p,
            action,
            valve: v,
            ..
        } => format!("{}, actions[{action}]: valve {} does not exist", phase(p), valve(v)),
        NodeOutOfRange {
            phase: p,
            action,
            node: n,
            ..
        } => format!(
            "{}, actions[{action}]: sensor node {} does not exist",
            phase(p),
            node(n)
        ),
        TankNodeOutOfRange { node: n, .. } => format!("pump hysteresis: tank node {} does not exist", node(n)),
        EmptyGroup { group } => format!("groups[{group}] is empty; a group needs at least one chamber"),
        ChamberInTwoGroups {
            chamber: c,
            first_group,
            second_group,
        } => format!(
            "chamber {} is in groups[{first_group}] and groups[{second_group}]; a chamber may be in one group only",
            chamber(c)
        ),
        GroupSizeMismatch { group, len, expected } => format!(
            "groups[{group}] has {len} chambers but groups[0] has {expected}; IEAR pairs chambers of \
             consecutive groups by position, so all groups need the same size"
        ),
        MissingLink { from, to } => format!(
            "IEAR needs a [[link]] from chamber {} to chamber {} (or back); none is given",
            chamber(from),
            chamber(to)
        ),
        MissingBufferOutlet { chamber: c } => {
            format!(
                "EEAR needs `buffer_outlet` on the [[chamber]] of {}; it has none",
                chamber(c)
            )
        }
        MissingBuffer => "EEAR needs a buffer node (a node of kind \"buffer\"); the system has none".into(),
        _ => e.to_string(),
    }
}
