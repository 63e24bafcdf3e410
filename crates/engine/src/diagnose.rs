//! Which input makes a run stiff: the passage and node with the smallest time constant.
//!
//! An explicit integrator is stable only for steps of about the smallest time constant of
//! the linearized S11, so a run that crawls or fails is usually explained by one passage whose
//! conductance is large for the air capacity of a node it joins (a huge C, a tiny volume). Per
//! passage `k` and node `i` it joins, linearizing S11 around the current state gives
//! `τ = (V_i + p_i·∂V_i/∂p_i) / (ξ·|∂q_k/∂p_i|)` (the diagonal of the S11 matrix over the
//! passage's mass-flow conductance). The smallest τ names the element.

use serde::Serialize;

use airloop_model::dynamics::{self, Drive, Workspace};
use airloop_model::{Network, Port};

/// Formats a number in engineering form with three significant digits (`-7.34e11`, `0.0123`),
/// never positionally with hundreds of digits.
pub fn num(x: f64) -> String {
    if x == 0.0 || !x.is_finite() {
        return format!("{x}");
    }
    let a = x.abs();
    if (1e-3..1e6).contains(&a) {
        // Three significant digits, without trailing zeros.
        let decimals = (2 - a.log10().floor() as i32).max(0) as usize;
        let s = format!("{x:.decimals$}");
        if s.contains('.') {
            s.trim_end_matches('0').trim_end_matches('.').to_string()
        } else {
            s
        }
    } else {
        let s = format!("{x:.2e}");
        // 1.00e9 → 1e9, 1.20e9 → 1.2e9
        match s.split_once('e') {
            Some((m, e)) if m.contains('.') => format!("{}e{e}", m.trim_end_matches('0').trim_end_matches('.')),
            _ => s,
        }
    }
}

/// The stiffest passage–node pair of a network at a state.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Stiffness {
    pub passage: String,
    /// The passage's ends, by name (`atmosphere` for the outside).
    pub from: String,
    pub to: String,
    /// The node whose air capacity is small for the passage's conductance.
    pub node: String,
    /// `V + p·∂V/∂p` of the node, m³ (its volume, for a rigid node).
    pub capacity_m3: f64,
    /// Absolute pressure of the node, Pa.
    pub p_abs_pa: f64,
    /// `|∂q/∂p|` of the passage, fully open, kg/(s·Pa).
    pub conductance_kg_s_pa: f64,
    /// The time constant, s: explicit steps cannot be much longer.
    pub tau_s: f64,
    /// The passage's valve was open (or opening) at that instant.
    pub open: bool,
}

impl std::fmt::Display for Stiffness {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "stiffest element: passage \"{}\" ({} → {}{}) at node \"{}\", time constant {} s (conductance ∂q/∂p = {} kg/(s·Pa) fully open; node V + p·∂V/∂p = {} m³ at {} Pa abs): explicit steps cannot be much longer, so check this passage's flow law (C) and this node's volume",
            self.passage,
            self.from,
            self.to,
            if self.open { ", open" } else { "" },
            self.node,
            num(self.tau_s),
            num(self.conductance_kg_s_pa),
            num(self.capacity_m3),
            num(self.p_abs_pa)
        )
    }
}

/// `"; " + stiffness` or nothing: the tail of an error message.
pub(crate) fn tail(s: &Option<Box<Stiffness>>) -> String {
    s.as_ref().map(|s| format!("; {s}")).unwrap_or_default()
}

