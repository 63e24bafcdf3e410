//! `[pump]` / `[[pump]]`: flow and power curves (S35, S36) and where the pump draws from and
//! fills.

use super::flow_laws::unit_factor;
use super::nodes::port;
use super::*;

pub(super) fn pumps(ctx: &Ctx, raw: &RawSystem, node_names: &[&str]) -> R<Vec<Pump>> {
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
            Some(n) => port(ctx, node_names, n, &format!("{path}.inlet"))?,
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
            Some(o) => match port(ctx, node_names, o, &format!("{path}.outlet"))? {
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
        let flow = curve(ctx, &p.flow, &format!("{path}.flow"), CurveOf::Flow)?;
        let pw = ctx.req(&p.power, &path, "power", " (the pump's electric power curve)")?;
        let power = curve(ctx, pw, &format!("{path}.power"), CurveOf::Power)?;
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
                ctx,
                pw,
                &format!("{path}.power"),
                &InvalidValue::new(rest, e.value, e.allowed),
            ),
            Some((_, rest)) => curve_error(
                ctx,
                &p.flow,
                &format!("{path}.flow"),
                &InvalidValue::new(rest, e.value, e.allowed),
            ),
            None => ctx.err(ErrorKind::Invalid, At::path(path.clone()), e.to_string()),
        })?;
        pumps.push(pump);
    }

    Ok(pumps)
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
            let free = ctx.plausible_si(
                ctx.req(
                    &c.free_flow,
                    path,
                    "free_flow",
                    " (flow against atmosphere, e.g. \"3 L/min\")",
                )?,
                Dimension::Flow,
                &format!("{path}.free_flow"),
                &plausible::PUMP_FLOW_KG_S,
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
            let p0 = ctx.plausible_si(
                ctx.req(
                    &c.at_zero,
                    path,
                    "at_zero",
                    " (the power against atmosphere, e.g. \"6 W\")",
                )?,
                Dimension::Power,
                &format!("{path}.at_zero"),
                &plausible::POWER_W,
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
