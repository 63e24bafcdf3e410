//! Sampled control leaves out the samples at which the controller would do nothing (no watched
//! condition holds, its next deadline is ahead). That must change nothing: a controller that
//! names no deadline is called at every sample, so wrapping the phase controller in one gives
//! the run without the skip, which must be the same run to the last bit.
use airloop_control::{Commands, Condition, Controller, Mechanism, PhaseController, Status, Thresholds};
use airloop_engine::reference::{controller, double_bellows_layout, double_bellows_s14};
use airloop_engine::{Options, Outcome, simulate};

/// Forwards everything but the deadline, and counts the updates.
struct EverySample<C> {
    inner: C,
    deadline: bool,
    updates: u64,
}

impl<C: Controller> Controller for EverySample<C> {
    fn update(&mut self, t_s: f64, p: &[f64], cmd: &mut Commands) {
        self.updates += 1;
        self.inner.update(t_s, p, cmd)
    }
    fn watch(&self, out: &mut Vec<Condition>) {
        self.inner.watch(out)
    }
    fn status(&self) -> Status {
        self.inner.status()
    }
    fn next_deadline(&self, t_s: f64) -> Option<f64> {
        self.deadline.then(|| self.inner.next_deadline(t_s)).flatten()
    }
    fn sizes(&self) -> Option<(usize, usize)> {
        self.inner.sizes()
    }
}

fn run(ctl: PhaseController, deadline: bool, opts: &Options) -> (Outcome, u64) {
    let net = double_bellows_s14();
    let mut c = EverySample {
        inner: ctl,
        deadline,
        updates: 0,
    };
    let o = simulate(&net, &mut c, opts).expect("runs");
    (o, c.updates)
}

fn assert_same(a: &Outcome, b: &Outcome) {
    let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    assert_eq!(bits(&a.final_p_abs_pa), bits(&b.final_p_abs_pa));
    assert_eq!(bits(&a.cycle_ends_s), bits(&b.cycle_ends_s));
    assert_eq!(a.work, b.work);
    assert_eq!((a.switches, a.cycles), (b.switches, b.cycles));
    assert_eq!(a.mass, b.mass);
    assert_eq!(a.energy, b.energy);
    assert_eq!(a.stall, b.stall);
    let (ta, tb) = (a.trace.as_ref().unwrap(), b.trace.as_ref().unwrap());
    for (x, y) in ta.p_abs_pa.iter().zip(&tb.p_abs_pa) {
        assert_eq!(bits(x), bits(y));
    }
    assert_eq!(ta.command, tb.command);
}

#[test]
fn skipping_quiet_samples_changes_no_bit_of_a_run() {
    let opts = Options {
        duration_s: 20.0,
        record_hz: Some(1000.0),
        ..Options::default()
    };
    for m in [Mechanism::Dido, Mechanism::Iear] {
        let (skipped, n_skipped) = run(controller(m), true, &opts);
        let (every, n_every) = run(controller(m), false, &opts);
        assert_same(&skipped, &every);
        // Recording is only looking: the run without a trace is the same run.
        let (quiet, _) = run(
            controller(m),
            true,
            &Options {
                record_hz: None,
                ..opts.clone()
            },
        );
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&quiet.final_p_abs_pa), bits(&skipped.final_p_abs_pa), "{m:?}");
        assert_eq!(bits(&quiet.cycle_ends_s), bits(&skipped.cycle_ends_s), "{m:?}");
        assert_eq!(quiet.work, skipped.work, "{m:?}");
        // Every 1 ms sample (and t = 0) without the skip; with it, the updates that act and
        // the stall rule's checks (every 3 s per running step), a few per cycle.
        assert_eq!(n_every, 20_001, "{m:?}");
        assert!(
            n_skipped < n_every / 20,
            "{m:?}: {n_skipped} updates of {n_every} samples; {} cycles",
            skipped.cycles
        );
    }
}

