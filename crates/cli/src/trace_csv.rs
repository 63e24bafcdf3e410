//! The `--trace` CSV of a run, in the measured-log format of `airloop-analysis`, so that
//! `airloop analyze` reads a simulated trace the same way as a bench log.

use std::path::Path;

use airloop_engine::Trace;

/// Refuses file types this build cannot write, before the run starts.
pub fn check_path(path: &Path) -> Result<(), String> {
    match path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase)
        .as_deref()
    {
        Some("csv") => Ok(()),
        Some("parquet") => Err(format!(
            "trace file '{}': Parquet is not supported by this build of airloop; write a .csv trace instead",
            path.display()
        )),
        _ => Err(format!("trace file '{}': the extension must be .csv", path.display())),
    }
}

/// Columns: `t_s`, `p_<node>_kpa` (gauge), `valve_<name>` (command 0/1), `gamma_<name>`
/// (open degree), `pump` (0/1), `pump_power_w`, `valves_power_w` (all valves; not `valve_…`, which a log reader takes for a valve command).
pub fn write(path: &Path, trace: &Trace, p_atm_pa: f64) -> Result<(), String> {
    check_path(path)?;
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(|e| format!("cannot create folder '{}': {e}", dir.display()))?;
    }
    let fail = |e: csv::Error| format!("trace file '{}': {e}", path.display());
    let mut w = csv::Writer::from_path(path).map_err(fail)?;
    let mut header = vec!["t_s".to_string()];
    header.extend(trace.node_names.iter().map(|n| format!("p_{n}_kpa")));
    header.extend(trace.valve_names.iter().map(|n| format!("valve_{n}")));
    header.extend(trace.valve_names.iter().map(|n| format!("gamma_{n}")));
    let pump = !trace.pump_on.is_empty();
    if pump {
        header.push("pump".into());
    }
    if !trace.pump_power_w.is_empty() {
        header.push("pump_power_w".into());
    }
    if !trace.valve_power_w.is_empty() {
        header.push("valves_power_w".into());
    }
    w.write_record(&header).map_err(fail)?;
    let mut row: Vec<String> = Vec::with_capacity(header.len());
    for i in 0..trace.len() {
        row.clear();
        row.push(format!("{:.6}", trace.t_s[i]));
        row.extend(trace.p_abs_pa.iter().map(|p| format!("{:.4}", (p[i] - p_atm_pa) / 1e3)));
        row.extend(trace.command.iter().map(|c| u8::from(c[i]).to_string()));
        row.extend(trace.gamma.iter().map(|g| format!("{:.4}", g[i])));
        if pump {
            row.push(u8::from(trace.pump_on[i]).to_string());
        }
        if let Some(p) = trace.pump_power_w.get(i) {
            row.push(format!("{p:.4}"));
        }
        if let Some(p) = trace.valve_power_w.get(i) {
            row.push(format!("{p:.4}"));
        }
        w.write_record(&row).map_err(fail)?;
    }
    w.flush().map_err(|e| format!("trace file '{}': {e}", path.display()))
}
