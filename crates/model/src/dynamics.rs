//! Pressure dynamics of the whole network (S11, main-text eq. 1):
//! `[diag(V) + diag(p)·∂V/∂p]·dp/dt = R_s·T·Q`.
//!
//! The matrix is block-diagonal: rigid nodes are 1×1 blocks with `∂V/∂p = 0`, each actuator is
//! one dense block. [`pressure_rates`] allocates nothing; its scratch lives in a [`Workspace`].

use crate::flow::PreparedFlow;
use crate::network::{Network, NodeKind, Port, Reverse};
use crate::volume::{GeometricLimit, PreparedVolume};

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

/// The per-run constants of a [`Network`]: plain data derived once from it, so that the
/// right-hand side does not recompute ρₙ, `C·ρₙ` or a law's `b`-dependent terms at every
/// evaluation. Ports are indices into the node pressures with the atmosphere as slot `n`.
#[derive(Clone, Debug)]
pub struct Prepared {
    n: usize,
    p_atm: f64,
    xi: f64,
    /// Rigid nodes and their volumes, m³.
    rigid: Vec<(usize, f64)>,
    passages: Vec<PreparedPassage>,
    /// Inlet slot of each pump (`n`: the atmosphere).
    pump_inlet: Vec<usize>,
    volume_models: Vec<PreparedVolume>,
}

#[derive(Clone, Debug)]
struct PreparedPassage {
    from: usize,
    to: usize,
    valve: Option<usize>,
    /// The node that exchanges air with the atmosphere through this passage and the sign
    /// that turns the passage flow into its intake from the atmosphere.
    atm: Option<(usize, f64)>,
    forward: PreparedFlow,
    /// `None`: no reverse flow (a check valve).
    reverse: Option<PreparedFlow>,
}

impl Prepared {
    pub fn new(net: &Network) -> Self {
        let n = net.nodes.len();
        let rho_n = net.air.rho_normal();
        let slot = |port: Port| match port {
            Port::Atmosphere => n,
            Port::Node(i) => i,
        };
        let atm = |from: Port, to: Port| match (from, to) {
            (Port::Atmosphere, Port::Node(j)) => Some((j, 1.0)),
            (Port::Node(i), Port::Atmosphere) => Some((i, -1.0)),
            _ => None,
        };
        Prepared {
            n,
            p_atm: net.air.p_atm_pa,
            xi: net.air.xi(),
            rigid: (net.nodes.iter().enumerate())
                .filter_map(|(i, node)| match node.kind {
                    NodeKind::Rigid { volume_m3 } => Some((i, volume_m3)),
                    NodeKind::Chamber => None,
                })
                .collect(),
            passages: (net.passages.iter())
                .map(|pas| {
                    let forward = pas.forward.prepare(rho_n);
                    PreparedPassage {
                        from: slot(pas.from),
                        to: slot(pas.to),
                        valve: pas.valve,
                        atm: atm(pas.from, pas.to),
                        reverse: match &pas.reverse {
                            Reverse::Same => Some(forward.clone()),
                            Reverse::Law(l) => Some(l.prepare(rho_n)),
                            Reverse::Blocked => None,
                        },
                        forward,
                    }
                })
                .collect(),
            pump_inlet: net.pumps.iter().map(|p| slot(p.inlet)).collect(),
            volume_models: net.actuators.iter().map(|a| a.model.prepare()).collect(),
        }
    }
}

/// Scratch and by-products of one evaluation of the right-hand side, with the [`Prepared`]
/// constants of the network it was made for (a workspace belongs to one network).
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
    prep: Prepared,
    /// Node pressures and the atmosphere's (slot `n`).
    p_ext: Vec<f64>,
    /// Net inflow of each node and (slot `n`, discarded) of the atmosphere.
    inflow_ext: Vec<f64>,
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
            prep: Prepared::new(net),
            p_ext: vec![0.0; n + 1],
            inflow_ext: vec![0.0; n + 1],
            jac: vec![0.0; total],
            jac_offset,
            block: vec![0.0; kmax * kmax],
            block_p: vec![0.0; kmax],
            block_v: vec![0.0; kmax],
            block_b: vec![0.0; kmax],
        }
    }

    /// The network's per-run constants.
    pub fn prepared(&self) -> &Prepared {
        &self.prep
    }

    /// Jacobian block `∂V/∂p` of actuator `a` as last evaluated (row-major).
    pub fn jacobian(&self, net: &Network, a: usize) -> &[f64] {
        let k = net.actuators[a].chambers.len();
        &self.jac[self.jac_offset[a]..self.jac_offset[a] + k * k]
    }
}

