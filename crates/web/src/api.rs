//! The playground's compute contract (docs/web-api.md, issue 12): JSON text in,
//! JSON text out. The WebAssembly exports (`wasm.rs`) and `airloop serve`'s JSON API call
//! exactly these functions, so the page gets the same numbers from either engine.
//!
//! Everything here is plain Rust over `airloop_lab`: no rayon (the lab is built without it),
//! no file I/O (systems come as text, embedded ones from `airloop_config::embedded`).
//! No function panics on any input: a bad request is an `{"ok": false, "error": …}` object
//! whose message is the command line's text for the same mistake.

use airloop_config::{ConfigError, Program, System, edit};
use airloop_control::{ControlError, Mechanism};
use airloop_engine::{IntegratorKind, Limits, Options, Trace, TraceColumns};
use airloop_lab::{Experiment, LabError, ResultRow, RowContent, RunResult, SweepGrid};
use serde::Serialize;
use serde::ser::{SerializeMap, Serializer};
use serde_json::{Map, Value, json};

/// Samples per second kept in a returned trace unless the request says otherwise: a 60 s
/// run is then 12,000 points per curve, more than a plot is wide.
pub const DEFAULT_TRACE_HZ: f64 = 200.0;
/// At most the indicators' own record rate (`Experiment::indicator_rate_hz`): a finer trace
/// would only repeat samples.
pub const MAX_TRACE_HZ: f64 = 1000.0;
/// The most runs a sweep may have: `airloop sweep`'s default `--max-runs` (there is no way
/// to raise it here; a larger grid is a job for the command line).
pub const MAX_SWEEP_RUNS: usize = airloop_lab::DEFAULT_MAX_SWEEP_RUNS;
/// The most points a p_high range may expand to, counted before the list is built.
pub const MAX_SWEEP_AXIS_POINTS: usize = 1_000_000;

/// What went wrong with a request: the command line's message, and where in the system file
/// when that is known (the page marks the line).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ApiError {
    pub message: String,
    pub path: Option<String>,
    pub line: Option<usize>,
    pub column: Option<usize>,
}

impl ApiError {
    fn msg(message: impl Into<String>) -> Self {
        ApiError {
            message: message.into(),
            path: None,
            line: None,
            column: None,
        }
    }

    fn at(path: &str, message: impl Into<String>) -> Self {
        ApiError {
            path: Some(path.into()),
            ..ApiError::msg(message)
        }
    }
}

impl From<ConfigError> for ApiError {
    /// The message as `airloop` prints it (`file:line:column: path: message`), and the
    /// position separately.
    fn from(e: ConfigError) -> Self {
        ApiError {
            message: e.to_string(),
            path: e.path.clone(),
            line: e.line,
            column: e.column,
        }
    }
}

