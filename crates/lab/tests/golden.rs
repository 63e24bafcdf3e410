//! Golden results of the shipped systems (docs/model.md §13): calibration targets, and the paper's
//! trends tested for what the model gives.
use airloop_config::System;
use airloop_control::Mechanism;
use airloop_lab::{Experiment, ResultRow, SweepGrid, run, sweep};
use airloop_model::flow::Iso6358;
use airloop_model::{FlowLaw, Node, NodeKind, Passage, Port, Reverse};

fn shipped(name: &str) -> System {
    airloop_config::load(name).unwrap_or_else(|e| panic!("{name}: {e}"))
}

fn row(sys: &System, m: Mechanism, p_high_kpa: f64, dp_kpa: f64) -> ResultRow {
    let exp = Experiment {
        p_high_pa: p_high_kpa * 1e3,
        dp_pa: dp_kpa * 1e3,
        ..Experiment::from_system(sys, m)
    };
    let r = run(sys, &exp).unwrap().row;
    assert!(r.steady, "{m} at {p_high_kpa} kPa is not steady: {:?}", r.note);
    r
}

fn within(x: f64, target: f64, rel: f64) -> bool {
    (x - target).abs() <= rel * target
}

/// How far the integrator moves an indicator: tightening rtol from 1e-6 to 1e-8 (and atol with
/// it) moves f and e of the shipped systems by at most 5e-5 (relative); the regression pins
/// below allow about ten times that, so that they fail on a change of the physics or of the
/// controller but not on a change of integrator tolerance.
const INTEGRATOR_REL: f64 = 5e-4;

#[test]
fn double_bellows_dido_matches_the_paper_at_75_kpa() {
    let sys = shipped("double_bellows");
    let r = row(&sys, Mechanism::Dido, 75.0, 10.0);
    // Calibrated (crates/lab/examples/calibrate_db.rs, the file's notes): the pump's free flow
    // and power curve were set until DIDO gave the paper's 0.49 Hz and 8.08 mWh/cycle; the
    // calibration reached 0.1 % (0.4905 Hz, 8.09 mWh/cycle). So the calibrated numbers hold to
    // 0.2 %: a change of the model that moves them more undoes the calibration.
    assert!(
        within(r.frequency_hz, 0.49, 0.002),
        "f = {} Hz (paper and calibration 0.49)",
        r.frequency_hz
    );
    assert!(
        within(r.energy_mwh_per_cycle, 8.08, 0.002),
        "e = {} mWh (paper and calibration 8.08)",
        r.energy_mwh_per_cycle
    );
}

#[test]
fn iear_is_faster_and_cheaper_than_dido_at_every_working_pressure() {
    let sys = shipped("double_bellows");
    let grid = SweepGrid {
        mechanisms: vec![Mechanism::Dido, Mechanism::Iear],
        p_high_pa: (5..=10).map(|k| k as f64 * 10e3).collect(),
        dp_pa: vec![10e3],
    };
    let rows: Vec<ResultRow> = sweep(&sys, &grid, &Experiment::from_system(&sys, Mechanism::Dido), &|| {})
        .into_iter()
        .map(|r| r.unwrap())
        .collect();
    let (dido, iear) = rows.split_at(6);
    for (d, i) in dido.iter().zip(iear) {
        assert!(d.steady && i.steady, "{d:?} {i:?}");
        assert!(
            i.frequency_hz > d.frequency_hz,
            "p_high {}: IEAR {} ≤ DIDO {}",
            d.p_high_kpa,
            i.frequency_hz,
            d.frequency_hz
        );
        assert!(
            i.energy_mwh_per_cycle < d.energy_mwh_per_cycle,
            "p_high {}: IEAR e not lower",
            d.p_high_kpa
        );
    }
    for rows in [dido, iear] {
        for w in rows.windows(2) {
            assert!(
                w[1].frequency_hz < w[0].frequency_hz,
                "{}: f rises from {} to {} kPa",
                w[0].mechanism,
                w[0].p_high_kpa,
                w[1].p_high_kpa
            );
        }
    }
}