/// Fills `ws.volumes` from the volume models (S7): needed by the rates and by mass accounts.
#[inline]
pub fn volumes(net: &Network, t_s: f64, p: &[f64], ws: &mut Workspace) -> Result<(), ModelError> {
    debug_assert_eq!(
        ws.prep.n,
        net.nodes.len(),
        "a workspace belongs to the network it was made for"
    );
    let Workspace {
        prep,
        jac,
        jac_offset,
        block_p,
        block_v,
        volumes,
        ..
    } = ws;
    let p = &p[..prep.n];
    for (i, &pi) in p.iter().enumerate() {
        if !positive_finite(pi) {
            return Err(bad_pressure(net, i, t_s, pi));
        }
    }
    node_volumes(net, prep, t_s, p, jac, jac_offset, block_p, block_v, volumes)
}

/// A pressure the model can work with: finite and positive (NaN is not). Positive finite
/// numbers are exactly those whose bits, less one, lie below those of the largest finite
/// number (0, negative numbers, ∞ and NaN fall outside): one comparison, where the two
/// comparisons compile to a classification of a dozen instructions.
#[inline(always)]
fn positive_finite(p: f64) -> bool {
    p.to_bits().wrapping_sub(1) < f64::MAX.to_bits()
}

/// Fills `volumes` (one slot per node) and the actuators' Jacobian blocks in `jac` from
/// checked pressures: [`volumes`], with the volumes wherever the caller keeps them.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn node_volumes(
    net: &Network,
    prep: &Prepared,
    t_s: f64,
    p: &[f64],
    jac: &mut [f64],
    jac_offset: &[usize],
    block_p: &mut [f64],
    block_v: &mut [f64],
    volumes: &mut [f64],
) -> Result<(), ModelError> {
    for &(i, v) in &prep.rigid {
        volumes[i] = v;
    }
    for (a, (act, model)) in net.actuators.iter().zip(&prep.volume_models).enumerate() {
        let k = act.chambers.len();
        let off = jac_offset[a];
        let jac = &mut jac[off..off + k * k];
        // The common sizes as constants, on the stack, so that the copies unroll.
        let ch = &act.chambers[..];
        let p_atm = prep.p_atm;
        let done = match k {
            1 => chamber_volumes(model, ch, p, p_atm, &mut [0.0; 1], &mut [0.0; 1], jac, volumes),
            2 => chamber_volumes(model, ch, p, p_atm, &mut [0.0; 2], &mut [0.0; 2], jac, volumes),
            3 => chamber_volumes(model, ch, p, p_atm, &mut [0.0; 3], &mut [0.0; 3], jac, volumes),
            _ => chamber_volumes(model, ch, p, p_atm, &mut block_p[..k], &mut block_v[..k], jac, volumes),
        };
        done.map_err(|limit| volume_error(net, a, t_s, limit))?;
    }
    Ok(())
}

#[cold]
fn bad_pressure(net: &Network, i: usize, t_s: f64, p_abs_pa: f64) -> ModelError {
    ModelError::BadPressure {
        node: net.nodes[i].name.clone(),
        t_s,
        p_abs_pa,
    }
}

/// The volumes and the Jacobian block of one actuator's chambers; `block_p` and `block_v`
/// are scratch of the block's size.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn chamber_volumes(
    model: &PreparedVolume,
    chambers: &[usize],
    p: &[f64],
    p_atm: f64,
    block_p: &mut [f64],
    block_v: &mut [f64],
    jac: &mut [f64],
    volumes: &mut [f64],
) -> Result<(), GeometricLimit> {
    let chambers = &chambers[..block_p.len()];
    for (l, &c) in chambers.iter().enumerate() {
        block_p[l] = p[c];
    }
    model.evaluate(block_p, p_atm, block_v, jac)?;
    for (l, &c) in chambers.iter().enumerate() {
        volumes[c] = block_v[l];
    }
    Ok(())
}

#[cold]
fn volume_error(net: &Network, a: usize, t_s: f64, limit: GeometricLimit) -> ModelError {
    let act = &net.actuators[a];
    match limit {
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
    }
}

