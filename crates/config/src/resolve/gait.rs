//! `[gait]`: the stride of a walking robot (docs/model.md §9, grouped actuators).

use super::*;
use crate::system::GaitSpec;

/// The paper's walk (main text: the quadruped walks 900 mm), m.
const DEFAULT_DISTANCE_M: f64 = 0.9;

pub(super) fn gait(ctx: &Ctx, g: Option<&RawGait>) -> R<Option<GaitSpec>> {
    let Some(g) = g else { return Ok(None) };
    let stride = ctx.req(
        &g.stride,
        "gait",
        "stride",
        " (the distance covered per step, e.g. \"100 mm\")",
    )?;
    let stride_m = finite_length(ctx, stride, "gait.stride")?;
    let distance_m = match &g.distance {
        Some(d) => finite_length(ctx, d, "gait.distance")?,
        None => DEFAULT_DISTANCE_M,
    };
    Ok(Some(GaitSpec { stride_m, distance_m }))
}

/// A length > 0 and finite (`"1e400 mm"` reads as infinity).
fn finite_length(ctx: &Ctx, v: &S<Q>, path: &str) -> R<f64> {
    let x = ctx.positive_si(v, Dimension::Length, path)?;
    if x.is_finite() {
        Ok(x)
    } else {
        Err(ctx.invalid(v, path, format!("{} = {} must be finite", text_of(v), Num(x))))
    }
}
