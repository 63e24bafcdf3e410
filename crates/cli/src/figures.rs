//! Turns runs and sweep rows into the plain data of [`crate::plot`]'s figures.

use std::path::{Path, PathBuf};

use airloop_config::System;
use airloop_engine::Trace;
use airloop_lab::{ResultRow, RunResult};

use crate::cmd::label;
use crate::plot::{Curve, CurveFigure, Lane, Line, PressureFigure, PressurePanel, ValveFigure, render};

/// Length of the plotted time window: three cycles of the slowest run, so each panel shows
/// the rhythm rather than a blur of 60 cycles; 2 s at least, 10 s when no run is periodic.
pub fn window_s(rows: &[&ResultRow], duration_s: f64) -> f64 {
    let slowest = rows
        .iter()
        .map(|r| r.frequency_hz)
        .filter(|f| f.is_finite() && *f > 0.0)
        .fold(f64::INFINITY, f64::min);
    let w = if slowest.is_finite() {
        (3.0 / slowest).max(2.0)
    } else {
        10.0
    };
    w.min(duration_s)
}

/// Sample indices of the trailing `window_s` of a trace.
fn tail(trace: &Trace, window_s: f64) -> std::ops::Range<usize> {
    let t_end = trace.t_s.last().copied().unwrap_or(0.0);
    let start = trace.t_s.partition_point(|t| *t < t_end - window_s);
    start..trace.t_s.len()
}

fn gauge_kpa(p_abs: &[f64], atm: f64) -> Vec<f64> {
    p_abs.iter().map(|p| (p - atm) / 1e3).collect()
}

/// `IEAR: f = 0.98 Hz, e = 4.10 mWh/cycle` (or why there are no numbers).
pub fn run_title(row: &ResultRow) -> String {
    let m = label(&row.mechanism);
    let dp = row.dp_kpa.map(|d| format!(", Δp = {d} kPa")).unwrap_or_default();
    if row.frequency_hz.is_finite() {
        let steady = if row.steady { "" } else { " (not steady)" };
        format!(
            "{m}{dp}: f = {:.3} Hz, p_tank = {:.1} kPa, e = {:.2} mWh/cycle{steady}",
            row.frequency_hz, row.tank_pressure_kpa, row.energy_mwh_per_cycle
        )
    } else {
        format!("{m}{dp}: no indicators")
    }
}

/// Tank, chamber (and buffer) pressures of one run over the trailing window.
pub fn pressure_panel(system: &System, run: &RunResult, window_s: f64) -> Option<PressurePanel> {
    let trace = run.outcome.trace.as_ref()?;
    let r = tail(trace, window_s);
    let atm = system.network.air.p_atm_pa;
    let m = label(&run.row.mechanism);
    let mut nodes = vec![system.layout.tank];
    nodes.extend(system.layout.chambers.iter().map(|c| c.sensor));
    nodes.extend(system.layout.buffer);
    let lines = nodes
        .into_iter()
        .map(|n| Line {
            label: format!("{m} {}", trace.node_names[n]),
            y: gauge_kpa(&trace.p_abs_pa[n][r.clone()], atm),
        })
        .collect();
    Some(PressurePanel {
        title: run_title(&run.row),
        t_s: trace.t_s[r].to_vec(),
        lines,
        levels: vec![
            (format!("p_high = {} kPa", run.row.p_high_kpa), run.row.p_high_kpa),
            (format!("p_low = {} kPa", run.row.p_low_kpa), run.row.p_low_kpa),
        ],
    })
}

