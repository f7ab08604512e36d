//! `nmpc-bbw`: the paper's NMPC with brake-by-wire distribution, the rear friction a decision
//! of its own bounded by ECE R13-H Annex 5 (docs/nmpc.md §9,
//! [`crate::optimizer::bbw_ocp`]). `nmpc` stays the paper's controller (fixed β).
//!
//! Every control period with a braking demand it
//! 1. computes the one-step prediction error e of (v, ω₁, ω₂) as `nmpc` does (feedback
//!    correction (b), off with `error_feedback = false`), averaged with the gain
//!    α = [`crate::optimizer::settings::VARIANT_FEEDBACK_GAIN`] unless the settings give one
//!    (docs/nmpc.md §3);
//! 2. solves the brake-by-wire OCP warm-started from the previous plan shifted by one period
//!    (a cold start is the series split with the rear at β's share of the friction, within
//!    the R13-H window);
//! 3. applies the first move (c₀, r₀): the motor clamped to the ECU's hard limits and the
//!    demand, the rear to the R13-H window, and the front friction the rest of the demand,
//!    T_f1 = T_total − |T_m,wheel| − T_f2. Where that rest would be negative (the OCP keeps
//!    T_f1 ≥ 0 only softly) the rear gives way down to its window's floor, then the motor:
//!    the commanded braking is the demand, exactly. An unconverged solve that improved on its
//!    start is applied as a suboptimal plan (`accept_suboptimal`); a failed solve falls back
//!    to the plan shifted for at most `fallback_periods` periods, then to friction only,
//!    distributed by β within the window.
//!
//! At or below [`LOW_SPEED_HOLD_MPS`] (0.5 m/s, where the regen fade ends and the ABS stops
//! working) with no regeneration possible it does not solve either: the friction is split by β
//! within the window, as friction only.
//!
//! While ABS modulates either axle (`hold_under_abs`, on by default) it does not solve:
//! its prediction has no ABS, and beyond the adhesion its solves fail or run long. It keeps the
//! motor at its last command (the ECU hands regeneration out under ABS) and splits the
//! friction by the fixed proportioning β within the window, so a demand beyond the adhesion
//! does not drive the rear into ABS at the demand's ideal share; the plan is dropped. These
//! periods are the run's ABS time (`braking_quality.abs_active_s`), not solves.
//!
//! With no demand it commands nothing and forgets its plan. Its commands always carry the
//! rear (`BrakeCommand::friction_rear_nm`), so it needs a car whose rear circuit can be driven
//! on its own (`plant::brake`).

use super::nmpc::{feedback_estimate, frame_instance, NmpcStats};
use super::planner::Planner;
use super::{BrakeCommand, ControllerStats, SensorFrame, SolveTimes, Strategy, VehicleModel};
use crate::braking_distribution::AxleGeometry;
use crate::error::Result;
use crate::optimizer::bbw_ocp::{BbwOcp, BbwParams, BbwWorkspace, NU};
use crate::optimizer::ocp::OcpParams;
use crate::optimizer::settings::NmpcSettings;
use crate::optimizer::solver::SolveReport;
use crate::plant::tire::Pacejka;

pub use super::planner::LOW_SPEED_HOLD_MPS;

/// The brake-by-wire NMPC strategy. Every buffer is allocated in [`NmpcBbw::new`].
#[derive(Debug)]
pub struct NmpcBbw {
    settings: NmpcSettings,
    ocp: BbwOcp,
    planner: Planner<BbwOcp, NU>,
    model: VehicleModel,
    /// (motor, rear) of the previous braking period.
    prev_command: Option<[f64; NU]>,
    /// (x_0, u_0 applied, instance) of the previous braking period, for the prediction error.
    last: Option<([f64; 3], [f64; NU], OcpParams)>,
    correction: [f64; 3],
    last_instance: Option<BbwParams>,
}

