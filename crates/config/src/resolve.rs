//! From the file as written ([`crate::raw`]) to the resolved [`System`]: units to SI, names
//! to indices, defaults filled in, every parameter checked with a message that points at it.

use std::ops::Range;

use airloop_control::{
    Action, ChamberPorts, Condition, DEFAULT_BUFFER_STALL_PA, Layout, Link, Mechanism, Phase, PhaseController,
    PumpHysteresis, StallConfig, Step, Thresholds,
};
use airloop_engine::sim::{IntegratorKind, Mode, Options};
use airloop_model::flow::{Iso6358, QUARTIC_TERMS, Quartic, TabulatedPsi};
use airloop_model::pump::InvalidValue;
use airloop_model::volume::{Bundle, DoubleBellows, LinearCompliance, Tabulated};
use airloop_model::{
    Actuator, Air, Curve, FlowLaw, InletModel, Network, Node, NodeKind, Passage, Port, Pump, Reverse, Valve,
    ValveTiming, VolumeModel,
};

use crate::error::{At, ConfigError, ErrorKind, Source, suggestion};
use crate::raw::*;
use crate::system::{ControllerSpec, System};
use crate::units::{self, Dimension};

/// Scale of the polynomial variable of pump curves and S38: gauge pressure / 100 kPa.
const POLY_SCALE_PA: f64 = 1e5;

type R<T> = Result<T, ConfigError>;

pub(crate) struct Ctx<'a> {
    pub src: Source<'a>,
    pub air: Air,
    pub rho_n: f64,
}

fn span<T>(s: &S<T>) -> Range<usize> {
    s.span()
}

impl Ctx<'_> {
    fn err(&self, kind: ErrorKind, at: At, msg: impl Into<String>) -> ConfigError {
        self.src.error(kind, at, msg)
    }

    fn invalid<T>(&self, s: &S<T>, path: &str, msg: impl Into<String>) -> ConfigError {
        self.err(ErrorKind::Invalid, At::span(span(s), path), msg)
    }

    fn missing(&self, path: &str, field: &str, why: &str) -> ConfigError {
        self.err(
            ErrorKind::Schema,
            At::path(path),
            format!("missing field `{field}`{why}"),
        )
    }

    /// A quantity of `dim`; a bare number is rejected (units are part of the schema).
    fn reading(&self, v: &S<Q>, dim: Dimension, path: &str) -> R<units::Reading> {
        match v.get_ref() {
            Q::Text(t) => units::read(t, dim, self.rho_n)
                .map_err(|e| self.err(ErrorKind::Unit, At::span(span(v), path), e.to_string())),
            Q::Num(x) => Err(self.err(
                ErrorKind::Unit,
                At::span(span(v), path),
                format!(
                    "{x} has no unit; write the {} as a string with one of: {}",
                    dim.name(),
                    dim.accepted()
                ),
            )),
        }
    }

    fn si(&self, v: &S<Q>, dim: Dimension, path: &str) -> R<f64> {
        self.reading(v, dim, path).map(|r| r.si)
    }

    fn p_abs(&self, v: &S<Q>, path: &str) -> R<f64> {
        let r = self.reading(v, Dimension::Pressure, path)?;
        Ok(if r.absolute { r.si } else { self.air.p_atm_pa + r.si })
    }

    fn p_gauge(&self, v: &S<Q>, path: &str) -> R<f64> {
        let r = self.reading(v, Dimension::Pressure, path)?;
        Ok(if r.absolute { r.si - self.air.p_atm_pa } else { r.si })
    }

    fn positive_si(&self, v: &S<Q>, dim: Dimension, path: &str) -> R<f64> {
        let x = self.si(v, dim, path)?;
        if x > 0.0 {
            Ok(x)
        } else {
            Err(self.invalid(v, path, format!("{} = {x} must be > 0", text_of(v))))
        }
    }

    fn req<'q, T>(&self, v: &'q Option<T>, path: &str, field: &str, why: &str) -> R<&'q T> {
        v.as_ref().ok_or_else(|| self.missing(path, field, why))
    }

    fn forbid<T>(&self, v: &Option<S<T>>, path: &str, field: &str, context: &str) -> R<()> {
        match v {
            Some(s) => Err(self.err(
                ErrorKind::Invalid,
                At::span(span(s), format!("{path}.{field}")),
                format!("`{field}` does not apply to {context}"),
            )),
            None => Ok(()),
        }
    }

    fn lookup(&self, name: &Name, names: &[&str], what: &str, path: &str) -> R<usize> {
        names.iter().position(|n| *n == name.get_ref()).ok_or_else(|| {
            let known = if names.is_empty() {
                " (none is defined)".to_string()
            } else {
                format!(" (defined: {})", names.join(", "))
            };
            self.err(
                ErrorKind::UnknownName,
                At::span(span(name), path),
                format!(
                    "no {what} named `{}`{}{known}",
                    name.get_ref(),
                    suggestion(name.get_ref(), names.iter().copied())
                ),
            )
        })
    }

    fn list(&self, v: &S<Vec<S<Q>>>, dim: Dimension, path: &str) -> R<Vec<f64>> {
        v.get_ref()
            .iter()
            .enumerate()
            .map(|(i, q)| self.si(q, dim, &format!("{path}[{i}]")))
            .collect()
    }

    fn gauge_list(&self, v: &S<Vec<S<Q>>>, path: &str) -> R<Vec<f64>> {
        v.get_ref()
            .iter()
            .enumerate()
            .map(|(i, q)| self.p_gauge(q, &format!("{path}[{i}]")))
            .collect()
    }
}

fn text_of(v: &S<Q>) -> String {
    match v.get_ref() {
        Q::Text(t) => format!("{t:?}"),
        Q::Num(x) => x.to_string(),
    }
}

fn unique<'a>(ctx: &Ctx, names: impl Iterator<Item = &'a Name>, what: &str, table: &str) -> R<()> {
    let mut seen: Vec<&str> = Vec::new();
    for (i, n) in names.enumerate() {
        let s = n.get_ref().as_str();
        if s.is_empty() {
            return Err(ctx.invalid(
                n,
                &format!("{table}[{i}].name"),
                format!("a {what} name must not be empty"),
            ));
        }
        if seen.contains(&s) {
            return Err(ctx.invalid(
                n,
                &format!("{table}[{i}].name"),
                format!("a {what} named `{s}` is already defined; names must be unique"),
            ));
        }
        seen.push(s);
    }
    Ok(())
}

