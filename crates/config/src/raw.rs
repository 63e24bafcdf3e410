//! The system file as written: serde structs that mirror the TOML schema one to one, with
//! spans kept on every value that a later check may have to point at.
//!
//! Every table denies unknown fields. Model variants (`model = "double_bellows"`,
//! `kind = "iso6358"`) are not serde enums but one struct with optional fields each, checked
//! per variant in `resolve`: serde's tagged enums buffer their content, which loses spans.

use std::collections::BTreeMap;
use std::fmt;

use serde::Deserialize;
use serde::de::{self, Deserializer, MapAccess, SeqAccess, Visitor};
use toml::Spanned;

pub type S<T> = Spanned<T>;

/// A value that should carry a unit (`"75 kPa"`), or a bare number where one is allowed.
#[derive(Clone, Debug, PartialEq)]
pub enum Q {
    Text(String),
    Num(f64),
}

impl<'de> Deserialize<'de> for Q {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl Visitor<'_> for V {
            type Value = Q;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("a quantity with a unit, like \"75 kPa\"")
            }
            fn visit_str<E: de::Error>(self, v: &str) -> Result<Q, E> {
                Ok(Q::Text(v.to_string()))
            }
            fn visit_f64<E: de::Error>(self, v: f64) -> Result<Q, E> {
                Ok(Q::Num(v))
            }
            fn visit_i64<E: de::Error>(self, v: i64) -> Result<Q, E> {
                Ok(Q::Num(v as f64))
            }
            fn visit_u64<E: de::Error>(self, v: u64) -> Result<Q, E> {
                Ok(Q::Num(v as f64))
            }
        }
        d.deserialize_any(V)
    }
}

/// `[pump]` or `[[pump]]`: one table or an array of tables.
#[derive(Debug)]
pub struct OneOrMany<T>(pub Vec<T>);

impl<'de, T: Deserialize<'de>> Deserialize<'de> for OneOrMany<T> {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V<T>(std::marker::PhantomData<T>);
        impl<'de, T: Deserialize<'de>> Visitor<'de> for V<T> {
            type Value = OneOrMany<T>;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("a table or an array of tables")
            }
            fn visit_map<A: MapAccess<'de>>(self, map: A) -> Result<Self::Value, A::Error> {
                T::deserialize(de::value::MapAccessDeserializer::new(map)).map(|t| OneOrMany(vec![t]))
            }
            fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Self::Value, A::Error> {
                let mut out = Vec::new();
                while let Some(t) = seq.next_element()? {
                    out.push(t);
                }
                Ok(OneOrMany(out))
            }
        }
        d.deserialize_any(V(std::marker::PhantomData))
    }
}

