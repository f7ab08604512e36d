//! `nmpc`: the paper's controller (SPEC §5.1, paper §2.2–2.5), as defined in docs/nmpc.md.
//!
//! Every control period with a braking demand it
//! 1. computes the one-step prediction error e = y(k) − ŷ(k|k−1) of (v, ω₁, ω₂), where
//!    ŷ(k|k−1) is the model's step from the previous measurement under the torque actually
//!    commanded (feedback correction (b); off with `error_feedback = false`), and adds
//!    d̂ = (1 − α)·d̂ + α·e to the predicted outputs, α = `error_feedback_gain` (1 by default:
//!    d̂ = e, SPEC §5.1);
//! 2. builds the OCP from the measured state (feedback correction (a)), the demand held over
//!    the horizon, V_acc = OCV, I_max, the backed-off slip limit (1 − b)·s_max and the box
//!    T_min ≤ T_m ≤ 0;
//! 3. solves it warm-started from the previous plan shifted by one period (a cold start is
//!    full regen, the box's lower bound);
//! 4. applies the first move. If the solve fails (non-finite, line search failure, iteration
//!    or time budget), it falls back to the previous plan shifted, for at most
//!    `fallback_periods` periods (a hiccup), then to friction only (a persistent failure is
//!    handed to the friction brakes at once, which lag by τ_h); every fallback is counted in
//!    [`Strategy::stats`] and [`Strategy::fallbacks`]. With `accept_suboptimal` a solve that
//!    ran out of budget or line search after descending from its start is applied instead,
//!    counted as a suboptimal plan, and the plan kept is advanced as a fallback would;
//! 5. clamps the move to the ECU's hard limits ([`VehicleModel::max_regen_motor_torque`]:
//!    envelope, battery charge power, fade) and the demand, and commands the friction for the
//!    rest, T_f1 = β·(T_total − |T_m,wheel|) with the T_m actually commanded, so the demand
//!    is met whatever the solver did.
//!
//! With no demand it returns a zero command and forgets its plan and prediction.

use super::planner::Planner;
use super::{BrakeCommand, ControllerStats, SensorFrame, SolveTimes, StatusCounts, Strategy, VehicleModel};
use crate::error::Result;
use crate::optimizer::ocp::{Ocp, OcpParams, Workspace};
use crate::optimizer::settings::NmpcSettings;
use crate::optimizer::solver::{SolveReport, SolveStatus};
use crate::plant::tire::Pacejka;

/// The frame's slip limit s_max, or the calibrated road's where the frame has no usable one.
pub fn frame_slip_limit(frame: &SensorFrame, model: &VehicleModel) -> f64 {
    if frame.slip_limit > 0.0 && frame.slip_limit.is_finite() {
        frame.slip_limit
    } else {
        model.slip_limit()
    }
}

/// One sensor frame's OCP instance, the same in the three NMPC strategies (docs/nmpc.md §1.1,
/// §3): x₀ = (v, ω₁, ω₂) as measured, T_min the prediction model's box at the measured state
/// ([`crate::optimizer::PredictionModel::torque_lower_bound`]), the battery's OCV floored at
/// 1 V and its charge limit at 0 A, and the frame's slip limit backed off by `slip_backoff`;
/// with the ECU's hard regen limit for the same frame.
pub(crate) struct FrameInstance {
    /// The paper's OCP parameters, T_min capped at 0 N·m (a motor bound is never driving).
    pub params: OcpParams,
    /// T_min as the box gives it, motor N·m (above −1e-9: nothing to regenerate).
    pub lo_nm: f64,
    /// The ECU's hard regen limit, motor N·m: envelope, charge power and fade
    /// ([`VehicleModel::max_regen_motor_torque`]), and the demand.
    pub hard_nm: f64,
    /// The frame's slip limit s_max before the back-off ([`frame_slip_limit`]).
    pub slip_limit: f64,
}

/// [`FrameInstance`] of `input` under `demand` (wheel N·m, ≥ 0), with the previous motor
/// command `prev_torque_nm` (N·m) and correction (b) `correction` in force.
pub(crate) fn frame_instance(
    prediction: &crate::optimizer::PredictionModel,
    vehicle: &VehicleModel,
    input: &SensorFrame,
    demand: f64,
    prev_torque_nm: f64,
    correction: [f64; 3],
    slip_backoff: f64,
) -> FrameInstance {
    let lo = prediction.torque_lower_bound(input.v_mps, input.omega_front, demand);
    let hard = vehicle
        .max_regen_motor_torque(input)
        .min(vehicle.motor_for_wheel(demand));
    let slip_limit = frame_slip_limit(input, vehicle);
    FrameInstance {
        params: OcpParams {
            x0: [input.v_mps, input.omega_front, input.omega_rear],
            prev_torque_nm,
            demand_nm: demand,
            ocv_v: input.battery_ocv_v.max(1.0),
            charge_limit_a: input.charge_current_limit_a.max(0.0),
            slip_limit: slip_limit * (1.0 - slip_backoff),
            correction,
            torque_min_nm: lo.min(0.0),
        },
        lo_nm: lo,
        hard_nm: hard,
        slip_limit,
    }
}

