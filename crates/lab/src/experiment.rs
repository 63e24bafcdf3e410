use airloop_analysis::{
    Assessment, EnergyAccount, IndicatorConfig, PassageFlow, PassageRole, PumpPower, Record, SteadyConfig, analyze,
    energy_account,
};
use airloop_config::{ControllerSpec, Program, System};
use airloop_control::{Mechanism, PumpHysteresis, StallConfig, Thresholds};
use airloop_engine::{Options, Outcome, RecordTail, SimError, StallReport, Trace, TraceColumns, simulate_reusing};
use serde::Serialize;
use std::cell::Cell;

/// What a result row holds, as a sweep is asked for it (`airloop sweep --row`, Python
/// `System.sweep(row=...)`): every field, or the core a design study reads
/// ([`Experiment::core_only`]). The choice is the cost of a run: the full row evaluates the flow
/// laws, the volume model and the exergy rates at every sample of the window, about 2.5× the
/// engine's own cost on the §14 case; the core row about 1.2× (docs/decisions/integrator.md).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum RowContent {
    /// Every field: the paper's indicators, strokes and walk, the exergy account and Figure S1.
    #[default]
    Full,
    /// The paper's indicators (f, p_tank, N, P, e), strokes and walk; the exergy and Figure S1
    /// fields are NaN.
    Core,
}

impl RowContent {
    pub const ALL: [RowContent; 2] = [RowContent::Full, RowContent::Core];

    pub fn as_str(self) -> &'static str {
        match self {
            RowContent::Full => "full",
            RowContent::Core => "core",
        }
    }

    /// Whether an experiment with this content is [`Experiment::core_only`].
    pub fn core_only(self) -> bool {
        self == RowContent::Core
    }
}

impl std::str::FromStr for RowContent {
    type Err = String;

    /// `full` or `core` (any case, spaces around ignored); the error names the value and both.
    fn from_str(s: &str) -> Result<Self, String> {
        RowContent::ALL
            .into_iter()
            .find(|r| s.trim().eq_ignore_ascii_case(r.as_str()))
            .ok_or_else(|| format!("row '{s}': expected full (every field) or core (no exergy or Figure S1 fields)"))
    }
}

/// One run: a mechanism at a working point, for a duration.
#[derive(Clone, Debug)]
pub struct Experiment {
    pub mechanism: Mechanism,
    /// Run the system's custom phase list (`[[controller.phase]]`) instead of the template
    /// of `mechanism`; the working point then does not apply (the list has its own).
    pub custom: bool,
    /// Gauge pressures against [`p_atm_pa`](Self::p_atm_pa), Pa.
    pub p_high_pa: f64,
    pub p_low_pa: f64,
    /// Recirculation stop difference (IEAR), Pa.
    pub dp_pa: f64,
    /// The atmosphere the gauge pressures are read against: the system's `[air] p_atm`.
    pub p_atm_pa: f64,
    pub options: Options,
    /// Trailing window the indicators average over, s (the paper's 20 s).
    pub window_s: f64,
    /// Output rate of the trace the indicators are computed from, Hz.
    pub indicator_rate_hz: f64,
    /// Keep the whole trace (for plots and `--trace`), not only the window.
    pub full_trace: bool,
    /// Only the indicators a design study reads (f, p_tank, N, P, e, strokes and walk): no
    /// exergy account and no Figure S1 volume or speed indicator (those fields stay NaN).
    /// Without a full trace the run then records only what the indicators read, and only
    /// the end the window needs once the cycles show it (`Options::record_tail`): the same
    /// indicators, to the bit, at 1.2× the engine's own cost (docs/decisions/integrator.md).
    pub core_only: bool,
}

impl Experiment {
    /// The system's own working point and run options, with `mechanism`; the system's
    /// custom phase list if it has one.
    pub fn from_system(system: &System, mechanism: Mechanism) -> Self {
        let th = &system.controller.thresholds;
        Experiment {
            mechanism,
            custom: system.controller.phases.is_some(),
            p_high_pa: th.p_high_gauge_pa(),
            p_low_pa: th.p_low_gauge_pa(),
            dp_pa: th.dp_recirc_pa,
            p_atm_pa: th.p_atm_pa,
            options: system.simulation.clone(),
            // The paper's 20 s, as the analysis of a measured log takes it.
            window_s: SteadyConfig::default().window_s,
            indicator_rate_hz: 1000.0,
            full_trace: false,
            core_only: false,
        }
    }

    /// The window for a run shorter than it: half the run, so that a short run still gives
    /// numbers, over whatever whole cycles it holds (the steadiness check then says how far
    /// they are from a steady state). Every way in applies it once its duration is set.
    pub fn fit_window_to_duration(&mut self) {
        if self.options.duration_s < self.window_s {
            self.window_s = self.options.duration_s * 0.5;
        }
    }

    /// What the controller runs.
    pub fn program(&self) -> Program {
        if self.custom {
            Program::Custom
        } else {
            Program::Template(self.mechanism)
        }
    }

    /// The absolute thresholds of this working point: the system's (δ_stall, atmosphere),
    /// with p_high and p_low converted from gauge against the same atmosphere they were
    /// read against.
    pub fn thresholds(&self, system: &System) -> Thresholds {
        Thresholds {
            p_atm_pa: self.p_atm_pa,
            ..system.controller.thresholds
        }
        .with_gauge_pa(self.p_high_pa, self.p_low_pa, self.dp_pa)
    }
}

