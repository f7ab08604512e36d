//! What an FMU of this library is: its identity, its variable table, its declared output
//! dependencies and how to build its simulator from the parameters.

use crate::variables::{Values, Var};

/// A model's behaviour once initialised: outputs from its state, one communication step.
pub trait Simulator: Send {
    /// Writes every output into `values` (after initialisation and after each step).
    fn write_outputs(&mut self, values: &mut Values);
    /// Advances from communication point `t_s` by `h_s` with the inputs in `values` held over
    /// the step. An `Err` is reported through the logger as fmi2Error.
    fn do_step(&mut self, values: &Values, t_s: f64, h_s: f64) -> Result<(), String>;
}

/// Builds a simulator from the parameters and initial inputs in `values`, starting at
/// `start_time_s` (from `fmi2SetupExperiment`); an `Err` names the bad parameter.
pub type BuildFn = fn(values: &Values, start_time_s: f64) -> Result<Box<dyn Simulator>, String>;

/// One FMU: identity, variables, structure and behaviour.
pub struct ModelInfo {
    /// `modelIdentifier` (the binary's name in `binaries/linux64/`).
    pub identifier: &'static str,
    /// One-line description.
    pub description: &'static str,
    /// The variable table (value reference = index).
    pub variables: &'static [Var],
    /// Declared direct feedthrough: (output vr, the input vrs it depends on at the same
    /// communication point). An output not listed depends on none.
    pub dependencies: &'static [(u32, &'static [u32])],
    /// `DefaultExperiment` (start, stop, step), s.
    pub default_experiment: (f64, f64, f64),
    /// Builds the simulator at `fmi2ExitInitializationMode`.
    pub build: BuildFn,
}

/// 64-bit FNV-1a of `bytes` from `seed`.
fn fnv1a(seed: u64, bytes: &[u8]) -> u64 {
    let mut h = seed;
    for &b in bytes {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

impl ModelInfo {
    /// The GUID: a hash of the identifier, the crate version and every field of the variable
    /// table, so that `modelDescription.xml` and the binary agree exactly when both come
    /// from the same table, and a changed table gives a new GUID.
    pub fn guid(&self) -> String {
        let mut text = format!("{}|{}|", self.identifier, env!("CARGO_PKG_VERSION"));
        for v in self.variables {
            text.push_str(&format!("{v:?}|"));
        }
        for d in self.dependencies {
            text.push_str(&format!("{d:?}|"));
        }
        let a = fnv1a(0xcbf2_9ce4_8422_2325, text.as_bytes());
        let b = fnv1a(0x8422_2325_cbf2_9ce4, text.as_bytes());
        format!(
            "{{{:08x}-{:04x}-{:04x}-{:04x}-{:012x}}}",
            a >> 32,
            (a >> 16) & 0xffff,
            a & 0xffff,
            b >> 48,
            b & 0xffff_ffff_ffff
        )
    }

    /// The declared dependencies of the output at 1-based `index`, as the space-separated
    /// 1-based indices of `modelDescription.xml` (empty: none).
    pub fn output_dependencies(&self, index: usize) -> String {
        let vr = self.variables[index - 1].vr;
        self.dependencies
            .iter()
            .filter(|(o, _)| *o == vr)
            .flat_map(|(_, ins)| ins.iter())
            .map(|i| (*i as usize + 1).to_string())
            .collect::<Vec<_>>()
            .join(" ")
    }

    /// The variable named `name`.
    pub fn variable(&self, name: &str) -> Option<&Var> {
        self.variables.iter().find(|v| v.name == name)
    }
}

/// Every FMU this library implements (an instance is matched to one by its GUID).
pub fn all() -> [&'static ModelInfo; 2] {
    [&crate::controller::MODEL, &crate::plant::MODEL]
}

/// The model with `identifier`.
pub fn by_identifier(identifier: &str) -> Option<&'static ModelInfo> {
    all().into_iter().find(|m| m.identifier == identifier)
}