/// `{"ok":false,"error":{...}}`, written in this order by hand so that [`is_error`] can tell
/// an error from its first bytes (a success starts `{"ok":true` or with another key).
fn error_json(e: ApiError) -> String {
    let e = serde_json::to_string(&e).unwrap_or_else(|_| r#"{"message":"error"}"#.into());
    format!(r#"{{"ok":false,"error":{e}}}"#)
}

/// Whether an answer of this module is an error object (`airloop serve` gives it a 4xx),
/// without parsing a possibly large answer.
pub fn is_error(answer: &str) -> bool {
    answer.starts_with(r#"{"ok":false"#)
}

fn answer<T: Serialize>(r: Result<T, ApiError>) -> String {
    match r.and_then(|v| serde_json::to_string(&v).map_err(|e| ApiError::msg(format!("cannot write the answer: {e}"))))
    {
        Ok(text) => text,
        Err(e) => error_json(e),
    }
}

/// Runs `f`, turning a panic (a bug: no input should cause one) into an error object, so
/// that `airloop serve` answers instead of dropping the connection. (In the wasm build a
/// panic aborts the module; the page reports it.)
fn guarded(f: impl FnOnce() -> String + std::panic::UnwindSafe) -> String {
    std::panic::catch_unwind(f).unwrap_or_else(|p| {
        let what = p
            .downcast_ref::<String>()
            .map(String::as_str)
            .or_else(|| p.downcast_ref::<&str>().copied())
            .unwrap_or("unknown");
        error_json(ApiError::msg(format!("internal error (please report it): {what}")))
    })
}

// ---------------------------------------------------------------------------------------------
// systems() and system_toml(name)

/// `[{"name": …, "description": …}, …]`: the embedded systems, the default first.
pub fn systems() -> String {
    guarded(|| {
        let list: Vec<Value> = airloop_config::embedded()
            .iter()
            .map(|(name, text)| {
                let description = airloop_config::parse(text, name)
                    .map(|s| s.description)
                    .unwrap_or_else(|e| format!("(does not load: {e})"));
                json!({"name": name, "description": description})
            })
            .collect();
        Value::Array(list).to_string()
    })
}

/// `{"ok": true, "toml": …, "label": "embedded:NAME"}` for an embedded system; the label is
/// what error messages name the file by (as `airloop` names it).
pub fn system_toml(name: &str) -> String {
    guarded(|| {
        answer(match airloop_config::embedded().iter().find(|(n, _)| *n == name) {
            Some((n, text)) => Ok(json!({"ok": true, "toml": text, "label": format!("embedded:{n}")})),
            None => {
                let names: Vec<&str> = airloop_config::embedded().iter().map(|(n, _)| *n).collect();
                Err(ApiError::msg(format!(
                    "no embedded system named '{name}'; embedded systems: {}",
                    names.join(", ")
                )))
            }
        })
    })
}

// ---------------------------------------------------------------------------------------------
// Requests

/// The fields of a simulate or sweep request (docs/web-api.md); unknown fields are refused, so a
/// misspelt one is not silently ignored.
#[derive(Debug, Default, serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct Request {
    toml: String,
    #[serde(default)]
    label: Option<String>,
    /// System-file paths → values (`"controller.p_high": "75 kPa"`), applied in key order.
    #[serde(default)]
    set: Map<String, Value>,
    #[serde(default)]
    mechanisms: Option<Vec<String>>,
    #[serde(default)]
    duration_s: Option<f64>,
    #[serde(default)]
    trace_hz: Option<f64>,
    /// Sweeps only: a list of pressures, or `{"from", "to", "step"}`.
    #[serde(default)]
    p_high: Option<Value>,
    /// `"full"` (every field, the default) or `"core"` (`airloop sweep --row`): a sweep's
    /// rows, or a simulation's runs.
    #[serde(default)]
    row: Option<String>,
}

/// The request's `row`: full rows unless it says `core`.
fn row_content(req: &Request) -> Result<RowContent, ApiError> {
    match &req.row {
        Some(row) => row.parse().map_err(|e: String| ApiError::at("row", e)),
        None => Ok(RowContent::Full),
    }
}

fn parse_request(req_json: &str) -> Result<Request, ApiError> {
    serde_json::from_str(req_json).map_err(|e| ApiError::msg(format!("the request is not valid: {e}")))
}

/// The label error messages name the file by.
fn label_of(req: &Request) -> &str {
    req.label
        .as_deref()
        .filter(|l| !l.trim().is_empty())
        .unwrap_or("system.toml")
}

/// A `set` value as `airloop_config::edit` takes it: text with a unit, a number in SI
/// (pressures gauge Pa), an integer or a boolean, as Python's `System.set` takes them.
fn edit_value(key: &str, v: &Value) -> Result<edit::Value, ApiError> {
    Ok(match v {
        Value::String(s) => edit::Value::Text(s.clone()),
        Value::Bool(b) => edit::Value::Bool(*b),
        Value::Number(n) => match n.as_i64() {
            Some(i) => edit::Value::Integer(i),
            None => edit::Value::Number(n.as_f64().unwrap_or(f64::NAN)),
        },
        other => {
            return Err(ApiError::at(
                key,
                format!("set {key} = {other}: give text with a unit (\"75 kPa\"), a number in SI units or a boolean"),
            ));
        }
    })
}

/// The system file with the request's `set` edits applied, in key order, by config's one
/// path-editing rule (`airloop_config::edit`, shared with Python's `System.set`). The file's
/// own errors come first, at their lines; the edited text keeps the file's layout, so an
/// error in an edited value is at that value's line.
fn edited_text(req: &Request, label: &str) -> Result<String, ApiError> {
    if req.set.is_empty() {
        return Ok(req.toml.clone());
    }
    let mut table: toml::Table = match toml::from_str(&req.toml) {
        Ok(t) => t,
        Err(_) => {
            return Err(match airloop_config::parse(&req.toml, label) {
                Err(e) => e.into(),
                Ok(_) => ApiError::msg(format!("{label}: the file is not a TOML table")),
            });
        }
    };
    let mut doc: Option<toml_edit::DocumentMut> = req.toml.parse().ok();
    for (key, v) in &req.set {
        let bad = |m: String| ApiError::at(key, format!("{label}: {key}: {m}"));
        let path = edit::canonical(&table, key).map_err(bad)?;
        edit::set(&mut table, &path, edit_value(key, v)?).map_err(bad)?;
        let new = edit::get(&table, &path);
        // Layout kept where the path can be followed in the document; else (never expected)
        // the whole file is written anew below.
        if place(doc.as_mut(), &path, new).is_none() {
            doc = None;
        }
    }
    match doc {
        Some(d) => Ok(d.to_string()),
        None => {
            toml::to_string(&table).map_err(|e| ApiError::msg(format!("{label}: cannot write the edited file: {e}")))
        }
    }
}

/// Writes `value` at `path` (a canonical path of `edit`) into the layout-keeping document,
/// keeping the old value's comment; `None` when the path cannot be followed there.
fn place(doc: Option<&mut toml_edit::DocumentMut>, path: &str, value: Option<toml::Value>) -> Option<()> {
    use toml_edit::TableLike;
    let new: toml_edit::Value = value?.to_string().parse().ok()?;
    let segs = edit::segments(path);
    let (last, heads) = segs.split_last()?;
    let mut t: &mut dyn TableLike = doc?.as_table_mut();
    let mut i = 0;
    // An entry of a list by its index or its `name`, as `edit` finds it.
    let find = |names: Vec<Option<&str>>, key: &str| match key.parse::<usize>() {
        Ok(k) => (k < names.len()).then_some(k),
        Err(_) => names.iter().position(|n| *n == Some(key)),
    };
    while i < heads.len() {
        let item = t.get_mut(&heads[i])?;
        if item.is_array_of_tables() {
            let aot = item.as_array_of_tables_mut()?;
            let names = aot.iter().map(|e| e.get("name").and_then(|n| n.as_str())).collect();
            let pos = find(names, heads.get(i + 1)?)?;
            t = aot.get_mut(pos)?;
            i += 2;
        } else if item.is_array() {
            let arr = item.as_array_mut()?;
            let names = arr
                .iter()
                .map(|e| e.as_inline_table().and_then(|t| t.get("name")).and_then(|n| n.as_str()))
                .collect();
            let pos = find(names, heads.get(i + 1)?)?;
            t = arr.get_mut(pos)?.as_inline_table_mut()?;
            i += 2;
        } else {
            t = item.as_table_like_mut()?;
            i += 1;
        }
    }
    match t.get_mut(last) {
        Some(item) => {
            let old = item.as_value_mut()?;
            let decor = old.decor().clone();
            *old = new;
            *old.decor_mut() = decor;
        }
        None => {
            t.insert(last, toml_edit::Item::Value(new));
        }
    }
    Some(())
}

/// A loaded request: the edited file, its system, what runs, and the base experiment.
struct Prepared {
    text: String,
    system: System,
    /// Templates to run; empty: the system's own phase list.
    mechanisms: Vec<Mechanism>,
    base: Experiment,
}

/// The mechanisms asked for, each one the system's layout supports (`airloop compare
/// --mechanism`'s check and message); none asked: all it supports.
fn checked_mechanisms(system: &System, asked: &[String]) -> Result<Vec<Mechanism>, ApiError> {
    let supported = system.mechanisms();
    let mut out: Vec<Mechanism> = Vec::new();
    for name in asked {
        let m: Mechanism = name.parse().map_err(|_| {
            let allowed: Vec<&str> = Mechanism::ALL.iter().map(|m| m.as_str()).collect();
            ApiError::at(
                "mechanisms",
                format!("unknown mechanism '{name}'; allowed: {}", allowed.join(", ")),
            )
        })?;
        system
            .check_mechanism(m)
            .map_err(|msg| ApiError::at("mechanisms", msg))?;
        if !out.contains(&m) {
            out.push(m);
        }
    }
    if asked.is_empty() {
        return Ok(supported);
    }
    Ok(out)
}

/// The working point of `exp` checked for `mechanism` by control's one threshold check,
/// before anything runs; the error names the file's key.
fn check_thresholds(system: &System, exp: &Experiment, mechanism: Mechanism, label: &str) -> Result<(), ApiError> {
    exp.thresholds(system).validate(mechanism).map_err(|e| {
        let path = match &e {
            ControlError::BadThreshold { field, .. } => Some(format!("controller.{}", field.key())),
            _ => None,
        };
        ApiError {
            message: format!(
                "{label}: {}for {}: {e}",
                path.as_ref().map(|p| format!("{p}: ")).unwrap_or_default(),
                mechanism.as_str().to_ascii_uppercase()
            ),
            path,
            line: None,
            column: None,
        }
    })
}

/// Parses and edits the system, picks what runs (as `airloop compare` does: a file's own
/// phase list unless templates are asked for), and builds the base experiment with the
/// command line's defaults (the engine's limits, the window halved for a short run).
fn prepare(req: &Request, sweep: bool) -> Result<Prepared, ApiError> {
    let label = label_of(req);
    let text = edited_text(req, label)?;
    let system = airloop_config::parse(&text, label)?;
    let asked = req.mechanisms.as_deref().unwrap_or_default();
    let custom = !sweep && asked.is_empty() && system.default_program() == Program::Custom;
    let mechanisms = if custom {
        Vec::new()
    } else {
        checked_mechanisms(&system, asked)?
    };
    let first = mechanisms.first().copied().unwrap_or(system.controller.mechanism);
    let mut base = Experiment::from_system(&system, first);
    base.custom = custom;
    // `airloop` runs with the engine's limits unless raised by a flag; there are no flags here.
    base.options.limits = Limits::default();
    if let Some(d) = req.duration_s {
        if !(d.is_finite() && d > 0.0) {
            return Err(ApiError::at(
                "duration_s",
                format!("duration_s = {d}: the simulated time must be a positive number of seconds"),
            ));
        }
        base.options.duration_s = d;
    }
    base.fit_window_to_duration();
    if !sweep {
        for m in &mechanisms {
            check_thresholds(
                &system,
                &Experiment {
                    mechanism: *m,
                    ..base.clone()
                },
                *m,
                label,
            )?;
        }
    }
    Ok(Prepared {
        text,
        system,
        mechanisms,
        base,
    })
}

// ---------------------------------------------------------------------------------------------
// simulate(req)

/// A JSON object with its keys in the given order (serde_json's own map sorts them; the page
/// lists nodes and valves in the file's order).
struct Ordered<'a, T>(Vec<(&'a str, T)>);

