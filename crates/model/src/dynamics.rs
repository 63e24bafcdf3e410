//! Pressure dynamics of the whole network (S11, main-text eq. 1):
//! `[diag(V) + diag(p)·∂V/∂p]·dp/dt = R_s·T·Q`.
//!
//! The matrix is block-diagonal: rigid nodes are 1×1 blocks with `∂V/∂p = 0`, each actuator is
//! one dense block. [`pressure_rates`] allocates nothing; its scratch lives in a [`Workspace`].

use crate::network::{Network, NodeKind, Port, Reverse};
use crate::volume::GeometricLimit;

/// A state the model cannot continue from. Names the node (or actuator) and the time.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum ModelError {
    #[error("t = {t_s:.6} s: pressure of node \"{node}\" is {p_abs_pa} Pa (absolute): not a finite positive number")]
    BadPressure { node: String, t_s: f64, p_abs_pa: f64 },
    #[error(
        "t = {t_s:.6} s: the S11 matrix of actuator \"{actuator}\" is singular at chamber \"{node}\" (pivot {pivot:.3e} m³)"
    )]
    Singular {
        actuator: String,
        node: String,
        t_s: f64,
        pivot: f64,
    },
    #[error("t = {t_s:.6} s: the volume of chamber \"{node}\" would be {volume_m3:.3e} m³ (it must stay > 0)")]
    NonPositiveVolume { node: String, t_s: f64, volume_m3: f64 },
    #[error("t = {t_s:.6} s: actuator \"{actuator}\": {limit}")]
    Geometry {
        actuator: String,
        t_s: f64,
        limit: GeometricLimit,
    },
}

/// What the controller drives: open degree of each valve and whether the pump runs.
#[derive(Clone, Copy, Debug)]
pub struct Drive<'a> {
    pub gamma: &'a [f64],
    pub pump_on: bool,
}

/// Scratch and by-products of one evaluation of the right-hand side.
#[derive(Clone, Debug)]
pub struct Workspace {
    /// Volume of each node, m³.
    pub volumes: Vec<f64>,
    /// Net mass inflow of each node, kg/s (the `Q` of S11).
    pub net_inflow: Vec<f64>,
    /// Signed mass flow of each passage, kg/s, positive from `from` to `to`.
    pub passage_flow: Vec<f64>,
    /// Mass flow of each pump, kg/s.
    pub pump_flow: Vec<f64>,
    /// Mass flow each node takes from the atmosphere (passages and pumps), kg/s.
    pub from_atmosphere: Vec<f64>,
    /// Mass flow each node gives to the atmosphere, kg/s.
    pub to_atmosphere: Vec<f64>,
    /// Electric power of the pumps, W.
    pub pump_power_w: f64,
    /// Evaluations of a data-driven flow law outside its fitted domain (docs/model.md §5 asks to warn).
    pub out_of_domain: u64,
    /// Passage index of the latest out-of-domain evaluation.
    pub out_of_domain_passage: Option<usize>,
    jac: Vec<f64>,
    jac_offset: Vec<usize>,
    block: Vec<f64>,
    block_p: Vec<f64>,
    block_v: Vec<f64>,
    block_b: Vec<f64>,
}

impl Workspace {
    pub fn new(net: &Network) -> Self {
        let n = net.nodes.len();
        let mut jac_offset = Vec::with_capacity(net.actuators.len());
        let mut total = 0;
        let mut kmax = 1;
        for a in &net.actuators {
            jac_offset.push(total);
            total += a.chambers.len() * a.chambers.len();
            kmax = kmax.max(a.chambers.len());
        }
        Workspace {
            volumes: vec![0.0; n],
            net_inflow: vec![0.0; n],
            passage_flow: vec![0.0; net.passages.len()],
            pump_flow: vec![0.0; net.pumps.len()],
            from_atmosphere: vec![0.0; n],
            to_atmosphere: vec![0.0; n],
            pump_power_w: 0.0,
            out_of_domain: 0,
            out_of_domain_passage: None,
            jac: vec![0.0; total],
            jac_offset,
            block: vec![0.0; kmax * kmax],
            block_p: vec![0.0; kmax],
            block_v: vec![0.0; kmax],
            block_b: vec![0.0; kmax],
        }
    }

