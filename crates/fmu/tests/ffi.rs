//! The FMI 2.0 C API driven as an importer would, through the exported functions: the FMU
//! reproduces the engine's stepping API, refuses bad calls with `fmi2Error` and a logged
//! message, and keeps instances apart.
#![allow(clippy::missing_safety_doc)]

use std::ffi::{CStr, CString, c_char, c_void};
use std::path::PathBuf;
use std::sync::Mutex;

use airloop_engine::{Cosim, Options};
use airloop_fmu::description::{SETTINGS_FILE, SYSTEM_FILE};
use airloop_fmu::ffi::*;
use airloop_fmu::fmi2::*;
use airloop_fmu::{Settings, variables};

/// Messages logged by the FMU, with the status they came with and the instance's name.
static LOG: Mutex<Vec<(i32, String, String)>> = Mutex::new(Vec::new());

/// The logger, without the variadic tail: Rust cannot define a variadic function on stable.
/// FMPy's ctypes logger has the same fixed shape; with no variadic arguments passed, the
/// x86_64 System V call is the same either way.
unsafe extern "C" fn logger(
    _env: fmi2ComponentEnvironment,
    name: fmi2String,
    status: fmi2Status,
    _category: fmi2String,
    message: fmi2String,
) {
    let m = unsafe { CStr::from_ptr(message) }.to_string_lossy().into_owned();
    let n = unsafe { CStr::from_ptr(name) }.to_string_lossy().into_owned();
    LOG.lock().unwrap().push((status, m, n));
}

fn text() -> &'static str {
    airloop_config::embedded()[0].1
}

