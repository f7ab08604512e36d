//! `nmpc-actuators`: the NMPC with the actuators' dynamics in its prediction and the front
//! friction command as a second decision (docs/nmpc.md §8,
//! [`crate::optimizer::actuator_ocp`]). `nmpc` stays the paper's controller.
//!
//! Every control period with a braking demand it
//! 1. takes the measured motor torque as T_m and its own estimate T̂_f1 of the delivered
//!    front friction: the brake's lag and rate limit ([`crate::plant::brake::FrictionBrake::step`] of its vehicle model, in 1 ms
//!    steps) run on the friction commands it gave (the frame carries no brake-pressure
//!    signal; the ECU's additions during an ABS hand-over or a fault are not in it);
//! 2. computes the one-step prediction error e of (v, ω₁, ω₂) as `nmpc` does (feedback
//!    correction (b), off with `error_feedback = false`), averaged with the gain
//!    α = [`crate::optimizer::settings::VARIANT_FEEDBACK_GAIN`] unless the settings give one
//!    (docs/nmpc.md §3);
//! 3. solves the actuator-aware OCP warm-started from the previous plan shifted by one
//!    period (a cold start is the series split: the motor at its bound, no lead);
//! 4. applies the first move: the motor command c₀ clamped to the ECU's hard limits and the
//!    demand, and the friction command β·(T_total − |T_m,wheel|) + e₀ with the motor torque
//!    actually commanded, so the commanded braking is never below the demand. A failed solve
//!    falls back to the plan shifted for at most `fallback_periods` periods, then to friction
//!    only (T_f1 = β·T_total), and an unconverged descent is applied with
//!    `accept_suboptimal`, as `nmpc` does.
//!
//! It solves also in the periods with no regeneration possible (counted in
//! `no_regen_periods`): the lead still drives the hydraulics, except at or below
//! [`LOW_SPEED_HOLD_MPS`] (0.5 m/s, the end of the regen fade and of the ABS's work): there it
//! does not solve, commands the motor at 0 and no lead, the friction command β·T_total, and
//! drops the plan. (Held at standstill the lead's cost is flat and the solves ran to the
//! iteration budget: 3132 fallbacks on WLTC on snow; below 0.5 m/s a locked wheel cannot be
//! unlocked by the lead.) While ABS modulates
//! either axle (`hold_under_abs`, on by default) it does not solve either: its prediction has
//! no ABS. The motor stays at its last command (the ECU hands regeneration out under ABS) and
//! no lead is commanded, the friction command β·(T_total − |T_m,wheel|); the plan is dropped.
//! With no demand it commands nothing and forgets its plan; T̂_f1 keeps decaying.

use super::nmpc::{feedback_estimate, frame_instance, NmpcStats};
use super::planner::{Planner, LOW_SPEED_HOLD_MPS};
use super::{BrakeCommand, ControllerStats, SensorFrame, SolveTimes, Strategy, VehicleModel};
use crate::error::Result;
use crate::optimizer::actuator_ocp::{ActuatorModel, ActuatorOcp, ActuatorParams, ActuatorWorkspace, NU};
use crate::optimizer::ocp::OcpParams;
use crate::optimizer::settings::NmpcSettings;
use crate::optimizer::solver::SolveReport;
use crate::plant::tire::Pacejka;

/// Step of the friction estimate's integration, s (the brake's lag and rate limit per step,
/// as the plant applies them at its default step).
const OBSERVER_STEP_S: f64 = 1e-3;

/// The actuator-aware NMPC strategy. Every buffer is allocated in [`NmpcActuators::new`].
#[derive(Debug)]
pub struct NmpcActuators {
    settings: NmpcSettings,
    ocp: ActuatorOcp,
    planner: Planner<ActuatorOcp, NU>,
    model: VehicleModel,
    /// (motor command, lead) of the previous braking period.
    prev_command: Option<[f64; NU]>,
    /// (x_0, u_0 applied) of the previous braking period, for the prediction error.
    last: Option<([f64; 5], [f64; NU], OcpParams)>,
    correction: [f64; 3],
    friction_estimate_nm: f64,
    last_instance: Option<ActuatorParams>,
}