pub(crate) fn resolve(raw: &RawSystem, text: &str, file: &str) -> R<System> {
    let mut ctx = Ctx {
        src: Source { text, file },
        air: Air::default(),
        rho_n: Air::default().rho_normal(),
    };
    if let Some(a) = &raw.air {
        if let Some(p) = &a.p_atm {
            let r = ctx.reading(p, Dimension::Pressure, "air.p_atm")?;
            if !r.absolute {
                return Err(ctx.invalid(
                    p,
                    "air.p_atm",
                    "the atmospheric pressure must be marked `abs` (e.g. \"101.325 kPa abs\")",
                ));
            }
            ctx.air.p_atm_pa = r.si;
        }
        if let Some(t) = &a.temperature {
            ctx.air.t_k = ctx.si(t, Dimension::Temperature, "air.temperature")?;
        }
        if let Some(r) = &a.r_s {
            ctx.air.r_s = *r.get_ref();
        }
        let air = ctx.air;
        if !(air.p_atm_pa > 0.0 && air.t_k > 0.0 && air.r_s > 0.0 && air.r_s.is_finite()) {
            return Err(ctx.err(
                ErrorKind::Invalid,
                At::path("air"),
                format!(
                    "p_atm = {} Pa, temperature = {} K and r_s = {} J/(kg K) must all be positive",
                    air.p_atm_pa, air.t_k, air.r_s
                ),
            ));
        }
        ctx.rho_n = ctx.air.rho_normal();
    }
    let ctx = ctx;

    // Nodes.
    unique(&ctx, raw.node.iter().map(|n| &n.name), "node", "node")?;
    let mut nodes = Vec::new();
    for (i, n) in raw.node.iter().enumerate() {
        let path = format!("node[{i}]");
        if n.name.get_ref() == "atmosphere" {
            return Err(ctx.invalid(
                &n.name,
                &format!("{path}.name"),
                "`atmosphere` is reserved for the ambient port",
            ));
        }
        let kind = match n.kind.get_ref().as_str() {
            "tank" | "buffer" | "rigid" => {
                let v = ctx.req(
                    &n.volume,
                    &path,
                    "volume",
                    &format!(" (a {} needs its volume)", n.kind.get_ref()),
                )?;
                NodeKind::Rigid {
                    volume_m3: ctx.positive_si(v, Dimension::Volume, &format!("{path}.volume"))?,
                }
            }
            "chamber" => {
                ctx.forbid(
                    &n.volume,
                    &path,
                    "volume",
                    "a chamber: its volume comes from its actuator's model",
                )?;
                NodeKind::Chamber
            }
            other => {
                return Err(ctx.err(
                    ErrorKind::Invalid,
                    At::span(span(&n.kind), format!("{path}.kind")),
                    format!(
                        "unknown node kind `{other}`{}; expected one of tank, buffer, rigid, chamber",
                        suggestion(other, ["tank", "buffer", "rigid", "chamber"])
                    ),
                ));
            }
        };
        let p0 = match &n.initial_pressure {
            Some(p) => {
                let p0 = ctx.p_abs(p, &format!("{path}.initial_pressure"))?;
                if !(p0 > 0.0) {
                    return Err(ctx.invalid(
                        p,
                        &format!("{path}.initial_pressure"),
                        format!("{} is {p0} Pa absolute; it must be > 0", text_of(p)),
                    ));
                }
                p0
            }
            None => ctx.air.p_atm_pa,
        };
        nodes.push(Node {
            name: n.name.get_ref().clone(),
            kind,
            p0_abs_pa: p0,
        });
    }
    let node_names: Vec<&str> = raw.node.iter().map(|n| n.name.get_ref().as_str()).collect();
    let port = |name: &Name, path: &str| -> R<Port> {
        if name.get_ref() == "atmosphere" {
            return Ok(Port::Atmosphere);
        }
        let mut with_atm = node_names.clone();
        with_atm.push("atmosphere");
        ctx.lookup(name, &with_atm, "node", path).map(Port::Node)
    };

    // Actuators.
    unique(&ctx, raw.actuator.iter().map(|a| &a.name), "actuator", "actuator")?;
    let mut actuators = Vec::new();
    for (i, a) in raw.actuator.iter().enumerate() {
        actuators.push(actuator(&ctx, a, &format!("actuator[{i}]"), &node_names, &nodes)?);
    }

    // Flow laws.
    let mut laws: Vec<(&str, FlowLaw)> = Vec::new();
    for (name, l) in &raw.flow_law {
        let path = format!("flow_law.{name}");
        if matches!(name.as_str(), "same" | "blocked" | "none") {
            return Err(ctx.err(
                ErrorKind::Invalid,
                At::path(&path),
                format!("`{name}` is a reserved word; name the flow law otherwise"),
            ));
        }
        laws.push((name, flow_law(&ctx, l, &path)?));
    }
    let law_names: Vec<&str> = laws.iter().map(|(n, _)| *n).collect();

    // Valve types.
    let mut valve_types: Vec<(&str, ValveTiming, f64)> = Vec::new();
    for (name, v) in &raw.valve_type {
        let path = format!("valve_type.{name}");
        let (timing, power) = valve_type(&ctx, v, &path)?;
        valve_types.push((name, timing, power));
    }
    let vt_names: Vec<&str> = valve_types.iter().map(|v| v.0).collect();

    // Passages, each valved one with its own valve.
    unique(&ctx, raw.passage.iter().map(|p| &p.name), "passage", "passage")?;
    let mut passages = Vec::new();
    let mut valves: Vec<Valve> = Vec::new();
    for (i, p) in raw.passage.iter().enumerate() {
        let path = format!("passage[{i}]");
        let from = port(&p.from, &format!("{path}.from"))?;
        let to = port(&p.to, &format!("{path}.to"))?;
        if from == to {
            return Err(ctx.invalid(
                &p.to,
                &format!("{path}.to"),
                format!("passage `{}` connects `{}` to itself", p.name.get_ref(), p.to.get_ref()),
            ));
        }
        let valve = match &p.valve {
            Some(v) if v.get_ref() != "none" => {
                let k = ctx.lookup(v, &vt_names, "valve type", &format!("{path}.valve"))?;
                valves.push(Valve {
                    name: p.name.get_ref().clone(),
                    timing: valve_types[k].1,
                    power_w: valve_types[k].2,
                });
                Some(valves.len() - 1)
            }
            _ => None,
        };
        let forward = laws[ctx.lookup(&p.law, &law_names, "flow law", &format!("{path}.law"))?]
            .1
            .clone();
        let reverse = match &p.reverse {
            None => Reverse::Same,
            Some(r) => match r.get_ref().as_str() {
                "same" => Reverse::Same,
                "blocked" => Reverse::Blocked,
                _ => {
                    let mut names = law_names.clone();
                    names.extend(["same", "blocked"]);
                    let k = ctx.lookup(r, &names, "flow law", &format!("{path}.reverse"))?;
                    Reverse::Law(laws[k].1.clone())
                }
            },
        };
        passages.push(Passage {
            name: p.name.get_ref().clone(),
            from,
            to,
            valve,
            forward,
            reverse,
        });
    }
    let passage_names: Vec<&str> = raw.passage.iter().map(|p| p.name.get_ref().as_str()).collect();

    // Pumps.
    let raw_pumps: &[RawPump] = raw.pump.as_ref().map_or(&[], |p| &p.0);
    let mut pumps = Vec::new();
    for (i, p) in raw_pumps.iter().enumerate() {
        let path = if raw_pumps.len() == 1 {
            "pump".to_string()
        } else {
            format!("pump[{i}]")
        };
        let name = match &p.name {
            Some(n) => n.get_ref().clone(),
            None if raw_pumps.len() == 1 => "pump".into(),
            None => format!("pump{}", i + 1),
        };
        let inlet = match &p.inlet {
            Some(n) => port(n, &format!("{path}.inlet"))?,
            None => Port::Atmosphere,
        };
        // Without an outlet, a pump fills the file's only tank (so a fitted `[pump]` snippet
        // drops into a system file as it is).
        let tanks: Vec<usize> = raw
            .node
            .iter()
            .enumerate()
            .filter(|(_, n)| n.kind.get_ref() == "tank")
            .map(|(i, _)| i)
            .collect();
        let outlet = match &p.outlet {
            None => match tanks.as_slice() {
                [t] => *t,
                _ => {
                    return Err(ctx.missing(
                        &path,
                        "outlet",
                        &format!(
                            " (the file has {} nodes of kind \"tank\"; name the one the pump fills)",
                            tanks.len()
                        ),
                    ));
                }
            },
            Some(o) => match port(o, &format!("{path}.outlet"))? {
                Port::Node(k) => k,
                Port::Atmosphere => {
                    return Err(ctx.invalid(
                        o,
                        &format!("{path}.outlet"),
                        "a pump must fill a node, not the atmosphere",
                    ));
                }
            },
        };
        let flow = curve(&ctx, &p.flow, &format!("{path}.flow"), CurveOf::Flow)?;
        let pw = ctx.req(&p.power, &path, "power", " (the pump's electric power curve)")?;
        let power = curve(&ctx, pw, &format!("{path}.power"), CurveOf::Power)?;
        let inlet_model = match &p.inlet_model {
            None => InletModel::default(),
            Some(m) => match m.get_ref().as_str() {
                "density_and_rise" => InletModel::DensityAndRise,
                "density_only" => InletModel::DensityOnly,
                other => {
                    return Err(ctx.invalid(
                        m,
                        &format!("{path}.inlet_model"),
                        format!(
                            "unknown inlet model `{other}`{}; expected density_and_rise or density_only",
                            suggestion(other, ["density_and_rise", "density_only"])
                        ),
                    ));
                }
            },
        };
        let pump = Pump {
            name,
            inlet,
            outlet,
            flow,
            power,
            inlet_model,
        };
        // The pump-wide rules (power ≥ 0 up to the flow's dead head), on the file's keys.
        pump.validate().map_err(|e| match e.field.split_once('.') {
            Some(("power", rest)) => curve_error(
                &ctx,
                pw,
                &format!("{path}.power"),
                &InvalidValue::new(rest, e.value, e.allowed),
            ),
            Some((_, rest)) => curve_error(
                &ctx,
                &p.flow,
                &format!("{path}.flow"),
                &InvalidValue::new(rest, e.value, e.allowed),
            ),
            None => ctx.err(ErrorKind::Invalid, At::path(path.clone()), e.to_string()),
        })?;
        pumps.push(pump);
    }

    let network = Network {
        air: ctx.air,
        nodes,
        actuators,
        passages,
        valves,
        pumps,
    };
    network.validate().map_err(|e| {
        // The model names its element by index; point at the file's item instead.
        use airloop_model::network::Element;
        let name = |n: &Name, path: String| At::span(span(n), path);
        let at = match e.element {
            Element::Node(i) => name(&raw.node[i].name, format!("node[{i}]")),
            Element::Actuator(i) => name(&raw.actuator[i].name, format!("actuator[{i}]")),
            Element::Passage(i) => name(&raw.passage[i].name, format!("passage[{i}]")),
            Element::Valve(k) => match network.passages.iter().position(|p| p.valve == Some(k)) {
                Some(i) => name(&raw.passage[i].name, format!("passage[{i}].valve")),
                None => At::path(e.what.clone()),
            },
            Element::Pump(_) if raw_pumps.len() == 1 => At::path("pump"),
            Element::Pump(k) => At::path(format!("pump[{k}]")),
            Element::Air => At::path("air"),
            Element::Network => At::path(e.what.clone()),
        };
        let label = |kind: &str, n: &str| format!("{kind} `{n}`: ");
        let who = match e.element {
            Element::Node(i) => label("node", &network.nodes[i].name),
            Element::Actuator(i) => label("actuator", &network.actuators[i].name),
            Element::Passage(i) => label("passage", &network.passages[i].name),
            Element::Valve(k) => label("the valve of passage", &network.valves[k].name),
            Element::Pump(k) => label("pump", &network.pumps[k].name),
            Element::Air | Element::Network => String::new(),
        };
        ctx.err(
            ErrorKind::Network,
            at,
            format!("the network is not valid: {who}{}", e.reason),
        )
    })?;

    // Layout.
    let valve_of = |name: &Name, path: &str| -> R<usize> {
        let k = ctx.lookup(name, &passage_names, "passage", path)?;
        network.passages[k].valve.ok_or_else(|| {
            ctx.invalid(
                name,
                path,
                format!(
                    "passage `{}` has no valve, so the controller cannot switch it; give it `valve = \"TYPE\"`",
                    name.get_ref()
                ),
            )
        })
    };
    let mut chambers = Vec::new();
    for (i, c) in raw.chamber.iter().enumerate() {
        let path = format!("chamber[{i}]");
        chambers.push(ChamberPorts {
            sensor: ctx.lookup(&c.sensor, &node_names, "node", &format!("{path}.sensor"))?,
            inlet: valve_of(&c.inlet, &format!("{path}.inlet"))?,
            outlet: valve_of(&c.outlet, &format!("{path}.outlet"))?,
            buffer_outlet: c
                .buffer_outlet
                .as_ref()
                .map(|b| valve_of(b, &format!("{path}.buffer_outlet")))
                .transpose()?,
        });
    }
    let chamber_names: Vec<&str> = raw.chamber.iter().map(|c| c.sensor.get_ref().as_str()).collect();
    for (i, c) in raw.chamber.iter().enumerate() {
        if let Some(first) = chamber_names[..i].iter().position(|n| *n == c.sensor.get_ref()) {
            return Err(ctx.invalid(
                &c.sensor,
                &format!("chamber[{i}].sensor"),
                format!(
                    "chamber `{}` is already listed as chamber[{first}]; each [[chamber]] names a different sensor node",
                    c.sensor.get_ref()
                ),
            ));
        }
    }
    let mut links = Vec::new();
    for (i, l) in raw.link.iter().enumerate() {
        let path = format!("link[{i}]");
        let chamber = |n: &Name, field: &str| {
            ctx.lookup(
                n,
                &chamber_names,
                "chamber (a [[chamber]] sensor)",
                &format!("{path}.{field}"),
            )
        };
        let (from, to) = (chamber(&l.from, "from")?, chamber(&l.to, "to")?);
        if from == to {
            return Err(ctx.invalid(
                &l.to,
                &format!("{path}.to"),
                format!(
                    "a link from chamber `{}` to itself recirculates nothing; `to` must be another chamber",
                    l.to.get_ref()
                ),
            ));
        }
        let valve = valve_of(&l.passage, &format!("{path}.passage"))?;
        // Recirculation moves air from one chamber into the other: the link's passage must
        // be the one between exactly those two nodes, in that direction (its forward law).
        let k = passage_names
            .iter()
            .position(|n| *n == l.passage.get_ref())
            .expect("valve_of found the passage");
        let pas = &network.passages[k];
        let (from_node, to_node) = (raw.chamber[from].sensor.get_ref(), raw.chamber[to].sensor.get_ref());
        let end = |p: Port| match p {
            Port::Atmosphere => "atmosphere".to_string(),
            Port::Node(n) => network.nodes[n].name.clone(),
        };
        if end(pas.from) != *from_node || end(pas.to) != *to_node {
            return Err(ctx.invalid(
                &l.passage,
                &format!("{path}.passage"),
                format!(
                    "passage `{}` connects `{}` → `{}`; a link from `{from_node}` to `{to_node}` must use a \
                     passage from `{from_node}` to `{to_node}` (not an inlet or exhaust)",
                    l.passage.get_ref(),
                    end(pas.from),
                    end(pas.to)
                ),
            ));
        }
        links.push(Link { from, to, valve });
    }
    let mut groups = Vec::new();
    for (g, group) in raw.groups.iter().flatten().enumerate() {
        let mut out = Vec::new();
        for (j, c) in group.iter().enumerate() {
            out.push(ctx.lookup(
                c,
                &chamber_names,
                "chamber (a [[chamber]] sensor)",
                &format!("groups[{g}][{j}]"),
            )?);
        }
        groups.push(out);
    }
    let rc = raw.controller.as_ref();
    let by_kind = |kind: &str| -> Vec<usize> {
        raw.node
            .iter()
            .enumerate()
            .filter(|(_, n)| n.kind.get_ref() == kind)
            .map(|(i, _)| i)
            .collect()
    };
    // The pump hysteresis reads the tank, EEAR vents into the buffer: each must name a node
    // of that kind, or the controller regulates a chamber.
    let of_kind = |name: &Name, kind: &str, field: &str| -> R<usize> {
        let path = format!("controller.{field}");
        let k = ctx.lookup(name, &node_names, "node", &path)?;
        let actual = raw.node[k].kind.get_ref();
        if actual != kind {
            let allowed = by_kind(kind)
                .iter()
                .map(|&i| format!("`{}`", node_names[i]))
                .collect::<Vec<_>>();
            let allowed = if allowed.is_empty() {
                format!("the system has no node of kind \"{kind}\"")
            } else {
                format!("allowed: {}", allowed.join(", "))
            };
            return Err(ctx.invalid(
                name,
                &path,
                format!(
                    "{field} = `{}` is a node of kind \"{actual}\", not \"{kind}\"; {allowed}",
                    name.get_ref()
                ),
            ));
        }
        Ok(k)
    };
    let tank = match rc.and_then(|c| c.tank.as_ref()) {
        Some(t) => of_kind(t, "tank", "tank")?,
        None => match by_kind("tank").as_slice() {
            [t] => *t,
            _ => network.pumps.first().map_or(0, |p| p.outlet),
        },
    };
    let buffer = match rc.and_then(|c| c.buffer.as_ref()) {
        Some(b) => Some(of_kind(b, "buffer", "buffer")?),
        None => match by_kind("buffer").as_slice() {
            [b] => Some(*b),
            _ => None,
        },
    };
    let layout = Layout {
        chambers,
        links,
        tank,
        buffer,
        groups,
    };

    let controller = controller(&ctx, rc, &network, &passage_names, &node_names, tank)?;
    let simulation = simulation(&ctx, raw.simulation.as_ref())?;
    let system = System {
        name: raw
            .name
            .as_ref()
            .map_or_else(|| file.to_string(), |n| n.get_ref().clone()),
        description: raw.description.clone().unwrap_or_default(),
        network,
        layout,
        controller,
        simulation,
    };
    // The default mechanism must build: a file that cannot run is an error now, not later.
    system
        .controller_for(system.controller.mechanism, &system.controller.thresholds)
        .map_err(|e| ConfigError {
            file: file.to_string(),
            ..e
        })?;
    Ok(system)
}

