//! `airloop._core`: the native module of the `airloop` Python package (python/airloop).
//!
//! The Python side (`airloop/__init__.py`) wraps these classes into result objects and tables;
//! this module only moves data across the boundary: rows as the CLI's JSON contract (so a row
//! from Python equals `airloop run --json` to the bit), traces as byte buffers that numpy
//! views without copying and without one Python object per sample.
//!
//! Rules kept here: every simulation runs with the interpreter lock released
//! (`Python::detach`); no Rust panic reaches Python (each call into the engine is wrapped in
//! `catch_unwind` and turned into a `RuntimeError` that says it is a bug); bad input is a
//! `ConfigError` (a `ValueError`) carrying the field path and the message.

use std::panic::{AssertUnwindSafe, catch_unwind};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use airloop_config::units::{self, Dimension};
use airloop_config::{Program, System, edit};
use airloop_control::{Commands, Mechanism, PhaseController};
use airloop_engine::{Cosim, CosimError, EnergyTotals, External, MassAccount, Mode, Options, Progress, Trace};
use airloop_lab::{Experiment, ResultRow, RunResult, SweepGrid};
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyByteArray, PyBytes, PyDict};

mod fit;

pyo3::create_exception!(
    airloop,
    ConfigError,
    PyValueError,
    "Bad input: a system file, a parameter or a run argument. `.path` names the field (or None), `.message` says what is wrong and what is allowed, `.file`, `.line`, `.column` locate it in a file when known."
);
pyo3::create_exception!(
    airloop,
    SimulationError,
    PyRuntimeError,
    "A simulation that could not be carried out (the integrator failed, a step budget ran out)."
);

/// A `ConfigError` about the argument or field `name`: `.path` is `name`, the text
/// `"{name}: {message}"`.
fn field_error(py: Python<'_>, name: &str, message: &str) -> PyErr {
    config_error(py, Some(name), message, format!("{name}: {message}"))
}

/// A `ConfigError` about a whole input `source` (a file, a label, a log), naming no field:
/// the text `"{source}: {e}"`.
fn source_error(py: Python<'_>, source: &str, e: impl std::fmt::Display) -> PyErr {
    let message = e.to_string();
    config_error(py, None, &message, format!("{source}: {message}"))
}

/// A `ConfigError` about the column or option `field` of a log: the text `"log: {message}"`.
fn log_field_error(py: Python<'_>, field: &str, message: &str) -> PyErr {
    config_error(py, Some(field), message, format!("log: {message}"))
}

/// A `ConfigError` with its attributes.
fn config_error(py: Python<'_>, path: Option<&str>, message: &str, full: String) -> PyErr {
    config_error_at(py, path, message, full, None, None, None)
}

fn config_error_at(
    py: Python<'_>,
    path: Option<&str>,
    message: &str,
    full: String,
    file: Option<&str>,
    line: Option<usize>,
    column: Option<usize>,
) -> PyErr {
    let err = ConfigError::new_err(full);
    let v = err.value(py);
    // Setting attributes on a fresh exception instance cannot fail in practice; if it did,
    // the message is still there.
    let _ = v.setattr("path", path);
    let _ = v.setattr("message", message);
    let _ = v.setattr("file", file);
    let _ = v.setattr("line", line);
    let _ = v.setattr("column", column);
    err
}

fn from_config(py: Python<'_>, e: &airloop_config::ConfigError) -> PyErr {
    config_error_at(
        py,
        e.path.as_deref(),
        &e.message,
        e.to_string(),
        Some(&e.file),
        e.line,
        e.column,
    )
}

/// Runs `f` on its own thread with the interpreter lock released, while this thread (the one
/// Python's signal handlers run on) checks for Ctrl-C every 10 ms: on an interrupt `cancel` is
/// raised (the engine stops the runs that carry it at their next step, `Progress::cancellable`),
/// `f` is waited for and the `KeyboardInterrupt` raised. The end of `f` wakes this thread at
/// once (a condition variable, not a poll), so a run costs no waiting. A panic in `f` is a
/// `RuntimeError`.
fn interruptible<T: Send>(py: Python<'_>, cancel: &AtomicBool, f: impl FnOnce() -> T + Send) -> PyResult<T> {
    let done = (std::sync::Mutex::new(false), std::sync::Condvar::new());
    std::thread::scope(|s| {
        let worker = s.spawn(|| {
            let r = no_panic(f);
            *done.0.lock().unwrap_or_else(|p| p.into_inner()) = true;
            done.1.notify_all();
            r
        });
        loop {
            let finished = py.detach(|| {
                let g = done.0.lock().unwrap_or_else(|p| p.into_inner());
                let (g, _) = done
                    .1
                    .wait_timeout_while(g, std::time::Duration::from_millis(10), |d| !*d)
                    .unwrap_or_else(|p| p.into_inner());
                *g
            });
            if finished {
                break;
            }
            if let Err(interrupt) = py.check_signals() {
                cancel.store(true, Ordering::Relaxed);
                let _ = py.detach(|| worker.join());
                return Err(interrupt);
            }
        }
        worker
            .join()
            .map_err(|_| PyRuntimeError::new_err("internal error in airloop: a worker thread died"))?
    })
}

/// Runs `f` with the interpreter lock released (other Python threads run meanwhile), a panic
/// turned into a `RuntimeError` as by `no_panic`.
fn released<T: Send>(py: Python<'_>, f: impl FnOnce() -> T + Send) -> PyResult<T> {
    py.detach(|| no_panic(f))
}

/// Runs `f` and turns a panic into a `RuntimeError` (a bug of airloop, never of the input).
fn no_panic<T>(f: impl FnOnce() -> T) -> PyResult<T> {
    catch_unwind(AssertUnwindSafe(f)).map_err(|p| {
        let what = p
            .downcast_ref::<String>()
            .map(String::as_str)
            .or_else(|| p.downcast_ref::<&str>().copied())
            .unwrap_or("unknown panic");
        PyRuntimeError::new_err(format!("internal error in airloop (a bug, please report it): {what}"))
    })
}

// ---------------------------------------------------------------------------------------------
// Quantities from Python: a string with units, as in a system file, or a plain SI number.

/// A value given from Python: text with a unit, or a number (SI; pressures gauge Pa).
enum Given {
    Text(String),
    Number(f64),
}

