//! From the file as written ([`crate::raw`]) to the resolved [`System`]: units to SI, names
//! to indices, defaults filled in, every parameter checked with a message that points at it.

use std::ops::Range;

use airloop_control::{
    Action, ChamberPorts, Condition, DEFAULT_BUFFER_STALL_PA, Layout, Link, Mechanism, Phase, PhaseController,
    PumpHysteresis, StallConfig, Step, Thresholds,
};
use airloop_engine::sim::{IntegratorKind, Mode, Options};
use airloop_model::flow::{Iso6358, QUARTIC_TERMS, Quartic, TabulatedPsi};
use airloop_model::plausible::{self, Plausible};
use airloop_model::pump::InvalidValue;
use airloop_model::volume::{Bundle, DoubleBellows, LinearCompliance, NotSpd, Tabulated};
use airloop_model::{
    Actuator, Air, Curve, FlowLaw, InletModel, Network, Node, NodeKind, Passage, Port, Pump, Reverse, Valve,
    ValveTiming, VolumeModel,
};

use airloop_control::Num;

use crate::error::{At, ConfigError, ErrorKind, Source, suggestion};
use crate::raw::*;
use crate::system::{ControllerSpec, System};
use crate::units::{self, Dimension};

mod actuators;
mod controller;
mod flow_laws;
mod gait;
mod layout;
mod nodes;
mod passages;
mod pump;
mod simulation;
mod valves;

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
                    "{} has no unit; write the {} as a string with one of: {}",
                    Num(*x),
                    dim.name(),
                    dim.accepted()
                ),
            )),
        }
    }

    fn si(&self, v: &S<Q>, dim: Dimension, path: &str) -> R<f64> {
        self.reading(v, dim, path).map(|r| r.si)
    }

    /// An absolute pressure, Pa, inside [`plausible::PRESSURE_ABS_PA`]: a gauge pressure
    /// below −p_atm is refused here, with the value as written.
    fn p_abs(&self, v: &S<Q>, path: &str) -> R<f64> {
        let r = self.reading(v, Dimension::Pressure, path)?;
        let p = if r.absolute { r.si } else { self.air.p_atm_pa + r.si };
        self.in_range(v, path, p, &plausible::PRESSURE_ABS_PA, "Pa absolute")
    }

    /// A quantity of `dim` inside its plausibility range (docs: SCHEMA.md).
    fn plausible_si(&self, v: &S<Q>, dim: Dimension, path: &str, range: &Plausible) -> R<f64> {
        let x = self.si(v, dim, path)?;
        self.in_range(v, path, x, range, range.unit)
    }

    /// `x` (read from `v`, in `unit`) checked against `range`; the error shows the value as
    /// written, its SI value and the range.
    fn in_range(&self, v: &S<Q>, path: &str, x: f64, range: &Plausible, unit: &str) -> R<f64> {
        range.check(path, x).map_err(|e| {
            let key = path.rsplit('.').next().unwrap_or(path);
            self.invalid(
                v,
                path,
                format!(
                    "{key} = {} ({} {unit}) is not allowed; it must be {}",
                    text_of(v),
                    Num(four_digits(x)),
                    e.allowed
                ),
            )
        })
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
            Err(self.invalid(v, path, format!("{} = {} must be > 0", text_of(v), Num(x))))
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

/// `x` to four significant digits: the SI value beside the one written is a guide, and a
/// converted `"1e300 L/min"` would show seventeen (2.0068638606243592e295 kg/s).
fn four_digits(x: f64) -> f64 {
    format!("{x:.3e}").parse().unwrap_or(x)
}

fn text_of(v: &S<Q>) -> String {
    match v.get_ref() {
        Q::Text(t) => format!("{t:?}"),
        Q::Num(x) => Num(*x).to_string(),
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

/// The context of a file: its text for spans, and its `[air]` (the atmosphere every gauge
/// pressure is read against).
fn context<'a>(raw: &RawSystem, text: &'a str, file: &'a str) -> R<Ctx<'a>> {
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
                    Num(air.p_atm_pa),
                    Num(air.t_k),
                    Num(air.r_s)
                ),
            ));
        }
        ctx.rho_n = ctx.air.rho_normal();
    }
    Ok(ctx)
}