impl<T: Serialize> Serialize for Ordered<'_, T> {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let mut m = s.serialize_map(Some(self.0.len()))?;
        for (k, v) in &self.0 {
            m.serialize_entry(k, v)?;
        }
        m.end()
    }
}

/// The system as the page needs it: names of the plotted things and the working point
/// (pressures gauge, Pa, against `p_atm_pa`).
fn system_json(p: &Prepared) -> Value {
    let s = &p.system;
    let names = &s.network.nodes;
    let node = |i: usize| names.get(i).map_or_else(String::new, |n| n.name.clone());
    let th = &s.controller.thresholds;
    json!({
        "name": s.name,
        "description": s.description,
        "nodes": names.iter().map(|n| n.name.as_str()).collect::<Vec<_>>(),
        "tank": node(s.layout.tank),
        "chambers": s.layout.chambers.iter().map(|c| node(c.sensor)).collect::<Vec<_>>(),
        "valves": s.network.valves.iter().map(|v| v.name.as_str()).collect::<Vec<_>>(),
        "mechanisms": s.mechanisms().iter().map(|m| m.as_str()).collect::<Vec<_>>(),
        "custom_phases": s.controller.phases.is_some(),
        "p_atm_pa": th.p_atm_pa,
        "p_high_pa": th.p_high_gauge_pa(),
        "p_low_pa": th.p_low_gauge_pa(),
        "dp_pa": th.dp_recirc_pa,
        "duration_s": p.base.options.duration_s,
    })
}