fn given(py: Python<'_>, name: &str, v: &Bound<'_, PyAny>) -> PyResult<Given> {
    if let Ok(s) = v.extract::<String>() {
        return Ok(Given::Text(s));
    }
    if v.extract::<bool>().is_ok() {
        return Err(config_error(
            py,
            Some(name),
            "a boolean is not a quantity",
            format!("{name}: a boolean is not a quantity; give a number (SI) or a string with a unit"),
        ));
    }
    match v.extract::<f64>() {
        Ok(x) if x.is_finite() => Ok(Given::Number(x)),
        Ok(x) => Err(field_error(py, name, &format!("{x} is not a finite number"))),
        Err(_) => {
            let msg = format!(
                "expected a number (SI) or a string with a unit such as \"75 kPa\", got {}",
                v.get_type().name().map(|n| n.to_string()).unwrap_or_default()
            );
            Err(field_error(py, name, &msg))
        }
    }
}

/// Reads an optional quantity argument of `dimension` (pressures gauge against `p_atm_pa`).
fn quantity(
    py: Python<'_>,
    name: &str,
    v: Option<&Bound<'_, PyAny>>,
    dimension: Dimension,
    p_atm_pa: f64,
) -> PyResult<Option<f64>> {
    let Some(v) = v.filter(|v| !v.is_none()) else {
        return Ok(None);
    };
    match given(py, name, v)? {
        Given::Number(x) => Ok(Some(x)),
        Given::Text(t) => {
            let r = match dimension {
                Dimension::Pressure => units::pressure_gauge(t.trim(), p_atm_pa),
                d => units::read(t.trim(), d, 0.0).map(|r| r.si),
            };
            r.map(Some).map_err(|e| field_error(py, name, &e.to_string()))
        }
    }
}

// ---------------------------------------------------------------------------------------------
// System

/// A system: network, layout, controller settings and run options, loaded from a system file
/// (or an embedded system) and editable parameter by parameter.
#[pyclass(module = "airloop._core", name = "System")]
struct PySystem {
    /// The file as a TOML document: edits go here and are resolved again.
    doc: toml::Table,
    label: String,
    sys: Arc<System>,
}

fn parse_doc(py: Python<'_>, text: &str, label: &str) -> PyResult<(toml::Table, System)> {
    let sys = airloop_config::parse(text, label).map_err(|e| from_config(py, &e))?;
    // The text parsed as a system, so it is valid TOML.
    let doc: toml::Table = text.parse().map_err(|e| source_error(py, label, e))?;
    Ok((doc, sys))
}

#[pymethods]
impl PySystem {
    /// Loads an embedded system by name (`airloop.embedded()`) or a system file by path.
    #[staticmethod]
    fn load(py: Python<'_>, path_or_name: &str) -> PyResult<Self> {
        let p = std::path::Path::new(path_or_name);
        let (text, label) = if p.is_file() {
            // Read by config's own loader first so that an unreadable file has its message.
            airloop_config::load(path_or_name).map_err(|e| from_config(py, &e))?;
            let t = std::fs::read_to_string(p).map_err(|e| source_error(py, path_or_name, e))?;
            (t, path_or_name.to_string())
        } else {
            match airloop_config::embedded().iter().find(|(n, _)| *n == path_or_name) {
                Some((n, t)) => (t.to_string(), format!("embedded:{n}")),
                None => {
                    return Err(match airloop_config::load(path_or_name) {
                        Err(e) => from_config(py, &e),
                        Ok(_) => source_error(py, path_or_name, "not found"),
                    });
                }
            }
        };
        Self::from_toml(py, &text, &label)
    }

    /// A system from the text of a system file; `label` names it in error messages.
    #[staticmethod]
    #[pyo3(signature = (text, label = "<string>"))]
    fn from_toml(py: Python<'_>, text: &str, label: &str) -> PyResult<Self> {
        let (doc, sys) = no_panic(|| parse_doc(py, text, label))??;
        Ok(PySystem {
            doc,
            label: label.to_string(),
            sys: Arc::new(sys),
        })
    }

    /// A system from a JSON object of the system-file schema (what `to_dict` gives).
    #[staticmethod]
    #[pyo3(signature = (json, label = "<dict>"))]
    fn from_json(py: Python<'_>, json: &str, label: &str) -> PyResult<Self> {
        let v: serde_json::Value = serde_json::from_str(json).map_err(|e| source_error(py, label, e))?;
        let t: toml::Table = toml::Table::try_from(v).map_err(|e| {
            config_error(
                py,
                None,
                &e.to_string(),
                format!("{label}: not a system file's shape: {e}"),
            )
        })?;
        let text = toml::to_string(&t).map_err(|e| source_error(py, label, e))?;
        Self::from_toml(py, &text, label)
    }

    /// The system file as TOML (with the edits made by `set`).
    fn toml(&self) -> PyResult<String> {
        toml::to_string(&self.doc).map_err(|e| PyRuntimeError::new_err(e.to_string()))
    }

    /// The fully resolved system (SI, every default filled in) as a loadable TOML file.
    fn resolved_toml(&self) -> String {
        airloop_config::resolved_toml(&self.sys)
    }

    /// The resolved system file as JSON text (the schema of a system file).
    fn resolved_json(&self) -> PyResult<String> {
        let t: toml::Table = airloop_config::resolved_toml(&self.sys)
            .parse()
            .map_err(|e| PyRuntimeError::new_err(format!("resolved TOML does not parse: {e}")))?;
        serde_json::to_string(&t).map_err(|e| PyRuntimeError::new_err(e.to_string()))
    }

    /// The value at `path` in the system file as JSON text, or None when the file leaves it out.
    fn get_json(&mut self, path: &str) -> PyResult<Option<String>> {
        Ok(edit::get(&self.doc, path).map(|v| serde_json::to_string(&v).unwrap_or_default()))
    }