/// The mass flow of one passage at open degree `gamma` (S9, S39: `Q = Γ·Ψ`), kg/s, positive
/// from `from` to `to`, and whether its law was evaluated outside its fitted domain; `None`
/// when no air moves because the valve is closed or the passage blocks this direction.
/// `pe` holds the node pressures and the atmosphere's (slot `n`).
#[inline(always)]
fn passage_flow(pas: &PreparedPassage, gamma: f64, pe: &[f64], p_atm: f64) -> Option<(f64, bool)> {
    if !(gamma > 0.0) {
        return None;
    }
    let pf = pe[pas.from];
    let pt = pe[pas.to];
    let (f, sign) = if pf >= pt {
        (pas.forward.psi(pf, pt, p_atm), 1.0)
    } else {
        (pas.reverse.as_ref()?.psi(pt, pf, p_atm), -1.0)
    };
    Some((sign * gamma * f.q_kg_s, f.out_of_domain))
}

/// The node pressures `p` and the atmosphere's (slot `n`) in `p_ext`, as [`passage_flow`]
/// reads them.
#[inline(always)]
fn extended_pressures<'a>(p_ext: &'a mut [f64], p: &[f64], n: usize, p_atm: f64) -> &'a mut [f64] {
    let pe = &mut p_ext[..n + 1];
    // Three values (the Double Bellows, the finger) as three moves: a copy of a variable
    // length is a call to memcpy, which took a tenth of a record of the flows' time.
    if let (3, Some(dst), Some(src)) = (n, pe.first_chunk_mut::<3>(), p.first_chunk::<3>()) {
        let [a, b, c] = *src;
        *dst = [a, b, c];
    } else {
        pe[..n].copy_from_slice(&p[..n]);
    }
    pe[n] = p_atm;
    pe
}

/// Mass flows of every passage and pump (S9, S39: `Q = Γ·Ψ`), node balances into `ws`.
#[inline]
pub fn flows(net: &Network, p: &[f64], drive: &Drive, ws: &mut Workspace) {
    let prep = &ws.prep;
    let n = prep.n;
    let p_atm = prep.p_atm;
    let pe = extended_pressures(&mut ws.p_ext, p, n, p_atm);
    let inflow = &mut ws.inflow_ext[..n + 1];
    inflow.fill(0.0);
    ws.from_atmosphere.fill(0.0);
    ws.to_atmosphere.fill(0.0);
    for (k, pas) in prep.passages.iter().enumerate() {
        let gamma = pas.valve.map_or(1.0, |v| drive.gamma[v]);
        let mut q = 0.0;
        if let Some((flow, out_of_domain)) = passage_flow(pas, gamma, pe, p_atm) {
            q = flow;
            if out_of_domain {
                ws.out_of_domain += 1;
                ws.out_of_domain_passage = Some(k);
            }
        }
        ws.passage_flow[k] = q;
        transfer(
            pas.from,
            pas.to,
            pas.atm,
            q,
            inflow,
            &mut ws.from_atmosphere,
            &mut ws.to_atmosphere,
        );
    }
    ws.pump_power_w = pump_flows(
        net,
        prep,
        pe,
        drive.pump_on,
        &mut ws.pump_flow,
        inflow,
        &mut ws.from_atmosphere,
        &mut ws.to_atmosphere,
    );
    ws.net_inflow.copy_from_slice(&inflow[..n]);
}

/// The mass flow of every passage into `ws.passage_flow`, the values [`flows`] gives them,
/// without the node balances, the pumps or the out-of-domain count: what a record of the
/// flows at its samples reads, at a fraction of the cost.
pub fn passage_flows(p: &[f64], drive: &Drive, ws: &mut Workspace) {
    let prep = &ws.prep;
    let pe = extended_pressures(&mut ws.p_ext, p, prep.n, prep.p_atm);
    let p_atm = prep.p_atm;
    for (q, pas) in ws.passage_flow.iter_mut().zip(&prep.passages) {
        let gamma = pas.valve.map_or(1.0, |v| drive.gamma[v]);
        *q = passage_flow(pas, gamma, pe, p_atm).map_or(0.0, |(flow, _)| flow);
    }
}

