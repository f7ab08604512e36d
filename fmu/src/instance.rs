//! One FMU instance: its values, its state machine (FMI 2.0 co-simulation), its logger and
//! its simulator once initialised. Safe Rust; the C entry points ([`crate::abi`]) only turn
//! pointers into calls of these methods. Each instance owns everything it uses: there is no
//! state shared between instances.

use crate::fmi2::*;
use crate::model::{ModelInfo, Simulator};
use crate::variables::{Causality, Values, Var, VarType};
use std::ffi::CString;

/// The log categories (`modelDescription.xml` `LogCategories`).
pub const LOG_CATEGORIES: [(&str, &str); 3] = [
    ("logStatusError", "Errors: a call returned fmi2Error (always logged)"),
    ("logStatusWarning", "Warnings"),
    (
        "logEvents",
        "Initialisation and the built model (logged when logging is on)",
    ),
];

/// Where an instance is in the FMI 2.0 co-simulation state machine.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum State {
    /// After `fmi2Instantiate` or `fmi2Reset`: parameters and inputs may be set.
    Instantiated,
    /// Between `fmi2EnterInitializationMode` and `fmi2ExitInitializationMode`.
    InitializationMode,
    /// Initialised: `fmi2DoStep` may be called.
    StepComplete,
    /// After `fmi2Terminate`.
    Terminated,
    /// A call failed in a way that leaves the instance unusable (a failed initialisation or
    /// step, a caught panic): only getters, `fmi2Reset` and `fmi2FreeInstance` remain.
    Error,
}

/// The host's logger, as `fmi2Instantiate` received it.
#[derive(Debug, Clone, Copy)]
pub struct HostLogger {
    /// The callback (None: log nothing).
    pub callback: Fmi2CallbackLogger,
    /// The host's environment pointer, passed back unchanged.
    pub environment: Fmi2ComponentEnvironment,
}

impl HostLogger {
    /// No logger (Rust callers and tests that read [`Instance::last_error`] instead).
    pub fn none() -> Self {
        Self {
            callback: None,
            environment: std::ptr::null_mut(),
        }
    }

    /// Sends `message` with `status` in `category` for the instance `name`.
    pub fn log(&self, name: &CString, status: Fmi2Status, category: &str, message: &str) {
        if let Some(cb) = self.callback {
            let category = CString::new(category).unwrap_or_default();
            let message = CString::new(message.replace('\0', " ")).unwrap_or_default();
            // SAFETY: the host gave this callback for this purpose; every string passed is a
            // valid NUL-terminated C string that outlives the call, and the format "%s" takes
            // exactly the one string argument given.
            unsafe {
                cb(
                    self.environment,
                    name.as_ptr(),
                    status,
                    category.as_ptr(),
                    c"%s".as_ptr(),
                    message.as_ptr(),
                )
            }
        }
    }
}

/// One instance of one of the library's models.
pub struct Instance {
    /// The model it instantiates.
    pub model: &'static ModelInfo,
    /// `instanceName`.
    pub name: CString,
    logger: HostLogger,
    /// Debug logging (`loggingOn`, `fmi2SetDebugLogging`): `logEvents` messages are sent only
    /// while on; errors always are.
    pub logging_on: bool,
    /// The state machine.
    pub state: State,
    /// Current values (parameters, inputs, outputs).
    pub values: Values,
    simulator: Option<Box<dyn Simulator>>,
    start_time_s: f64,
    time_s: f64,
    /// The last error message (also sent to the logger).
    pub last_error: Option<String>,
}

fn allowed_to_set(v: &Var, state: State) -> Result<(), String> {
    match (v.causality, state) {
        (Causality::Output, _) => Err(format!("{} is an output: it cannot be set", v.name)),
        (_, State::Error) => Err("the instance is in the error state (fmi2Reset or fmi2FreeInstance it)".into()),
        (_, State::Terminated) => Err("the instance is terminated".into()),
        (Causality::Parameter, State::StepComplete) => Err(format!(
            "{} is a fixed parameter: set it before fmi2ExitInitializationMode",
            v.name
        )),
        _ => Ok(()),
    }
}

impl Instance {
    /// A new instance of `model` named `name`.
    pub fn new(model: &'static ModelInfo, name: &str, logger: HostLogger, logging_on: bool) -> Self {
        Self {
            model,
            name: CString::new(name.replace('\0', " ")).unwrap_or_default(),
            logger,
            logging_on,
            state: State::Instantiated,
            values: Values::start(model.variables),
            simulator: None,
            start_time_s: 0.0,
            time_s: 0.0,
            last_error: None,
        }
    }

    /// Logs an error (always) and keeps it as [`Instance::last_error`].
    pub fn log_error(&mut self, message: &str) {
        self.logger.log(&self.name, FMI2_ERROR, "logStatusError", message);
        self.last_error = Some(message.to_string());
    }

    /// Logs an event message when logging is on.
    pub fn log_event(&self, message: &str) {
        if self.logging_on {
            self.logger.log(&self.name, FMI2_OK, "logEvents", message);
        }
    }

    /// The communication point the instance is at, s.
    pub fn time_s(&self) -> f64 {
        self.time_s
    }

    /// `fmi2SetupExperiment`: the start time (tolerance and stop time are not used: the
    /// plant's step is its parameter, and a run ends when the host stops stepping).
    pub fn setup_experiment(&mut self, start_time_s: f64) -> Result<(), String> {
        if self.state != State::Instantiated {
            return Err(format!(
                "fmi2SetupExperiment in state {:?}: only after fmi2Instantiate or fmi2Reset",
                self.state
            ));
        }
        if !start_time_s.is_finite() {
            return Err(format!("start time {start_time_s} is not finite"));
        }
        self.start_time_s = start_time_s;
        self.time_s = start_time_s;
        Ok(())
    }