    /// Sets the value at `path` (`"controller.p_high"`, `"valve_type.solenoid.tau_on"`,
    /// `"node.tank.volume"`) to a string with a unit or a number in SI (pressures gauge Pa),
    /// and resolves the system again: on an error nothing changes.
    fn set(&mut self, py: Python<'_>, path: &str, value: &Bound<'_, PyAny>) -> PyResult<()> {
        let mut doc = self.doc.clone();
        let bad =
            |py: Python<'_>, msg: String| config_error(py, Some(path), &msg, format!("{}: {path}: {msg}", self.label));
        let new = if let Ok(b) = value.extract::<bool>() {
            edit::Value::Bool(b)
        } else if let Ok(s) = value.extract::<String>() {
            edit::Value::Text(s)
        } else if let Ok(i) = value.extract::<i64>() {
            edit::Value::Integer(i)
        } else if let Ok(x) = value.extract::<f64>() {
            edit::Value::Number(x)
        } else {
            return Err(bad(py, "expected a string with a unit, a number or a boolean".into()));
        };
        edit::set(&mut doc, path, new).map_err(|m| bad(py, m))?;
        let text = toml::to_string(&doc).map_err(|e| bad(py, e.to_string()))?;
        let sys = no_panic(|| airloop_config::parse(&text, &self.label))?.map_err(|e| from_config(py, &e))?;
        self.doc = doc;
        self.sys = Arc::new(sys);
        Ok(())
    }

    #[getter]
    fn name(&self) -> String {
        self.sys.name.clone()
    }
    #[getter]
    fn description(&self) -> String {
        self.sys.description.clone()
    }
    /// The mechanisms the layout supports.
    #[getter]
    fn mechanisms(&self) -> Vec<String> {
        self.sys.mechanisms().iter().map(|m| m.as_str().to_string()).collect()
    }
    /// What `run` runs without a mechanism: the file's phase list (`custom`) or its mechanism.
    #[getter]
    fn default_mechanism(&self) -> String {
        self.sys.default_program().label().to_string()
    }
    #[getter]
    fn nodes(&self) -> Vec<String> {
        self.sys.network.nodes.iter().map(|n| n.name.clone()).collect()
    }
    #[getter]
    fn valves(&self) -> Vec<String> {
        self.sys.network.valves.iter().map(|v| v.name.clone()).collect()
    }
    #[getter]
    fn passages(&self) -> Vec<String> {
        self.sys.network.passages.iter().map(|p| p.name.clone()).collect()
    }
    #[getter]
    fn chambers(&self) -> Vec<String> {
        let n = &self.sys.network.nodes;
        self.sys
            .layout
            .chambers
            .iter()
            .map(|c| n[c.sensor].name.clone())
            .collect()
    }
    #[getter]
    fn tank(&self) -> String {
        self.sys.network.nodes[self.sys.layout.tank].name.clone()
    }
    #[getter]
    fn p_atm_pa(&self) -> f64 {
        self.sys.network.air.p_atm_pa
    }
    /// The pump's tank hysteresis (on below, off above), absolute Pa, or None without one.
    #[getter]
    fn pump_hysteresis_abs_pa(&self) -> Option<(f64, f64)> {
        self.sys
            .controller
            .pump
            .as_ref()
            .map(|p| (p.p_tank_low_pa(), p.p_tank_high_pa()))
    }
    /// The controller's thresholds, absolute Pa: (p_high, p_low, Δp).
    #[getter]
    fn thresholds_abs_pa(&self) -> (f64, f64, f64) {
        let t = &self.sys.controller.thresholds;
        (t.p_high_pa, t.p_low_pa, t.dp_recirc_pa)
    }
    #[getter]
    fn duration_s(&self) -> f64 {
        self.sys.simulation.duration_s
    }

    /// One run; see `airloop.run`.
    #[pyo3(signature = (mechanism=None, p_high=None, p_low=None, dp=None, duration=None, events=false, trace=false))]
    #[allow(clippy::too_many_arguments)]
    fn run(
        &self,
        py: Python<'_>,
        mechanism: Option<&str>,
        p_high: Option<&Bound<'_, PyAny>>,
        p_low: Option<&Bound<'_, PyAny>>,
        dp: Option<&Bound<'_, PyAny>>,
        duration: Option<&Bound<'_, PyAny>>,
        events: bool,
        trace: bool,
    ) -> PyResult<PyRun> {
        let wp = WorkingPoint::read(py, &self.sys, p_high, p_low, dp, duration, events)?;
        let mut exp = wp.experiment(py, &self.sys, mechanism)?;
        exp.full_trace = trace;
        let cancel = Arc::new(AtomicBool::new(false));
        exp.options.progress = Progress::cancellable(cancel.clone());
        let sys = &self.sys;
        let r = interruptible(py, &cancel, || airloop_lab::run(sys, &exp))?;
        let r = r.map_err(|e| SimulationError::new_err(e.to_string()))?;
        Ok(PyRun { r })
    }

    /// Runs each mechanism (default: all the layout supports) in parallel; see `airloop.compare`.
    #[pyo3(signature = (mechanisms=None, p_high=None, p_low=None, dp=None, duration=None, events=false, trace=false))]
    #[allow(clippy::too_many_arguments)]
    fn compare(
        &self,
        py: Python<'_>,
        mechanisms: Option<Vec<String>>,
        p_high: Option<&Bound<'_, PyAny>>,
        p_low: Option<&Bound<'_, PyAny>>,
        dp: Option<&Bound<'_, PyAny>>,
        duration: Option<&Bound<'_, PyAny>>,
        events: bool,
        trace: bool,
    ) -> PyResult<Vec<PyRun>> {
        let wp = WorkingPoint::read(py, &self.sys, p_high, p_low, dp, duration, events)?;
        let ms = match mechanisms {
            Some(ms) => ms,
            None => self.mechanisms(),
        };
        let cancel = Arc::new(AtomicBool::new(false));
        let mut exps = Vec::new();
        for m in &ms {
            let mut e = wp.experiment(py, &self.sys, Some(m))?;
            e.full_trace = trace;
            e.options.progress = Progress::cancellable(cancel.clone());
            exps.push(e);
        }
        let sys = &self.sys;
        let rs = interruptible(py, &cancel, || {
            use rayon::prelude::*;
            exps.par_iter().map(|e| airloop_lab::run(sys, e)).collect::<Vec<_>>()
        })?;
        rs.into_iter()
            .zip(&ms)
            .map(|(r, m)| {
                r.map(|r| PyRun { r })
                    .map_err(|e| SimulationError::new_err(format!("{m}: {e}")))
            })
            .collect()
    }

