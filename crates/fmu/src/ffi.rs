//! The FMI 2.0 co-simulation C API (FMI 2.0.4 §2.1, §4.2).
//!
//! Every function catches panics (none may unwind into the importer: it is C), checks its
//! pointers, and answers a bad call with `fmi2Error` and a message through the importer's
//! logger. Functions this FMU does not offer (FMU state, derivatives, asynchronous steps; their
//! capability flags are false in the model description) return `fmi2Error` the same way.
#![allow(non_snake_case, clippy::missing_safety_doc)]

use std::ffi::{CStr, CString, c_char};
use std::panic::{AssertUnwindSafe, catch_unwind};

use crate::fmi2::*;
use crate::instance::{Instance, Res, StepOutcome, resource_dir};

/// What an `fmi2Component` points to.
struct Component {
    inst: Instance,
    logger: fmi2CallbackLogger,
    env: fmi2ComponentEnvironment,
    name: CString,
}

impl Component {
    fn log(&self, status: fmi2Status, category: &str, message: &str) {
        let debug = status == fmi2OK;
        if debug && !self.inst.logging_on {
            return;
        }
        log_to(self.logger, self.env, &self.name, status, category, message);
    }
}

fn log_to(
    logger: fmi2CallbackLogger,
    env: fmi2ComponentEnvironment,
    name: &CStr,
    status: fmi2Status,
    category: &str,
    message: &str,
) {
    let Some(f) = logger else { return };
    // The logger reads the message as a printf format.
    let msg = CString::new(message.replace('%', "%%").replace('\0', " ")).unwrap_or_default();
    let cat = CString::new(category).unwrap_or_default();
    // SAFETY: a logger from the importer's callbacks, called with valid C strings and no
    // variadic arguments (the message has no conversions left).
    unsafe { f(env, name.as_ptr(), status, cat.as_ptr(), msg.as_ptr()) };
}

/// Runs `f` on the instance behind `c`: `fmi2Error` (logged) on `Err`, `fmi2Fatal` on a panic.
fn with(c: fmi2Component, what: &str, f: impl FnOnce(&mut Instance) -> Res<fmi2Status>) -> fmi2Status {
    if c.is_null() {
        return fmi2Error;
    }
    let comp = c as *mut Component;
    let r = catch_unwind(AssertUnwindSafe(|| {
        // SAFETY: `c` came from `fmi2Instantiate` and was not freed (FMI 2.0 §2.1.5 obliges
        // the importer); one call at a time per instance.
        let comp = unsafe { &mut *comp };
        comp.log(fmi2OK, "logAll", what);
        match f(&mut comp.inst) {
            Ok(s) => s,
            Err(m) => {
                comp.log(fmi2Error, "logStatusError", &format!("{what}: {m}"));
                fmi2Error
            }
        }
    }));
    r.unwrap_or_else(|_| {
        // SAFETY: as above; the panic left the instance unusable, not the component's fields.
        let comp = unsafe { &*comp };
        log_to(
            comp.logger,
            comp.env,
            &comp.name,
            fmi2Fatal,
            "logStatusError",
            &format!("{what}: internal error (a panic); free this instance"),
        );
        fmi2Fatal
    })
}

fn ok(r: Res<()>) -> Res<fmi2Status> {
    r.map(|()| fmi2OK)
}

unsafe fn string<'a>(s: fmi2String, what: &str) -> Res<&'a str> {
    if s.is_null() {
        return Err(format!("{what} is NULL"));
    }
    // SAFETY: a NUL-terminated string from the importer.
    unsafe { CStr::from_ptr(s) }
        .to_str()
        .map_err(|_| format!("{what} is not UTF-8"))
}

unsafe fn slice<'a, T>(p: *const T, n: usize, what: &str) -> Res<&'a [T]> {
    if n == 0 {
        return Ok(&[]);
    }
    if p.is_null() {
        return Err(format!("{what} is NULL with {n} elements"));
    }
    // SAFETY: the importer passes `n` elements at `p`.
    Ok(unsafe { std::slice::from_raw_parts(p, n) })
}

unsafe fn slice_mut<'a, T>(p: *mut T, n: usize, what: &str) -> Res<&'a mut [T]> {
    if n == 0 {
        return Ok(&mut []);
    }
    if p.is_null() {
        return Err(format!("{what} is NULL with {n} elements"));
    }
    // SAFETY: the importer passes room for `n` elements at `p`.
    Ok(unsafe { std::slice::from_raw_parts_mut(p, n) })
}

