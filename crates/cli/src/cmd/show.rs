//! `airloop systems` and `airloop show SYSTEM [--resolved] [--json]`.

use airloop_lab::mechanisms_of;
use clap::Args;

use super::{Result, label, print_pretty};
use crate::systems;
use crate::units::{eng, kpa};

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
        print_pretty(&v)?;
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
        let text = if json {
            airloop_config::resolved_json(&system)
        } else {
            airloop_config::resolved_toml(&system)
        };
        println!("{}", text.trim_end());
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
        print_pretty(&v)?;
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
    println!(
        "  run         {} s, {:?}",
        eng(s.simulation.duration_s),
        s.simulation.mode
    );
    println!("(`airloop show {} --resolved` prints every parameter)", args.system);
    Ok(())
}
