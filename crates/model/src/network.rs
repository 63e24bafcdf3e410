//! The air-supply network: nodes, actuators, passages with valves, pumps (docs/model.md §3).

use serde::{Deserialize, Serialize};

use crate::air::Air;
use crate::flow::FlowLaw;
use crate::pump::Pump;
use crate::valve::Valve;
use crate::volume::VolumeModel;

/// One end of a passage or a pump: the atmosphere (an infinite reservoir at `p_a`) or a node.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Port {
    Atmosphere,
    Node(usize),
}

impl Port {
    /// The node's index, or `None` for the atmosphere.
    pub fn node(self) -> Option<usize> {
        match self {
            Port::Atmosphere => None,
            Port::Node(i) => Some(i),
        }
    }
}

/// How a node's volume is given.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum NodeKind {
    /// A tank, buffer or cylinder of fixed volume, m³.
    Rigid { volume_m3: f64 },
    /// A compliant chamber whose volume an [`Actuator`] model gives.
    Chamber,
}

/// A volume of air at uniform pressure (assumption iv).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Node {
    pub name: String,
    pub kind: NodeKind,
    /// Pressure at t = 0, Pa absolute.
    pub p0_abs_pa: f64,
}

/// The chambers of one soft actuator and the model of their volumes.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Actuator {
    pub name: String,
    /// Node indices of its chambers, in the model's order.
    pub chambers: Vec<usize>,
    pub model: VolumeModel,
}

/// The flow law for flow from `to` back to `from`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Reverse {
    /// The same law as forward (a symmetric passage).
    Same,
    /// A different law: the passage has flow directivity (docs/model.md §5).
    Law(FlowLaw),
    /// No reverse flow: a check valve.
    Blocked,
}

/// A passage between two ports, optionally switched by a valve.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Passage {
    pub name: String,
    pub from: Port,
    pub to: Port,
    /// Index into [`Network::valves`]; `None` is an always-open pipe.
    pub valve: Option<usize>,
    /// Full-open law for flow from `from` to `to`.
    pub forward: FlowLaw,
    pub reverse: Reverse,
}

/// A whole air-supply network.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Network {
    pub air: Air,
    pub nodes: Vec<Node>,
    pub actuators: Vec<Actuator>,
    pub passages: Vec<Passage>,
    pub valves: Vec<Valve>,
    pub pumps: Vec<Pump>,
}

/// The element of a [`Network`] an [`InvalidNetwork`] is about, by index.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Element {
    Network,
    Air,
    Node(usize),
    Actuator(usize),
    Passage(usize),
    Valve(usize),
    Pump(usize),
}

/// A network that cannot be simulated; `what` names the element (e.g. `passages[2] "inlet1"`),
/// `element` says which one it is so a caller can point at its own description of it.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("{what}: {reason}")]
pub struct InvalidNetwork {
    pub what: String,
    pub reason: String,
    pub element: Element,
    /// The parameter at fault, structured, when one parameter is (relative to `what`).
    pub invalid: Option<crate::pump::InvalidValue>,
}

impl Network {
    /// Index of the node called `name`.
    pub fn node(&self, name: &str) -> Option<usize> {
        self.nodes.iter().position(|n| n.name == name)
    }

    /// Index of the valve called `name`.
    pub fn valve(&self, name: &str) -> Option<usize> {
        self.valves.iter().position(|v| v.name == name)
    }