impl NmpcBbw {
    /// The controller calibrated with `model` (its axle geometry, rear brake and road's tyre).
    pub fn new(model: &VehicleModel, settings: NmpcSettings) -> Result<Self> {
        settings.validate()?;
        let n = settings.horizon;
        let mut ocp = BbwOcp::new(
            settings.ocp(model),
            AxleGeometry::of(&model.config().body),
            model.brake().max_rear_torque_nm(),
        );
        ocp.minimum_rate_rule = settings.bbw_minimum_rate_rule;
        let planner = Planner::new(n, BbwWorkspace::new(n), &settings);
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

    /// The OCP the controller solves.
    pub fn ocp(&self) -> &BbwOcp {
        &self.ocp
    }

    /// The last accepted plan (c₀, r₀, c₁, r₁, …), N·m, if any.
    pub fn plan(&self) -> Option<&[f64]> {
        self.planner.plan()
    }

    /// The report of the last solve.
    pub fn last_report(&self) -> Option<&SolveReport> {
        self.planner.last_report()
    }

    /// The last instance solved.
    pub fn last_instance(&self) -> Option<&BbwParams> {
        self.last_instance.as_ref()
    }

    /// Replaces the prediction model's tyre (a road-friction estimate, as
    /// [`super::nmpc::Nmpc::set_tire`]).
    pub fn set_tire(&mut self, tire: Pacejka) {
        self.ocp.base.model.tire = tire;
    }

    /// The warm (or cold) start the last solve began from, N·m ([`Planner::last_start`]).
    pub fn last_start(&self) -> Option<&[f64]> {
        self.planner.last_start()
    }

    /// The output correction d̂ used in the last solve (docs/nmpc.md §3).
    pub fn correction(&self) -> [f64; 3] {
        self.correction
    }

    /// The raw counters behind [`Strategy::stats`] and [`Strategy::solve_times`].
    pub fn counters(&self) -> &NmpcStats {
        &self.planner.stats
    }

    fn reset(&mut self) {
        self.planner.forget();
        self.prev_command = None;
        self.last = None;
        self.correction = [0.0; 3];
    }

    /// The first move of a successful solve, or None; a cold start is the series split with
    /// the rear at β's share of the friction, within the R13-H window.
    fn solve(&mut self, params: &BbwParams, compute_budget_us: f64) -> Option<[f64; NU]> {
        self.last_instance = Some(*params);
        let n = self.settings.horizon;
        let slip_limit = params.base.slip_limit / (1.0 - self.settings.slip_backoff);
        let m = self.ocp.model();
        let (r_lo, r_hi) = self.ocp.rear_window_nm(params.base.demand_nm);
        let c = params.base.torque_min_nm;
        let rest = (params.base.demand_nm + m.wheel_torque(c)).max(0.0);
        let r = (rest * (1.0 - m.front_share)).clamp(r_lo, r_hi);
        let cold = |guess: &mut [f64]| {
            for u in guess.chunks_exact_mut(NU) {
                u[0] = c;
                u[1] = r;
            }
        };
        let accepted = |ws: &BbwWorkspace, stats: &mut NmpcStats| {
            stats.record_violations(&ws.slip[1..=n], &ws.preg[..n], slip_limit, &params.base);
        };
        self.planner.solve(&self.ocp, params, compute_budget_us, cold, accepted)
    }

    /// The command of a move (c, r) under `demand` (module docs, item 3): (motor, front, rear),
    /// N·m, with motor + front + rear = demand at the wheels and each within its limits.
    fn apply(&self, demand: f64, hard_motor: f64, c: f64, r: f64) -> (f64, f64, f64) {
        let m = self.ocp.model();
        let (r_lo, r_hi) = self.ocp.rear_window_nm(demand);
        let mut motor = c.clamp(-hard_motor.max(0.0), 0.0);
        let mut rear = r.clamp(r_lo, r_hi);
        let rest = demand + m.wheel_torque(motor);
        if rest < rear {
            rear = rest.max(r_lo);
            if rest < rear {
                // The motor gives way so that the front friction is not negative.
                motor = -(demand - rear).max(0.0) / m.wheel_torque(1.0);
            }
        }
        let front = (demand + m.wheel_torque(motor) - rear).max(0.0);
        (motor, front, rear)
    }
}

impl Strategy for NmpcBbw {
    fn name(&self) -> &'static str {
        "nmpc-bbw"
    }

