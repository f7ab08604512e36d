//! Brake-blending strategies behind one trait (SPEC §5).
//!
//! Every control period Δt a strategy gets what the brake ECU measures, a [`SensorFrame`]
//! (speeds, wheel speeds, battery and BMS figures, the driver's total braking demand T_total
//! as a wheel-torque magnitude, N·m), and returns the motor command T_m ≤ 0 and the front
//! friction command T_f1 ≥ 0; the rear follows by β (eq. 9). In wheel-torque terms
//! (eq. 10–11): T_f1 = β·(T_total − |T_m,wheel|).
//!
//! A strategy is built from a [`VehicleModel`] — the parameters it is calibrated with, which
//! may differ from the simulated car — and never sees the plant: what it could not measure on
//! a real car it cannot read here either. Faults act on the sensors and actuators (and on the
//! compute budget the ECU grants, [`SensorFrame::compute_budget_us`]), not through the trait.

pub mod friction;
pub mod nmpc;
pub mod nmpc_actuators;
pub mod nmpc_bbw;
pub mod parallel;
pub mod planner;
pub mod series;

use crate::error::{Error, Result};
pub use crate::sensor_frame::SensorFrame;
pub use crate::vehicle_model::VehicleModel;
use serde::{Deserialize, Serialize};

/// A strategy's answer: the blending of T_total between motor and friction.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct BrakeCommand {
    /// Motor torque command T_m ≤ 0, N·m (motor shaft).
    pub motor_torque_nm: f64,
    /// Front friction torque command T_f1 ≥ 0, N·m.
    pub friction_front_nm: f64,
    /// Rear friction torque command T_f2 ≥ 0, N·m, of a brake-by-wire strategy (the rear
    /// circuit driven on its own, `plant::brake`); `None` for the fixed proportioning
    /// T_f2 = T_f1·(1 − β)/β of eq. 9 (the paper's car).
    pub friction_rear_nm: Option<f64>,
}

/// How an optimisation-based controller's solves ended over a run (`summary.json`
/// `controller.status_counts`), counts.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct StatusCounts {
    /// Converged to the tolerance.
    pub converged: u64,
    /// Stopped making progress (accepted).
    pub stalled: u64,
    /// The line search found no decrease (a failure: fallback).
    pub line_search_failed: u64,
    /// Iteration budget spent (a failure: fallback).
    pub max_iterations: u64,
    /// Time budget spent (a failure: fallback).
    pub out_of_time: u64,
    /// A non-finite cost or iterate (a failure: fallback).
    pub not_finite: u64,
}

/// An optimisation-based controller's statistics over a run (`summary.json` `controller`).
/// Deterministic: wall-clock solve times are apart, in [`SolveTimes`].
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct ControllerStats {
    /// Solves run (starved periods, with no compute time granted, are not solves).
    pub solves: u64,
    /// Mean iterations per solve run.
    pub iterations_mean: f64,
    /// Periods the controller fell back to a safe command (a failed solve).
    pub fallbacks: u64,
    /// Fallbacks with no plan left, braking with friction only.
    pub fallbacks_friction_only: u64,
    /// Solves that did not converge but were applied: each took a step and ended below its
    /// start's cost (`accept_suboptimal`; docs/nmpc.md §3). Not fallbacks.
    pub suboptimal_plans: u64,
    /// Largest predicted violation of the road's slip limit by an applied plan, slip units.
    pub max_slip_violation: f64,
    /// Largest predicted charge-current violation of an applied plan, A.
    pub max_current_violation_a: f64,
    /// How the solves ended.
    pub status_counts: StatusCounts,
    /// Braking periods with no regen possible (fade, zero envelope): `nmpc` runs no solve
    /// in them, `nmpc-actuators` still solves for its friction lead.
    pub no_regen_periods: u64,
    /// Braking periods in which the ECU granted no compute time: no solve, a fallback (also
    /// counted in `status_counts.out_of_time`).
    pub starved_periods: u64,
    /// Periods whose Δt differed from the controller's own.
    pub period_mismatches: u64,
    /// Solver name (`pgn`, `panoc`, ...).
    pub solver: String,
    /// Hessian approximation name.
    pub hessian: String,
    /// Prediction horizon N, periods.
    pub horizon: usize,
    /// Prediction step, s.
    pub dt_s: f64,
    /// Whether the one-step prediction-error feedback (b) is on.
    pub error_feedback: bool,
    /// The gain α of (b) in force (1: the paper's raw one-step error; `nmpc-actuators` and
    /// `nmpc-bbw` default to [`crate::optimizer::settings::VARIANT_FEEDBACK_GAIN`]).
    pub error_feedback_gain: f64,
    /// Whether unconverged descents are applied as suboptimal plans (`accept_suboptimal`).
    pub accept_suboptimal: bool,
    /// Iteration budget per solve.
    pub max_iterations: usize,
    /// The prediction model's integration of a period (`linearly_implicit_euler`, `sdirk2`).
    pub prediction_scheme: String,
    /// Whether the controller skips its solve while ABS modulates an axle (`hold_under_abs` of
    /// `nmpc-actuators` and `nmpc-bbw`; the paper's `nmpc` always solves: false).
    pub hold_under_abs: bool,
}