pub(crate) fn resolve(raw: &RawSystem, text: &str, file: &str) -> R<System> {
    let ctx = context(raw, text, file)?;
    let ctx = &ctx;
    let nodes = nodes::nodes(ctx, raw)?;
    let node_names: Vec<&str> = raw.node.iter().map(|n| n.name.get_ref().as_str()).collect();
    let actuators = actuators::actuators(ctx, raw, &node_names, &nodes)?;
    let laws = flow_laws::flow_laws(ctx, raw)?;
    let valve_types = valves::valve_types(ctx, raw)?;
    let (passages, valves) = passages::passages(ctx, raw, &node_names, &laws, &valve_types)?;
    let passage_names: Vec<&str> = raw.passage.iter().map(|p| p.name.get_ref().as_str()).collect();
    let pumps = pump::pumps(ctx, raw, &node_names)?;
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
            Element::Pump(_) if raw.pump.as_ref().map_or(0, |p| p.0.len()) == 1 => At::path("pump"),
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

    let layout = layout::layout(ctx, raw, &network, &node_names, &passage_names)?;
    let rc = raw.controller.as_ref();
    let controller = controller::controller(ctx, rc, &network, &passage_names, &node_names, layout.tank)?;
    let simulation = simulation::simulation(ctx, raw.simulation.as_ref())?;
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
        gait: gait::gait(ctx, raw.gait.as_ref())?,
    };
    if let crate::Program::Template(m) = system.default_program()
        && let Err(e) = m.phases(&system.layout, &system.controller.thresholds)
    {
        return Err(template_error(ctx, raw, &system, m, &e));
    }
    // The default program must build: a file that cannot run is an error now, not later.
    system
        .controller(system.default_program(), &system.controller.thresholds)
        .map_err(|e| ConfigError {
            file: file.to_string(),
            ..e
        })?;
    Ok(system)
}

/// A template that does not fit the layout, pointed at the file's item (the group entry, the
/// chamber) and in its names.
fn template_error(
    ctx: &Ctx,
    raw: &RawSystem,
    system: &System,
    m: Mechanism,
    e: &airloop_control::ControlError,
) -> ConfigError {
    use airloop_control::ControlError as E;
    let groups = raw.groups.as_deref().unwrap_or_default();
    let entry = |g: usize, c: usize| {
        let sensor = system.network.nodes[system.layout.chambers[c].sensor].name.as_str();
        let j = groups.get(g)?.iter().position(|n| n.get_ref() == sensor)?;
        Some(At::span(span(&groups[g][j]), format!("groups[{g}][{j}]")))
    };
    let at = match *e {
        E::ChamberInTwoGroups {
            chamber, second_group, ..
        } => entry(second_group, chamber),
        E::GroupSizeMismatch { group, .. } | E::EmptyGroup { group } => Some(At::path(format!("groups[{group}]"))),
        E::MissingBufferOutlet { chamber } => raw
            .chamber
            .get(chamber)
            .map(|c| At::span(span(&c.sensor), format!("chamber[{chamber}].buffer_outlet"))),
        E::MissingLink { .. } => Some(At::path("link")),
        _ => None,
    };
    // Without `groups` the templates run each chamber as its own group: a layout that needs
    // groups fails for that reason, which the message must say.
    let grouping = matches!(
        e,
        E::MissingLink { .. } | E::TooFewGroups { .. } | E::GroupSizeMismatch { .. }
    );
    let no_groups = grouping && groups.is_empty() && system.layout.chambers.len() > 1;
    let at = if no_groups && raw.groups.is_some() {
        Some(At::path("groups"))
    } else {
        at
    };
    let because = if no_groups {
        format!(
            " (`groups` is {}, so each of the {} chambers is its own group, in file order)",
            if raw.groups.is_some() { "empty" } else { "not given" },
            system.layout.chambers.len()
        )
    } else {
        String::new()
    };
    let at = at.unwrap_or_else(|| At::path(format!("controller (mechanism {m})")));
    ctx.err(
        ErrorKind::Controller,
        at,
        format!(
            "mechanism {m} cannot run on this layout: {}{because}",
            crate::names::control_message(e, system)
        ),
    )
}