    /// A grid of runs in parallel (rayon); rows as JSON text in the grid's order. A run that
    /// fails is a row with its error in `note` and NaN indicators.
    /// `row`: `full` or `core` (`airloop_lab::RowContent`), as `airloop sweep --row`.
    #[pyo3(signature = (p_high=None, dp=None, mechanisms=None, p_low=None, duration=None, events=false, jobs=None, max_runs=10_000, row="full"))]
    #[allow(clippy::too_many_arguments)]
    fn sweep(
        &self,
        py: Python<'_>,
        p_high: Option<Vec<Bound<'_, PyAny>>>,
        dp: Option<Vec<Bound<'_, PyAny>>>,
        mechanisms: Option<Vec<String>>,
        p_low: Option<&Bound<'_, PyAny>>,
        duration: Option<&Bound<'_, PyAny>>,
        events: bool,
        jobs: Option<usize>,
        max_runs: usize,
        row: &str,
    ) -> PyResult<String> {
        let content = parse_row(py, row)?;
        let wp = WorkingPoint::read(py, &self.sys, None, p_low, None, duration, events)?;
        let mut exps = self.sweep_experiments(py, p_high, dp, mechanisms, &wp, max_runs)?;
        for e in &mut exps {
            e.core_only = content.core_only();
        }
        // On Ctrl-C the runs not yet started are skipped and those under way stop at their
        // next step (the engine's cancel flag), so the KeyboardInterrupt comes at once.
        let cancel = Arc::new(AtomicBool::new(false));
        for e in &mut exps {
            e.options.progress = Progress::cancellable(cancel.clone());
        }
        let sys = &self.sys;
        let stop = &cancel;
        let rows = interruptible(py, &cancel, || -> Result<Vec<ResultRow>, String> {
            let go = || {
                airloop_lab::parallel_map(exps.len(), |k| {
                    let e = &exps[k];
                    if stop.load(Ordering::Relaxed) {
                        return failed_row(e, "interrupted".into());
                    }
                    match airloop_lab::run_row(sys, e) {
                        Ok(row) => row,
                        Err(err) => failed_row(e, err.to_string()),
                    }
                })
            };
            match jobs {
                Some(j) => rayon::ThreadPoolBuilder::new()
                    .num_threads(j)
                    .build()
                    .map(|p| p.install(go))
                    .map_err(|e| e.to_string()),
                None => Ok(go()),
            }
        })?;
        let rows = rows.map_err(PyRuntimeError::new_err)?;
        serde_json::to_string(&rows).map_err(|e| PyRuntimeError::new_err(e.to_string()))
    }

    /// The working points of a sweep's grid, in its order: `(mechanism, p_high_pa, dp_pa)`
    /// (gauge Pa), for spreading the runs over other machines (`sweep(client=...)`).
    #[pyo3(signature = (p_high=None, dp=None, mechanisms=None, max_runs=10_000))]
    fn grid(
        &self,
        py: Python<'_>,
        p_high: Option<Vec<Bound<'_, PyAny>>>,
        dp: Option<Vec<Bound<'_, PyAny>>>,
        mechanisms: Option<Vec<String>>,
        max_runs: usize,
    ) -> PyResult<Vec<(String, f64, f64)>> {
        let wp = WorkingPoint::read(py, &self.sys, None, None, None, None, false)?;
        let exps = self.sweep_experiments(py, p_high, dp, mechanisms, &wp, max_runs)?;
        Ok(exps
            .iter()
            .map(|e| (e.mechanism.as_str().to_string(), e.p_high_pa, e.dp_pa))
            .collect())
    }
}

impl PySystem {
    /// The experiments of a sweep's grid at the working point `wp`, in the grid's order, each
    /// one's thresholds checked; the grid bounded by `max_runs` before it is built.
    fn sweep_experiments(
        &self,
        py: Python<'_>,
        p_high: Option<Vec<Bound<'_, PyAny>>>,
        dp: Option<Vec<Bound<'_, PyAny>>>,
        mechanisms: Option<Vec<String>>,
        wp: &WorkingPoint,
        max_runs: usize,
    ) -> PyResult<Vec<Experiment>> {
        let atm = self.sys.network.air.p_atm_pa;
        let ms: Vec<Mechanism> = match mechanisms {
            Some(ms) => ms
                .iter()
                .map(|m| mechanism_of(py, &self.sys, m))
                .collect::<PyResult<_>>()?,
            None => self.sys.mechanisms(),
        };
        let base = wp.experiment(py, &self.sys, Some(ms.first().map_or("dido", |m| m.as_str())))?;
        let axis = |name: &str, vs: Option<Vec<Bound<'_, PyAny>>>, d: Dimension, default: f64| -> PyResult<Vec<f64>> {
            match vs {
                None => Ok(vec![default]),
                Some(vs) => vs
                    .iter()
                    .enumerate()
                    .map(|(i, v)| Ok(quantity(py, &format!("{name}[{i}]"), Some(v), d, atm)?.unwrap_or(default)))
                    .collect(),
            }
        };
        let grid = SweepGrid {
            mechanisms: ms,
            p_high_pa: axis("p_high", p_high, Dimension::Pressure, base.p_high_pa)?,
            dp_pa: axis("dp", dp, Dimension::PressureDifference, base.dp_pa)?,
        };
        let runs = grid.runs().unwrap_or(usize::MAX);
        if runs > max_runs {
            let msg = format!("the grid has {runs} runs, more than max_runs = {max_runs} (raise max_runs to run it)");
            return Err(config_error(py, Some("max_runs"), &msg, msg.clone()));
        }
        let exps = grid.experiments(&base);
        for e in &exps {
            check_thresholds(py, &self.sys, e, e.mechanism)?;
        }
        Ok(exps)
    }
}

fn failed_row(e: &Experiment, why: String) -> ResultRow {
    ResultRow {
        note: Some(format!("error: {why}")),
        ..ResultRow::unfilled(e)
    }
}

