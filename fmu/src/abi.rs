//! The FMI 2.0 co-simulation C interface: every `fmi2…` function of the common and the
//! co-simulation API, exported unprefixed (`#[no_mangle] extern "C"`), as an FMU binary must.
//!
//! Every entry point runs its body under [`std::panic::catch_unwind`]: no panic crosses the
//! boundary; a failure is logged through the host's logger (category `logStatusError`) and
//! returns `fmi2Error`. Functions this library does not support (FMU state, directional
//! derivatives, input/output derivatives, asynchronous steps) return `fmi2Error` and log why;
//! `modelDescription.xml` declares the matching capability flags false.
//!
//! # Safety
//!
//! These are called by the host with the pointers the standard defines: `c` is a pointer
//! this library returned from `fmi2Instantiate` and not yet freed (a null one is refused);
//! arrays hold at least the count given; strings are NUL-terminated. A caller that breaks
//! those rules has undefined behaviour, as with any C library.

#![allow(non_snake_case, clippy::missing_safety_doc)]

use crate::fmi2::*;
use crate::instance::{HostLogger, Instance, State};
use crate::model;
use std::ffi::{CStr, CString};
use std::os::raw::c_char;
use std::panic::{catch_unwind, AssertUnwindSafe};

/// The text of a caught panic.
fn panic_text(p: Box<dyn std::any::Any + Send>) -> String {
    if let Some(s) = p.downcast_ref::<&str>() {
        (*s).to_string()
    } else if let Some(s) = p.downcast_ref::<String>() {
        s.clone()
    } else {
        "a panic without a message".into()
    }
}

/// Runs `body` on the instance `c` under `catch_unwind`: `Ok(status)` is returned as it is;
/// `Err(message)` is logged and gives fmi2Error; a panic is logged, puts the instance in the
/// error state and gives fmi2Error.
pub unsafe fn guarded(
    c: Fmi2Component,
    function: &str,
    body: impl FnOnce(&mut Instance) -> Result<Fmi2Status, String>,
) -> Fmi2Status {
    if c.is_null() {
        return FMI2_ERROR;
    }
    // SAFETY: a non-null `c` is an instance this library created (module docs).
    let inst = unsafe { &mut *(c as *mut Instance) };
    let result = catch_unwind(AssertUnwindSafe(|| body(&mut *inst)));
    match result {
        Ok(Ok(status)) => status,
        Ok(Err(message)) => {
            inst.log_error(&format!("{function}: {message}"));
            FMI2_ERROR
        }
        Err(p) => {
            inst.state = State::Error;
            inst.log_error(&format!("{function}: internal error (panic caught): {}", panic_text(p)));
            FMI2_ERROR
        }
    }
}

/// A host's array as a slice (empty for n = 0; an error for a null pointer with n > 0).
unsafe fn slice<'a, T>(p: *const T, n: usize, what: &str) -> Result<&'a [T], String> {
    if n == 0 {
        Ok(&[])
    } else if p.is_null() {
        Err(format!("{what} is a null pointer for {n} values"))
    } else {
        // SAFETY: the host passes at least `n` values (module docs).
        Ok(unsafe { std::slice::from_raw_parts(p, n) })
    }
}

/// A host's output array as a mutable slice.
unsafe fn slice_mut<'a, T>(p: *mut T, n: usize, what: &str) -> Result<&'a mut [T], String> {
    if n == 0 {
        Ok(&mut [])
    } else if p.is_null() {
        Err(format!("{what} is a null pointer for {n} values"))
    } else {
        // SAFETY: as above, for an array the host owns and lets us write.
        Ok(unsafe { std::slice::from_raw_parts_mut(p, n) })
    }
}

/// A host's string (None for a null pointer).
unsafe fn text(p: Fmi2String) -> Option<String> {
    if p.is_null() {
        None
    } else {
        // SAFETY: NUL-terminated (module docs).
        Some(unsafe { CStr::from_ptr(p) }.to_string_lossy().into_owned())
    }
}

/// Returns "default" (the standard's platform types).
#[no_mangle]
pub extern "C" fn fmi2GetTypesPlatform() -> *const c_char {
    c"default".as_ptr()
}

/// Returns "2.0".
#[no_mangle]
pub extern "C" fn fmi2GetVersion() -> *const c_char {
    c"2.0".as_ptr()
}