#[test]
fn iear_beats_dido_for_each_recirculation_stop_difference() {
    let sys = shipped("double_bellows");
    let d = row(&sys, Mechanism::Dido, 75.0, 10.0);
    let slow: Vec<ResultRow> = [5.0, 10.0, 15.0]
        .iter()
        .map(|dp| row(&sys, Mechanism::Iear, 75.0, *dp))
        .collect();
    for i in &slow {
        assert!(
            i.frequency_hz > d.frequency_hz && i.energy_mwh_per_cycle < d.energy_mwh_per_cycle,
            "{i:?}"
        );
    }
    // With the S40/S41 valves (τ = 0.2 s) the link keeps conducting after its command ends, so
    // Δp hardly matters (docs/findings/dp.md) ...
    let spread = |rows: &[ResultRow]| {
        let f: Vec<f64> = rows.iter().map(|r| r.frequency_hz).collect();
        (f.iter().cloned().fold(f64::MIN, f64::max) - f.iter().cloned().fold(f64::MAX, f64::min)) / f[0]
    };
    assert!(
        spread(&slow) < 0.01,
        "Δp moves f by {:.3} with slow valves",
        spread(&slow)
    );
    // ... while with instant valves recirculation stops at Δp: a smaller Δp recovers more air.
    let mut ideal = sys.clone();
    for v in &mut ideal.network.valves {
        v.timing = airloop_model::ValveTiming::Ideal;
    }
    let fast: Vec<ResultRow> = [5.0, 10.0, 15.0]
        .iter()
        .map(|dp| row(&ideal, Mechanism::Iear, 75.0, *dp))
        .collect();
    for w in fast.windows(2) {
        assert!(
            w[1].frequency_hz < 0.97 * w[0].frequency_hz,
            "ideal valves: {:?} → {:?}",
            w[0].dp_kpa,
            w[1].dp_kpa
        );
        assert!(w[1].energy_mwh_per_cycle > w[0].energy_mwh_per_cycle);
    }
}

#[test]
fn a_ten_litre_cylinder_before_the_tank_lowers_the_frequency() {
    let small = shipped("double_bellows");
    let mut big = small.clone();
    // Supplementary Note 14: a 10 L steel cylinder in series between the pump and the 1 L tank.
    let net = &mut big.network;
    let tank = big.layout.tank;
    let cyl = net.nodes.len();
    let p0 = net.nodes[tank].p0_abs_pa;
    net.nodes.push(Node {
        name: "cylinder".into(),
        kind: NodeKind::Rigid { volume_m3: 10e-3 },
        p0_abs_pa: p0,
    });
    net.pumps[0].outlet = cyl;
    net.passages.push(Passage {
        name: "cylinder_to_tank".into(),
        from: Port::Node(cyl),
        to: Port::Node(tank),
        valve: None,
        forward: FlowLaw::Iso6358(Iso6358::new(1.0e-8, 0.3)),
        reverse: Reverse::Same,
    });
    for m in [Mechanism::Dido, Mechanism::Iear] {
        let exp = |s: &System| Experiment {
            options: airloop_engine::Options {
                duration_s: 400.0,
                ..s.simulation.clone()
            },
            ..Experiment::from_system(s, m)
        };
        let a = run(&small, &exp(&small)).unwrap().row;
        let b = run(&big, &exp(&big)).unwrap().row;
        assert!(a.steady && b.steady, "{m}: {:?} {:?}", a.note, b.note);
        assert!(
            b.frequency_hz < a.frequency_hz,
            "{m}: 11 L {} Hz vs 1 L {} Hz",
            b.frequency_hz,
            a.frequency_hz
        );
    }
}