fn mechanism_of(py: Python<'_>, sys: &System, m: &str) -> PyResult<Mechanism> {
    let mech: Mechanism = m.parse().map_err(|e: airloop_control::UnknownMechanism| {
        let msg = format!("{e}; one of: {}", Mechanism::ALL.map(|m| m.as_str()).join(", "));
        field_error(py, "mechanism", &msg)
    })?;
    sys.check_mechanism(mech)
        .map_err(|msg| config_error(py, Some("mechanism"), &msg, msg.clone()))?;
    Ok(mech)
}

/// The run arguments given from Python, in SI (pressures gauge Pa).
struct WorkingPoint {
    p_high: Option<f64>,
    p_low: Option<f64>,
    dp: Option<f64>,
    duration: Option<f64>,
    events: bool,
}

impl WorkingPoint {
    fn read(
        py: Python<'_>,
        sys: &System,
        p_high: Option<&Bound<'_, PyAny>>,
        p_low: Option<&Bound<'_, PyAny>>,
        dp: Option<&Bound<'_, PyAny>>,
        duration: Option<&Bound<'_, PyAny>>,
        events: bool,
    ) -> PyResult<Self> {
        let atm = sys.network.air.p_atm_pa;
        let duration = quantity(py, "duration", duration, Dimension::Time, atm)?;
        if let Some(d) = duration
            && d <= 0.0
        {
            let msg = format!("duration {d} s must be positive");
            return Err(field_error(py, "duration", &msg));
        }
        Ok(WorkingPoint {
            p_high: quantity(py, "p_high", p_high, Dimension::Pressure, atm)?,
            p_low: quantity(py, "p_low", p_low, Dimension::Pressure, atm)?,
            dp: quantity(py, "dp", dp, Dimension::PressureDifference, atm)?,
            duration,
            events,
        })
    }

    /// The experiment the CLI's `run` would make of the same arguments (cli `experiment_of`).
    fn experiment(&self, py: Python<'_>, sys: &System, mechanism: Option<&str>) -> PyResult<Experiment> {
        let program = match mechanism {
            Some(m) => Program::Template(mechanism_of(py, sys, m)?),
            None => sys.default_program(),
        };
        let mech = match program {
            Program::Custom => sys.controller.mechanism,
            Program::Template(m) => m,
        };
        let mut exp = Experiment::from_system(sys, mech);
        exp.custom = program == Program::Custom;
        if exp.custom && (self.p_high.is_some() || self.p_low.is_some() || self.dp.is_some()) {
            let msg = format!(
                "system '{}' runs its own phase list ([[controller.phase]]), whose thresholds are in the file; \
                 p_high, p_low and dp apply to the templates only (give a mechanism to run one)",
                sys.name
            );
            return Err(config_error(py, Some("mechanism"), &msg, msg.clone()));
        }
        if let Some(p) = self.p_high {
            exp.p_high_pa = p;
        }
        if let Some(p) = self.p_low {
            exp.p_low_pa = p;
        }
        if let Some(p) = self.dp {
            exp.dp_pa = p;
        }
        if let Some(d) = self.duration {
            exp.options.duration_s = d;
        }
        if self.events {
            exp.options.mode = Mode::EventLocated;
        }
        if !exp.custom {
            check_thresholds(py, sys, &exp, mech)?;
        }
        exp.fit_window_to_duration();
        Ok(exp)
    }
}

/// control's one threshold check, its message under the field's name.
fn check_thresholds(py: Python<'_>, sys: &System, exp: &Experiment, mech: Mechanism) -> PyResult<()> {
    exp.thresholds(sys).validate(mech).map_err(|e| {
        let field = match &e {
            airloop_control::ControlError::BadThreshold { field, .. } => match field {
                airloop_control::ThresholdField::PHigh => "p_high",
                airloop_control::ThresholdField::PLow => "p_low",
                airloop_control::ThresholdField::Dp => "dp",
                _ => "thresholds",
            },
            _ => "thresholds",
        };
        let msg = format!(
            "{e} (p_high = {} kPa, p_low = {} kPa, dp = {} kPa gauge, {})",
            exp.p_high_pa / 1e3,
            exp.p_low_pa / 1e3,
            exp.dp_pa / 1e3,
            mech.as_str()
        );
        field_error(py, field, &msg)
    })
}

// ---------------------------------------------------------------------------------------------
// Run results

/// The result of one run: its row (the JSON contract) and, when asked for, its trace.
#[pyclass(module = "airloop._core", name = "RunResult", frozen)]
struct PyRun {
    r: RunResult,
}

/// The bytes of `xs`, in one copy (no per-sample work).
fn f64_bytes<'py>(py: Python<'py>, xs: &[f64]) -> Bound<'py, PyByteArray> {
    // SAFETY: f64 has no padding and every byte pattern is a valid u8; the length is exact.
    let b = unsafe { std::slice::from_raw_parts(xs.as_ptr().cast::<u8>(), std::mem::size_of_val(xs)) };
    PyByteArray::new(py, b)
}

/// Columns `cols[j][i]` one after the other (column-major: numpy views it as the transpose,
/// sample × column, without a copy).
fn f64_columns<'py>(py: Python<'py>, cols: &[Vec<f64>], n: usize) -> PyResult<Bound<'py, PyByteArray>> {
    let out = PyByteArray::new_with(py, n * cols.len() * 8, |buf| {
        for (j, c) in cols.iter().enumerate() {
            // SAFETY: as in `f64_bytes`.
            let b = unsafe { std::slice::from_raw_parts(c.as_ptr().cast::<u8>(), std::mem::size_of_val(c.as_slice())) };
            buf[j * n * 8..(j + 1) * n * 8].copy_from_slice(b);
        }
        Ok(())
    })?;
    Ok(out)
}

fn bool_columns<'py>(py: Python<'py>, cols: &[&[bool]], n: usize) -> PyResult<Bound<'py, PyByteArray>> {
    PyByteArray::new_with(py, n * cols.len(), |buf| {
        for (j, c) in cols.iter().enumerate() {
            for (o, v) in buf[j * n..(j + 1) * n].iter_mut().zip(c.iter()) {
                *o = u8::from(*v);
            }
        }
        Ok(())
    })
}

fn trace_names<'py>(py: Python<'py>, t: &Trace) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("n", t.len())?;
    d.set_item("node_names", &t.node_names)?;
    d.set_item("valve_names", &t.valve_names)?;
    d.set_item("actuator_names", &t.actuator_names)?;
    d.set_item("passage_names", &t.passage_names)?;
    Ok(d)
}

