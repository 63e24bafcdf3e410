//! `[valve_type.NAME]`: valve timing (S40/S41) and electric power.

use super::*;

pub(super) fn valve_types<'r>(ctx: &Ctx, raw: &'r RawSystem) -> R<Vec<(&'r str, ValveTiming, f64)>> {
    let mut valve_types: Vec<(&str, ValveTiming, f64)> = Vec::new();
    for (name, v) in &raw.valve_type {
        let path = format!("valve_type.{name}");
        let (timing, power) = valve_type(ctx, v, &path)?;
        valve_types.push((name, timing, power));
    }
    Ok(valve_types)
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
            tau_on_s: ctx.plausible_si(
                ctx.req(&v.tau_on, path, "tau_on", why)?,
                Dimension::Time,
                &format!("{path}.tau_on"),
                &plausible::TIME_CONSTANT_S,
            )?,
            tau_off_s: ctx.plausible_si(
                ctx.req(&v.tau_off, path, "tau_off", why)?,
                Dimension::Time,
                &format!("{path}.tau_off"),
                &plausible::TIME_CONSTANT_S,
            )?,
        }
    };
    let p = ctx.req(
        &v.power,
        path,
        "power",
        " (the electric power of an energized valve, e.g. \"2 W\")",
    )?;
    let power = ctx.plausible_si(p, Dimension::Power, &format!("{path}.power"), &plausible::POWER_W)?;
    Ok((timing, power))
}
