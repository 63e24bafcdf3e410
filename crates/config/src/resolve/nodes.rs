//! `[[node]]`: tanks, buffers, rigid volumes and chambers, and the ports passages and pumps
//! name (a node, or `atmosphere`).

use super::*;

pub(super) fn nodes(ctx: &Ctx, raw: &RawSystem) -> R<Vec<Node>> {
    unique(ctx, raw.node.iter().map(|n| &n.name), "node", "node")?;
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
                    volume_m3: ctx.plausible_si(
                        v,
                        Dimension::Volume,
                        &format!("{path}.volume"),
                        &plausible::VOLUME_M3,
                    )?,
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
            Some(p) => ctx.p_abs(p, &format!("{path}.initial_pressure"))?,
            None => ctx.air.p_atm_pa,
        };
        nodes.push(Node {
            name: n.name.get_ref().clone(),
            kind,
            p0_abs_pa: p0,
        });
    }
    Ok(nodes)
}

/// The port `name` refers to: a node, or the reserved `atmosphere`.
pub(super) fn port(ctx: &Ctx, node_names: &[&str], name: &Name, path: &str) -> R<Port> {
    if name.get_ref() == "atmosphere" {
        return Ok(Port::Atmosphere);
    }
    let mut with_atm = node_names.to_vec();
    with_atm.push("atmosphere");
    ctx.lookup(name, &with_atm, "node", path).map(Port::Node)
}