/// One signal of the trace as a byte buffer: f64 (bool as u8), column-major for matrices.
fn trace_column<'py>(py: Python<'py>, t: &Trace, key: &str) -> PyResult<Bound<'py, PyByteArray>> {
    let n = t.len();
    match key {
        "t_s" => Ok(f64_bytes(py, &t.t_s)),
        "p_abs_pa" => f64_columns(py, &t.p_abs_pa, n),
        "volume_m3" => f64_columns(py, &t.volume_m3, n),
        "theta_rad" => f64_columns(py, &t.theta_rad, n),
        "gamma" => f64_columns(py, &t.gamma, n),
        "passage_flow_kg_s" => f64_columns(py, &t.passage_flow_kg_s, n),
        "pump_power_w" => Ok(f64_bytes(py, &t.pump_power_w)),
        "valve_power_w" => Ok(f64_bytes(py, &t.valve_power_w)),
        "command" => bool_columns(py, &t.command.iter().map(Vec::as_slice).collect::<Vec<_>>(), n),
        "pump_on" => bool_columns(py, &[&t.pump_on], n),
        _ => Err(PyValueError::new_err(format!("no signal `{key}` in a trace"))),
    }
}

/// Valve and pump electric energy, J, and on-times, s, as `airloop.Run.energy` and
/// `Cosim.energy` give them.
fn energy_dict<'py>(py: Python<'py>, e: &EnergyTotals) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("valve_energy_j", e.valve_energy_j)?;
    d.set_item("pump_energy_j", e.pump_energy_j)?;
    d.set_item("pump_on_s", e.pump_on_s)?;
    d.set_item("valve_on_s", &e.valve_on_s)?;
    Ok(d)
}

fn mass_dict<'py>(py: Python<'py>, m: &MassAccount) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("imbalance_kg", m.imbalance_kg())?;
    d.set_item("relative_imbalance", m.relative_imbalance())?;
    d.set_item("pumped_kg", &m.pumped_kg)?;
    let nodes = PyDict::new(py);
    for n in &m.nodes {
        let e = PyDict::new(py);
        e.set_item("initial_kg", n.initial_kg)?;
        e.set_item("final_kg", n.final_kg)?;
        e.set_item("from_atmosphere_kg", n.from_atmosphere_kg)?;
        e.set_item("to_atmosphere_kg", n.to_atmosphere_kg)?;
        nodes.set_item(&n.name, e)?;
    }
    d.set_item("nodes", nodes)?;
    Ok(d)
}

#[pymethods]
impl PyRun {
    /// The row as the CLI's `--json` prints it.
    fn row_json(&self) -> PyResult<String> {
        serde_json::to_string(&self.r.row).map_err(|e| PyRuntimeError::new_err(e.to_string()))
    }
    /// The trace's length and column names, or None when the run kept no trace.
    fn trace_names<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyDict>>> {
        match &self.r.outcome.trace {
            Some(t) => trace_names(py, t).map(Some),
            None => Ok(None),
        }
    }
    /// One signal of the trace as bytes (see `airloop.Trace`).
    fn trace_column<'py>(&self, py: Python<'py>, key: &str) -> PyResult<Bound<'py, PyByteArray>> {
        match &self.r.outcome.trace {
            Some(t) => trace_column(py, t, key),
            None => Err(PyValueError::new_err("the run kept no trace (run with trace=True)")),
        }
    }
    fn mass_account<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        mass_dict(py, &self.r.outcome.mass)
    }
    fn cycle_ends_s(&self) -> Vec<f64> {
        self.r.outcome.cycle_ends_s.clone()
    }
    fn final_p_abs_pa(&self) -> Vec<f64> {
        self.r.outcome.final_p_abs_pa.clone()
    }
    fn energy<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        energy_dict(py, &self.r.outcome.energy)
    }
}

// ---------------------------------------------------------------------------------------------
// Co-simulation

/// What a [`Cosim`] borrows, kept on the heap at a fixed address for the handle's lifetime.
struct Owned {
    net: airloop_model::Network,
    opts: Options,
    ctl: PhaseController,
}