/// Each pump's mass flow into `pump_flow` and the node balances; returns their electric
/// power, W.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn pump_flows(
    net: &Network,
    prep: &Prepared,
    pe: &[f64],
    pump_on: bool,
    pump_flow: &mut [f64],
    inflow: &mut [f64],
    from_atmosphere: &mut [f64],
    to_atmosphere: &mut [f64],
) -> f64 {
    let (n, p_atm) = (prep.n, prep.p_atm);
    let mut power_w = 0.0;
    for (k, (pump, &inlet)) in net.pumps.iter().zip(&prep.pump_inlet).enumerate() {
        let q = if pump_on {
            let pin = pe[inlet];
            let pout = pe[pump.outlet];
            power_w += pump.power(pin, pout, p_atm);
            pump.mass_flow(pin, pout, p_atm)
        } else {
            0.0
        };
        pump_flow[k] = q;
        let atm = (inlet == n).then_some((pump.outlet, 1.0));
        transfer(inlet, pump.outlet, atm, q, inflow, from_atmosphere, to_atmosphere);
    }
    power_w
}

/// Moves `q` from slot `from` to slot `to` (the atmosphere's slot `n` is discarded) and books
/// an exchange with the atmosphere, split by direction, for the mass account.
#[inline(always)]
fn transfer(
    from: usize,
    to: usize,
    atm: Option<(usize, f64)>,
    q: f64,
    inflow: &mut [f64],
    from_atmosphere: &mut [f64],
    to_atmosphere: &mut [f64],
) {
    inflow[from] -= q;
    inflow[to] += q;
    if let Some((j, sign)) = atm {
        let intake = sign * q;
        if intake >= 0.0 {
            from_atmosphere[j] += intake
        } else {
            to_atmosphere[j] -= intake
        }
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
    let Workspace {
        prep,
        jac,
        jac_offset,
        block,
        block_b,
        volumes,
        net_inflow,
        ..
    } = ws;
    node_rates(
        net, prep, t_s, p, jac, jac_offset, block, block_b, volumes, net_inflow, dpdt,
    )
}

/// S11 from the volumes, the Jacobian blocks and the net inflows (one slot per node).
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn node_rates(
    net: &Network,
    prep: &Prepared,
    t_s: f64,
    p: &[f64],
    jac: &[f64],
    jac_offset: &[usize],
    block: &mut [f64],
    block_b: &mut [f64],
    v: &[f64],
    q: &[f64],
    dpdt: &mut [f64],
) -> Result<(), ModelError> {
    let xi = prep.xi;
    for &(i, _) in &prep.rigid {
        dpdt[i] = xi * q[i] / v[i];
    }
    for (a, act) in net.actuators.iter().enumerate() {
        let k = act.chambers.len();
        let off = jac_offset[a];
        let jac = &jac[off..off + k * k];
        let ch = &act.chambers[..];
        // The common sizes as constants, on the stack, so that the elimination unrolls.
        let solved = match k {
            1 => block_rates(ch, p, jac, v, q, xi, &mut [0.0; 1], &mut [0.0; 1], dpdt),
            2 => block_rates(ch, p, jac, v, q, xi, &mut [0.0; 4], &mut [0.0; 2], dpdt),
            3 => block_rates(ch, p, jac, v, q, xi, &mut [0.0; 9], &mut [0.0; 3], dpdt),
            _ => block_rates(ch, p, jac, v, q, xi, &mut block[..k * k], &mut block_b[..k], dpdt),
        };
        if let Err((col, pivot)) = solved {
            return Err(singular(net, a, t_s, pivot, col));
        }
    }
    Ok(())
}

/// Where [`rates`] writes: the pressure rates and the by-products the engine integrates as
/// quadratures, one slot per node (per pump for `pump_flow`).
pub struct Rates<'a> {
    /// `dp/dt` of each node, Pa/s (S11).
    pub dpdt: &'a mut [f64],
    /// Mass flow each node takes from the atmosphere (passages and pumps), kg/s.
    pub from_atmosphere: &'a mut [f64],
    /// Mass flow each node gives to the atmosphere, kg/s.
    pub to_atmosphere: &'a mut [f64],
    /// Mass flow of each pump, kg/s.
    pub pump_flow: &'a mut [f64],
}