/// Rounds for the returned trace only (indicators are computed before, at full precision):
/// 0.1 Pa, Γ to 1e-5 and t to 1 µs are below what a plot shows, and halve the JSON.
/// `per_unit` is the inverse of the step (1e4 for 1e-4), an exact integer: dividing by it
/// gives the double nearest the decimal, whose shortest text is that decimal ("1.2346";
/// multiplying by 1e-4, not exact in binary, can give "1.2346000000000001").
fn round_to(x: f64, per_unit: f64) -> f64 {
    (x * per_unit).round() / per_unit
}

/// A run's trace as the page plots it: gauge kPa per node, command (0/1) and open degree per
/// valve, keys in the file's order.
#[derive(Serialize)]
struct TraceOut<'a> {
    t_s: Vec<f64>,
    p_gauge_kpa: Ordered<'a, Vec<f64>>,
    command: Ordered<'a, Vec<u8>>,
    open_degree: Ordered<'a, Vec<f64>>,
}

/// The trace at about `hz` samples per second: the first recorded sample at or after each
/// multiple of 1/hz (so a non-uniform record is thinned the same way), gauge kPa.
fn trace_out(trace: &Trace, p_atm_pa: f64, hz: f64) -> TraceOut<'_> {
    let dt = 1.0 / hz;
    let t0 = trace.t_s.first().copied().unwrap_or(0.0);
    let mut keep = Vec::new();
    let mut next = t0;
    for (i, &t) in trace.t_s.iter().enumerate() {
        // 1e-9 of a period: a sample on a period boundary up to round-off counts as on it.
        if t >= next - 1e-9 * dt {
            keep.push(i);
            next = t0 + (((t - t0) / dt + 1e-9).floor() + 1.0) * dt;
        }
    }
    let pick = |col: &[f64], f: &dyn Fn(f64) -> f64| keep.iter().map(|&i| f(col[i])).collect::<Vec<f64>>();
    TraceOut {
        t_s: pick(&trace.t_s, &|t| round_to(t, 1e6)),
        p_gauge_kpa: Ordered(
            trace
                .node_names
                .iter()
                .zip(&trace.p_abs_pa)
                .map(|(n, col)| (n.as_str(), pick(col, &|p| round_to((p - p_atm_pa) / 1e3, 1e4))))
                .collect(),
        ),
        command: Ordered(
            trace
                .valve_names
                .iter()
                .zip(&trace.command)
                .map(|(n, col)| (n.as_str(), keep.iter().map(|&i| u8::from(col[i])).collect()))
                .collect(),
        ),
        open_degree: Ordered(
            trace
                .valve_names
                .iter()
                .zip(&trace.gamma)
                .map(|(n, col)| (n.as_str(), pick(col, &|g| round_to(g, 1e5))))
                .collect(),
        ),
    }
}

/// One entry of `runs`: a row and its trace, or the run's error (`stall` says whether it
/// stalled; a stalled run keeps its trace up to the stall).
#[derive(Serialize)]
struct RunOut<'a> {
    mechanism: &'a str,
    #[serde(skip_serializing_if = "Option::is_none")]
    row: Option<&'a ResultRow>,
    #[serde(skip_serializing_if = "Option::is_none")]
    error: Option<String>,
    #[serde(skip_serializing_if = "Option::is_none")]
    stall: Option<bool>,
    #[serde(skip_serializing_if = "Option::is_none")]
    trace: Option<TraceOut<'a>>,
}

/// The answer of `simulate`, serialized straight to text (a trace is tens of thousands of
/// numbers: no `serde_json::Value` tree in between). `ok` first: see [`is_error`].
#[derive(Serialize)]
struct SimulateOut<'a> {
    ok: bool,
    toml: &'a str,
    system: Value,
    runs: Vec<RunOut<'a>>,
    vs_dido: Vec<Value>,
}

/// The stall message of a run, as `airloop compare` prints it in the row's note.
fn stall_message(r: &RunResult) -> Option<String> {
    r.stall()
        .map(|_| r.row.note.clone().unwrap_or_else(|| "stalled".into()))
}