/// Wall-clock solve times of a run, µs (`summary.json` `timing.solve_time_us`): not
/// deterministic, kept apart from every simulated figure.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct SolveTimes {
    /// Mean, µs.
    pub mean: f64,
    /// Median, µs (to the histogram's 1 % bins).
    pub p50: f64,
    /// 99th percentile, µs.
    pub p99: f64,
    /// Largest, µs.
    pub max: f64,
}

/// A brake-blending strategy. Implementations keep their own workspace (allocated once).
pub trait Strategy: Send {
    /// Name as on the command line.
    fn name(&self) -> &'static str;
    /// The blending for this control period, from what the ECU measures.
    fn command(&mut self, frame: &SensorFrame) -> BrakeCommand;
    /// Controller statistics for `summary.json` (`controller` section), if any.
    fn stats(&self) -> Option<ControllerStats> {
        None
    }
    /// Wall-clock solve times for `summary.json` (`timing` section), if any.
    fn solve_times(&self) -> Option<SolveTimes> {
        None
    }
    /// How many times the strategy fell back to a safe command (an optimiser that failed or
    /// ran out of budget); 0 for rule-based strategies.
    fn fallbacks(&self) -> u64 {
        0
    }
}

/// The strategies the CLI knows.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
#[serde(rename_all = "lowercase")]
pub enum StrategyKind {
    /// No regeneration: a conventional car.
    Friction,
    /// Regen as a fixed share of the demand, no coordination (SPEC §5).
    Parallel,
    /// Motor first up to every limit, friction makes up the rest (SPEC §5).
    Series,
    /// The paper's nonlinear MPC (SPEC §5.1), default settings unless given a spec; also
    /// accepted as `nmpc-paper`.
    #[cfg_attr(feature = "cli", value(alias = "nmpc-paper"))]
    Nmpc,
    /// The NMPC with the actuators' lags in its prediction and the friction command as a
    /// decision (docs/nmpc.md §8): not the paper's.
    #[serde(rename = "nmpc-actuators")]
    NmpcActuators,
    /// The paper's NMPC with brake-by-wire distribution: the rear friction a decision within
    /// ECE R13-H's rules (docs/nmpc.md §9): not the paper's.
    #[serde(rename = "nmpc-bbw")]
    NmpcBbw,
}

impl StrategyKind {
    /// Every strategy, in the order of the comparison table.
    pub const ALL: [StrategyKind; 6] = [
        StrategyKind::Friction,
        StrategyKind::Parallel,
        StrategyKind::Series,
        StrategyKind::Nmpc,
        StrategyKind::NmpcActuators,
        StrategyKind::NmpcBbw,
    ];
    /// The paper's comparison: the baselines and the paper's NMPC (the default set of
    /// `compare`, `suite` and `faults`).
    pub const COMPARISON: [StrategyKind; 4] = [
        StrategyKind::Friction,
        StrategyKind::Parallel,
        StrategyKind::Series,
        StrategyKind::Nmpc,
    ];
    /// The rule-based baselines.
    pub const BASELINES: [StrategyKind; 3] = [StrategyKind::Friction, StrategyKind::Parallel, StrategyKind::Series];

    /// Name as on the command line.
    pub fn name(self) -> &'static str {
        match self {
            StrategyKind::Friction => "friction",
            StrategyKind::Parallel => "parallel",
            StrategyKind::Series => "series",
            StrategyKind::Nmpc => "nmpc",
            StrategyKind::NmpcActuators => "nmpc-actuators",
            StrategyKind::NmpcBbw => "nmpc-bbw",
        }
    }

    /// Parses a name (case-insensitive).
    pub fn parse(name: &str) -> Result<Self> {
        let n = name.trim().to_ascii_lowercase();
        if n == "nmpc-paper" {
            return Ok(StrategyKind::Nmpc);
        }
        Self::ALL
            .into_iter()
            .find(|k| k.name() == n)
            .ok_or_else(|| Error::Unknown {
                what: "strategy",
                name: name.to_string(),
                known: Self::ALL.map(|k| k.name()).join(", "),
            })
    }

    /// Builds the strategy calibrated with `model` (the NMPC with default settings).
    ///
    /// # Panics
    /// Never: the default NMPC settings are valid (a unit test checks it).
    pub fn build(self, model: &VehicleModel) -> Box<dyn Strategy> {
        StrategySpec::new(self)
            .build(model)
            .expect("default strategy settings are valid")
    }
}

/// A strategy and its settings (the NMPC's horizon, weights, ...).
#[derive(Debug, Clone, PartialEq)]
pub struct StrategySpec {
    /// Which strategy.
    pub kind: StrategyKind,
    /// Used by `nmpc` only.
    pub nmpc: crate::optimizer::NmpcSettings,
}

