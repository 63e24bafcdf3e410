//! The mutation test of issue 8 ("Clear errors"): every leaf of every shipped system file and
//! every column of a measured log is mutated, and each mutant must end in an error that names
//! the field (TOML path or line; log column and line) and the value, or in a run whose numbers
//! are finite and physical. Never a panic, an abort, or a hang.
//!
//! Each case runs in a child process (this test binary, re-run on its `child` test) under a
//! memory limit, so that an abort (an out-of-memory crash, a stack overflow) or a hang is
//! caught and reported as that case's failure instead of taking the suite down; panics are
//! caught in the child per case. All failures are collected and reported in one assertion.
//!
//! `cargo test --release -p airloop-lab --test mutation -- --nocapture` (about 10 s in release;
//! `AIRLOOP_MUTATION_LOG=FILE` lists every case and its outcome)

use std::collections::BTreeMap;
use std::io::{BufRead, BufReader, Read};
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::process::{Child, Command, Stdio};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::mpsc;
use std::sync::{Arc, Mutex, OnceLock};
use std::time::{Duration, Instant};

use airloop_analysis::{IndicatorConfig, LogCsvOptions, PumpPower, SteadyConfig, analyze, read_log_csv};
use airloop_control::Mechanism;
use airloop_engine::Trace;
use airloop_lab::{Experiment, run};
use toml_edit::{Array, ArrayOfTables, DocumentMut, ImDocument, Item, TableLike, Value};

/// Simulated time of each run of a mutant that loads, s: long enough for the first cycles
/// (valves, pump, controller all act), short enough for thousands of runs.
const RUN_S: f64 = 2.0;
/// A case whose child prints nothing for this long is a hang: a normal case takes
/// milliseconds (the slowest, a 2 s quadruped run, about 20 ms in release).
const CASE_TIMEOUT: Duration = Duration::from_secs(5);
/// Address-space limit of a child, kB: a case that tries to allocate beyond it aborts (and is
/// reported) instead of taking the machine's memory.
const CHILD_MEMORY_KB: u64 = 3_000_000;
/// Cases per child process: a child's start costs about a millisecond.
const BATCH: usize = 250;
const CHILD_ENV: &str = "AIRLOOP_MUTATION_CASES";

// ---------------------------------------------------------------------------------------------
// Cases

#[derive(Clone, Debug, PartialEq)]
enum Seg {
    Key(String),
    Index(usize),
}

fn path_text(path: &[Seg]) -> String {
    let mut s = String::new();
    for seg in path {
        match seg {
            Seg::Key(k) if s.is_empty() => s += k,
            Seg::Key(k) => {
                s += ".";
                s += k;
            }
            Seg::Index(i) => s += &format!("[{i}]"),
        }
    }
    s
}

/// What is done to one leaf.
#[derive(Clone, Debug)]
enum Edit {
    Drop,
    /// Replace the value by this TOML value text.
    Set(String),
}

#[derive(Clone, Debug)]
struct ConfigCase {
    file: usize,
    path: Vec<Seg>,
    /// 1-based line of the leaf in the shipped file.
    line: usize,
    /// The `name` of the nearest enclosing table, or its key (`solenoid`, `valve`), which a
    /// run-time error may name instead of the TOML path.
    owner: Option<String>,
    mutation: &'static str,
    edit: Edit,
    /// Texts any one of which shows that an error names the value given.
    value_marks: Vec<String>,
}

#[derive(Clone, Debug)]
enum LogEdit {
    DropColumn,
    /// Set the cell of the column on every row in `rows` (data-row indices).
    Cell(String),
    /// Remove data rows (a gap in time).
    Gap,
    /// Cut the file inside the last line's cell of this column.
    Truncate,
}

#[derive(Clone, Debug)]
struct LogCase {
    column: usize,
    mutation: &'static str,
    edit: LogEdit,
}

#[derive(Clone, Debug)]
enum Case {
    Config(ConfigCase),
    Log(LogCase),
}

fn systems() -> &'static [(&'static str, &'static str)] {
    airloop_config::embedded()
}

/// A quantity string `"<number> <unit>"`: its number and unit.
fn quantity(s: &str) -> Option<(f64, &str)> {
    let s = s.trim();
    let end = s
        .find(|c: char| !(c.is_ascii_digit() || matches!(c, '.' | '-' | '+' | 'e' | 'E')))
        .unwrap_or(s.len());
    let (num, unit) = s.split_at(end);
    let x: f64 = num.parse().ok()?;
    let unit = unit.trim();
    (!unit.is_empty()).then_some((x, unit))
}

/// A unit of another dimension than `unit`.
fn wrong_unit(unit: &str) -> &'static str {
    if unit.contains("Pa") || unit.contains("bar") {
        "L"
    } else {
        "kPa"
    }
}

fn number_marks(x: &str) -> Vec<String> {
    match x {
        "NaN" | "nan" => vec!["nan".into()],
        "inf" => vec!["inf".into()],
        "1e300" => vec!["e300".into(), "e+300".into()],
        _ => vec![x.to_lowercase()],
    }
}