/// A lab error in the command line's words (`airloop compare` prefixes the mechanism).
fn lab_message(label: &str, e: &LabError) -> String {
    format!("{}: {e}", upper(label))
}

fn upper(label: &str) -> String {
    if label == Program::Custom.label() {
        label.into()
    } else {
        label.to_ascii_uppercase()
    }
}

/// `(x / reference − 1) · 100`, `None` when there is nothing to compare with.
fn change_pct(x: f64, reference: f64) -> Option<f64> {
    let c = (x / reference - 1.0) * 100.0;
    c.is_finite().then_some(c)
}

fn trace_hz(req: &Request) -> Result<f64, ApiError> {
    let hz = req.trace_hz.unwrap_or(DEFAULT_TRACE_HZ);
    if !(hz.is_finite() && hz > 0.0 && hz <= MAX_TRACE_HZ) {
        return Err(ApiError::at(
            "trace_hz",
            format!("trace_hz = {hz}: give the samples per second to keep, above 0 and at most {MAX_TRACE_HZ}"),
        ));
    }
    Ok(hz)
}

fn simulate_answer(req_json: &str) -> String {
    let (p, hz, results) = match simulate_runs(req_json) {
        Ok(x) => x,
        Err(e) => return error_json(e),
    };
    let p_atm = p.system.network.air.p_atm_pa;
    let programs: Vec<Program> = if p.mechanisms.is_empty() {
        vec![Program::Custom]
    } else {
        p.mechanisms.iter().map(|m| Program::Template(*m)).collect()
    };
    let mut runs = Vec::new();
    let mut rows: Vec<&ResultRow> = Vec::new();
    for (program, (r, trace)) in programs.iter().zip(&results) {
        let label = program.label();
        runs.push(match r {
            Ok(r) => {
                let trace = trace.as_ref().map(|t| trace_out(t, p_atm, hz));
                match stall_message(r) {
                    Some(msg) => RunOut {
                        mechanism: label,
                        row: None,
                        error: Some(msg),
                        stall: Some(true),
                        trace,
                    },
                    None => {
                        rows.push(&r.row);
                        RunOut {
                            mechanism: label,
                            row: Some(&r.row),
                            error: None,
                            stall: None,
                            trace,
                        }
                    }
                }
            }
            Err(e) => RunOut {
                mechanism: label,
                row: None,
                error: Some(lab_message(label, e)),
                stall: Some(false),
                trace: None,
            },
        });
    }
    let dido = rows.iter().find(|r| r.mechanism == Mechanism::Dido.as_str());
    let vs_dido: Vec<Value> = match dido {
        Some(d) => rows
            .iter()
            .filter(|r| r.mechanism != d.mechanism)
            .map(|r| {
                json!({
                    "mechanism": r.mechanism,
                    "f_change_pct": change_pct(r.frequency_hz, d.frequency_hz),
                    "e_change_pct": change_pct(r.energy_mwh_per_cycle, d.energy_mwh_per_cycle),
                    "power_change_pct": change_pct(r.power_w, d.power_w),
                })
            })
            .collect(),
        None => Vec::new(),
    };
    answer(Ok(SimulateOut {
        ok: true,
        toml: &p.text,
        system: system_json(&p),
        runs,
        vs_dido,
    }))
}

/// One result per program run, with the trace the page plots (`None` where the run failed).
type Results = Vec<(Result<RunResult, LabError>, Option<Trace>)>;

/// The request's runs: (the prepared request, the trace rate, the results).
fn simulate_runs(req_json: &str) -> Result<(Prepared, f64, Results), ApiError> {
    let req = parse_request(req_json)?;
    if req.p_high.is_some() {
        return Err(ApiError::at(
            "p_high",
            "p_high is the axis of a sweep (sweep_size, sweep_point); to simulate at another p_high, set \"controller.p_high\"",
        ));
    }
    let hz = trace_hz(&req)?;
    let mut p = prepare(&req, false)?;
    p.base.core_only = row_content(&req)?.core_only();
    // The runs of `airloop compare` (lab::compare: the base with each mechanism in turn).
    let exps: Vec<Experiment> = if p.mechanisms.is_empty() {
        vec![p.base.clone()]
    } else {
        p.mechanisms
            .iter()
            .map(|m| Experiment {
                mechanism: *m,
                ..p.base.clone()
            })
            .collect()
    };
    let results = exps.iter().map(|e| page_run(&p.system, e, hz)).collect();
    Ok((p, hz, results))
}