/// The stall rule acts on time alone (its progress windows and the phase timeout): a phase
/// that cannot complete must stall at the same sample with and without the skip.
#[test]
fn a_stall_is_found_at_the_same_sample_with_the_skip() {
    // p_high above what the 120/125 kPa tank can give: the first fill cannot end.
    let th = Thresholds::from_gauge_kpa(140.0, 10.0, 10.0);
    let ctl = || PhaseController::from_template(Mechanism::Dido, &double_bellows_layout(), &th).unwrap();
    let opts = Options {
        duration_s: 40.0,
        record_hz: Some(100.0),
        ..Options::default()
    };
    let (skipped, _) = run(ctl(), true, &opts);
    let (every, _) = run(ctl(), false, &opts);
    let stall = skipped.stall.as_ref().expect("the fill stalls");
    assert!(stall.t_s > 2.9 && stall.t_s < 40.0, "{stall:?}");
    assert_same(&skipped, &every);
}

/// The lean trace of a study run holds the full trace's columns that it records, to the bit,
/// and leaves the rest empty.
#[test]
fn a_lean_trace_is_the_full_trace_without_the_costly_columns() {
    use airloop_engine::TraceColumns;
    let full = Options {
        duration_s: 10.0,
        record_hz: Some(1000.0),
        record_from_s: 4.0,
        ..Options::default()
    };
    let lean = Options {
        trace_columns: TraceColumns::Indicators,
        ..full.clone()
    };
    let (a, _) = run(controller(Mechanism::Iear), true, &full);
    let (b, _) = run(controller(Mechanism::Iear), true, &lean);
    let (ta, tb) = (a.trace.unwrap(), b.trace.unwrap());
    let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    assert_eq!(ta.len(), 6001);
    assert_eq!(bits(&ta.t_s), bits(&tb.t_s));
    for (x, y) in ta.p_abs_pa.iter().zip(&tb.p_abs_pa) {
        assert_eq!(bits(x), bits(y));
    }
    assert_eq!(ta.command, tb.command);
    assert_eq!(ta.pump_on, tb.pump_on);
    assert_eq!(bits(&ta.pump_power_w), bits(&tb.pump_power_w));
    assert_eq!(bits(&ta.valve_power_w), bits(&tb.valve_power_w));
    assert!(ta.pump_power_w.iter().any(|w| *w > 0.0) && ta.valve_power_w.iter().any(|w| *w > 0.0));
    for empty in [&tb.volume_m3, &tb.theta_rad, &tb.gamma, &tb.passage_flow_kg_s] {
        assert!(empty.iter().all(Vec::is_empty));
    }
    assert!(ta.passage_flow_kg_s.iter().all(|c| c.len() == 6001));
}

/// A lean record of chosen nodes' pressures holds those and the pump's (the §14 pump fills
/// node 0, the tank) as the lean record of every node does, to the bit, and its other
/// pressure columns empty; the run is the same run. For Dormand–Prince, whose steps' bounds
/// prove the pressures usable, and for Bogacki–Shampine, which gives none, so that each
/// sample is tested, the nodes not kept included.
#[test]
fn a_record_of_chosen_pressures_is_the_lean_record_without_the_others() {
    use airloop_engine::{IntegratorKind, TraceColumns};
    for integrator in [IntegratorKind::Dopri5, IntegratorKind::Bs23] {
        let every = Options {
            duration_s: 10.0,
            integrator,
            record_hz: Some(1000.0),
            record_from_s: 4.0,
            trace_columns: TraceColumns::Indicators,
            ..Options::default()
        };
        let (a, _) = run(controller(Mechanism::Iear), true, &every);
        for (chosen, kept) in [(vec![], [true, false, false]), (vec![2], [true, false, true])] {
            let opts = Options {
                record_pressures: Some(chosen.clone()),
                ..every.clone()
            };
            let (b, _) = run(controller(Mechanism::Iear), true, &opts);
            let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&a.final_p_abs_pa), bits(&b.final_p_abs_pa));
            assert_eq!(bits(&a.cycle_ends_s), bits(&b.cycle_ends_s));
            assert_eq!(a.work, b.work);
            let (ta, tb) = (a.trace.as_ref().unwrap(), b.trace.as_ref().unwrap());
            assert_eq!(ta.len(), 6001);
            assert_eq!(bits(&ta.t_s), bits(&tb.t_s));
            for ((x, y), k) in ta.p_abs_pa.iter().zip(&tb.p_abs_pa).zip(kept) {
                if k {
                    assert_eq!(bits(x), bits(y), "{integrator:?}, {chosen:?}");
                } else {
                    assert!(y.is_empty(), "{integrator:?}, {chosen:?}");
                }
            }
            assert_eq!(ta.command, tb.command);
            assert_eq!(ta.pump_on, tb.pump_on);
            assert_eq!(bits(&ta.pump_power_w), bits(&tb.pump_power_w));
            assert_eq!(bits(&ta.valve_power_w), bits(&tb.valve_power_w));
        }
    }
}