/// The mutations of one scalar leaf whose current value is `v`.
fn scalar_mutations(v: &Value) -> Vec<(&'static str, Edit, Vec<String>)> {
    let s = |m: &'static str, toml: String, marks: Vec<String>| (m, Edit::Set(toml), marks);
    let mut out = vec![("drop", Edit::Drop, vec![])];
    match v {
        Value::String(text) => {
            let text = text.value();
            out.push(s(
                "wrong type: number",
                "1".into(),
                vec!["1".into(), "integer".into(), "number".into()],
            ));
            out.push(s("wrong type: bool", "true".into(), vec!["true".into(), "bool".into()]));
            out.push(s(
                "wrong type: array",
                format!("[{}]", toml_edit::Value::from(text)),
                vec!["sequence".into(), "array".into(), "list".into()],
            ));
            match quantity(text) {
                Some((x, unit)) => {
                    let wu = wrong_unit(unit);
                    out.push(s("wrong unit", format!("\"{x} {wu}\""), vec![wu.to_lowercase()]));
                    for (m, n) in [("zero", "0"), ("NaN", "NaN"), ("inf", "inf"), ("1e300", "1e300")] {
                        out.push(s(m, format!("\"{n} {unit}\""), number_marks(n)));
                    }
                    let neg = if x == 0.0 {
                        "-1".to_string()
                    } else {
                        format!("{}", -x.abs())
                    };
                    out.push(s("negative", format!("\"{neg} {unit}\""), vec![neg.clone()]));
                }
                None => out.push(s(
                    "unknown name",
                    "\"no_such_name\"".into(),
                    vec!["no_such_name".into()],
                )),
            }
        }
        Value::Integer(_) | Value::Float(_) => {
            let x = match v {
                Value::Integer(i) => *i.value() as f64,
                Value::Float(f) => *f.value(),
                _ => unreachable!(),
            };
            out.push(s("wrong type: string", "\"abc\"".into(), vec!["abc".into()]));
            out.push(s("wrong type: bool", "true".into(), vec!["true".into(), "bool".into()]));
            out.push(s(
                "wrong type: array",
                format!("[{x:?}]"),
                vec!["sequence".into(), "array".into()],
            ));
            out.push(s("wrong unit", format!("\"{x} kPa\""), vec!["kpa".into()]));
            for (m, n, t) in [
                ("zero", "0", "0.0"),
                ("NaN", "nan", "nan"),
                ("inf", "inf", "inf"),
                ("1e300", "1e300", "1e300"),
            ] {
                out.push(s(m, t.into(), number_marks(n)));
            }
            let neg = if x == 0.0 { -1.0 } else { -x.abs() };
            out.push(s("negative", format!("{neg:?}"), vec![format!("{neg}")]));
        }
        Value::Boolean(_) => {
            out.push(s("wrong type: string", "\"abc\"".into(), vec!["abc".into()]));
            out.push(s("wrong type: number", "1".into(), vec!["1".into(), "integer".into()]));
            out.push(s(
                "wrong type: array",
                "[true]".into(),
                vec!["sequence".into(), "array".into()],
            ));
        }
        Value::Array(_) => {
            out.push(s("wrong type: string", "\"abc\"".into(), vec!["abc".into()]));
            out.push(s("wrong type: number", "1".into(), vec!["1".into(), "integer".into()]));
            out.push(s(
                "empty array",
                "[]".into(),
                vec!["empty".into(), "[]".into(), "0".into()],
            ));
        }
        Value::InlineTable(_) => {
            out.push(s("wrong type: string", "\"abc\"".into(), vec!["abc".into()]));
            out.push(s("wrong type: number", "1".into(), vec!["1".into(), "integer".into()]));
        }
        Value::Datetime(_) => {}
    }
    out
}

fn line_of(text: &str, span: Option<std::ops::Range<usize>>) -> usize {
    span.map_or(0, |s| airloop_config_line(text, s.start))
}

fn airloop_config_line(text: &str, at: usize) -> usize {
    text[..at.min(text.len())].matches('\n').count() + 1
}

struct Walker<'a> {
    file: usize,
    text: &'a str,
    out: Vec<Case>,
}

impl Walker<'_> {
    fn push_value(&mut self, path: &[Seg], v: &Value, owner: &Option<String>) {
        let line = line_of(self.text, v.span());
        for (mutation, edit, value_marks) in scalar_mutations(v) {
            self.out.push(Case::Config(ConfigCase {
                file: self.file,
                path: path.to_vec(),
                line,
                owner: owner.clone(),
                mutation,
                edit,
                value_marks,
            }));
        }
        match v {
            Value::Array(a) => self.array(path, a, owner),
            Value::InlineTable(t) => self.table(path, t, owner),
            _ => {}
        }
    }

    fn array(&mut self, path: &[Seg], a: &Array, owner: &Option<String>) {
        for (i, v) in a.iter().enumerate() {
            let mut p = path.to_vec();
            p.push(Seg::Index(i));
            self.push_value(&p, v, owner);
        }
    }

    fn table(&mut self, path: &[Seg], t: &dyn TableLike, owner: &Option<String>) {
        let owner = t
            .get("name")
            .and_then(|n| n.as_str())
            .map(str::to_string)
            .or_else(|| match path.last() {
                Some(Seg::Key(k)) => Some(k.clone()),
                _ => owner.clone(),
            });
        for (k, item) in t.iter() {
            let mut p = path.to_vec();
            p.push(Seg::Key(k.to_string()));
            self.item(&p, item, &owner);
        }
    }

    fn item(&mut self, path: &[Seg], item: &Item, owner: &Option<String>) {
        match item {
            Item::Value(v) => self.push_value(path, v, owner),
            Item::Table(t) => {
                self.drop_whole(path, line_of(self.text, t.span()), owner);
                self.table(path, t, owner)
            }
            Item::ArrayOfTables(a) => {
                self.drop_whole(path, line_of(self.text, a.span()), owner);
                self.tables(path, a, owner)
            }
            Item::None => {}
        }
    }

    fn tables(&mut self, path: &[Seg], a: &ArrayOfTables, owner: &Option<String>) {
        for (i, t) in a.iter().enumerate() {
            let mut p = path.to_vec();
            p.push(Seg::Index(i));
            self.table(&p, t, owner);
        }
    }

    /// Dropping a whole table: a truncated or incomplete file.
    fn drop_whole(&mut self, path: &[Seg], line: usize, owner: &Option<String>) {
        self.out.push(Case::Config(ConfigCase {
            file: self.file,
            path: path.to_vec(),
            line,
            owner: owner.clone(),
            mutation: "drop table",
            edit: Edit::Drop,
            value_marks: vec![],
        }));
    }
}

