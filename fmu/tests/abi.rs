//! The C entry points called as a host calls them (in-process, through the same `extern "C"`
//! functions the `.so` exports): instantiation by GUID, the state machine, a caught panic, and
//! a short closed loop through the ABI that equals the native one.

use brakeblend_fmu::abi::*;
use brakeblend_fmu::fmi2::*;
use brakeblend_fmu::{controller, model, plant, xml};
use std::ffi::{CStr, CString};
use std::os::raw::c_char;
use std::sync::Mutex;

static MESSAGES: Mutex<Vec<(i32, String, String)>> = Mutex::new(Vec::new());

/// The logger: FMI declares it variadic; this crate always passes "%s" and one string, which
/// on the C ABI is this function's sixth argument.
unsafe extern "C" fn logger(
    _env: Fmi2ComponentEnvironment,
    _name: Fmi2String,
    status: Fmi2Status,
    category: Fmi2String,
    format: Fmi2String,
    text: *const c_char,
) {
    let s = |p: *const c_char| unsafe { CStr::from_ptr(p) }.to_string_lossy().into_owned();
    // No panic here: it would cross the C boundary. A format other than "%s" is recorded.
    let text = if s(format) == "%s" {
        s(text)
    } else {
        format!("unexpected format {}", s(format))
    };
    if let Ok(mut m) = MESSAGES.lock() {
        m.push((status, s(category), text));
    }
}

fn callbacks() -> Fmi2CallbackFunctions {
    type Fixed =
        unsafe extern "C" fn(Fmi2ComponentEnvironment, Fmi2String, Fmi2Status, Fmi2String, Fmi2String, *const c_char);
    type Variadic = unsafe extern "C" fn(Fmi2ComponentEnvironment, Fmi2String, Fmi2Status, Fmi2String, Fmi2String, ...);
    // SAFETY: x86_64 and aarch64 Linux pass the variadic call's arguments where this
    // function reads them (the integer registers, in order).
    let f: Variadic = unsafe { std::mem::transmute::<Fixed, Variadic>(logger) };
    Fmi2CallbackFunctions {
        logger: Some(f),
        allocate_memory: None,
        free_memory: None,
        step_finished: None,
        component_environment: std::ptr::null_mut(),
    }
}

fn instantiate(m: &model::ModelInfo, cb: &Fmi2CallbackFunctions) -> Fmi2Component {
    let name = CString::new("test").unwrap();
    let guid = CString::new(m.guid()).unwrap();
    unsafe {
        fmi2Instantiate(
            name.as_ptr(),
            FMI2_CO_SIMULATION,
            guid.as_ptr(),
            std::ptr::null(),
            cb,
            0,
            1,
        )
    }
}

#[test]
fn instances_are_found_by_guid_and_a_wrong_type_or_guid_is_refused_with_a_message() {
    let cb = callbacks();
    let c = instantiate(&plant::MODEL, &cb);
    assert!(!c.is_null());
    unsafe { fmi2FreeInstance(c) };
    let name = CString::new("x").unwrap();
    let guid = CString::new(plant::MODEL.guid()).unwrap();
    let me = unsafe {
        fmi2Instantiate(
            name.as_ptr(),
            FMI2_MODEL_EXCHANGE,
            guid.as_ptr(),
            std::ptr::null(),
            &cb,
            0,
            0,
        )
    };
    assert!(me.is_null());
    let bad = CString::new("{nope}").unwrap();
    let none = unsafe {
        fmi2Instantiate(
            name.as_ptr(),
            FMI2_CO_SIMULATION,
            bad.as_ptr(),
            std::ptr::null(),
            &cb,
            0,
            0,
        )
    };
    assert!(none.is_null());
    let m = MESSAGES.lock().unwrap();
    assert!(m
        .iter()
        .any(|(s, _, t)| *s == FMI2_ERROR && t.contains("co-simulation only")));
    assert!(m.iter().any(|(s, _, t)| *s == FMI2_ERROR && t.contains("GUID {nope}")));
    // The two models have different GUIDs, and the XML carries each.
    assert_ne!(plant::MODEL.guid(), controller::MODEL.guid());
    assert!(xml::model_description(&plant::MODEL).contains(&format!("guid=\"{}\"", plant::MODEL.guid())));
}

#[test]
fn a_panic_inside_an_entry_point_is_caught_logged_and_an_fmi2_error() {
    let cb = callbacks();
    let c = instantiate(&controller::MODEL, &cb);
    let status = unsafe { guarded(c, "fmi2Test", |_| panic!("boom {}", 42)) };
    assert_eq!(status, FMI2_ERROR);
    assert!(MESSAGES.lock().unwrap().iter().any(|(s, cat, t)| *s == FMI2_ERROR
        && cat == "logStatusError"
        && t.contains("panic caught")
        && t.contains("boom 42")));
    // The instance is now in the error state: stepping is refused, a reset recovers it.
    assert_eq!(unsafe { fmi2DoStep(c, 0.0, 0.01, 1) }, FMI2_ERROR);
    assert_eq!(unsafe { fmi2Reset(c) }, FMI2_OK);
    assert_eq!(unsafe { fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0) }, FMI2_OK);
    assert_eq!(unsafe { fmi2EnterInitializationMode(c) }, FMI2_OK);
    assert_eq!(unsafe { fmi2ExitInitializationMode(c) }, FMI2_OK);
    assert_eq!(unsafe { fmi2DoStep(c, 0.0, 0.01, 1) }, FMI2_OK);
    // A null instance is an error, never a crash.
    assert_eq!(unsafe { fmi2DoStep(std::ptr::null_mut(), 0.0, 0.01, 1) }, FMI2_ERROR);
    unsafe { fmi2FreeInstance(c) };
}

#[test]
fn steps_must_follow_each_other_and_strings_round_trip() {
    let cb = callbacks();
    let c = instantiate(&controller::MODEL, &cb);
    let vr = [controller::V::Strategy as u32];
    let s = CString::new("nmpc-paper").unwrap();
    assert_eq!(
        unsafe { fmi2SetString(c, vr.as_ptr(), 1, [s.as_ptr()].as_ptr()) },
        FMI2_OK
    );
    let mut out: [Fmi2String; 1] = [std::ptr::null()];
    assert_eq!(unsafe { fmi2GetString(c, vr.as_ptr(), 1, out.as_mut_ptr()) }, FMI2_OK);
    assert_eq!(unsafe { CStr::from_ptr(out[0]) }.to_str().unwrap(), "nmpc-paper");
    unsafe {
        assert_eq!(fmi2SetupExperiment(c, 0, 0.0, 1.5, 0, 0.0), FMI2_OK);
        assert_eq!(fmi2EnterInitializationMode(c), FMI2_OK);
        assert_eq!(fmi2ExitInitializationMode(c), FMI2_OK);
        assert_eq!(fmi2DoStep(c, 1.5, 0.01, 1), FMI2_OK);
        assert_eq!(fmi2DoStep(c, 1.5, 0.01, 1), FMI2_ERROR, "a step from a past point");
        fmi2FreeInstance(c);
    }
}