/// Switches debug logging (`logEvents`) on or off; the categories are accepted if known.
#[no_mangle]
pub unsafe extern "C" fn fmi2SetDebugLogging(
    c: Fmi2Component,
    logging_on: Fmi2Boolean,
    n_categories: usize,
    categories: *const Fmi2String,
) -> Fmi2Status {
    unsafe {
        guarded(c, "fmi2SetDebugLogging", |inst| {
            for &cat in slice(categories, n_categories, "categories")? {
                let name = text(cat).ok_or("a null category")?;
                if !crate::instance::LOG_CATEGORIES.iter().any(|(n, _)| *n == name) {
                    return Err(format!("unknown log category {name:?}"));
                }
            }
            inst.logging_on = logging_on != FMI2_FALSE;
            Ok(FMI2_OK)
        })
    }
}

/// Creates an instance of the model whose GUID is `fmu_guid` (co-simulation only); null on
/// failure, with the reason sent to the host's logger.
#[no_mangle]
pub unsafe extern "C" fn fmi2Instantiate(
    instance_name: Fmi2String,
    fmu_type: Fmi2Type,
    fmu_guid: Fmi2String,
    _fmu_resource_location: Fmi2String,
    functions: *const Fmi2CallbackFunctions,
    _visible: Fmi2Boolean,
    logging_on: Fmi2Boolean,
) -> Fmi2Component {
    let r = catch_unwind(|| {
        // SAFETY: a non-null `functions` points to the host's callback structure.
        let logger = match unsafe { functions.as_ref() } {
            Some(f) => HostLogger {
                callback: f.logger,
                environment: f.component_environment,
            },
            None => HostLogger::none(),
        };
        let name = unsafe { text(instance_name) }.unwrap_or_else(|| "brakeblend".into());
        let cname = CString::new(name.clone()).unwrap_or_default();
        let fail = |message: String| {
            logger.log(
                &cname,
                FMI2_ERROR,
                "logStatusError",
                &format!("fmi2Instantiate: {message}"),
            );
            std::ptr::null_mut()
        };
        if fmu_type != FMI2_CO_SIMULATION {
            return fail(format!(
                "fmuType {fmu_type}: these FMUs are co-simulation only (fmi2CoSimulation = {FMI2_CO_SIMULATION})"
            ));
        }
        let Some(guid) = (unsafe { text(fmu_guid) }) else {
            return fail("fmuGUID is a null pointer".into());
        };
        let Some(m) = model::all().into_iter().find(|m| m.guid() == guid) else {
            let known: Vec<String> = model::all()
                .iter()
                .map(|m| format!("{} {}", m.identifier, m.guid()))
                .collect();
            return fail(format!(
                "GUID {guid} is none of this binary's models ({}): modelDescription.xml and the binary come from different builds",
                known.join(", ")
            ));
        };
        let inst = Box::new(Instance::new(m, &name, logger, logging_on != FMI2_FALSE));
        inst.log_event(&format!("instantiated {} ({})", m.identifier, m.guid()));
        Box::into_raw(inst) as Fmi2Component
    });
    r.unwrap_or(std::ptr::null_mut())
}

/// Frees an instance (a null pointer is ignored).
#[no_mangle]
pub unsafe extern "C" fn fmi2FreeInstance(c: Fmi2Component) {
    if c.is_null() {
        return;
    }
    let _ = catch_unwind(|| {
        // SAFETY: `c` came from Box::into_raw in fmi2Instantiate and is freed once.
        drop(unsafe { Box::from_raw(c as *mut Instance) });
    });
}

/// Records the start time.
#[no_mangle]
pub unsafe extern "C" fn fmi2SetupExperiment(
    c: Fmi2Component,
    _tolerance_defined: Fmi2Boolean,
    _tolerance: Fmi2Real,
    start_time: Fmi2Real,
    _stop_time_defined: Fmi2Boolean,
    _stop_time: Fmi2Real,
) -> Fmi2Status {
    unsafe {
        guarded(c, "fmi2SetupExperiment", |i| {
            i.setup_experiment(start_time).map(|_| FMI2_OK)
        })
    }
}

/// Enters initialisation mode.
#[no_mangle]
pub unsafe extern "C" fn fmi2EnterInitializationMode(c: Fmi2Component) -> Fmi2Status {
    unsafe {
        guarded(c, "fmi2EnterInitializationMode", |i| {
            i.enter_initialization_mode().map(|_| FMI2_OK)
        })
    }
}