impl NmpcActuators {
    /// The controller calibrated with `model` (its actuators and its road's tyre).
    pub fn new(model: &VehicleModel, settings: NmpcSettings) -> Result<Self> {
        settings.validate()?;
        let n = settings.horizon;
        let ocp = ActuatorOcp::new(settings.ocp(model), settings.actuator_weights, ActuatorModel::of(model));
        let planner = Planner::new(n, ActuatorWorkspace::new(n), &settings);
        Ok(Self {
            settings,
            ocp,
            planner,
            model: model.clone(),
            prev_command: None,
            last: None,
            correction: [0.0; 3],
            friction_estimate_nm: 0.0,
            last_instance: None,
        })
    }

    /// The OCP the controller solves.
    pub fn ocp(&self) -> &ActuatorOcp {
        &self.ocp
    }

    /// The last accepted plan (c₀, e₀, c₁, e₁, …), N·m, if any.
    pub fn plan(&self) -> Option<&[f64]> {
        self.planner.plan()
    }

    /// The report of the last solve.
    pub fn last_report(&self) -> Option<&SolveReport> {
        self.planner.last_report()
    }

    /// The last instance solved.
    pub fn last_instance(&self) -> Option<&ActuatorParams> {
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

    /// The controller's estimate of the delivered front friction T̂_f1, N·m.
    pub fn friction_estimate_nm(&self) -> f64 {
        self.friction_estimate_nm
    }

    /// Advances T̂_f1 over `dt` under the front friction command `command_nm`.
    fn observe_friction(&mut self, command_nm: f64, dt: f64) {
        let steps = (dt / OBSERVER_STEP_S).round().max(1.0) as usize;
        let h = dt / steps as f64;
        for _ in 0..steps {
            self.friction_estimate_nm = self.model.brake().step(self.friction_estimate_nm, command_nm, h);
        }
    }

    fn reset(&mut self) {
        self.planner.forget();
        self.prev_command = None;
        self.last = None;
        self.correction = [0.0; 3];
    }

    /// The first move of a successful solve, or None; a cold start is the series split (the
    /// motor at its bound, no lead).
    fn solve(&mut self, params: &ActuatorParams, compute_budget_us: f64) -> Option<[f64; NU]> {
        self.last_instance = Some(*params);
        let n = self.settings.horizon;
        let slip_limit = params.base.slip_limit / (1.0 - self.settings.slip_backoff);
        let cold = |guess: &mut [f64]| {
            for u in guess.chunks_exact_mut(NU) {
                u[0] = params.base.torque_min_nm;
                u[1] = 0.0;
            }
        };
        let accepted = |ws: &ActuatorWorkspace, stats: &mut NmpcStats| {
            stats.record_violations(&ws.slip[1..=n], &ws.preg[..n], slip_limit, &params.base);
        };
        self.planner.solve(&self.ocp, params, compute_budget_us, cold, accepted)
    }
}

impl Strategy for NmpcActuators {
    fn name(&self) -> &'static str {
        "nmpc-actuators"
    }