/// One run as the page shows it: the row `airloop compare` prints for `exp` (with plots, so
/// the whole trace kept), and the trace at `hz`.
///
/// The command line computes the row from its whole trace, recorded with every column at the
/// indicators' rate; the indicators read only the trailing window of it, which the lab's
/// late windowed run records alone (the same simulation: recording only reads the
/// integrator's interpolant, so what is recorded does not change the run). So the row comes
/// from that run, and the plot from its record and a second run of the same simulation up to
/// where that record begins, recorded at `hz`: together about half the work of the whole
/// trace at the indicators' rate, thinned afterwards. A core row's record holds no Γ (nor the
/// volumes and flows whose evaluation at every sample is most of a full record's cost), so its
/// plot is a second run of the whole simulation at `hz`: the same samples at the same times,
/// the same values. At that rate (the CSV download) the whole trace is the one run needed. A
/// file that sets its own record rate or start (`[simulation] record_rate`, `record_from`) has
/// the command line compute its indicators from that record instead: it runs as the command
/// line does.
fn page_run(system: &System, exp: &Experiment, hz: f64) -> (Result<RunResult, LabError>, Option<Trace>) {
    let o = &exp.options;
    let cli_record = o.record_hz.is_none_or(|r| r == exp.indicator_rate_hz) && o.record_from_s == 0.0;
    if !cli_record || hz >= exp.indicator_rate_hz {
        let full = Experiment {
            full_trace: true,
            ..exp.clone()
        };
        let mut r = airloop_lab::run(system, &full);
        let trace = r.as_mut().ok().and_then(|r| r.outcome.trace.take());
        return (r, trace);
    }
    let windowed = Experiment {
        full_trace: false,
        ..exp.clone()
    };
    let mut r = airloop_lab::run_late_record(system, &windowed);
    let trace = match r.as_mut() {
        // A stalled run's record may hold nothing of the stall, and a core row's holds no Γ:
        // their plot is run whole.
        Ok(res) => {
            let late = (res.stall().is_none() && !exp.core_only)
                .then(|| res.outcome.trace.take())
                .flatten();
            plot_trace(system, exp, hz, late)
        }
        Err(_) => None,
    };
    (r, trace)
}

/// The plot of `exp` from its start: `late`, the record of its end (every column, at the
/// indicators' rate; `trace_out` thins it), after a run of the same simulation up to where
/// that begins, recorded at `hz` (a stalled run up to its stall). `None` if that run fails,
/// which the run of the same simulation done first would have shown.
fn plot_trace(system: &System, exp: &Experiment, hz: f64, late: Option<Trace>) -> Option<Trace> {
    let until_s = late
        .as_ref()
        .map_or(exp.options.duration_s, |t| t.t_s.first().copied().unwrap_or(0.0));
    if until_s <= 0.0 {
        return late;
    }
    // The integrator's steps do not look ahead: only the last, cut at the run's end, differs
    // from the whole run's. Two steps on, the samples before `until_s` are the whole run's.
    let step_s = match exp.options.integrator {
        IntegratorKind::Rk4Fixed { h_s } => h_s,
        _ => exp.options.tolerances.h_max_s,
    };
    let opts = Options {
        duration_s: (until_s + 2.0 * step_s).min(exp.options.duration_s),
        record_hz: Some(hz),
        record_from_s: 0.0,
        trace_columns: TraceColumns::All,
        record_tail: None,
        ..exp.options.clone()
    };
    let mut controller = system.controller(exp.program(), &exp.thresholds(system)).ok()?;
    let early = airloop_engine::simulate(&system.network, &mut controller, &opts)
        .ok()?
        .trace?;
    let Some(late) = late else { return Some(early) };
    // The plotted columns of both, the early run's up to (not at) the record's first sample.
    let keep = early.t_s.partition_point(|&t| t < until_s);
    let join = |a: &[f64], b: &[f64]| [&a[..keep], b].concat();
    Some(Trace {
        t_s: join(&early.t_s, &late.t_s),
        p_abs_pa: early
            .p_abs_pa
            .iter()
            .zip(&late.p_abs_pa)
            .map(|(a, b)| join(a, b))
            .collect(),
        gamma: early.gamma.iter().zip(&late.gamma).map(|(a, b)| join(a, b)).collect(),
        command: early
            .command
            .iter()
            .zip(&late.command)
            .map(|(a, b)| [&a[..keep], b.as_slice()].concat())
            .collect(),
        node_names: late.node_names,
        valve_names: late.valve_names,
        ..Trace::default()
    })
}

/// Simulates the request's system (WEB_API.md `simulate`): every mechanism asked for, each
/// with its indicator row (the fields of `airloop compare --json`) and its trace.
pub fn simulate(req_json: &str) -> String {
    guarded(|| simulate_answer(req_json))
}

// ---------------------------------------------------------------------------------------------
// sweep_size(req) and sweep_point(req, i)

/// A pressure of a sweep axis, gauge Pa against `p_atm_pa` (`abs` allowed, as on the
/// command line).
fn axis_pressure(text: &str, p_atm_pa: f64) -> Result<f64, ApiError> {
    airloop_config::units::pressure_gauge(text.trim(), p_atm_pa)
        .map_err(|e| ApiError::at("p_high", format!("p_high '{}': {e}", text.trim())))
}