/// Builds the model from its parameters; fmi2Error (logged) for a bad parameter.
#[no_mangle]
pub unsafe extern "C" fn fmi2ExitInitializationMode(c: Fmi2Component) -> Fmi2Status {
    unsafe {
        guarded(c, "fmi2ExitInitializationMode", |i| {
            i.exit_initialization_mode().map(|_| FMI2_OK)
        })
    }
}

/// Ends the simulation.
#[no_mangle]
pub unsafe extern "C" fn fmi2Terminate(c: Fmi2Component) -> Fmi2Status {
    unsafe { guarded(c, "fmi2Terminate", |i| i.terminate().map(|_| FMI2_OK)) }
}

/// Back to the state after fmi2Instantiate, every value at its start.
#[no_mangle]
pub unsafe extern "C" fn fmi2Reset(c: Fmi2Component) -> Fmi2Status {
    unsafe {
        guarded(c, "fmi2Reset", |i| {
            i.reset();
            Ok(FMI2_OK)
        })
    }
}

macro_rules! getter {
    ($fname:ident, $ty:ty, $get:ident, $conv:expr) => {
        /// Reads values by value reference (fmi2Error for an unknown one or one of another type).
        #[no_mangle]
        pub unsafe extern "C" fn $fname(
            c: Fmi2Component,
            vr: *const Fmi2ValueReference,
            nvr: usize,
            value: *mut $ty,
        ) -> Fmi2Status {
            unsafe {
                guarded(c, stringify!($fname), |i| {
                    let vrs = slice(vr, nvr, "vr")?;
                    let out = slice_mut(value, nvr, "value")?;
                    for (o, &r) in out.iter_mut().zip(vrs) {
                        *o = $conv(i.$get(r)?);
                    }
                    Ok(FMI2_OK)
                })
            }
        }
    };
}

macro_rules! setter {
    ($fname:ident, $ty:ty, $set:ident, $conv:expr) => {
        /// Sets values by value reference (fmi2Error for an output, an unknown reference, one of
        /// another type, or a fixed parameter after initialisation).
        #[no_mangle]
        pub unsafe extern "C" fn $fname(
            c: Fmi2Component,
            vr: *const Fmi2ValueReference,
            nvr: usize,
            value: *const $ty,
        ) -> Fmi2Status {
            unsafe {
                guarded(c, stringify!($fname), |i| {
                    let vrs = slice(vr, nvr, "vr")?;
                    let vals = slice(value, nvr, "value")?;
                    for (&r, &x) in vrs.iter().zip(vals) {
                        i.$set(r, $conv(x)?)?;
                    }
                    Ok(FMI2_OK)
                })
            }
        }
    };
}

getter!(fmi2GetReal, Fmi2Real, get_real, |x: f64| x);
getter!(fmi2GetInteger, Fmi2Integer, get_integer, |x: i32| x);
getter!(fmi2GetBoolean, Fmi2Boolean, get_boolean, |x: bool| if x {
    FMI2_TRUE
} else {
    FMI2_FALSE
});
setter!(fmi2SetReal, Fmi2Real, set_real, |x: f64| Ok::<f64, String>(x));
setter!(fmi2SetInteger, Fmi2Integer, set_integer, |x: i32| Ok::<i32, String>(x));
setter!(fmi2SetBoolean, Fmi2Boolean, set_boolean, |x: Fmi2Boolean| Ok::<
    bool,
    String,
>(
    x != FMI2_FALSE
));
setter!(fmi2SetString, Fmi2String, set_string, |p: Fmi2String| owned(p));

/// A host's string, copied (an error for a null pointer).
unsafe fn owned(p: Fmi2String) -> Result<CString, String> {
    if p.is_null() {
        Err("a null string".to_string())
    } else {
        // SAFETY: a NUL-terminated host string (module docs).
        Ok(unsafe { CStr::from_ptr(p) }.to_owned())
    }
}

