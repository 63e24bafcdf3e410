//! `airloop analyze LOG.csv` and `airloop stats RESULTS.csv`: the analysis crate on files.

use std::path::PathBuf;

use airloop_analysis::{
    AnalysisError, DEFAULT_MAX_LOG_BYTES, GroupBy, GroupStats, LogCsvOptions, MeasuredError, MeasuredOptions,
    MeasuredRow, analyze_measured, read_log_csv_path, read_results_csv_path,
};
use clap::Args;
use serde::Serialize;

use super::{Result, print_pretty};
use crate::units::{self, table_num as num};

const ANALYZE_EXAMPLES: &str = "\
Examples:
  airloop analyze bench_log.csv --valve-power 2.5W
  airloop analyze bench_log.csv --pump-power 11W --window 30s --json
  airloop run double_bellows --trace sim.csv && airloop analyze sim.csv

Log format (CSV, header row, one row per sample; `#` starts a comment; the last line ends
with a line end, so that a file cut while written is told from a complete one):
  t_s (or t_ms), p_tank_kpa (required; gauge; also _pa, _bar, or _kpa_abs etc. for absolute),
  p_<chamber>_kpa, valve_<name> (0/1 command), pump (0/1), pump_power_w, valves_power_w
  (all valves together), cycle_start (1 where a cycle starts). Each quantity has one column;
  powers are >= 0.
Cycles are counted on the cycle_start column if there is one, else on the first inlet valve
(valve_inlet…, valve_in1…). A trace written by
`airloop run --trace` (CSV or Parquet) gives the run's indicators.";

#[derive(Args, Debug)]
#[command(after_help = ANALYZE_EXAMPLES)]
pub struct AnalyzeArgs {
    /// Measured log, CSV (or a .parquet trace of `airloop run`)
    pub log: PathBuf,
    /// Electric power of one energized valve (W, mW), P_valves = N·this [default: the log's
    /// valves_power_w column, else 2 W]
    #[arg(long, value_name = "W", value_parser = units::power_w)]
    pub valve_power: Option<f64>,
    /// Pump power while the `pump` column is 1, for logs without a pump_power_w column (W)
    #[arg(long, value_name = "W", value_parser = units::power_w)]
    pub pump_power: Option<f64>,
    /// Trailing window the indicators average over (s, ms, min) [default: 20 s (half the log
    /// if shorter), widened to the last four cycles for slow actuators, as `run` does]
    #[arg(long, value_name = "T", value_parser = units::duration_s)]
    pub window: Option<f64>,
    /// Mechanism the log was measured under, for the record: dido, iear, eear, iear+eear, custom
    #[arg(long, value_parser = super::parse_mechanism_label)]
    pub mechanism: Option<String>,
    /// Largest log read, bytes (a bound against devices and runaway files)
    #[arg(long, value_name = "BYTES", default_value_t = DEFAULT_MAX_LOG_BYTES)]
    pub max_log_bytes: u64,
}

/// A log error for the user: the file, the message, and for a size bound the flag that raises it.
fn log_error(path: &std::path::Path, e: AnalysisError) -> super::CliError {
    let hint = match e {
        AnalysisError::TooLarge { .. } => "; raise the limit with --max-log-bytes BYTES",
        _ => "",
    };
    format!("log '{}': {e}{hint}", path.display()).into()
}

/// The RESULT of a measured log: the simulated row's fields that a log can give, and the
/// mechanism the user says it was measured under.
#[derive(Serialize)]
struct LogRow {
    mechanism: Option<String>,
    #[serde(flatten)]
    row: MeasuredRow,
}

pub fn run(args: &AnalyzeArgs, json: bool) -> Result<()> {
    let options = LogCsvOptions {
        max_bytes: args.max_log_bytes,
        ..LogCsvOptions::default()
    };
    let log = if crate::trace_file::is_parquet(&args.log) {
        crate::trace_file::read_parquet_log(&args.log, &options)
    } else {
        read_log_csv_path(&args.log, &options)
    }
    .map_err(|e| log_error(&args.log, e))?;
    if !log.ignored_columns.is_empty() && !json {
        eprintln!("ignored columns: {}", log.ignored_columns.join(", "));
    }
    let record = &log.record;
    let options = MeasuredOptions {
        valve_power_w: args.valve_power,
        pump_power_w: args.pump_power,
        window_s: args.window,
    };
    let a = analyze_measured(record, &options).map_err(|e| match e {
        MeasuredError::Log(e) => log_error(&args.log, e),
        MeasuredError::Window(_) => format!("--window: {e}").into(),
        MeasuredError::PumpPowerNeedsPumpColumn => format!(
            "log '{}': --pump-power needs a `pump` column (0/1) saying when the pump runs",
            args.log.display()
        )
        .into(),
        MeasuredError::NoPumpPower => format!(
            "log '{}' has no pump_power_w column: give --pump-power W (drawn while the `pump` column is 1)",
            args.log.display()
        )
        .into(),
    })?;
    let i = a.indicators();
    let row = LogRow {
        mechanism: args.mechanism.clone(),
        row: MeasuredRow::from(&a),
    };
    let name = args.log.display().to_string();
    if json {
        return super::print_json(&name, &[row]);
    }
    println!(
        "{name}: {} cycles in {:.3} … {:.3} s ({})",
        row.row.cycles,
        row.row.window_start_s,
        row.row.window_end_s,
        if row.row.steady { "steady" } else { "NOT steady" }
    );
    println!("  frequency f         {} Hz", num(row.row.frequency_hz, 3));
    println!(
        "  tank pressure       {} kPa (gauge)",
        num(row.row.tank_pressure_kpa, 1)
    );
    println!("  valves on (mean N)  {}", num(row.row.valves_on_avg, 3));
    let per_valve = match (args.valve_power, record.valve_power_w()) {
        (None, Some(_)) => "from the valves_power_w column".to_string(),
        _ => format!("{} W per valve", units::eng(i.power_per_valve_w)),
    };
    println!(
        "  valve power         {} W ({per_valve})",
        num(row.row.valve_power_w, 2)
    );
    println!("  pump power          {} W", num(row.row.pump_power_w, 2));
    println!("  system power P      {} W", num(row.row.power_w, 2));
    println!(
        "  energy per cycle e  {} mWh/cycle",
        num(row.row.energy_mwh_per_cycle, 2)
    );
    if let Some(n) = &row.row.note {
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
        // Bounded and regular files only, as the table reader itself.
        let input = airloop_analysis::open_log_file(path, DEFAULT_MAX_LOG_BYTES)
            .map_err(|e| format!("results file '{}': {e}", path.display()))?;
        let mut r = csv::ReaderBuilder::new()
            .trim(csv::Trim::All)
            .comment(Some(b'#'))
            .from_reader(input);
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
    let groups: Vec<GroupStats> = read_results_csv_path(path, &group_by).map_err(|e| {
        let hint = match e {
            AnalysisError::TooLarge { .. } => "; a results table is one row per run",
            _ => "",
        };
        format!("results file '{}': {e}{hint}", path.display())
    })?;
    if json {
        print_pretty(&serde_json::json!({
            "file": path.display().to_string(),
            "groups": groups,
        }))?;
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