fn actuator(ctx: &Ctx, a: &RawActuator, path: &str, node_names: &[&str], nodes: &[Node]) -> R<Actuator> {
    let mut chambers = Vec::new();
    for (j, c) in a.chambers.get_ref().iter().enumerate() {
        let cp = format!("{path}.chambers[{j}]");
        let k = ctx.lookup(c, node_names, "node", &cp)?;
        if !matches!(nodes[k].kind, NodeKind::Chamber) {
            return Err(ctx.invalid(
                c,
                &cp,
                format!(
                    "node `{}` is rigid, not a chamber; give it kind = \"chamber\"",
                    c.get_ref()
                ),
            ));
        }
        chambers.push(k);
    }
    let model_name = a.model.get_ref().as_str();
    let ctx_name = format!("model {model_name}");
    let bellows = |n: usize| -> R<Bundle> {
        let why = " (a bellows model needs r, s, L and k)";
        let r = ctx.positive_si(ctx.req(&a.r, path, "r", why)?, Dimension::Length, &format!("{path}.r"))?;
        let s = ctx.positive_si(ctx.req(&a.s, path, "s", why)?, Dimension::Length, &format!("{path}.s"))?;
        let l = ctx.positive_si(ctx.req(&a.l, path, "L", why)?, Dimension::Length, &format!("{path}.L"))?;
        let k = ctx.positive_si(
            ctx.req(&a.k, path, "k", why)?,
            Dimension::Stiffness,
            &format!("{path}.k"),
        )?;
        for (f, v) in [
            ("v0", a.v0.is_some()),
            ("compliance", a.compliance.is_some()),
            ("pressure", a.pressure.is_some()),
            ("volume", a.volume.is_some()),
        ] {
            if v {
                return Err(ctx.err(
                    ErrorKind::Invalid,
                    At::path(format!("{path}.{f}")),
                    format!("`{f}` does not apply to {ctx_name}"),
                ));
            }
        }
        Ok(Bundle {
            n,
            r_m: r,
            s_m: s,
            l_m: l,
            k_n_per_m: k,
        })
    };
    let model = match model_name {
        "double_bellows" => {
            ctx.forbid(&a.n, path, "n", &ctx_name)?;
            let b = bellows(2)?;
            VolumeModel::DoubleBellows(DoubleBellows {
                r_m: b.r_m,
                s_m: b.s_m,
                l_m: b.l_m,
                k_n_per_m: b.k_n_per_m,
            })
        }
        "triple_bellows" => {
            ctx.forbid(&a.n, path, "n", &ctx_name)?;
            VolumeModel::Bundle(bellows(3)?)
        }
        "bundle" => {
            let n = ctx.req(&a.n, path, "n", " (the number of tubes of the bundle)")?;
            let count = usize::try_from(*n.get_ref()).ok().filter(|c| (3..=16).contains(c));
            let Some(count) = count else {
                return Err(ctx.invalid(
                    n,
                    &format!("{path}.n"),
                    format!("n = {}: a bundle needs 3 to 16 tubes", n.get_ref()),
                ));
            };
            VolumeModel::Bundle(bellows(count)?)
        }
        "linear" => {
            for (f, s) in [("r", &a.r), ("s", &a.s), ("L", &a.l), ("k", &a.k)] {
                ctx.forbid(s, path, f, &ctx_name)?;
            }
            ctx.forbid(&a.n, path, "n", &ctx_name)?;
            let v0s = ctx.req(&a.v0, path, "v0", " (the chamber volumes at atmosphere)")?;
            let mut v0 = Vec::new();
            for (j, q) in v0s.get_ref().iter().enumerate() {
                v0.push(ctx.positive_si(q, Dimension::Volume, &format!("{path}.v0[{j}]"))?);
            }
            let cm = ctx.req(
                &a.compliance,
                path,
                "compliance",
                " (one row of compliances per chamber)",
            )?;
            let k = v0.len();
            if cm.get_ref().len() != k || cm.get_ref().iter().any(|row| row.len() != k) {
                return Err(ctx.invalid(
                    cm,
                    &format!("{path}.compliance"),
                    format!("compliance must be a {k}×{k} matrix (one row of {k} per chamber in v0)"),
                ));
            }
            let mut c = Vec::new();
            for (r, row) in cm.get_ref().iter().enumerate() {
                for (j, q) in row.iter().enumerate() {
                    c.push(ctx.si(q, Dimension::Compliance, &format!("{path}.compliance[{r}][{j}]"))?);
                }
            }
            VolumeModel::Linear(LinearCompliance {
                v0_m3: v0,
                compliance_m3_per_pa: c,
            })
        }
        "tabulated" => {
            let p = ctx.req(&a.pressure, path, "pressure", " (the table's pressures)")?;
            let v = ctx.req(&a.volume, path, "volume", " (the table's volumes)")?;
            let ps: Vec<f64> = p
                .get_ref()
                .iter()
                .enumerate()
                .map(|(j, q)| ctx.p_abs(q, &format!("{path}.pressure[{j}]")))
                .collect::<R<_>>()?;
            let vs = ctx.list(v, Dimension::Volume, &format!("{path}.volume"))?;
            VolumeModel::Tabulated(Tabulated::new(ps, vs).map_err(|e| ctx.invalid(p, &format!("{path}.pressure"), e))?)
        }
        other => {
            let kinds = ["double_bellows", "triple_bellows", "bundle", "linear", "tabulated"];
            return Err(ctx.invalid(
                &a.model,
                &format!("{path}.model"),
                format!(
                    "unknown volume model `{other}`{}; expected one of {}",
                    suggestion(other, kinds),
                    kinds.join(", ")
                ),
            ));
        }
    };
    if model.chambers() != chambers.len() {
        return Err(ctx.invalid(
            &a.chambers,
            &format!("{path}.chambers"),
            format!(
                "{} chambers listed, but model {model_name} has {}",
                chambers.len(),
                model.chambers()
            ),
        ));
    }
    model
        .validate()
        .map_err(|e| ctx.err(ErrorKind::Invalid, At::span(span(&a.model), path), e))?;
    Ok(Actuator {
        name: a.name.get_ref().clone(),
        chambers,
        model,
    })
}

