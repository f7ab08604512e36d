//! The one table of an FMU's variables: name, value reference, type, causality,
//! variability, unit, start value and description. The getters and setters
//! ([`crate::instance`]), `modelDescription.xml` ([`crate::xml`]) and the variable tables of
//! `docs/fmu.md` are all made from it.

use std::ffi::CString;

/// An FMI 2.0 base type.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum VarType {
    /// `Real` (f64).
    Real,
    /// `Integer` (i32).
    Integer,
    /// `Boolean`.
    Boolean,
    /// `String`.
    String,
}

impl VarType {
    /// The element name in `modelDescription.xml`.
    pub fn xml(self) -> &'static str {
        match self {
            VarType::Real => "Real",
            VarType::Integer => "Integer",
            VarType::Boolean => "Boolean",
            VarType::String => "String",
        }
    }
}

/// FMI 2.0 causality (the three this crate uses).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Causality {
    /// Set before initialisation, fixed during the run.
    Parameter,
    /// Set by the host between communication steps.
    Input,
    /// Computed by the FMU at every communication point.
    Output,
}

impl Causality {
    /// The attribute value.
    pub fn xml(self) -> &'static str {
        match self {
            Causality::Parameter => "parameter",
            Causality::Input => "input",
            Causality::Output => "output",
        }
    }
}

/// FMI 2.0 variability.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Variability {
    /// A parameter fixed after initialisation.
    Fixed,
    /// Changes only at communication points (a sampled value, held in between).
    Discrete,
    /// A physical signal that changes continuously within a step.
    Continuous,
}

impl Variability {
    /// The attribute value.
    pub fn xml(self) -> &'static str {
        match self {
            Variability::Fixed => "fixed",
            Variability::Discrete => "discrete",
            Variability::Continuous => "continuous",
        }
    }
}

/// A start value (parameters and inputs have one; outputs are calculated and have none).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Start {
    /// No start value (outputs: `initial="calculated"`).
    None,
    /// A Real's.
    Real(f64),
    /// An Integer's.
    Integer(i32),
    /// A Boolean's.
    Boolean(bool),
    /// A String's.
    String(&'static str),
}

/// One variable of the table.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Var {
    /// Name (`modelDescription.xml` and the host's tools).
    pub name: &'static str,
    /// Value reference: the variable's index in its table.
    pub vr: u32,
    /// Base type.
    pub ty: VarType,
    /// Causality.
    pub causality: Causality,
    /// Variability.
    pub variability: Variability,
    /// SI unit (empty: dimensionless or not a quantity).
    pub unit: &'static str,
    /// Start value.
    pub start: Start,
    /// What it is.
    pub description: &'static str,
}

impl Var {
    /// A Real parameter.
    pub const fn real_parameter(
        vr: u32,
        name: &'static str,
        unit: &'static str,
        start: f64,
        description: &'static str,
    ) -> Var {
        Var {
            name,
            vr,
            ty: VarType::Real,
            causality: Causality::Parameter,
            variability: Variability::Fixed,
            unit,
            start: Start::Real(start),
            description,
        }
    }
    /// An Integer parameter.
    pub const fn integer_parameter(vr: u32, name: &'static str, start: i32, description: &'static str) -> Var {
        Var {
            name,
            vr,
            ty: VarType::Integer,
            causality: Causality::Parameter,
            variability: Variability::Fixed,
            unit: "",
            start: Start::Integer(start),
            description,
        }
    }
    /// A Boolean parameter.
    pub const fn boolean_parameter(vr: u32, name: &'static str, start: bool, description: &'static str) -> Var {
        Var {
            name,
            vr,
            ty: VarType::Boolean,
            causality: Causality::Parameter,
            variability: Variability::Fixed,
            unit: "",
            start: Start::Boolean(start),
            description,
        }
    }
    /// A String parameter.
    pub const fn string_parameter(vr: u32, name: &'static str, start: &'static str, description: &'static str) -> Var {
        Var {
            name,
            vr,
            ty: VarType::String,
            causality: Causality::Parameter,
            variability: Variability::Fixed,
            unit: "",
            start: Start::String(start),
            description,
        }
    }
    /// A Real input with `variability`.
    pub const fn real_input(
        vr: u32,
        name: &'static str,
        unit: &'static str,
        variability: Variability,
        start: f64,
        description: &'static str,
    ) -> Var {
        Var {
            name,
            vr,
            ty: VarType::Real,
            causality: Causality::Input,
            variability,
            unit,
            start: Start::Real(start),
            description,
        }
    }
    /// A Boolean input (discrete).
    pub const fn boolean_input(vr: u32, name: &'static str, start: bool, description: &'static str) -> Var {
        Var {
            name,
            vr,
            ty: VarType::Boolean,
            causality: Causality::Input,
            variability: Variability::Discrete,
            unit: "",
            start: Start::Boolean(start),
            description,
        }
    }
    /// An Integer input (discrete).
    pub const fn integer_input(vr: u32, name: &'static str, start: i32, description: &'static str) -> Var {
        Var {
            name,
            vr,
            ty: VarType::Integer,
            causality: Causality::Input,
            variability: Variability::Discrete,
            unit: "",
            start: Start::Integer(start),
            description,
        }
    }
    /// A Real output with `variability`.
    pub const fn real_output(
        vr: u32,
        name: &'static str,
        unit: &'static str,
        variability: Variability,
        description: &'static str,
    ) -> Var {
        Var {
            name,
            vr,
            ty: VarType::Real,
            causality: Causality::Output,
            variability,
            unit,
            start: Start::None,
            description,
        }
    }
    /// A Boolean output (discrete).
    pub const fn boolean_output(vr: u32, name: &'static str, description: &'static str) -> Var {
        Var {
            name,
            vr,
            ty: VarType::Boolean,
            causality: Causality::Output,
            variability: Variability::Discrete,
            unit: "",
            start: Start::None,
            description,
        }
    }
    /// An Integer output (discrete).
    pub const fn integer_output(vr: u32, name: &'static str, description: &'static str) -> Var {
        Var {
            name,
            vr,
            ty: VarType::Integer,
            causality: Causality::Output,
            variability: Variability::Discrete,
            unit: "",
            start: Start::None,
            description,
        }
    }
}