/// The machine-readable result of one run (the `--json` RESULT of the CLI). Pressures gauge.
#[derive(Clone, Debug, Default, Serialize, PartialEq)]
pub struct ResultRow {
    pub mechanism: String,
    pub p_high_kpa: f64,
    pub p_low_kpa: f64,
    /// `None` for mechanisms without recirculation.
    pub dp_kpa: Option<f64>,
    pub steady: bool,
    pub frequency_hz: f64,
    pub tank_pressure_kpa: f64,
    pub valves_on_avg: f64,
    pub valve_power_w: f64,
    pub pump_power_w: f64,
    pub power_w: f64,
    pub energy_mwh_per_cycle: f64,
    /// Isothermal exergy drawn from the tank per cycle, mWh (EXTENSION, docs/model.md §9).
    pub exergy_supplied_mwh_per_cycle: f64,
    /// Exergy *leaving* the donor chamber through the recirculation links per cycle, at the
    /// donor's pressure, mWh (docs/model.md §9). Only
    /// [`exergy_recirculation_delivered_mwh_per_cycle`](Self::exergy_recirculation_delivered_mwh_per_cycle)
    /// of it arrives; the rest is [`exergy_link_loss_mwh_per_cycle`](Self::exergy_link_loss_mwh_per_cycle).
    pub exergy_recirculated_mwh_per_cycle: f64,
    /// Of the recirculated exergy, what arrives in the receiving chamber (at its pressure) per
    /// cycle, mWh.
    pub exergy_recirculation_delivered_mwh_per_cycle: f64,
    /// Recirculated − delivered: exergy destroyed by throttling in the links per cycle, mWh.
    pub exergy_link_loss_mwh_per_cycle: f64,
    /// Exergy of the exhaust air lost to the atmosphere per cycle, mWh.
    pub exergy_exhaust_lost_mwh_per_cycle: f64,
    /// Chamber groups a cycle passes through = strokes per step (docs/model.md §9, grouped
    /// actuators); `None` for a custom phase list, whose rhythm is its own.
    pub groups: Option<usize>,
    /// Strokes (one group's inflation) per second = groups × f, Hz.
    pub stroke_frequency_hz: f64,
    /// Energy per stroke = e / groups, mWh.
    pub energy_mwh_per_stroke: f64,
    /// Steps per second; a step is a cycle (every group inflated once), so = f, Hz.
    pub step_frequency_hz: f64,
    /// Energy per step = e, mWh.
    pub energy_mwh_per_step: f64,
    /// Distance per step from the system's `[gait] stride`, mm; `None` without one.
    pub stride_mm: Option<f64>,
    /// Distance the walk time is for (`[gait] distance`, default 900 mm), mm.
    pub walk_distance_mm: Option<f64>,
    /// Walking speed = stride × step frequency, mm/s.
    pub walk_speed_mm_per_s: Option<f64>,
    /// Time to walk `walk_distance_mm` = distance / speed, s.
    pub walk_time_s: Option<f64>,
    /// V of Figure S1: the sum over the chambers of their largest volume in the window, mL.
    pub actuator_volume_ml: f64,
    /// Figure S1's normalized speed indicator p_work·V·f/p_source with p_work = p_high and
    /// p_source = the mean tank pressure (both gauge), mL/s (docs/model.md §9, INFERRED).
    pub speed_indicator_ml_per_s: f64,
    /// Length of the window the indicators average over, s.
    pub window_s: f64,
    /// Completed cycles over the whole run.
    pub cycles: u64,
    /// Why the numbers are not steady-state ones, if they are not.
    pub note: Option<String>,
}

impl ResultRow {
    /// The row's field names in the order of its serde form: the `--json` keys and the CSV
    /// header, for the ways in that build their own tables (Python's `ROW_FIELDS`). A test
    /// holds it equal to the serialized row.
    pub const FIELDS: [&'static str; 31] = [
        "mechanism",
        "p_high_kpa",
        "p_low_kpa",
        "dp_kpa",
        "steady",
        "frequency_hz",
        "tank_pressure_kpa",
        "valves_on_avg",
        "valve_power_w",
        "pump_power_w",
        "power_w",
        "energy_mwh_per_cycle",
        "exergy_supplied_mwh_per_cycle",
        "exergy_recirculated_mwh_per_cycle",
        "exergy_recirculation_delivered_mwh_per_cycle",
        "exergy_link_loss_mwh_per_cycle",
        "exergy_exhaust_lost_mwh_per_cycle",
        "groups",
        "stroke_frequency_hz",
        "energy_mwh_per_stroke",
        "step_frequency_hz",
        "energy_mwh_per_step",
        "stride_mm",
        "walk_distance_mm",
        "walk_speed_mm_per_s",
        "walk_time_s",
        "actuator_volume_ml",
        "speed_indicator_ml_per_s",
        "window_s",
        "cycles",
        "note",
    ];

    /// The row of `exp` before anything is measured: the working point, every indicator NaN
    /// (or absent), no cycles, no note. Callers that report a failed run fill in `note`.
    pub fn unfilled(exp: &Experiment) -> ResultRow {
        let recirc = !exp.custom && exp.mechanism.recirculates();
        ResultRow {
            mechanism: exp.program().label().into(),
            p_high_kpa: exp.p_high_pa / 1e3,
            p_low_kpa: exp.p_low_pa / 1e3,
            dp_kpa: recirc.then_some(exp.dp_pa / 1e3),
            steady: false,
            frequency_hz: f64::NAN,
            tank_pressure_kpa: f64::NAN,
            valves_on_avg: f64::NAN,
            valve_power_w: f64::NAN,
            pump_power_w: f64::NAN,
            power_w: f64::NAN,
            energy_mwh_per_cycle: f64::NAN,
            exergy_supplied_mwh_per_cycle: f64::NAN,
            exergy_recirculated_mwh_per_cycle: f64::NAN,
            exergy_recirculation_delivered_mwh_per_cycle: f64::NAN,
            exergy_link_loss_mwh_per_cycle: f64::NAN,
            exergy_exhaust_lost_mwh_per_cycle: f64::NAN,
            groups: None,
            stroke_frequency_hz: f64::NAN,
            energy_mwh_per_stroke: f64::NAN,
            step_frequency_hz: f64::NAN,
            energy_mwh_per_step: f64::NAN,
            stride_mm: None,
            walk_distance_mm: None,
            walk_speed_mm_per_s: None,
            walk_time_s: None,
            actuator_volume_ml: f64::NAN,
            speed_indicator_ml_per_s: f64::NAN,
            window_s: exp.window_s,
            cycles: 0,
            note: None,
        }
    }
}