impl StrategySpec {
    /// `kind` with default settings.
    pub fn new(kind: StrategyKind) -> Self {
        Self {
            kind,
            nmpc: crate::optimizer::NmpcSettings::default(),
        }
    }

    /// Builds the strategy calibrated with `model`; invalid settings are an error.
    pub fn build(&self, model: &VehicleModel) -> Result<Box<dyn Strategy>> {
        Ok(match self.kind {
            StrategyKind::Friction => Box::new(friction::Friction::new(model)),
            StrategyKind::Parallel => Box::new(parallel::Parallel::new(model)),
            StrategyKind::Series => Box::new(series::Series::new(model)),
            StrategyKind::Nmpc => Box::new(nmpc::Nmpc::new(model, self.nmpc.clone())?),
            StrategyKind::NmpcActuators => Box::new(nmpc_actuators::NmpcActuators::new(model, self.nmpc.clone())?),
            StrategyKind::NmpcBbw => Box::new(nmpc_bbw::NmpcBbw::new(model, self.nmpc.clone())?),
        })
    }
}

impl std::fmt::Display for StrategyKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

#[cfg(test)]
pub(crate) mod test_support {
    use super::nmpc::NmpcStats;
    use super::*;
    use crate::config::{Road, VehicleConfig};

    /// The default car's nominal model on a dry road.
    pub fn model() -> VehicleModel {
        VehicleModel::new(&VehicleConfig::default(), Road::Dry).unwrap()
    }

    /// A braking frame at `v` (free rolling), SOC 0.5, with `demand` N·m.
    pub fn input(m: &VehicleModel, v: f64, demand: f64) -> SensorFrame {
        m.rolling_frame(v, 0.5, demand)
    }

    /// Checks that `stats` recorded the violations of a plan whose rollout predicted the
    /// front slips `slip` (stages 1..N) and regenerated powers `preg` (W): against the road's
    /// slip limit `slip_limit` (a slip below −1 counted as −1) and the charge limit
    /// `charge_limit_a` at `ocv_v`, each computed here and asserted positive (violated).
    pub fn assert_recorded_violations(
        stats: &NmpcStats,
        slip: &[f64],
        preg: &[f64],
        slip_limit: f64,
        ocv_v: f64,
        charge_limit_a: f64,
    ) {
        // Finite first: the folds with f64::max below would drop a NaN.
        assert!(slip.iter().chain(preg).all(|v| v.is_finite()), "{slip:?} {preg:?}");
        let worst_slip = slip.iter().map(|s| -slip_limit - s.max(-1.0)).fold(f64::MIN, f64::max);
        let worst_current = preg.iter().map(|q| q / ocv_v - charge_limit_a).fold(f64::MIN, f64::max);
        assert!(
            worst_slip > 0.0 && worst_current > 0.0,
            "the plan violates both: {worst_slip} {worst_current}"
        );
        assert!(
            (stats.max_slip_violation - worst_slip).abs() < 1e-12,
            "{} vs {worst_slip}",
            stats.max_slip_violation
        );
        assert!(
            (stats.max_current_violation_a - worst_current).abs() < 1e-9,
            "{} vs {worst_current}",
            stats.max_current_violation_a
        );
    }

    /// One braking period at 20 m/s with `demand` N·m, then the same frame with ABS acting on
    /// the axles `abs`: the two commands and the solves the second period added. Checks that
    /// the summary records `hold` as the strategy's `hold_under_abs`.
    pub fn period_then_abs(
        s: &mut dyn Strategy,
        m: &VehicleModel,
        demand: f64,
        abs: [bool; 2],
        hold: bool,
    ) -> (BrakeCommand, BrakeCommand, u64) {
        assert_eq!(s.stats().unwrap().hold_under_abs, hold, "the summary records it");
        let mut f = input(m, 20.0, demand);
        let first = s.command(&f);
        let solves = s.stats().unwrap().solves;
        f.abs_active = abs;
        let cmd = s.command(&f);
        (first, cmd, s.stats().unwrap().solves - solves)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn kinds_parse_and_unknown_is_an_error() {
        assert_eq!(StrategyKind::parse("Series").unwrap(), StrategyKind::Series);
        assert_eq!(StrategyKind::parse("nmpc-paper").unwrap(), StrategyKind::Nmpc);
        let e = StrategyKind::parse("abs").unwrap_err().to_string();
        assert!(
            e.contains("abs") && e.contains("friction, parallel, series, nmpc, nmpc-actuators, nmpc-bbw"),
            "{e}"
        );
    }

    #[test]
    fn every_kind_builds_with_default_settings() {
        let p = test_support::model();
        for k in StrategyKind::ALL {
            assert_eq!(StrategySpec::new(k).build(&p).unwrap().name(), k.name());
        }
    }
}