fn unit_factor(ctx: &Ctx, unit: &Option<S<String>>, path: &str, allowed: &[(&str, f64)]) -> R<f64> {
    match unit {
        None => Ok(allowed[0].1),
        Some(u) => allowed
            .iter()
            .find(|(n, _)| *n == u.get_ref())
            .map(|(_, f)| *f)
            .ok_or_else(|| {
                let names: Vec<&str> = allowed.iter().map(|(n, _)| *n).collect();
                ctx.invalid(
                    u,
                    &format!("{path}.unit"),
                    format!(
                        "unit `{}` is not allowed here; expected one of {}",
                        u.get_ref(),
                        names.join(", ")
                    ),
                )
            }),
    }
}

fn range(ctx: &Ctx, v: &Option<S<Vec<S<Q>>>>, path: &str, field: &str) -> R<[f64; 2]> {
    let v = ctx.req(v, path, field, " (the fitted range, [low, high])")?;
    let xs = ctx.gauge_list(v, &format!("{path}.{field}"))?;
    match xs.as_slice() {
        [a, b] if a <= b => Ok([*a, *b]),
        _ => Err(ctx.invalid(
            v,
            &format!("{path}.{field}"),
            "the range must be two pressures, [low, high], low ≤ high",
        )),
    }
}

fn flow_law(ctx: &Ctx, l: &RawFlowLaw, path: &str) -> R<FlowLaw> {
    let kind = l.kind.get_ref().as_str();
    let context = format!("flow laws of kind {kind}");
    let law = match kind {
        "iso6358" => {
            for (f, present) in [
                ("coefficients", l.coefficients.is_some()),
                ("unit", l.unit.is_some()),
                ("p_high", l.p_high.is_some()),
                ("p_low", l.p_low.is_some()),
                ("flow", l.flow.is_some()),
            ] {
                if present {
                    return Err(ctx.err(
                        ErrorKind::Invalid,
                        At::path(format!("{path}.{f}")),
                        format!("`{f}` does not apply to {context}"),
                    ));
                }
            }
            let c = ctx.positive_si(
                ctx.req(&l.c, path, "C", " (the sonic conductance, e.g. \"0.15 dm3/(s*bar)\")")?,
                Dimension::SonicConductance,
                &format!("{path}.C"),
            )?;
            let b = ctx.req(&l.b, path, "b", " (the critical pressure ratio)")?;
            if !(0.0..1.0).contains(b.get_ref()) {
                return Err(ctx.invalid(
                    b,
                    &format!("{path}.b"),
                    format!(
                        "b = {} is not allowed; the critical pressure ratio must lie in [0, 1)",
                        b.get_ref()
                    ),
                ));
            }
            let mut law = Iso6358::new(c, *b.get_ref());
            if let Some(m) = &l.m {
                if !(m.get_ref().is_finite() && *m.get_ref() > 0.0) {
                    return Err(ctx.invalid(
                        m,
                        &format!("{path}.m"),
                        format!("m = {} is not allowed; the subsonic exponent must be > 0", m.get_ref()),
                    ));
                }
                law.m = *m.get_ref();
            }
            if let Some(r) = &l.r_lam {
                if !(*r.get_ref() > law.b && *r.get_ref() < 1.0) {
                    return Err(ctx.invalid(
                        r,
                        &format!("{path}.r_lam"),
                        format!(
                            "r_lam = {} is not allowed; it must lie in (b, 1) = ({}, 1)",
                            r.get_ref(),
                            law.b
                        ),
                    ));
                }
                law.r_lam = *r.get_ref();
            }
            if let Some(d) = &l.domain {
                // Written by the fit crate for provenance; ISO 6358 holds at any pressure.
                range(ctx, &d.p_high, &format!("{path}.domain"), "p_high")?;
                range(ctx, &d.p_low, &format!("{path}.domain"), "p_low")?;
            }
            FlowLaw::Iso6358(law)
        }
        "quartic" => {
            ctx.forbid(&l.c, path, "C", &context)?;
            for (f, s) in [("b", &l.b), ("m", &l.m), ("r_lam", &l.r_lam)] {
                ctx.forbid(s, path, f, &context)?;
            }
            let co = ctx.req(&l.coefficients, path, "coefficients", " (15 values in the S38 order)")?;
            if co.get_ref().len() != QUARTIC_TERMS {
                return Err(ctx.invalid(
                    co,
                    &format!("{path}.coefficients"),
                    format!(
                        "{} coefficients given; the quartic S38 has {QUARTIC_TERMS} (a00, a01, a10, a02, …, a40)",
                        co.get_ref().len()
                    ),
                ));
            }
            let f = unit_factor(ctx, &l.unit, path, &[("kg/s", 1.0), ("g/s", 1e-3)])?;
            let mut coefficients = [0.0; QUARTIC_TERMS];
            for (k, c) in co.get_ref().iter().enumerate() {
                coefficients[k] = c.get_ref() * f;
            }
            let d = ctx.req(
                &l.domain,
                path,
                "domain",
                " (the fitted box, { p_high = [lo, hi], p_low = [lo, hi] })",
            )?;
            FlowLaw::Quartic(Quartic {
                coefficients,
                p_high_range_pa: range(ctx, &d.p_high, &format!("{path}.domain"), "p_high")?,
                p_low_range_pa: range(ctx, &d.p_low, &format!("{path}.domain"), "p_low")?,
            })
        }
        "tabulated" => {
            ctx.forbid(&l.c, path, "C", &context)?;
            let ph = ctx.gauge_list(
                ctx.req(&l.p_high, path, "p_high", " (the upstream pressure grid)")?,
                &format!("{path}.p_high"),
            )?;
            let pl = ctx.gauge_list(
                ctx.req(&l.p_low, path, "p_low", " (the downstream pressure grid)")?,
                &format!("{path}.p_low"),
            )?;
            let fl = ctx.req(&l.flow, path, "flow", " (one row of flows per p_high)")?;
            if fl.get_ref().len() != ph.len() || fl.get_ref().iter().any(|r| r.len() != pl.len()) {
                return Err(ctx.invalid(
                    fl,
                    &format!("{path}.flow"),
                    format!(
                        "flow must have {} rows (one per p_high) of {} values (one per p_low)",
                        ph.len(),
                        pl.len()
                    ),
                ));
            }
            let mut q = Vec::new();
            for (i, row) in fl.get_ref().iter().enumerate() {
                for (j, v) in row.iter().enumerate() {
                    q.push(ctx.si(v, Dimension::Flow, &format!("{path}.flow[{i}][{j}]"))?);
                }
            }
            FlowLaw::Tabulated(TabulatedPsi {
                p_high_pa: ph,
                p_low_pa: pl,
                q_kg_s: q,
            })
        }
        other => {
            return Err(ctx.invalid(
                &l.kind,
                &format!("{path}.kind"),
                format!(
                    "unknown flow law kind `{other}`{}; expected one of iso6358, quartic, tabulated",
                    suggestion(other, ["iso6358", "quartic", "tabulated"])
                ),
            ));
        }
    };
    law.validate()
        .map_err(|e| ctx.err(ErrorKind::Invalid, At::span(span(&l.kind), path), e))?;
    Ok(law)
}