#[test]
fn fabric_finger_dido_matches_the_paper_and_iear_is_predicted_faster() {
    let sys = shipped("fabric_finger");
    let d = row(&sys, Mechanism::Dido, 75.0, 10.0);
    // Calibrated: v0 and the compliances were scaled until DIDO gave the paper's 0.33 Hz; the
    // calibration stopped at 0.3285 Hz (−0.46 %), so f holds to 0.6 %.
    assert!(
        within(d.frequency_hz, 0.33, 0.006),
        "f = {} Hz (paper and calibration 0.33)",
        d.frequency_hz
    );
    // Not calibrated: e follows from the Double Bellows' pump and valves. Regression pin at the
    // model's 12.00 mWh/cycle (paper 11.70, +2.5 %), to the integrator's reach.
    assert!(
        within(d.energy_mwh_per_cycle, 11.998, INTEGRATOR_REL),
        "e = {} mWh (model 11.998; paper 11.70)",
        d.energy_mwh_per_cycle
    );
    // Not tuned toward the paper (+87.9 % f, −48.8 % e): the model predicts +59.2 %, −36.3 %.
    // Regression pins, not paper values: they record the model's prediction so that a change
    // of it is seen and explained (docs/model.md §13), to the integrator's reach.
    let i = row(&sys, Mechanism::Iear, 75.0, 10.0);
    let df = i.frequency_hz / d.frequency_hz - 1.0;
    let de = i.energy_mwh_per_cycle / d.energy_mwh_per_cycle - 1.0;
    assert!(
        (df - 0.5917).abs() < 2.0 * INTEGRATOR_REL,
        "IEAR frequency change {df} (model +0.5917)"
    );
    assert!(
        (de + 0.3633).abs() < 2.0 * INTEGRATOR_REL,
        "IEAR energy change {de} (model −0.3633)"
    );
    // System power is nearly the same for both, as the paper found (≈13–14 W): the model gives
    // 14.19 W and 14.38 W (1.3 %); 2 % allows for the pump's duty moving with the rate.
    assert!(
        (i.power_w - d.power_w).abs() < 0.02 * d.power_w,
        "P: IEAR {} W, DIDO {} W",
        i.power_w,
        d.power_w
    );
}

/// Supplementary Note 9 found (i) IEAR better than EEAR, (ii) EEAR worse than DIDO at low
/// pressure, (iii) IEAR+EEAR better than IEAR at high pressure. The model reproduces (i) and
/// (iii) but not (ii): see docs/findings/eear.md for why. This test pins what the model gives.
#[test]
fn eear_comparison_is_what_the_model_gives() {
    let sys = shipped("double_bellows_eear");
    let at = |m, p| row(&sys, m, p, 10.0);
    for p in [50.0, 100.0] {
        assert!(
            at(Mechanism::Iear, p).frequency_hz > at(Mechanism::Eear, p).frequency_hz,
            "(i) at {p} kPa"
        );
    }
    let (d, e) = (at(Mechanism::Dido, 50.0), at(Mechanism::Eear, 50.0));
    assert!(
        e.frequency_hz > d.frequency_hz,
        "(ii) disagrees with the paper: EEAR {} vs DIDO {}",
        e.frequency_hz,
        d.frequency_hz
    );
    let (i, ie) = (at(Mechanism::Iear, 100.0), at(Mechanism::IearEear, 100.0));
    assert!(
        ie.frequency_hz > i.frequency_hz && ie.energy_mwh_per_cycle < i.energy_mwh_per_cycle,
        "(iii) at 100 kPa"
    );
}

#[test]
fn a_working_pressure_the_tank_cannot_reach_is_reported_as_a_stall() {
    let sys = shipped("double_bellows");
    // The pump stops at 125 kPa: a chamber can never reach 150 kPa.
    let exp = Experiment {
        p_high_pa: 150e3,
        ..Experiment::from_system(&sys, Mechanism::Dido)
    };
    let r = run(&sys, &exp).unwrap();
    let stall = r.stall().expect("the unreachable phase is detected");
    assert!(stall.unmet_text.contains("≥ 150.0 kPa"), "{}", stall.unmet_text);
    assert!(stall.t_s < exp.options.duration_s, "reported before the end");
    assert!(!r.row.steady && r.row.note.as_deref().unwrap_or("").contains("stalled"));
    let tank = stall.pressures_gauge_kpa.iter().find(|(n, _)| n == "tank").unwrap().1;
    assert!(tank < 150.0, "the report gives the pressures then (tank {tank} kPa)");
}

