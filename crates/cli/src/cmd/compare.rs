//! `airloop compare [SYSTEM]` (and `airloop` with no arguments).

use std::path::PathBuf;

use airloop_control::Mechanism;
use airloop_lab::{RunResult, compare};
use clap::Args;

use super::run::ThresholdArgs;
use super::{
    Given, PlotFormat, Result, RunSettings, change_pct, check_experiment, checked_mechanisms, experiment_of,
    lab_message, label, num, parse_mechanism, print_json,
};
use crate::figures::write_run_plots;
use crate::systems::{self, DEFAULT_SYSTEM};
use crate::units::kpa;
use airloop_config::Program;
use airloop_lab::{Experiment, ResultRow};

const EXAMPLES: &str = "\
Examples:
  airloop compare                                  DIDO vs IEAR (vs EEAR) on the default system
  airloop compare double_bellows --p-high 100kPa --dp 5kPa
  airloop compare --mechanism dido,iear --format png --out figs
  airloop --json compare";

/// Default folder for the plots of compare.
pub const DEFAULT_OUT: &str = "airloop-out";

#[derive(Args, Debug, Default)]
#[command(after_help = EXAMPLES)]
pub struct CompareArgs {
    /// System: an embedded name (see `airloop systems`) or a system file [default: double_bellows]
    pub system: Option<String>,
    /// Mechanisms, comma-separated: dido, iear, eear, iear+eear [default: all the system supports; a system with its own phase list runs that list only]
    #[arg(long, value_delimiter = ',', value_parser = parse_mechanism)]
    pub mechanism: Vec<Mechanism>,
    #[command(flatten)]
    pub thresholds: ThresholdArgs,
    #[command(flatten)]
    pub settings: RunSettings,
    /// Folder the plots are written to [default: airloop-out]
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Plot format
    #[arg(long, value_enum, default_value_t)]
    pub format: PlotFormat,
    /// Write no plots
    #[arg(long)]
    pub no_plots: bool,
}

pub fn run(args: &CompareArgs, json: bool) -> Result<()> {
    let name = args.system.as_deref().unwrap_or(DEFAULT_SYSTEM);
    let system = systems::load(name)?;
    // A file's own phase list runs once, as `custom`; the templates only when asked for.
    let custom = args.mechanism.is_empty() && system.default_program() == Program::Custom;
    let mechanisms = if custom {
        Vec::new()
    } else {
        checked_mechanisms(&system, &args.mechanism)?
    };
    let first = match mechanisms.first() {
        Some(m) => Program::Template(*m),
        None => Program::Custom,
    };
    let mut base = experiment_of(
        &system,
        first,
        args.thresholds.p_high,
        args.thresholds.dp,
        &args.settings,
    )?;
    base.full_trace = !args.no_plots;
    let given = Given {
        p_high: args.thresholds.p_high.is_some(),
        p_low: args.settings.p_low.is_some(),
        dp: args.thresholds.dp.is_some(),
    };
    for m in &mechanisms {
        check_experiment(
            &system,
            &Experiment {
                mechanism: *m,
                ..base.clone()
            },
            *m,
            given,
        )?;
    }
    let labels: Vec<String> = if custom {
        vec![label(Program::Custom.label())]
    } else {
        mechanisms.iter().map(|m| label(m.as_str())).collect()
    };
    if !json {
        let each = if labels.len() > 1 { " each" } else { "" };
        eprintln!(
            "running {} on {name} for {} s{each}…",
            labels.join(", "),
            base.options.duration_s
        );
    }
    let mut runs: Vec<RunResult> = Vec::new();
    if custom {
        runs.push(airloop_lab::run(&system, &base).map_err(|e| format!("{}: {}", labels[0], lab_message(&e)))?);
    } else {
        for (m, r) in mechanisms.iter().zip(compare(&system, &mechanisms, &base)) {
            runs.push(r.map_err(|e| format!("{}: {}", label(m.as_str()), lab_message(&e)))?);
        }
    }
    let written = if args.no_plots {
        Vec::new()
    } else {
        let dir = args.out.clone().unwrap_or_else(|| PathBuf::from(DEFAULT_OUT));
        let ext = args.format.ext();
        let refs: Vec<&RunResult> = runs.iter().collect();
        write_run_plots(&system, &refs, &dir.join(format!("pressures.{ext}")), |m| {
            dir.join(format!("valves_{m}.{ext}"))
        })?
    };
    let rows: Vec<_> = runs.iter().map(|r| r.row.clone()).collect();
    if json {
        print_json(name, &rows)?;
        for w in &written {
            eprintln!("wrote {}", w.display());
        }
        return Ok(());
    }
    println!("{name}: {}", system.description);
    if custom {
        println!(
            "its own phase list ([[controller.phase]]); {} s, indicators over the last {}",
            base.options.duration_s,
            windows(&rows)
        );
    } else {
        let dp = if mechanisms.iter().any(|m| m.recirculates()) {
            format!(", Δp = {} kPa (IEAR)", kpa(base.dp_pa))
        } else {
            String::new()
        };
        println!(
            "p_high = {} kPa, p_low = {} kPa{dp}; {} s per run, indicators over the last {}",
            kpa(base.p_high_pa),
            kpa(base.p_low_pa),
            base.options.duration_s,
            windows(&rows)
        );
    }
    println!();
    let dido = rows.iter().find(|r| r.mechanism == Mechanism::Dido.as_str());
    println!(
        "{:<10} {:>8} {:>9} {:>13} {:>7} {:>9} {:>14} {:>9}  steady",
        "mechanism", "f (Hz)", "Δf", "p_tank (kPa)", "P (W)", "ΔP", "e (mWh/cycle)", "Δe"
    );
    for r in &rows {
        let (df, dp, de) = match dido {
            Some(d) if d.mechanism != r.mechanism => (
                change_pct(r.frequency_hz, d.frequency_hz),
                change_pct(r.power_w, d.power_w),
                change_pct(r.energy_mwh_per_cycle, d.energy_mwh_per_cycle),
            ),
            _ => ("".into(), "".into(), "".into()),
        };
        println!(
            "{:<10} {:>8} {:>9} {:>13} {:>7} {:>9} {:>14} {:>9}  {}",
            label(&r.mechanism),
            num(r.frequency_hz, 3),
            df,
            num(r.tank_pressure_kpa, 1),
            num(r.power_w, 2),
            dp,
            num(r.energy_mwh_per_cycle, 2),
            de,
            if r.steady { "yes" } else { "no" }
        );
    }
    if dido.is_some() && rows.len() > 1 {
        println!("(Δ: change against DIDO)");
    }
    println!();
    print_exergy_and_speed(&rows);
    if !system.layout.groups.is_empty() || system.gait.is_some() {
        println!();
        print_strokes(&rows);
    }
    for r in &rows {
        if let Some(n) = &r.note {
            println!("note, {}: {n}", label(&r.mechanism));
        }
    }
    if !written.is_empty() {
        let dir = written[0].parent().map(|p| p.display().to_string()).unwrap_or_default();
        let files: Vec<String> = written
            .iter()
            .filter_map(|w| w.file_name().map(|f| f.to_string_lossy().into_owned()))
            .collect();
        println!();
        println!("plots written to {dir}/: {}", files.join(", "));
    }
    Ok(())
}