/// Command and open degree Γ of every valve, and the pump state, over the trailing window.
pub fn valve_figure(system: &System, run: &RunResult, window_s: f64) -> Option<ValveFigure> {
    let trace = run.outcome.trace.as_ref()?;
    let r = tail(trace, window_s);
    let mut lanes: Vec<Lane> = trace
        .valve_names
        .iter()
        .enumerate()
        .map(|(v, name)| Lane {
            label: name.clone(),
            command: trace.command[v][r.clone()].to_vec(),
            gamma: Some(trace.gamma[v][r.clone()].to_vec()),
        })
        .collect();
    if !trace.pump_on.is_empty() {
        lanes.push(Lane {
            label: "pump".into(),
            command: trace.pump_on[r.clone()].to_vec(),
            gamma: None,
        });
    }
    Some(ValveFigure {
        title: format!("{}: valve timing ({})", label(&run.row.mechanism), system.name),
        mechanism: label(&run.row.mechanism),
        t_s: trace.t_s[r].to_vec(),
        lanes,
    })
}

/// Writes the pressure figure of `runs` (one panel each) and one valve chart per run into
/// `dir`; returns the files written.
pub fn write_run_plots(
    system: &System,
    runs: &[&RunResult],
    pressures: &Path,
    valves: impl Fn(&str) -> PathBuf,
) -> Result<Vec<PathBuf>, String> {
    let rows: Vec<&ResultRow> = runs.iter().map(|r| &r.row).collect();
    let duration = runs
        .iter()
        .filter_map(|r| r.outcome.trace.as_ref())
        .filter_map(|t| t.t_s.last().copied())
        .fold(f64::INFINITY, f64::min);
    let w = window_s(&rows, duration);
    let mechs: Vec<String> = rows.iter().map(|r| label(&r.mechanism)).collect();
    let fig = PressureFigure {
        title: format!("{}: tank and chamber pressures, {}", system.name, mechs.join(" vs ")),
        panels: runs.iter().filter_map(|r| pressure_panel(system, r, w)).collect(),
    };
    let mut written = Vec::new();
    if !fig.panels.is_empty() {
        render(pressures, &fig)?;
        written.push(pressures.to_path_buf());
    }
    for r in runs {
        if let Some(fig) = valve_figure(system, r, w) {
            let path = valves(&r.row.mechanism.replace('+', "_"));
            render(&path, &fig)?;
            written.push(path);
        }
    }
    Ok(written)
}

/// The sweep's curves: one per mechanism and Δp (Δp only for recirculating mechanisms);
/// runs that stalled or did not reach steady state are left out.
pub fn sweep_curves(rows: &[ResultRow], y: impl Fn(&ResultRow) -> f64) -> Vec<Curve> {
    let mut curves: Vec<(String, Curve)> = Vec::new();
    for r in rows {
        let key = match r.dp_kpa {
            Some(dp) => format!("{}, Δp = {dp} kPa", label(&r.mechanism)),
            None => label(&r.mechanism),
        };
        let v = if r.steady { y(r) } else { f64::NAN };
        match curves.iter_mut().find(|(k, _)| *k == key) {
            Some((_, c)) => c.points.push((r.p_high_kpa, v)),
            None => curves.push((
                key.clone(),
                Curve {
                    label: key,
                    points: vec![(r.p_high_kpa, v)],
                },
            )),
        }
    }
    curves.into_iter().map(|(_, c)| c).collect()
}

/// Frequency and energy-per-cycle figures of a sweep (Fig. 2g, 2h).
pub fn sweep_figures(system: &System, rows: &[ResultRow], p_low_kpa: f64) -> [(&'static str, CurveFigure); 2] {
    [
        (
            "frequency",
            CurveFigure {
                title: format!("{}: actuation frequency (p_low = {p_low_kpa} kPa)", system.name),
                x_desc: "p_high, gauge (kPa)".into(),
                y_desc: "actuation frequency f (Hz)".into(),
                curves: sweep_curves(rows, |r| r.frequency_hz),
            },
        ),
        (
            "energy",
            CurveFigure {
                title: format!("{}: energy per cycle (p_low = {p_low_kpa} kPa)", system.name),
                x_desc: "p_high, gauge (kPa)".into(),
                y_desc: "energy per cycle e (mWh/cycle)".into(),
                curves: sweep_curves(rows, |r| r.energy_mwh_per_cycle),
            },
        ),
    ]
}