#[test]
fn a_quartic_flow_law_used_outside_its_fitted_domain_is_flagged() {
    use airloop_model::flow::Quartic;
    let mut sys = shipped("double_bellows");
    // Ψ = 1e-4·(x − y) kg/s (x, y in 100 kPa gauge), fitted only up to 50 kPa upstream: the
    // tank at 75–125 kPa drives the inlets outside that domain.
    let mut a = [0.0; 15];
    a[2] = 1e-4;
    a[1] = -1e-4;
    let q = FlowLaw::Quartic(Quartic {
        coefficients: a,
        p_high_range_pa: [0.0, 50e3],
        p_low_range_pa: [0.0, 50e3],
    });
    sys.network.passages[0].forward = q;
    let exp = Experiment {
        options: airloop_engine::Options {
            duration_s: 5.0,
            ..sys.simulation.clone()
        },
        window_s: 2.0,
        ..Experiment::from_system(&sys, Mechanism::Dido)
    };
    let r = run(&sys, &exp).unwrap();
    assert!(r.outcome.out_of_domain_evaluations > 0);
    // The integration's evaluations: the same count whatever the run records (the whole run's
    // every column, the window's, the lean columns) and in the row alone.
    for other in [
        Experiment {
            full_trace: true,
            ..exp.clone()
        },
        Experiment {
            core_only: true,
            ..exp.clone()
        },
    ] {
        let o = run(&sys, &other).unwrap();
        assert_eq!(o.outcome.out_of_domain_evaluations, r.outcome.out_of_domain_evaluations);
        assert_eq!(o.row.note, r.row.note);
    }
    assert_eq!(airloop_lab::run_row(&sys, &exp).unwrap().note, r.row.note);
    assert_eq!(r.outcome.out_of_domain_passage.as_deref(), Some("inlet1"));
    assert!(
        r.row
            .note
            .as_deref()
            .unwrap_or("")
            .contains("outside its fitted domain"),
        "{:?}",
        r.row.note
    );
}

#[test]
fn iear_gains_on_every_simulated_channel_count() {
    let template = shipped("double_bellows");
    let mut last_dido = f64::INFINITY;
    for n in [2, 3, 4, 6] {
        let sys = airloop_lab::design::bellows_ring(n, &template).unwrap();
        assert_eq!(
            sys.network.valves.len(),
            3 * n,
            "inlet, outlet and one rhythm link per channel"
        );
        let d = row(&sys, Mechanism::Dido, 75.0, 10.0);
        let i = row(&sys, Mechanism::Iear, 75.0, 10.0);
        assert!(
            i.frequency_hz > d.frequency_hz && i.energy_mwh_per_cycle < d.energy_mwh_per_cycle,
            "n = {n}"
        );
        // A cycle inflates every channel once: more channels, longer cycles on the same pump.
        assert!(d.frequency_hz < last_dido, "n = {n}: {} Hz", d.frequency_hz);
        last_dido = d.frequency_hz;
    }
    // n = 2 is the template itself.
    let two = airloop_lab::design::bellows_ring(2, &template).unwrap();
    let a = row(&two, Mechanism::Dido, 75.0, 10.0).frequency_hz;
    let b = row(&template, Mechanism::Dido, 75.0, 10.0).frequency_hz;
    assert!((a - b).abs() < 1e-9 * b, "{a} vs {b}");
}

/// docs/findings/iear-gain.md: the finger with one-way links (the SI's Q_ij defined only for
/// p_i ≥ p_j) changes nothing DIDO does (DIDO never opens a link) and, with nothing fitted,
/// predicts the paper's IEAR gain (+87.9 % f, −48.8 % e) where the two-way links give +59 %.
#[test]
fn fabric_finger_oneway_keeps_dido_and_predicts_the_papers_iear_gain() {
    let two = shipped("fabric_finger");
    let one = shipped("fabric_finger_oneway");
    let d2 = row(&two, Mechanism::Dido, 75.0, 10.0);
    let d1 = row(&one, Mechanism::Dido, 75.0, 10.0);
    assert_eq!(
        d1.frequency_hz.to_bits(),
        d2.frequency_hz.to_bits(),
        "DIDO must not change"
    );
    assert_eq!(d1.energy_mwh_per_cycle.to_bits(), d2.energy_mwh_per_cycle.to_bits());
    let i = row(&one, Mechanism::Iear, 75.0, 10.0);
    let df = i.frequency_hz / d1.frequency_hz - 1.0;
    let de = i.energy_mwh_per_cycle / d1.energy_mwh_per_cycle - 1.0;
    // Regression pins of the model's prediction (+91.8 %, −46.9 %), to the integrator's reach;
    // the paper's +87.9 % and −48.8 % are 4 and 2 points away.
    assert!((df - 0.918).abs() < 0.002, "IEAR frequency change {df} (model +0.918)");
    assert!((de + 0.469).abs() < 0.002, "IEAR energy change {de} (model −0.469)");
}
