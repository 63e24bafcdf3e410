//! The network as an ODE system: pressures (S11) plus quadratures for the mass and energy
//! accounts, with valve open degrees evaluated exactly at each stage time (S40, S41).

use airloop_model::dynamics::{Drive, ModelError, Rates, Workspace, rates};
use airloop_model::{Network, Ramp, ValveState};

use crate::ode::OdeSystem;

/// Valve kinks this close (times `max(1, |t|)`) are one, s: an importer's running clock puts
/// command changes a few ulps off the sample grid `k / rate` (up to ~1e-10 s after 60 000
/// steps), so kinks that coincide in `simulate` fall apart by ulps, and a sliver step between
/// them would change the step-size control's proposal and memory (0.7× after a cut) and with
/// them every later step. A step that crosses a kink δ ≤ 1e-9 s from its end or start misses
/// `½ δ²/τ` of Γ·s (τ ≥ 1 ms: 5e-16 s), a pressure error below 1e-9 Pa. The same as the
/// cosim's `CLOCK_SLACK_S`; a sample period is 1e-3 s.
const KINK_SLACK_S: f64 = 1e-9;

/// State layout: `[p (n) | from_atm (n) | to_atm (n) | pumped (n_pumps) | pump_energy (1)]`.
pub struct Plant<'n> {
    pub net: &'n Network,
    /// Each valve's state; changed only by [`Plant::set_command`], which keeps `ramps` and
    /// `kinks` in step with it.
    valves: Vec<ValveState>,
    /// Each valve's Γ(t) until its next command.
    ramps: Vec<Ramp>,
    /// Every valve kink still to come or passed since the last command (finite), ascending.
    kinks: Vec<f64>,
    pub gamma: Vec<f64>,
    pub pump_on: bool,
    pub ws: Workspace,
    atol_pa: f64,
    atol_kg: f64,
}

impl<'n> Plant<'n> {
    pub fn new(net: &'n Network, atol_pa: f64) -> Self {
        let total_volume: f64 = net
            .nodes
            .iter()
            .map(|n| match n.kind {
                airloop_model::NodeKind::Rigid { volume_m3 } => volume_m3,
                airloop_model::NodeKind::Chamber => 0.0,
            })
            .sum();
        let nv = net.valves.len();
        let mut plant = Plant {
            net,
            valves: vec![ValveState::default(); nv],
            ramps: Vec::with_capacity(nv),
            kinks: Vec::with_capacity(2 * nv),
            gamma: vec![0.0; nv],
            pump_on: false,
            ws: Workspace::new(net),
            atol_pa,
            atol_kg: (atol_pa * total_volume.max(1e-6) / net.air.xi()).max(1e-15),
        };
        plant.derive();
        plant
    }

    /// The valves' states.
    pub fn valves(&self) -> &[ValveState] {
        &self.valves
    }

    /// Changes the command of valve `v` at `t_s` ([`ValveState::set_command`]).
    pub fn set_command(&mut self, v: usize, t_s: f64, on: bool) {
        let before = self.valves[v];
        self.valves[v].set_command(&self.net.valves[v].timing, t_s, on);
        if self.valves[v] != before {
            let timing = &self.net.valves[v].timing;
            self.ramps[v] = self.valves[v].ramp(timing);
            // Only this valve's kinks change: out with the old, in with the new, each where
            // it sorts, the list `derive_kinks` would make (kinks that compare equal are the
            // same number), without sorting them all again at every command.
            let finite = |ks: Option<[f64; 2]>| ks.into_iter().flatten().filter(|k| k.is_finite());
            for k in finite(before.kinks(timing)) {
                let at = self.kinks.partition_point(|x| x.total_cmp(&k).is_lt());
                if self.kinks.get(at).is_none_or(|x| x.to_bits() != k.to_bits()) {
                    // Not listed (not possible while the list follows the states): derive it.
                    self.derive_kinks();
                    return;
                }
                self.kinks.remove(at);
            }
            for k in finite(self.valves[v].kinks(timing)) {
                let at = self.kinks.partition_point(|x| x.total_cmp(&k).is_lt());
                self.kinks.insert(at, k);
            }
        }
    }

    /// `ramps` and `kinks` from the valve states.
    fn derive(&mut self) {
        self.ramps.clear();
        for (st, valve) in self.valves.iter().zip(&self.net.valves) {
            self.ramps.push(st.ramp(&valve.timing));
        }
        self.derive_kinks();
    }

    fn derive_kinks(&mut self) {
        self.kinks.clear();
        for (st, valve) in self.valves.iter().zip(&self.net.valves) {
            if let Some(ks) = st.kinks(&valve.timing) {
                self.kinks.extend(ks.into_iter().filter(|k| k.is_finite()));
            }
        }
        // Unstable: no buffer to allocate, and kinks that compare equal are the same number.
        self.kinks.sort_unstable_by(f64::total_cmp);
    }

    pub fn n_nodes(&self) -> usize {
        self.net.nodes.len()
    }

    pub fn state_dim(net: &Network) -> usize {
        3 * net.nodes.len() + net.pumps.len() + 1
    }

    /// Index of the pump-energy quadrature.
    pub fn energy_index(&self) -> usize {
        3 * self.n_nodes() + self.net.pumps.len()
    }