/// Every case, in a fixed order (the child processes enumerate them again).
fn cases() -> &'static [Case] {
    static CASES: OnceLock<Vec<Case>> = OnceLock::new();
    CASES.get_or_init(|| {
        let mut all = Vec::new();
        for (file, (_, text)) in systems().iter().enumerate() {
            let doc = ImDocument::parse(*text).expect("a shipped file is TOML");
            let mut w = Walker {
                file,
                text,
                out: Vec::new(),
            };
            w.table(&[], doc.as_table(), &None);
            all.extend(w.out);
        }
        let log = base_log();
        for column in 0..log.header.len() {
            for (mutation, edit) in [
                ("drop column", LogEdit::DropColumn),
                ("NaN", LogEdit::Cell("NaN".into())),
                ("inf", LogEdit::Cell("inf".into())),
                ("negative", LogEdit::Cell("-1000".into())),
                ("text", LogEdit::Cell("abc".into())),
                ("empty cell", LogEdit::Cell(String::new())),
                ("cut last line", LogEdit::Truncate),
            ] {
                all.push(Case::Log(LogCase { column, mutation, edit }));
            }
        }
        all.push(Case::Log(LogCase {
            column: 0,
            mutation: "gap in time",
            edit: LogEdit::Gap,
        }));
        all
    })
}

fn describe(case: &Case) -> String {
    match case {
        Case::Config(c) => format!(
            "{}.toml:{} {} [{}]",
            systems()[c.file].0,
            c.line,
            path_text(&c.path),
            c.mutation
        ),
        Case::Log(l) => format!(
            "log column {} [{}]",
            base_log().header.get(l.column).map_or("?", String::as_str),
            l.mutation
        ),
    }
}

// ---------------------------------------------------------------------------------------------
// Applying a mutation

enum Container<'a> {
    Table(&'a mut dyn TableLike),
    Array(&'a mut Array),
    Tables(&'a mut ArrayOfTables),
}

fn container_of_item(item: &mut Item) -> Option<Container<'_>> {
    match item {
        Item::Table(t) => Some(Container::Table(t)),
        Item::ArrayOfTables(a) => Some(Container::Tables(a)),
        Item::Value(v) => container_of_value(v),
        Item::None => None,
    }
}

fn container_of_value(v: &mut Value) -> Option<Container<'_>> {
    match v {
        Value::InlineTable(t) => Some(Container::Table(t)),
        Value::Array(a) => Some(Container::Array(a)),
        _ => None,
    }
}

fn descend<'a>(c: Container<'a>, seg: &Seg) -> Option<Container<'a>> {
    match (c, seg) {
        (Container::Table(t), Seg::Key(k)) => container_of_item(t.get_mut(k)?),
        (Container::Array(a), Seg::Index(i)) => container_of_value(a.get_mut(*i)?),
        (Container::Tables(a), Seg::Index(i)) => Some(Container::Table(a.get_mut(*i)?)),
        _ => None,
    }
}

fn parse_value(toml: &str) -> Value {
    toml.parse()
        .unwrap_or_else(|e| panic!("test bug: {toml} is no TOML value: {e}"))
}

/// The file with the case's mutation applied, or `None` if the path is not there (a test bug).
fn mutate(text: &str, c: &ConfigCase) -> Option<String> {
    let mut doc: DocumentMut = text.parse().ok()?;
    let (last, parents) = c.path.split_last()?;
    let mut at = Container::Table(doc.as_table_mut());
    for seg in parents {
        at = descend(at, seg)?;
    }
    match (at, last, &c.edit) {
        (Container::Table(t), Seg::Key(k), Edit::Drop) => {
            t.remove(k)?;
        }
        (Container::Table(t), Seg::Key(k), Edit::Set(v)) => {
            let slot = t.get_mut(k)?;
            let mut new = parse_value(v);
            if let Some(old) = slot.as_value() {
                *new.decor_mut() = old.decor().clone();
            }
            *slot = Item::Value(new);
        }
        (Container::Array(a), Seg::Index(i), Edit::Drop) if *i < a.len() => {
            a.remove(*i);
        }
        (Container::Array(a), Seg::Index(i), Edit::Set(v)) if *i < a.len() => {
            let mut new = parse_value(v);
            *new.decor_mut() = a.get(*i)?.decor().clone();
            a.replace_formatted(*i, new);
        }
        _ => return None,
    }
    Some(doc.to_string())
}

// ---------------------------------------------------------------------------------------------
// Judging a system-file mutant

fn contains_ci(hay: &str, needle: &str) -> bool {
    hay.to_lowercase().contains(&needle.to_lowercase())
}

/// Whether `word` occurs in `text` delimited by characters that cannot be part of a key.
fn has_word(text: &str, word: &str) -> bool {
    let part = |c: Option<char>| c.is_some_and(|c| c.is_alphanumeric() || c == '_');
    text.match_indices(word)
        .any(|(i, _)| !part(text[..i].chars().next_back()) && !part(text[i + word.len()..].chars().next()))
}