/// Correction (b) as an output-disturbance estimate (docs/nmpc.md §3): d̂ = (1 − α)·d̂_prev +
/// α·e from the last estimate and the one-step prediction error e of the period that passed
/// (m/s, rad/s, rad/s). α = 1 returns e itself, bit for bit (the paper's correction).
pub(crate) fn feedback_estimate(prev: [f64; 3], e: [f64; 3], gain: f64) -> [f64; 3] {
    if gain >= 1.0 {
        return e;
    }
    [
        prev[0] + gain * (e[0] - prev[0]),
        prev[1] + gain * (e[1] - prev[1]),
        prev[2] + gain * (e[2] - prev[2]),
    ]
}

/// Log-spaced histogram of solve times: bins 1 % wide from 0.1 µs to 10 s; exact mean and max.
#[derive(Debug, Clone)]
pub struct TimeHistogram {
    counts: Vec<u64>,
    n: u64,
    sum_us: f64,
    max_us: f64,
}

const HIST_MIN_US: f64 = 0.1;
const HIST_RATIO: f64 = 1.01;
const HIST_BINS: usize = 1852; // 0.1 µs · 1.01^1852 ≈ 10 s

impl Default for TimeHistogram {
    fn default() -> Self {
        Self {
            counts: vec![0; HIST_BINS],
            n: 0,
            sum_us: 0.0,
            max_us: 0.0,
        }
    }
}

impl TimeHistogram {
    /// Adds one solve time `us`, µs (negative or non-finite times count as 0).
    pub fn record(&mut self, us: f64) {
        let us = if us.is_finite() { us.max(0.0) } else { 0.0 };
        let bin = if us <= HIST_MIN_US {
            0
        } else {
            ((us / HIST_MIN_US).ln() / HIST_RATIO.ln()) as usize
        };
        self.counts[bin.min(HIST_BINS - 1)] += 1;
        self.n += 1;
        self.sum_us += us;
        self.max_us = self.max_us.max(us);
    }
    /// Number of times recorded.
    pub fn count(&self) -> u64 {
        self.n
    }
    /// Exact mean of the recorded times, µs (0 when none).
    pub fn mean(&self) -> f64 {
        if self.n == 0 {
            0.0
        } else {
            self.sum_us / self.n as f64
        }
    }
    /// Exact largest recorded time, µs (0 when none).
    pub fn max(&self) -> f64 {
        self.max_us
    }
    /// The q-quantile (0..1), µs, to within the 1 % bin width (bin's geometric centre).
    pub fn quantile(&self, q: f64) -> f64 {
        if self.n == 0 {
            return 0.0;
        }
        let target = ((q.clamp(0.0, 1.0) * self.n as f64).ceil() as u64).max(1);
        let mut acc = 0;
        for (i, c) in self.counts.iter().enumerate() {
            acc += c;
            if acc >= target {
                return (HIST_MIN_US * HIST_RATIO.powf(i as f64 + 0.5)).min(self.max_us);
            }
        }
        self.max_us
    }
}

/// Counters behind [`Strategy::stats`].
#[derive(Debug, Clone, Default)]
pub struct NmpcStats {
    /// Wall-clock solve times, µs ([`SolveReport::solve_time_us`]) of the solves run.
    pub times: TimeHistogram,
    /// OCP solves run (one per braking period with regen possible and compute time granted).
    pub solves: u64,
    /// Braking periods in which the ECU granted no compute time
    /// ([`crate::strategy::SensorFrame::compute_budget_us`] = 0): no solve ran, the fallback
    /// applied; counted in `out_of_time` too.
    pub starved_periods: u64,
    /// Solver iterations summed over all solves.
    pub iterations: u64,
    /// Braking periods whose solve failed and a fallback was applied (previous plan shifted,
    /// or friction only).
    pub fallbacks: u64,
    /// Fallbacks that had no plan left and braked with friction only.
    pub fallbacks_friction_only: u64,
    /// Solves that did not converge but were applied as suboptimal plans
    /// ([`crate::optimizer::solver::SolveOutcome::Suboptimal`]; not fallbacks).
    pub suboptimal_plans: u64,
    /// How the solves ended, by [`SolveStatus`] (`out_of_time` includes the starved periods).
    pub status: StatusCounts,
    /// Braking periods with no regen possible (fade, zero envelope): no solve, T_m = 0.
    pub no_regen_periods: u64,
    /// Braking calls whose `dt_s` was not the settings' period (to 1e-9 of it; a NaN period
    /// counts).
    pub period_mismatches: u64,
    /// Largest predicted violation of the road's slip limit s_max (not the backed-off one) by
    /// an applied plan, slip units; a predicted slip below −1 counts as −1 (locked wheel).
    pub max_slip_violation: f64,
    /// Largest predicted charge-current violation of an applied plan, A.
    pub max_current_violation_a: f64,
}