/// The p_high axis: a list of pressures, or `{"from", "to", "step"}` expanded as `airloop
/// sweep --p-high FROM..TO:STEP` does (TO included when the steps land on it up to round-off),
/// counted before the list is built.
fn p_high_axis(v: Option<&Value>, p_atm_pa: f64) -> Result<Vec<f64>, ApiError> {
    let text = |v: &Value, what: &str| -> Result<String, ApiError> {
        v.as_str().map(String::from).ok_or_else(|| {
            ApiError::at(
                "p_high",
                format!("p_high {what} = {v}: give a pressure with its unit as a string, e.g. \"50 kPa\""),
            )
        })
    };
    match v {
        None | Some(Value::Null) => Err(ApiError::at(
            "p_high",
            "a sweep needs p_high: a list [\"50 kPa\", \"60 kPa\"] or {\"from\": \"50 kPa\", \"to\": \"100 kPa\", \"step\": \"5 kPa\"}",
        )),
        Some(Value::Array(a)) => {
            if a.len() > MAX_SWEEP_AXIS_POINTS {
                return Err(ApiError::at(
                    "p_high",
                    format!(
                        "p_high has {} values; at most {MAX_SWEEP_AXIS_POINTS} are allowed",
                        a.len()
                    ),
                ));
            }
            a.iter()
                .enumerate()
                .map(|(i, v)| axis_pressure(&text(v, &format!("[{i}]"))?, p_atm_pa))
                .collect()
        }
        Some(Value::Object(o)) => {
            if let Some(k) = o.keys().find(|k| !["from", "to", "step"].contains(&k.as_str())) {
                return Err(ApiError::at(
                    "p_high",
                    format!("p_high has an unknown key '{k}'; a range has from, to and step"),
                ));
            }
            let get = |k: &str| {
                o.get(k)
                    .ok_or_else(|| {
                        ApiError::at(
                            "p_high",
                            format!("the p_high range has no '{k}': give from, to and step"),
                        )
                    })
                    .and_then(|v| text(v, k))
            };
            let (from_t, to_t, step_t) = (get("from")?, get("to")?, get("step")?);
            let (lo, hi) = (axis_pressure(&from_t, p_atm_pa)?, axis_pressure(&to_t, p_atm_pa)?);
            let step = airloop_config::units::pressure_difference(step_t.trim())
                .map_err(|e| ApiError::at("p_high", format!("p_high step '{}': {e}", step_t.trim())))?;
            let range = format!("{from_t}..{to_t}:{step_t}");
            let n = airloop_lab::range_points(&range, lo, hi, step, MAX_SWEEP_AXIS_POINTS)
                .map_err(|e| ApiError::at("p_high", e))?;
            Ok((0..n).map(|i| lo + i as f64 * step).collect())
        }
        Some(v) => Err(ApiError::at(
            "p_high",
            format!("p_high = {v}: give a list of pressures or {{\"from\", \"to\", \"step\"}}"),
        )),
    }
}

/// A sweep's grid (as `airloop sweep` builds it: the request's mechanisms or all the system
/// supports, × p_high, at the system's Δp) and its base experiment (no full trace).
struct Sweep {
    system: System,
    grid: SweepGrid,
    base: Experiment,
    runs: usize,
    label: String,
}

fn prepare_sweep(req_json: &str) -> Result<Sweep, ApiError> {
    let req = parse_request(req_json)?;
    trace_hz(&req)?;
    let mut p = prepare(&req, true)?;
    p.base.core_only = row_content(&req)?.core_only();
    let label = label_of(&req).to_string();
    let grid = SweepGrid {
        mechanisms: p.mechanisms,
        p_high_pa: p_high_axis(req.p_high.as_ref(), p.base.p_atm_pa)?,
        dp_pa: vec![p.base.dp_pa],
    };
    let runs = grid.runs().filter(|&n| n <= MAX_SWEEP_RUNS).ok_or_else(|| {
        let n = grid.runs().map_or("more than 2^64".to_string(), |n| n.to_string());
        ApiError::at(
            "p_high",
            format!(
                "the sweep has {n} runs ({} mechanism(s) × {} p_high); at most {MAX_SWEEP_RUNS} are allowed: use fewer points",
                grid.mechanisms.len(),
                grid.p_high_pa.len()
            ),
        )
    })?;
    if runs == 0 {
        return Err(ApiError::at(
            "p_high",
            "the sweep has no runs: give at least one p_high and one mechanism",
        ));
    }
    // Every point checked for its own mechanism before the first run (as `airloop sweep`).
    for m in &grid.mechanisms {
        for &ph in &grid.p_high_pa {
            let e = Experiment {
                mechanism: *m,
                p_high_pa: ph,
                ..p.base.clone()
            };
            check_thresholds(&p.system, &e, *m, &label).map_err(|err| ApiError {
                message: format!(
                    "{} at p_high = {} kPa, Δp = {} kPa: {}",
                    m.as_str().to_ascii_uppercase(),
                    ph / 1e3,
                    e.dp_pa / 1e3,
                    err.message
                ),
                path: Some("p_high".into()),
                ..err
            })?;
        }
    }
    Ok(Sweep {
        system: p.system,
        grid,
        base: p.base,
        runs,
        label,
    })
}

/// `{"ok": true, "runs": N}`: the number of runs of the request's sweep, checked whole
/// (every point's working point) before the page starts on it.
pub fn sweep_size(req_json: &str) -> String {
    guarded(|| answer(prepare_sweep(req_json).map(|s| json!({"ok": true, "runs": s.runs}))))
}

/// The experiment at position `i` of the grid's order (mechanism, then p_high; one Δp), built
/// by the lab's own rule from a one-point grid so that the whole list is never made.
fn experiment_at(s: &Sweep, i: usize) -> Experiment {
    let n = s.grid.p_high_pa.len();
    let point = SweepGrid {
        mechanisms: vec![s.grid.mechanisms[i / n]],
        p_high_pa: vec![s.grid.p_high_pa[i % n]],
        dp_pa: s.grid.dp_pa.clone(),
    };
    point.experiments(&s.base).remove(0)
}