fn valve_type(ctx: &Ctx, v: &RawValveType, path: &str) -> R<(ValveTiming, f64)> {
    let ideal = v.ideal.as_ref().is_some_and(|i| *i.get_ref());
    let timing = if ideal {
        ctx.forbid(&v.tau_on, path, "tau_on", "an ideal valve")?;
        ctx.forbid(&v.tau_off, path, "tau_off", "an ideal valve")?;
        ValveTiming::Ideal
    } else {
        let why = " (or set `ideal = true` for an instant valve)";
        ValveTiming::Linear {
            tau_on_s: ctx.positive_si(
                ctx.req(&v.tau_on, path, "tau_on", why)?,
                Dimension::Time,
                &format!("{path}.tau_on"),
            )?,
            tau_off_s: ctx.positive_si(
                ctx.req(&v.tau_off, path, "tau_off", why)?,
                Dimension::Time,
                &format!("{path}.tau_off"),
            )?,
        }
    };
    let p = ctx.req(
        &v.power,
        path,
        "power",
        " (the electric power of an energized valve, e.g. \"2 W\")",
    )?;
    let power = ctx.si(p, Dimension::Power, &format!("{path}.power"))?;
    if !(power >= 0.0) {
        return Err(ctx.invalid(p, &format!("{path}.power"), format!("{} must be ≥ 0", text_of(p))));
    }
    Ok((timing, power))
}

