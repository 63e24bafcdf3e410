//! Measured data: the bench-log fits (`airloop fit pump|flow|valve`) and the trace calibration
//! (`airloop calibrate`), through the same library calls as the CLI (`airloop_fit::characterize_*`,
//! `measured_trace`, `calibration_snippet`). A log is a path or columns of f64 (one byte buffer
//! per column, the `test` column as codes and labels); results go back as JSON text that
//! `airloop/__init__.py` turns into result objects.

use std::sync::Arc;
use std::sync::atomic::AtomicBool;

use airloop_config::units::{self, Dimension};
use airloop_config::{Program, System};
use airloop_engine::{Mode, Options, Progress};
use airloop_fit::units::RHO_N;
use airloop_fit::{
    CalibrateError, CalibrateOptions, CharacterizeError, CurveForm, DEFAULT_MAX_LOG_BYTES, DEFAULT_MAX_RECORD_SAMPLES,
    Estimates, FitError, FitQuality, FlowModels, FlowRequest, FreeParam, LogColumns, LogError, LogLimits, PumpRequest,
    ValveRequest, calibrate, calibration_snippet, characterize_flow, characterize_pump, characterize_valve,
    measured_trace, set_param,
};
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict};
use serde_json::{Value, json};

use super::{
    PySystem, SimulationError, config_error, config_error_at, f64s, field_error, given, interruptible, log_field_error,
    measured_log_columns, measured_log_path, mechanism_of, ne_words, released,
};

/// A log as the package passes it, one argument (`airloop._log_args`): `(path, names,
/// columns, test_codes, test_labels)`, a path or column names with one float64 byte buffer
/// each, and the `test` column as int64 codes and their labels.
#[derive(FromPyObject)]
pub(crate) struct LogArg<'py>(
    Option<String>,
    Option<Vec<String>>,
    Option<Vec<Bound<'py, PyBytes>>>,
    Option<Bound<'py, PyBytes>>,
    Option<Vec<String>>,
);

/// A bench log from Python.
enum Log {
    Path(String),
    Columns {
        names: Vec<String>,
        columns: Vec<Vec<f64>>,
        test: Option<(Vec<usize>, Vec<String>)>,
    },
}

impl Log {
    fn from_py(py: Python<'_>, log: LogArg<'_>) -> PyResult<Log> {
        let LogArg(path, names, columns, test_codes, test_labels) = log;
        if let Some(p) = path {
            return Ok(Log::Path(p));
        }
        let names = names.unwrap_or_default();
        let columns: Vec<Vec<f64>> = columns.unwrap_or_default().iter().map(f64s).collect();
        let test = match (test_codes, test_labels) {
            (Some(c), Some(labels)) => {
                let codes = ne_words(&c, i64::from_ne_bytes);
                if let Some(i) = codes.iter().position(|&c| c < 0) {
                    let msg = format!(
                        "row {} (position {i}), column `test`: no label (a missing value); every row of a test log needs its test's label",
                        airloop_fit::column_row(i)
                    );
                    return Err(log_field_error(py, "test", &msg));
                }
                Some((codes.into_iter().map(|c| c as usize).collect(), labels))
            }
            _ => None,
        };
        Ok(Log::Columns { names, columns, test })
    }