/// Reads Strings; the pointers stay valid until the String is set again or the instance freed.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetString(
    c: Fmi2Component,
    vr: *const Fmi2ValueReference,
    nvr: usize,
    value: *mut Fmi2String,
) -> Fmi2Status {
    unsafe {
        guarded(c, "fmi2GetString", |i| {
            let vrs = slice(vr, nvr, "vr")?;
            let out = slice_mut(value, nvr, "value")?;
            for (o, &r) in out.iter_mut().zip(vrs) {
                *o = i.get_string(r)?.as_ptr();
            }
            Ok(FMI2_OK)
        })
    }
}

/// One communication step: from `current_communication_point` by `communication_step_size`.
#[no_mangle]
pub unsafe extern "C" fn fmi2DoStep(
    c: Fmi2Component,
    current_communication_point: Fmi2Real,
    communication_step_size: Fmi2Real,
    _no_set_fmu_state_prior_to_current_point: Fmi2Boolean,
) -> Fmi2Status {
    unsafe {
        guarded(c, "fmi2DoStep", |i| {
            i.do_step(current_communication_point, communication_step_size)
                .map(|_| FMI2_OK)
        })
    }
}

/// Not supported: the steps are synchronous (`canRunAsynchronuously="false"`).
#[no_mangle]
pub unsafe extern "C" fn fmi2CancelStep(c: Fmi2Component) -> Fmi2Status {
    unsafe {
        unsupported(
            c,
            "fmi2CancelStep",
            "fmi2DoStep is synchronous, there is no step to cancel",
        )
    }
}

fn unsupported_err(what: &str) -> Result<Fmi2Status, String> {
    Err(format!("not supported by brakeblend's FMUs ({what})"))
}

unsafe fn unsupported(c: Fmi2Component, function: &str, what: &str) -> Fmi2Status {
    unsafe { guarded(c, function, |_| unsupported_err(what)) }
}

/// Not supported (`canGetAndSetFMUstate="false"`): a strategy's solver workspace is not copied.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetFMUstate(c: Fmi2Component, _state: *mut Fmi2FmuState) -> Fmi2Status {
    unsafe { unsupported(c, "fmi2GetFMUstate", "canGetAndSetFMUstate is false") }
}

/// Not supported (`canGetAndSetFMUstate="false"`).
#[no_mangle]
pub unsafe extern "C" fn fmi2SetFMUstate(c: Fmi2Component, _state: Fmi2FmuState) -> Fmi2Status {
    unsafe { unsupported(c, "fmi2SetFMUstate", "canGetAndSetFMUstate is false") }
}

/// Not supported (`canGetAndSetFMUstate="false"`).
#[no_mangle]
pub unsafe extern "C" fn fmi2FreeFMUstate(c: Fmi2Component, _state: *mut Fmi2FmuState) -> Fmi2Status {
    unsafe { unsupported(c, "fmi2FreeFMUstate", "canGetAndSetFMUstate is false") }
}

/// Not supported (`canSerializeFMUstate="false"`).
#[no_mangle]
pub unsafe extern "C" fn fmi2SerializedFMUstateSize(
    c: Fmi2Component,
    _state: Fmi2FmuState,
    _size: *mut usize,
) -> Fmi2Status {
    unsafe { unsupported(c, "fmi2SerializedFMUstateSize", "canSerializeFMUstate is false") }
}

/// Not supported (`canSerializeFMUstate="false"`).
#[no_mangle]
pub unsafe extern "C" fn fmi2SerializeFMUstate(
    c: Fmi2Component,
    _state: Fmi2FmuState,
    _bytes: *mut Fmi2Byte,
    _size: usize,
) -> Fmi2Status {
    unsafe { unsupported(c, "fmi2SerializeFMUstate", "canSerializeFMUstate is false") }
}

/// Not supported (`canSerializeFMUstate="false"`).
#[no_mangle]
pub unsafe extern "C" fn fmi2DeSerializeFMUstate(
    c: Fmi2Component,
    _bytes: *const Fmi2Byte,
    _size: usize,
    _state: *mut Fmi2FmuState,
) -> Fmi2Status {
    unsafe { unsupported(c, "fmi2DeSerializeFMUstate", "canSerializeFMUstate is false") }
}

/// Not supported (`providesDirectionalDerivative="false"`).
#[no_mangle]
pub unsafe extern "C" fn fmi2GetDirectionalDerivative(
    c: Fmi2Component,
    _unknown: *const Fmi2ValueReference,
    _n_unknown: usize,
    _known: *const Fmi2ValueReference,
    _n_known: usize,
    _dv_known: *const Fmi2Real,
    _dv_unknown: *mut Fmi2Real,
) -> Fmi2Status {
    unsafe {
        unsupported(
            c,
            "fmi2GetDirectionalDerivative",
            "providesDirectionalDerivative is false",
        )
    }
}