/// [`pressure_rates`] with its by-products written straight into `out`, for an integrator
/// that evaluates it thousands of times; returns the pumps' electric power, W. The same
/// operations in the same order, so the same bits; it leaves no volumes or passage flows in
/// `ws` (only the out-of-domain count). Networks of fewer than 16 nodes keep their scratch
/// on the stack, and a passage whose valve is closed is skipped: it moves no air, and adding
/// its zero flow to a balance leaves the balance's bits as they are (a balance starts at +0
/// and no sum of flows makes it −0). Always inlined: its one caller in a run is the engine's
/// right-hand side, where the slices' splitting and the size checks then fold into it
/// (docs/decisions/integrator.md, "Engine, third pass").
#[inline(always)]
pub fn rates(
    net: &Network,
    t_s: f64,
    p: &[f64],
    drive: &Drive,
    ws: &mut Workspace,
    out: Rates<'_>,
) -> Result<f64, ModelError> {
    match ws.prep.n {
        // The smallest shipped networks' size as a constant: their node loops unroll.
        3 => rates_on_stack::<4>(3, net, t_s, p, drive, ws, out),
        n if n < 4 => rates_on_stack::<4>(n, net, t_s, p, drive, ws, out),
        n if n < 8 => rates_on_stack::<8>(n, net, t_s, p, drive, ws, out),
        n if n < 16 => rates_on_stack::<16>(n, net, t_s, p, drive, ws, out),
        _ => {
            pressure_rates(net, t_s, p, drive, ws, out.dpdt)?;
            out.from_atmosphere.copy_from_slice(&ws.from_atmosphere);
            out.to_atmosphere.copy_from_slice(&ws.to_atmosphere);
            out.pump_flow.copy_from_slice(&ws.pump_flow);
            Ok(ws.pump_power_w)
        }
    }
}

/// [`rates`] with the per-node scratch in arrays of `N > n` slots (the atmosphere's too), for
/// the network's `n` nodes.
#[inline(always)]
fn rates_on_stack<const N: usize>(
    n: usize,
    net: &Network,
    t_s: f64,
    p: &[f64],
    drive: &Drive,
    ws: &mut Workspace,
    out: Rates<'_>,
) -> Result<f64, ModelError> {
    let Workspace {
        prep,
        jac,
        jac_offset,
        block_p,
        block_v,
        block,
        block_b,
        out_of_domain,
        out_of_domain_passage,
        ..
    } = ws;
    let p_atm = prep.p_atm;
    let p = &p[..n];
    let (from_atm, to_atm) = (&mut out.from_atmosphere[..n], &mut out.to_atmosphere[..n]);
    let mut pe = [0.0; N];
    // One pass checks, copies and clears (a loop that may leave early is not turned into
    // calls of `memcpy` and `memset`, which cost more than three nodes' stores).
    for (i, &pi) in p.iter().enumerate() {
        if !positive_finite(pi) {
            return Err(bad_pressure(net, i, t_s, pi));
        }
        pe[i] = pi;
        from_atm[i] = 0.0;
        to_atm[i] = 0.0;
    }
    pe[n] = p_atm;
    let mut v = [0.0; N];
    node_volumes(net, prep, t_s, p, jac, jac_offset, block_p, block_v, &mut v[..n])?;
    let mut inflow = [0.0; N];
    for (k, pas) in prep.passages.iter().enumerate() {
        let gamma = pas.valve.map_or(1.0, |v| drive.gamma[v]);
        if let Some((q, outside)) = passage_flow(pas, gamma, &pe, p_atm) {
            if outside {
                *out_of_domain += 1;
                *out_of_domain_passage = Some(k);
            }
            transfer(pas.from, pas.to, pas.atm, q, &mut inflow, from_atm, to_atm);
        }
    }
    let power_w = pump_flows(
        net,
        prep,
        &pe,
        drive.pump_on,
        out.pump_flow,
        &mut inflow,
        from_atm,
        to_atm,
    );
    node_rates(
        net,
        prep,
        t_s,
        p,
        jac,
        jac_offset,
        block,
        block_b,
        &v[..n],
        &inflow[..n],
        out.dpdt,
    )?;
    Ok(power_w)
}

