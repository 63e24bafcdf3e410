//! `[[chamber]]`, `[[link]]`, `groups` and the controller's tank and buffer: where the
//! mechanism templates find their valves and sensors.

use super::*;

/// The file's items the layout refers to by name.
struct Names<'n> {
    nodes: &'n [&'n str],
    passages: &'n [&'n str],
    /// `[[chamber]]` sensors, in order: a chamber's index in the layout.
    chambers: Vec<&'n str>,
}

pub(super) fn layout(
    ctx: &Ctx,
    raw: &RawSystem,
    network: &Network,
    node_names: &[&str],
    passage_names: &[&str],
) -> R<Layout> {
    let names = Names {
        nodes: node_names,
        passages: passage_names,
        chambers: raw.chamber.iter().map(|c| c.sensor.get_ref().as_str()).collect(),
    };
    let chambers = chambers(ctx, raw, network, &names)?;
    let links = links(ctx, raw, network, &names)?;
    let mut groups = Vec::new();
    for (g, group) in raw.groups.iter().flatten().enumerate() {
        let mut out = Vec::new();
        for (j, c) in group.iter().enumerate() {
            out.push(chamber(ctx, &names, c, &format!("groups[{g}][{j}]"))?);
        }
        groups.push(out);
    }
    let (tank, buffer) = tank_and_buffer(ctx, raw, network, &names)?;
    Ok(Layout {
        chambers,
        links,
        tank,
        buffer,
        groups,
    })
}

/// A `[[chamber]]` by its sensor's name.
fn chamber(ctx: &Ctx, names: &Names, name: &Name, path: &str) -> R<usize> {
    ctx.lookup(name, &names.chambers, "chamber (a [[chamber]] sensor)", path)
}

/// The passage `name` and its valve: the controller can only switch a valved passage.
fn switched(ctx: &Ctx, network: &Network, names: &Names, name: &Name, path: &str) -> R<(usize, usize)> {
    let k = ctx.lookup(name, names.passages, "passage", path)?;
    let valve = network.passages[k].valve.ok_or_else(|| {
        ctx.invalid(
            name,
            path,
            format!(
                "passage `{}` has no valve, so the controller cannot switch it; give it `valve = \"TYPE\"`",
                name.get_ref()
            ),
        )
    })?;
    Ok((k, valve))
}

fn chambers(ctx: &Ctx, raw: &RawSystem, network: &Network, names: &Names) -> R<Vec<ChamberPorts>> {
    let valve = |name: &Name, path: &str| switched(ctx, network, names, name, path).map(|(_, v)| v);
    let mut chambers = Vec::new();
    for (i, c) in raw.chamber.iter().enumerate() {
        let path = format!("chamber[{i}]");
        if let Some(first) = names.chambers[..i].iter().position(|n| *n == c.sensor.get_ref()) {
            return Err(ctx.invalid(
                &c.sensor,
                &format!("{path}.sensor"),
                format!(
                    "chamber `{}` is already listed as chamber[{first}]; each [[chamber]] names a different sensor node",
                    c.sensor.get_ref()
                ),
            ));
        }
        chambers.push(ChamberPorts {
            sensor: ctx.lookup(&c.sensor, names.nodes, "node", &format!("{path}.sensor"))?,
            inlet: valve(&c.inlet, &format!("{path}.inlet"))?,
            outlet: valve(&c.outlet, &format!("{path}.outlet"))?,
            buffer_outlet: c
                .buffer_outlet
                .as_ref()
                .map(|b| valve(b, &format!("{path}.buffer_outlet")))
                .transpose()?,
        });
    }
    Ok(chambers)
}

/// `[[link]]`: recirculation moves air from one chamber into the other, so the link's passage
/// must be the one between exactly those two nodes, in that direction (its forward law).
fn links(ctx: &Ctx, raw: &RawSystem, network: &Network, names: &Names) -> R<Vec<Link>> {
    let mut links = Vec::new();
    for (i, l) in raw.link.iter().enumerate() {
        let path = format!("link[{i}]");
        let from = chamber(ctx, names, &l.from, &format!("{path}.from"))?;
        let to = chamber(ctx, names, &l.to, &format!("{path}.to"))?;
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
        let (k, valve) = switched(ctx, network, names, &l.passage, &format!("{path}.passage"))?;
        let pas = &network.passages[k];
        let (from_node, to_node) = (names.chambers[from], names.chambers[to]);
        let end = |p: Port| match p {
            Port::Atmosphere => "atmosphere",
            Port::Node(n) => names.nodes[n],
        };
        if end(pas.from) != from_node || end(pas.to) != to_node {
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
    Ok(links)
}

/// The controller's tank and buffer: the file's `controller.tank`/`buffer`, else the unique
/// node of that kind. The pump hysteresis reads the tank, EEAR vents into the buffer: each
/// must name a node of that kind, or the controller regulates a chamber.
fn tank_and_buffer(ctx: &Ctx, raw: &RawSystem, network: &Network, names: &Names) -> R<(usize, Option<usize>)> {
    let rc = raw.controller.as_ref();
    let by_kind = |kind: &str| -> Vec<usize> {
        raw.node
            .iter()
            .enumerate()
            .filter(|(_, n)| n.kind.get_ref() == kind)
            .map(|(i, _)| i)
            .collect()
    };
    let of_kind = |name: &Name, kind: &str, field: &str| -> R<usize> {
        let path = format!("controller.{field}");
        let k = ctx.lookup(name, names.nodes, "node", &path)?;
        let actual = raw.node[k].kind.get_ref();
        if actual != kind {
            let allowed = by_kind(kind)
                .iter()
                .map(|&i| format!("`{}`", names.nodes[i]))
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
    Ok((tank, buffer))
}