/// A resources folder as `airloop fmu` writes it, and the GUID of its model description.
fn resources(tag: &str, settings: Settings) -> (PathBuf, String) {
    let dir = std::env::temp_dir().join(format!("airloop-fmu-test-{}-{tag}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join(SYSTEM_FILE), text()).unwrap();
    std::fs::write(dir.join(SETTINGS_FILE), settings.to_toml()).unwrap();
    (dir, airloop_fmu::description::guid(text(), settings))
}

fn callbacks() -> fmi2CallbackFunctions {
    type Fixed = unsafe extern "C" fn(fmi2ComponentEnvironment, fmi2String, fmi2Status, fmi2String, fmi2String);
    // SAFETY: see `logger`: the FMU calls it with exactly these five arguments.
    let variadic = unsafe { std::mem::transmute::<Fixed, fmi2CallbackLogger>(logger as Fixed) };
    fmi2CallbackFunctions {
        logger: variadic,
        allocateMemory: None,
        freeMemory: None,
        stepFinished: None,
        componentEnvironment: std::ptr::null_mut::<c_void>(),
    }
}

fn vr(settings: Settings, name: &str) -> u32 {
    let sys = airloop_config::parse(text(), "t").unwrap();
    variables(&sys, settings)
        .iter()
        .find(|v| v.name == name)
        .unwrap_or_else(|| panic!("no variable {name}"))
        .value_reference
}

struct Fmu {
    c: fmi2Component,
    _cb: Box<fmi2CallbackFunctions>,
}

impl Fmu {
    fn new(name: &str, settings: Settings) -> Self {
        let (dir, guid) = resources(name, settings);
        let cb = Box::new(callbacks());
        let uri = CString::new(format!("file://{}", dir.display())).unwrap();
        let n = CString::new(name).unwrap();
        let g = CString::new(guid).unwrap();
        let c = unsafe { fmi2Instantiate(n.as_ptr(), fmi2CoSimulation, g.as_ptr(), uri.as_ptr(), &*cb, 0, 0) };
        assert!(!c.is_null(), "{:?}", LOG.lock().unwrap());
        Fmu { c, _cb: cb }
    }
    fn init(&self, stop: f64) {
        unsafe {
            assert_eq!(fmi2SetupExperiment(self.c, 0, 0.0, 0.0, 1, stop), fmi2OK);
            assert_eq!(fmi2EnterInitializationMode(self.c), fmi2OK);
            assert_eq!(fmi2ExitInitializationMode(self.c), fmi2OK);
        }
    }
    fn real(&self, vr: u32) -> f64 {
        let mut x = f64::NAN;
        assert_eq!(unsafe { fmi2GetReal(self.c, &vr, 1, &mut x) }, fmi2OK);
        x
    }
    fn set_bool(&self, vr: u32, on: bool) -> fmi2Status {
        let v = if on { fmi2True } else { fmi2False };
        unsafe { fmi2SetBoolean(self.c, &vr, 1, &v) }
    }
    fn step(&self, t: f64, h: f64) -> fmi2Status {
        unsafe { fmi2DoStep(self.c, t, h, 1) }
    }
}

impl Drop for Fmu {
    fn drop(&mut self) {
        unsafe { fmi2FreeInstance(self.c) }
    }
}

fn last_error() -> String {
    LOG.lock()
        .unwrap()
        .iter()
        .rev()
        .find(|(s, _, _)| *s == fmi2Error)
        .map(|(_, m, _)| m.clone())
        .unwrap_or_default()
}

/// The last error logged by the instance `name` (the tests run in parallel).
fn last_error_of(name: &str) -> String {
    LOG.lock()
        .unwrap()
        .iter()
        .rev()
        .find(|(s, _, n)| *s == fmi2Error && n == name)
        .map(|(_, m, _)| m.clone())
        .unwrap_or_default()
}

#[test]
fn plant_fmu_equals_the_stepping_api() {
    let plant = Settings { with_controller: false };
    let fmu = Fmu::new("plant", plant);
    fmu.init(2.0);
    let sys = airloop_config::parse(text(), "t").unwrap();
    let opts = Options {
        duration_s: 2.0,
        record_hz: None,
        keep_cycle_times: false,
        ..sys.simulation.clone()
    };
    let mut cs = Cosim::plant_only(&sys.network, &opts).unwrap();
    let (pump, inlet1, p_c1, e) = (
        vr(plant, "pump.on"),
        vr(plant, "valve.inlet1"),
        vr(plant, "p.c1"),
        vr(plant, "E"),
    );
    assert_eq!(fmu.set_bool(pump, true), fmi2OK);
    cs.set_pump(true).unwrap();
    for i in 0..2000 {
        let t = i as f64 * 1e-3;
        if i == 300 || i == 900 {
            let on = i == 300;
            assert_eq!(fmu.set_bool(inlet1, on), fmi2OK);
            // An input reads back as set, before the step that applies it.
            let mut b = -1;
            assert_eq!(unsafe { fmi2GetBoolean(fmu.c, &inlet1, 1, &mut b) }, fmi2OK);
            assert_eq!(b, if on { fmi2True } else { fmi2False });
            cs.set_valve(0, on).unwrap();
        }
        assert_eq!(fmu.step(t, 1e-3), fmi2OK, "{}", last_error());
        cs.step_to(t + 1e-3).unwrap();
    }
    // The same engine underneath, the same calls: the same numbers to the bit.
    assert_eq!(fmu.real(p_c1), cs.pressures()[1]);
    assert_eq!(fmu.real(e), cs.energy().pump_energy_j + cs.energy().valve_energy_j);
    assert!(fmu.real(p_c1) > sys.network.air.p_atm_pa + 10e3);
}

#[test]
fn two_instances_share_no_state() {
    let ctl = Settings { with_controller: true };
    let a = Fmu::new("a", ctl);
    let b = Fmu::new("b", ctl);
    let (p_high, p_c1, cycles) = (vr(ctl, "p_high"), vr(ctl, "p.c1"), vr(ctl, "cycles"));
    let atm = 101_325.0;
    unsafe {
        assert_eq!(fmi2SetupExperiment(b.c, 0, 0.0, 0.0, 1, 10.0), fmi2OK);
        assert_eq!(fmi2EnterInitializationMode(b.c), fmi2OK);
        let low = atm + 40e3;
        assert_eq!(fmi2SetReal(b.c, &p_high, 1, &low), fmi2OK);
        assert_eq!(fmi2ExitInitializationMode(b.c), fmi2OK);
    }
    a.init(10.0);
    let (mut max_a, mut max_b) = (0.0f64, 0.0f64);
    // Interleaved steps: a shared global would mix the two runs.
    for i in 0..10_000 {
        let t = i as f64 * 1e-3;
        assert_eq!(a.step(t, 1e-3), fmi2OK);
        assert_eq!(b.step(t, 1e-3), fmi2OK);
        if i > 5000 {
            max_a = max_a.max(a.real(p_c1));
            max_b = max_b.max(b.real(p_c1));
        }
    }
    // The lower threshold shows (peaks overshoot it while the inlet's closing ramp runs).
    assert!(max_a - atm > 75e3, "{max_a}");
    assert!(max_b < max_a - 10e3, "{max_b} vs {max_a}");
    // And each equals a lone run of the stepping API with its own parameters.
    let sys = airloop_config::parse(text(), "t").unwrap();
    let opts = Options {
        duration_s: 10.0,
        record_hz: None,
        keep_cycle_times: false,
        ..sys.simulation.clone()
    };
    for (fmu, p) in [(&a, sys.controller.thresholds.p_high_pa), (&b, atm + 40e3)] {
        let th = airloop_control::Thresholds {
            p_high_pa: p,
            ..sys.controller.thresholds
        };
        let mut ctl = sys.controller_for(sys.controller.mechanism, &th).unwrap();
        let mut cs = Cosim::with_controller(&sys.network, &mut ctl, &opts).unwrap();
        for i in 1..=10_000 {
            cs.step_to(i as f64 * 1e-3).unwrap();
        }
        assert_eq!(fmu.real(p_c1), cs.pressures()[1]);
        let mut n = 0i32;
        assert_eq!(unsafe { fmi2GetInteger(fmu.c, &cycles, 1, &mut n) }, fmi2OK);
        assert!(n > 5);
        assert_eq!(n as u64, cs.cycles());
    }
}

#[test]
fn bad_calls_return_fmi2error_with_a_message() {
    let plant = Settings { with_controller: false };
    let fmu = Fmu::new("bad", plant);
    // Stepping before initialization.
    assert_eq!(fmu.step(0.0, 1e-3), fmi2Error);
    assert!(
        last_error().contains("fmi2DoStep in state Instantiated"),
        "{}",
        last_error()
    );
    fmu.init(1.0);
    assert_eq!(fmu.step(0.5, 1e-3), fmi2Error);
    assert!(last_error().contains("currentCommunicationPoint"), "{}", last_error());
    assert_eq!(fmu.step(0.0, f64::NAN), fmi2Error);
    assert_eq!(fmu.step(0.0, 2.0), fmi2Error);
    assert!(last_error().contains("stop time"), "{}", last_error());
    assert_eq!(fmu.set_bool(999, true), fmi2Error);
    assert!(last_error().contains("value reference 999"), "{}", last_error());
    // An output is not an input; a Real is not a Boolean.
    assert_eq!(fmu.set_bool(vr(plant, "p.c1"), true), fmi2Error);
    let x = 1.0;
    let r = vr(plant, "p.c1");
    assert_eq!(unsafe { fmi2SetReal(fmu.c, &r, 1, &x) }, fmi2Error);
    assert_eq!(unsafe { fmi2GetReal(fmu.c, &r, 1, std::ptr::null_mut()) }, fmi2Error);
    assert_eq!(unsafe { fmi2GetFMUstate(fmu.c, std::ptr::null_mut()) }, fmi2Error);
    assert_eq!(unsafe { fmi2DoStep(std::ptr::null_mut(), 0.0, 1e-3, 0) }, fmi2Error);
    // Still usable after all of that.
    assert_eq!(fmu.step(0.0, 0.5), fmi2OK);
    let mut t = 0.0;
    assert_eq!(unsafe { fmi2GetRealStatus(fmu.c, 2, &mut t) }, fmi2OK);
    assert_eq!(t, 0.5);
    // Reset: back to the start values, and the same run again.
    assert_eq!(fmu.set_bool(vr(plant, "pump.on"), true), fmi2OK);
    assert_eq!(fmu.step(0.5, 0.5), fmi2OK);
    let p1 = fmu.real(vr(plant, "p.tank"));
    assert_eq!(unsafe { fmi2Reset(fmu.c) }, fmi2OK);
    fmu.init(1.0);
    assert_eq!(fmu.step(0.0, 0.5), fmi2OK);
    assert_eq!(fmu.set_bool(vr(plant, "pump.on"), true), fmi2OK);
    assert_eq!(fmu.step(0.5, 0.5), fmi2OK);
    assert_eq!(fmu.real(vr(plant, "p.tank")), p1);
}

#[test]
fn instantiation_checks_type_guid_and_resources() {
    let plant = Settings { with_controller: false };
    let (dir, guid) = resources("inst", plant);
    let cb = callbacks();
    let n = c"x";
    let uri = CString::new(format!("file://{}", dir.display())).unwrap();
    let g = CString::new(guid).unwrap();
    let bad_guid = c"{00000000-0000-0000-0000-000000000000}";
    let none = CString::new(format!("file://{}/nowhere", dir.display())).unwrap();
    unsafe {
        assert!(fmi2Instantiate(n.as_ptr(), 0, g.as_ptr(), uri.as_ptr(), &cb, 0, 0).is_null());
        assert!(last_error().contains("co-simulation only"));
        assert!(fmi2Instantiate(n.as_ptr(), 1, bad_guid.as_ptr(), uri.as_ptr(), &cb, 0, 0).is_null());
        assert!(last_error().contains("does not match"), "{}", last_error());
        assert!(fmi2Instantiate(n.as_ptr(), 1, g.as_ptr(), none.as_ptr(), &cb, 0, 0).is_null());
        assert!(last_error().contains("cannot read"), "{}", last_error());
        assert!(fmi2Instantiate(n.as_ptr(), 1, std::ptr::null(), uri.as_ptr(), &cb, 0, 0).is_null());
        let ok = fmi2Instantiate(n.as_ptr(), 1, g.as_ptr(), uri.as_ptr(), &cb, 0, 0);
        assert!(!ok.is_null());
        fmi2FreeInstance(ok);
        let v: *const c_char = fmi2GetVersion();
        assert_eq!(CStr::from_ptr(v).to_str().unwrap(), "2.0");
    }
}

#[test]
fn working_point_parameters_are_tunable_between_steps() {
    let ctl = Settings { with_controller: true };
    let fmu = Fmu::new("tune", ctl);
    fmu.init(12.0);
    let (p_high, p_low, mech, p_c1) = (
        vr(ctl, "p_high"),
        vr(ctl, "p_low"),
        vr(ctl, "mechanism"),
        vr(ctl, "p.c1"),
    );
    let sys = airloop_config::parse(text(), "t").unwrap();
    let opts = Options {
        duration_s: 12.0,
        record_hz: None,
        keep_cycle_times: false,
        ..sys.simulation.clone()
    };
    let th = sys.controller.thresholds;
    let mut ctl0 = sys.controller_for(sys.controller.mechanism, &th).unwrap();
    let mut cs = Cosim::with_controller(&sys.network, &mut ctl0, &opts).unwrap();
    let lower = th.with_gauge_pa(50e3, 10e3, th.dp_recirc_pa);
    for i in 0..12_000 {
        let t = i as f64 * 1e-3;
        if i == 4000 {
            // Both thresholds down in one call: checked together.
            let (vrs, xs) = ([p_high, p_low], [lower.p_high_pa, lower.p_low_pa]);
            assert_eq!(
                unsafe { fmi2SetReal(fmu.c, vrs.as_ptr(), 2, xs.as_ptr()) },
                fmi2OK,
                "{}",
                last_error_of("tune")
            );
            cs.set_working_point(sys.controller.mechanism, &sys.layout, &lower)
                .unwrap();
            assert_eq!(fmu.real(p_high), lower.p_high_pa);
        }
        if i == 6000 {
            // p_high below p_low: refused, logged, nothing changes.
            let bad = lower.p_low_pa - 1e3;
            assert_eq!(unsafe { fmi2SetReal(fmu.c, &p_high, 1, &bad) }, fmi2Error);
            assert!(last_error_of("tune").contains("p_low"), "{}", last_error_of("tune"));
            assert_eq!(fmu.real(p_high), lower.p_high_pa);
            let nan = f64::NAN;
            assert_eq!(unsafe { fmi2SetReal(fmu.c, &p_low, 1, &nan) }, fmi2Error);
            assert!(
                last_error_of("tune").contains("p_low = NaN"),
                "{}",
                last_error_of("tune")
            );
            let bogus = c"bellows";
            assert_eq!(unsafe { fmi2SetString(fmu.c, &mech, 1, &bogus.as_ptr()) }, fmi2Error);
            assert!(
                last_error_of("tune").contains("unknown mechanism"),
                "{}",
                last_error_of("tune")
            );
        }
        if i == 8000 {
            let iear = c"iear";
            assert_eq!(
                unsafe { fmi2SetString(fmu.c, &mech, 1, &iear.as_ptr()) },
                fmi2OK,
                "{}",
                last_error_of("tune")
            );
            cs.set_working_point(airloop_control::Mechanism::Iear, &sys.layout, &lower)
                .unwrap();
        }
        assert_eq!(fmu.step(t, 1e-3), fmi2OK, "{}", last_error_of("tune"));
        cs.step_to(t + 1e-3).unwrap();
    }
    // The FMU applied each change where the stepping API did: the same numbers to the bit.
    assert_eq!(fmu.real(p_c1), cs.pressures()[1]);
    // fmi2Reset goes back to the start values and the controller as exported.
    assert_eq!(unsafe { fmi2Reset(fmu.c) }, fmi2OK);
    assert_eq!(fmu.real(p_high), th.p_high_pa);
    fmu.init(12.0);
    let mut ctl1 = sys.controller_for(sys.controller.mechanism, &th).unwrap();
    let mut fresh = Cosim::with_controller(&sys.network, &mut ctl1, &opts).unwrap();
    for i in 0..3000 {
        assert_eq!(fmu.step(i as f64 * 1e-3, 1e-3), fmi2OK);
        fresh.step_to((i + 1) as f64 * 1e-3).unwrap();
    }
    assert_eq!(fmu.real(p_c1), fresh.pressures()[1]);
}

#[test]
fn an_experiment_without_stop_time_runs() {
    // No stopTime: the FMU runs as long as the engine's bound on controller samples allows
    // (1e9 at 1 kHz: 11.6 days), in both modes; a "no stop" beyond it failed initialization.
    for with_controller in [true, false] {
        let settings = Settings { with_controller };
        let name = format!("nostop{with_controller}");
        let fmu = Fmu::new(&name, settings);
        unsafe {
            assert_eq!(fmi2SetupExperiment(fmu.c, 0, 0.0, 0.0, 0, 0.0), fmi2OK);
            assert_eq!(fmi2EnterInitializationMode(fmu.c), fmi2OK);
            assert_eq!(fmi2ExitInitializationMode(fmu.c), fmi2OK, "{}", last_error_of(&name));
        }
        assert_eq!(fmu.step(0.0, 1.0), fmi2OK, "{}", last_error_of(&name));
        assert_eq!(fmu.step(1.0, 2e6), fmi2Error);
        assert!(last_error_of(&name).contains("stop time"), "{}", last_error_of(&name));
    }
}