/// S11 for one actuator: solves `[diag(V) + diag(p)·J]·dp/dt = ξ·Q` on its chambers into
/// `dpdt`; `m` and `b` are scratch of the block's size. `Err((column, pivot))` if singular.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn block_rates(
    chambers: &[usize],
    p: &[f64],
    jac: &[f64],
    volumes: &[f64],
    net_inflow: &[f64],
    xi: f64,
    m: &mut [f64],
    b: &mut [f64],
    dpdt: &mut [f64],
) -> Result<(), (usize, f64)> {
    let k = b.len();
    let chambers = &chambers[..k];
    let jac = &jac[..k * k];
    for (r, &cr) in chambers.iter().enumerate() {
        for c in 0..k {
            m[r * k + c] = p[cr] * jac[r * k + c];
        }
        m[r * k + r] += volumes[cr];
        b[r] = xi * net_inflow[cr];
    }
    solve_in_place(m, b, k).map_err(|col| (col, m[col * k + col]))?;
    for (r, &cr) in chambers.iter().enumerate() {
        dpdt[cr] = b[r];
    }
    Ok(())
}

#[cold]
fn singular(net: &Network, a: usize, t_s: f64, pivot: f64, col: usize) -> ModelError {
    let act = &net.actuators[a];
    ModelError::Singular {
        actuator: act.name.clone(),
        node: net.nodes[act.chambers[col]].name.clone(),
        t_s,
        pivot,
    }
}

