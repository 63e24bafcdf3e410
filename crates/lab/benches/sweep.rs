//! The cost of a run inside a study, side by side with the engine alone (issue 13), and the
//! issue goal of a 7-point p_high sweep of DIDO and IEAR on the Double Bellows (14 runs of
//! 60 s) in under 0.5 s wall time on 2 cores, indicators included, with its 1-thread time for
//! the scaling.
//!
//! `ceiling/engine_14_runs_{1,2}_threads` is the machine's own limit for that scaling: 14
//! engine runs of the reference case (no record, no allocation in the loop, equal lengths, so
//! 7 a thread) on 1 and 2 threads. Two threads of pure compute cannot scale better than that
//! ratio, so the sweep's 1 → 2 thread ratio is read against it, not against 2.
//!
//! `per_run_60s/engine` is exactly `airloop-engine`'s `double_bellows_60s/iear_sampled_1khz`
//! (the docs/model.md §14 network, IEAR at 75/10/10 kPa, 1 kHz sampled control, no trace);
//! `per_run_60s/study` is the same case as a sweep runs it: `lab::run_row` (controller
//! set-up, recording of the indicator window, indicators, exergy account, Figure S1);
//! `per_run_60s/study_core` the same with `Experiment::core_only` (the indicators a design
//! study reads; a run of `airloop sweep --row core`). The sweeps ending in `_core` are the
//! same grid with core rows.
//!
//! For instruction counts (repeatable on a loaded machine, unlike wall times) the bench
//! binary runs one case without criterion when `AIRLOOP_BENCH_PROFILE` is `engine`, `study`
//! or `study_core` (`AIRLOOP_BENCH_RUNS` times, default 5), e.g.
//! `AIRLOOP_BENCH_PROFILE=study valgrind --tool=callgrind target/release/deps/sweep-HASH`.
//! Wall times on a machine whose neighbours come and go: `AIRLOOP_BENCH_PROFILE=ratio` times
//! the three `per_run_60s` cases in turn and `scaling` the `ceiling` and `sweep` cases on 1 and
//! 2 threads (with 14 equal runs of the reference case, its core and its full row, recorded
//! at 1 kHz and at 100 Hz, and each grid run alone, with the best split of them on two
//! threads), each the
//! fastest of `AIRLOOP_BENCH_RUNS` interleaved rounds: the cost without the neighbours, under
//! the same conditions for the cases compared (`ratio` also gives the median of each round's
//! own ratio, whose cases ran within a few tens of ms of each other).
use airloop_control::Mechanism;
use airloop_engine::reference::{controller, double_bellows_s14};
use airloop_engine::{Options, simulate};
use airloop_lab::{Experiment, SweepGrid, reference_system, run_row, sweep};
use criterion::Criterion;

fn engine_run(net: &airloop_model::Network, opts: &Options) -> u64 {
    let mut ctl = controller(Mechanism::Iear);
    let o = simulate(net, &mut ctl, opts).expect("reference case runs");
    o.cycles
}

fn study_run(sys: &airloop_config::System, exp: &Experiment) -> u64 {
    let row = run_row(sys, exp).expect("reference case runs");
    assert!(row.steady, "the reference case is steady");
    row.cycles
}

/// The 7-point p_high sweep of DIDO and IEAR on the Double Bellows, with its full-row and
/// core-row bases: what `sweep` and `scaling` time.
fn sweep_case() -> (airloop_config::System, SweepGrid, Experiment, Experiment) {
    let sys = airloop_config::load("double_bellows").expect("embedded system");
    let grid = SweepGrid {
        mechanisms: vec![Mechanism::Dido, Mechanism::Iear],
        p_high_pa: vec![50e3, 60e3, 70e3, 75e3, 80e3, 90e3, 100e3],
        dp_pa: vec![10e3],
    };
    let full = Experiment::from_system(&sys, Mechanism::Dido);
    let core = Experiment {
        core_only: true,
        ..full.clone()
    };
    (sys, grid, full, core)
}

fn pool(threads: usize) -> rayon::ThreadPool {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .expect("thread pool")
}

/// The machine's ceiling: 14 equal engine runs on the current pool; their cycles.
fn ceiling_runs(net: &airloop_model::Network, opts: &Options) -> u64 {
    use rayon::prelude::*;
    (0..14).into_par_iter().map(|_| engine_run(net, opts)).sum()
}