/// The second table: where the exergy goes (docs/model.md §9) and Figure S1's speed indicator.
fn print_exergy_and_speed(rows: &[ResultRow]) {
    println!(
        "{:<10} {:>10} {:>13} {:>8} {:>13} {:>13}   {:>19}",
        "exergy", "from tank", "recirculated", "arrives", "lost in link", "exhaust lost", "p_high·V·f/p_tank"
    );
    for r in rows {
        println!(
            "{:<10} {:>10} {:>13} {:>8} {:>13} {:>13}   {:>14} mL/s",
            label(&r.mechanism),
            num(r.exergy_supplied_mwh_per_cycle, 3),
            num(r.exergy_recirculated_mwh_per_cycle, 3),
            num(r.exergy_recirculation_delivered_mwh_per_cycle, 3),
            num(r.exergy_link_loss_mwh_per_cycle, 3),
            num(r.exergy_exhaust_lost_mwh_per_cycle, 3),
            num(r.speed_indicator_ml_per_s, 1)
        );
    }
    println!(
        "(exergy in mWh/cycle; the last column is Figure S1's speed indicator, V = the chambers' largest volumes)"
    );
}

/// The third table, for grouped actuators: strokes (one group's inflation) and the walk; a
/// step is a cycle (f and e above).
fn print_strokes(rows: &[ResultRow]) {
    let walk = |r: &ResultRow| match (r.walk_time_s, r.walk_distance_mm) {
        (Some(t), Some(d)) => format!("{} mm in {} s", num(d, 0), num(t, 1)),
        _ => "—".into(),
    };
    println!(
        "{:<10} {:>12} {:>12} {:>15} {:>14}  walk",
        "strokes", "per step", "f (Hz)", "e (mWh/stroke)", "e (mWh/step)"
    );
    for r in rows {
        println!(
            "{:<10} {:>12} {:>12} {:>15} {:>14}  {}",
            label(&r.mechanism),
            r.groups.map_or_else(|| "—".into(), |g| g.to_string()),
            num(r.stroke_frequency_hz, 3),
            num(r.energy_mwh_per_stroke, 2),
            num(r.energy_mwh_per_step, 2),
            walk(r)
        );
    }
    let stride = rows.iter().find_map(|r| r.stride_mm);
    match stride {
        Some(s) => println!(
            "(a stroke inflates one group, a step is a cycle; stride {} mm from [gait])",
            num(s, 1)
        ),
        None => println!("(a stroke inflates one group, a step is a cycle; no [gait] stride, so no walk time)"),
    }
}

/// The indicator windows of the rows as they were used (a slow actuator's is widened to its
/// last cycles): `20 s`, or `46 s (DIDO), 34 s (IEAR)` when they differ.
fn windows(rows: &[ResultRow]) -> String {
    let s = |w: f64| format!("{} s", num(w, if w.fract() == 0.0 { 0 } else { 1 }));
    match rows.first() {
        Some(r0) if rows.iter().all(|r| s(r.window_s) == s(r0.window_s)) => s(r0.window_s),
        _ => rows
            .iter()
            .map(|r| format!("{} ({})", s(r.window_s), label(&r.mechanism)))
            .collect::<Vec<_>>()
            .join(", "),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(mechanism: &str, window_s: f64) -> ResultRow {
        ResultRow {
            mechanism: mechanism.into(),
            p_high_kpa: 75.0,
            p_low_kpa: 10.0,
            dp_kpa: None,
            steady: true,
            frequency_hz: 1.0,
            tank_pressure_kpa: 100.0,
            valves_on_avg: 1.0,
            valve_power_w: 1.0,
            pump_power_w: 1.0,
            power_w: 2.0,
            energy_mwh_per_cycle: 1.0,
            window_s,
            cycles: 10,
            ..ResultRow::default()
        }
    }

    #[test]
    fn the_header_gives_the_windows_the_indicators_used() {
        assert_eq!(windows(&[row("dido", 20.0), row("iear", 20.0)]), "20 s");
        // The quadruped's slow cycles widen each window to its last four cycles.
        assert_eq!(
            windows(&[row("dido", 46.3), row("iear", 34.0)]),
            "46.3 s (DIDO), 34 s (IEAR)"
        );
    }
}