impl NmpcStats {
    /// Counts one solve: its iterations, time and status.
    pub fn record(&mut self, rep: &SolveReport) {
        self.solves += 1;
        self.iterations += rep.iterations as u64;
        self.times.record(rep.solve_time_us);
        match rep.status {
            SolveStatus::Converged => self.status.converged += 1,
            SolveStatus::Stalled => self.status.stalled += 1,
            SolveStatus::LineSearchFailed => self.status.line_search_failed += 1,
            SolveStatus::MaxIterations => self.status.max_iterations += 1,
            SolveStatus::OutOfTime => self.status.out_of_time += 1,
            SolveStatus::NotFinite => self.status.not_finite += 1,
        }
    }

    /// Counts a braking call whose period `frame_dt_s` is not the controller's `dt_s` (a NaN
    /// one included).
    pub fn count_period(&mut self, frame_dt_s: f64, dt_s: f64) {
        let same = (frame_dt_s - dt_s).abs() <= 1e-9 * dt_s.max(1e-9);
        if !same {
            self.period_mismatches += 1;
        }
    }

    /// Counts a period in which the ECU granted no compute time (not a solve) and returns
    /// the report that stands for it.
    pub fn starved(&mut self) -> SolveReport {
        self.starved_periods += 1;
        self.status.out_of_time += 1;
        SolveReport {
            status: SolveStatus::OutOfTime,
            iterations: 0,
            solve_time_us: 0.0,
            cost: f64::NAN,
            initial_cost: f64::NAN,
            projected_gradient: f64::NAN,
            evaluations: 0,
        }
    }

    /// The `summary.json` statistics of a controller run with `settings`; `paper`: the paper's
    /// controller (its correction (b) defaults to the raw one-step error).
    pub fn controller_stats(&self, settings: &NmpcSettings, paper: bool) -> ControllerStats {
        ControllerStats {
            solves: self.solves,
            iterations_mean: if self.solves > 0 {
                self.iterations as f64 / self.solves as f64
            } else {
                0.0
            },
            fallbacks: self.fallbacks,
            fallbacks_friction_only: self.fallbacks_friction_only,
            suboptimal_plans: self.suboptimal_plans,
            max_slip_violation: self.max_slip_violation.max(0.0),
            max_current_violation_a: self.max_current_violation_a.max(0.0),
            status_counts: self.status,
            no_regen_periods: self.no_regen_periods,
            starved_periods: self.starved_periods,
            period_mismatches: self.period_mismatches,
            solver: settings.solver.name().to_string(),
            hessian: settings.hessian.name().to_string(),
            horizon: settings.horizon,
            dt_s: settings.dt_s,
            error_feedback: settings.error_feedback,
            error_feedback_gain: settings.feedback_gain(paper),
            accept_suboptimal: settings.accept_suboptimal,
            max_iterations: settings.max_iterations,
            prediction_scheme: settings.prediction_scheme.name().to_string(),
            hold_under_abs: settings.hold_under_abs,
        }
    }

    /// Records an applied plan's predicted violations: of the road's slip limit `slip_limit`
    /// by the front slips `slip` (capped at a locked wheel, s = −1: the one-step model has no
    /// wheel lock, its ω may go negative when friction alone exceeds the grip) and of the
    /// instance's charge limit by the regenerated powers `preg` (W).
    pub fn record_violations(&mut self, slip: &[f64], preg: &[f64], slip_limit: f64, p: &OcpParams) {
        for s in slip {
            self.max_slip_violation = self.max_slip_violation.max(-slip_limit - s.max(-1.0));
        }
        for pr in preg {
            self.max_current_violation_a = self.max_current_violation_a.max(pr / p.ocv_v - p.charge_limit_a);
        }
    }

    /// The `summary.json` solve times.
    pub fn solve_times(&self) -> SolveTimes {
        let t = &self.times;
        SolveTimes {
            mean: t.mean(),
            p50: t.quantile(0.5),
            p99: t.quantile(0.99),
            max: t.max(),
        }
    }
}