/// Not supported (`canInterpolateInputs="false"`): inputs are held over a step.
#[no_mangle]
pub unsafe extern "C" fn fmi2SetRealInputDerivatives(
    c: Fmi2Component,
    _vr: *const Fmi2ValueReference,
    _nvr: usize,
    _order: *const Fmi2Integer,
    _value: *const Fmi2Real,
) -> Fmi2Status {
    unsafe { unsupported(c, "fmi2SetRealInputDerivatives", "canInterpolateInputs is false") }
}

/// Not supported (`maxOutputDerivativeOrder="0"`).
#[no_mangle]
pub unsafe extern "C" fn fmi2GetRealOutputDerivatives(
    c: Fmi2Component,
    _vr: *const Fmi2ValueReference,
    _nvr: usize,
    _order: *const Fmi2Integer,
    _value: *mut Fmi2Real,
) -> Fmi2Status {
    unsafe { unsupported(c, "fmi2GetRealOutputDerivatives", "maxOutputDerivativeOrder is 0") }
}

/// `fmi2DoStepStatus`: fmi2OK after a completed step (there is never a pending one).
#[no_mangle]
pub unsafe extern "C" fn fmi2GetStatus(c: Fmi2Component, s: Fmi2StatusKind, value: *mut Fmi2Status) -> Fmi2Status {
    unsafe {
        guarded(c, "fmi2GetStatus", |i| {
            let out = value.as_mut().ok_or("value is a null pointer")?;
            match s {
                FMI2_DO_STEP_STATUS => {
                    *out = if i.state == State::Error { FMI2_ERROR } else { FMI2_OK };
                    Ok(FMI2_OK)
                }
                _ => Err(format!(
                    "status kind {s}: only fmi2DoStepStatus is available from fmi2GetStatus"
                )),
            }
        })
    }
}

/// `fmi2LastSuccessfulTime`: the instance's current communication point.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetRealStatus(c: Fmi2Component, s: Fmi2StatusKind, value: *mut Fmi2Real) -> Fmi2Status {
    unsafe {
        guarded(c, "fmi2GetRealStatus", |i| {
            let out = value.as_mut().ok_or("value is a null pointer")?;
            match s {
                FMI2_LAST_SUCCESSFUL_TIME => {
                    *out = i.time_s();
                    Ok(FMI2_OK)
                }
                _ => Err(format!("status kind {s}: only fmi2LastSuccessfulTime is a Real status")),
            }
        })
    }
}

/// No Integer status exists in FMI 2.0 co-simulation: fmi2Error.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetIntegerStatus(
    c: Fmi2Component,
    s: Fmi2StatusKind,
    _value: *mut Fmi2Integer,
) -> Fmi2Status {
    unsafe {
        guarded(c, "fmi2GetIntegerStatus", |_| {
            Err(format!("status kind {s}: there is no Integer status"))
        })
    }
}

/// `fmi2Terminated`: false (the FMUs never end a simulation on their own).
#[no_mangle]
pub unsafe extern "C" fn fmi2GetBooleanStatus(
    c: Fmi2Component,
    s: Fmi2StatusKind,
    value: *mut Fmi2Boolean,
) -> Fmi2Status {
    unsafe {
        guarded(c, "fmi2GetBooleanStatus", |_| {
            let out = value.as_mut().ok_or("value is a null pointer")?;
            match s {
                FMI2_TERMINATED => {
                    *out = FMI2_FALSE;
                    Ok(FMI2_OK)
                }
                _ => Err(format!("status kind {s}: only fmi2Terminated is a Boolean status")),
            }
        })
    }
}

/// `fmi2PendingStatus` would describe an asynchronous step: there is none, fmi2Error.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetStringStatus(
    c: Fmi2Component,
    s: Fmi2StatusKind,
    _value: *mut Fmi2String,
) -> Fmi2Status {
    unsafe {
        guarded(c, "fmi2GetStringStatus", |_| {
            Err(format!(
                "status kind {s}: there is no String status (steps are synchronous)"
            ))
        })
    }
}