/// Whether an error message names the mutated field: its TOML path, its line, or its key as a
/// word (a key of two or more characters: `r`, `s`, `k` are found in any message). A dropped
/// table is named well enough by any error with a position: what is missing shows where the
/// file refers to it (`passage[0].law: no flow law named `valve``).
fn names_field(c: &ConfigCase, message: &str, line: Option<usize>, path: Option<&str>) -> bool {
    let leaf = path_text(&c.path);
    let key = c.path.iter().rev().find_map(|s| match s {
        Seg::Key(k) => Some(k.as_str()),
        Seg::Index(_) => None,
    });
    message.contains(&leaf)
        || (c.mutation == "drop table" && (line.is_some() || path.is_some()))
        // A renamed definition is named where it is used, with the new name among those defined.
        || (c.mutation == "unknown name" && (line.is_some() || path.is_some()) && message.contains("no_such_name"))
        || (line == Some(c.line) && !matches!(c.edit, Edit::Drop))
        || key.is_some_and(|k| message.contains(&format!("`{k}`")))
        || key.is_some_and(|k| k.len() >= 2 && has_word(message, k))
}

fn names_value(c: &ConfigCase, message: &str) -> bool {
    c.value_marks.is_empty() || c.value_marks.iter().any(|m| contains_ci(message, m))
}

/// Finite and physical: the trace and, where computed, the indicators.
fn check_physical(trace: &Trace, row: &airloop_lab::ResultRow, p_atm_pa: f64) -> Result<(), String> {
    let bad = |what: &str, name: &str, i: usize, x: f64| {
        Err(format!(
            "{what} of {name} is {x:e} at t = {:.3} s",
            trace.t_s.get(i).copied().unwrap_or(f64::NAN)
        ))
    };
    for (name, series) in trace.node_names.iter().zip(&trace.p_abs_pa) {
        if let Some((i, &p)) = series.iter().enumerate().find(|(_, p)| !(p.is_finite() && **p > 0.0)) {
            return bad("absolute pressure", name, i, p);
        }
    }
    for (name, series) in trace.node_names.iter().zip(&trace.volume_m3) {
        if let Some((i, &v)) = series.iter().enumerate().find(|(_, v)| !(v.is_finite() && **v >= 0.0)) {
            return bad("volume", name, i, v);
        }
    }
    for (name, series) in trace.valve_names.iter().zip(&trace.gamma) {
        if let Some((i, &g)) = series
            .iter()
            .enumerate()
            .find(|(_, g)| !(**g >= -1e-9 && **g <= 1.0 + 1e-9))
        {
            return bad("open degree Γ", name, i, g);
        }
    }
    for (name, series) in trace.passage_names.iter().zip(&trace.passage_flow_kg_s) {
        if let Some((i, &q)) = series.iter().enumerate().find(|(_, q)| !q.is_finite()) {
            return bad("mass flow", name, i, q);
        }
    }
    for (name, series) in trace.actuator_names.iter().zip(&trace.theta_rad) {
        if let Some((i, &q)) = series.iter().enumerate().find(|(_, q)| !q.is_finite()) {
            return bad("bending angle", name, i, q);
        }
    }
    for (what, series) in [
        ("pump power", &trace.pump_power_w),
        ("valve power", &trace.valve_power_w),
    ] {
        if let Some((i, &w)) = series.iter().enumerate().find(|(_, w)| !(w.is_finite() && **w >= 0.0)) {
            return bad(what, "the system", i, w);
        }
    }
    // Indicators are NaN when none could be computed (too few cycles in 2 s); when computed,
    // finite and physical.
    if row.frequency_hz.is_nan() {
        return Ok(());
    }
    let checks = [
        ("frequency_hz", row.frequency_hz, 0.0),
        ("valve_power_w", row.valve_power_w, 0.0),
        ("pump_power_w", row.pump_power_w, 0.0),
        ("power_w", row.power_w, 0.0),
        ("valves_on_avg", row.valves_on_avg, 0.0),
        (
            "tank_pressure_kpa (absolute)",
            row.tank_pressure_kpa + p_atm_pa / 1e3,
            1e-12,
        ),
    ];
    for (what, x, min) in checks {
        if !(x.is_finite() && x >= min) {
            return Err(format!("indicator {what} = {x:e}"));
        }
    }
    if row.frequency_hz > 0.0 && !(row.energy_mwh_per_cycle.is_finite() && row.energy_mwh_per_cycle >= 0.0) {
        return Err(format!(
            "indicator energy_mwh_per_cycle = {:e}",
            row.energy_mwh_per_cycle
        ));
    }
    Ok(())
}

