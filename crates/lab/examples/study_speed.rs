//! Issue 13 goal: a 10,000-run Sobol' study of the Double Bellows in under 30 s on 2 cores.
//!
//! `cargo run --release -p airloop-lab --example study_speed [-- BASE_SAMPLES [THREADS]]`
//! (default 1000 base samples × (3 + 2) points × DIDO and IEAR = 10,000 runs of 60 s on 2
//! threads). Prints, side by side: the cost of making a point's system (`Space::system_at`:
//! edit the TOML table, serialise, parse, resolve), of one point's two runs on one thread,
//! and the whole study's wall time, runs/s and per-run ms. The Sobol' analysis itself is
//! timed too (it is pure arithmetic over the outputs).

use std::sync::atomic::AtomicBool;
use std::time::Instant;

use airloop_control::Mechanism;
use airloop_lab::study::sobol::{self, SaltelliDesign};
use airloop_lab::study::{Runs, Space, evaluate, run_system};

/// CPU time of this process (all threads, user + system), s, from /proc/self/stat (Linux;
/// `None` elsewhere). Wall time on a loaded machine measures the other processes too; CPU time
/// measures this one.
fn cpu_s() -> Option<f64> {
    let stat = std::fs::read_to_string("/proc/self/stat").ok()?;
    // Fields after the command name (which is in parentheses and may hold spaces).
    let rest = &stat[stat.rfind(')')? + 2..];
    let f: Vec<&str> = rest.split_whitespace().collect();
    let ticks: f64 = f.get(11)?.parse::<f64>().ok()? + f.get(12)?.parse::<f64>().ok()?;
    // USER_HZ is 100 on every Linux ABI in use (sysconf(_SC_CLK_TCK)).
    Some(ticks / 100.0)
}

fn main() {
    let mut args = std::env::args().skip(1);
    let samples: usize = args
        .next()
        .map_or(1000, |s| s.parse().expect("BASE_SAMPLES: a whole number"));
    let threads: usize = args.next().map_or(2, |s| s.parse().expect("THREADS: a whole number"));
    let text = airloop_config::embedded()
        .iter()
        .find(|(n, _)| *n == "double_bellows")
        .expect("embedded double_bellows")
        .1;
    let mut space = Space::new(text, "double_bellows").expect("the shipped system resolves");
    for spec in ["p_high=60kPa..90kPa", "dp=5kPa..15kPa", "tank.volume=0.5L..2L"] {
        space.add(spec).expect("a valid parameter");
    }
    let design = SaltelliDesign::new(3, samples, 1).expect("a valid design");
    let points = sobol::points_at(&space.params, &design.unit).expect("uniform priors have a value everywhere");
    // As `airloop sensitivity` runs them: only the indicators it reads.
    let runs = Runs {
        mechanisms: vec![Mechanism::Dido, Mechanism::Iear],
        duration_s: None,
        core_only: true,
    };

    // Set-up of a point alone, on one thread (CPU time: 10 ms ticks, so many points).
    let k = 2000;
    let (t, c) = (Instant::now(), cpu_s());
    let systems: Vec<_> = (0..k)
        .map(|i| space.system_at(&points[i % points.len()]).unwrap())
        .collect();
    let setup_ms = t.elapsed().as_secs_f64() * 1e3 / k as f64;
    let setup_cpu_ms = cpu_s().zip(c).map(|(b, a)| (b - a) * 1e3 / k as f64);
    // One point's two runs, on one thread, from already made systems.
    let m = 20;
    let (t, c) = (Instant::now(), cpu_s());
    for s in &systems[..m] {
        run_system(s, &runs).unwrap();
    }
    let run_ms = t.elapsed().as_secs_f64() * 1e3 / (2 * m) as f64;
    let run_cpu_ms = cpu_s().zip(c).map(|(b, a)| (b - a) * 1e3 / (2 * m) as f64);
    println!(
        "per point: system_at {setup_ms:.3} ms wall, {} ms CPU (TOML edit + serialise + parse + resolve)",
        setup_cpu_ms.map_or("?".into(), |v| format!("{v:.3}"))
    );
    println!(
        "per run (one thread): {run_ms:.2} ms wall, {} ms CPU; set-up / run = {} % (CPU)",
        run_cpu_ms.map_or("?".into(), |v| format!("{v:.2}")),
        setup_cpu_ms
            .zip(run_cpu_ms)
            .map_or("?".into(), |(s, r)| format!("{:.1}", 100.0 * s / (2.0 * r)))
    );
    drop(systems);

    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
    let n_runs = points.len() * 2;
    let (t, c) = (Instant::now(), cpu_s());
    let out = pool.install(|| evaluate(&space, &points, &runs, &AtomicBool::new(false)));
    let wall = t.elapsed().as_secs_f64();
    let cpu = cpu_s().zip(c).map(|(b, a)| b - a);
    let failed = out.iter().filter(|o| o.is_err()).count();
    println!(
        "study: {} points × 2 mechanisms = {n_runs} runs of 60 s on {threads} threads in {wall:.2} s wall: {:.0} runs/s, {:.2} ms per run per thread ({failed} points failed)",
        points.len(),
        n_runs as f64 / wall,
        wall * 1e3 * threads as f64 / n_runs as f64,
    );
    if let Some(cpu) = cpu {
        println!(
            "       CPU {cpu:.1} s: {:.2} ms per run; on {threads} otherwise idle cores that is {:.1} s wall",
            cpu * 1e3 / n_runs as f64,
            cpu / threads as f64
        );
    }
    let t = Instant::now();
    let f: Vec<Option<f64>> = out.iter().map(|o| o.as_ref().ok().map(|r| r[1].frequency_hz)).collect();
    let ix = sobol::analyze(&design, &f, 500, 1).unwrap();
    println!(
        "analysis of one output (500 bootstrap resamples): {:.1} ms; ST of f IEAR: {:?}",
        t.elapsed().as_secs_f64() * 1e3,
        ix.total
            .iter()
            .map(|e| (e.value * 1e3).round() / 1e3)
            .collect::<Vec<_>>()
    );
}
