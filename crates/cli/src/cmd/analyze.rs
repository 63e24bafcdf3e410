//! `airloop analyze LOG.csv` and `airloop stats RESULTS.csv`: the analysis crate on files.

use std::path::PathBuf;

use airloop_analysis::{
    GroupBy, GroupStats, IndicatorConfig, LogCsvOptions, PumpPower, SteadyConfig, analyze, read_log_csv_path,
    read_results_csv_path,
};
use clap::Args;
use serde::Serialize;

use super::{Result, num};
use crate::units;

const ANALYZE_EXAMPLES: &str = "\
Examples:
  airloop analyze bench_log.csv --valve-power 2.5W
  airloop analyze bench_log.csv --pump-power 11W --window 30s --json
  airloop run double_bellows --trace sim.csv && airloop analyze sim.csv

Log format (CSV, header row, one row per sample; `#` starts a comment):
  t_s (or t_ms), p_tank_kpa (required; gauge; also _pa, _bar, or _kpa_abs etc. for absolute),
  p_<chamber>_kpa, valve_<name> (0/1 command), pump (0/1), pump_power_w.
Cycles are counted on the first inlet valve (valve_inlet…, valve_in1…).";

#[derive(Args, Debug)]
#[command(after_help = ANALYZE_EXAMPLES)]
pub struct AnalyzeArgs {
    /// Measured log, CSV
    pub log: PathBuf,
    /// Electric power of one energized valve (W, mW)
    #[arg(long, value_name = "W", value_parser = units::power_w, default_value = "2W")]
    pub valve_power: f64,
    /// Pump power while the `pump` column is 1, for logs without a pump_power_w column (W)
    #[arg(long, value_name = "W", value_parser = units::power_w)]
    pub pump_power: Option<f64>,
    /// Trailing window the indicators average over (s, ms, min)
    #[arg(long, value_name = "T", value_parser = units::duration_s, default_value = "20s")]
    pub window: f64,
    /// Mechanism the log was measured under, for the record: dido, iear, eear, iear+eear, custom
    #[arg(long, value_parser = super::parse_mechanism_label)]
    pub mechanism: Option<String>,
}

/// The RESULT of a measured log: the simulated row's fields that a log can give.
#[derive(Serialize)]
struct LogRow {
    mechanism: Option<String>,
    steady: bool,
    frequency_hz: f64,
    tank_pressure_kpa: f64,
    valves_on_avg: f64,
    valve_power_w: f64,
    pump_power_w: f64,
    power_w: f64,
    energy_mwh_per_cycle: f64,
    /// Whole cycles in the window.
    cycles: usize,
    window_start_s: f64,
    window_end_s: f64,
    note: Option<String>,
}

pub fn run(args: &AnalyzeArgs, json: bool) -> Result<()> {
    let log = read_log_csv_path(&args.log, &LogCsvOptions::default())
        .map_err(|e| format!("log '{}': {e}", args.log.display()))?;
    if !log.ignored_columns.is_empty() && !json {
        eprintln!("ignored columns: {}", log.ignored_columns.join(", "));
    }
    let record = &log.record;
    let config = IndicatorConfig {
        steady: SteadyConfig {
            window_s: args.window,
            ..SteadyConfig::default()
        },
        ..IndicatorConfig::new(args.valve_power)
    };
    let constant_pump = args.pump_power.unwrap_or(0.0);
    let curve = move |_p: f64| constant_pump;
    let pump = if record.pump_power_w().is_some() && args.pump_power.is_none() {
        PumpPower::Measured
    } else if args.pump_power.is_some() {
        if record.pump_on().is_none() {
            return Err(format!(
                "log '{}': --pump-power needs a `pump` column (0/1) saying when the pump runs",
                args.log.display()
            )
            .into());
        }
        PumpPower::StateTimesCurve(&curve)
    } else {
        return Err(format!(
            "log '{}' has no pump_power_w column: give --pump-power W (drawn while the `pump` column is 1)",
            args.log.display()
        )
        .into());
    };
    let a = analyze(record, &config, pump).map_err(|e| format!("log '{}': {e}", args.log.display()))?;
    let i = a.indicators();
    let reasons: Vec<String> = a.reasons().iter().map(|r| r.to_string()).collect();
    let row = LogRow {
        mechanism: args.mechanism.clone(),
        steady: a.is_steady(),
        frequency_hz: i.frequency_hz,
        tank_pressure_kpa: i.tank_pressure_gauge_kpa,
        valves_on_avg: i.energized_valves_mean,
        valve_power_w: i.valve_power_w,
        pump_power_w: i.pump_power_w,
        power_w: i.system_power_w,
        energy_mwh_per_cycle: i.energy_mwh_per_cycle,
        cycles: i.window.cycles,
        window_start_s: i.window.start_s,
        window_end_s: i.window.end_s,
        note: (!reasons.is_empty()).then(|| format!("not steady: {}", reasons.join("; "))),
    };
    let name = args.log.display().to_string();
    if json {
        return super::print_json(&name, &[row]);
    }
    println!(
        "{name}: {} cycles in {:.3} … {:.3} s ({})",
        row.cycles,
        row.window_start_s,
        row.window_end_s,
        if row.steady { "steady" } else { "NOT steady" }
    );
    println!("  frequency f         {} Hz", num(row.frequency_hz, 3));
    println!("  tank pressure       {} kPa (gauge)", num(row.tank_pressure_kpa, 1));
    println!("  valves on (mean N)  {}", num(row.valves_on_avg, 3));
    println!(
        "  valve power         {} W ({} W per valve)",
        num(row.valve_power_w, 2),
        args.valve_power
    );
    println!("  pump power          {} W", num(row.pump_power_w, 2));
    println!("  system power P      {} W", num(row.power_w, 2));
    println!("  energy per cycle e  {} mWh/cycle", num(row.energy_mwh_per_cycle, 2));
    if let Some(n) = &row.note {
        println!("  note: {n}");
    }
    Ok(())
}