#[derive(Clone, Copy, PartialEq)]
enum CurveOf {
    Flow,
    Power,
}

fn curve(ctx: &Ctx, c: &RawCurve, path: &str, of: CurveOf) -> R<Curve> {
    let kind = c.kind.get_ref().as_str();
    let context = format!("{path} of kind {kind}");
    let out = match (kind, of) {
        ("linear", CurveOf::Flow) => {
            ctx.forbid(&c.at_zero, path, "at_zero", &context)?;
            ctx.forbid(&c.slope, path, "slope", &context)?;
            let free = ctx.positive_si(
                ctx.req(
                    &c.free_flow,
                    path,
                    "free_flow",
                    " (flow against atmosphere, e.g. \"3 L/min\")",
                )?,
                Dimension::Flow,
                &format!("{path}.free_flow"),
            )?;
            let z = ctx.req(
                &c.zero_at,
                path,
                "zero_at",
                " (the pressure where the flow reaches zero, e.g. \"200 kPa\")",
            )?;
            let zero = ctx.p_gauge(z, &format!("{path}.zero_at"))?;
            if !(zero > 0.0) {
                return Err(ctx.invalid(
                    z,
                    &format!("{path}.zero_at"),
                    format!("zero_at = {} must be above atmosphere", text_of(z)),
                ));
            }
            Curve::Linear {
                at_zero: free,
                zero_at_pa: zero,
            }
        }
        ("linear", CurveOf::Power) => {
            ctx.forbid(&c.free_flow, path, "free_flow", &context)?;
            ctx.forbid(&c.zero_at, path, "zero_at", &context)?;
            let p0 = ctx.si(
                ctx.req(
                    &c.at_zero,
                    path,
                    "at_zero",
                    " (the power against atmosphere, e.g. \"6 W\")",
                )?,
                Dimension::Power,
                &format!("{path}.at_zero"),
            )?;
            let slope = match &c.slope {
                Some(s) => ctx.si(s, Dimension::PowerSlope, &format!("{path}.slope"))?,
                None => 0.0,
            };
            Curve::Polynomial {
                coefficients: vec![p0, slope],
            }
        }
        ("polynomial", _) => {
            let co = ctx.req(
                &c.coefficients,
                path,
                "coefficients",
                " (ascending, per power of the gauge pressure / 100 kPa)",
            )?;
            let f = match of {
                CurveOf::Flow => unit_factor(ctx, &c.unit, path, &[("kg/s", 1.0), ("g/s", 1e-3)])?,
                CurveOf::Power => unit_factor(ctx, &c.unit, path, &[("W", 1.0)])?,
            };
            if co.get_ref().is_empty() {
                return Err(ctx.invalid(
                    co,
                    &format!("{path}.coefficients"),
                    "at least one coefficient is needed",
                ));
            }
            if let Some(d) = &c.domain {
                ctx.gauge_list(d, &format!("{path}.domain"))?;
            }
            let mut scale = 1.0;
            let mut coefficients = Vec::new();
            for x in co.get_ref() {
                coefficients.push(x.get_ref() * f / scale);
                scale *= POLY_SCALE_PA;
            }
            Curve::Polynomial { coefficients }
        }
        ("table", _) => {
            let p = ctx.req(&c.pressure, path, "pressure", " (the pressure rises of the table)")?;
            let rise = ctx.gauge_list(p, &format!("{path}.pressure"))?;
            let values = match of {
                CurveOf::Flow => {
                    ctx.forbid(&c.power, path, "power", &context)?;
                    ctx.list(
                        ctx.req(&c.flow, path, "flow", " (one flow per pressure)")?,
                        Dimension::Flow,
                        &format!("{path}.flow"),
                    )?
                }
                CurveOf::Power => {
                    ctx.forbid(&c.flow, path, "flow", &context)?;
                    ctx.list(
                        ctx.req(&c.power, path, "power", " (one power per pressure)")?,
                        Dimension::Power,
                        &format!("{path}.power"),
                    )?
                }
            };
            Curve::Table { rise_pa: rise, values }
        }
        (other, _) => {
            return Err(ctx.invalid(
                &c.kind,
                &format!("{path}.kind"),
                format!(
                    "unknown curve kind `{other}`{}; expected one of linear, polynomial, table",
                    suggestion(other, ["linear", "polynomial", "table"])
                ),
            ));
        }
    };
    out.validate().map_err(|e| curve_error(ctx, c, path, &e))?;
    Ok(out)
}

/// A model error about a curve, pointed at the file's key: the resolved curve's field
/// (`coefficients[1]` of a linear power line) is the file's `slope`.
fn curve_error(ctx: &Ctx, c: &RawCurve, path: &str, e: &InvalidValue) -> ConfigError {
    let index = |f: &str, name: &str| -> Option<usize> {
        f.strip_prefix(name)?.strip_prefix('[')?.strip_suffix(']')?.parse().ok()
    };
    let item = |list: &Option<S<Vec<S<Q>>>>, i: usize| list.as_ref().and_then(|l| l.get_ref().get(i)).map(span);
    let f = e.field.as_str();
    let linear = c.kind.get_ref() == "linear";
    let (key, at): (String, Option<Range<usize>>) = match f {
        "at_zero" if linear => ("free_flow".into(), c.free_flow.as_ref().map(span)),
        "zero_at" => ("zero_at".into(), c.zero_at.as_ref().map(span)),
        "coefficients[0]" if linear => ("at_zero".into(), c.at_zero.as_ref().map(span)),
        "coefficients[1]" if linear => ("slope".into(), c.slope.as_ref().map(span)),
        _ => {
            if let Some(i) = index(f, "coefficients") {
                let at = c.coefficients.as_ref().and_then(|l| l.get_ref().get(i)).map(span);
                (f.to_string(), at)
            } else if let Some(i) = index(f, "values") {
                let list = if c.flow.is_some() { &c.flow } else { &c.power };
                let name = if c.flow.is_some() { "flow" } else { "power" };
                (format!("{name}[{i}]"), item(list, i))
            } else if let Some(i) = index(f, "rise_pa") {
                (format!("pressure[{i}]"), item(&c.pressure, i))
            } else {
                (f.to_string(), None)
            }
        }
    };
    let path = format!("{path}.{key}");
    let at = at.unwrap_or_else(|| span(&c.kind));
    let written = ctx.src.text.get(at.clone()).unwrap_or("").trim();
    let msg = format!("{key} = {written} is not allowed; allowed: {}", e.allowed);
    ctx.err(ErrorKind::Invalid, At::span(at, path), msg)
}

/// A threshold in a custom phase: a pressure, or the name of a controller threshold.
fn threshold(ctx: &Ctx, v: &S<Q>, path: &str, th: &Thresholds, difference: bool) -> R<f64> {
    if let Q::Text(t) = v.get_ref() {
        match t.trim() {
            "p_high" => return Ok(th.p_high_pa),
            "p_low" => return Ok(th.p_low_pa),
            "dp" => return Ok(th.dp_recirc_pa),
            "dp_buffer_stall" => return Ok(th.dp_buffer_stall_pa),
            _ => {}
        }
    }
    if difference {
        ctx.si(v, Dimension::PressureDifference, path)
    } else {
        ctx.p_abs(v, path)
    }
}