/// The NMPC strategy. Every buffer is allocated in [`Nmpc::new`].
#[derive(Debug)]
pub struct Nmpc {
    settings: NmpcSettings,
    ocp: Ocp,
    /// The solver, the plan, its warm start and fallback, and the counters.
    planner: Planner<Ocp, 1>,
    model: VehicleModel,
    prev_command: Option<f64>,
    /// (measured state, commanded T_m, demand) of the previous braking period.
    last: Option<([f64; 3], f64, f64)>,
    correction: [f64; 3],
    /// The last instance solved (for replay, benchmarks, debugging).
    last_instance: Option<OcpParams>,
}

impl Nmpc {
    /// The controller calibrated with `model` (its tyre is the model's road: see
    /// [`Nmpc::set_tire`]).
    pub fn new(model: &VehicleModel, settings: NmpcSettings) -> Result<Self> {
        settings.validate()?;
        let n = settings.horizon;
        let ocp = settings.ocp(model);
        let planner = Planner::new(n, Workspace::new(n), &settings);
        Ok(Self {
            settings,
            ocp,
            planner,
            model: model.clone(),
            prev_command: None,
            last: None,
            correction: [0.0; 3],
            last_instance: None,
        })
    }

    /// The settings in force (with any budgets changed by [`Nmpc::set_budget`]).
    pub fn settings(&self) -> &NmpcSettings {
        &self.settings
    }

    /// The OCP (model and cost) the controller solves.
    pub fn ocp(&self) -> &Ocp {
        &self.ocp
    }

    /// Replaces the prediction model's tyre (a road-friction estimate; by default the
    /// controller keeps the road it was built on, so a μ-jump is a model mismatch).
    pub fn set_tire(&mut self, tire: Pacejka) {
        self.ocp.model.tire = tire;
    }

    /// Changes the per-solve budgets (e.g. to test the fallback, or for a real-time-iteration
    /// style run with `max_iterations = 1`).
    ///
    /// # Panics
    /// If `max_iterations` is 0 or `time_budget_us` is not positive.
    pub fn set_budget(&mut self, max_iterations: usize, time_budget_us: f64) {
        assert!(max_iterations >= 1 && time_budget_us > 0.0, "budgets must be positive");
        self.settings.max_iterations = max_iterations;
        self.settings.time_budget_us = Some(time_budget_us);
        self.planner.set_budget(max_iterations, time_budget_us);
    }

    /// The last accepted plan T_m(k..k+N−1), N·m, if any.
    pub fn plan(&self) -> Option<&[f64]> {
        self.planner.plan()
    }

    /// The report of the last solve.
    pub fn last_report(&self) -> Option<&SolveReport> {
        self.planner.last_report()
    }

    /// The last instance solved and the warm start it was solved from.
    pub fn last_instance(&self) -> Option<(&OcpParams, &[f64])> {
        self.last_instance.as_ref().zip(self.planner.last_start())
    }

    /// The output correction d̂ used in the last solve (the one-step error e itself at α = 1).
    pub fn correction(&self) -> [f64; 3] {
        self.correction
    }

    /// The raw counters behind [`Strategy::stats`] and [`Strategy::solve_times`].
    pub fn counters(&self) -> &NmpcStats {
        &self.planner.stats
    }

    /// Forgets the plan, the prediction and the last command (braking ended).
    pub fn reset(&mut self) {
        self.planner.forget();
        self.prev_command = None;
        self.last = None;
        self.correction = [0.0; 3];
    }

    /// The next move from a solve ([`Planner::solve`]; a cold start is full regeneration, the
    /// box's lower bound), or None if the solve failed. `slip_limit` is the road's s_max (the
    /// OCP gets the backed-off one), for the violation statistics. `compute_budget_us` is the
    /// CPU time the ECU grants this period (0: none at all, a starved period).
    fn solve(&mut self, params: &OcpParams, slip_limit: f64, compute_budget_us: f64) -> Option<f64> {
        let n = self.settings.horizon;
        self.last_instance = Some(*params);
        let cold = |guess: &mut [f64]| guess.iter_mut().for_each(|g| *g = params.torque_min_nm);
        // Predicted violations at the returned point (the solver's last evaluation is there).
        let accepted = |ws: &Workspace, stats: &mut NmpcStats| {
            stats.record_violations(&ws.slip[1..=n], &ws.preg[..n], slip_limit, params);
        };
        self.planner
            .solve(&self.ocp, params, compute_budget_us, cold, accepted)
            .map(|u| u[0])
    }
}