/// A string name or `false`/`"none"` where "nothing" is allowed (a passage's valve).
pub type Name = S<String>;

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawSystem {
    pub name: Option<Name>,
    pub description: Option<String>,
    /// Chamber groups in rhythmic order, by chamber (sensor node) name.
    pub groups: Option<Vec<Vec<Name>>>,
    pub air: Option<RawAir>,
    #[serde(default)]
    pub node: Vec<RawNode>,
    #[serde(default)]
    pub actuator: Vec<RawActuator>,
    #[serde(default)]
    pub flow_law: BTreeMap<String, RawFlowLaw>,
    /// `[valve_type.NAME]`; `[valve.NAME]` (the fit crate's snippets) is the same table.
    #[serde(default, alias = "valve")]
    pub valve_type: BTreeMap<String, RawValveType>,
    #[serde(default)]
    pub passage: Vec<RawPassage>,
    pub pump: Option<OneOrMany<RawPump>>,
    #[serde(default)]
    pub chamber: Vec<RawChamber>,
    #[serde(default)]
    pub link: Vec<RawLink>,
    pub controller: Option<RawController>,
    pub simulation: Option<RawSimulation>,
    /// `[gait]`: stride length of a walking robot (docs/model.md §9, grouped actuators).
    pub gait: Option<RawGait>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawGait {
    pub stride: Option<S<Q>>,
    pub distance: Option<S<Q>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawAir {
    pub p_atm: Option<S<Q>>,
    pub temperature: Option<S<Q>>,
    pub r_s: Option<S<f64>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawNode {
    pub name: Name,
    pub kind: S<String>,
    pub volume: Option<S<Q>>,
    pub initial_pressure: Option<S<Q>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawActuator {
    pub name: Name,
    pub chambers: S<Vec<Name>>,
    pub model: S<String>,
    pub r: Option<S<Q>>,
    pub s: Option<S<Q>>,
    #[serde(rename = "L")]
    pub l: Option<S<Q>>,
    pub k: Option<S<Q>>,
    /// Tubes of a bundle.
    pub n: Option<S<i64>>,
    /// Linear: volume of each chamber at atmosphere.
    pub v0: Option<S<Vec<S<Q>>>>,
    /// Linear: compliance matrix, one row per chamber.
    pub compliance: Option<S<Vec<Vec<S<Q>>>>>,
    /// Tabulated: pressures and volumes.
    pub pressure: Option<S<Vec<S<Q>>>>,
    pub volume: Option<S<Vec<S<Q>>>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawDomain {
    pub p_high: Option<S<Vec<S<Q>>>>,
    pub p_low: Option<S<Vec<S<Q>>>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawFlowLaw {
    pub kind: S<String>,
    #[serde(rename = "C")]
    pub c: Option<S<Q>>,
    pub b: Option<S<f64>>,
    pub m: Option<S<f64>>,
    pub r_lam: Option<S<f64>>,
    /// Quartic: 15 coefficients (kg/s by default).
    pub coefficients: Option<S<Vec<S<f64>>>>,
    pub unit: Option<S<String>>,
    /// Quartic: fitted domain (also written, informational, by ISO 6358 fits).
    pub domain: Option<RawDomain>,
    /// Tabulated: grids and flows (`flow[i][j]` at `p_high[i]`, `p_low[j]`).
    pub p_high: Option<S<Vec<S<Q>>>>,
    pub p_low: Option<S<Vec<S<Q>>>>,
    pub flow: Option<S<Vec<Vec<S<Q>>>>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawValveType {
    pub tau_on: Option<S<Q>>,
    pub tau_off: Option<S<Q>>,
    pub ideal: Option<S<bool>>,
    pub power: Option<S<Q>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawPassage {
    pub name: Name,
    pub from: Name,
    pub to: Name,
    /// A valve type name; absent (or `"none"`) for an always-open pipe.
    pub valve: Option<Name>,
    pub law: Name,
    /// `"same"` (default), `"blocked"` (a check valve) or a flow law name.
    pub reverse: Option<Name>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawCurve {
    pub kind: S<String>,
    // linear flow
    pub free_flow: Option<S<Q>>,
    pub zero_at: Option<S<Q>>,
    // linear power
    pub at_zero: Option<S<Q>>,
    pub slope: Option<S<Q>>,
    // polynomial
    pub coefficients: Option<S<Vec<S<f64>>>>,
    pub unit: Option<S<String>>,
    pub domain: Option<S<Vec<S<Q>>>>,
    // table
    pub pressure: Option<S<Vec<S<Q>>>>,
    pub flow: Option<S<Vec<S<Q>>>>,
    pub power: Option<S<Vec<S<Q>>>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawPump {
    pub name: Option<Name>,
    pub inlet: Option<Name>,
    pub outlet: Option<Name>,
    pub flow: RawCurve,
    pub power: Option<RawCurve>,
    pub inlet_model: Option<S<String>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawChamber {
    pub sensor: Name,
    pub inlet: Name,
    pub outlet: Name,
    pub buffer_outlet: Option<Name>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawLink {
    pub from: Name,
    pub to: Name,
    pub passage: Name,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawStall {
    pub enabled: Option<bool>,
    pub window: Option<S<Q>>,
    pub min_progress: Option<S<Q>>,
    pub phase_timeout: Option<S<Q>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawCondition {
    pub node: Name,
    /// For `p(node) − p(minus) <= at_most`.
    pub minus: Option<Name>,
    pub at_least: Option<S<Q>>,
    pub at_most: Option<S<Q>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawStep {
    pub open: Name,
    pub until: S<Vec<RawCondition>>,
}

/// `{ open = "inlet1", until = [...] }` or `{ steps = [ {open, until}, ... ] }`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawAction {
    pub open: Option<Name>,
    pub until: Option<S<Vec<RawCondition>>>,
    pub steps: Option<Vec<RawStep>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawPhase {
    pub label: Option<String>,
    pub actions: S<Vec<RawAction>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawController {
    pub mechanism: Option<S<String>>,
    pub p_high: Option<S<Q>>,
    pub p_low: Option<S<Q>>,
    pub dp: Option<S<Q>>,
    pub dp_buffer_stall: Option<S<Q>>,
    /// Pump hysteresis; `pump = false` leaves the pump off.
    pub pump: Option<S<bool>>,
    pub p_tank_low: Option<S<Q>>,
    pub p_tank_high: Option<S<Q>>,
    /// Sensor node of the tank / EEAR buffer (default: the unique node of that kind).
    pub tank: Option<Name>,
    pub buffer: Option<Name>,
    pub stall: Option<RawStall>,
    #[serde(default)]
    pub phase: Vec<RawPhase>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawSimulation {
    pub duration: Option<S<Q>>,
    pub mode: Option<S<String>>,
    pub sample_rate: Option<S<Q>>,
    /// A frequency, or `"none"`/`false` to record no trace.
    pub record_rate: Option<S<Q>>,
    pub record: Option<bool>,
    pub record_from: Option<S<Q>>,
    pub integrator: Option<S<String>>,
    pub step: Option<S<Q>>,
    pub rtol: Option<S<f64>>,
    pub atol: Option<S<Q>>,
    pub h_max: Option<S<Q>>,
    pub h_min: Option<S<Q>>,
    pub keep_cycle_times: Option<bool>,
    /// The engine's work limits (`airloop_engine::Limits`), for a system meant to be this large.
    pub max_steps_per_s: Option<S<f64>>,
    pub max_control_samples: Option<S<f64>>,
    pub max_trace_samples: Option<S<f64>>,
}