    /// `fmi2EnterInitializationMode`.
    pub fn enter_initialization_mode(&mut self) -> Result<(), String> {
        if self.state != State::Instantiated {
            return Err(format!("fmi2EnterInitializationMode in state {:?}", self.state));
        }
        self.state = State::InitializationMode;
        Ok(())
    }

    /// `fmi2ExitInitializationMode`: builds the simulator from the parameters and initial
    /// inputs (a bad parameter is an error and leaves the instance in the error state).
    pub fn exit_initialization_mode(&mut self) -> Result<(), String> {
        if self.state != State::InitializationMode {
            return Err(format!("fmi2ExitInitializationMode in state {:?}", self.state));
        }
        match (self.model.build)(&self.values, self.start_time_s) {
            Ok(mut sim) => {
                sim.write_outputs(&mut self.values);
                self.simulator = Some(sim);
                self.state = State::StepComplete;
                self.log_event(&format!(
                    "{} initialised at t = {} s",
                    self.model.identifier, self.start_time_s
                ));
                Ok(())
            }
            Err(e) => {
                self.state = State::Error;
                Err(e)
            }
        }
    }

    /// `fmi2DoStep` from `t_s` by `h_s`.
    pub fn do_step(&mut self, t_s: f64, h_s: f64) -> Result<(), String> {
        if self.state != State::StepComplete {
            return Err(format!("fmi2DoStep in state {:?}: initialise first", self.state));
        }
        if !(h_s.is_finite() && h_s > 0.0) {
            return Err(format!("communication step size {h_s} s must be finite and > 0"));
        }
        let tol = 1e-9 * self.time_s.abs().max(1.0);
        if !t_s.is_finite() || (t_s - self.time_s).abs() > tol {
            return Err(format!(
                "communication point {t_s} s is not the instance's time {} s (steps must follow each other)",
                self.time_s
            ));
        }
        let Some(sim) = self.simulator.as_mut() else {
            return Err("no simulator (not initialised)".into());
        };
        match sim.do_step(&self.values, t_s, h_s) {
            Ok(()) => {
                sim.write_outputs(&mut self.values);
                self.time_s = t_s + h_s;
                Ok(())
            }
            Err(e) => {
                self.state = State::Error;
                Err(e)
            }
        }
    }

    /// `fmi2Terminate`.
    pub fn terminate(&mut self) -> Result<(), String> {
        match self.state {
            State::StepComplete | State::Error | State::InitializationMode => {
                self.state = State::Terminated;
                Ok(())
            }
            s => Err(format!("fmi2Terminate in state {s:?}")),
        }
    }

    /// `fmi2Reset`: back to the start values, as after `fmi2Instantiate`.
    pub fn reset(&mut self) {
        self.values = Values::start(self.model.variables);
        self.simulator = None;
        self.state = State::Instantiated;
        self.start_time_s = 0.0;
        self.time_s = 0.0;
        self.last_error = None;
    }

    /// The variable with value reference `vr`, checked to be of type `ty`.
    pub fn variable(&self, vr: u32, ty: VarType) -> Result<&'static Var, String> {
        let vars: &'static [Var] = self.model.variables;
        match vars.get(vr as usize) {
            Some(v) if v.ty == ty => Ok(v),
            Some(v) => Err(format!(
                "value reference {vr} is {} of type {}, not {}",
                v.name,
                v.ty.xml(),
                ty.xml()
            )),
            None => Err(format!(
                "unknown value reference {vr} ({} has {} variables)",
                self.model.identifier,
                vars.len()
            )),
        }
    }

    /// Sets a Real.
    pub fn set_real(&mut self, vr: u32, x: f64) -> Result<(), String> {
        let v = self.variable(vr, VarType::Real)?;
        allowed_to_set(v, self.state)?;
        self.values.real[vr as usize] = x;
        Ok(())
    }

    /// Sets an Integer.
    pub fn set_integer(&mut self, vr: u32, x: i32) -> Result<(), String> {
        let v = self.variable(vr, VarType::Integer)?;
        allowed_to_set(v, self.state)?;
        self.values.integer[vr as usize] = x;
        Ok(())
    }

    /// Sets a Boolean.
    pub fn set_boolean(&mut self, vr: u32, x: bool) -> Result<(), String> {
        let v = self.variable(vr, VarType::Boolean)?;
        allowed_to_set(v, self.state)?;
        self.values.boolean[vr as usize] = x;
        Ok(())
    }

    /// Sets a String.
    pub fn set_string(&mut self, vr: u32, x: CString) -> Result<(), String> {
        let v = self.variable(vr, VarType::String)?;
        allowed_to_set(v, self.state)?;
        self.values.string[vr as usize] = x;
        Ok(())
    }

    /// A Real's value.
    pub fn get_real(&self, vr: u32) -> Result<f64, String> {
        self.variable(vr, VarType::Real)?;
        Ok(self.values.real[vr as usize])
    }

    /// An Integer's value.
    pub fn get_integer(&self, vr: u32) -> Result<i32, String> {
        self.variable(vr, VarType::Integer)?;
        Ok(self.values.integer[vr as usize])
    }

    /// A Boolean's value.
    pub fn get_boolean(&self, vr: u32) -> Result<bool, String> {
        self.variable(vr, VarType::Boolean)?;
        Ok(self.values.boolean[vr as usize])
    }

    /// A String's value (valid until the String is set again or the instance is freed).
    pub fn get_string(&self, vr: u32) -> Result<&CString, String> {
        self.variable(vr, VarType::String)?;
        Ok(&self.values.string[vr as usize])
    }
}