// One per handle, never in a collection: the size difference costs nothing.
#[allow(clippy::large_enum_variant)]
enum AnyCosim {
    Plant(Cosim<'static, External>),
    Ctl(Cosim<'static, PhaseController>),
}

/// The co-simulation handle: the plant stepped from Python, driven by Python (plant only) or
/// by airloop's controller inside.
#[pyclass(module = "airloop._core", name = "Cosim", unsendable)]
struct PyCosim {
    /// Declared (and dropped, see `Drop`) before `owned`, which it borrows.
    cs: Option<AnyCosim>,
    owned: *mut Owned,
    #[pyo3(get)]
    node_names: Vec<String>,
    #[pyo3(get)]
    valve_names: Vec<String>,
}

impl Drop for PyCosim {
    fn drop(&mut self) {
        self.cs = None;
        // SAFETY: `owned` came from `Box::into_raw` in `new` and nothing borrows it any more:
        // the only borrower, the Cosim, was dropped on the line above.
        drop(unsafe { Box::from_raw(self.owned) });
    }
}

fn cosim_err(e: CosimError) -> PyErr {
    match e {
        CosimError::Sim(_) | CosimError::Stalled(_) | CosimError::Failed => SimulationError::new_err(e.to_string()),
        e => PyValueError::new_err(e.to_string()),
    }
}

macro_rules! with_cs {
    ($self:expr, $c:ident => $e:expr) => {
        match $self
            .cs
            .as_mut()
            .expect("the handle holds a co-simulation until it is dropped")
        {
            AnyCosim::Plant($c) => $e,
            AnyCosim::Ctl($c) => $e,
        }
    };
}

#[pymethods]
impl PyCosim {
    /// `Cosim(system, controller=False, mechanism=None, p_high=None, p_low=None, dp=None, duration=None)`.
    #[new]
    #[pyo3(signature = (system, controller=false, mechanism=None, p_high=None, p_low=None, dp=None, duration=None))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        py: Python<'_>,
        system: PyRef<'_, PySystem>,
        controller: bool,
        mechanism: Option<&str>,
        p_high: Option<&Bound<'_, PyAny>>,
        p_low: Option<&Bound<'_, PyAny>>,
        dp: Option<&Bound<'_, PyAny>>,
        duration: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        let sys = &system.sys;
        let wp = WorkingPoint::read(py, sys, p_high, p_low, dp, duration, false)?;
        let exp = wp.experiment(py, sys, mechanism)?;
        let ctl = sys
            .controller(exp.program(), &exp.thresholds(sys))
            .map_err(|e| from_config(py, &e))?;
        let mut opts = exp.options.clone();
        opts.record_hz = None;
        let owned = Box::into_raw(Box::new(Owned {
            net: sys.network.clone(),
            opts,
            ctl,
        }));
        // SAFETY: `owned` stays at its address until `Drop`, which drops the Cosim first; the
        // controller is borrowed mutably by the Cosim only, the network and options shared.
        let (net, opts, ctl): (&'static _, &'static _, &'static mut _) =
            unsafe { (&(*owned).net, &(*owned).opts, &mut (*owned).ctl) };
        let cs = no_panic(|| {
            if controller {
                Cosim::with_controller(net, ctl, opts).map(AnyCosim::Ctl)
            } else {
                Cosim::plant_only(net, opts).map(AnyCosim::Plant)
            }
        });
        let cs = match cs.and_then(|r| r.map_err(cosim_err)) {
            Ok(cs) => cs,
            Err(e) => {
                // SAFETY: nothing borrows `owned`: the Cosim that would have was not made.
                drop(unsafe { Box::from_raw(owned) });
                return Err(e);
            }
        };
        Ok(PyCosim {
            cs: Some(cs),
            owned,
            node_names: sys.network.nodes.iter().map(|n| n.name.clone()).collect(),
            valve_names: sys.network.valves.iter().map(|v| v.name.clone()).collect(),
        })
    }

    /// Advances to the communication time `t_s`, s.
    fn step_to(&mut self, t_s: f64) -> PyResult<()> {
        no_panic(|| with_cs!(self, c => c.step_to(t_s)))?.map_err(cosim_err)
    }
    /// Advances by `h_s`, s.
    fn step(&mut self, h_s: f64) -> PyResult<()> {
        no_panic(|| with_cs!(self, c => c.step(h_s)))?.map_err(cosim_err)
    }
    fn reset(&mut self) -> PyResult<()> {
        no_panic(|| with_cs!(self, c => c.reset()))?.map_err(cosim_err)
    }
    /// Valve `index` energized (True) or not, from now on (plant only).
    fn set_valve(&mut self, index: usize, on: bool) -> PyResult<()> {
        with_cs!(self, c => c.set_valve(index, on)).map_err(cosim_err)
    }
    fn set_pump(&mut self, on: bool) -> PyResult<()> {
        with_cs!(self, c => c.set_pump(on)).map_err(cosim_err)
    }
    /// All valve commands at once (one per valve) and, if given, the pump (plant only).
    #[pyo3(signature = (valves, pump=None))]
    fn set_commands(&mut self, valves: Vec<bool>, pump: Option<bool>) -> PyResult<()> {
        let pump = pump.unwrap_or_else(|| with_cs!(self, c => c.commands_set().pump));
        let cmd = Commands { valves, pump };
        with_cs!(self, c => c.set_commands(&cmd)).map_err(cosim_err)
    }
    #[getter]
    fn time(&mut self) -> f64 {
        with_cs!(self, c => c.time())
    }
    #[getter]
    fn stop_time(&mut self) -> f64 {
        with_cs!(self, c => c.stop_time())
    }
    #[getter]
    fn controller_inside(&mut self) -> bool {
        with_cs!(self, c => c.controller_inside())
    }
    /// Absolute pressure of each node, Pa.
    fn pressures(&mut self) -> Vec<f64> {
        with_cs!(self, c => c.pressures().to_vec())
    }
    fn volumes(&mut self) -> Vec<f64> {
        with_cs!(self, c => c.volumes().to_vec())
    }
    fn bending_angles(&mut self) -> Vec<f64> {
        with_cs!(self, c => c.bending_angles().to_vec())
    }
    fn open_degrees(&mut self) -> Vec<f64> {
        with_cs!(self, c => c.open_degrees().to_vec())
    }
    fn passage_flows(&mut self) -> Vec<f64> {
        with_cs!(self, c => c.passage_flows().to_vec())
    }
    /// The valve commands in force (set from outside or by the controller inside).
    fn commands(&mut self) -> Vec<bool> {
        with_cs!(self, c => c.commands().valves.clone())
    }
    #[getter]
    fn pump_on(&mut self) -> bool {
        with_cs!(self, c => c.pump_on())
    }
    #[getter]
    fn pump_power_w(&mut self) -> f64 {
        with_cs!(self, c => c.pump_power_w())
    }
    #[getter]
    fn valve_power_w(&mut self) -> f64 {
        with_cs!(self, c => c.valve_power_w())
    }
    /// Completed cycles of the controller inside (0 in plant-only mode).
    #[getter]
    fn cycles(&mut self) -> u64 {
        with_cs!(self, c => c.cycles())
    }
    /// Energy totals since t = 0: valve and pump electric energy, J; on-times, s.
    fn energy<'py>(&mut self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        with_cs!(self, c => energy_dict(py, c.energy()))
    }
    /// The mass account since t = 0 (held, exchanged with the atmosphere, pumped), kg.
    fn mass_account<'py>(&mut self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let m = no_panic(|| with_cs!(self, c => c.mass_account()))?.map_err(cosim_err)?;
        mass_dict(py, &m)
    }
}

/// A gauge pressure, Pa, from text (`"75 kPa"`, `"176 kPa abs"` against `p_atm_pa`), read
/// as a system file reads it.
#[pyfunction]
#[pyo3(signature = (text, p_atm_pa = 101_325.0))]
fn gauge_pa(py: Python<'_>, text: &str, p_atm_pa: f64) -> PyResult<f64> {
    units::pressure_gauge(text.trim(), p_atm_pa).map_err(|e| config_error(py, None, &e.to_string(), e.to_string()))
}

// ---------------------------------------------------------------------------------------------
// Measured logs

