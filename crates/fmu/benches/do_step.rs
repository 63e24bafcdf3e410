//! The cost of one 1 ms `fmi2DoStep` through the FMI 2.0 C API, both modes, on the embedded
//! double_bellows system (issue 9: the goal is ≥ 100× faster than real time at 1 kHz, i.e.
//! ≤ 10 µs per step).
//!
//! Each iteration is what an importer does at every communication point: one `fmi2DoStep` of
//! 1 ms and one `fmi2GetReal`; in plant-only mode also the two `fmi2SetBoolean` of a
//! bang-bang loop on chamber 1 (the valves switch, so the engine restarts its method as a
//! controller would make it). The instances run on without a stop time, so the iterations
//! walk through the cycles of a long run, as in a real co-simulation.
//!
//! `cargo bench -p airloop-fmu --bench do_step -- --warm-up-time 1 --measurement-time 3`
use std::ffi::CString;

use airloop_fmu::description::{SETTINGS_FILE, SYSTEM_FILE, guid};
use airloop_fmu::ffi::*;
use airloop_fmu::fmi2::*;
use airloop_fmu::{Settings, variables};
use criterion::{Criterion, criterion_group, criterion_main};

fn vr(settings: Settings, name: &str) -> u32 {
    let text = airloop_config::embedded()[0].1;
    let sys = airloop_config::parse(text, "bench").expect("the embedded system parses");
    variables(&sys, settings)
        .iter()
        .find(|v| v.name == name)
        .unwrap_or_else(|| panic!("no variable {name}"))
        .value_reference
}

/// An initialized instance with no stop time.
fn instance(settings: Settings) -> fmi2Component {
    let text = airloop_config::embedded()[0].1;
    let tag = if settings.with_controller { "ctl" } else { "plant" };
    let dir = std::env::temp_dir().join(format!("airloop-fmu-bench-{}-{tag}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    std::fs::write(dir.join(SYSTEM_FILE), text).expect("write system");
    std::fs::write(dir.join(SETTINGS_FILE), settings.to_toml()).expect("write settings");
    let uri = CString::new(format!("file://{}", dir.display())).expect("no NUL");
    let g = CString::new(guid(text, settings)).expect("no NUL");
    unsafe {
        let c = fmi2Instantiate(
            c"bench".as_ptr(),
            fmi2CoSimulation,
            g.as_ptr(),
            uri.as_ptr(),
            std::ptr::null(),
            0,
            0,
        );
        assert!(!c.is_null(), "instantiation failed");
        assert_eq!(fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0), fmi2OK);
        assert_eq!(fmi2EnterInitializationMode(c), fmi2OK);
        assert_eq!(fmi2ExitInitializationMode(c), fmi2OK);
        c
    }
}

fn bench(c: &mut Criterion) {
    let mut g = c.benchmark_group("fmi2DoStep_1ms");
    for with_controller in [true, false] {
        let settings = Settings { with_controller };
        let fmu = instance(settings);
        let p_c1 = vr(settings, "p.c1");
        let label = if with_controller {
            "iear_inside"
        } else {
            "plant_only_bang_bang"
        };
        let (inlet1, outlet1) = if with_controller {
            (0, 0)
        } else {
            let on = fmi2True;
            let pump = vr(settings, "pump.on");
            assert_eq!(unsafe { fmi2SetBoolean(fmu, &pump, 1, &on) }, fmi2OK);
            (vr(settings, "valve.inlet1"), vr(settings, "valve.outlet1"))
        };
        let (mut k, mut p) = (0u64, 0.0);
        g.bench_function(label, |b| {
            b.iter(|| unsafe {
                if !with_controller {
                    // Hold chamber 1 near 50 kPa gauge.
                    let low = if p < 151_325.0 { fmi2True } else { fmi2False };
                    let high = if low == fmi2True { fmi2False } else { fmi2True };
                    fmi2SetBoolean(fmu, &inlet1, 1, &low);
                    fmi2SetBoolean(fmu, &outlet1, 1, &high);
                }
                let s = fmi2DoStep(fmu, k as f64 * 1e-3, 1e-3, 1);
                assert_eq!(s, fmi2OK);
                k += 1;
                fmi2GetReal(fmu, &p_c1, 1, &mut p);
                p
            })
        });
        unsafe { fmi2FreeInstance(fmu) };
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