/// The answer of `sweep_point`; the row's fields in the order `airloop sweep --json` has them.
#[derive(Serialize)]
struct PointOut {
    ok: bool,
    i: usize,
    row: ResultRow,
}

fn sweep_point_value(req_json: &str, i: usize) -> Result<PointOut, ApiError> {
    let s = prepare_sweep(req_json)?;
    if i >= s.runs {
        return Err(ApiError::msg(format!(
            "run {i} is not in the sweep: it has {} runs, numbered from 0",
            s.runs
        )));
    }
    let e = experiment_at(&s, i);
    match airloop_lab::run_row(&s.system, &e) {
        Ok(row) => Ok(PointOut { ok: true, i, row }),
        // As `airloop sweep` fails on a failed run, with the point named; the page shows it.
        Err(err) => Err(ApiError::msg(format!(
            "{}: {} at p_high = {} kPa, Δp = {} kPa: {}",
            s.label,
            e.mechanism.as_str().to_ascii_uppercase(),
            e.p_high_pa / 1e3,
            e.dp_pa / 1e3,
            err
        ))),
    }
}

/// `{"ok": true, "row": …}`: run `i` (from 0) of the request's sweep, the row `airloop sweep
/// --json` gives for it.
pub fn sweep_point(req_json: &str, i: usize) -> String {
    guarded(|| answer(sweep_point_value(req_json, i)))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn db() -> &'static str {
        airloop_config::embedded()[0].1
    }

    #[test]
    fn errors_are_told_from_answers_by_their_first_bytes() {
        let e = error_json(ApiError::at("p_high", "no"));
        assert!(is_error(&e));
        let v: Value = serde_json::from_str(&e).unwrap();
        assert_eq!(
            v,
            json!({"ok": false, "error": {"message": "no", "path": "p_high", "line": null, "column": null}})
        );
        assert!(!is_error(&system_toml("double_bellows")));
        assert!(is_error(&system_toml("nope")));
        assert!(is_error(&simulate("{")));
    }

    #[test]
    fn ordered_maps_keep_their_order() {
        let s = serde_json::to_string(&Ordered(vec![("tank", 1), ("c1", 2), ("a", 3)])).unwrap();
        assert_eq!(s, r#"{"tank":1,"c1":2,"a":3}"#);
    }

    #[test]
    fn a_range_expands_as_the_command_line_does() {
        let v = json!({"from": "50 kPa", "to": "60 kPa", "step": "2.5 kPa"});
        assert_eq!(
            p_high_axis(Some(&v), 101_325.0).unwrap(),
            vec![50e3, 52.5e3, 55e3, 57.5e3, 60e3]
        );
        // 0.1 steps do not land exactly on 0.3 in binary; the end is kept all the same
        let v = json!({"from": "0 kPa", "to": "0.3 kPa", "step": "0.1 kPa"});
        assert_eq!(p_high_axis(Some(&v), 101_325.0).unwrap().len(), 4);
        let huge = json!({"from": "0 kPa", "to": "100 kPa", "step": "1e-300 Pa"});
        let e = p_high_axis(Some(&huge), 101_325.0).unwrap_err();
        assert!(e.message.contains("at most 1000000"), "{}", e.message);
        let bad = json!(["50 kPa", "fifty"]);
        assert!(
            p_high_axis(Some(&bad), 101_325.0)
                .unwrap_err()
                .message
                .contains("'fifty'")
        );
        let abs = json!(["176.325 kPa abs"]);
        assert!((p_high_axis(Some(&abs), 101_325.0).unwrap()[0] - 75e3).abs() < 1e-9);
    }

    #[test]
    fn the_point_at_an_index_is_the_grid_s_own() {
        let req = json!({"toml": db(), "p_high": ["50 kPa", "60 kPa", "70 kPa"]}).to_string();
        let s = prepare_sweep(&req).unwrap();
        let all = s.grid.experiments(&s.base);
        assert_eq!(all.len(), s.runs);
        for (i, e) in all.iter().enumerate() {
            assert_eq!(format!("{:?}", experiment_at(&s, i)), format!("{e:?}"), "run {i}");
        }
    }

    #[test]
    fn a_trace_is_thinned_to_the_asked_rate() {
        let mut t = Trace {
            node_names: vec!["tank".into()],
            valve_names: vec!["v1".into()],
            p_abs_pa: vec![vec![]],
            gamma: vec![vec![]],
            command: vec![vec![]],
            ..Trace::default()
        };
        for i in 0..1001 {
            t.t_s.push(i as f64 * 1e-3);
            t.p_abs_pa[0].push(101_325.0 + i as f64);
            t.gamma[0].push(0.5);
            t.command[0].push(i % 2 == 0);
        }
        let v = serde_json::to_value(trace_out(&t, 101_325.0, 100.0)).unwrap();
        let ts = v["t_s"].as_array().unwrap();
        assert_eq!(ts.len(), 101, "1 s at 100 Hz, both ends");
        assert_eq!(ts[1].as_f64(), Some(0.01));
        assert_eq!(v["p_gauge_kpa"]["tank"][100].as_f64(), Some(1.0));
        assert_eq!(v["command"]["v1"][3].as_u64(), Some(1));
    }
}
