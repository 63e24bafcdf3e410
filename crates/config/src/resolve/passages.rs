//! `[[passage]]`: the connections between ports, each valved one with its own valve.

use super::nodes::port;
use super::*;

pub(super) fn passages(
    ctx: &Ctx,
    raw: &RawSystem,
    node_names: &[&str],
    laws: &[(&str, FlowLaw)],
    valve_types: &[(&str, ValveTiming, f64)],
) -> R<(Vec<Passage>, Vec<Valve>)> {
    let law_names: Vec<&str> = laws.iter().map(|(n, _)| *n).collect();
    let vt_names: Vec<&str> = valve_types.iter().map(|v| v.0).collect();
    unique(ctx, raw.passage.iter().map(|p| &p.name), "passage", "passage")?;
    let mut passages = Vec::new();
    let mut valves: Vec<Valve> = Vec::new();
    for (i, p) in raw.passage.iter().enumerate() {
        let path = format!("passage[{i}]");
        let from = port(ctx, node_names, &p.from, &format!("{path}.from"))?;
        let to = port(ctx, node_names, &p.to, &format!("{path}.to"))?;
        if from == to {
            return Err(ctx.invalid(
                &p.to,
                &format!("{path}.to"),
                format!("passage `{}` connects `{}` to itself", p.name.get_ref(), p.to.get_ref()),
            ));
        }
        let valve = match &p.valve {
            Some(v) if v.get_ref() != "none" => {
                let k = ctx.lookup(v, &vt_names, "valve type", &format!("{path}.valve"))?;
                valves.push(Valve {
                    name: p.name.get_ref().clone(),
                    timing: valve_types[k].1,
                    power_w: valve_types[k].2,
                });
                Some(valves.len() - 1)
            }
            _ => None,
        };
        let forward = laws[ctx.lookup(&p.law, &law_names, "flow law", &format!("{path}.law"))?]
            .1
            .clone();
        let reverse = match &p.reverse {
            None => Reverse::Same,
            Some(r) => match r.get_ref().as_str() {
                "same" => Reverse::Same,
                "blocked" => Reverse::Blocked,
                _ => {
                    let mut names = law_names.clone();
                    names.extend(["same", "blocked"]);
                    let k = ctx.lookup(r, &names, "flow law", &format!("{path}.reverse"))?;
                    Reverse::Law(laws[k].1.clone())
                }
            },
        };
        passages.push(Passage {
            name: p.name.get_ref().clone(),
            from,
            to,
            valve,
            forward,
            reverse,
        });
    }
    Ok((passages, valves))
}
