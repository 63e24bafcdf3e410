//! `[[actuator]]`: which chambers an actuator has and its volume model.

use super::*;

pub(super) fn actuators(ctx: &Ctx, raw: &RawSystem, node_names: &[&str], nodes: &[Node]) -> R<Vec<Actuator>> {
    unique(ctx, raw.actuator.iter().map(|a| &a.name), "actuator", "actuator")?;
    let mut actuators = Vec::new();
    for (i, a) in raw.actuator.iter().enumerate() {
        actuators.push(actuator(ctx, a, &format!("actuator[{i}]"), node_names, nodes)?);
    }

    Ok(actuators)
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
        let r = ctx.plausible_si(
            ctx.req(&a.r, path, "r", why)?,
            Dimension::Length,
            &format!("{path}.r"),
            &plausible::LENGTH_M,
        )?;
        let s = ctx.plausible_si(
            ctx.req(&a.s, path, "s", why)?,
            Dimension::Length,
            &format!("{path}.s"),
            &plausible::LENGTH_M,
        )?;
        let l = ctx.plausible_si(
            ctx.req(&a.l, path, "L", why)?,
            Dimension::Length,
            &format!("{path}.L"),
            &plausible::LENGTH_M,
        )?;
        let k = ctx.plausible_si(
            ctx.req(&a.k, path, "k", why)?,
            Dimension::Stiffness,
            &format!("{path}.k"),
            &plausible::STIFFNESS_N_PER_M,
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
                v0.push(ctx.plausible_si(q, Dimension::Volume, &format!("{path}.v0[{j}]"), &plausible::VOLUME_M3)?);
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
                    let cp = format!("{path}.compliance[{r}][{j}]");
                    let x = ctx.si(q, Dimension::Compliance, &cp)?;
                    // Cross terms may be negative; the size of any entry is bounded.
                    ctx.in_range(q, &cp, x.abs(), &plausible::COMPLIANCE_M3_PER_PA, "m³/Pa, in size")?;
                    c.push(x);
                }
            }
            let lin = LinearCompliance {
                v0_m3: v0,
                compliance_m3_per_pa: c,
            };
            if let Some(bad) = lin.not_spd() {
                let (r, j) = match bad {
                    NotSpd::Asymmetric { row, col } => (row, col),
                    NotSpd::NotPositive { diagonal } => (diagonal, diagonal),
                };
                let q = &cm.get_ref()[r][j];
                let mirror = &cm.get_ref()[j][r];
                return Err(ctx.invalid(
                    q,
                    &format!("{path}.compliance[{r}][{j}]"),
                    format!(
                        "compliance[{r}][{j}] = {} (compliance[{j}][{r}] = {}): {bad}",
                        text_of(q),
                        text_of(mirror)
                    ),
                ));
            }
            VolumeModel::Linear(lin)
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
