//! The FMI 2.0 platform types and callback structure, declared by hand from the standard's
//! `fmi2TypesPlatform.h` and `fmi2FunctionTypes.h` (FMI 2.0.3, "default" platform).
//!
//! Enumerations that cross the boundary (`fmi2Status`, `fmi2Type`, `fmi2StatusKind`) are
//! plain C `int`s here, with the standard's values as constants: a value the host passes that
//! is not one of them is then an error to report, never undefined behaviour.

use std::os::raw::{c_char, c_int, c_uint, c_void};

/// `fmi2Component`: the instance pointer handed to the host.
pub type Fmi2Component = *mut c_void;
/// `fmi2ComponentEnvironment`: the host's pointer, passed back to its callbacks.
pub type Fmi2ComponentEnvironment = *mut c_void;
/// `fmi2FMUstate`: a saved instance state (not supported here).
pub type Fmi2FmuState = *mut c_void;
/// `fmi2ValueReference`.
pub type Fmi2ValueReference = c_uint;
/// `fmi2Real`.
pub type Fmi2Real = f64;
/// `fmi2Integer`.
pub type Fmi2Integer = c_int;
/// `fmi2Boolean` (`fmi2True` = 1, `fmi2False` = 0).
pub type Fmi2Boolean = c_int;
/// `fmi2String`: a NUL-terminated C string.
pub type Fmi2String = *const c_char;
/// `fmi2Byte`.
pub type Fmi2Byte = c_char;
/// `fmi2Status`.
pub type Fmi2Status = c_int;
/// `fmi2Type`.
pub type Fmi2Type = c_int;
/// `fmi2StatusKind`.
pub type Fmi2StatusKind = c_int;

/// `fmi2True`.
pub const FMI2_TRUE: Fmi2Boolean = 1;
/// `fmi2False`.
pub const FMI2_FALSE: Fmi2Boolean = 0;

/// `fmi2OK`.
pub const FMI2_OK: Fmi2Status = 0;
/// `fmi2Warning`.
pub const FMI2_WARNING: Fmi2Status = 1;
/// `fmi2Discard`.
pub const FMI2_DISCARD: Fmi2Status = 2;
/// `fmi2Error`.
pub const FMI2_ERROR: Fmi2Status = 3;
/// `fmi2Fatal`.
pub const FMI2_FATAL: Fmi2Status = 4;
/// `fmi2Pending`.
pub const FMI2_PENDING: Fmi2Status = 5;

/// `fmi2ModelExchange`.
pub const FMI2_MODEL_EXCHANGE: Fmi2Type = 0;
/// `fmi2CoSimulation`.
pub const FMI2_CO_SIMULATION: Fmi2Type = 1;

/// `fmi2DoStepStatus`.
pub const FMI2_DO_STEP_STATUS: Fmi2StatusKind = 0;
/// `fmi2PendingStatus`.
pub const FMI2_PENDING_STATUS: Fmi2StatusKind = 1;
/// `fmi2LastSuccessfulTime`.
pub const FMI2_LAST_SUCCESSFUL_TIME: Fmi2StatusKind = 2;
/// `fmi2Terminated`.
pub const FMI2_TERMINATED: Fmi2StatusKind = 3;

/// `fmi2CallbackLogger`: `void logger(env, instanceName, status, category, message, ...)`,
/// `message` a printf format. This crate always passes `"%s"` and the text as its argument.
pub type Fmi2CallbackLogger = Option<
    unsafe extern "C" fn(
        component_environment: Fmi2ComponentEnvironment,
        instance_name: Fmi2String,
        status: Fmi2Status,
        category: Fmi2String,
        message: Fmi2String,
        ...
    ),
>;
/// `fmi2CallbackAllocateMemory`.
pub type Fmi2CallbackAllocateMemory = Option<unsafe extern "C" fn(nobj: usize, size: usize) -> *mut c_void>;
/// `fmi2CallbackFreeMemory`.
pub type Fmi2CallbackFreeMemory = Option<unsafe extern "C" fn(obj: *mut c_void)>;
/// `fmi2StepFinished`.
pub type Fmi2StepFinished =
    Option<unsafe extern "C" fn(component_environment: Fmi2ComponentEnvironment, status: Fmi2Status)>;

/// `fmi2CallbackFunctions` (FMI 2.0.3: no `const` fields).
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct Fmi2CallbackFunctions {
    /// The logger (required by the standard; a null one is accepted and logs nothing).
    pub logger: Fmi2CallbackLogger,
    /// Memory allocation (unused: instances live on Rust's allocator).
    pub allocate_memory: Fmi2CallbackAllocateMemory,
    /// Memory release (unused).
    pub free_memory: Fmi2CallbackFreeMemory,
    /// Asynchronous step completion (unused: `fmi2DoStep` is synchronous).
    pub step_finished: Fmi2StepFinished,
    /// The host's pointer, passed back to the logger.
    pub component_environment: Fmi2ComponentEnvironment,
}

/// The status's name as the standard spells it.
pub fn status_name(s: Fmi2Status) -> &'static str {
    match s {
        FMI2_OK => "fmi2OK",
        FMI2_WARNING => "fmi2Warning",
        FMI2_DISCARD => "fmi2Discard",
        FMI2_ERROR => "fmi2Error",
        FMI2_FATAL => "fmi2Fatal",
        FMI2_PENDING => "fmi2Pending",
        _ => "unknown status",
    }
}