    /// Reads the log with the interpreter lock released: its file with `from_file`, or the
    /// columns Python gave with `from_columns` (the same reader behind both); an error names
    /// the column and row.
    fn read<T: Send>(
        &self,
        py: Python<'_>,
        from_file: impl FnOnce(&str) -> Result<T, LogError> + Send,
        from_columns: impl FnOnce(LogColumns<'_>) -> Result<T, LogError> + Send,
    ) -> PyResult<T> {
        released(py, || match self {
            Log::Path(p) => from_file(p),
            Log::Columns { names, columns, test } => from_columns(LogColumns {
                names,
                columns,
                test: test.as_ref().map(|(c, l)| (c.as_slice(), l.as_slice())),
            }),
        })?
        .map_err(|e| self.error(py, e))
    }

    /// A reader's error as a `ConfigError` naming the column (`.path`) and row (`.line`); for
    /// columns, the row is also given as the table's position.
    fn error(&self, py: Python<'_>, e: LogError) -> PyErr {
        let (row, column) = log_error_place(&e);
        let msg = e.to_string();
        match self {
            Log::Path(p) => config_error_at(
                py,
                column.as_deref(),
                &msg,
                format!("log '{p}': {msg}"),
                Some(p),
                row.map(|r| r as usize),
                None,
            ),
            Log::Columns { .. } => {
                let full = match row {
                    Some(r) if r >= 2 => format!(
                        "log: {msg} (row {r} counts as in the table's CSV file, header = row 1: position {})",
                        r - 2
                    ),
                    _ => format!("log: {msg}"),
                };
                config_error_at(py, column.as_deref(), &msg, full, None, row.map(|r| r as usize), None)
            }
        }
    }
}

/// The row and column a reader's error names.
fn log_error_place(e: &LogError) -> (Option<u64>, Option<String>) {
    use LogError::*;
    match e {
        NotFinite { row, column, .. }
        | OutOfRange { row, column, .. }
        | TimeNotIncreasing { row, column, .. }
        | Gap { row, column, .. }
        | NotConstant { row, column, .. } => (Some(*row), Some(column.clone())),
        MultipleTests { row, .. } => (Some(*row), Some("test".into())),
        Csv { row, .. } | Truncated { row } | TooLarge { row, .. } => (Some(*row), None),
        MissingColumn { column, .. } | WrongUnit { column, .. } | DuplicateColumn { column } => {
            (None, Some(column.clone()))
        }
        _ => (None, None),
    }
}

/// The Python keyword of a request's field that a fit's error names (the library's fields are
/// in SI: `tank_volume_m3` is given as `tank_volume`).
fn keyword_of(field: &str) -> &str {
    match field {
        "poly_degree" => "degree",
        "tank_volume_m3" => "tank_volume",
        f => f,
    }
}

fn fit_error(py: Python<'_>, e: &FitError) -> PyErr {
    let path = match e {
        FitError::InvalidParameter { name, .. } => Some(keyword_of(name).to_string()),
        FitError::MissingInput { column, .. } => Some(column.to_string()),
        FitError::InvalidName { .. } => Some("name".to_string()),
        _ => None,
    };
    let msg = e.to_string();
    config_error(
        py,
        path.as_deref(),
        &msg,
        format!("{}: {msg}", path.as_deref().unwrap_or("fit")),
    )
}

fn characterize_error(py: Python<'_>, e: CharacterizeError) -> PyErr {
    let (CharacterizeError::Fit(e) | CharacterizeError::Name(e)) = e;
    fit_error(py, &e)
}

/// The argument `name`'s value among `options` (its spelling, its value).
fn choice<T: Copy>(py: Python<'_>, name: &str, value: &str, options: &[(&str, T)]) -> PyResult<T> {
    match options.iter().find(|(s, _)| *s == value) {
        Some(&(_, v)) => Ok(v),
        None => {
            let allowed: Vec<&str> = options.iter().map(|(s, _)| *s).collect();
            let msg = format!("{name} '{value}': one of {}", allowed.join(", "));
            Err(field_error(py, name, &msg))
        }
    }
}

/// A quantity argument in SI: a number, or text with a unit of `dimension`.
fn si(py: Python<'_>, name: &str, v: &Bound<'_, PyAny>, dimension: Dimension) -> PyResult<f64> {
    let x = match given(py, name, v)? {
        super::Given::Number(x) => x,
        super::Given::Text(t) => units::read(t.trim(), dimension, RHO_N)
            .map(|r| r.si)
            .map_err(|e| field_error(py, name, &e.to_string()))?,
    };
    Ok(x)
}

fn positive(py: Python<'_>, name: &str, v: &Bound<'_, PyAny>, dimension: Dimension) -> PyResult<f64> {
    let x = si(py, name, v, dimension)?;
    if !(x > 0.0) {
        return Err(field_error(py, name, &format!("{x} must be positive")));
    }
    Ok(x)
}

fn limits(max_log_bytes: u64) -> LogLimits {
    LogLimits {
        max_bytes: max_log_bytes,
        ..LogLimits::default()
    }
}

fn quality_json(q: &FitQuality) -> Value {
    json!({ "r_squared": q.r_squared, "rms": q.rms, "n_samples": q.n_samples })
}

/// One model's parameters, covariance (row-major) and quality.
fn model_json(e: &Estimates, q: &FitQuality) -> Value {
    let params: Vec<Value> = e
        .params
        .iter()
        .map(|p| json!({ "name": p.name, "unit": p.unit, "value": p.value, "std_uncertainty": p.std_uncertainty }))
        .collect();
    json!({
        "params": params,
        "covariance": e.covariance,
        "correlation_factor": e.correlation_factor,
        "quality": quality_json(q),
    })
}

/// `airloop fit pump`: see `airloop.fit_pump`.
#[pyfunction]
#[pyo3(signature = (log, tank_volume, degree=3, power=false, curve="linear", max_log_bytes=DEFAULT_MAX_LOG_BYTES))]
pub(crate) fn fit_pump(
    py: Python<'_>,
    log: LogArg<'_>,
    tank_volume: &Bound<'_, PyAny>,
    degree: usize,
    power: bool,
    curve: &str,
    max_log_bytes: u64,
) -> PyResult<String> {
    let log = Log::from_py(py, log)?;
    let curve = choice(
        py,
        "curve",
        curve,
        &[("linear", CurveForm::Linear), ("polynomial", CurveForm::Polynomial)],
    )?;
    let request = PumpRequest {
        tank_volume_m3: positive(py, "tank_volume", tank_volume, Dimension::Volume)?,
        degree,
        power,
        curve,
    };
    let lim = limits(max_log_bytes);
    let pump_log = log.read(
        py,
        |p| airloop_fit::read_pump_log_file(p, lim),
        |c| airloop_fit::pump_log_from_columns(c, lim),
    )?;
    let c = released(py, || characterize_pump(&pump_log, request))?.map_err(|e| fit_error(py, &e))?;
    let mut models = serde_json::Map::new();
    models.insert("linear".into(), model_json(&c.flow_linear, &c.flow.linear.quality));
    models.insert(
        "polynomial".into(),
        model_json(&c.flow_polynomial, &c.flow.polynomial.quality),
    );
    if let (Some(p), Some(l), Some(pp)) = (&c.power, &c.power_linear, &c.power_polynomial) {
        models.insert("power_linear".into(), model_json(l, &p.linear.quality));
        models.insert("power_polynomial".into(), model_json(pp, &p.polynomial.quality));
    }
    let v = json!({
        "kind": "pump",
        "primary": if curve == CurveForm::Linear { "linear" } else { "polynomial" },
        "models": models,
        "domain_pa": [c.flow.linear.domain_pa.0, c.flow.linear.domain_pa.1],
        "snippet": c.snippet,
    });
    Ok(v.to_string())
}

/// `airloop fit flow`: see `airloop.fit_flow`.
#[pyfunction]
#[pyo3(signature = (log, upstream_volume, model="both", free_m=false, name="valve", max_log_bytes=DEFAULT_MAX_LOG_BYTES))]
pub(crate) fn fit_flow(
    py: Python<'_>,
    log: LogArg<'_>,
    upstream_volume: &Bound<'_, PyAny>,
    model: &str,
    free_m: bool,
    name: &str,
    max_log_bytes: u64,
) -> PyResult<String> {
    let log = Log::from_py(py, log)?;
    let models = choice(
        py,
        "model",
        model,
        &[
            ("iso6358", FlowModels::Iso6358),
            ("quartic", FlowModels::Quartic),
            ("both", FlowModels::Both),
        ],
    )?;
    let request = FlowRequest {
        upstream_volume_m3: positive(py, "upstream_volume", upstream_volume, Dimension::Volume)?,
        models,
        free_m,
        name: name.to_string(),
    };
    let lim = limits(max_log_bytes);
    let tests = log.read(
        py,
        |p| airloop_fit::read_flow_log_file(p, lim),
        |c| airloop_fit::flow_log_from_columns(c, lim),
    )?;
    let c = released(py, || characterize_flow(&tests, &request))?.map_err(|e| characterize_error(py, e))?;
    let mut out = serde_json::Map::new();
    if let (Some(f), Some(e)) = (&c.iso6358, &c.iso6358_estimate) {
        out.insert("iso6358".into(), model_json(e, &f.quality));
    }
    if let (Some(f), Some(e)) = (&c.quartic, &c.quartic_estimate) {
        out.insert("quartic".into(), model_json(e, &f.quality));
    }
    let domain = c
        .iso6358
        .as_ref()
        .map(|f| f.domain)
        .or(c.quartic.as_ref().map(|f| f.domain));
    let v = json!({
        "kind": "flow",
        "primary": if c.iso6358.is_some() { "iso6358" } else { "quartic" },
        "models": out,
        "tests": tests.len(),
        "domain_pa": domain.map(|d| json!({"p_high": [d.p_high_pa.0, d.p_high_pa.1], "p_low": [d.p_low_pa.0, d.p_low_pa.1]})),
        "snippet": c.snippet,
    });
    Ok(v.to_string())
}

/// `airloop fit valve`: see `airloop.fit_valve`.
#[pyfunction]
#[pyo3(signature = (log, tank_volume, c, b, m=None, pulse=None, name="valve", max_log_bytes=DEFAULT_MAX_LOG_BYTES))]
#[allow(clippy::too_many_arguments)]
pub(crate) fn fit_valve(
    py: Python<'_>,
    log: LogArg<'_>,
    tank_volume: &Bound<'_, PyAny>,
    c: &Bound<'_, PyAny>,
    b: f64,
    m: Option<f64>,
    pulse: Option<&Bound<'_, PyAny>>,
    name: &str,
    max_log_bytes: u64,
) -> PyResult<String> {
    let log = Log::from_py(py, log)?;
    // The CLI's ranges (cli::cmd::fit::{critical_ratio, subsonic_exponent}).
    if !(0.0..1.0).contains(&b) {
        return Err(field_error(
            py,
            "b",
            &format!("critical pressure ratio {b} must be in [0, 1)"),
        ));
    }
    let m = m.unwrap_or(0.5);
    if !(m > 0.0 && m <= 5.0) {
        return Err(field_error(
            py,
            "m",
            &format!("subsonic exponent {m} must be in (0, 5]"),
        ));
    }
    let request = ValveRequest::iso6358(
        positive(py, "tank_volume", tank_volume, Dimension::Volume)?,
        positive(py, "c", c, Dimension::SonicConductance)?,
        b,
        m,
        name,
    );
    let pulse = match pulse.filter(|p| !p.is_none()) {
        Some(p) => Some(positive(py, "pulse", p, Dimension::Time)?),
        None => None,
    };
    let lim = limits(max_log_bytes);
    let pulses = log.read(
        py,
        |p| airloop_fit::read_valve_pulse_log_file(p, pulse, lim),
        |c| airloop_fit::valve_pulse_log_from_columns(c, pulse, lim),
    )?;
    let ch = released(py, || characterize_valve(&pulses, &request))?.map_err(|e| characterize_error(py, e))?;
    let lengths: Vec<f64> = pulses.iter().map(|p| p.pulse_s).collect();
    let v = json!({
        "kind": "valve",
        "primary": "timing",
        "models": { "timing": model_json(&ch.estimate, &ch.fit.quality) },
        "pulses_s": lengths,
        "snippet": ch.snippet,
    });
    Ok(v.to_string())
}

/// `airloop calibrate`: see `airloop.calibrate`.
#[pyfunction]
#[pyo3(signature = (system, log, free, mechanism=None, nodes=None, start=None, every=1, max_iterations=30, max_samples=DEFAULT_MAX_RECORD_SAMPLES, max_log_bytes=DEFAULT_MAX_LOG_BYTES, system_mode=false))]
#[allow(clippy::too_many_arguments)]
pub(crate) fn calibrate_system(
    py: Python<'_>,
    system: PyRef<'_, PySystem>,
    log: LogArg<'_>,
    free: Vec<String>,
    mechanism: Option<&str>,
    nodes: Option<Vec<String>>,
    start: Option<Bound<'_, PyDict>>,
    every: usize,
    max_iterations: usize,
    max_samples: usize,
    max_log_bytes: u64,
    system_mode: bool,
) -> PyResult<String> {
    let sys: Arc<System> = system.sys.clone();
    if every == 0 {
        return Err(field_error(py, "every", "every = 0: use every N-th row with N >= 1"));
    }
    let free: Vec<FreeParam> = free
        .iter()
        .map(|f| FreeParam::parse(f).map_err(|e| field_error(py, "free", &e)))
        .collect::<PyResult<_>>()?;
    let program = match mechanism {
        Some(m) => Program::Template(mechanism_of(py, &sys, m)?),
        None => sys.default_program(),
    };
    let controller = sys
        .controller(program, &sys.controller.thresholds)
        .map_err(|e| field_error(py, "mechanism", &e.to_string()))?;
    let mut network = sys.network.clone();
    if let Some(start) = start {
        for (k, v) in start.iter() {
            let key: String = k.extract()?;
            let p = FreeParam::parse(&key).map_err(|e| field_error(py, "start", &e))?;
            if !free.contains(&p) {
                return Err(field_error(
                    py,
                    "start",
                    &format!("{key}: not among the free parameters"),
                ));
            }
            let dim = match p {
                FreeParam::ValveC { .. } => Dimension::SonicConductance,
                FreeParam::PumpFreeFlow => Dimension::Flow,
                FreeParam::TankVolume { .. } => Dimension::Volume,
                FreeParam::ValveTau { .. } => Dimension::Time,
            };
            let x = positive(py, &format!("start[{key}]"), &v, dim)?;
            set_param(&mut network, &p, x).map_err(|e| field_error(py, "start", &format!("{key}: {e}")))?;
        }
    }
    // The measured log, read as `analyze` reads it, at the system's atmosphere.
    let opts = airloop_analysis::LogCsvOptions {
        atmosphere_pa: network.air.p_atm_pa,
        ..Default::default()
    };
    let log = match Log::from_py(py, log)? {
        Log::Path(p) => {
            let size = std::fs::metadata(&p).map(|m| m.len()).unwrap_or(0);
            if size > max_log_bytes {
                return Err(field_error(
                    py,
                    "log",
                    &format!("'{p}': {size} bytes, above max_log_bytes = {max_log_bytes}"),
                ));
            }
            measured_log_path(py, &p, &opts)?
        }
        Log::Columns { names, columns, .. } => measured_log_columns(py, &names, columns, &opts)?,
    };
    let node_names: Vec<&str> = network.nodes.iter().map(|n| n.name.as_str()).collect();
    let tank = node_names.get(sys.layout.tank).copied().unwrap_or("tank");
    let measured = measured_trace(&log.record, tank, &node_names, &nodes.unwrap_or_default(), every)
        .map_err(|e| field_error(py, "log", &e.message("nodes", "every")))?;
    let cancel = Arc::new(AtomicBool::new(false));
    let mut sim = Options {
        mode: if system_mode {
            sys.simulation.mode
        } else {
            Mode::EventLocated
        },
        keep_cycle_times: false,
        progress: Progress::cancellable(cancel.clone()),
        ..sys.simulation.clone()
    };
    sim.limits.max_record_samples = sim.limits.max_record_samples.max(max_samples as u64);
    let options = CalibrateOptions {
        sim,
        max_iterations,
        max_record_samples: max_samples,
        ..CalibrateOptions::default()
    };
    let res = interruptible(py, &cancel, || {
        calibrate(&network, || controller.clone(), &measured, &free, &options)
    })?
    .map_err(|e| match e {
        CalibrateError::Sim(s) => SimulationError::new_err(format!("calibrate {}: {s}", sys.name)),
        e => field_error(py, "free", &format!("calibrate {}: {e}", sys.name)),
    })?;
    let np = res.params.len();
    let params: Vec<Value> = res
        .params
        .iter()
        .map(|p| {
            let (v, u) = p.param.display_unit(p.value);
            json!({
                "name": p.param.spelling(),
                "unit": p.param.si_unit(),
                "value": p.value,
                "std_uncertainty": p.std_uncertainty,
                "initial": p.initial,
                "display_value": v,
                "display_std_uncertainty": p.param.display_unit(p.std_uncertainty).0,
                "display_unit": u,
            })
        })
        .collect();
    // The SI covariance of the delta method: the correlation of the (log) parameters scaled by
    // the standard uncertainties, which are that method's image of the same matrix.
    let covariance: Vec<f64> = (0..np * np)
        .map(|ij| res.correlation[ij] * res.params[ij / np].std_uncertainty * res.params[ij % np].std_uncertainty)
        .collect();
    let v = json!({
        "kind": "calibrate",
        "primary": "calibration",
        "models": { "calibration": {
            "params": params,
            "covariance": covariance,
            "correlation_factor": 1.0,
            "quality": { "rms": res.rms_pa, "n_samples": res.n_residuals, "r_squared": null },
        }},
        "initial_rms_pa": res.initial_rms_pa,
        "rms_pa": res.rms_pa,
        "iterations": res.iterations,
        "simulations": res.simulations,
        "converged": res.converged,
        "nodes": measured.nodes.iter().map(|n| n.node.clone()).collect::<Vec<_>>(),
        "samples": measured.t_s.len(),
        "snippet": calibration_snippet(&sys.name, &res.params, &res.network),
    });
    Ok(v.to_string())
}
