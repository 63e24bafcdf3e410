//! 60 simulated seconds of the docs/model.md §14 Double Bellows under the IEAR controller.
use airloop_control::Mechanism;
use airloop_engine::reference::{controller, double_bellows_s14};
use airloop_engine::{Mode, Options, simulate};
use criterion::{Criterion, criterion_group, criterion_main};

fn bench(c: &mut Criterion) {
    let net = double_bellows_s14();
    let mut g = c.benchmark_group("double_bellows_60s");
    g.sample_size(20);
    for (label, mode) in [
        ("iear_sampled_1khz", Mode::Sampled { rate_hz: 1000.0 }),
        ("iear_events", Mode::EventLocated),
    ] {
        let opts = Options {
            mode,
            ..Options::default()
        };
        g.bench_function(label, |b| {
            b.iter(|| {
                let mut ctl = controller(Mechanism::Iear);
                simulate(&net, &mut ctl, &opts).expect("reference case runs")
            })
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
