//! `airloop systems` and `airloop show SYSTEM [--resolved] [--json]`.

use airloop_config::System;
use airloop_lab::mechanisms_of;
use clap::Args;

use super::{Result, label};
use crate::systems;
use crate::units::kpa;

const EXAMPLES: &str = "\
Examples:
  airloop show double_bellows
  airloop show double_bellows --resolved          every parameter, SI units, defaults filled in (TOML)
  airloop show double_bellows --resolved --json";

#[derive(Args, Debug)]
#[command(after_help = EXAMPLES)]
pub struct ShowArgs {
    /// System: an embedded name (see `airloop systems`) or a system file
    pub system: String,
    /// Print the fully resolved model (SI units, absolute pressures, defaults filled in)
    #[arg(long)]
    pub resolved: bool,
}

pub fn systems(json: bool) -> Result<()> {
    let list = systems::embedded();
    if json {
        let v: Vec<_> = list
            .iter()
            .map(|e| serde_json::json!({"name": e.name, "description": e.description}))
            .collect();
        println!("{}", serde_json::to_string_pretty(&v).map_err(|e| e.to_string())?);
        return Ok(());
    }
    for e in &list {
        println!("{:<20} {}", e.name, e.description);
    }
    Ok(())
}

pub fn run(args: &ShowArgs, json: bool) -> Result<()> {
    let system = systems::load(&args.system)?;
    if args.resolved {
        let v = resolved_value(&system);
        let text = if json {
            serde_json::to_string_pretty(&v).map_err(|e| e.to_string())?
        } else {
            toml::to_string_pretty(&without_nulls(v)).map_err(|e| format!("cannot write TOML: {e}"))?
        };
        println!("{text}");
        return Ok(());
    }
    let s = &system;
    let atm = s.network.air.p_atm_pa;
    let th = &s.controller.thresholds;
    if json {
        let v = serde_json::json!({
            "name": s.name,
            "description": s.description,
            "nodes": s.network.nodes.iter().map(|n| &n.name).collect::<Vec<_>>(),
            "valves": s.network.valves.iter().map(|v| &v.name).collect::<Vec<_>>(),
            "mechanisms": mechanisms_of(s).iter().map(|m| m.as_str()).collect::<Vec<_>>(),
            "mechanism": s.controller.mechanism.as_str(),
            "p_high_kpa": (th.p_high_pa - atm) / 1e3,
            "p_low_kpa": (th.p_low_pa - atm) / 1e3,
            "dp_kpa": th.dp_recirc_pa / 1e3,
            "duration_s": s.simulation.duration_s,
        });
        println!("{}", serde_json::to_string_pretty(&v).map_err(|e| e.to_string())?);
        return Ok(());
    }
    println!("{}: {}", s.name, s.description);
    let names = |it: &mut dyn Iterator<Item = &String>| it.cloned().collect::<Vec<_>>().join(", ");
    println!("  nodes       {}", names(&mut s.network.nodes.iter().map(|n| &n.name)));
    println!("  valves      {}", names(&mut s.network.valves.iter().map(|v| &v.name)));
    println!("  pumps       {}", names(&mut s.network.pumps.iter().map(|p| &p.name)));
    println!(
        "  mechanisms  {} (default {})",
        mechanisms_of(s)
            .iter()
            .map(|m| label(m.as_str()))
            .collect::<Vec<_>>()
            .join(", "),
        label(s.controller.mechanism.as_str())
    );
    println!(
        "  working pt  p_high = {} kPa, p_low = {} kPa, Δp = {} kPa (gauge)",
        kpa(th.p_high_pa - atm),
        kpa(th.p_low_pa - atm),
        kpa(th.dp_recirc_pa)
    );
    println!("  run         {} s, {:?}", s.simulation.duration_s, s.simulation.mode);
    println!("(`airloop show {} --resolved` prints every parameter)", args.system);
    Ok(())
}

/// The resolved model as a JSON value: network and run options (serde), controller settings.
///
/// Stands in for the config crate's `resolved_toml` / `resolved_json` until they land.
fn resolved_value(s: &System) -> serde_json::Value {
    let th = &s.controller.thresholds;
    serde_json::json!({
        "name": s.name,
        "description": s.description,
        "controller": {
            "mechanism": s.controller.mechanism.as_str(),
            "p_high_abs_pa": th.p_high_pa,
            "p_low_abs_pa": th.p_low_pa,
            "dp_recirc_pa": th.dp_recirc_pa,
            "dp_buffer_stall_pa": th.dp_buffer_stall_pa,
            "pump": format!("{:?}", s.controller.pump),
            "stall": format!("{:?}", s.controller.stall),
            "custom_phases": s.controller.phases.is_some(),
        },
        "layout": format!("{:?}", s.layout),
        "network": serde_json::to_value(&s.network).unwrap_or(serde_json::Value::Null),
        "simulation": serde_json::to_value(&s.simulation).unwrap_or(serde_json::Value::Null),
    })
}

/// TOML has no null: drop such keys (an absent key reads as "none").
fn without_nulls(v: serde_json::Value) -> serde_json::Value {
    use serde_json::Value;
    match v {
        Value::Object(m) => Value::Object(
            m.into_iter()
                .filter(|(_, v)| !v.is_null())
                .map(|(k, v)| (k, without_nulls(v)))
                .collect(),
        ),
        Value::Array(a) => Value::Array(a.into_iter().filter(|v| !v.is_null()).map(without_nulls).collect()),
        other => other,
    }
}