    /// Earliest valve kink after `t_s` (S40/S41 ramps), as the end of its cluster: kinks
    /// closer together than [`KINK_SLACK_S`] are one, and one that close after `t_s` has been
    /// passed (a command set at a communication time a few ulps before a kink). The first
    /// kink after `x` of all valves is the first of their sorted kinks after `x` (a valve's
    /// two kinks are in order), so one walk along `kinks` finds the cluster.
    pub fn next_kink(&self, t_s: f64) -> f64 {
        let slack = KINK_SLACK_S * t_s.abs().max(1.0);
        let kinks = &self.kinks[..];
        let after = t_s + slack;
        let mut i = kinks.partition_point(|k| *k <= after);
        let Some(&first) = kinks.get(i) else {
            return f64::INFINITY;
        };
        let mut t = first;
        loop {
            while i < kinks.len() && kinks[i] <= t {
                i += 1;
            }
            match kinks.get(i) {
                Some(&next) if next - t <= slack => t = next,
                _ => return t,
            }
        }
    }

    #[inline]
    pub fn update_gamma(&mut self, t_s: f64) {
        for (g, ramp) in self.gamma.iter_mut().zip(&self.ramps) {
            *g = ramp.open_degree(t_s);
        }
    }
}

impl OdeSystem for Plant<'_> {
    type Error = ModelError;

    fn dim(&self) -> usize {
        Plant::state_dim(self.net)
    }

    fn controlled(&self) -> usize {
        self.n_nodes()
    }

    /// The pressures: `rates` reads no quadrature.
    fn coupled(&self) -> usize {
        self.n_nodes()
    }

    fn atol(&self, i: usize) -> f64 {
        if i < self.n_nodes() { self.atol_pa } else { self.atol_kg }
    }

    fn rhs(&mut self, t: f64, y: &[f64], dy: &mut [f64]) -> Result<(), ModelError> {
        let n = self.n_nodes();
        let np = self.net.pumps.len();
        self.update_gamma(t);
        let drive = Drive {
            gamma: &self.gamma,
            pump_on: self.pump_on,
        };
        let (dpdt, rest) = dy.split_at_mut(n);
        let (from_atmosphere, rest) = rest.split_at_mut(n);
        let (to_atmosphere, rest) = rest.split_at_mut(n);
        let (pump_flow, energy) = rest.split_at_mut(np);
        let out = Rates {
            dpdt,
            from_atmosphere,
            to_atmosphere,
            pump_flow,
        };
        energy[0] = rates(self.net, t, &y[..n], &drive, &mut self.ws, out)?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::reference::double_bellows_s14;

    /// The definition `next_kink` walks its sorted list for: the earliest kink of any valve
    /// after `x` ([`ValveState::next_kink`]), clusters closer than the slack merged.
    fn next_kink_by_definition(plant: &Plant, t_s: f64) -> f64 {
        let first_after = |x: f64| {
            (plant.valves.iter().zip(&plant.net.valves))
                .filter_map(|(st, v)| st.next_kink(&v.timing, x))
                .fold(f64::INFINITY, f64::min)
        };
        let slack = KINK_SLACK_S * t_s.abs().max(1.0);
        let mut t = first_after(t_s + slack);
        loop {
            let next = first_after(t);
            if t == f64::INFINITY || next - t > slack {
                return t;
            }
            t = next;
        }
    }

    /// Commands at random instants (some a few ulps or 1e-10 s apart, so kinks coincide or
    /// nearly do); after each, `next_kink` from many times agrees with the definition, and Γ
    /// with [`ValveState::open_degree`].
    #[test]
    fn next_kink_and_gamma_follow_the_valve_states() {
        let net = double_bellows_s14();
        let mut plant = Plant::new(&net, 1.0);
        let mut seed = 0x2545_f491_4f6c_dd1d_u64;
        let mut rand = move || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            (seed >> 11) as f64 / (1u64 << 53) as f64
        };
        assert_eq!(plant.next_kink(0.0), f64::INFINITY);
        let mut t = 0.0;
        for _ in 0..400 {
            t += match (rand() * 4.0) as u32 {
                0 => 0.0,
                1 => 1e-10,
                _ => 0.3 * rand(),
            };
            let v = (rand() * 6.0) as usize;
            plant.set_command(v, t, rand() < 0.5);
            // The list kept up by each command is the one derived afresh.
            let kept: Vec<u64> = plant.kinks.iter().map(|k| k.to_bits()).collect();
            plant.derive_kinks();
            assert_eq!(kept, plant.kinks.iter().map(|k| k.to_bits()).collect::<Vec<_>>());
            for probe in [0.0, 1e-12, 1e-9, 0.05, 0.1, 0.2, 0.2 + 1e-10, 0.4] {
                let at = t + probe * rand().max(0.5);
                assert_eq!(
                    plant.next_kink(at).to_bits(),
                    next_kink_by_definition(&plant, at).to_bits()
                );
                plant.update_gamma(at);
                for (k, st) in plant.valves.iter().enumerate() {
                    let g = st.open_degree(&net.valves[k].timing, at);
                    assert_eq!(plant.gamma[k].to_bits(), g.to_bits());
                }
            }
        }
    }
}