    /// Jacobian block `∂V/∂p` of actuator `a` as last evaluated (row-major).
    pub fn jacobian(&self, net: &Network, a: usize) -> &[f64] {
        let k = net.actuators[a].chambers.len();
        &self.jac[self.jac_offset[a]..self.jac_offset[a] + k * k]
    }
}

#[inline]
fn pressure_at(port: Port, p: &[f64], p_atm: f64) -> f64 {
    match port {
        Port::Atmosphere => p_atm,
        Port::Node(i) => p[i],
    }
}

/// Fills `ws.volumes` from the volume models (S7): needed by the rates and by mass accounts.
pub fn volumes(net: &Network, t_s: f64, p: &[f64], ws: &mut Workspace) -> Result<(), ModelError> {
    for (i, node) in net.nodes.iter().enumerate() {
        if !(p[i].is_finite() && p[i] > 0.0) {
            return Err(ModelError::BadPressure {
                node: node.name.clone(),
                t_s,
                p_abs_pa: p[i],
            });
        }
        if let NodeKind::Rigid { volume_m3 } = node.kind {
            ws.volumes[i] = volume_m3;
        }
    }
    for (a, act) in net.actuators.iter().enumerate() {
        let k = act.chambers.len();
        for (l, &c) in act.chambers.iter().enumerate() {
            ws.block_p[l] = p[c];
        }
        let off = ws.jac_offset[a];
        act.model
            .evaluate(
                &ws.block_p[..k],
                net.air.p_atm_pa,
                &mut ws.block_v[..k],
                &mut ws.jac[off..off + k * k],
            )
            .map_err(|limit| match limit {
                GeometricLimit::NonPositiveVolume { chamber, volume_m3 } => ModelError::NonPositiveVolume {
                    node: net.nodes[act.chambers[chamber]].name.clone(),
                    t_s,
                    volume_m3,
                },
                limit => ModelError::Geometry {
                    actuator: act.name.clone(),
                    t_s,
                    limit,
                },
            })?;
        for (l, &c) in act.chambers.iter().enumerate() {
            ws.volumes[c] = ws.block_v[l];
        }
    }
    Ok(())
}

/// Mass flows of every passage and pump (S9, S39: `Q = Γ·Ψ`), node balances into `ws`.
pub fn flows(net: &Network, p: &[f64], drive: &Drive, ws: &mut Workspace) {
    let p_atm = net.air.p_atm_pa;
    let rho_n = net.air.rho_normal();
    ws.net_inflow.fill(0.0);
    ws.from_atmosphere.fill(0.0);
    ws.to_atmosphere.fill(0.0);
    for (k, pas) in net.passages.iter().enumerate() {
        let gamma = pas.valve.map_or(1.0, |v| drive.gamma[v]);
        let mut q = 0.0;
        if gamma > 0.0 {
            let pf = pressure_at(pas.from, p, p_atm);
            let pt = pressure_at(pas.to, p, p_atm);
            let flow = if pf >= pt {
                Some((pas.forward.psi(pf, pt, rho_n, p_atm), 1.0))
            } else {
                match &pas.reverse {
                    Reverse::Same => Some((pas.forward.psi(pt, pf, rho_n, p_atm), -1.0)),
                    Reverse::Law(l) => Some((l.psi(pt, pf, rho_n, p_atm), -1.0)),
                    Reverse::Blocked => None,
                }
            };
            if let Some((f, sign)) = flow {
                q = sign * gamma * f.q_kg_s;
                if f.out_of_domain {
                    ws.out_of_domain += 1;
                    ws.out_of_domain_passage = Some(k);
                }
            }
        }
        ws.passage_flow[k] = q;
        transfer(pas.from, pas.to, q, ws);
    }
    ws.pump_power_w = 0.0;
    for (k, pump) in net.pumps.iter().enumerate() {
        let q = if drive.pump_on {
            let pin = pressure_at(pump.inlet, p, p_atm);
            let pout = p[pump.outlet];
            ws.pump_power_w += pump.power(pin, pout, p_atm);
            pump.mass_flow(pin, pout, p_atm)
        } else {
            0.0
        };
        ws.pump_flow[k] = q;
        transfer(pump.inlet, Port::Node(pump.outlet), q, ws);
    }
}

