//! What a run leaves behind: the time series, the mass account, the energy totals.

use serde::Serialize;

use airloop_model::Network;

/// Time series at a fixed output rate (columns indexed `[element][sample]`).
#[derive(Clone, Debug, Default, Serialize)]
pub struct Trace {
    pub node_names: Vec<String>,
    pub valve_names: Vec<String>,
    pub actuator_names: Vec<String>,
    pub passage_names: Vec<String>,
    pub t_s: Vec<f64>,
    /// Absolute pressure of each node, Pa (empty for a node an indicators record does not
    /// keep: `Options::record_pressures`).
    pub p_abs_pa: Vec<Vec<f64>>,
    /// Volume of each node, m³.
    pub volume_m3: Vec<Vec<f64>>,
    /// Bending angle of each actuator, rad.
    pub theta_rad: Vec<Vec<f64>>,
    /// Open degree Γ of each valve.
    pub gamma: Vec<Vec<f64>>,
    /// Command of each valve (energized).
    pub command: Vec<Vec<bool>>,
    pub pump_on: Vec<bool>,
    /// Electric power of the pumps, W.
    pub pump_power_w: Vec<f64>,
    /// Electric power of the energized valves, W.
    pub valve_power_w: Vec<f64>,
    /// Signed mass flow of each passage, kg/s (positive from `from` to `to`).
    pub passage_flow_kg_s: Vec<Vec<f64>>,
}

impl Trace {
    pub fn new(net: &Network) -> Self {
        Self::with_capacity(net, 0)
    }

    /// An empty trace with room for `samples` samples in every column, so that recording
    /// never reallocates (the caller bounds `samples`: `Limits::max_record_samples`).
    pub fn with_capacity(net: &Network, samples: usize) -> Self {
        Self::with_capacity_of(net, samples, samples)
    }

    /// [`Trace::with_capacity`] with room for `derived` samples in the columns derived from
    /// the state (volumes, θ, Γ, flows): none for a record that leaves them empty, whose
    /// memory is then only what it fills.
    pub fn with_capacity_of(net: &Network, samples: usize, derived: usize) -> Self {
        Trace::default().recycled(net, samples, derived)
    }

    /// [`Trace::with_capacity_of`] in the memory of `self`: every column emptied, as many
    /// columns as `net` has elements, each with room for its samples. A caller that makes run
    /// after run (a sweep's thread) hands its last trace back so that the next record writes
    /// into pages it already holds, not fresh ones the kernel must supply.
    pub fn recycled(mut self, net: &Network, samples: usize, derived: usize) -> Self {
        fn refill<T>(col: &mut Vec<T>, samples: usize) {
            col.clear();
            // Exactly what is asked (`reserve` may double): the caller bounds `samples`.
            col.reserve_exact(samples);
        }
        fn refill_all<T>(cols: &mut Vec<Vec<T>>, k: usize, samples: usize) {
            cols.resize_with(k, Vec::new);
            for c in cols.iter_mut() {
                refill(c, samples);
            }
        }
        let names = |v: &mut Vec<String>, from: &mut dyn Iterator<Item = &str>| {
            v.clear();
            v.extend(from.map(str::to_string));
        };
        names(&mut self.node_names, &mut net.nodes.iter().map(|n| n.name.as_str()));
        names(&mut self.valve_names, &mut net.valves.iter().map(|v| v.name.as_str()));
        names(
            &mut self.actuator_names,
            &mut net.actuators.iter().map(|a| a.name.as_str()),
        );
        names(
            &mut self.passage_names,
            &mut net.passages.iter().map(|p| p.name.as_str()),
        );
        refill(&mut self.t_s, samples);
        refill_all(&mut self.p_abs_pa, net.nodes.len(), samples);
        refill_all(&mut self.volume_m3, net.nodes.len(), derived);
        refill_all(&mut self.theta_rad, net.actuators.len(), derived);
        refill_all(&mut self.gamma, net.valves.len(), derived);
        refill_all(&mut self.command, net.valves.len(), samples);
        refill(&mut self.pump_on, samples);
        refill(&mut self.pump_power_w, samples);
        refill(&mut self.valve_power_w, samples);
        refill_all(&mut self.passage_flow_kg_s, net.passages.len(), derived);
        self
    }

    /// Bytes the columns hold room for (what a kept trace keeps from the allocator).
    pub fn capacity_bytes(&self) -> usize {
        fn of<T>(c: &Vec<T>) -> usize {
            c.capacity() * std::mem::size_of::<T>()
        }
        fn all<T>(cs: &[Vec<T>]) -> usize {
            cs.iter().map(of).sum()
        }
        of(&self.t_s)
            + all(&self.p_abs_pa)
            + all(&self.volume_m3)
            + all(&self.theta_rad)
            + all(&self.gamma)
            + all(&self.command)
            + of(&self.pump_on)
            + of(&self.pump_power_w)
            + of(&self.valve_power_w)
            + all(&self.passage_flow_kg_s)
    }

    pub fn len(&self) -> usize {
        self.t_s.len()
    }

    pub fn is_empty(&self) -> bool {
        self.t_s.is_empty()
    }

    /// Pressure column of the node called `name` (empty where the record does not keep it).
    pub fn pressure(&self, name: &str) -> Option<&[f64]> {
        self.node_names
            .iter()
            .position(|n| n == name)
            .map(|i| self.p_abs_pa[i].as_slice())
    }
}

/// Air bookkeeping of one node, kg.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct NodeMass {
    pub name: String,
    pub initial_kg: f64,
    pub final_kg: f64,
    /// Taken in from the atmosphere (by pumps and passages).
    pub from_atmosphere_kg: f64,
    /// Vented to the atmosphere.
    pub to_atmosphere_kg: f64,
}

/// Where the air went over a run.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct MassAccount {
    pub nodes: Vec<NodeMass>,
    /// Mass each pump moved, kg.
    pub pumped_kg: Vec<f64>,
}

impl MassAccount {
    /// `Σ held(end) − Σ held(0) − (in − out)`: zero up to the integration error, kg.
    pub fn imbalance_kg(&self) -> f64 {
        self.nodes
            .iter()
            .map(|n| n.final_kg - n.initial_kg - n.from_atmosphere_kg + n.to_atmosphere_kg)
            .sum()
    }

    /// The imbalance relative to the air that was held or exchanged.
    pub fn relative_imbalance(&self) -> f64 {
        let scale: f64 = self
            .nodes
            .iter()
            .map(|n| n.initial_kg.max(n.final_kg) + n.from_atmosphere_kg + n.to_atmosphere_kg)
            .sum();
        self.imbalance_kg() / scale
    }
}

/// Electric energy and switching totals over a run.
#[derive(Clone, Debug, Default, Serialize, PartialEq)]
pub struct EnergyTotals {
    /// Time each valve was energized, s.
    pub valve_on_s: Vec<f64>,
    /// Electric energy of the valves, J.
    pub valve_energy_j: f64,
    /// Electric energy of the pumps, J.
    pub pump_energy_j: f64,
    /// Time the pump was commanded on, s.
    pub pump_on_s: f64,
}