/// What a system that loads must satisfy, whatever the file said: a value the model cannot
/// use is an error at load time, never silently clamped or ignored later.
fn check_loaded(sys: &airloop_config::System) -> Result<(), String> {
    let net = &sys.network;
    for n in &net.nodes {
        if !(n.p0_abs_pa.is_finite() && n.p0_abs_pa > 0.0) {
            return Err(format!("node {} starts at {:e} Pa absolute", n.name, n.p0_abs_pa));
        }
        if let airloop_model::NodeKind::Rigid { volume_m3 } = n.kind
            && !(volume_m3.is_finite() && volume_m3 > 0.0)
        {
            return Err(format!("node {} has volume {volume_m3:e} m³", n.name));
        }
    }
    for v in &net.valves {
        if !(v.power_w.is_finite() && v.power_w >= 0.0) {
            return Err(format!("valve {} draws {:e} W", v.name, v.power_w));
        }
    }
    // Where the pump delivers (rises up to where its flow ends, at most 1 MPa), its power is
    // finite and not negative: a negative power is clamped to 0 in the run (report S3).
    for pump in &net.pumps {
        for k in 0..=1000 {
            let rise = k as f64 * 1e3;
            if !(pump.flow.eval(rise) > 0.0) {
                break;
            }
            // Unclamped: `Curve::eval` clamps a polynomial at 0, which is what hides the error.
            let w = match &pump.power {
                airloop_model::Curve::Polynomial { coefficients } => {
                    coefficients.iter().rev().fold(0.0, |acc, c| acc * rise + c)
                }
                other => other.eval(rise),
            };
            if !(w.is_finite() && w >= 0.0) {
                return Err(format!("pump `{}` draws {w} W at a rise of {k} kPa", pump.name));
            }
        }
    }
    let th = &sys.controller.thresholds;
    if !(th.p_low_pa < th.p_high_pa) {
        return Err(format!(
            "p_low {:e} Pa is not below p_high {:e} Pa",
            th.p_low_pa, th.p_high_pa
        ));
    }
    // Δp at or beyond the swing ends recirculation before it starts: IEAR silently runs as
    // DIDO (report S6).
    let recirculates = sys.controller.phases.is_none() && sys.controller.mechanism.recirculates();
    if recirculates && !(th.dp_recirc_pa > 0.0 && th.dp_recirc_pa < th.p_high_pa - th.p_low_pa) {
        return Err(format!(
            "{} runs with Δp = {:e} Pa outside (0, p_high − p_low = {:e} Pa)",
            sys.controller.mechanism,
            th.dp_recirc_pa,
            th.p_high_pa - th.p_low_pa
        ));
    }
    Ok(())
}

/// `Ok(outcome)` ("error" or "run") or `Err(what went wrong)`.
fn judge_config(c: &ConfigCase) -> Result<String, String> {
    let (name, text) = systems()[c.file];
    let mutated = mutate(text, c).ok_or_else(|| "test bug: the path is not in the file".to_string())?;
    let sys = match airloop_config::parse(&mutated, &format!("{name}.toml")) {
        Err(e) => {
            let msg = e.to_string();
            if !names_field(c, &msg, e.line, e.path.as_deref()) {
                return Err(format!("load error names neither the field nor its line: {msg}"));
            }
            if !names_value(c, &msg) {
                return Err(format!("load error does not show the value: {msg}"));
            }
            return Ok(format!("error: {msg}"));
        }
        Ok(s) => s,
    };
    check_loaded(&sys).map_err(|e| format!("loads, but {e}"))?;
    let mut exp = Experiment::from_system(&sys, sys.controller.mechanism);
    let d = exp.options.duration_s;
    // A bad duration goes to the engine as loaded; any other is cut to RUN_S.
    exp.options.duration_s = if path_text(&c.path) == "simulation.duration" && !(d.is_finite() && d > RUN_S) {
        d
    } else {
        RUN_S
    };
    exp.window_s = 1.0;
    exp.indicator_rate_hz = 200.0;
    match run(&sys, &exp) {
        Err(e) => {
            let msg = e.to_string();
            let by_owner = c.owner.as_deref().is_some_and(|o| msg.contains(o));
            if names_field(c, &msg, None, None) || by_owner {
                Ok(format!("error: run: {msg}"))
            } else {
                Err(format!(
                    "loads, then the run fails naming neither the field nor its owner: {msg}"
                ))
            }
        }
        Ok(r) => {
            let trace = r
                .outcome
                .trace
                .as_ref()
                .ok_or_else(|| "the run recorded no trace".to_string())?;
            check_physical(trace, &r.row, sys.network.air.p_atm_pa)
                .map(|()| {
                    format!(
                        "run: f = {:.4} Hz, P = {:.3} W, {} cycles",
                        r.row.frequency_hz, r.row.power_w, r.row.cycles
                    )
                })
                .map_err(|e| format!("loads and runs, but {e}"))
        }
    }
}

// ---------------------------------------------------------------------------------------------
// The measured log

struct Log {
    header: Vec<String>,
    rows: Vec<Vec<String>>,
}

impl Log {
    fn text(&self) -> String {
        let mut s = self.header.join(",");
        s.push('\n');
        for r in &self.rows {
            s += &r.join(",");
            s.push('\n');
        }
        s
    }
}

