//! `[simulation]`: duration, control mode, recording and integrator.

use airloop_engine::{LimitExceeded, SimError};

use super::*;

pub(super) fn simulation(ctx: &Ctx, s: Option<&RawSimulation>) -> R<Options> {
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
        let v = *r.get_ref();
        if !(v > 0.0 && v < 1.0) {
            return Err(ctx.invalid(r, "simulation.rtol", format!("rtol = {}: must lie in (0, 1)", Num(v))));
        }
        o.tolerances.rtol = v;
    }
    if let Some(a) = &s.atol {
        o.atol_pa = ctx.positive_si(a, Dimension::PressureDifference, "simulation.atol")?;
    }
    if let Some(h) = &s.h_max {
        o.tolerances.h_max_s = ctx.positive_si(h, Dimension::Time, "simulation.h_max")?;
    }
    if let Some(h) = &s.h_min {
        o.tolerances.h_min_s = ctx.positive_si(h, Dimension::Time, "simulation.h_min")?;
    }
    if o.tolerances.h_min_s >= o.tolerances.h_max_s {
        // Named by the key the file wrote (both, or the one it changed from its default).
        let (key, v) = match (&s.h_min, &s.h_max) {
            (Some(h), _) => ("h_min", h),
            (None, Some(h)) => ("h_max", h),
            // The defaults are ordered; should they ever not be, say so rather than panic.
            (None, None) => {
                return Err(ctx.err(
                    ErrorKind::Invalid,
                    At::path("simulation"),
                    "the default h_min is not below the default h_max",
                ));
            }
        };
        return Err(ctx.invalid(
            v,
            &format!("simulation.{key}"),
            format!(
                "h_min = {} s must be below h_max = {} s",
                Num(o.tolerances.h_min_s),
                Num(o.tolerances.h_max_s)
            ),
        ));
    }
    if let Some(k) = s.keep_cycle_times {
        o.keep_cycle_times = k;
    }
    // The work limits a file may raise, so that a system meant to be this large loads: the
    // check below holds the file's own settings to them.
    let positive = |v: &S<f64>, key: &str, count: bool| -> R<f64> {
        let x = *v.get_ref();
        let ok = x.is_finite() && x >= 1.0 && (!count || (x.fract() == 0.0 && x <= 1e18));
        if ok {
            Ok(x)
        } else {
            let allowed = if count {
                "a whole number ≥ 1 (at most 1e18)"
            } else {
                "a number ≥ 1"
            };
            Err(ctx.invalid(
                v,
                &format!("simulation.{key}"),
                format!("{key} = {}: must be {allowed}", Num(x)),
            ))
        }
    };
    if let Some(v) = &s.max_steps_per_s {
        o.limits.max_steps_per_s = positive(v, "max_steps_per_s", false)?;
    }
    if let Some(v) = &s.max_control_samples {
        o.limits.max_control_samples = positive(v, "max_control_samples", true)? as u64;
    }
    if let Some(v) = &s.max_trace_samples {
        o.limits.max_record_samples = positive(v, "max_trace_samples", true)? as u64;
    }
    o.validate().map_err(|e| match &e {
        SimError::Limit(l) => match limit_key(s, &o, l) {
            // The value as written first: the engine's message has it in SI.
            Some((key, v)) => ctx.invalid(
                v,
                &format!("simulation.{key}"),
                format!(
                    "{key} = {}: {e} (in this file: simulation.{})",
                    text_of(v),
                    file_key(l.field)
                ),
            ),
            None => ctx.err(ErrorKind::Invalid, At::path("simulation"), e.to_string()),
        },
        _ => ctx.err(ErrorKind::Invalid, At::path("simulation"), e.to_string()),
    })?;
    Ok(o)
}

/// The `[simulation]` key that raises the engine's limit `field`.
fn file_key(field: &str) -> &'static str {
    match field {
        "limits.max_steps_per_s" => "max_steps_per_s",
        "limits.max_control_samples" => "max_control_samples",
        _ => "max_trace_samples",
    }
}

/// The `[simulation]` key written that makes the run exceed the engine's limit `l` (by the
/// limit's field, which names what it bounds), and its value; `None` if only defaults do.
fn limit_key<'s>(s: &'s RawSimulation, o: &Options, l: &LimitExceeded) -> Option<(&'static str, &'s S<Q>)> {
    let written =
        |keys: &[(&'static str, &'s Option<S<Q>>)]| keys.iter().find_map(|(k, v)| v.as_ref().map(|v| (*k, v)));
    match l.field {
        "limits.max_steps_per_s" if matches!(o.integrator, IntegratorKind::Rk4Fixed { .. }) && s.step.is_some() => {
            written(&[("step", &s.step), ("sample_rate", &s.sample_rate)])
        }
        "limits.max_steps_per_s" => written(&[("sample_rate", &s.sample_rate), ("step", &s.step)]),
        "limits.max_control_samples" => written(&[("sample_rate", &s.sample_rate), ("duration", &s.duration)]),
        "limits.max_record_samples" => written(&[
            ("record_rate", &s.record_rate),
            ("duration", &s.duration),
            ("record_from", &s.record_from),
        ]),
        _ => None,
    }
}