fn conditions(
    ctx: &Ctx,
    list: &S<Vec<RawCondition>>,
    path: &str,
    node_names: &[&str],
    th: &Thresholds,
) -> R<Vec<Condition>> {
    if list.get_ref().is_empty() {
        return Err(ctx.invalid(
            list,
            path,
            "`until` needs at least one condition, or the step could never end",
        ));
    }
    let mut out = Vec::new();
    for (i, c) in list.get_ref().iter().enumerate() {
        let cp = format!("{path}[{i}]");
        let node = ctx.lookup(&c.node, node_names, "node", &format!("{cp}.node"))?;
        let cond = match (&c.minus, &c.at_least, &c.at_most) {
            (None, Some(a), None) => Condition::AtLeast {
                node,
                p_pa: threshold(ctx, a, &format!("{cp}.at_least"), th, false)?,
            },
            (None, None, Some(a)) => Condition::AtMost {
                node,
                p_pa: threshold(ctx, a, &format!("{cp}.at_most"), th, false)?,
            },
            (Some(b), None, Some(a)) => Condition::DiffAtMost {
                a: node,
                b: ctx.lookup(b, node_names, "node", &format!("{cp}.minus"))?,
                dp_pa: threshold(ctx, a, &format!("{cp}.at_most"), th, true)?,
            },
            _ => {
                return Err(ctx.err(ErrorKind::Invalid, At::span(span(&c.node), cp), "a condition is { node, at_least } or { node, at_most } or { node, minus, at_most } (p(node) − p(minus) ≤ at_most)"));
            }
        };
        out.push(cond);
    }
    Ok(out)
}

fn controller(
    ctx: &Ctx,
    rc: Option<&RawController>,
    network: &Network,
    passage_names: &[&str],
    node_names: &[&str],
    tank: usize,
) -> R<ControllerSpec> {
    let atm = ctx.air.p_atm_pa;
    let mut th = Thresholds {
        p_high_pa: atm + 75e3,
        p_low_pa: atm + 10e3,
        dp_recirc_pa: 10e3,
        dp_buffer_stall_pa: DEFAULT_BUFFER_STALL_PA,
        p_atm_pa: atm,
    };
    let mut mechanism = Mechanism::Dido;
    let mut pump = (!network.pumps.is_empty()).then(|| PumpHysteresis::paper_default(tank));
    let mut stall = StallConfig::default();
    let mut phases = None;
    let Some(c) = rc else {
        return Ok(ControllerSpec {
            mechanism,
            thresholds: th,
            pump,
            stall,
            phases,
        });
    };
    if let Some(m) = &c.mechanism {
        mechanism = m.get_ref().parse().map_err(|e: airloop_control::UnknownMechanism| {
            ctx.invalid(
                m,
                "controller.mechanism",
                format!(
                    "{e}{}",
                    suggestion(m.get_ref(), Mechanism::ALL.iter().map(|m| m.as_str()))
                ),
            )
        })?;
    }
    if let Some(p) = &c.p_high {
        th.p_high_pa = ctx.p_abs(p, "controller.p_high")?;
    }
    if let Some(p) = &c.p_low {
        th.p_low_pa = ctx.p_abs(p, "controller.p_low")?;
    }
    if let Some(v) = &c.dp {
        th.dp_recirc_pa = ctx.si(v, Dimension::PressureDifference, "controller.dp")?;
    }
    if let Some(v) = &c.dp_buffer_stall {
        th.dp_buffer_stall_pa = ctx.si(v, Dimension::PressureDifference, "controller.dp_buffer_stall")?;
    }
    // The one threshold check (control's), for the file's mechanism and for the mechanisms
    // whose thresholds the file writes: a `dp` written is meant for IEAR.
    let mut checked = vec![mechanism];
    if c.dp.is_some() {
        checked.push(Mechanism::Iear);
    }
    if c.dp_buffer_stall.is_some() {
        checked.push(Mechanism::Eear);
    }
    for m in checked {
        th.validate(m).map_err(|e| threshold_error(ctx, c, &e))?;
    }
    let pump_on = c.pump.as_ref().is_none_or(|p| *p.get_ref());
    if !pump_on {
        pump = None;
    } else if !network.pumps.is_empty() || c.p_tank_low.is_some() || c.p_tank_high.is_some() {
        let low = c
            .p_tank_low
            .as_ref()
            .map(|p| ctx.p_abs(p, "controller.p_tank_low"))
            .transpose()?
            .unwrap_or(atm + 120e3);
        let high = c
            .p_tank_high
            .as_ref()
            .map(|p| ctx.p_abs(p, "controller.p_tank_high"))
            .transpose()?
            .unwrap_or(atm + 125e3);
        pump = Some(PumpHysteresis::new(tank, low, high).map_err(|e| {
            // The field at fault: the one the rule names, else (order) the one written.
            let (field, at) = match &e {
                airloop_control::ControlError::BadParameter {
                    field: "p_tank_high", ..
                } => ("p_tank_high", c.p_tank_high.as_ref()),
                airloop_control::ControlError::BadParameter { .. } => ("p_tank_low", c.p_tank_low.as_ref()),
                _ => match (&c.p_tank_low, &c.p_tank_high) {
                    (Some(l), _) => ("p_tank_low", Some(l)),
                    (None, h) => ("p_tank_high", h.as_ref()),
                },
            };
            let path = format!("controller.{field}");
            match at {
                Some(s) => ctx.err(ErrorKind::Invalid, At::span(span(s), path), e.to_string()),
                None => ctx.err(ErrorKind::Invalid, At::path(path), e.to_string()),
            }
        })?);
    }
    if let Some(s) = &c.stall {
        if s.enabled == Some(false) {
            stall = StallConfig::disabled();
        }
        let time_or_off = |v: &S<Q>, field: &str| -> R<f64> {
            if let Q::Text(t) = v.get_ref()
                && matches!(t.trim(), "off" | "inf" | "none")
            {
                return Ok(f64::INFINITY);
            }
            ctx.positive_si(v, Dimension::Time, &format!("controller.stall.{field}"))
        };
        if let Some(v) = &s.window {
            stall.window_s = time_or_off(v, "window")?;
        }
        if let Some(v) = &s.phase_timeout {
            stall.phase_timeout_s = time_or_off(v, "phase_timeout")?;
        }
        if let Some(v) = &s.min_progress {
            stall.min_progress_pa = ctx.si(v, Dimension::PressureDifference, "controller.stall.min_progress")?;
        }
        stall
            .validate()
            .map_err(|e| ctx.err(ErrorKind::Invalid, At::path("controller.stall"), e.to_string()))?;
    }
    if !c.phase.is_empty() {
        let valve_of = |name: &Name, path: &str| -> R<usize> {
            let k = ctx.lookup(name, passage_names, "passage", path)?;
            network.passages[k]
                .valve
                .ok_or_else(|| ctx.invalid(name, path, format!("passage `{}` has no valve to open", name.get_ref())))
        };
        let mut list = Vec::new();
        for (i, ph) in c.phase.iter().enumerate() {
            let path = format!("controller.phase[{i}]");
            let mut actions = Vec::new();
            for (j, a) in ph.actions.get_ref().iter().enumerate() {
                let ap = format!("{path}.actions[{j}]");
                let steps = match (&a.open, &a.until, &a.steps) {
                    (Some(o), Some(u), None) => vec![Step::new(
                        valve_of(o, &format!("{ap}.open"))?,
                        conditions(ctx, u, &format!("{ap}.until"), node_names, &th)?,
                    )],
                    (None, None, Some(steps)) => {
                        let mut out = Vec::new();
                        for (k, s) in steps.iter().enumerate() {
                            let sp = format!("{ap}.steps[{k}]");
                            out.push(Step::new(
                                valve_of(&s.open, &format!("{sp}.open"))?,
                                conditions(ctx, &s.until, &format!("{sp}.until"), node_names, &th)?,
                            ));
                        }
                        out
                    }
                    _ => {
                        return Err(ctx.err(
                            ErrorKind::Invalid,
                            At::path(ap),
                            "an action is { open = PASSAGE, until = [conditions] } or { steps = [ {open, until}, … ] }",
                        ));
                    }
                };
                actions.push(Action::chain(steps));
            }
            list.push(Phase::new(
                ph.label.clone().unwrap_or_else(|| format!("phase {i}")),
                actions,
            ));
        }
        PhaseController::new(list.clone(), network.nodes.len(), network.valves.len()).map_err(|e| {
            let at = match e {
                airloop_control::ControlError::EmptyPhase { phase } => At::span(
                    span(&c.phase[phase].actions),
                    format!("controller.phase[{phase}].actions"),
                ),
                _ => At::path("controller.phase"),
            };
            let msg = match e {
                airloop_control::ControlError::EmptyPhase { phase } => format!(
                    "phase `{}` has no action; allowed: at least one action {{ open = PASSAGE, until = [conditions] }} \
                     (a phase without one ends at once, so its cycles would take no time)",
                    list[phase].label
                ),
                _ => e.to_string(),
            };
            ctx.err(ErrorKind::Controller, at, msg)
        })?;
        phases = Some(list);
    }
    Ok(ControllerSpec {
        mechanism,
        thresholds: th,
        pump,
        stall,
        phases,
    })
}

