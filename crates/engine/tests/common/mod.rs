#![allow(dead_code)]
//! Small networks and scripted controllers for the physics tests.

use airloop_control::{Commands, Condition, Controller, Status};
use airloop_model::flow::Iso6358;
use airloop_model::{Air, FlowLaw, Network, Node, NodeKind, Passage, Port, Reverse, Valve, ValveTiming};

pub const ATM: f64 = 101_325.0;

/// Opens the listed valves at t = 0 and never changes.
pub struct Hold(pub Vec<bool>);

impl Controller for Hold {
    fn update(&mut self, _t: f64, _p: &[f64], cmd: &mut Commands) {
        cmd.valves.copy_from_slice(&self.0);
    }
    fn watch(&self, _out: &mut Vec<Condition>) {}
    fn status(&self) -> Status {
        Status::default()
    }
}

/// Switches valves at scripted times: `(t, valve, on)`, sorted by time.
pub struct Script {
    pub events: Vec<(f64, usize, bool)>,
    pub pump: bool,
    state: Vec<bool>,
}

impl Script {
    pub fn new(n_valves: usize, events: Vec<(f64, usize, bool)>, pump: bool) -> Self {
        Script {
            events,
            pump,
            state: vec![false; n_valves],
        }
    }
}

impl Controller for Script {
    fn update(&mut self, t: f64, _p: &[f64], cmd: &mut Commands) {
        for &(te, v, on) in &self.events {
            if te <= t {
                self.state[v] = on;
            }
        }
        cmd.valves.copy_from_slice(&self.state);
        cmd.pump = self.pump;
    }
    fn watch(&self, _out: &mut Vec<Condition>) {}
    fn status(&self) -> Status {
        Status::default()
    }
}

pub fn iso(c_dm3_s_bar: f64, b: f64) -> FlowLaw {
    FlowLaw::Iso6358(Iso6358::new(c_dm3_s_bar * 1e-8, b))
}

pub fn rigid(name: &str, volume_m3: f64, p0_abs_pa: f64) -> Node {
    Node {
        name: name.into(),
        kind: NodeKind::Rigid { volume_m3 },
        p0_abs_pa,
    }
}

pub fn valved(name: &str, from: Port, to: Port, valve: usize, law: FlowLaw) -> Passage {
    Passage {
        name: name.into(),
        from,
        to,
        valve: Some(valve),
        forward: law,
        reverse: Reverse::Same,
    }
}

pub fn valve(name: &str, timing: ValveTiming) -> Valve {
    Valve {
        name: name.into(),
        timing,
        power_w: 1.0,
    }
}

/// A rigid tank of `volume_m3` at `p0` venting to the atmosphere through one valve.
pub fn venting_tank(volume_m3: f64, p0: f64, law: FlowLaw, timing: ValveTiming) -> Network {
    Network {
        air: Air::default(),
        nodes: vec![rigid("tank", volume_m3, p0)],
        actuators: vec![],
        passages: vec![valved("vent", Port::Node(0), Port::Atmosphere, 0, law)],
        valves: vec![valve("vent", timing)],
        pumps: vec![],
    }
}