    fn command(&mut self, input: &SensorFrame) -> BrakeCommand {
        let demand = if input.demand_nm.is_finite() {
            input.demand_nm.max(0.0)
        } else {
            0.0
        };
        if demand <= 0.0 {
            self.reset();
            return BrakeCommand {
                friction_rear_nm: Some(0.0),
                ..BrakeCommand::default()
            };
        }
        self.planner.stats.count_period(input.dt_s, self.settings.dt_s);
        let x0 = [input.v_mps, input.omega_front, input.omega_rear];

        // Feedback correction (b): the body's one-step prediction error, filtered by the
        // gain α (1: the error itself).
        let prev_correction = self.correction;
        self.correction = [0.0; 3];
        if self.settings.error_feedback {
            if let Some((x_prev, u_prev, p_prev)) = self.last {
                let ms = self.ocp.base.substeps(&p_prev);
                let (pred, _) = self.ocp.stage(x_prev, u_prev, p_prev.demand_nm, ms);
                let e = [x0[0] - pred[0], x0[1] - pred[1], x0[2] - pred[2]];
                if e.iter().all(|v| v.is_finite()) {
                    self.correction = feedback_estimate(prev_correction, e, self.settings.feedback_gain(false));
                }
            }
        }

        let motor_now = if input.motor_torque_nm.is_finite() {
            input.motor_torque_nm
        } else {
            0.0
        };
        let (prev_c, prev_r) = match self.prev_command {
            Some([c, r]) => (c, r),
            None => (motor_now, 0.0),
        };
        let frame = frame_instance(
            self.ocp.model(),
            &self.model,
            input,
            demand,
            prev_c,
            self.correction,
            self.settings.slip_backoff,
        );
        let (lo, hard) = (frame.lo_nm, frame.hard_nm);
        let params = BbwParams {
            base: frame.params,
            prev_rear_nm: prev_r,
        };
        let abs = input.abs_active[0] || input.abs_active[1];
        let no_regen = lo > -1e-9 || hard <= 1e-9;
        let planned = if !x0.iter().all(|v| v.is_finite()) {
            None
        } else if no_regen && input.v_mps <= LOW_SPEED_HOLD_MPS {
            // Nothing to regenerate, no ABS, the stop's last centimetres (a locked front stays
            // locked whatever the rear does; at standstill the rear decision's cost is flat).
            // No solve: the friction split by β, as friction only.
            self.planner.forget();
            Some([0.0, demand * (1.0 - self.model.brake().front_share)])
        } else if abs && self.settings.hold_under_abs {
            // ABS modulates the friction at the adhesion: no solve (the prediction has no ABS).
            // The motor at its last command (the ECU hands it out) and the friction split by
            // the fixed proportioning β within the window: a demand beyond the adhesion must
            // not drive the rear into ABS at the demand's ideal share (docs/nmpc.md §9.2).
            self.planner.forget();
            let c = self.prev_command.map_or(0.0, |[c, _]| c);
            let rest = (demand + self.ocp.model().wheel_torque(c)).max(0.0);
            Some([c, rest * (1.0 - self.model.brake().front_share)])
        } else {
            match self.solve(&params, input.compute_budget_us) {
                Some(u) => Some(u),
                None => self.planner.fallback(),
            }
        };
        let (c, r) = match planned {
            Some([c, r]) => (c, r),
            // Friction only, by β within the window.
            None => (0.0, demand * (1.0 - self.model.brake().front_share)),
        };
        let (motor, front, rear) = self.apply(demand, hard, c, r);
        if no_regen {
            self.planner.stats.no_regen_periods += 1;
        }
        self.prev_command = Some([motor, rear]);
        self.last = Some((x0, [motor, rear], params.base));
        BrakeCommand {
            motor_torque_nm: motor,
            friction_front_nm: front,
            friction_rear_nm: Some(rear),
        }
    }