fn per_run(c: &mut Criterion) {
    let net = double_bellows_s14();
    let opts = Options::default();
    let sys = reference_system();
    let exp = Experiment::from_system(&sys, Mechanism::Iear);
    assert_eq!(sys.network, net, "the study runs the engine benchmark's network");
    assert_eq!(exp.options, opts, "and its options");
    let mut g = c.benchmark_group("per_run_60s");
    g.sample_size(20);
    g.bench_function("engine", |b| b.iter(|| engine_run(&net, &opts)));
    g.bench_function("study", |b| b.iter(|| study_run(&sys, &exp)));
    let core = Experiment {
        core_only: true,
        ..exp.clone()
    };
    g.bench_function("study_core", |b| b.iter(|| study_run(&sys, &core)));
    g.finish();
}

fn sweep_bench(c: &mut Criterion) {
    let (sys, grid, base, core) = sweep_case();
    let mut g = c.benchmark_group("sweep");
    g.sample_size(10);
    for (row, base) in [("", &base), ("_core", &core)] {
        for threads in [1, 2] {
            let pool = pool(threads);
            let name = format!("double_bellows_7x2_60s_{threads}_threads{row}");
            g.bench_function(name, |b| {
                b.iter(|| {
                    let rows = pool.install(|| sweep(&sys, &grid, base, &|| {}));
                    assert_eq!(rows.len(), 14);
                    rows
                })
            });
        }
    }
    g.finish();
    let net = double_bellows_s14();
    let opts = Options::default();
    let mut g = c.benchmark_group("ceiling");
    g.sample_size(10);
    for threads in [1, 2] {
        let pool = pool(threads);
        g.bench_function(format!("engine_14_runs_{threads}_threads"), |b| {
            b.iter(|| {
                let cycles = pool.install(|| ceiling_runs(&net, &opts));
                assert_eq!(cycles % 14, 0);
                cycles
            })
        });
    }
    g.finish();
}

/// `AIRLOOP_BENCH_PROFILE=ratio`: the engine, the core study run and the full study run
/// in turn, `rounds` rounds of 20 runs each, printing each one's fastest round per run and
/// the ratios. On a machine whose neighbours come and go, the fastest of many interleaved
/// rounds is the cost without them, taken under the same conditions for all three.
fn interleaved_ratio(
    net: &airloop_model::Network,
    opts: &Options,
    sys: &airloop_config::System,
    exp: &Experiment,
    rounds: usize,
) {
    use std::time::Instant;
    let core = Experiment {
        core_only: true,
        ..exp.clone()
    };
    let mut best = [f64::INFINITY; 3];
    // Each round's own ratios too: its cases ran within a few tens of ms of each other, so a
    // neighbour that comes and goes between rounds moves both sides of a round's ratio.
    let mut paired = [Vec::new(), Vec::new()];
    for _ in 0..rounds {
        let mut round = [0.0; 3];
        for (i, (b, r)) in best.iter_mut().zip(round.iter_mut()).enumerate() {
            let start = Instant::now();
            for _ in 0..20 {
                std::hint::black_box(match i {
                    0 => engine_run(net, opts),
                    1 => study_run(sys, &core),
                    _ => study_run(sys, exp),
                });
            }
            *r = start.elapsed().as_secs_f64() / 20.0;
            *b = b.min(*r);
        }
        paired[0].push(round[1] / round[0]);
        paired[1].push(round[2] / round[0]);
    }
    let median = |v: &mut Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    let [e, c, f] = best.map(|x| x * 1e3);
    println!(
        "fastest of {rounds} rounds of 20: engine {e:.3} ms, study_core {c:.3} ms ({:.3}x), study {f:.3} ms ({:.3}x); \
         median of the rounds' own ratios: study_core {:.3}x, study {:.3}x",
        c / e,
        f / e,
        median(&mut paired[0]),
        median(&mut paired[1])
    );
}