    /// Checks indices, parameters and that every chamber belongs to exactly one actuator.
    pub fn validate(&self) -> Result<(), InvalidNetwork> {
        // `what` is the element and its name as a message shows it.
        let bad = |(element, what): (Element, String), reason: String| {
            Err(InvalidNetwork {
                what,
                reason,
                element,
                invalid: None,
            })
        };
        let n = self.nodes.len();
        if n == 0 {
            return bad(
                (Element::Network, "nodes".into()),
                "a network needs at least one node".into(),
            );
        }
        let air = &self.air;
        if !(air.p_atm_pa > 0.0 && air.t_k > 0.0 && air.r_s > 0.0) {
            return bad(
                (Element::Air, "air".into()),
                format!(
                    "p_atm = {} Pa, T = {} K, R_s = {} must be positive",
                    air.p_atm_pa, air.t_k, air.r_s
                ),
            );
        }
        let mut owner = vec![None; n];
        for (a, act) in self.actuators.iter().enumerate() {
            let what = (Element::Actuator(a), format!("actuators[{a}] \"{}\"", act.name));
            if let Err(e) = act.model.validate() {
                return bad(what, e);
            }
            if act.chambers.len() != act.model.chambers() {
                return bad(
                    what,
                    format!(
                        "lists {} chambers but its volume model has {}",
                        act.chambers.len(),
                        act.model.chambers()
                    ),
                );
            }
            for &c in &act.chambers {
                if c >= n {
                    return bad(what, format!("chamber index {c} is not a node (there are {n})"));
                }
                if !matches!(self.nodes[c].kind, NodeKind::Chamber) {
                    return bad(what, format!("node \"{}\" is rigid, not a chamber", self.nodes[c].name));
                }
                if let Some(other) = owner[c].replace(a) {
                    return bad(
                        what,
                        format!(
                            "chamber \"{}\" already belongs to actuator \"{}\"; a chamber belongs to one actuator",
                            self.nodes[c].name, self.actuators[other].name
                        ),
                    );
                }
            }
        }
        for (i, node) in self.nodes.iter().enumerate() {
            let what = (Element::Node(i), format!("nodes[{i}] \"{}\"", node.name));
            if let NodeKind::Rigid { volume_m3 } = node.kind
                && !(volume_m3.is_finite() && volume_m3 > 0.0)
            {
                return bad(what, format!("volume {volume_m3} m³ must be positive"));
            }
            if matches!(node.kind, NodeKind::Chamber) && owner[i].is_none() {
                return bad(
                    what,
                    "a chamber must belong to an actuator (which gives its volume)".into(),
                );
            }
            if !(node.p0_abs_pa.is_finite() && node.p0_abs_pa > 0.0) {
                return bad(
                    what,
                    format!("initial pressure {} Pa (absolute) must be positive", node.p0_abs_pa),
                );
            }
        }
        let port_ok = |p: &Port| match p {
            Port::Atmosphere => true,
            Port::Node(i) => *i < n,
        };
        for (k, pas) in self.passages.iter().enumerate() {
            let what = (Element::Passage(k), format!("passages[{k}] \"{}\"", pas.name));
            if !port_ok(&pas.from) || !port_ok(&pas.to) {
                return bad(
                    what,
                    format!("connects a node that does not exist ({:?} → {:?})", pas.from, pas.to),
                );
            }
            if pas.from == pas.to {
                return bad(what, "connects a port to itself".into());
            }
            if let Some(v) = pas.valve
                && v >= self.valves.len()
            {
                return bad(
                    what,
                    format!("valve index {v} does not exist (there are {})", self.valves.len()),
                );
            }
            if let Err(e) = pas.forward.validate() {
                return bad(what, e);
            }
            if let Reverse::Law(l) = &pas.reverse
                && let Err(e) = l.validate()
            {
                return bad((what.0, format!("{} reverse", what.1)), e);
            }
        }
        for (k, v) in self.valves.iter().enumerate() {
            let what = (Element::Valve(k), format!("valves[{k}] \"{}\"", v.name));
            if let Err(e) = v.timing.validate() {
                return bad(what, e);
            }
            if !(v.power_w.is_finite() && v.power_w >= 0.0) {
                return bad(what, format!("power {} W must be ≥ 0", v.power_w));
            }
        }
        for (k, p) in self.pumps.iter().enumerate() {
            let what = (Element::Pump(k), format!("pumps[{k}] \"{}\"", p.name));
            if p.outlet >= n || !port_ok(&p.inlet) || p.inlet == Port::Node(p.outlet) {
                return bad(what, "inlet and outlet must be distinct existing ports".into());
            }
            if let Err(e) = p.validate() {
                return Err(InvalidNetwork {
                    what: what.1,
                    reason: e.to_string(),
                    element: what.0,
                    invalid: Some(e),
                });
            }
        }
        Ok(())
    }
}