/// A byte buffer from Python (numpy's `tobytes()`) as native-endian 8-byte values: float64
/// columns, int64 codes.
fn ne_words<T>(b: &Bound<'_, PyBytes>, from: fn([u8; 8]) -> T) -> Vec<T> {
    b.as_bytes()
        .chunks_exact(8)
        .map(|c| from(c.try_into().unwrap_or([0; 8])))
        .collect()
}

fn f64s(b: &Bound<'_, PyBytes>) -> Vec<f64> {
    ne_words(b, f64::from_ne_bytes)
}

/// A measured log file (the `airloop analyze` CSV format), read with the interpreter lock
/// released; `analyze_path` and `calibrate_system` read theirs here.
fn measured_log_path(
    py: Python<'_>,
    path: &str,
    opts: &airloop_analysis::LogCsvOptions,
) -> PyResult<airloop_analysis::MeasuredLog> {
    released(py, || airloop_analysis::read_log_csv_path(path, opts))?
        .map_err(|e| source_error(py, &format!("log '{path}'"), e))
}

/// A measured log given as named columns.
fn measured_log_columns(
    py: Python<'_>,
    names: &[String],
    columns: Vec<Vec<f64>>,
    opts: &airloop_analysis::LogCsvOptions,
) -> PyResult<airloop_analysis::MeasuredLog> {
    no_panic(|| airloop_analysis::log_from_columns(names, columns, opts))?.map_err(|e| source_error(py, "log", e))
}

/// The indicators of a measured log, as `airloop analyze --json` computes them: the choices
/// of window, valve power and pump power are `airloop_analysis::analyze_measured`'s; only the
/// messages name Python's keywords.
fn analyze_log(
    py: Python<'_>,
    log: airloop_analysis::MeasuredLog,
    valve_power_w: Option<f64>,
    pump_power_w: Option<f64>,
    window_s: Option<f64>,
) -> PyResult<String> {
    use airloop_analysis::{MeasuredError, MeasuredOptions, MeasuredRow, analyze_measured};
    let options = MeasuredOptions {
        valve_power_w,
        pump_power_w,
        window_s,
    };
    let a = analyze_measured(&log.record, &options).map_err(|e| match e {
        MeasuredError::Window(w) => log_field_error(py, "window", &format!("window {w} s must be positive")),
        MeasuredError::PumpPowerNeedsPumpColumn => log_field_error(
            py,
            "pump_power",
            "pump_power needs a `pump` column (0/1) saying when the pump runs",
        ),
        MeasuredError::NoPumpPower => log_field_error(
            py,
            "pump_power",
            "the log has no pump_power_w column: give pump_power (W, drawn while the `pump` column is 1)",
        ),
        MeasuredError::Log(e) => log_field_error(py, "log", &e.to_string()),
    })?;
    let mut row =
        serde_json::to_value(MeasuredRow::from(&a)).map_err(|e| log_field_error(py, "log", &e.to_string()))?;
    row["ignored_columns"] = log.ignored_columns.into();
    Ok(row.to_string())
}

/// Indicators of a measured log file (CSV, the `airloop analyze` format), as JSON text.
#[pyfunction]
#[pyo3(signature = (path, valve_power_w=None, pump_power_w=None, window_s=None))]
fn analyze_path(
    py: Python<'_>,
    path: &str,
    valve_power_w: Option<f64>,
    pump_power_w: Option<f64>,
    window_s: Option<f64>,
) -> PyResult<String> {
    let log = measured_log_path(py, path, &airloop_analysis::LogCsvOptions::default())?;
    no_panic(|| analyze_log(py, log, valve_power_w, pump_power_w, window_s))?
}

/// Indicators of a measured log given as named columns (f64 bytes each), as JSON text.
#[pyfunction]
#[pyo3(signature = (names, columns, valve_power_w=None, pump_power_w=None, window_s=None))]
fn analyze_columns(
    py: Python<'_>,
    names: Vec<String>,
    columns: Vec<Bound<'_, PyBytes>>,
    valve_power_w: Option<f64>,
    pump_power_w: Option<f64>,
    window_s: Option<f64>,
) -> PyResult<String> {
    let columns = columns.iter().map(f64s).collect();
    let log = measured_log_columns(py, &names, columns, &airloop_analysis::LogCsvOptions::default())?;
    no_panic(|| analyze_log(py, log, valve_power_w, pump_power_w, window_s))?
}

/// The result row's fields in the contract's order (`airloop_lab::ResultRow::FIELDS`).
#[pyfunction]
fn row_fields() -> Vec<&'static str> {
    airloop_lab::ResultRow::FIELDS.to_vec()
}

/// `row` as a sweep takes it (`full` or `core`, `airloop_lab::RowContent`), by its canonical
/// name; a `ConfigError` on `row` otherwise.
#[pyfunction]
fn row_content(py: Python<'_>, row: &str) -> PyResult<&'static str> {
    parse_row(py, row).map(airloop_lab::RowContent::as_str)
}

fn parse_row(py: Python<'_>, row: &str) -> PyResult<airloop_lab::RowContent> {
    row.parse().map_err(|e: String| field_error(py, "row", &e))
}

/// The names of the embedded systems, the default first.
#[pyfunction]
fn embedded() -> Vec<&'static str> {
    airloop_config::embedded().iter().map(|(n, _)| *n).collect()
}

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("ConfigError", m.py().get_type::<ConfigError>())?;
    m.add("SimulationError", m.py().get_type::<SimulationError>())?;
    m.add_class::<PySystem>()?;
    m.add_class::<PyRun>()?;
    m.add_class::<PyCosim>()?;
    m.add_function(wrap_pyfunction!(embedded, m)?)?;
    m.add_function(wrap_pyfunction!(row_fields, m)?)?;
    m.add_function(wrap_pyfunction!(row_content, m)?)?;
    m.add_function(wrap_pyfunction!(gauge_pa, m)?)?;
    m.add_function(wrap_pyfunction!(analyze_path, m)?)?;
    m.add_function(wrap_pyfunction!(analyze_columns, m)?)?;
    m.add_function(wrap_pyfunction!(fit::fit_pump, m)?)?;
    m.add_function(wrap_pyfunction!(fit::fit_flow, m)?)?;
    m.add_function(wrap_pyfunction!(fit::fit_valve, m)?)?;
    m.add_function(wrap_pyfunction!(fit::calibrate_system, m)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