const STATS_EXAMPLES: &str = "\
Examples:
  airloop stats repeats.csv
  airloop stats repeats.csv --group-by mechanism,p_high_kpa --json

Columns: frequency_hz, tank_pressure_kpa (gauge), valve_power_w, pump_power_w, one row per run.
Rows are grouped by the columns mechanism, p_high_kpa, p_low_kpa, dp_kpa that the file has
(or by --group-by); each group needs at least 2 runs. σ_e = √((σ_P/f̄)² + (P̄·σ_f/f̄²)²), the
first-order propagation for e = P/f (the Supporting Information prints σ_f and σ_P swapped).";

#[derive(Args, Debug)]
#[command(after_help = STATS_EXAMPLES)]
pub struct StatsArgs {
    /// Results table, CSV (e.g. repeated `airloop sweep` or bench results)
    pub results: PathBuf,
    /// Grouping columns, comma-separated [default: mechanism, p_high_kpa, p_low_kpa, dp_kpa where present]
    #[arg(long, value_delimiter = ',')]
    pub group_by: Vec<String>,
}

/// Columns that name a working condition in airloop's own results files.
const CONDITION_COLUMNS: [&str; 4] = ["mechanism", "p_high_kpa", "p_low_kpa", "dp_kpa"];

pub fn stats(args: &StatsArgs, json: bool) -> Result<()> {
    let path = &args.results;
    let group_by = if args.group_by.is_empty() {
        let mut r = csv::ReaderBuilder::new()
            .trim(csv::Trim::All)
            .comment(Some(b'#'))
            .from_path(path)
            .map_err(|e| format!("results file '{}': {e}", path.display()))?;
        let headers = r
            .headers()
            .map_err(|e| format!("results file '{}': {e}", path.display()))?;
        let cols: Vec<String> = CONDITION_COLUMNS
            .iter()
            .filter(|c| headers.iter().any(|h| h == **c))
            .map(|c| c.to_string())
            .collect();
        if cols.is_empty() {
            GroupBy::AllOtherColumns
        } else {
            GroupBy::Columns(cols)
        }
    } else {
        GroupBy::Columns(args.group_by.clone())
    };
    let groups: Vec<GroupStats> =
        read_results_csv_path(path, &group_by).map_err(|e| format!("results file '{}': {e}", path.display()))?;
    if json {
        let s = serde_json::to_string_pretty(&serde_json::json!({
            "file": path.display().to_string(),
            "groups": groups,
        }))
        .map_err(|e| format!("cannot write JSON: {e}"))?;
        println!("{s}");
        return Ok(());
    }
    for g in &groups {
        let key = if g.key.is_empty() {
            "all rows".to_string()
        } else {
            g.key
                .iter()
                .map(|(k, v)| format!("{k} = {v}"))
                .collect::<Vec<_>>()
                .join(", ")
        };
        let s = &g.stats;
        println!("{key} (n = {})", s.n);
        let line = |what: &str, m: &airloop_analysis::MeanStd, unit: &str, d: usize| {
            println!("  {what:<20} {} ± {} {unit}", num(m.mean, d), num(m.std, d));
        };
        line("frequency f", &s.frequency_hz, "Hz", 3);
        line("tank pressure", &s.tank_pressure_gauge_kpa, "kPa (gauge)", 2);
        line("valve power", &s.valve_power_w, "W", 3);
        line("pump power", &s.pump_power_w, "W", 3);
        line("system power P", &s.system_power_w, "W", 3);
        line("energy per cycle e", &s.energy_mwh_per_cycle, "mWh/cycle", 3);
    }
    Ok(())
}