/// A 30 s DIDO run of the Double Bellows at 100 Hz, written in the `run --trace` CSV format:
/// the columns and number formats of `crates/cli/src/trace_file.rs` (which is in the binary,
/// so a library test cannot call it).
fn base_log() -> &'static Log {
    static LOG: OnceLock<Log> = OnceLock::new();
    LOG.get_or_init(|| {
        let sys = airloop_config::load("double_bellows").unwrap();
        let mut exp = Experiment::from_system(&sys, Mechanism::Dido);
        exp.options.duration_s = 30.0;
        exp.options.record_hz = Some(100.0);
        exp.indicator_rate_hz = 100.0;
        exp.full_trace = true;
        let r = run(&sys, &exp).unwrap();
        let t = r.outcome.trace.unwrap();
        let atm = sys.network.air.p_atm_pa;
        let num = |xs: &[f64], scale: f64, offset: f64| -> Vec<String> {
            xs.iter().map(|x| format!("{:.4}", (x - offset) * scale)).collect()
        };
        let bits = |bs: &[bool]| -> Vec<String> { bs.iter().map(|b| u8::from(*b).to_string()).collect() };
        let mut cols: Vec<(String, Vec<String>)> =
            vec![("t_s".into(), t.t_s.iter().map(|x| format!("{x:.6}")).collect())];
        for (n, p) in t.node_names.iter().zip(&t.p_abs_pa) {
            cols.push((format!("p_{n}_kpa"), num(p, 1e-3, atm)));
        }
        for (n, c) in t.valve_names.iter().zip(&t.command) {
            cols.push((format!("valve_{n}"), bits(c)));
        }
        for (n, g) in t.valve_names.iter().zip(&t.gamma) {
            cols.push((format!("gamma_{n}"), num(g, 1.0, 0.0)));
        }
        for (n, v) in t.node_names.iter().zip(&t.volume_m3) {
            cols.push((format!("volume_{n}_ml"), num(v, 1e6, 0.0)));
        }
        for (n, th) in t.actuator_names.iter().zip(&t.theta_rad) {
            cols.push((format!("theta_{n}_deg"), num(th, 180.0 / std::f64::consts::PI, 0.0)));
        }
        for (n, q) in t.passage_names.iter().zip(&t.passage_flow_kg_s) {
            cols.push((format!("flow_{n}_g_s"), num(q, 1e3, 0.0)));
        }
        cols.push(("pump".into(), bits(&t.pump_on)));
        cols.push(("pump_power_w".into(), num(&t.pump_power_w, 1.0, 0.0)));
        cols.push(("valves_power_w".into(), num(&t.valve_power_w, 1.0, 0.0)));
        let header = cols.iter().map(|(n, _)| n.clone()).collect();
        let rows = (0..t.len())
            .map(|i| cols.iter().map(|(_, c)| c[i].clone()).collect())
            .collect();
        Log { header, rows }
    })
}
/// Data rows a cell mutation touches (the middle of the log, inside the indicator window).
const MUTATED_ROW: usize = 2000;