/// A run with everything it produced.
#[derive(Clone, Debug)]
pub struct RunResult {
    pub row: ResultRow,
    pub outcome: Outcome,
    pub assessment: Option<Assessment>,
    /// The pneumatic exergy account over the indicator window.
    pub energy: Option<EnergyAccount>,
}

impl RunResult {
    pub fn stall(&self) -> Option<&StallReport> {
        self.outcome.stall.as_ref()
    }
}

#[derive(Debug, thiserror::Error)]
pub enum LabError {
    #[error("mechanism {mechanism}: {reason}")]
    Controller { mechanism: String, reason: String },
    #[error(transparent)]
    Sim(#[from] SimError),
    #[error("indicators: {0}")]
    Analysis(#[from] airloop_analysis::AnalysisError),
}

/// The mechanisms a system's layout supports ([`System::mechanisms`]).
pub fn mechanisms_of(system: &System) -> Vec<Mechanism> {
    system.mechanisms()
}

/// Builds the controller of `exp` for `system` (through [`System::controller`], the one
/// place controllers are built).
fn controller(system: &System, exp: &Experiment) -> Result<airloop_control::PhaseController, LabError> {
    system
        .controller(exp.program(), &exp.thresholds(system))
        .map_err(|e| LabError::Controller {
            mechanism: exp.program().label().into(),
            reason: e.message,
        })
}

/// The trailing span a run without a full trace records for an indicator window of
/// `window_s`, s. The window is whole cycles ending at the last complete one, so it starts up
/// to a cycle before `window_s` from that end, and that end is up to a cycle before the run's:
/// `window_s` + 2 periods. A window is at least four periods (`widened_window_s`), or 20 s for
/// cycles up to 5 s: 1.5 × window + 10 s holds both. Memory is then bounded by the window,
/// whatever the duration.
pub fn record_span_s(window_s: f64) -> f64 {
    1.5 * window_s + 10.0
}

/// Runs `exp` on `system` and computes its indicators over the trailing window.
pub fn run(system: &System, exp: &Experiment) -> Result<RunResult, LabError> {
    run_recording(system, exp, Recording::of(exp), None)
}

/// The row of [`run`], every field to the bit, for a caller that keeps nothing else (a
/// sweep, a study): without a full trace the run records only the columns the row reads
/// (the indicators', the volumes and the passage flows, not θ and Γ), and only the end the
/// window needs once the cycles show it. One difference by design: the samples before that
/// end are not evaluated, so a volume model that fails only at such a sample (its geometric
/// limit at an interpolated pressure no integration stage reached) fails `run`, not this.
pub fn run_row(system: &System, exp: &Experiment) -> Result<ResultRow, LabError> {
    let recording = if exp.full_trace {
        Recording::of(exp)
    } else {
        Recording {
            late: true,
            columns: match (exp.core_only, exp.options.trace_columns) {
                (true, _) => TraceColumns::Indicators,
                (false, TraceColumns::All) => TraceColumns::Flows,
                // A caller that chose the columns gets the row they give, as from `run`.
                (false, chosen) => chosen,
            },
            // A core row reads the tank's pressure, not the chambers'.
            chambers: !exp.core_only,
        }
    };
    // The spare is taken here, by a caller that keeps no trace, and not by `run`'s callers,
    // whose result would carry up to `SPARE_MAX_BYTES` for a run of any size.
    let spare = SPARE.try_with(Cell::take).ok().flatten();
    run_recording(system, exp, recording, spare).map(|r| {
        if let Some(trace) = r.outcome.trace
            && trace.capacity_bytes() <= SPARE_MAX_BYTES
        {
            // During the thread's teardown there is nothing to keep it for.
            let _ = SPARE.try_with(|s| s.set(Some(trace)));
        }
        r.row
    })
}

/// The most record memory a thread keeps between row-only runs: several times a 60 s run's
/// (about 5 MB with every column a full row reads), and little beside a machine's memory. It
/// is per thread and for the thread's life: a pool of many threads (a web server's) keeps up
/// to this much in each that ran a row.
const SPARE_MAX_BYTES: usize = 32 << 20;

thread_local! {
    /// The record of this thread's last row-only run ([`run_row`]), whose memory the next run
    /// records into ([`airloop_engine::simulate_reusing`]). A sweep's runs are row-only: a
    /// new record for each would take a few hundred kB per column from the allocator and
    /// give them back, which glibc does by returning the pages to the kernel, so that every
    /// run faulted its record's pages in afresh (about 265 faults, a tenth of a core run's
    /// time, and kernel work two threads contend for).
    static SPARE: Cell<Option<Trace>> = const { Cell::new(None) };
}

/// [`run`], with the record of a run without a full trace begun as late as the cycles allow
/// (as a core-only run's is) whatever its columns: the same row, every field to the bit (the
/// window reads the same samples), from a shorter record. For a caller that wants the row
/// and the end of the record (the playground's plot); a caller that wants only the row
/// takes [`run_row`].
pub fn run_late_record(system: &System, exp: &Experiment) -> Result<RunResult, LabError> {
    run_recording(
        system,
        exp,
        Recording {
            late: true,
            ..Recording::of(exp)
        },
        None,
    )
}

/// What a run without a full trace records: from as late as the cycles allow or from
/// `record_span_s` before its end, which columns, and whether the chambers' pressures among
/// them (else only the tank's and the pump's: `Options::record_pressures`, for an indicators
/// record).
#[derive(Clone, Copy)]
struct Recording {
    late: bool,
    columns: TraceColumns,
    chambers: bool,
}

impl Recording {
    /// [`run`]'s: a core-only run records the indicators' columns from late on, any other
    /// the columns of its options (every one by default) over `record_span_s`.
    fn of(exp: &Experiment) -> Recording {
        Recording {
            late: exp.core_only,
            columns: if exp.core_only {
                TraceColumns::Indicators
            } else {
                exp.options.trace_columns
            },
            chambers: true,
        }
    }
}

/// [`run`], recording as `recording` says.
/// `spare`: a trace whose memory the run records into ([`Trace::recycled`]).
fn run_recording(
    system: &System,
    exp: &Experiment,
    recording: Recording,
    spare: Option<Trace>,
) -> Result<RunResult, LabError> {
    let late = recording.late;
    if exp.custom && exp.thresholds(system) != system.controller.thresholds {
        // The list's conditions were resolved from the file's thresholds: a row labelled
        // with another working point would describe a run that did not happen.
        return Err(LabError::Controller {
            mechanism: Program::Custom.label().into(),
            reason: format!(
                "a custom phase list runs at the thresholds of its file; p_high = {} kPa, p_low = {} kPa, \
                 Δp = {} kPa do not apply to it (run a template to vary them)",
                exp.p_high_pa / 1e3,
                exp.p_low_pa / 1e3,
                exp.dp_pa / 1e3
            ),
        });
    }
    let mut opts = exp.options.clone();
    if opts.record_hz.is_none() || !exp.full_trace {
        opts.record_hz = Some(exp.indicator_rate_hz);
    }
    if !exp.full_trace {
        opts.record_from_s = (opts.duration_s - record_span_s(exp.window_s)).max(0.0);
        opts.trace_columns = recording.columns;
        opts.record_pressures = (!recording.chambers).then(|| vec![system.layout.tank]);
    }
    // Two recorded samples are the least the indicators need (U6: "the record has 1 samples").
    let record_hz = opts.record_hz.unwrap_or(exp.indicator_rate_hz);
    if !(opts.duration_s * record_hz >= 1.0) {
        return Err(airloop_analysis::AnalysisError::DurationTooShort {
            duration_s: opts.duration_s,
            min_duration_s: 1.0 / record_hz,
            record_hz,
        }
        .into());
    }
    if exp.full_trace || !late {
        return run_with(system, exp, opts, spare);
    }
    // A row-only or core-only run records less: it begins once the cycles show how much of
    // the end the window needs (`run`'s full rows keep the record of `record_span_s`): the
    // window of `window_s` or of the last four cycles + 2 % (`widened_window_s`) starts up to
    // a cycle before that length from its end, which is up to a cycle before the run's end
    // (+ half a cycle and 1 s for cycles that lengthen). Where the record turns out short,
    // the run is made again from `record_from_s` (deterministic: the same run).
    let static_from_s = opts.record_from_s;
    let mut tailed = run_with(
        system,
        exp,
        Options {
            record_tail: Some(RecordTail {
                base_s: exp.window_s,
                widen_cycles: 4.0 * 1.02,
                extra_cycles: 2.5,
                slack_s: 1.0,
            }),
            ..opts.clone()
        },
        spare,
    )?;
    if tail_covers(&tailed, static_from_s, record_hz) {
        return Ok(tailed);
    }
    // The short record's memory serves the run again.
    let spare = tailed.outcome.trace.take();
    run_with(system, exp, opts, spare)
}

/// Whether a run whose record began late gives the indicators of the record from
/// `static_from_s`: they read only the window's cycles and, for the window's length, the last
/// five cycle starts (`widened_window_s`), so both must lie inside the record, after its
/// first sample (where a start is marked on its own sample), and the window must not be cut
/// short by the record.
fn tail_covers(r: &RunResult, static_from_s: f64, record_hz: f64) -> bool {
    let Some(trace) = &r.outcome.trace else { return true };
    let Some(&t0) = trace.t_s.first() else { return false };
    if r.outcome.stall.is_some() || t0 <= static_from_s + 0.5 / record_hz {
        // A stalled run reads no trace; a record from its static start is that record.
        return true;
    }
    let Some(a) = &r.assessment else { return false };
    let short = a
        .reasons()
        .iter()
        .any(|x| matches!(x, airloop_analysis::TransientReason::RecordTooShort { .. }));
    let starts = cycle_starts_on_samples(trace, &r.outcome.cycle_ends_s);
    !short && a.indicators().window.start_s > t0 && starts.len() >= 5 && starts[starts.len() - 5] > t0
}

/// [`run`] with its options decided.
fn run_with(system: &System, exp: &Experiment, mut opts: Options, spare: Option<Trace>) -> Result<RunResult, LabError> {
    let mut outcome = simulate_reusing(&system.network, &mut controller(system, exp)?, &opts, spare)?;
    if !exp.full_trace && opts.record_from_s > 0.0 && outcome.stall.is_none() {
        // A slow actuator's window is widened to its last cycles (below), which the record
        // may not hold: known from the controller's cycle ends over the whole run, it is run
        // once more recording what that window needs (deterministic: the same run).
        let span = record_span_s(airloop_analysis::widened_window_s(exp.window_s, &outcome.cycle_ends_s));
        if span > opts.duration_s - opts.record_from_s {
            opts.record_from_s = (opts.duration_s - span).max(0.0);
            opts.record_tail = None;
            let spare = outcome.trace.take();
            outcome = simulate_reusing(&system.network, &mut controller(system, exp)?, &opts, spare)?;
        }
    }
    let mut row = ResultRow {
        groups: (!exp.custom).then(|| system.layout.resolved_groups().len()),
        cycles: outcome.cycles,
        ..ResultRow::unfilled(exp)
    };
    if let Some(s) = &outcome.stall {
        row.note = Some(format!(
            "stalled at t = {:.3} s in phase {}: {} never held ({})",
            s.t_s,
            s.phase,
            s.unmet_text,
            s.pressures_gauge_kpa
                .iter()
                .map(|(n, p)| format!("{n} {p:.1} kPa"))
                .collect::<Vec<_>>()
                .join(", ")
        ));
        return Ok(RunResult {
            row,
            outcome,
            assessment: None,
            energy: None,
        });
    }
    let lent = outcome
        .trace
        .as_mut()
        .expect("indicators are computed from a recorded trace");
    let kept = airloop_engine::kept_pressures(&system.network, &opts);
    let record = lend_record(lent, system, &outcome.cycle_ends_s, &kept)?;
    let power_per_valve = system.network.valves.first().map_or(0.0, |v| v.power_w);
    // The paper's 20 s, widened for slow actuators by the rule `analyze` uses too.
    let window_s = airloop_analysis::widened_window_s(exp.window_s, record.cycle_starts_s().unwrap_or_default());
    row.window_s = window_s;
    let config = IndicatorConfig {
        steady: SteadyConfig {
            window_s,
            ..SteadyConfig::default()
        },
        atmosphere_pa: system.network.air.p_atm_pa,
        ..IndicatorConfig::new(power_per_valve)
    };
    let assessment = match analyze(&record, &config, PumpPower::Measured) {
        Ok(a) => Some(a),
        Err(e) => {
            row.note = Some(format!("no indicators: {e}"));
            None
        }
    };
    let trace = outcome.trace.as_mut().expect("the trace lent to the record");
    give_back(trace, record, system, &kept);
    let trace = &*trace;
    if let Some(a) = &assessment {
        let i = a.indicators();
        row.steady = a.is_steady();
        row.frequency_hz = i.frequency_hz;
        row.tank_pressure_kpa = i.tank_pressure_gauge_kpa;
        row.valves_on_avg = i.energized_valves_mean;
        row.valve_power_w = i.valve_power_w;
        row.pump_power_w = i.pump_power_w;
        row.power_w = i.system_power_w;
        row.energy_mwh_per_cycle = i.energy_mwh_per_cycle;
        strokes_and_speed(&mut row, system, exp, trace, i);
        if !a.is_steady() {
            row.note = Some(format!(
                "no steady state in the last {:.0} s: {}",
                window_s,
                a.reasons().iter().map(|r| r.to_string()).collect::<Vec<_>>().join("; ")
            ));
        }
    }
    if outcome.out_of_domain_evaluations > 0 {
        let warn = format!(
            "warning: a fitted flow law was evaluated outside its fitted domain {} times (passage {}); its values there are extrapolated",
            outcome.out_of_domain_evaluations,
            outcome.out_of_domain_passage.as_deref().unwrap_or("?")
        );
        row.note = Some(match row.note.take() {
            Some(n) => format!("{n}; {warn}"),
            None => warn,
        });
    }
    let energy = match &assessment {
        Some(a) if !exp.core_only => exergy(system, trace, &a.indicators().window).ok(),
        _ => None,
    };
    if let Some(e) = &energy {
        use airloop_analysis::J_PER_MWH;
        row.exergy_supplied_mwh_per_cycle = e.supplied_by_tank_j_per_cycle / J_PER_MWH;
        row.exergy_recirculated_mwh_per_cycle = e.recirculated_j_per_cycle / J_PER_MWH;
        row.exergy_recirculation_delivered_mwh_per_cycle = e.recirculation_delivered_j_per_cycle / J_PER_MWH;
        row.exergy_link_loss_mwh_per_cycle = e.recirculation_link_loss_j_per_cycle / J_PER_MWH;
        row.exergy_exhaust_lost_mwh_per_cycle = e.exhaust_lost_j_per_cycle / J_PER_MWH;
    }
    Ok(RunResult {
        row,
        outcome,
        assessment,
        energy,
    })
}

/// Strokes, steps and the walk of a grouped actuator, and Figure S1's speed indicator
/// (docs/model.md §9), from the window's indicators. Left NaN/`None` where they do not apply.
fn strokes_and_speed(
    row: &mut ResultRow,
    system: &System,
    exp: &Experiment,
    trace: &Trace,
    i: &airloop_analysis::Indicators,
) {
    use airloop_analysis::J_PER_MWH;
    if let Some(groups) = row.groups {
        let stride = system.gait.map(|g| airloop_analysis::Stride {
            stride_m: g.stride_m,
            distance_m: g.distance_m,
        });
        if let Ok(g) = airloop_analysis::gait(i.frequency_hz, i.energy_j_per_cycle, groups, stride.as_ref()) {
            row.stroke_frequency_hz = g.stroke_frequency_hz;
            row.energy_mwh_per_stroke = g.energy_j_per_stroke / J_PER_MWH;
            row.step_frequency_hz = g.step_frequency_hz;
            row.energy_mwh_per_step = g.energy_j_per_step / J_PER_MWH;
            if let Some(w) = g.walk {
                row.stride_mm = Some(w.stride_m * 1e3);
                row.walk_distance_mm = Some(w.distance_m * 1e3);
                row.walk_speed_mm_per_s = Some(w.speed_m_per_s * 1e3);
                row.walk_time_s = Some(w.time_s);
            }
        }
    }
    if exp.core_only {
        return;
    }
    let volumes: Vec<&[f64]> = system
        .layout
        .chambers
        .iter()
        .map(|c| trace.volume_m3[c.sensor].as_slice())
        .collect();
    if let Ok(v) = airloop_analysis::working_volume_m3(&trace.t_s, &volumes, &i.window) {
        row.actuator_volume_ml = v * 1e6;
        let p_source = i.tank_pressure_abs_pa - system.network.air.p_atm_pa;
        if let Ok(q) = airloop_analysis::speed_indicator_m3_per_s(exp.p_high_pa, v, i.frequency_hz, p_source) {
            row.speed_indicator_ml_per_s = q * 1e6;
        }
    }
}

/// The exergy account of the passages by role: from the tank (supply), chamber to chamber
/// (recirculation), chamber to atmosphere or buffer (exhaust). Pump and pipe passages between
/// rigid volumes are not part of the actuation and are left out.
fn exergy(
    system: &System,
    trace: &Trace,
    window: &airloop_analysis::CycleWindow,
) -> Result<EnergyAccount, airloop_analysis::AnalysisError> {
    use airloop_model::Port;
    let net = &system.network;
    let chamber = |p: Port| matches!(p, Port::Node(i) if system.layout.chambers.iter().any(|c| c.sensor == i));
    let atm = vec![net.air.p_atm_pa; trace.len()];
    let pressure = |p: Port| match p {
        Port::Atmosphere => atm.as_slice(),
        Port::Node(i) => trace.p_abs_pa[i].as_slice(),
    };
    let mut flows = Vec::new();
    for (k, pas) in net.passages.iter().enumerate() {
        let role = match (pas.from, pas.to) {
            (Port::Node(t), to) if t == system.layout.tank && chamber(to) => PassageRole::Supply,
            (from, to) if chamber(from) && chamber(to) => PassageRole::Recirculation,
            (from, Port::Atmosphere) if chamber(from) => PassageRole::Exhaust,
            (from, Port::Node(b)) if chamber(from) && system.layout.buffer == Some(b) => PassageRole::Exhaust,
            _ => continue,
        };
        flows.push(PassageFlow {
            name: &trace.passage_names[k],
            role,
            t_s: &trace.t_s,
            mass_flow_kg_s: &trace.passage_flow_kg_s[k],
            p_upstream_abs_pa: pressure(pas.from),
            p_downstream_abs_pa: pressure(pas.to),
        });
    }
    let air = airloop_analysis::Air {
        atmosphere_pa: net.air.p_atm_pa,
        temperature_k: net.air.t_k,
        r_s_j_per_kg_k: net.air.r_s,
    };
    energy_account(&flows, window, &air)
}

/// Cycle starts on the samples they fall on, as the trace file's `cycle_start` column has
/// them, so that `analyze` on the written trace uses the same window to the last bit.
fn cycle_starts_on_samples(trace: &Trace, cycle_ends_s: &[f64]) -> Vec<f64> {
    airloop_analysis::first_samples(&trace.t_s, cycle_ends_s)
        .into_iter()
        .map(|i| trace.t_s[i])
        .collect()
}

/// The analysis crate's record of a simulated trace: tank and chamber pressures, valve
/// commands, pump state and power, and the controller's exact cycle boundaries.
pub fn record_from_trace(trace: &Trace, system: &System, cycle_ends_s: &[f64]) -> Result<Record, LabError> {
    let mut copy = Trace {
        node_names: trace.node_names.clone(),
        valve_names: trace.valve_names.clone(),
        t_s: trace.t_s.clone(),
        p_abs_pa: trace.p_abs_pa.clone(),
        command: trace.command.clone(),
        pump_on: trace.pump_on.clone(),
        pump_power_w: trace.pump_power_w.clone(),
        valve_power_w: trace.valve_power_w.clone(),
        ..Trace::default()
    };
    lend_record(&mut copy, system, cycle_ends_s, &vec![true; system.network.nodes.len()])
}

/// [`record_from_trace`] from columns moved out of `trace`, not copied ([`give_back`] returns
/// them): a run's record is as long as its window, and a study makes thousands. `kept` says
/// which nodes' pressures the trace recorded ([`airloop_engine::kept_pressures`]); a chamber
/// whose sensor was not kept (a core row records the tank only) has no column in the record.
fn lend_record(trace: &mut Trace, system: &System, cycle_ends_s: &[f64], kept: &[bool]) -> Result<Record, LabError> {
    use std::mem::take;
    let tank = system.layout.tank;
    let starts = cycle_starts_on_samples(trace, cycle_ends_s);
    // What each valve draws, as the trace file carries it: P_valves is then the same whether
    // computed here or by `analyze` on the written trace.
    let valve_power = trace.valve_power_w.len() == trace.t_s.len();
    // A node read twice (a chamber's sensor on the tank) is copied for all but its last read.
    let chambers_read = chambers_kept(system, kept);
    let nodes: Vec<usize> = std::iter::once(tank)
        .chain(chambers_read.iter().map(|c| c.sensor))
        .collect();
    let mut pressure = |k: usize| {
        let i = nodes[k];
        if nodes[k + 1..].contains(&i) {
            trace.p_abs_pa[i].clone()
        } else {
            take(&mut trace.p_abs_pa[i])
        }
    };
    let p_tank = pressure(0);
    let chamber_p: Vec<Vec<f64>> = (1..nodes.len()).map(&mut pressure).collect();
    let mut b = Record::builder(take(&mut trace.t_s), p_tank);
    for (c, p) in chambers_read.iter().zip(chamber_p) {
        b = b.chamber(trace.node_names[c.sensor].clone(), p);
    }
    for (name, cmd) in trace.valve_names.iter().zip(&mut trace.command) {
        b = b.valve(name.clone(), take(cmd));
    }
    b = b
        .pump_on(take(&mut trace.pump_on))
        .pump_power_w(take(&mut trace.pump_power_w))
        .cycle_starts_s(starts);
    if valve_power {
        b = b.valve_power_w(take(&mut trace.valve_power_w));
    }
    Ok(b.build()?)
}

/// The chambers whose sensor's pressure the trace kept, in the layout's order: the record's
/// chamber columns, for [`lend_record`] and [`give_back`] alike.
fn chambers_kept<'s>(system: &'s System, kept: &[bool]) -> Vec<&'s airloop_control::ChamberPorts> {
    system
        .layout
        .chambers
        .iter()
        .filter(|c| kept.get(c.sensor) == Some(&true))
        .collect()
}