#[inline]
fn transfer(from: Port, to: Port, q: f64, ws: &mut Workspace) {
    match from {
        Port::Node(i) => ws.net_inflow[i] -= q,
        Port::Atmosphere => {}
    }
    match to {
        Port::Node(j) => ws.net_inflow[j] += q,
        Port::Atmosphere => {}
    }
    // Exchanges with the atmosphere, split by direction, for the mass account.
    match (from, to) {
        (Port::Atmosphere, Port::Node(j)) => {
            if q >= 0.0 {
                ws.from_atmosphere[j] += q
            } else {
                ws.to_atmosphere[j] -= q
            }
        }
        (Port::Node(i), Port::Atmosphere) => {
            if q >= 0.0 {
                ws.to_atmosphere[i] += q
            } else {
                ws.from_atmosphere[i] -= q
            }
        }
        _ => {}
    }
}

/// `dp/dt` of every node at time `t_s` (S11). Also leaves the volumes and all flows in `ws`.
pub fn pressure_rates(
    net: &Network,
    t_s: f64,
    p: &[f64],
    drive: &Drive,
    ws: &mut Workspace,
    dpdt: &mut [f64],
) -> Result<(), ModelError> {
    volumes(net, t_s, p, ws)?;
    flows(net, p, drive, ws);
    let xi = net.air.xi();
    for (i, node) in net.nodes.iter().enumerate() {
        if matches!(node.kind, NodeKind::Rigid { .. }) {
            dpdt[i] = xi * ws.net_inflow[i] / ws.volumes[i];
        }
    }
    for (a, act) in net.actuators.iter().enumerate() {
        let k = act.chambers.len();
        let off = ws.jac_offset[a];
        // M = diag(V) + diag(p)·J, b = ξ·Q, for this block.
        for (r, &cr) in act.chambers.iter().enumerate() {
            for c in 0..k {
                ws.block[r * k + c] = p[cr] * ws.jac[off + r * k + c];
            }
            ws.block[r * k + r] += ws.volumes[cr];
            ws.block_b[r] = xi * ws.net_inflow[cr];
        }
        if let Err(col) = solve_in_place(&mut ws.block[..k * k], &mut ws.block_b[..k], k) {
            let pivot = ws.block[col * k + col];
            return Err(ModelError::Singular {
                actuator: act.name.clone(),
                node: net.nodes[act.chambers[col]].name.clone(),
                t_s,
                pivot,
            });
        }
        for (r, &cr) in act.chambers.iter().enumerate() {
            dpdt[cr] = ws.block_b[r];
        }
    }
    Ok(())
}

/// Gaussian elimination with partial pivoting; `Err(col)` if the pivot of `col` vanishes
/// relative to the matrix scale.
fn solve_in_place(a: &mut [f64], b: &mut [f64], k: usize) -> Result<(), usize> {
    let scale = a.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let tiny = scale * 1e-13;
    for col in 0..k {
        let mut piv = col;
        for r in col + 1..k {
            if a[r * k + col].abs() > a[piv * k + col].abs() {
                piv = r;
            }
        }
        if !(a[piv * k + col].abs() > tiny) {
            return Err(col);
        }
        if piv != col {
            for c in 0..k {
                a.swap(col * k + c, piv * k + c);
            }
            b.swap(col, piv);
        }
        let d = a[col * k + col];
        for r in col + 1..k {
            let f = a[r * k + col] / d;
            if f != 0.0 {
                for c in col..k {
                    a[r * k + c] -= f * a[col * k + c];
                }
                b[r] -= f * b[col];
            }
        }
    }
    for col in (0..k).rev() {
        let mut s = b[col];
        for c in col + 1..k {
            s -= a[col * k + c] * b[c];
        }
        b[col] = s / a[col * k + col];
    }
    Ok(())
}

/// Air mass held in each node (S1), kg. Needs `ws.volumes` from [`volumes`].
pub fn masses(net: &Network, p: &[f64], ws: &Workspace, out: &mut [f64]) {
    for i in 0..net.nodes.len() {
        out[i] = net.air.mass(p[i], ws.volumes[i]);
    }
}
