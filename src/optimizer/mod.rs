//! The NMPC's optimal-control problem and its solvers (SPEC §5.1; docs/nmpc.md).
//!
//! - [`model`] — the prediction model of (v, ω₁, ω₂): one linearly implicit Euler step
//!   (default), or substeps of a two-stage L-stable SDIRK with the wheel lock (`sdirk2`);
//! - [`accuracy`] — the model against a fine-step reference on a grid of states (issue 11);
//! - [`ocp`] — cost with its three terms and the soft-constraint penalties, exact gradient by
//!   a backward (adjoint) sweep, exact and Gauss-Newton Hessians;
//! - [`actuator_ocp`], [`bbw_ocp`] — the OCPs of `nmpc-actuators` and `nmpc-bbw`, two
//!   decisions per stage, and [`adjoint`], the horizon kernels they share;
//! - [`solver`] — projected Newton (default) and `optimization_engine` PANOC;
//! - [`settings`] — [`NmpcSettings`];
//! - [`problem_file`] — one OCP instance from a JSON file (`brakeblend solve --problem`);
//! - [`dual`] — the forward-mode scalar that gives exact stage Jacobians.
//!
//! The closed-loop controller built on these is [`crate::strategy::nmpc::Nmpc`].

pub mod accuracy;
pub mod actuator_ocp;
pub mod adjoint;
pub mod bbw_ocp;
pub mod dual;
pub mod model;
pub mod ocp;
pub mod problem_file;
pub mod settings;
pub mod solver;
#[cfg(test)]
pub(crate) mod test_support;

pub use model::{Integration, PredictionModel, PredictionScheme};
pub use ocp::{CostConfig, CostTerms, Ocp, OcpParams, Weights, Workspace, TORQUE_SCALE_NM};
pub use settings::{HessianKind, NmpcSettings, SolverKind};
pub use solver::{SolveOutcome, SolveReport, SolveStatus, Solver, SolverOptions};
