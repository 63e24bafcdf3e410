//! Issue goal: a 7-point p_high sweep of DIDO and IEAR on the Double Bellows (14 runs of 60 s)
//! in under 0.5 s wall time on 2 cores, indicators included.
use airloop_control::Mechanism;
use airloop_lab::{Experiment, SweepGrid, sweep};
use criterion::{Criterion, criterion_group, criterion_main};

fn bench(c: &mut Criterion) {
    let sys = airloop_config::load("double_bellows").expect("embedded system");
    let grid = SweepGrid {
        mechanisms: vec![Mechanism::Dido, Mechanism::Iear],
        p_high_pa: vec![50e3, 60e3, 70e3, 75e3, 80e3, 90e3, 100e3],
        dp_pa: vec![10e3],
    };
    let base = Experiment::from_system(&sys, Mechanism::Dido);
    let mut g = c.benchmark_group("sweep");
    g.sample_size(10);
    g.bench_function("double_bellows_7x2_60s", |b| {
        b.iter(|| {
            let rows = sweep(&sys, &grid, &base, &|| {});
            assert_eq!(rows.len(), 14);
            rows
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