fn judge_log(c: &LogCase) -> Result<String, String> {
    let base = base_log();
    let col = &base.header[c.column];
    let mut log = Log {
        header: base.header.clone(),
        rows: base.rows.clone(),
    };
    // The line of the file the reader should name (header = line 1).
    let mut line = MUTATED_ROW + 2;
    let mut marks: Vec<String> = vec![];
    let text = match &c.edit {
        LogEdit::DropColumn => {
            log.header.remove(c.column);
            for r in &mut log.rows {
                r.remove(c.column);
            }
            log.text()
        }
        LogEdit::Cell(v) => {
            log.rows[MUTATED_ROW][c.column] = v.clone();
            marks.push(if v.is_empty() { "empty".into() } else { v.to_lowercase() });
            log.text()
        }
        LogEdit::Gap => {
            log.rows.drain(MUTATED_ROW..MUTATED_ROW + 300);
            marks.push("gap".into());
            log.text()
        }
        LogEdit::Truncate => {
            let mut t = log.text();
            t.pop(); // the final newline
            let last_line_start = t.rfind('\n').unwrap() + 1;
            let cells: Vec<&str> = t[last_line_start..].split(',').collect();
            let keep: usize = cells[..c.column].iter().map(|s| s.len() + 1).sum::<usize>() + cells[c.column].len() / 2;
            t.truncate(last_line_start + keep);
            line = log.rows.len() + 1;
            t
        }
    };
    let opts = LogCsvOptions::default();
    let read = catch_unwind(AssertUnwindSafe(|| read_log_csv(text.as_bytes(), &opts)))
        .map_err(|_| "the reader panicked".to_string())?;
    let log = match read {
        Err(e) => {
            let msg = e.to_string();
            // The column by its header, or by its name without the unit (`p_c1` of `p_c1_kpa`).
            let stem = col.rsplit_once('_').map_or(col.as_str(), |(s, _)| s);
            let names_col = contains_ci(&msg, col)
                || (col.starts_with("p_") && contains_ci(&msg, &format!("'{stem}'")))
                || (matches!(c.edit, LogEdit::Gap) && msg.contains("t_s"))
                // A cut line is a short row: the line is what a user needs.
                || matches!(c.edit, LogEdit::Truncate);
            let names_line = matches!(c.edit, LogEdit::DropColumn)
                || msg.contains(&format!("line {line}"))
                || msg.contains(&format!("line: {line}"));
            if !(names_col && names_line) {
                return Err(format!(
                    "reader error names not the column '{col}' and line {line}: {msg}"
                ));
            }
            if !marks.iter().all(|m| contains_ci(&msg, m)) && !matches!(c.edit, LogEdit::Cell(ref v) if v.is_empty()) {
                return Err(format!("reader error does not show the value: {msg}"));
            }
            return Ok(format!("error: {msg}"));
        }
        Ok(l) => l,
    };
    if matches!(c.edit, LogEdit::Truncate) {
        return Err("a last line cut inside a cell is read without an error".into());
    }
    // The columns `run --trace` writes for the indicators are read, not ignored: a trace
    // analysed gives the run's indicators (issue 8, "Round trip").
    let ignored = log.ignored_columns.iter().any(|i| i.eq_ignore_ascii_case(col));
    let for_indicators = col == "t_s"
        || col == "pump"
        || col.ends_with("power_w")
        || col.starts_with("valve_")
        || (col.starts_with("p_") && col.ends_with("_kpa"));
    if ignored && for_indicators {
        return Err(format!(
            "the reader ignores column '{col}', which `run --trace` writes for the indicators"
        ));
    }
    // A bad cell in a column that is read is an error, never used.
    if !ignored && let LogEdit::Cell(v) = &c.edit {
        return Err(format!(
            "the cell '{v}' in column '{col}', line {line}, is read and used without an error"
        ));
    }
    let config = IndicatorConfig {
        steady: SteadyConfig {
            window_s: 20.0,
            ..SteadyConfig::default()
        },
        ..IndicatorConfig::new(2.5)
    };
    let pump = if log.record.pump_power_w().is_some() {
        PumpPower::Measured
    } else {
        // `airloop analyze` asks for --pump-power then; the curve stands for it.
        PumpPower::StateTimesCurve(&|_| 10.0)
    };
    match analyze(&log.record, &config, pump) {
        Err(e) => {
            let msg = e.to_string();
            if contains_ci(&msg, col) || matches!(c.edit, LogEdit::DropColumn) {
                Ok(format!("error: analyze: {msg}"))
            } else {
                Err(format!(
                    "reads, then analyze fails without naming column '{col}': {msg}"
                ))
            }
        }
        Ok(a) => {
            let i = a.indicators();
            for (what, x) in [
                ("frequency_hz", i.frequency_hz),
                ("tank_pressure_abs_pa", i.tank_pressure_abs_pa),
                ("energized_valves_mean", i.energized_valves_mean),
                ("valve_power_w", i.valve_power_w),
                ("pump_power_w", i.pump_power_w),
                ("system_power_w", i.system_power_w),
                ("energy_mwh_per_cycle", i.energy_mwh_per_cycle),
            ] {
                if !(x.is_finite() && x >= 0.0) {
                    return Err(format!("reads and analyzes, but {what} = {x:e}"));
                }
            }
            if !(i.tank_pressure_abs_pa > 0.0) {
                return Err("reads and analyzes, but the tank pressure is not above 0 absolute".into());
            }
            Ok(format!(
                "run: f = {:.4} Hz, P = {:.3} W",
                i.frequency_hz, i.system_power_w
            ))
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Child process: runs a range of cases, one result line each

fn panic_message() -> &'static Mutex<String> {
    static M: OnceLock<Mutex<String>> = OnceLock::new();
    M.get_or_init(|| Mutex::new(String::new()))
}

#[test]
#[ignore = "a child process of `every_mutant_ends_in_a_clear_error_or_a_physical_run`"]
fn child() {
    let Ok(range) = std::env::var(CHILD_ENV) else {
        return;
    };
    let (a, b) = range.split_once("..").unwrap();
    let (a, b): (usize, usize) = (a.parse().unwrap(), b.parse().unwrap());
    std::panic::set_hook(Box::new(|info| {
        *panic_message().lock().unwrap() = info.to_string().replace('\n', " ");
    }));
    for i in a..b {
        let case = &cases()[i];
        let result = catch_unwind(AssertUnwindSafe(|| match case {
            Case::Config(c) => judge_config(c),
            Case::Log(l) => judge_log(l),
        }));
        let line = match result {
            Ok(Ok(detail)) => format!("MUT|{i}|ok|{}", detail.replace('\n', " ⏎ ")),
            Ok(Err(why)) => format!("MUT|{i}|fail|{}", why.replace('\n', " ⏎ ")),
            Err(_) => format!("MUT|{i}|fail|panic: {}", panic_message().lock().unwrap()),
        };
        println!("{line}");
    }
}

// ---------------------------------------------------------------------------------------------
// Parent

fn spawn_child(start: usize, end: usize) -> Child {
    let exe = std::env::current_exe().unwrap();
    Command::new("sh")
        .arg("-c")
        .arg(format!("ulimit -v {CHILD_MEMORY_KB} 2>/dev/null; exec \"$0\" \"$@\""))
        .arg(exe)
        .args(["child", "--exact", "--ignored", "--nocapture", "--test-threads=1"])
        .env(CHILD_ENV, format!("{start}..{end}"))
        .env("RUST_BACKTRACE", "0")
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("the test binary re-runs itself")
}

/// Runs cases `start..end` in children; one child per run of cases that complete, a new one
/// after a hang or an abort.
fn run_batch(start: usize, end: usize, results: &Mutex<BTreeMap<usize, Result<String, String>>>) {
    let mut next = start;
    while next < end {
        let mut child = spawn_child(next, end);
        let stdout = child.stdout.take().unwrap();
        let mut stderr = child.stderr.take().unwrap();
        let err_text = std::thread::spawn(move || {
            let mut s = String::new();
            stderr.read_to_string(&mut s).ok();
            s
        });
        let (tx, rx) = mpsc::channel();
        std::thread::spawn(move || {
            for line in BufReader::new(stdout).lines() {
                let Ok(line) = line else { break };
                if tx.send(line).is_err() {
                    break;
                }
            }
        });
        loop {
            match rx.recv_timeout(CASE_TIMEOUT) {
                Ok(line) => {
                    // libtest may print `test child ... ` on the same line before the first result.
                    let Some(rest) = line.find("MUT|").map(|at| &line[at + 4..]) else {
                        continue;
                    };
                    let mut parts = rest.splitn(3, '|');
                    let i: usize = parts.next().unwrap().parse().unwrap();
                    let status = parts.next().unwrap();
                    let detail = parts.next().unwrap_or("").to_string();
                    results
                        .lock()
                        .unwrap()
                        .insert(i, if status == "ok" { Ok(detail) } else { Err(detail) });
                    next = i + 1;
                    if next == end {
                        break;
                    }
                }
                Err(mpsc::RecvTimeoutError::Timeout) => {
                    child.kill().ok();
                    child.wait().ok();
                    results
                        .lock()
                        .unwrap()
                        .insert(next, Err(format!("hang: no result after {} s", CASE_TIMEOUT.as_secs())));
                    next += 1;
                    break;
                }
                Err(mpsc::RecvTimeoutError::Disconnected) => {
                    let status = child.wait().unwrap();
                    let err = err_text.join().unwrap_or_default();
                    let tail: String = err.lines().rev().take(3).collect::<Vec<_>>().join(" | ");
                    results
                        .lock()
                        .unwrap()
                        .insert(next, Err(format!("abort: the process ended ({status}): {tail}")));
                    next += 1;
                    break;
                }
            }
        }
        child.wait().ok();
    }
}

#[test]
fn every_mutant_ends_in_a_clear_error_or_a_physical_run() {
    let t0 = Instant::now();
    let all = cases();
    let n = all.len();
    let results = Arc::new(Mutex::new(BTreeMap::new()));
    let next_batch = Arc::new(AtomicUsize::new(0));
    let workers = std::thread::available_parallelism().map_or(2, |p| p.get()).min(4);
    let handles: Vec<_> = (0..workers)
        .map(|_| {
            let (results, next_batch) = (results.clone(), next_batch.clone());
            std::thread::spawn(move || {
                loop {
                    let start = next_batch.fetch_add(BATCH, Ordering::SeqCst);
                    if start >= n {
                        break;
                    }
                    run_batch(start, (start + BATCH).min(n), &results);
                }
            })
        })
        .collect();
    for h in handles {
        h.join().unwrap();
    }
    let results = results.lock().unwrap();
    let mut counts: BTreeMap<&str, usize> = BTreeMap::new();
    let mut failures = Vec::new();
    for (i, case) in all.iter().enumerate() {
        match results.get(&i) {
            Some(Ok(detail)) => {
                *counts
                    .entry(if detail.starts_with("run") { "runs" } else { "errors" })
                    .or_default() += 1
            }
            Some(Err(why)) => {
                // A number printed with hundreds of digits is itself a failure; 300 characters
                // show it.
                let short: String = why.chars().take(300).collect();
                let more = if short.len() < why.len() { " …" } else { "" };
                failures.push(format!("{}: {short}{more}", describe(case)))
            }
            None => failures.push(format!("{}: no result", describe(case))),
        }
    }
    // AIRLOOP_MUTATION_LOG=FILE writes every case and its outcome, to review what passes.
    if let Ok(path) = std::env::var("AIRLOOP_MUTATION_LOG") {
        let lines: Vec<String> = all
            .iter()
            .enumerate()
            .map(|(i, c)| match results.get(&i) {
                Some(Ok(d)) => format!("ok   {}: {d}", describe(c)),
                Some(Err(d)) => format!("FAIL {}: {d}", describe(c)),
                None => format!("FAIL {}: no result", describe(c)),
            })
            .collect();
        std::fs::write(path, lines.join("\n") + "\n").unwrap();
    }
    println!(
        "mutation test: {n} cases ({} config, {} log), {} clear errors, {} physical runs, {} failures, {:.1} s",
        all.iter().filter(|c| matches!(c, Case::Config(_))).count(),
        all.iter().filter(|c| matches!(c, Case::Log(_))).count(),
        counts.get("errors").unwrap_or(&0),
        counts.get("runs").unwrap_or(&0),
        failures.len(),
        t0.elapsed().as_secs_f64()
    );
    assert!(
        failures.is_empty(),
        "{} of {n} mutants fail:\n{}",
        failures.len(),
        failures.join("\n")
    );
}

/// The harness itself: every case's path is found in its file, the unmutated file and log
/// give clear runs, and a known bad value is caught with its field.
#[test]
fn the_mutation_harness_finds_every_leaf_and_judges_a_known_error() {
    let all = cases();
    for case in all {
        if let Case::Config(c) = case {
            assert!(mutate(systems()[c.file].1, c).is_some(), "{}", describe(case));
        }
    }
    let db: Vec<&ConfigCase> = all
        .iter()
        .filter_map(|c| match c {
            Case::Config(c) if c.file == 0 => Some(c),
            _ => None,
        })
        .collect();
    // Every leaf of the default system is reached (its tank volume, a passage's valve, the
    // pump curve inside an inline table, an element of an array).
    for p in [
        "node[0].volume",
        "passage[5].valve",
        "pump.flow.free_flow",
        "actuator[0].chambers[1]",
    ] {
        assert!(db.iter().any(|c| path_text(&c.path) == p), "{p} not mutated");
    }
    let nan_volume = db
        .iter()
        .find(|c| path_text(&c.path) == "node[0].volume" && c.mutation == "NaN")
        .unwrap();
    let text = mutate(systems()[0].1, nan_volume).unwrap();
    assert!(text.contains("volume = \"NaN L\""), "{text}");
    assert_eq!(
        text.lines().count(),
        systems()[0].1.lines().count(),
        "a mutation keeps the lines"
    );
    let e = airloop_config::parse(&text, "db.toml").unwrap_err();
    assert!(
        names_field(nan_volume, &e.to_string(), e.line, e.path.as_deref()),
        "{e}"
    );
    assert!(judge_config(nan_volume).is_ok_and(|d| d.starts_with("error")));
    // The base log reads and analyzes to physical indicators.
    let base = base_log();
    let read = read_log_csv(base.text().as_bytes(), &LogCsvOptions::default()).unwrap();
    let a = analyze(&read.record, &IndicatorConfig::new(2.5), PumpPower::Measured).unwrap();
    assert!(a.indicators().frequency_hz > 0.3, "{:?}", a.indicators());
}