/// Checks a table: value references are the indices, names unique and non-empty, each start
/// value of the variable's type, parameters and inputs with one, outputs without, and only
/// Reals continuous (FMI 2.0 allows no other).
pub fn check_table(vars: &[Var]) -> Result<(), String> {
    let mut names = std::collections::HashSet::new();
    for (i, v) in vars.iter().enumerate() {
        if v.vr as usize != i {
            return Err(format!("{}: value reference {} at index {i}", v.name, v.vr));
        }
        if v.name.is_empty() || !names.insert(v.name) {
            return Err(format!("variable name {:?} empty or repeated", v.name));
        }
        let typed = matches!(
            (v.ty, v.start),
            (VarType::Real, Start::Real(_))
                | (VarType::Integer, Start::Integer(_))
                | (VarType::Boolean, Start::Boolean(_))
                | (VarType::String, Start::String(_))
        );
        match v.causality {
            Causality::Output if v.start != Start::None => {
                return Err(format!("{}: an output with a start value", v.name))
            }
            Causality::Parameter | Causality::Input if !typed => {
                return Err(format!("{}: start value missing or of another type", v.name))
            }
            _ => {}
        }
        if v.variability == Variability::Continuous && v.ty != VarType::Real {
            return Err(format!("{}: only a Real may be continuous", v.name));
        }
        if (v.causality == Causality::Parameter) != (v.variability == Variability::Fixed) {
            return Err(format!("{}: parameters (only) are fixed", v.name));
        }
    }
    Ok(())
}

/// An instance's current values, indexed by value reference (each vector has a slot for
/// every variable; only the slots of the variable's own type are used).
#[derive(Debug, Clone)]
pub struct Values {
    /// Reals.
    pub real: Vec<f64>,
    /// Integers.
    pub integer: Vec<i32>,
    /// Booleans.
    pub boolean: Vec<bool>,
    /// Strings (kept as C strings: `fmi2GetString` hands out pointers into them).
    pub string: Vec<CString>,
}

impl Values {
    /// The start values of `vars` (0, false and "" where a variable has none).
    pub fn start(vars: &[Var]) -> Values {
        let n = vars.len();
        let mut v = Values {
            real: vec![0.0; n],
            integer: vec![0; n],
            boolean: vec![false; n],
            string: vec![CString::default(); n],
        };
        for var in vars {
            let i = var.vr as usize;
            match var.start {
                Start::Real(x) => v.real[i] = x,
                Start::Integer(x) => v.integer[i] = x,
                Start::Boolean(x) => v.boolean[i] = x,
                Start::String(s) => v.string[i] = CString::new(s).unwrap_or_default(),
                Start::None => {}
            }
        }
        v
    }

    /// The String at `vr` as UTF-8 (lossy).
    pub fn str(&self, vr: u32) -> String {
        self.string[vr as usize].to_string_lossy().into_owned()
    }
}