impl Strategy for Nmpc {
    fn name(&self) -> &'static str {
        "nmpc"
    }

    fn command(&mut self, input: &SensorFrame) -> BrakeCommand {
        let demand = if input.demand_nm.is_finite() {
            input.demand_nm.max(0.0)
        } else {
            0.0
        };
        if demand <= 0.0 {
            self.reset();
            return BrakeCommand::default();
        }
        self.planner.stats.count_period(input.dt_s, self.settings.dt_s);
        let x0 = [input.v_mps, input.omega_front, input.omega_rear];
        let model = &self.ocp.model;

        // Feedback correction (b): one-step prediction error over the period that passed,
        // filtered by the gain α (1: the error itself).
        let prev_correction = self.correction;
        self.correction = [0.0; 3];
        if self.settings.error_feedback {
            if let Some((x_prev, t_prev, d_prev)) = self.last {
                let dt = if input.dt_s > 0.0 {
                    input.dt_s
                } else {
                    self.settings.dt_s
                };
                let pred = model.predict(x_prev, t_prev, d_prev, dt);
                let e = [x0[0] - pred[0], x0[1] - pred[1], x0[2] - pred[2]];
                if e.iter().all(|v| v.is_finite()) {
                    self.correction = feedback_estimate(prev_correction, e, self.settings.feedback_gain(true));
                }
            }
        }

        let prev_torque = self.prev_command.unwrap_or(if input.motor_torque_nm.is_finite() {
            input.motor_torque_nm
        } else {
            0.0
        });
        let frame = frame_instance(
            model,
            &self.model,
            input,
            demand,
            prev_torque,
            self.correction,
            self.settings.slip_backoff,
        );
        let hard = frame.hard_nm;
        let mut cmd = if frame.lo_nm > -1e-9 || hard <= 1e-9 || !x0.iter().all(|v| v.is_finite()) {
            // Nothing to optimise: no regen possible.
            self.planner.stats.no_regen_periods += 1;
            self.planner.forget();
            0.0
        } else {
            match self.solve(&frame.params, frame.slip_limit, input.compute_budget_us) {
                Some(t) => t,
                // The plan shifted, for at most `fallback_periods`; then friction only.
                None => self.planner.fallback().map_or(0.0, |u| u[0]),
            }
        };
        cmd = cmd.clamp(-hard.max(0.0), 0.0);
        let regen_wheel = self.model.wheel_for_motor(-cmd);
        self.prev_command = Some(cmd);
        self.last = Some((x0, cmd, demand));
        BrakeCommand {
            motor_torque_nm: cmd,
            friction_front_nm: self.model.friction_front(demand, regen_wheel),
            friction_rear_nm: None,
        }
    }

    fn fallbacks(&self) -> u64 {
        self.planner.stats.fallbacks
    }

    fn stats(&self) -> Option<ControllerStats> {
        Some(ControllerStats {
            // The paper's controller solves under ABS whatever the setting.
            hold_under_abs: false,
            ..self.planner.stats.controller_stats(&self.settings, true)
        })
    }

    fn solve_times(&self) -> Option<SolveTimes> {
        Some(self.planner.stats.solve_times())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::strategy::test_support::{input, model as plant};

    /// The histogram's count, exact mean and max, and its quantiles to the 1 % bins; a
    /// negative or non-finite time counts as 0, one beyond 10 s in the last bin.
    #[test]
    fn the_time_histogram_counts_and_places_each_time() {
        let mut h = TimeHistogram::default();
        assert_eq!((h.count(), h.mean(), h.max(), h.quantile(0.5)), (0, 0.0, 0.0, 0.0));
        for us in [10.0, 20.0, 30.0, 1000.0] {
            h.record(us);
        }
        assert_eq!(h.count(), 4);
        assert!((h.mean() - 265.0).abs() < 1e-12 && h.max() == 1000.0);
        for (q, want) in [(0.25, 10.0), (0.5, 20.0), (0.75, 30.0), (1.0, 1000.0)] {
            let got = h.quantile(q);
            assert!((got / want - 1.0).abs() < 0.01, "q {q}: {got} vs {want}");
        }
        h.record(-5.0);
        h.record(f64::NAN);
        assert_eq!((h.count(), h.max()), (6, 1000.0));
        assert!((h.mean() - 1060.0 / 6.0).abs() < 1e-12);
        assert!(h.quantile(0.0) <= HIST_MIN_US * HIST_RATIO);
        // Beyond the last bin's 10 s: counted in it.
        h.record(1e8);
        assert_eq!((h.count(), h.max()), (7, 1e8));
        assert!(h.quantile(1.0) > 9e6 && h.quantile(1.0) <= 1e8);
    }

    /// The counters by hand: each status to its own count, the iterations summed, a starved
    /// period apart from the solves (counted `out_of_time`), the mean iterations per solve.
    #[test]
    fn the_counters_count_each_status_and_the_iterations() {
        let mut st = NmpcStats::default();
        let report = |status, iterations| SolveReport {
            status,
            iterations,
            solve_time_us: 5.0 * iterations as f64,
            cost: 1.0,
            initial_cost: 2.0,
            projected_gradient: 0.0,
            evaluations: iterations,
        };
        let statuses = [
            SolveStatus::Converged,
            SolveStatus::Stalled,
            SolveStatus::LineSearchFailed,
            SolveStatus::MaxIterations,
            SolveStatus::OutOfTime,
            SolveStatus::NotFinite,
        ];
        for (k, &s) in statuses.iter().enumerate() {
            for _ in 0..=k {
                st.record(&report(s, 3 + k));
            }
        }
        let c = st.status;
        assert_eq!(
            [
                c.converged,
                c.stalled,
                c.line_search_failed,
                c.max_iterations,
                c.out_of_time,
                c.not_finite
            ],
            [1, 2, 3, 4, 5, 6]
        );
        assert_eq!(st.solves, 21);
        let iterations: u64 = (0..6u64).map(|k| (k + 1) * (3 + k)).sum();
        assert_eq!(st.iterations, iterations);
        assert_eq!(st.times.count(), 21);
        let starved = st.starved();
        assert_eq!(starved.status, SolveStatus::OutOfTime);
        assert_eq!((st.starved_periods, st.status.out_of_time, st.solves), (1, 6, 21));
        let out = st.controller_stats(&NmpcSettings::default(), true);
        assert!((out.iterations_mean - iterations as f64 / 21.0).abs() < 1e-12);
        assert_eq!((out.solves, out.starved_periods), (21, 1));
        assert_eq!(
            NmpcStats::default()
                .controller_stats(&NmpcSettings::default(), true)
                .iterations_mean,
            0.0
        );
    }

    /// Two braking periods with the wheels measured away from the prediction: the second
    /// instance by hand from its frame (the measured state, the last command, OCV, charge
    /// limit, the backed-off slip limit, the box's bound), its correction (b) = e, the frame
    /// against the model's step from the first period under the command given, over the
    /// frame's period (the controller's for a zero one), α·e with a gain α, none with the
    /// feedback off; the warm start is the first plan shifted. Then the accessors: settings,
    /// budgets, tyre, statistics, solve times, and a low-speed period without regeneration.
    #[test]
    fn the_second_period_solves_its_frame_with_the_one_step_error() {
        let m = plant();
        let demand = 2500.0;
        for (gain, feedback, dt, dt_pred) in [
            (None, true, 0.01, 0.01),
            (Some(0.3), true, 0.01, 0.01),
            (None, false, 0.01, 0.01),
            (None, true, 0.02, 0.02),
            (None, true, 0.0, 0.01),
        ] {
            let s = NmpcSettings {
                error_feedback_gain: gain,
                error_feedback: feedback,
                ..settings()
            };
            let mut c = Nmpc::new(&m, s.clone()).unwrap();
            assert_eq!(c.settings(), &s);
            let mut f1 = input(&m, 20.0, demand);
            f1.motor_torque_nm = -50.0;
            let first = c.command(&f1);
            let plan1 = c.plan().unwrap().to_vec();
            let (p1, start1) = c.last_instance().map(|(p, u)| (*p, u.to_vec())).unwrap();
            assert!(
                start1.iter().all(|&u| u == p1.torque_min_nm),
                "a cold start: {start1:?}"
            );
            assert_eq!(p1.prev_torque_nm, -50.0, "no command yet: the measured motor torque");
            let mut f2 = input(&m, 19.9, demand);
            f2.omega_front *= 0.97;
            f2.omega_rear *= 0.995;
            f2.charge_current_limit_a = 70.0;
            f2.battery_ocv_v = 371.0;
            f2.slip_limit = 0.13;
            f2.dt_s = dt;
            c.command(&f2);
            let (p, start) = c.last_instance().unwrap();
            let shifted: Vec<f64> = (0..plan1.len()).map(|k| plan1[(k + 1).min(plan1.len() - 1)]).collect();
            assert_eq!(start, &shifted[..]);
            assert_eq!(p.x0, [f2.v_mps, f2.omega_front, f2.omega_rear]);
            assert_eq!(p.prev_torque_nm, first.motor_torque_nm);
            assert_eq!((p.demand_nm, p.ocv_v, p.charge_limit_a), (demand, 371.0, 70.0));
            assert!((p.slip_limit - 0.13 * (1.0 - s.slip_backoff)).abs() < 1e-15);
            assert_eq!(
                p.torque_min_nm,
                c.ocp().model.torque_lower_bound(19.9, f2.omega_front, demand)
            );
            let pred = c.ocp().model.predict(p1.x0, first.motor_torque_nm, demand, dt_pred);
            let e = [f2.v_mps - pred[0], f2.omega_front - pred[1], f2.omega_rear - pred[2]];
            assert!(
                e[1].abs() > 1e-2,
                "the wheel is measured away from the prediction: {e:?}"
            );
            let alpha = if feedback { gain.unwrap_or(1.0) } else { 0.0 };
            for (k, (&ek, &dk)) in e.iter().zip(c.correction().iter()).enumerate() {
                assert!(
                    (dk - alpha * ek).abs() <= 1e-9 * (1.0 + ek.abs()),
                    "{gain:?} {feedback} dt {dt}: {dk} vs α·{ek} in {k}"
                );
            }
            assert_eq!(p.correction, c.correction());
            assert_eq!(c.counters().period_mismatches, u64::from(dt != 0.01));
        }
        let mut c = Nmpc::new(&m, settings()).unwrap();
        c.command(&input(&m, 20.0, demand));
        c.set_budget(1, 5e6);
        assert_eq!(
            (c.settings().max_iterations, c.settings().time_budget_us),
            (1, Some(5e6))
        );
        let mut f = input(&m, 19.9, demand);
        f.omega_front *= 0.9;
        c.command(&f);
        assert!(c.last_report().unwrap().iterations <= 1);
        let mut ice = m.tire();
        ice.d = 0.1;
        c.set_tire(ice);
        assert_eq!(c.ocp().model.tire.d, 0.1);
        // The one-iteration solve may or may not have been accepted; two starved periods
        // are two fallbacks more.
        let fallbacks = c.fallbacks();
        assert!(fallbacks <= 1);
        let mut starved = input(&m, 19.8, demand);
        starved.compute_budget_us = 0.0;
        c.command(&starved);
        c.command(&starved);
        assert_eq!(c.fallbacks(), fallbacks + 2);
        // At 0.3 m/s the fade leaves nothing to regenerate: no solve, no motor, counted.
        let solves = c.counters().solves;
        let cmd = c.command(&input(&m, 0.3, demand));
        assert_eq!((cmd.motor_torque_nm, c.counters().solves), (0.0, solves));
        assert_eq!(c.counters().no_regen_periods, 1);
        assert!(c.plan().is_none());
        // A non-finite measurement (the rear wheel) is not solved either.
        let mut bad = input(&m, 15.0, demand);
        bad.omega_rear = f64::NAN;
        let cmd = c.command(&bad);
        assert_eq!((cmd.motor_torque_nm, c.counters().solves), (0.0, solves));
        assert_eq!(c.counters().no_regen_periods, 2);
        let st = c.stats().unwrap();
        assert_eq!((st.solves, st.fallbacks, st.starved_periods), (2, fallbacks + 2, 2));
        assert!(!st.hold_under_abs && st.error_feedback_gain == 1.0);
        let t = c.solve_times().unwrap();
        assert!(t.max > 0.0 && t.mean > 0.0 && t.max >= t.p50, "{t:?}");
    }

    /// The frame's instance: the battery's OCV floored at 1 V and its charge limit at 0 A, the
    /// slip limit the frame's before and after the back-off, the measured state, previous
    /// command and correction as given, T_min the box's; the ECU's hard limit is the demand's
    /// motor torque under a light demand and the regen limit under a heavy one.
    #[test]
    fn the_frame_instance_floors_the_battery_and_takes_the_tighter_regen_limit() {
        let m = plant();
        let c = Nmpc::new(&m, settings()).unwrap();
        let pm = &c.ocp().model;
        let (light, heavy) = (300.0, 20000.0);
        let mut f = input(&m, 15.0, light);
        f.battery_ocv_v = 0.2;
        f.charge_current_limit_a = -4.0;
        f.slip_limit = 0.11;
        let fi = frame_instance(pm, &m, &f, light, -20.0, [0.1, 0.2, 0.3], 0.25);
        let p = fi.params;
        assert_eq!((p.ocv_v, p.charge_limit_a), (1.0, 0.0));
        assert_eq!((fi.slip_limit, p.slip_limit), (0.11, 0.11 * 0.75));
        assert_eq!(p.x0, [f.v_mps, f.omega_front, f.omega_rear]);
        assert_eq!(
            (p.prev_torque_nm, p.correction, p.demand_nm),
            (-20.0, [0.1, 0.2, 0.3], light)
        );
        let lo = pm.torque_lower_bound(f.v_mps, f.omega_front, light);
        assert!(lo < -1e-9);
        assert_eq!((fi.lo_nm, p.torque_min_nm), (lo, lo));
        let f = input(&m, 15.0, heavy);
        let (soft, full) = (
            frame_instance(pm, &m, &f, light, 0.0, [0.0; 3], 0.0).hard_nm,
            frame_instance(pm, &m, &f, heavy, 0.0, [0.0; 3], 0.0).hard_nm,
        );
        assert_eq!(soft, m.motor_for_wheel(light));
        assert_eq!(full, m.max_regen_motor_torque(&f));
        assert!(soft < full && full < m.motor_for_wheel(heavy), "{soft} {full}");
    }

    /// Correction (b) from a non-zero estimate, by hand: d̂ = (1 − α)·d̂_prev + α·e in each of
    /// the three outputs, and e itself, bit for bit, at α = 1.
    #[test]
    fn the_feedback_estimate_moves_a_fraction_alpha_toward_the_error() {
        let (prev, e) = ([1.0, 2.0, -3.0], [5.0, -6.0, 1.0]);
        assert_eq!(feedback_estimate(prev, e, 0.25), [2.0, 0.0, -2.0]);
        assert_eq!(feedback_estimate(prev, e, 0.0), prev);
        let e = [0.1, 0.2, 0.3];
        assert_eq!(feedback_estimate(prev, e, 1.0), e);
    }

    /// The frame's slip limit where it is usable (positive and finite), the calibrated road's
    /// otherwise.
    #[test]
    fn the_slip_limit_is_the_frames_where_usable() {
        let m = plant();
        let mut f = input(&m, 20.0, 1000.0);
        for (frame, want) in [
            (0.12, 0.12),
            (0.0, m.slip_limit()),
            (-0.1, m.slip_limit()),
            (f64::INFINITY, m.slip_limit()),
            (f64::NAN, m.slip_limit()),
        ] {
            f.slip_limit = frame;
            assert_eq!(frame_slip_limit(&f, &m), want, "frame {frame}");
        }
        assert!(m.slip_limit() != 0.12 && m.slip_limit() > 0.0);
    }

    /// A frame of another period is counted, a NaN period too; the controller's own, to
    /// rounding, is not.
    #[test]
    fn a_frame_of_another_period_is_counted() {
        let mut st = NmpcStats::default();
        for (dt, counted) in [
            (0.01, 0),
            (0.01 * (1.0 + 1e-12), 0),
            (0.01 + 1e-9, 1),
            (0.02, 1),
            (0.0, 1),
            (-0.01, 1),
            (f64::NAN, 1),
            (f64::INFINITY, 1),
        ] {
            let before = st.period_mismatches;
            st.count_period(dt, 0.01);
            assert_eq!(st.period_mismatches - before, counted, "dt {dt}");
        }
    }

    /// Default settings (no wall-clock budget: a preempted solve on a loaded machine cannot
    /// fall back and fail tests about the algorithm).
    fn settings() -> NmpcSettings {
        NmpcSettings::default()
    }

    #[test]
    fn histogram_quantiles_within_a_bin() {
        let mut h = TimeHistogram::default();
        for i in 1..=1000 {
            h.record(i as f64);
        }
        assert!((h.mean() - 500.5).abs() < 1e-9);
        assert_eq!(h.max(), 1000.0);
        assert!((h.quantile(0.5) / 500.0 - 1.0).abs() < 0.011, "{}", h.quantile(0.5));
        assert!((h.quantile(0.99) / 990.0 - 1.0).abs() < 0.011, "{}", h.quantile(0.99));
    }

    #[test]
    fn no_demand_gives_zero_and_resets() {
        let p = plant();
        let mut c = Nmpc::new(&p, settings()).unwrap();
        let cmd = c.command(&input(&p, 15.0, 800.0));
        assert!(cmd.motor_torque_nm < 0.0);
        assert!(c.plan().is_some());
        let cmd = c.command(&input(&p, 15.0, 0.0));
        assert_eq!(cmd, BrakeCommand::default());
        assert!(c.plan().is_none());
        // The paper's controller solves under ABS whatever `hold_under_abs` says.
        assert!(settings().hold_under_abs && !c.stats().unwrap().hold_under_abs);
    }

    #[test]
    fn moderate_demand_is_all_regen_and_friction_closes_the_gap() {
        // 800 N·m at 15 m/s: within every limit, so the optimum is full regen
        // (T_m = −800·0.97/8.28 = −93.7 N·m), friction ≈ 0.
        let p = plant();
        let mut c = Nmpc::new(&p, settings()).unwrap();
        let inp = input(&p, 15.0, 800.0);
        let cmd = c.command(&inp);
        assert!((cmd.motor_torque_nm + 800.0 * 0.97 / 8.28).abs() < 1e-6, "{cmd:?}");
        let regen_wheel = -cmd.motor_torque_nm * 8.28 / 0.97;
        assert!((cmd.friction_front_nm - 0.7 * (800.0 - regen_wheel)).abs() < 1e-9);
        let rep = c.last_report().unwrap();
        assert_eq!(rep.status, SolveStatus::Converged, "{rep:?}");
    }
}