/// A choice of nodes names nodes of the network, and only for a record whose other columns
/// do not read every pressure; the error says which and what is allowed.
#[test]
fn a_choice_of_recorded_pressures_is_refused_where_it_cannot_apply() {
    use airloop_engine::TraceColumns;
    let net = double_bellows_s14();
    let opts = |columns, chosen| Options {
        duration_s: 1.0,
        record_hz: Some(100.0),
        trace_columns: columns,
        record_pressures: Some(chosen),
        ..Options::default()
    };
    let err = |o: &Options| {
        simulate(&net, &mut controller(Mechanism::Iear), o)
            .unwrap_err()
            .to_string()
    };
    let e = err(&opts(TraceColumns::Indicators, vec![0, 3]));
    assert!(
        e.contains("record_pressures = [0, 3]") && e.contains("node 3 is not one of this network's 3 nodes (0 to 2)"),
        "{e}"
    );
    for columns in [TraceColumns::All, TraceColumns::Flows] {
        let e = err(&opts(columns, vec![0]));
        assert!(
            e.contains(&format!("not to {columns:?}")) && e.contains("trace_columns = Indicators"),
            "{e}"
        );
    }
    assert!(
        simulate(
            &net,
            &mut controller(Mechanism::Iear),
            &opts(TraceColumns::Indicators, vec![2, 0, 2])
        )
        .is_ok()
    );
}

/// A run that records into an earlier trace's memory gives the trace a fresh run gives, to
/// the bit and name for name, whatever that trace held (another network's columns, more of
/// them, samples), for each kind of record; and it writes into that memory, not new memory.
#[test]
fn a_trace_recorded_into_an_earlier_one_s_memory_is_a_fresh_one() {
    use airloop_engine::{Trace, TraceColumns, simulate_reusing};
    let net = double_bellows_s14();
    let spare = || {
        let col = |k: usize| (0..k).map(|_| vec![-7.5; 50_000]).collect::<Vec<_>>();
        Trace {
            node_names: vec!["old".into(); 5],
            valve_names: vec!["v".into(); 9],
            t_s: vec![1.0; 50_000],
            p_abs_pa: col(5),
            volume_m3: col(5),
            theta_rad: col(1),
            gamma: col(9),
            command: (0..9).map(|_| vec![true; 50_000]).collect(),
            pump_on: vec![true; 50_000],
            pump_power_w: vec![3.0; 50_000],
            valve_power_w: vec![2.0; 50_000],
            passage_flow_kg_s: col(11),
            ..Trace::default()
        }
    };
    for columns in [TraceColumns::All, TraceColumns::Indicators, TraceColumns::Flows] {
        let opts = Options {
            duration_s: 12.0,
            record_hz: Some(1000.0),
            record_from_s: 3.0,
            trace_columns: columns,
            ..Options::default()
        };
        let fresh = simulate(&net, &mut controller(Mechanism::Iear), &opts).unwrap();
        let old = spare();
        let memory = old.t_s.as_ptr();
        let reused = simulate_reusing(&net, &mut controller(Mechanism::Iear), &opts, Some(old)).unwrap();
        assert_same(&fresh, &reused);
        let (a, b) = (fresh.trace.as_ref().unwrap(), reused.trace.as_ref().unwrap());
        assert_eq!(format!("{a:?}"), format!("{b:?}"), "{columns:?}");
        assert_eq!(a.len(), 9001);
        assert_eq!(b.t_s.as_ptr(), memory, "the earlier trace's memory holds the times");
    }
}
