//! Shared fixtures: a valve/sensor layout for n chambers and a hand-set "plant".
#![allow(dead_code)]

use airloop_control::{ChamberPorts, Commands, Layout, Link, gauge_kpa_to_abs_pa};

/// Sensor nodes: chambers 0..n, tank n, buffer n+1.
/// Valves: inlet(c) = c, outlet(c) = n + c, buffer_outlet(c) = 2n + c,
/// then one link valve per unordered pair (i < j), in lexicographic order, from 3n.
pub fn layout(n: usize) -> Layout {
    let chambers = (0..n)
        .map(|c| ChamberPorts {
            sensor: c,
            inlet: c,
            outlet: n + c,
            buffer_outlet: Some(2 * n + c),
        })
        .collect();
    let mut links = Vec::new();
    for i in 0..n {
        for j in i + 1..n {
            links.push(Link {
                from: i,
                to: j,
                valve: 3 * n + links.len(),
            });
        }
    }
    Layout {
        chambers,
        links,
        tank: n,
        buffer: Some(n + 1),
        groups: Vec::new(),
    }
}

pub fn g(kpa: f64) -> f64 {
    gauge_kpa_to_abs_pa(kpa)
}

/// Indices of the open valves.
pub fn open(cmd: &Commands) -> Vec<usize> {
    cmd.valves
        .iter()
        .enumerate()
        .filter(|(_, v)| **v)
        .map(|(i, _)| i)
        .collect()
}