/// The columns [`lend_record`] took from `trace`, put back.
fn give_back(trace: &mut Trace, record: Record, system: &System, kept: &[bool]) {
    let c = record.into_columns();
    trace.t_s = c.t_s;
    trace.p_abs_pa[system.layout.tank] = c.p_tank_abs_pa;
    for (ch, (_, p)) in chambers_kept(system, kept).into_iter().zip(c.chambers) {
        trace.p_abs_pa[ch.sensor] = p;
    }
    for (col, (_, cmd)) in trace.command.iter_mut().zip(c.valves) {
        *col = cmd;
    }
    if let Some(on) = c.pump_on {
        trace.pump_on = on;
    }
    if let Some(w) = c.pump_power_w {
        trace.pump_power_w = w;
    }
    if let Some(w) = c.valve_power_w {
        trace.valve_power_w = w;
    }
}

/// The docs/model.md §14 Double Bellows as a [`System`], with the paper's controller settings.
pub fn reference_system() -> System {
    let network = airloop_engine::reference::double_bellows_s14();
    let layout = airloop_engine::reference::double_bellows_layout();
    System {
        name: "double_bellows_s14".into(),
        description: "docs/model.md §14 reference Double Bellows".into(),
        controller: ControllerSpec {
            mechanism: Mechanism::Iear,
            thresholds: Thresholds::from_gauge_kpa(75.0, 10.0, 10.0),
            pump: Some(PumpHysteresis::paper_default(layout.tank)),
            stall: StallConfig::default(),
            phases: None,
        },
        network,
        layout,
        simulation: Options::default(),
        gait: None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn static_opts(sys: &System, exp: &Experiment) -> Options {
        Options {
            record_hz: Some(exp.indicator_rate_hz),
            record_from_s: sys.simulation.duration_s - record_span_s(exp.window_s),
            trace_columns: if exp.core_only {
                TraceColumns::Indicators
            } else {
                TraceColumns::All
            },
            ..sys.simulation.clone()
        }
    }

    /// The record that begins once the cycles show what the window needs gives the row of
    /// the record from the static start, every field to the bit, from a shorter record.
    #[test]
    fn a_late_record_gives_the_rows_of_the_full_span_exactly() {
        let sys = reference_system();
        for (m, core_only) in [
            (Mechanism::Dido, true),
            (Mechanism::Iear, true),
            (Mechanism::Dido, false),
            (Mechanism::Iear, false),
        ] {
            let exp = Experiment {
                core_only,
                ..Experiment::from_system(&sys, m)
            };
            let tailed = run_late_record(&sys, &exp).unwrap();
            let whole = run_with(&sys, &exp, static_opts(&sys, &exp), None).unwrap();
            let (a, b) = (&tailed.row, &whole.row);
            assert!(
                a.steady && a.frequency_hz > 0.3 && a.energy_mwh_per_cycle > 0.0,
                "{m:?}"
            );
            // The exergy account and Figure S1's volume read the late record's flows and volumes.
            assert!(
                core_only || (a.exergy_supplied_mwh_per_cycle > 0.0 && a.actuator_volume_ml > 0.0),
                "{m:?}: {a:?}"
            );
            // Debug prints every field, each f64 to its shortest round-trip form.
            assert_eq!(format!("{a:?}"), format!("{b:?}"), "{m:?}, core_only {core_only}");
            let (ta, tb) = (tailed.outcome.trace.unwrap(), whole.outcome.trace.unwrap());
            assert!(
                ta.len() < tb.len() * 7 / 10,
                "{m:?}: {} of {} samples",
                ta.len(),
                tb.len()
            );
        }
    }

    /// A row-only run records only what the row reads, from as late as the cycles allow, yet
    /// gives `run`'s row to the bit: on every shipped system, each mechanism it supports and
    /// its custom list, full and core-only, sampled and event-located, and on a run too short
    /// for a tail (the static record).
    #[test]
    fn a_row_is_the_runs_row_exactly() {
        use airloop_engine::Mode;
        let mut compared = 0;
        for (name, _) in airloop_config::embedded() {
            let sys = airloop_config::load(name).unwrap();
            let mut exps: Vec<Experiment> = sys
                .mechanisms()
                .into_iter()
                .map(|m| Experiment {
                    custom: false,
                    ..Experiment::from_system(&sys, m)
                })
                .collect();
            if sys.controller.phases.is_some() {
                exps.push(Experiment::from_system(&sys, sys.controller.mechanism));
            }
            let first = exps[0].clone();
            exps.push(Experiment {
                options: Options {
                    mode: Mode::EventLocated,
                    ..first.options.clone()
                },
                ..first.clone()
            });
            let mut short = Experiment {
                options: Options {
                    duration_s: 8.0,
                    ..first.options.clone()
                },
                ..first
            };
            short.fit_window_to_duration();
            exps.push(short);
            for exp in exps {
                for core_only in [false, true] {
                    let exp = Experiment {
                        core_only,
                        ..exp.clone()
                    };
                    let (a, b) = (run_row(&sys, &exp).unwrap(), run(&sys, &exp).unwrap().row);
                    let what = format!("{name} {}, core_only {core_only}, {:?}", a.mechanism, exp.options.mode);
                    assert!(a.cycles > 0 && a.frequency_hz > 0.0, "{what}: {a:?}");
                    assert!(
                        core_only || a.exergy_supplied_mwh_per_cycle > 0.0 && a.actuator_volume_ml > 0.0,
                        "{what}: {a:?}"
                    );
                    // Debug prints every field, each f64 to its shortest round-trip form.
                    assert_eq!(format!("{a:?}"), format!("{b:?}"), "{what}");
                    compared += 1;
                }
            }
        }
        assert!(compared >= 40, "{compared} rows compared");
    }

    /// A tail too short for the window is seen as such (and `run` then records the static span).
    #[test]
    fn a_record_that_misses_the_window_is_detected() {
        let sys = reference_system();
        let exp = Experiment {
            core_only: true,
            ..Experiment::from_system(&sys, Mechanism::Iear)
        };
        let opts = static_opts(&sys, &exp);
        let short = Options {
            record_tail: Some(RecordTail {
                base_s: 8.0,
                widen_cycles: 0.0,
                extra_cycles: 0.0,
                slack_s: 0.0,
            }),
            ..opts.clone()
        };
        let r = run_with(&sys, &exp, short, None).unwrap();
        assert!(r.outcome.trace.as_ref().unwrap().t_s[0] > 51.0);
        assert!(!tail_covers(&r, opts.record_from_s, 1000.0));
        let full = run_with(&sys, &exp, opts.clone(), None).unwrap();
        assert!(tail_covers(&full, opts.record_from_s, 1000.0));
    }

    /// A core-only run records a lean trace, yet its indicators are the full run's to the
    /// last bit (they read the same columns); what it leaves out is NaN, not a wrong number.
    #[test]
    fn core_only_gives_the_full_runs_indicators_exactly() {
        let sys = reference_system();
        for m in [Mechanism::Dido, Mechanism::Iear] {
            let full = Experiment::from_system(&sys, m);
            let core = Experiment {
                core_only: true,
                ..full.clone()
            };
            let (a, b) = (run(&sys, &full).unwrap().row, run(&sys, &core).unwrap().row);
            assert!(a.steady && b.steady, "{m:?}");
            let same = [
                (a.frequency_hz, b.frequency_hz),
                (a.tank_pressure_kpa, b.tank_pressure_kpa),
                (a.valves_on_avg, b.valves_on_avg),
                (a.valve_power_w, b.valve_power_w),
                (a.pump_power_w, b.pump_power_w),
                (a.power_w, b.power_w),
                (a.energy_mwh_per_cycle, b.energy_mwh_per_cycle),
                (a.energy_mwh_per_stroke, b.energy_mwh_per_stroke),
                (a.window_s, b.window_s),
            ];
            for (i, (x, y)) in same.iter().enumerate() {
                assert_eq!(x.to_bits(), y.to_bits(), "{m:?}, indicator {i}: {x} vs {y}");
            }
            assert_eq!(a.cycles, b.cycles);
            assert!(a.exergy_supplied_mwh_per_cycle > 0.0 && a.actuator_volume_ml > 0.0);
            assert!(b.exergy_supplied_mwh_per_cycle.is_nan() && b.actuator_volume_ml.is_nan());
            assert!(b.speed_indicator_ml_per_s.is_nan());
        }
    }

    #[test]
    fn row_contents_parse_by_name_and_a_wrong_one_names_both() {
        for r in RowContent::ALL {
            assert_eq!(format!(" {} ", r.as_str().to_uppercase()).parse(), Ok(r));
        }
        assert!(RowContent::Core.core_only() && !RowContent::Full.core_only());
        assert_eq!(
            RowContent::default(),
            RowContent::Full,
            "a row holds every field unless asked"
        );
        let e = "lean".parse::<RowContent>().unwrap_err();
        assert!(e.contains("'lean'") && e.contains("full") && e.contains("core"), "{e}");
    }

    #[test]
    fn the_field_list_is_the_serialized_rows_keys_in_order() {
        let row = ResultRow::default();
        let mut w = Vec::new();
        serde_json::to_writer(&mut w, &row).unwrap();
        let text = String::from_utf8(w).unwrap();
        let v: serde_json::Map<String, serde_json::Value> = serde_json::from_str(&text).unwrap();
        assert_eq!(v.len(), ResultRow::FIELDS.len());
        // Keys in the text's order (a Map may sort them): each field is found after the last.
        let mut at = 0;
        for f in ResultRow::FIELDS {
            let key = format!("\"{f}\":");
            let k = text[at..]
                .find(&key)
                .unwrap_or_else(|| panic!("{f} not after byte {at} of {text}"));
            at += k + key.len();
        }
    }
}