/// Gaussian elimination with partial pivoting; `Err(col)` if the pivot of `col` vanishes
/// relative to the matrix scale.
#[inline(always)]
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::flow::{FlowLaw, Iso6358};
    use crate::network::{Actuator, Node, Passage};
    use crate::pump::{Curve, InletModel, Pump};
    use crate::volume::{DoubleBellows, VolumeModel};
    use crate::{Air, Valve, ValveTiming};

    /// A tank feeding `k` Double Bellows through valved inlets, each chamber venting to the
    /// atmosphere, the two chambers of each linked both ways and through a check valve.
    fn network(k: usize) -> Network {
        let air = Air::default();
        let law = |c: f64| FlowLaw::Iso6358(Iso6358::new(c, 0.3));
        let mut nodes = vec![Node {
            name: "tank".into(),
            kind: NodeKind::Rigid { volume_m3: 1e-3 },
            p0_abs_pa: 2e5,
        }];
        let (mut actuators, mut passages, mut valves) = (vec![], vec![], vec![]);
        let mut valved = |from: Port, to: Port, reverse: Reverse, passages: &mut Vec<Passage>| {
            valves.push(Valve {
                name: format!("v{}", valves.len()),
                timing: ValveTiming::Ideal,
                power_w: 1.0,
            });
            passages.push(Passage {
                name: format!("p{}", passages.len()),
                from,
                to,
                valve: Some(valves.len() - 1),
                forward: law(0.15e-8 * (1.0 + passages.len() as f64 / 7.0)),
                reverse,
            });
        };
        for a in 0..k {
            let (c1, c2) = (nodes.len(), nodes.len() + 1);
            for c in [c1, c2] {
                nodes.push(Node {
                    name: format!("c{c}"),
                    kind: NodeKind::Chamber,
                    p0_abs_pa: air.p_atm_pa,
                });
            }
            actuators.push(Actuator {
                name: format!("a{a}"),
                chambers: vec![c1, c2],
                model: VolumeModel::DoubleBellows(DoubleBellows {
                    r_m: 7.35e-3,
                    s_m: 10e-3,
                    l_m: 0.150,
                    k_n_per_m: 400.0,
                }),
            });
            for c in [c1, c2] {
                valved(Port::Node(0), Port::Node(c), Reverse::Same, &mut passages);
                valved(Port::Node(c), Port::Atmosphere, Reverse::Same, &mut passages);
            }
            valved(Port::Node(c1), Port::Node(c2), Reverse::Blocked, &mut passages);
            valved(Port::Node(c2), Port::Node(c1), Reverse::Law(law(0.3e-8)), &mut passages);
        }
        // An always-open bleed from the atmosphere into the tank.
        passages.push(Passage {
            name: "bleed".into(),
            from: Port::Atmosphere,
            to: Port::Node(0),
            valve: None,
            forward: law(0.01e-8),
            reverse: Reverse::Same,
        });
        Network {
            air,
            nodes,
            actuators,
            passages,
            valves,
            pumps: vec![Pump {
                name: "pump".into(),
                inlet: Port::Atmosphere,
                outlet: 0,
                flow: Curve::Linear {
                    at_zero: 6e-5,
                    zero_at_pa: 200e3,
                },
                power: Curve::Polynomial {
                    coefficients: vec![6.0, 2.0e-5],
                },
                inlet_model: InletModel::DensityAndRise,
            }],
        }
    }

    /// `rates` (stack scratch for < 16 nodes, closed passages skipped) gives the same bits as
    /// `pressure_rates` and its by-products in the workspace, for every size of scratch and
    /// the heap fallback, with valves closed, partly and fully open, flows in both
    /// directions, a check valve and the pump on and off.
    #[test]
    fn rates_are_the_bits_of_pressure_rates() {
        for k in [1, 3, 6, 8] {
            let net = network(k);
            net.validate().unwrap();
            let n = net.nodes.len();
            let (mut ws_a, mut ws_b) = (Workspace::new(&net), Workspace::new(&net));
            for case in 0..40u32 {
                let x = |i: usize| ((case as f64 + 1.0) * (i as f64 + 0.7) * 0.618_033_988_7).fract();
                let p: Vec<f64> = (0..n).map(|i| 101_325.0 + 150e3 * x(i)).collect();
                let gamma: Vec<f64> = (0..net.valves.len())
                    .map(|v| match (case as usize + v) % 4 {
                        0 => 0.0,
                        1 => 1.0,
                        _ => x(v + 100),
                    })
                    .collect();
                let drive = Drive {
                    gamma: &gamma,
                    pump_on: case % 3 != 0,
                };
                let mut dpdt_a = vec![0.0; n];
                pressure_rates(&net, 1.0, &p, &drive, &mut ws_a, &mut dpdt_a).unwrap();
                let (mut dpdt_b, mut from_b, mut to_b, mut pump_b) =
                    (vec![9.0; n], vec![9.0; n], vec![9.0; n], vec![9.0]);
                let out = Rates {
                    dpdt: &mut dpdt_b,
                    from_atmosphere: &mut from_b,
                    to_atmosphere: &mut to_b,
                    pump_flow: &mut pump_b,
                };
                let power_b = rates(&net, 1.0, &p, &drive, &mut ws_b, out).unwrap();
                let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                assert_eq!(bits(&dpdt_a), bits(&dpdt_b), "k = {k}, case {case}");
                assert_eq!(bits(&ws_a.from_atmosphere), bits(&from_b), "k = {k}, case {case}");
                assert_eq!(bits(&ws_a.to_atmosphere), bits(&to_b), "k = {k}, case {case}");
                assert_eq!(bits(&ws_a.pump_flow), bits(&pump_b), "k = {k}, case {case}");
                assert_eq!(ws_a.pump_power_w.to_bits(), power_b.to_bits(), "k = {k}, case {case}");
                assert!(dpdt_a.iter().any(|r| *r > 0.0) && dpdt_a.iter().any(|r| *r < 0.0));
            }
        }
    }

    #[test]
    fn positive_finite_is_the_two_comparisons() {
        let tiny = f64::from_bits(1);
        for p in [
            0.0,
            -0.0,
            tiny,
            -tiny,
            f64::MIN_POSITIVE,
            1.0,
            -1.0,
            101_325.0,
            f64::MAX,
            -f64::MAX,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NAN,
            -f64::NAN,
        ] {
            assert_eq!(positive_finite(p), p > 0.0 && p < f64::INFINITY, "{p:e}");
        }
    }

    /// A state the model cannot continue from is the same error on either path.
    #[test]
    fn rates_fail_like_pressure_rates() {
        let net = network(1);
        let mut ws = Workspace::new(&net);
        let gamma = vec![1.0; net.valves.len()];
        let drive = Drive {
            gamma: &gamma,
            pump_on: true,
        };
        let mut buf = vec![0.0; 4 * net.nodes.len()];
        for p in [vec![2e5, -1.0, 1e5], vec![2e5, 101_325.0 + 2e6, 101_325.0]] {
            let want = pressure_rates(&net, 2.0, &p, &drive, &mut ws, &mut buf[..3]).unwrap_err();
            let (dpdt, rest) = buf.split_at_mut(3);
            let (from_atmosphere, rest) = rest.split_at_mut(3);
            let (to_atmosphere, pump_flow) = rest.split_at_mut(3);
            let out = Rates {
                dpdt,
                from_atmosphere,
                to_atmosphere,
                pump_flow: &mut pump_flow[..1],
            };
            assert_eq!(rates(&net, 2.0, &p, &drive, &mut ws, out).unwrap_err(), want);
        }
    }
}