    fn command(&mut self, input: &SensorFrame) -> BrakeCommand {
        let dt = if input.dt_s > 0.0 && input.dt_s.is_finite() {
            input.dt_s
        } else {
            self.settings.dt_s
        };
        let demand = if input.demand_nm.is_finite() {
            input.demand_nm.max(0.0)
        } else {
            0.0
        };
        if demand <= 0.0 {
            self.reset();
            self.observe_friction(0.0, dt);
            return BrakeCommand::default();
        }
        self.planner.stats.count_period(input.dt_s, self.settings.dt_s);
        let motor_now = if input.motor_torque_nm.is_finite() {
            input.motor_torque_nm
        } else {
            0.0
        };
        let x0 = [input.v_mps, input.omega_front, input.omega_rear];
        let x0_full = [x0[0], x0[1], x0[2], motor_now, self.friction_estimate_nm];

        // Feedback correction (b): the body's one-step prediction error, filtered by the
        // gain α (1: the error itself).
        let prev_correction = self.correction;
        self.correction = [0.0; 3];
        if self.settings.error_feedback {
            if let Some((x_prev, u_prev, p_prev)) = self.last {
                let ms = self.ocp.base.substeps(&p_prev);
                let (pred, _, _, _) = self.ocp.stage(x_prev, u_prev, p_prev.demand_nm, ms);
                let e = [x0[0] - pred[0], x0[1] - pred[1], x0[2] - pred[2]];
                if e.iter().all(|v| v.is_finite()) {
                    self.correction = feedback_estimate(prev_correction, e, self.settings.feedback_gain(false));
                }
            }
        }

        let (prev_c, prev_e) = match self.prev_command {
            Some([c, e]) => (c, e),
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
        let params = ActuatorParams {
            base: frame.params,
            motor_nm: motor_now,
            friction_nm: self.friction_estimate_nm,
            prev_lead_nm: prev_e,
        };
        let no_regen = lo > -1e-9 || hard <= 1e-9;
        let planned = if !x0_full.iter().all(|v| v.is_finite()) {
            None
        } else if no_regen && input.v_mps <= LOW_SPEED_HOLD_MPS {
            // Nothing to regenerate, no ABS, the stop's last centimetres: no solve, motor 0,
            // no lead (β·T_total).
            self.planner.forget();
            Some([0.0, 0.0])
        } else if self.settings.hold_under_abs && (input.abs_active[0] || input.abs_active[1]) {
            // ABS modulates the friction at the adhesion, which the prediction does not model
            // (its solves there run to the budget). No solve: the motor at its last command
            // (the ECU hands it out) and no lead.
            self.planner.forget();
            Some([prev_c, 0.0])
        } else {
            match self.solve(&params, input.compute_budget_us) {
                Some(u) => Some(u),
                None => self.planner.fallback(),
            }
        };
        // The move in the OCP's own terms (c, e), and the friction command it makes.
        let (motor, lead) = match planned {
            Some([c, e]) => (c.clamp(-hard.max(0.0), 0.0), e.max(0.0)),
            None => (0.0, 0.0),
        };
        let friction = self
            .ocp
            .friction_command(demand, motor, lead)
            .clamp(0.0, self.ocp.actuators.brake_max_nm);
        if no_regen {
            self.planner.stats.no_regen_periods += 1;
        }
        self.prev_command = Some([motor, lead]);
        self.last = Some((x0_full, [motor, lead], params.base));
        self.observe_friction(friction, dt);
        BrakeCommand {
            motor_torque_nm: motor,
            friction_front_nm: friction,
            friction_rear_nm: None,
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

    /// The friction estimate is the brake's first-order lag run on the strategy's own
    /// commands: after one 10 ms period from zero, F·(1 − e^{−Δt/τ_h}) (the rate limit not
    /// binding, asserted), and with no demand it decays by e^{−Δt/τ_h}. (Where the rate limit
    /// does not bind, ten 1 ms steps equal one 10 ms step exactly; the 1 ms steps matter only
    /// where it binds in part, which this test does not reach.)
    #[test]
    fn friction_estimate_follows_the_commands_through_the_hydraulic_lag() {
        let m = plant();
        let mut c = NmpcActuators::new(&m, NmpcSettings::default()).unwrap();
        let frame = input(&m, 15.0, 2500.0);
        let cmd = c.command(&frame);
        let b = m.brake();
        let f = cmd.friction_front_nm;
        assert!(f > 0.0, "{cmd:?}");
        let a1 = 1.0 - (-OBSERVER_STEP_S / b.time_constant_s).exp();
        assert!(
            a1 * f < b.rate_limit_nmps * OBSERVER_STEP_S,
            "the rate limit binds: pick a smaller demand"
        );
        let decay = (-frame.dt_s / b.time_constant_s).exp();
        let expected = f * (1.0 - decay);
        assert!(
            (c.friction_estimate_nm() - expected).abs() < 1e-9 * f,
            "{} vs {expected}",
            c.friction_estimate_nm()
        );
        let cmd = c.command(&input(&m, 15.0, 0.0));
        assert_eq!(cmd, BrakeCommand::default());
        assert!((c.friction_estimate_nm() - expected * decay).abs() < 1e-9 * f);
        assert!(c.plan().is_none());
    }

    /// While ABS modulates an axle the controller does not solve: the motor stays at its last
    /// command, no lead, the friction command β·(T_total − |T_m,wheel|); with the hold off it
    /// solves as ever.
    #[test]
    fn under_abs_it_holds_the_motor_and_commands_no_lead_without_solving() {
        let m = plant();
        let demand = 2500.0;
        let beta = m.brake().front_share;
        for hold in [true, false] {
            let settings = NmpcSettings {
                hold_under_abs: hold,
                ..NmpcSettings::default()
            };
            let mut c = NmpcActuators::new(&m, settings).unwrap();
            let (first, cmd, solves) = period_then_abs(&mut c, &m, demand, [false, true], hold);
            assert!(first.motor_torque_nm < 0.0, "{first:?}");
            if hold {
                assert_eq!(solves, 0, "no solve under ABS");
                assert_eq!(cmd.motor_torque_nm, first.motor_torque_nm);
                let rest = demand - m.wheel_for_motor(-cmd.motor_torque_nm);
                assert!((cmd.friction_front_nm - beta * rest).abs() < 1e-9, "{cmd:?}");
                assert!(c.plan().is_none());
            } else {
                assert_eq!(solves, 1);
            }
        }
    }

    /// At or below 0.5 m/s with no regeneration possible the controller does not solve: motor
    /// 0, no lead, the friction command β·T_total, the plan dropped; above it it solves.
    #[test]
    fn held_at_low_speed_it_commands_beta_demand_without_solving() {
        let m = plant();
        let demand = 600.0;
        let mut c = NmpcActuators::new(&m, NmpcSettings::default()).unwrap();
        c.command(&input(&m, 1.0, demand));
        let solves = c.counters().solves;
        for v in [LOW_SPEED_HOLD_MPS, 0.3, 0.0] {
            let cmd = c.command(&input(&m, v, demand));
            assert_eq!(c.counters().solves, solves, "no solve at v = {v}");
            assert_eq!(cmd.motor_torque_nm, 0.0);
            let beta = m.brake().front_share;
            assert!((cmd.friction_front_nm - beta * demand).abs() < 1e-9, "{cmd:?}");
            assert!(c.plan().is_none());
        }
        assert_eq!(c.counters().no_regen_periods, 3, "the three held periods");
        assert_eq!(c.counters().fallbacks, 0);
        c.command(&input(&m, 0.6, demand));
        assert_eq!(c.counters().solves, solves + 1, "moving: a solve");
    }

    /// Two braking periods with the motor and wheels measured away from the plan: the
    /// instance of the second is built by hand from its frame and the first period's
    /// command (last motor command and lead, T̂_f1, the box's stage-0 bound, the backed-off
    /// slip limit, OCV and charge limit), and its correction (b) is α·e with e the frame
    /// against [`ActuatorOcp::stage`] run from the first period's state under the command
    /// it applied: α = 0.3 by default, e itself with gain 1, none with the feedback off. The
    /// first solve starts cold, the second from the first plan shifted; `set_tire` replaces
    /// the prediction's tyre.
    #[test]
    fn the_second_period_solves_its_frame_with_the_filtered_one_step_error() {
        let m = plant();
        let demand = 2500.0;
        for (gain, feedback) in [(None, true), (Some(1.0), true), (None, false)] {
            let settings = NmpcSettings {
                error_feedback_gain: gain,
                error_feedback: feedback,
                ..NmpcSettings::default()
            };
            let mut c = NmpcActuators::new(&m, settings.clone()).unwrap();
            let mut f1 = input(&m, 20.0, demand);
            f1.motor_torque_nm = -50.0;
            let first = c.command(&f1);
            // The first solve starts cold (the series split: the motor at its bound, no lead).
            let lo1 = c.last_instance().unwrap().base.torque_min_nm;
            let start = c.last_start().unwrap();
            assert!(start.chunks_exact(NU).all(|u| u == [lo1, 0.0]), "{start:?}");
            let plan1 = c.plan().unwrap().to_vec();
            let x1 = [f1.v_mps, f1.omega_front, f1.omega_rear, -50.0, 0.0];
            let ocp = c.ocp().clone();
            let lead = first.friction_front_nm - ocp.friction_command(demand, first.motor_torque_nm, 0.0);
            assert!(lead >= 0.0 && first.motor_torque_nm < 0.0, "{first:?}");
            let estimate = c.friction_estimate_nm();
            assert!(estimate > 0.0);

            let mut f2 = input(&m, 19.9, demand);
            f2.omega_front *= 0.97;
            f2.omega_rear *= 0.995;
            f2.motor_torque_nm = -65.0;
            f2.charge_current_limit_a = 70.0;
            f2.battery_ocv_v = 371.0;
            f2.slip_limit = 0.13;
            c.command(&f2);
            assert!(c.last_report().unwrap().iterations > 0);
            // The second starts warm: the first plan shifted by one period, its last stage
            // repeated.
            let nd = plan1.len();
            let shifted: Vec<f64> = (0..nd).map(|k| plan1[(k + NU).min(nd - NU + k % NU)]).collect();
            assert_eq!(c.last_start().unwrap(), &shifted[..]);
            let p = *c.last_instance().unwrap();
            let b = p.base;
            assert_eq!(b.x0, [f2.v_mps, f2.omega_front, f2.omega_rear]);
            assert_eq!(b.prev_torque_nm, first.motor_torque_nm);
            assert!((p.prev_lead_nm - lead).abs() < 1e-9, "{} vs {lead}", p.prev_lead_nm);
            assert_eq!((p.motor_nm, p.friction_nm), (-65.0, estimate));
            assert_eq!((b.demand_nm, b.ocv_v, b.charge_limit_a), (demand, 371.0, 70.0));
            assert!((b.slip_limit - 0.13 * (1.0 - settings.slip_backoff)).abs() < 1e-15);
            let lo = ocp.model().torque_lower_bound(f2.v_mps, f2.omega_front, demand);
            assert_eq!(b.torque_min_nm, lo.min(0.0));
            assert!(b.torque_min_nm < 0.0);

            let ms = ocp.base.substeps(&p.base);
            let pred = ocp.stage(x1, [first.motor_torque_nm, lead], demand, ms).0;
            let e = [f2.v_mps - pred[0], f2.omega_front - pred[1], f2.omega_rear - pred[2]];
            assert!(
                e[1].abs() > 0.5,
                "the wheel is measured away from the prediction: {e:?}"
            );
            let alpha = match (feedback, gain) {
                (false, _) => 0.0,
                (true, Some(g)) => g,
                (true, None) => 0.3,
            };
            for (k, (&ek, &dk)) in e.iter().zip(c.correction().iter()).enumerate() {
                let expected = alpha * ek;
                assert!(
                    (dk - expected).abs() <= 1e-9 * (1.0 + ek.abs()),
                    "gain {gain:?}, feedback {feedback}: correction {dk} vs {expected} in {k}"
                );
            }
            assert_eq!(b.correction, c.correction(), "the solve used it");
            // A road estimate reaches the prediction.
            let mut ice = m.tire();
            ice.d = 0.1;
            c.set_tire(ice);
            assert_eq!(c.ocp().model().tire.d, 0.1);
        }
    }

    /// The violations a solve records are its plan's predicted ones against the road's slip
    /// limit (not the backed-off limit the OCP is given) and the charge limit: recomputed
    /// here by rolling the plan out on the instance solved.
    #[test]
    fn recorded_violations_are_the_plans_against_the_roads_limits() {
        let m = plant();
        let mut c = NmpcActuators::new(&m, NmpcSettings::default()).unwrap();
        let mut f = input(&m, 10.0, 4000.0);
        f.omega_front *= 0.75;
        f.slip_limit = 0.03;
        f.charge_current_limit_a = 5.0;
        c.command(&f);
        let p = *c.last_instance().unwrap();
        let plan = c.plan().expect("a converged solve").to_vec();
        let n = c.ocp().horizon();
        let mut ws = ActuatorWorkspace::new(n);
        c.ocp().rollout(&p, &plan, &mut ws);
        assert_recorded_violations(c.counters(), &ws.slip[1..=n], &ws.preg, 0.03, p.base.ocv_v, 5.0);
    }

    /// The friction estimate integrates the brake in 1 ms steps, as the plant does at its
    /// default step: where the rate limit binds for part of the period (a 2500 N·m step: ṙ_h
    /// binds while the lag's 1 ms step exceeds it, about the first 3 ms), one 10 ms step of
    /// the same lag gives another torque.
    #[test]
    fn friction_estimate_integrates_the_rate_limit_in_the_plants_steps() {
        let m = plant();
        let mut c = NmpcActuators::new(&m, NmpcSettings::default()).unwrap();
        let (b, f) = (m.brake(), 2500.0);
        let mut fine = 0.0;
        for _ in 0..10 {
            fine = b.step(fine, f, 1e-3);
        }
        let coarse = b.step(0.0, f, 1e-2);
        assert!(
            (fine - coarse).abs() > 1.0,
            "the rate limit binds in part: {fine} vs {coarse} N·m"
        );
        c.observe_friction(f, 0.01);
        assert!(
            (c.friction_estimate_nm() - fine).abs() < 1e-9 * f,
            "{} vs {fine}",
            c.friction_estimate_nm()
        );
    }

    /// The friction estimate advances over the frame's own period, 1 ms steps of the brake
    /// under the command given: 20 ms for a 20 ms frame; the controller's 10 ms for a frame
    /// whose period is zero, negative or NaN. Each is counted as a frame of another period.
    #[test]
    fn the_frames_period_drives_the_friction_estimate() {
        let m = plant();
        let b = m.brake();
        for (dt, steps, mismatches) in [(0.02, 20, 1), (0.0, 10, 1), (-0.01, 10, 1), (f64::NAN, 10, 1)] {
            let mut c = NmpcActuators::new(&m, NmpcSettings::default()).unwrap();
            let mut f = input(&m, 15.0, 2500.0);
            f.dt_s = dt;
            let cmd = c.command(&f);
            let mut want = 0.0;
            for _ in 0..steps {
                want = b.step(want, cmd.friction_front_nm, 1e-3);
            }
            assert!(cmd.friction_front_nm > 0.0);
            assert!(
                (c.friction_estimate_nm() - want).abs() < 1e-9 * cmd.friction_front_nm,
                "dt {dt}: {} vs {want}",
                c.friction_estimate_nm()
            );
            assert_eq!(c.counters().period_mismatches, mismatches, "dt {dt}");
        }
    }

    /// A period starved of compute time is a fallback (friction only with no plan), counted
    /// by [`Strategy::fallbacks`]; the solve times report the solves that ran.
    #[test]
    fn a_starved_period_falls_back_and_solve_times_report_the_solves() {
        let m = plant();
        let mut c = NmpcActuators::new(&m, NmpcSettings::default()).unwrap();
        let mut f = input(&m, 20.0, 2500.0);
        f.compute_budget_us = 0.0;
        let cmd = c.command(&f);
        assert_eq!((c.fallbacks(), c.counters().solves), (1, 0));
        assert_eq!(cmd.motor_torque_nm, 0.0);
        assert!((cmd.friction_front_nm - m.brake().front_share * 2500.0).abs() < 1e-9);
        c.command(&f);
        assert_eq!((c.fallbacks(), c.counters().solves), (2, 0));
        c.command(&input(&m, 20.0, 2500.0));
        assert_eq!((c.fallbacks(), c.counters().solves), (2, 1));
        let t = c.solve_times().unwrap();
        assert!(t.max > 0.0 && t.mean > 0.0 && t.max >= t.p50, "{t:?}");
    }

    /// Whatever the solver chooses, the commanded braking at the wheels (the motor's
    /// regenerative wheel torque plus the friction command over β) is never below the demand.
    #[test]
    fn commanded_braking_never_falls_below_the_demand() {
        let m = plant();
        let beta = m.brake().front_share;
        for (v, demand) in [
            (30.0, 4500.0),
            (15.0, 800.0),
            (5.0, 3000.0),
            (1.0, 2000.0),
            (0.3, 1500.0),
        ] {
            let mut c = NmpcActuators::new(&m, NmpcSettings::default()).unwrap();
            for _ in 0..5 {
                let cmd = c.command(&input(&m, v, demand));
                let commanded = m.wheel_for_motor(-cmd.motor_torque_nm) + cmd.friction_front_nm / beta;
                assert!(
                    commanded >= demand - 1e-6,
                    "v = {v}: {commanded} N·m commanded for {demand} ({cmd:?})"
                );
                assert!(cmd.motor_torque_nm <= 0.0 && cmd.friction_front_nm >= 0.0);
            }
        }
    }
}