/// `AIRLOOP_BENCH_PROFILE=scaling`: the `ceiling` and `sweep` cases on 1 and 2 threads in
/// turn, `rounds` rounds, printing each one's fastest round and the 1 → 2 thread ratios
/// (the interleaved fastest, as [`interleaved_ratio`], for a noisy machine).
fn interleaved_scaling(rounds: usize) {
    use rayon::prelude::*;
    use std::time::Instant;
    let (sys, grid, full, core) = sweep_case();
    let (net, opts) = (double_bellows_s14(), Options::default());
    // 14 equal runs of the reference case (its core row, and its full row), as the
    // ceiling's 14 engine runs: the scaling of a study's run without the grain; and the same
    // with the record at 100 Hz instead of 1 kHz (a tenth of the record, not a row `run`
    // gives): what of the difference the record's size makes.
    let reference = reference_system();
    let row_at = |core_only: bool, hz: f64| Experiment {
        core_only,
        indicator_rate_hz: hz,
        ..Experiment::from_system(&reference, Mechanism::Iear)
    };
    let equal_runs = [
        row_at(true, 1000.0),
        row_at(true, 100.0),
        row_at(false, 1000.0),
        row_at(false, 100.0),
    ];
    let equal = |exp: &Experiment| (0..14).into_par_iter().map(|_| study_run(&reference, exp)).sum::<u64>();
    let pools = [pool(1), pool(2)];
    let cases = [
        "ceiling",
        "sweep core",
        "sweep full",
        "14 equal core runs",
        "14 equal core runs, 100 Hz record",
        "14 equal full runs",
        "14 equal full runs, 100 Hz record",
    ];
    let mut best = [[f64::INFINITY; 2]; 7];
    for _ in 0..rounds {
        for (c, best) in best.iter_mut().enumerate() {
            for (pool, b) in pools.iter().zip(best.iter_mut()) {
                let start = Instant::now();
                pool.install(|| match c {
                    0 => {
                        std::hint::black_box(ceiling_runs(&net, &opts));
                    }
                    1 => assert_eq!(sweep(&sys, &grid, &core, &|| {}).len(), 14),
                    2 => assert_eq!(sweep(&sys, &grid, &full, &|| {}).len(), 14),
                    _ => {
                        std::hint::black_box(equal(&equal_runs[c - 3]));
                    }
                });
                *b = b.min(start.elapsed().as_secs_f64());
            }
        }
    }
    for (name, [one, two]) in cases.iter().zip(best) {
        println!(
            "{name}: 1 thread {:.1} ms, 2 threads {:.1} ms ({:.2}x), fastest of {rounds}",
            one * 1e3,
            two * 1e3,
            one / two
        );
    }
    // The grain: each run's own time (fastest of the rounds), and the best any split of the
    // 14 runs between two threads could do (every split tried), for the rows of each kind.
    for (name, base) in [("core", &core), ("full", &full)] {
        let exps = grid.experiments(base);
        let mut each = vec![f64::INFINITY; exps.len()];
        for _ in 0..rounds {
            for (e, b) in exps.iter().zip(each.iter_mut()) {
                let start = Instant::now();
                std::hint::black_box(run_row(&sys, e).expect("grid point runs"));
                *b = b.min(start.elapsed().as_secs_f64());
            }
        }
        let total: f64 = each.iter().sum();
        let best_split = (0u32..1 << each.len())
            .map(|mask| {
                let a: f64 = (0..each.len()).filter(|i| mask >> i & 1 == 1).map(|i| each[i]).sum();
                a.max(total - a)
            })
            .fold(f64::INFINITY, f64::min);
        let ms: Vec<String> = each.iter().map(|x| format!("{:.2}", x * 1e3)).collect();
        println!(
            "{name} rows, each run (ms): {}; the best split of them on 2 threads: {:.2}x",
            ms.join(" "),
            total / best_split
        );
    }
}

fn main() {
    if let Ok(case) = std::env::var("AIRLOOP_BENCH_PROFILE") {
        let runs: usize = std::env::var("AIRLOOP_BENCH_RUNS")
            .ok()
            .and_then(|s| s.parse().ok())
            .unwrap_or(5);
        let net = double_bellows_s14();
        let opts = Options::default();
        let sys = reference_system();
        let exp = Experiment::from_system(&sys, Mechanism::Iear);
        if case == "ratio" {
            interleaved_ratio(&net, &opts, &sys, &exp, runs);
            return;
        }
        if case == "scaling" {
            interleaved_scaling(runs);
            return;
        }
        let mut cycles = 0;
        for _ in 0..runs {
            cycles += match case.as_str() {
                "engine" => engine_run(&net, &opts),
                "study" => study_run(&sys, &exp),
                "study_core" => study_run(
                    &sys,
                    &Experiment {
                        core_only: true,
                        ..exp.clone()
                    },
                ),
                other => {
                    panic!("AIRLOOP_BENCH_PROFILE = {other:?}: expected engine, study, study_core, ratio or scaling")
                }
            };
        }
        println!("{case}: {runs} runs, {cycles} cycles");
        return;
    }
    let mut c = Criterion::default().configure_from_args();
    per_run(&mut c);
    sweep_bench(&mut c);
    c.final_summary();
}
