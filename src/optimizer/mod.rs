//! The NMPC's optimal-control problem and its solvers (SPEC §5.1; docs/nmpc.md).
//!
//! - [`model`] — the prediction model of (v, ω₁, ω₂): substeps of a two-stage L-stable SDIRK
//!   with the wheel lock (default), or one linearly implicit Euler step;
//! - [`accuracy`] — the model against a fine-step reference on a grid of states (issue 11);
//! - [`ocp`] — cost with its three terms and the soft-constraint penalties, exact gradient by
//!   a backward (adjoint) sweep, exact and Gauss-Newton Hessians;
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

pub use model::{Integration, PredictionModel, PredictionScheme};
pub use ocp::{CostConfig, CostTerms, Ocp, OcpParams, Weights, Workspace, TORQUE_SCALE_NM};
pub use settings::{HessianKind, NmpcSettings, SolverKind};
pub use solver::{SolveOutcome, SolveReport, SolveStatus, Solver, SolverOptions};