/// The passage–node pair with the smallest time constant at pressures `p` (absolute, Pa),
/// every valve taken fully open: the conductance the file gives, whatever the controller does
/// at this instant. With the open degrees `gamma` of that instant, passages then open are
/// preferred (they are the ones the integrator is following). `None` if the state is not
/// physical or no passage conducts.
pub fn stiffest(net: &Network, t_s: f64, p: &[f64], gamma: Option<&[f64]>) -> Option<Stiffness> {
    let n = net.nodes.len();
    if p.len() < n || p[..n].iter().any(|x| !(x.is_finite() && *x > 0.0)) {
        return None;
    }
    let mut ws = Workspace::new(net);
    dynamics::volumes(net, t_s, &p[..n], &mut ws).ok()?;
    let mut capacity = ws.volumes.clone();
    for (a, act) in net.actuators.iter().enumerate() {
        let jac = ws.jacobian(net, a);
        let k = act.chambers.len();
        for (l, &c) in act.chambers.iter().enumerate() {
            capacity[c] += p[c] * jac[l * k + l];
        }
    }
    let full = vec![1.0; net.valves.len()];
    let drive = Drive {
        gamma: &full,
        pump_on: false,
    };
    let mut pp = p[..n].to_vec();
    let mut plus = vec![0.0; net.passages.len()];
    let xi = net.air.xi();
    let mut best: Option<Stiffness> = None;
    for i in 0..n {
        // A central difference, small against p and against the laminar band of the laws.
        let d = (1e-7 * p[i]).max(1e-6);
        pp[i] = p[i] + d;
        dynamics::flows(net, &pp, &drive, &mut ws);
        plus.copy_from_slice(&ws.passage_flow);
        pp[i] = p[i] - d;
        dynamics::flows(net, &pp, &drive, &mut ws);
        pp[i] = p[i];
        for (k, pas) in net.passages.iter().enumerate() {
            if pas.from != Port::Node(i) && pas.to != Port::Node(i) {
                continue;
            }
            let g = ((plus[k] - ws.passage_flow[k]) / (2.0 * d)).abs();
            let tau = capacity[i].abs() / (xi * g);
            let open = match (pas.valve, gamma) {
                (Some(v), Some(gm)) => gm.get(v).is_some_and(|x| *x > 0.0),
                _ => true,
            };
            let better = |b: &Stiffness| (open && !b.open) || (open == b.open && tau < b.tau_s);
            if g > 0.0 && tau.is_finite() && best.as_ref().is_none_or(better) {
                let name = |port: Port| match port {
                    Port::Atmosphere => "atmosphere".to_string(),
                    Port::Node(j) => net.nodes[j].name.clone(),
                };
                best = Some(Stiffness {
                    passage: pas.name.clone(),
                    from: name(pas.from),
                    to: name(pas.to),
                    node: net.nodes[i].name.clone(),
                    capacity_m3: capacity[i],
                    p_abs_pa: p[i],
                    conductance_kg_s_pa: g,
                    tau_s: tau,
                    open,
                });
            }
        }
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_print_in_engineering_form() {
        assert_eq!(num(-733943587160.3475), "-7.34e11");
        assert_eq!(num(9.4e-13), "9.4e-13");
        assert_eq!(num(1e300), "1e300");
        assert_eq!(num(0.0123), "0.0123");
        assert_eq!(num(125.0), "125");
        assert_eq!(num(1.5), "1.5");
        assert_eq!(num(99999.0), "99999");
        assert_eq!(num(123456.0), "123456");
        assert_eq!(num(1234567.0), "1.23e6");
        assert_eq!(num(1e-320), "1e-320");
    }

    #[test]
    fn a_tiny_tank_is_the_stiffest_element_and_its_time_constant_scales_with_its_volume() {
        use airloop_model::NodeKind;
        let at = |v: f64| {
            let mut net = crate::reference::double_bellows_s14();
            net.nodes[crate::reference::TANK].kind = NodeKind::Rigid { volume_m3: v };
            let p: Vec<f64> = net.nodes.iter().map(|n| n.p0_abs_pa).collect();
            stiffest(&net, 0.0, &p, None).unwrap()
        };
        let (a, b) = (at(1e-18), at(2e-18));
        assert_eq!(a.node, "tank");
        assert_eq!(a.from, "tank");
        assert!(a.tau_s < 1e-12, "{a}");
        // τ = V/(ξ·∂q/∂p): the same passage at the same state, twice the volume.
        assert_eq!(a.passage, b.passage);
        assert!((b.tau_s / a.tau_s - 2.0).abs() < 1e-9, "{} vs {}", a.tau_s, b.tau_s);
    }
}
