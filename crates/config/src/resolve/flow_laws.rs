//! `[flow_law.NAME]`: ISO 6358, the quartic S38 and tabulated flow functions.

use super::*;

pub(super) fn flow_laws<'r>(ctx: &Ctx, raw: &'r RawSystem) -> R<Vec<(&'r str, FlowLaw)>> {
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
        laws.push((name, flow_law(ctx, l, &path)?));
    }
    Ok(laws)
}

pub(super) fn unit_factor(ctx: &Ctx, unit: &Option<S<String>>, path: &str, allowed: &[(&str, f64)]) -> R<f64> {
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
            let c = ctx.plausible_si(
                ctx.req(&l.c, path, "C", " (the sonic conductance, e.g. \"0.15 dm3/(s*bar)\")")?,
                Dimension::SonicConductance,
                &format!("{path}.C"),
                &plausible::SONIC_CONDUCTANCE_M3_PER_S_PA,
            )?;
            let b = ctx.req(&l.b, path, "b", " (the critical pressure ratio)")?;
            if !(0.0..1.0).contains(b.get_ref()) {
                return Err(ctx.invalid(
                    b,
                    &format!("{path}.b"),
                    format!(
                        "b = {} is not allowed; the critical pressure ratio must lie in [0, 1)",
                        Num(*b.get_ref())
                    ),
                ));
            }
            let mut law = Iso6358::new(c, *b.get_ref());
            if let Some(m) = &l.m {
                if !(m.get_ref().is_finite() && *m.get_ref() > 0.0) {
                    return Err(ctx.invalid(
                        m,
                        &format!("{path}.m"),
                        format!(
                            "m = {} is not allowed; the subsonic exponent must be > 0",
                            Num(*m.get_ref())
                        ),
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
                            Num(*r.get_ref()),
                            Num(law.b)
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