    fn fallbacks(&self) -> u64 {
        self.planner.stats.fallbacks
    }

    fn stats(&self) -> Option<ControllerStats> {
        Some(self.planner.stats.controller_stats(&self.settings, false))
    }

    fn solve_times(&self) -> Option<SolveTimes> {
        Some(self.planner.stats.solve_times())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::strategy::test_support::{assert_recorded_violations, input, model as plant, period_then_abs};
    use crate::units::G;

    /// Whatever the solver chooses, motor + front + rear is the demand at the wheels, each
    /// torque has its sign, and the rear stays in the R13-H window.
    #[test]
    fn the_command_is_the_demand_within_the_window() {
        let m = plant();
        let mg_r = m.config().body.mass_kg * G * m.tire_radius_m();
        for (v, z) in [
            (30.0, 0.6),
            (15.0, 0.1),
            (15.0, 0.3),
            (5.0, 0.5),
            (1.0, 0.3),
            (0.3, 0.2),
        ] {
            let demand = z * mg_r;
            let mut c = NmpcBbw::new(&m, NmpcSettings::default()).unwrap();
            let (lo, hi) = c.ocp().rear_window_nm(demand);
            for _ in 0..5 {
                let cmd = c.command(&input(&m, v, demand));
                let rear = cmd.friction_rear_nm.expect("brake-by-wire");
                let total = m.wheel_for_motor(-cmd.motor_torque_nm) + cmd.friction_front_nm + rear;
                assert!(
                    (total - demand).abs() < 1e-6 * demand,
                    "v = {v}, z = {z}: {total} for {demand} ({cmd:?})"
                );
                assert!(cmd.motor_torque_nm <= 0.0 && cmd.friction_front_nm >= 0.0);
                assert!(
                    rear >= lo - 1e-9 && rear <= hi + 1e-9,
                    "z = {z}: rear {rear} outside [{lo}, {hi}]"
                );
            }
        }
    }

    /// While ABS modulates an axle the controller does not solve: the motor stays at its
    /// last command and the friction is split by β within the window; with the hold off it
    /// solves as ever.
    #[test]
    fn under_abs_it_holds_the_fixed_split_without_solving() {
        let m = plant();
        // At z = 0.7 the fixed split's rear share lies inside the window, so the check below
        // is not the window's clamp alone (at 0.5 it is below the window's floor).
        let demand = 0.7 * m.config().body.mass_kg * G * m.tire_radius_m();
        for hold in [true, false] {
            let settings = NmpcSettings {
                hold_under_abs: hold,
                ..NmpcSettings::default()
            };
            let mut c = NmpcBbw::new(&m, settings).unwrap();
            let (first, cmd, solves) = period_then_abs(&mut c, &m, demand, [true, false], hold);
            let rear = cmd.friction_rear_nm.unwrap();
            if hold {
                assert_eq!(solves, 0, "no solve under ABS");
                assert_eq!(cmd.motor_torque_nm, first.motor_torque_nm);
                let rest = demand - m.wheel_for_motor(-cmd.motor_torque_nm);
                let (lo, hi) = c.ocp().rear_window_nm(demand);
                let beta = m.brake().front_share;
                let share = rest * (1.0 - beta);
                assert!(lo < share && share < hi, "{share} in [{lo}, {hi}]");
                assert!((rear - share).abs() < 1e-9, "{cmd:?}");
                assert!(c.plan().is_none());
            } else {
                assert_eq!(solves, 1);
            }
        }
    }

    /// At or below 0.5 m/s with no regeneration possible the controller does not solve: motor
    /// 0 and the friction split by β within the window, the plan dropped; above it it solves.
    #[test]
    fn held_at_low_speed_it_splits_by_beta_without_solving() {
        let m = plant();
        let demand = 0.2 * m.config().body.mass_kg * G * m.tire_radius_m();
        let mut c = NmpcBbw::new(&m, NmpcSettings::default()).unwrap();
        c.command(&input(&m, 1.0, demand));
        let solves = c.counters().solves;
        for v in [LOW_SPEED_HOLD_MPS, 0.3, 0.0] {
            let cmd = c.command(&input(&m, v, demand));
            assert_eq!(c.counters().solves, solves, "no solve at v = {v}");
            assert_eq!(cmd.motor_torque_nm, 0.0);
            let (lo, hi) = c.ocp().rear_window_nm(demand);
            let beta = m.brake().front_share;
            let rear = cmd.friction_rear_nm.unwrap();
            assert!((rear - (demand * (1.0 - beta)).clamp(lo, hi)).abs() < 1e-9, "{cmd:?}");
            assert!((cmd.friction_front_nm + rear - demand).abs() < 1e-9, "{cmd:?}");
            assert!(c.plan().is_none());
        }
        assert_eq!(c.counters().no_regen_periods, 3, "the three held periods");
        c.command(&input(&m, 0.6, demand));
        assert_eq!(c.counters().solves, solves + 1, "moving: a solve");
    }

    /// Error feedback (b): the correction is the measured state minus the one-step prediction
    /// of the last period's state under the move applied, by the OCP's own stage (gain 1; the
    /// variant's default gain takes α of it from zero); off, zero.
    /// Every command carries the rear, with no demand too; a frame of another period is
    /// counted; `set_tire` replaces the prediction's tyre.
    #[test]
    fn correction_is_the_one_step_prediction_error() {
        let m = plant();
        let demand = 0.3 * m.config().body.mass_kg * G * m.tire_radius_m();
        let raw = NmpcSettings {
            error_feedback_gain: Some(1.0),
            ..NmpcSettings::default()
        };
        let mut c = NmpcBbw::new(&m, raw).unwrap();
        let f0 = input(&m, 20.0, demand);
        let cmd = c.command(&f0);
        assert_eq!(c.correction(), [0.0; 3], "no previous period");
        let p0 = *c.last_instance().unwrap();
        let u0 = [cmd.motor_torque_nm, cmd.friction_rear_nm.unwrap()];
        let ms = c.ocp().base.substeps(&p0.base);
        let (pred, _) = c.ocp().stage(p0.base.x0, u0, demand, ms);
        let mut f1 = input(&m, 19.9, demand);
        f1.omega_front = 19.9 * 0.97 / m.tire_radius_m();
        c.command(&f1);
        let e = c.correction();
        let want = [f1.v_mps - pred[0], f1.omega_front - pred[1], f1.omega_rear - pred[2]];
        for k in 0..3 {
            assert!((e[k] - want[k]).abs() < 1e-12, "{e:?} vs {want:?}");
        }
        assert!(e[1].abs() > 1e-3, "the test's ω₁ departs from the prediction");
        assert_eq!(c.last_instance().unwrap().base.correction, e);
        // The variant's own gain: the first estimate from zero is α·e (docs/nmpc.md §3).
        let mut g = NmpcBbw::new(&m, NmpcSettings::default()).unwrap();
        g.command(&f0);
        g.command(&f1);
        for k in 0..3 {
            let want = crate::optimizer::settings::VARIANT_FEEDBACK_GAIN * e[k];
            assert!(
                (g.correction()[k] - want).abs() < 1e-12,
                "{:?} vs α·{e:?}",
                g.correction()
            );
        }
        assert_eq!(g.stats().unwrap().error_feedback_gain, 0.3);
        let mut off = NmpcBbw::new(
            &m,
            NmpcSettings {
                error_feedback: false,
                ..NmpcSettings::default()
            },
        )
        .unwrap();
        off.command(&f0);
        off.command(&f1);
        assert_eq!(off.correction(), [0.0; 3]);
        // No demand: nothing commanded, the rear included, and the plan forgotten.
        let idle = c.command(&input(&m, 19.8, 0.0));
        assert_eq!(idle.friction_rear_nm, Some(0.0));
        assert!(c.plan().is_none() && c.correction() == [0.0; 3]);
        // Another period is counted.
        let mut f2 = input(&m, 19.8, demand);
        f2.dt_s = 0.02;
        c.command(&f2);
        assert_eq!(c.counters().period_mismatches, 1);
        // The tyre: a road estimate reaches the prediction.
        let mut ice = m.tire();
        ice.d = 0.1;
        c.set_tire(ice);
        assert_eq!(c.ocp().model().tire.d, 0.1);
        assert!(c.last_report().is_some());
    }

    /// The instance of a second period by hand from its frame and the first command (last
    /// motor command and rear, OCV, charge limit, the backed-off slip limit, the box's bound);
    /// the first solve starts cold at the series split with the rear at β's share within the
    /// window, the second from the plan shifted; the recorded violations are the plan's,
    /// rolled out again, against the road's limits; two starved periods are two fallbacks,
    /// and the solve times report the solves.
    #[test]
    fn the_instance_the_start_and_the_counters_by_hand() {
        let m = plant();
        // z = 0.9: the cold start's rear share lies inside the window (checked below; at 0.5
        // and 0.7 it is below the window's floor at 20 m/s).
        let demand = 0.9 * m.config().body.mass_kg * G * m.tire_radius_m();
        let mut c = NmpcBbw::new(&m, NmpcSettings::default()).unwrap();
        let mut f1 = input(&m, 20.0, demand);
        f1.motor_torque_nm = -40.0;
        let first = c.command(&f1);
        let p1 = *c.last_instance().unwrap();
        assert_eq!(
            (p1.base.prev_torque_nm, p1.prev_rear_nm),
            (-40.0, 0.0),
            "no command yet"
        );
        let (lo, hi) = c.ocp().rear_window_nm(demand);
        let rest = (demand + c.ocp().model().wheel_torque(p1.base.torque_min_nm)).max(0.0);
        let r_cold = rest * (1.0 - m.brake().front_share);
        assert!(lo < r_cold && r_cold < hi, "{r_cold} in [{lo}, {hi}]");
        let start = c.last_start().unwrap();
        assert!(
            start.chunks_exact(NU).all(|u| u == [p1.base.torque_min_nm, r_cold]),
            "{start:?}"
        );
        let plan1 = c.plan().unwrap().to_vec();
        let mut f2 = input(&m, 19.9, demand);
        f2.omega_front *= 0.8;
        f2.charge_current_limit_a = 5.0;
        f2.battery_ocv_v = 371.0;
        f2.slip_limit = 0.03;
        c.command(&f2);
        let p = *c.last_instance().unwrap();
        assert_eq!(p.base.x0, [f2.v_mps, f2.omega_front, f2.omega_rear]);
        assert_eq!(
            (p.base.prev_torque_nm, p.prev_rear_nm),
            (first.motor_torque_nm, first.friction_rear_nm.unwrap())
        );
        assert_eq!(
            (p.base.demand_nm, p.base.ocv_v, p.base.charge_limit_a),
            (demand, 371.0, 5.0)
        );
        assert!((p.base.slip_limit - 0.03 * 0.95).abs() < 1e-15);
        let bound = c.ocp().model().torque_lower_bound(19.9, f2.omega_front, demand);
        assert_eq!(p.base.torque_min_nm, bound.min(0.0));
        let nd = plan1.len();
        let shifted: Vec<f64> = (0..nd).map(|k| plan1[(k + NU).min(nd - NU + k % NU)]).collect();
        assert_eq!(c.last_start().unwrap(), &shifted[..]);
        let plan = c.plan().expect("a converged solve").to_vec();
        let n = c.ocp().horizon();
        let mut ws = BbwWorkspace::new(n);
        c.ocp().rollout(&p, &plan, &mut ws);
        assert_recorded_violations(c.counters(), &ws.slip[1..=n], &ws.preg, 0.03, 371.0, 5.0);
        let mut starved = input(&m, 19.8, demand);
        starved.compute_budget_us = 0.0;
        c.command(&starved);
        c.command(&starved);
        assert_eq!((c.fallbacks(), c.counters().solves), (2, 2));
        let t = c.solve_times().unwrap();
        assert!(t.max > 0.0 && t.mean > 0.0 && t.max >= t.p50, "{t:?}");
        // Starved with no plan: friction only, split by β (inside the window at z = 0.3).
        let demand = 0.3 * m.config().body.mass_kg * G * m.tire_radius_m();
        let mut c = NmpcBbw::new(&m, NmpcSettings::default()).unwrap();
        let mut f = input(&m, 20.0, demand);
        f.compute_budget_us = 0.0;
        let cmd = c.command(&f);
        let (lo, hi) = c.ocp().rear_window_nm(demand);
        let share = demand * (1.0 - m.brake().front_share);
        assert!(lo < share && share < hi, "{share} in [{lo}, {hi}]");
        assert_eq!((cmd.motor_torque_nm, c.fallbacks()), (0.0, 1));
        assert!((cmd.friction_rear_nm.unwrap() - share).abs() < 1e-9, "{cmd:?}");
        assert!((cmd.friction_front_nm - (demand - share)).abs() < 1e-9, "{cmd:?}");
    }

    /// The projection of a move whose front friction would be negative: the rear gives way to
    /// its floor first, then the motor.
    #[test]
    fn a_negative_front_friction_is_projected_away() {
        let m = plant();
        let c = NmpcBbw::new(&m, NmpcSettings::default()).unwrap();
        let demand = 0.3 * m.config().body.mass_kg * G * m.tire_radius_m();
        let (lo, hi) = c.ocp().rear_window_nm(demand);
        let k = m.wheel_for_motor(1.0);
        // Motor for demand − lo/2 at the wheels, rear at its top: the rest for the rear is
        // lo/2, below its floor, so the rear stops at lo and the motor gives way to demand − lo.
        let motor = -(demand - 0.5 * lo) / k;
        let (mo, f, r) = c.apply(demand, 1e9, motor, hi);
        assert!((r - lo).abs() < 1e-9 && f.abs() < 1e-9, "{mo} {f} {r}");
        assert!((-mo * k - (demand - lo)).abs() < 1e-6);
        // A motor leaving room: the rear drops to what is left, the motor stays.
        let motor = -(demand - 0.5 * (lo + hi)) / k;
        let (mo, f, r) = c.apply(demand, 1e9, motor, hi);
        assert!((mo - motor).abs() < 1e-12 && f.abs() < 1e-9 && (r - 0.5 * (lo + hi)).abs() < 1e-6);
        // A rear outside the window (a fallback plan, a stale one) is clamped into it, the
        // front taking the rest; a motor beyond the hard limit is cut to it.
        let (_, f, r) = c.apply(demand, 1e9, 0.0, 10.0 * hi);
        assert!((r - hi).abs() < 1e-9 && (f - (demand - hi)).abs() < 1e-9, "{f} {r}");
        let (_, f, r) = c.apply(demand, 1e9, 0.0, -5.0);
        assert!((r - lo).abs() < 1e-9 && (f - (demand - lo)).abs() < 1e-9, "{f} {r}");
        let (mo, _, _) = c.apply(demand, 20.0, -300.0, lo);
        assert_eq!(mo, -20.0);
    }
}