#[unsafe(no_mangle)]
pub extern "C" fn fmi2GetTypesPlatform() -> *const c_char {
    c"default".as_ptr()
}

#[unsafe(no_mangle)]
pub extern "C" fn fmi2GetVersion() -> *const c_char {
    c"2.0".as_ptr()
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2Instantiate(
    instance_name: fmi2String,
    fmu_type: fmi2Type,
    guid: fmi2String,
    resource_location: fmi2String,
    functions: *const fmi2CallbackFunctions,
    _visible: fmi2Boolean,
    logging_on: fmi2Boolean,
) -> fmi2Component {
    let r = catch_unwind(AssertUnwindSafe(|| {
        // SAFETY: a callbacks struct from the importer, or NULL.
        let (logger, env) = match unsafe { functions.as_ref() } {
            Some(f) => (f.logger, f.componentEnvironment),
            None => (None, std::ptr::null_mut()),
        };
        // SAFETY: C strings from the importer, or NULL.
        let name = unsafe { string(instance_name, "instanceName") }.unwrap_or("airloop");
        let cname = CString::new(name).unwrap_or_default();
        let fail = |m: String| {
            log_to(
                logger,
                env,
                &cname,
                fmi2Error,
                "logStatusError",
                &format!("fmi2Instantiate: {m}"),
            );
            std::ptr::null_mut()
        };
        if fmu_type != fmi2CoSimulation {
            return fail(format!(
                "fmuType = {fmu_type}: this FMU is for co-simulation only (fmi2CoSimulation = 1)"
            ));
        }
        let made = (|| {
            // SAFETY: as above.
            let guid = unsafe { string(guid, "fmuGUID") }?;
            let loc = unsafe { string(resource_location, "fmuResourceLocation") }?;
            let dir = resource_dir(loc)?;
            Instance::new(name, guid, &dir, logging_on != fmi2False)
        })();
        match made {
            Ok(inst) => Box::into_raw(Box::new(Component {
                inst,
                logger,
                env,
                name: cname.clone(),
            })) as fmi2Component,
            Err(m) => fail(m),
        }
    }));
    r.unwrap_or(std::ptr::null_mut())
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2FreeInstance(c: fmi2Component) {
    if c.is_null() {
        return;
    }
    let _ = catch_unwind(|| {
        // SAFETY: from `fmi2Instantiate`, freed once (FMI 2.0 §2.1.5).
        drop(unsafe { Box::from_raw(c as *mut Component) });
    });
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2SetDebugLogging(
    c: fmi2Component,
    logging_on: fmi2Boolean,
    _n_categories: usize,
    _categories: *const fmi2String,
) -> fmi2Status {
    with(c, "fmi2SetDebugLogging", |i| {
        i.logging_on = logging_on != fmi2False;
        Ok(fmi2OK)
    })
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2SetupExperiment(
    c: fmi2Component,
    tolerance_defined: fmi2Boolean,
    tolerance: fmi2Real,
    start_time: fmi2Real,
    stop_time_defined: fmi2Boolean,
    stop_time: fmi2Real,
) -> fmi2Status {
    with(c, "fmi2SetupExperiment", |i| {
        ok(i.setup(
            (tolerance_defined != fmi2False).then_some(tolerance),
            start_time,
            (stop_time_defined != fmi2False).then_some(stop_time),
        ))
    })
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2EnterInitializationMode(c: fmi2Component) -> fmi2Status {
    with(c, "fmi2EnterInitializationMode", |i| ok(i.enter_initialization()))
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2ExitInitializationMode(c: fmi2Component) -> fmi2Status {
    with(c, "fmi2ExitInitializationMode", |i| ok(i.exit_initialization()))
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2Terminate(c: fmi2Component) -> fmi2Status {
    with(c, "fmi2Terminate", |i| ok(i.terminate()))
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2Reset(c: fmi2Component) -> fmi2Status {
    with(c, "fmi2Reset", |i| ok(i.reset()))
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetReal(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    n: usize,
    value: *mut fmi2Real,
) -> fmi2Status {
    with(c, "fmi2GetReal", |i| {
        // SAFETY: arrays of `n` elements from the importer.
        let (vr, out) = unsafe { (slice(vr, n, "vr")?, slice_mut(value, n, "value")?) };
        for (r, o) in vr.iter().zip(out) {
            *o = i.get_real(*r)?;
        }
        Ok(fmi2OK)
    })
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetInteger(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    n: usize,
    value: *mut fmi2Integer,
) -> fmi2Status {
    with(c, "fmi2GetInteger", |i| {
        // SAFETY: arrays of `n` elements from the importer.
        let (vr, out) = unsafe { (slice(vr, n, "vr")?, slice_mut(value, n, "value")?) };
        for (r, o) in vr.iter().zip(out) {
            *o = i.get_integer(*r)?;
        }
        Ok(fmi2OK)
    })
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetBoolean(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    n: usize,
    value: *mut fmi2Boolean,
) -> fmi2Status {
    with(c, "fmi2GetBoolean", |i| {
        // SAFETY: arrays of `n` elements from the importer.
        let (vr, out) = unsafe { (slice(vr, n, "vr")?, slice_mut(value, n, "value")?) };
        for (r, o) in vr.iter().zip(out) {
            *o = if i.get_boolean(*r)? { fmi2True } else { fmi2False };
        }
        Ok(fmi2OK)
    })
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetString(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    n: usize,
    value: *mut fmi2String,
) -> fmi2Status {
    with(c, "fmi2GetString", |i| {
        // SAFETY: arrays of `n` elements from the importer.
        let (vr, out) = unsafe { (slice(vr, n, "vr")?, slice_mut(value, n, "value")?) };
        i.begin_get_strings();
        for (r, o) in vr.iter().zip(out) {
            *o = i.get_string(*r)?;
        }
        Ok(fmi2OK)
    })
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2SetReal(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    n: usize,
    value: *const fmi2Real,
) -> fmi2Status {
    with(c, "fmi2SetReal", |i| {
        // SAFETY: arrays of `n` elements from the importer.
        let (vr, v) = unsafe { (slice(vr, n, "vr")?, slice(value, n, "value")?) };
        ok(i.set_reals(vr, v))
    })
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2SetInteger(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    n: usize,
    value: *const fmi2Integer,
) -> fmi2Status {
    with(c, "fmi2SetInteger", |i| {
        // SAFETY: arrays of `n` elements from the importer.
        let (vr, v) = unsafe { (slice(vr, n, "vr")?, slice(value, n, "value")?) };
        for (r, x) in vr.iter().zip(v) {
            i.set_integer(*r, *x)?;
        }
        Ok(fmi2OK)
    })
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2SetBoolean(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    n: usize,
    value: *const fmi2Boolean,
) -> fmi2Status {
    with(c, "fmi2SetBoolean", |i| {
        // SAFETY: arrays of `n` elements from the importer.
        let (vr, v) = unsafe { (slice(vr, n, "vr")?, slice(value, n, "value")?) };
        for (r, x) in vr.iter().zip(v) {
            i.set_boolean(*r, *x != fmi2False)?;
        }
        Ok(fmi2OK)
    })
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2SetString(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    n: usize,
    value: *const fmi2String,
) -> fmi2Status {
    with(c, "fmi2SetString", |i| {
        // SAFETY: arrays of `n` elements from the importer.
        let (vr, v) = unsafe { (slice(vr, n, "vr")?, slice(value, n, "value")?) };
        for (r, s) in vr.iter().zip(v) {
            // SAFETY: C strings from the importer.
            let s = unsafe { string(*s, "value")? };
            i.set_string(*r, s)?;
        }
        Ok(fmi2OK)
    })
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2DoStep(
    c: fmi2Component,
    current: fmi2Real,
    h: fmi2Real,
    _no_set_prior: fmi2Boolean,
) -> fmi2Status {
    let mut stall = None;
    let s = with(c, "fmi2DoStep", |i| match i.do_step(current, h)? {
        StepOutcome::Done => Ok(fmi2OK),
        StepOutcome::Stalled(m) => {
            stall = Some(m);
            Ok(fmi2Discard)
        }
    });
    if let Some(m) = stall {
        // SAFETY: `with` checked `c`; the call is over.
        let comp = unsafe { &*(c as *const Component) };
        comp.log(fmi2Discard, "logStatusDiscard", &m);
    }
    s
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2CancelStep(c: fmi2Component) -> fmi2Status {
    with(c, "fmi2CancelStep", |_| {
        Err("steps are synchronous: there is nothing to cancel".into())
    })
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetStatus(c: fmi2Component, kind: fmi2StatusKind, _v: *mut fmi2Status) -> fmi2Status {
    with(c, "fmi2GetStatus", |_| {
        Err(format!(
            "status kind {kind}: steps are synchronous, there is no pending status"
        ))
    })
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetRealStatus(c: fmi2Component, kind: fmi2StatusKind, v: *mut fmi2Real) -> fmi2Status {
    with(c, "fmi2GetRealStatus", |i| {
        if kind != fmi2LastSuccessfulTime {
            return Err(format!(
                "status kind {kind}: only fmi2LastSuccessfulTime (2) is a Real status"
            ));
        }
        // SAFETY: one element from the importer.
        let out = unsafe { slice_mut(v, 1, "value")? };
        out[0] = i.time();
        Ok(fmi2OK)
    })
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetIntegerStatus(
    c: fmi2Component,
    kind: fmi2StatusKind,
    _v: *mut fmi2Integer,
) -> fmi2Status {
    with(c, "fmi2GetIntegerStatus", |_| {
        Err(format!("status kind {kind}: there is no Integer status"))
    })
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetBooleanStatus(
    c: fmi2Component,
    kind: fmi2StatusKind,
    v: *mut fmi2Boolean,
) -> fmi2Status {
    with(c, "fmi2GetBooleanStatus", |i| {
        if kind != fmi2Terminated {
            return Err(format!(
                "status kind {kind}: only fmi2Terminated (3) is a Boolean status"
            ));
        }
        // SAFETY: one element from the importer.
        let out = unsafe { slice_mut(v, 1, "value")? };
        out[0] = if i.stalled() { fmi2True } else { fmi2False };
        Ok(fmi2OK)
    })
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetStringStatus(
    c: fmi2Component,
    kind: fmi2StatusKind,
    _v: *mut fmi2String,
) -> fmi2Status {
    with(c, "fmi2GetStringStatus", |_| {
        Err(format!("status kind {kind}: there is no String status"))
    })
}

const NO_STATE: &str = "FMU states are not offered (canGetAndSetFMUstate = false)";

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetFMUstate(c: fmi2Component, _s: *mut fmi2FMUstate) -> fmi2Status {
    with(c, "fmi2GetFMUstate", |_| Err(NO_STATE.into()))
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2SetFMUstate(c: fmi2Component, _s: fmi2FMUstate) -> fmi2Status {
    with(c, "fmi2SetFMUstate", |_| Err(NO_STATE.into()))
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2FreeFMUstate(c: fmi2Component, _s: *mut fmi2FMUstate) -> fmi2Status {
    with(c, "fmi2FreeFMUstate", |_| Err(NO_STATE.into()))
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2SerializedFMUstateSize(c: fmi2Component, _s: fmi2FMUstate, _n: *mut usize) -> fmi2Status {
    with(c, "fmi2SerializedFMUstateSize", |_| Err(NO_STATE.into()))
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2SerializeFMUstate(
    c: fmi2Component,
    _s: fmi2FMUstate,
    _b: *mut fmi2Byte,
    _n: usize,
) -> fmi2Status {
    with(c, "fmi2SerializeFMUstate", |_| Err(NO_STATE.into()))
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2DeSerializeFMUstate(
    c: fmi2Component,
    _b: *const fmi2Byte,
    _n: usize,
    _s: *mut fmi2FMUstate,
) -> fmi2Status {
    with(c, "fmi2DeSerializeFMUstate", |_| Err(NO_STATE.into()))
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetDirectionalDerivative(
    c: fmi2Component,
    _u: *const fmi2ValueReference,
    _nu: usize,
    _z: *const fmi2ValueReference,
    _nz: usize,
    _dv: *const fmi2Real,
    _dz: *mut fmi2Real,
) -> fmi2Status {
    with(c, "fmi2GetDirectionalDerivative", |_| {
        Err("directional derivatives are not offered (providesDirectionalDerivative = false)".into())
    })
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2SetRealInputDerivatives(
    c: fmi2Component,
    _vr: *const fmi2ValueReference,
    _n: usize,
    _order: *const fmi2Integer,
    _v: *const fmi2Real,
) -> fmi2Status {
    with(c, "fmi2SetRealInputDerivatives", |_| {
        Err("the FMU has no Real inputs and does not interpolate inputs (canInterpolateInputs = false)".into())
    })
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetRealOutputDerivatives(
    c: fmi2Component,
    _vr: *const fmi2ValueReference,
    _n: usize,
    _order: *const fmi2Integer,
    _v: *mut fmi2Real,
) -> fmi2Status {
    with(c, "fmi2GetRealOutputDerivatives", |_| {
        Err("output derivatives are not offered (maxOutputDerivativeOrder = 0)".into())
    })
}
