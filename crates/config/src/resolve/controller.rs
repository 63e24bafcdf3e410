//! `[controller]`: mechanism, working point, pump hysteresis, stall rule and custom phases.

use super::*;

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

pub(super) fn controller(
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
    let pump = (!network.pumps.is_empty()).then(|| PumpHysteresis::paper_default(tank));
    let Some(c) = rc else {
        return Ok(ControllerSpec {
            mechanism,
            thresholds: th,
            pump,
            stall: StallConfig::default(),
            phases: None,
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
    let pump = pump_hysteresis(ctx, c, network, tank, pump)?;
    let stall = match &c.stall {
        Some(s) => stall_rule(ctx, s)?,
        None => StallConfig::default(),
    };
    let phases = (!c.phase.is_empty())
        .then(|| custom_phases(ctx, c, network, passage_names, node_names, &th))
        .transpose()?;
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

/// The pump hysteresis on the tank: the file's `p_tank_low`/`p_tank_high` (absolute), off with
/// `pump = false`, else `default`.
fn pump_hysteresis(
    ctx: &Ctx,
    c: &RawController,
    network: &Network,
    tank: usize,
    default: Option<PumpHysteresis>,
) -> R<Option<PumpHysteresis>> {
    let atm = ctx.air.p_atm_pa;
    let pump_on = c.pump.as_ref().is_none_or(|p| *p.get_ref());
    if !pump_on {
        return Ok(None);
    }
    if !network.pumps.is_empty() || c.p_tank_low.is_some() || c.p_tank_high.is_some() {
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
        return Ok(Some(PumpHysteresis::new(tank, low, high).map_err(|e| {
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
            // As written (gauge or `abs`), not control's absolute Pa.
            let shown =
                |v: Option<&S<Q>>, pa: f64| v.map_or_else(|| format!("{} kPa (the default)", kpa(pa - atm)), text_of);
            let msg = match &e {
                airloop_control::ControlError::PumpThresholdOrder { .. } => format!(
                    "pump hysteresis: p_tank_low = {} must be below p_tank_high = {}",
                    shown(c.p_tank_low.as_ref(), low),
                    shown(c.p_tank_high.as_ref(), high)
                ),
                _ => format!(
                    "{field} = {} is not allowed; {e}",
                    shown(at, if field == "p_tank_low" { low } else { high })
                ),
            };
            match at {
                Some(s) => ctx.err(ErrorKind::Invalid, At::span(span(s), path), msg),
                None => ctx.err(ErrorKind::Invalid, At::path(path), msg),
            }
        })?));
    }
    Ok(default)
}

/// `[controller.stall]`: the "phase cannot complete" rule's thresholds.
fn stall_rule(ctx: &Ctx, s: &RawStall) -> R<StallConfig> {
    let mut stall = StallConfig::default();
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
    Ok(stall)
}

/// `[[controller.phase]]`: a custom phase list, names resolved to valves and nodes, symbolic
/// thresholds (`p_high`, `dp`) to the file's values.
fn custom_phases(
    ctx: &Ctx,
    c: &RawController,
    network: &Network,
    passage_names: &[&str],
    node_names: &[&str],
    th: &Thresholds,
) -> R<Vec<Phase>> {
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
                    conditions(ctx, u, &format!("{ap}.until"), node_names, th)?,
                )],
                (None, None, Some(steps)) => {
                    let mut out = Vec::new();
                    for (k, s) in steps.iter().enumerate() {
                        let sp = format!("{ap}.steps[{k}]");
                        out.push(Step::new(
                            valve_of(&s.open, &format!("{sp}.open"))?,
                            conditions(ctx, &s.until, &format!("{sp}.until"), node_names, th)?,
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
    Ok(list)
}