/// A threshold error of control's check, pointed at the `[controller]` value at fault (or
/// the one written that makes it so: `p_low` above a default `p_high`), in gauge kPa.
fn threshold_error(ctx: &Ctx, c: &RawController, e: &airloop_control::ControlError) -> ConfigError {
    use airloop_control::{ControlError, ThresholdField as F, ThresholdRule as Rule};
    let ControlError::BadThreshold { field, value_pa, rule } = *e else {
        return ctx.err(ErrorKind::Invalid, At::path("controller"), e.to_string());
    };
    let value = |f: F| match f {
        F::PHigh => c.p_high.as_ref(),
        F::PLow => c.p_low.as_ref(),
        F::Dp => c.dp.as_ref(),
        F::DpBufferStall => c.dp_buffer_stall.as_ref(),
        F::PAtm => None,
    };
    let (key, at) = match (field, value(field)) {
        (_, Some(v)) => (field.key(), Some(v)),
        (F::PLow, None) => ("p_high", value(F::PHigh)),
        (f, None) => (f.key(), None),
    };
    let atm = ctx.air.p_atm_pa;
    let gauge = |p: f64| kpa(p - atm);
    let written = at.map_or_else(|| "the default".to_string(), text_of);
    let name = field.key();
    let msg = match rule {
        Rule::Positive => format!("{name} = {written} is not allowed; it must be a finite number > 0"),
        Rule::AboveAtmosphere { .. } => {
            format!("{name} = {written} is not allowed; it must be above atmosphere, or venting could never reach it")
        }
        Rule::BelowHigh { p_high_pa } => format!(
            "{name} = {} kPa must be below p_high = {} kPa (gauge), or a chamber could never be both filled and vented",
            gauge(value_pa),
            gauge(p_high_pa)
        ),
        Rule::BelowSpan { span_pa } => format!(
            "{name} = {written} is not allowed; it must be below p_high − p_low = {} kPa: recirculation starts \
             from that difference, so it would end at once and IEAR would run as DIDO",
            kpa(span_pa)
        ),
    };
    match at {
        Some(v) => ctx.err(ErrorKind::Invalid, At::span(span(v), format!("controller.{key}")), msg),
        None => ctx.err(ErrorKind::Invalid, At::path("controller"), msg),
    }
}

/// kPa with one decimal, or engineering form when that would be long (`1.0e297`).
fn kpa(pa: f64) -> String {
    let k = pa / 1e3;
    if k.is_finite() && k.abs() < 1e7 {
        format!("{k:.1}")
    } else {
        airloop_control::Num(k).to_string()
    }
}

fn simulation(ctx: &Ctx, s: Option<&RawSimulation>) -> R<Options> {
    let mut o = Options::default();
    let Some(s) = s else { return Ok(o) };
    if let Some(d) = &s.duration {
        o.duration_s = ctx.positive_si(d, Dimension::Time, "simulation.duration")?;
    }
    let rate = s
        .sample_rate
        .as_ref()
        .map(|r| ctx.positive_si(r, Dimension::Frequency, "simulation.sample_rate"))
        .transpose()?;
    match s.mode.as_ref().map(|m| (m, m.get_ref().as_str())) {
        None | Some((_, "sampled")) => {
            o.mode = Mode::Sampled {
                rate_hz: rate.unwrap_or(1000.0),
            }
        }
        Some((m, "events" | "event_located")) => {
            if let Some(r) = &s.sample_rate {
                return Err(ctx.invalid(
                    r,
                    "simulation.sample_rate",
                    "sample_rate applies to mode = \"sampled\" only",
                ));
            }
            let _ = m;
            o.mode = Mode::EventLocated;
        }
        Some((m, other)) => {
            return Err(ctx.invalid(
                m,
                "simulation.mode",
                format!(
                    "unknown mode `{other}`{}; expected sampled or events",
                    suggestion(other, ["sampled", "events"])
                ),
            ));
        }
    }
    if let Some(r) = &s.record_rate {
        o.record_hz = match r.get_ref() {
            Q::Text(t) if matches!(t.trim(), "none" | "off") => None,
            _ => Some(ctx.positive_si(r, Dimension::Frequency, "simulation.record_rate")?),
        };
    }
    if s.record == Some(false) {
        o.record_hz = None;
    }
    if let Some(r) = &s.record_from {
        o.record_from_s = ctx.si(r, Dimension::Time, "simulation.record_from")?;
    }
    let step = s
        .step
        .as_ref()
        .map(|h| ctx.positive_si(h, Dimension::Time, "simulation.step"))
        .transpose()?;
    if let Some(i) = &s.integrator {
        o.integrator = match i.get_ref().as_str() {
            "dopri5" => IntegratorKind::Dopri5,
            "bs23" => IntegratorKind::Bs23,
            "rk4" | "rk4_fixed" => IntegratorKind::Rk4Fixed {
                h_s: step.unwrap_or(1e-3),
            },
            other => {
                return Err(ctx.invalid(
                    i,
                    "simulation.integrator",
                    format!(
                        "unknown integrator `{other}`{}; expected dopri5, bs23 or rk4",
                        suggestion(other, ["dopri5", "bs23", "rk4"])
                    ),
                ));
            }
        };
    }
    if let (Some(h), false) = (&s.step, matches!(o.integrator, IntegratorKind::Rk4Fixed { .. })) {
        return Err(ctx.invalid(
            h,
            "simulation.step",
            "a fixed step applies to integrator = \"rk4\" only",
        ));
    }
    if let Some(r) = &s.rtol {
        o.tolerances.rtol = *r.get_ref();
    }
    if let Some(a) = &s.atol {
        o.atol_pa = ctx.si(a, Dimension::PressureDifference, "simulation.atol")?;
    }
    if let Some(h) = &s.h_max {
        o.tolerances.h_max_s = ctx.positive_si(h, Dimension::Time, "simulation.h_max")?;
    }
    if let Some(h) = &s.h_min {
        o.tolerances.h_min_s = ctx.positive_si(h, Dimension::Time, "simulation.h_min")?;
    }
    if let Some(k) = s.keep_cycle_times {
        o.keep_cycle_times = k;
    }
    o.validate()
        .map_err(|e| ctx.err(ErrorKind::Invalid, At::path("simulation"), e.to_string()))?;
    Ok(o)
}
