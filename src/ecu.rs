//! The brake ECU: everything between the sensors and the actuators in one control period.
//!
//! Per period Δt it
//! 1. lets the [`Supervisor`] check the sensor frame (a latched fault withdraws regeneration
//!    and the strategy is no longer consulted);
//! 2. asks the blending [`Strategy`] for T_m and T_f1 while healthy, and arbitrates (the
//!    supervisor's friction handover when degraded; a non-finite command is replaced by
//!    friction for the whole demand);
//! 3. hands regeneration over to friction while ABS modulates an axle (the withdrawn wheel
//!    torque goes to the friction brakes by β, as eq. 11 would place it) and back after, and
//!    compensates a degraded motor: the torque it is measured not to deliver against the
//!    supervisor's model of its response goes to friction as well;
//! 4. slows a withdrawal of regeneration to the friction brakes' response
//!    (`calibration.regen_withdrawal_follows_friction`, on by default): when the strategy
//!    hands motor torque to friction faster than the hydraulic lag τ_h lets friction build up
//!    (a slip cut-back on a wrong wheel speed, a hand-over), the motor keeps braking the part
//!    of the demand its model of the friction brakes says is not there yet, within the motor's
//!    limits and the fade and never above what it braked the period before, so that a
//!    withdrawal never leaves the demand short (issue 10). Not under ABS, whose handover above
//!    has its own rate, nor in the degraded mode;
//! 5. runs traction control on the driven front axle for a drive demand;
//! 6. sends one [`ActuatorCommand`] and updates the supervisor's model of the motor response.
//!
//! It sees the car only through [`SensorFrame`]s and its [`VehicleModel`]: it runs as well
//! on recorded sensor data as in the closed loop.

use crate::braking_distribution::AxleGeometry;
use crate::plant::tire::slip;
use crate::plant::ActuatorCommand;
use crate::sensor_frame::SensorFrame;
use crate::strategy::{BrakeCommand, Strategy};
use crate::supervisor::Supervisor;
use crate::vehicle_model::VehicleModel;

/// Rate at which the brake ECU withdraws regeneration while ABS is active, 1/s: the motor's
/// share ramps to zero in 0.1 s (about the hydraulic response) and friction takes it over.
pub const ABS_HANDOVER_OUT_PER_S: f64 = 10.0;
/// Rate at which regeneration comes back after ABS ends, 1/s.
pub const ABS_HANDOVER_IN_PER_S: f64 = 1.0;
/// Traction control: drive torque is cut linearly from this front slip ...
pub const TCS_SLIP_ON: f64 = 0.05;
/// ... to zero at this one (a production-like threshold; the driver model alone would spin the
/// driven wheels on snow and ice), dimensionless.
pub const TCS_SLIP_FULL: f64 = 0.15;
/// Rate at which the traction-control factor recovers, 1/s.
pub const TCS_RECOVERY_PER_S: f64 = 2.0;

/// What the ECU decided in one control period.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct EcuOutput {
    /// The command sent to the actuators (motor torque T_m, N·m, < 0 generating; front
    /// friction T_f1 ≥ 0, N·m).
    pub command: ActuatorCommand,
    /// Regenerative motor command after the ABS handover and the withdrawal floor, N·m ≤ 0
    /// (0 without a braking demand): the braking part of `command.motor_torque_nm`.
    pub motor_brake_nm: f64,
}

/// The brake ECU's state: supervisor, ABS handover factor, traction-control factor.
#[derive(Debug, Clone)]
pub struct BrakeEcu {
    model: VehicleModel,
    supervisor: Supervisor,
    /// Share of the strategy's regeneration let through, fraction (1: all; 0 under ABS).
    handover: f64,
    /// Share of the drive torque let through by traction control, fraction.
    tcs: f64,
    fallbacks_seen: u64,
    /// The ECU's model of the friction torques (front, rear) the brakes deliver, N·m: the
    /// commands sent through the brake's first-order lag and rate limit, one period at a time
    /// (the rear by β, or its own circuit under brake-by-wire). It does not see the ABS's
    /// pressure release, so after an ABS cycle it may expect more friction than there is: the
    /// floor then holds less regeneration, never more.
    friction_model_nm: [f64; 2],
    /// The regenerative motor command sent last period, N·m ≤ 0 (0 when not braking).
    last_motor_brake_nm: f64,
    /// `calibration.regen_withdrawal_follows_friction`.
    withdrawal_follows_friction: bool,
    /// The axle geometry of the distribution rules (brake-by-wire commands).
    geometry: AxleGeometry,
}

impl BrakeEcu {
    /// An ECU calibrated with `model`: healthy, regeneration and drive fully let through.
    pub fn new(model: &VehicleModel) -> Self {
        Self {
            model: model.clone(),
            supervisor: Supervisor::new(model),
            handover: 1.0,
            tcs: 1.0,
            fallbacks_seen: 0,
            friction_model_nm: [0.0; 2],
            last_motor_brake_nm: 0.0,
            withdrawal_follows_friction: model.calibration().regen_withdrawal_follows_friction,
            geometry: AxleGeometry::of(&model.config().body),
        }
    }

    /// Regenerative motor torque magnitude (N·m ≥ 0, motor shaft) below which the motor may not
    /// fall this period while regeneration is withdrawn: the wheel torque the friction brakes
    /// are not expected to deliver yet, T_total − T_f,model (`friction_total_nm` = the
    /// model's front plus rear friction at the period's end), converted to the motor
    /// (|T_m| = T_wheel·η_g/i_t), and never more than the motor braked the period before
    /// (the floor only slows a withdrawal, it never adds regeneration the strategy did not
    /// use) nor more than the motor may give now ([`VehicleModel::max_regen_motor_torque`]:
    /// envelope, BMS charge power, low-speed fade).
    fn withdrawal_floor(&self, t_total_nm: f64, friction_total_nm: f64, frame: &SensorFrame) -> f64 {
        if self.supervisor.motor_limited() {
            // A motor seen not to achieve its command: its deficit already goes to friction.
            return 0.0;
        }
        let m = &self.model;
        let gap = (t_total_nm - friction_total_nm).max(0.0);
        let wanted = m.motor_for_wheel(gap).min(-self.last_motor_brake_nm);
        m.regen_motor_torque_up_to(frame, wanted).max(0.0)
    }

    /// The supervisor (its detections, its mode).
    pub fn supervisor(&self) -> &Supervisor {
        &self.supervisor
    }

    /// One control period: the frame `frame` (its `demand_nm` is the braking demand T_total
    /// ≥ 0 at the wheels, N·m), the driver's traction force demand `drive_force_n` (N, > 0
    /// accelerating; used only without a braking demand) and the strategy to consult.
    pub fn control(&mut self, frame: &SensorFrame, drive_force_n: f64, strategy: &mut dyn Strategy) -> EcuOutput {
        let m = &self.model;
        let beta = m.brake().front_share;
        let t_total = frame.demand_nm;
        // The supervisor checks the measurements; once a fault is latched the strategy is no
        // longer consulted and friction takes over (supervisor docs).
        let abs_now = frame.abs_active[0] || frame.abs_active[1];
        self.supervisor.check(frame, abs_now);
        let asked = if self.supervisor.degraded() {
            None
        } else {
            Some(strategy.command(frame))
        };
        if strategy.fallbacks() > self.fallbacks_seen {
            self.fallbacks_seen = strategy.fallbacks();
            self.supervisor
                .note(frame.time_s, "controller fell back (solve failed or out of budget)");
        }
        let mut brake = self.supervisor.arbitrate(frame, asked);
        // A broken command never reaches the actuators: friction takes the demand.
        if !(brake.motor_torque_nm.is_finite()
            && brake.friction_front_nm.is_finite()
            && brake.friction_rear_nm.is_none_or(f64::is_finite))
        {
            brake.motor_torque_nm = 0.0;
            brake.friction_front_nm = beta * t_total;
            brake.friction_rear_nm = None;
        }
        // Wheel torque the ECU adds to friction in place of the motor's: by β to the front
        // command under the fixed proportioning (the rear follows by itself), to the front
        // alone under brake-by-wire (the motor's own axle; the rear keeps the distribution the
        // strategy chose within R13-H's window).
        let add_friction = |brake: &mut BrakeCommand, wheel_nm: f64| {
            if brake.friction_rear_nm.is_some() {
                brake.friction_front_nm += wheel_nm;
            } else {
                brake.friction_front_nm += beta * wheel_nm;
            }
        };
        // ABS handover: regeneration ramps out while ABS modulates an axle, back in after.
        let dt = frame.dt_s;
        self.handover = if abs_now {
            (self.handover - ABS_HANDOVER_OUT_PER_S * dt).max(0.0)
        } else {
            (self.handover + ABS_HANDOVER_IN_PER_S * dt).min(1.0)
        };
        let asked_motor = brake.motor_torque_nm.min(0.0);
        let mut motor_brake = asked_motor * self.handover;
        let withdrawn = m.motor_wheel_torque(motor_brake) - m.motor_wheel_torque(asked_motor);
        add_friction(&mut brake, withdrawn.max(0.0));
        // Torque compensation: what the motor does not deliver of what the ECU's model of its
        // response expects (beyond a 1 N·m deadband, or all of it once the supervisor has seen
        // the motor fail) goes to the friction brakes by β. Not in the degraded mode, whose
        // friction command is already the whole demand.
        if t_total > 0.0 && !self.supervisor.degraded() {
            add_friction(&mut brake, m.wheel_for_motor(self.supervisor.motor_deficit_nm(frame)));
        }
        // Traction control on the driven (front) axle: cut at once, recover slowly.
        let s1 = slip(frame.omega_front, m.tire_radius_m(), frame.v_mps);
        let tcs_target = ((TCS_SLIP_FULL - s1) / (TCS_SLIP_FULL - TCS_SLIP_ON)).clamp(0.0, 1.0);
        self.tcs = tcs_target.min(self.tcs + TCS_RECOVERY_PER_S * dt);
        let traction = if drive_force_n > 0.0 {
            self.tcs * m.motor_torque_for_wheel(drive_force_n * m.tire_radius_m())
        } else {
            0.0
        };
        let braking = t_total > 0.0;
        let brakes = m.brake();
        // Brake-by-wire: the front axle locks first (ECE R13-H Annex 5, SPEC §5.2). The rear
        // command is held to the force at which the rear uses the adhesion the front does, the
        // front's braking taken as its friction command plus the lesser of the motor's
        // commanded and measured regeneration; what the rear may not take goes to the front,
        // so the commanded braking stays the demand. When the motor does not give what the
        // strategy planned (the low-speed fade, a fault) the rear gives way with it. The rule
        // is on the commanded distribution; the delivered one differs by the circuits' lag τ_h
        // while the commands move (the run's `braking_quality.distribution` measures it).
        if let (true, Some(rear)) = (braking, brake.friction_rear_nm) {
            let rear = rear.clamp(0.0, brakes.max_rear_torque_nm());
            let measured = if frame.motor_torque_nm.is_finite() {
                frame.motor_torque_nm.min(0.0)
            } else {
                0.0
            };
            let regen = -m.motor_wheel_torque(motor_brake.max(measured));
            let radius = m.tire_radius_m();
            let front = brake.friction_front_nm.max(0.0) + regen;
            let cap = radius * self.geometry.rear_force_for_equal_adhesion(front / radius);
            if rear > cap {
                brake.friction_front_nm += rear - cap;
            }
            brake.friction_rear_nm = Some(rear.min(cap));
        }
        let friction_cmd = if braking {
            brake.friction_front_nm.clamp(0.0, brakes.max_front_torque_nm)
        } else {
            0.0
        };
        let rear_cmd = brake.friction_rear_nm.map(|r| if braking { r } else { 0.0 });
        // The ECU's model of the delivered friction at the end of the coming period.
        let friction_next = brakes.step(self.friction_model_nm[0], friction_cmd, dt);
        let rear_next = match rear_cmd {
            Some(r) => brakes.step_rear(self.friction_model_nm[1], r, dt),
            None => brakes.rear_torque(friction_next),
        };
        if braking && self.withdrawal_follows_friction && !abs_now && !self.supervisor.degraded() {
            // Front over β is the proportioned car's front plus rear (kept in that form so the
            // fixed-β runs stay bit-identical).
            let total = if rear_cmd.is_some() {
                friction_next + rear_next
            } else {
                friction_next / beta
            };
            motor_brake = motor_brake.min(-self.withdrawal_floor(t_total, total, frame));
        }
        self.friction_model_nm = [friction_next, rear_next];
        self.last_motor_brake_nm = if braking { motor_brake } else { 0.0 };
        let command = ActuatorCommand {
            motor_torque_nm: if braking { motor_brake } else { traction },
            friction_front_nm: if braking { brake.friction_front_nm.max(0.0) } else { 0.0 },
            friction_rear_nm: rear_cmd,
        };
        self.supervisor.expect(command.motor_torque_nm, frame);
        EcuOutput {
            command,
            motor_brake_nm: if braking { motor_brake } else { 0.0 },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::{Road, VehicleConfig};
    use crate::strategy::StrategyKind;

    fn setup() -> (VehicleModel, BrakeEcu, Box<dyn Strategy>) {
        let m = VehicleModel::new(&VehicleConfig::default(), Road::Dry).unwrap();
        let ecu = BrakeEcu::new(&m);
        let s = StrategyKind::Series.build(&m);
        (m, ecu, s)
    }

    /// Runs `periods` control periods on frame `f` with a healthy motor: its measured torque
    /// follows each command through the lag τ_m, as the supervisor expects (else it would
    /// see the motor fail).
    fn run_healthy(
        m: &VehicleModel,
        ecu: &mut BrakeEcu,
        f: &mut SensorFrame,
        strategy: &mut dyn Strategy,
        periods: usize,
    ) {
        let alpha_m = 1.0 - (-f.dt_s / m.motor().time_constant_s).exp();
        for _ in 0..periods {
            let out = ecu.control(f, 0.0, strategy);
            f.motor_torque_nm += alpha_m * (out.command.motor_torque_nm - f.motor_torque_nm);
        }
    }

    #[test]
    fn healthy_braking_passes_the_strategy_through() {
        let (m, mut ecu, mut s) = setup();
        // 1000 N·m at 15 m/s is within the motor's reach: all regenerative, no friction.
        let f = m.rolling_frame(15.0, 0.5, 1000.0);
        let out = ecu.control(&f, 0.0, s.as_mut());
        assert!(
            (out.command.motor_torque_nm + 1000.0 * 0.97 / 8.28).abs() < 1e-9,
            "{out:?}"
        );
        assert_eq!(out.motor_brake_nm, out.command.motor_torque_nm);
        assert!(out.command.friction_front_nm.abs() < 1e-9);
    }

    #[test]
    fn abs_hands_regeneration_to_friction_at_ten_per_second_and_back_at_one() {
        let (m, mut ecu, mut s) = setup();
        let mut f = m.rolling_frame(15.0, 0.5, 1000.0);
        // The motor's measured torque follows the command through its lag τ_m, as the
        // supervisor expects (else it would latch a motor fault).
        let alpha = 1.0 - (-f.dt_s / m.motor().time_constant_s).exp();
        let mut period = |f: &mut crate::sensor_frame::SensorFrame, ecu: &mut BrakeEcu| {
            let out = ecu.control(f, 0.0, s.as_mut());
            f.motor_torque_nm += alpha * (out.command.motor_torque_nm - f.motor_torque_nm);
            out
        };
        let motor = 1000.0 * 0.97 / 8.28;
        for _ in 0..30 {
            period(&mut f, &mut ecu);
        }
        // One 10 ms period under ABS: 10 % of the regeneration withdrawn, its wheel torque
        // (100 N·m) to friction by β = 0.7.
        f.abs_active = [true, false];
        let out = period(&mut f, &mut ecu);
        assert!((out.command.motor_torque_nm + 0.9 * motor).abs() < 1e-9, "{out:?}");
        assert!((out.command.friction_front_nm - 0.7 * 100.0).abs() < 1e-9, "{out:?}");
        for _ in 0..20 {
            period(&mut f, &mut ecu);
        }
        let out = period(&mut f, &mut ecu);
        assert_eq!(out.command.motor_torque_nm, 0.0);
        assert!((out.command.friction_front_nm - 0.7 * 1000.0).abs() < 1e-9);
        // ABS ends: regeneration returns at 1/s, 1 % per period.
        f.abs_active = [false, false];
        let out = period(&mut f, &mut ecu);
        assert!((out.command.motor_torque_nm + 0.01 * motor).abs() < 1e-9, "{out:?}");
        assert!(!ecu.supervisor().degraded());
    }

    /// A brake-by-wire strategy: a fixed command (motor, front, rear).
    struct Fixed(BrakeCommand);
    impl Strategy for Fixed {
        fn name(&self) -> &'static str {
            "fixed"
        }
        fn command(&mut self, _: &SensorFrame) -> BrakeCommand {
            self.0
        }
    }

    /// Brake-by-wire through the ECU: the rear command passes (within the front-first cap),
    /// the regeneration ABS withdraws goes to the front alone, and a motor that gives less
    /// than commanded pulls the rear down to the force of equal adhesion use, the rest of the
    /// rear's command going to the front.
    #[test]
    fn brake_by_wire_commands_keep_their_rear_and_the_front_locks_first() {
        let (m, mut ecu, _) = setup();
        let r = m.tire_radius_m();
        let geometry = AxleGeometry::of(&m.config().body);
        let motor = -100.0;
        let regen = m.wheel_for_motor(100.0);
        let demand = 3000.0;
        let rear = 700.0;
        let front = demand - regen - rear;
        let mut f = m.rolling_frame(15.0, 0.5, demand);
        f.motor_torque_nm = motor;
        let mut strategy = Fixed(BrakeCommand {
            motor_torque_nm: motor,
            friction_front_nm: front,
            friction_rear_nm: Some(rear),
        });
        // Let the supervisor's model of the motor settle on the command.
        for _ in 0..40 {
            ecu.control(&f, 0.0, &mut strategy);
        }
        let out = ecu.control(&f, 0.0, &mut strategy);
        let cap = r * geometry.rear_force_for_equal_adhesion((front + regen) / r);
        assert!(rear < cap, "the test's rear must be under the cap: {rear} vs {cap}");
        assert_eq!(out.command.friction_rear_nm, Some(rear), "{out:?}");
        assert!((out.command.friction_front_nm - front).abs() < 1e-9, "{out:?}");
        // One period under ABS: 10 % of the regeneration to the front friction, all of it.
        f.abs_active = [true, false];
        let out = ecu.control(&f, 0.0, &mut strategy);
        assert!(
            (out.command.friction_front_nm - (front + 0.1 * regen)).abs() < 1e-9,
            "{out:?}"
        );
        assert_eq!(out.command.friction_rear_nm, Some(rear));
        // A rear beyond equal adhesion with the front is cut to it; with the motor measured
        // at half its command, to the front's friction plus the half it gives.
        let mut ecu2 = BrakeEcu::new(&m);
        let mut greedy = Fixed(BrakeCommand {
            motor_torque_nm: motor,
            friction_front_nm: 200.0,
            friction_rear_nm: Some(2500.0),
        });
        let mut f2 = m.rolling_frame(15.0, 0.5, 200.0 + regen + 2500.0);
        f2.motor_torque_nm = 0.5 * motor;
        let out = ecu2.control(&f2, 0.0, &mut greedy);
        let cap = r * geometry.rear_force_for_equal_adhesion((200.0 + 0.5 * regen) / r);
        let got = out.command.friction_rear_nm.unwrap();
        assert!((got - cap).abs() < 1e-9 && cap < 2500.0, "{got} vs {cap}");
        // What the rear may not take goes to the front: the commanded braking is unchanged.
        assert!(
            (out.command.friction_front_nm - (200.0 + 2500.0 - cap)).abs() < 1e-9,
            "{out:?}"
        );
    }

    /// The withdrawal floor: a slip cut-back (or a wheel-speed sensor reading low) makes
    /// `series` hand its regeneration to friction at once; the ECU lets the motor go only as
    /// fast as its model of the friction brake (τ_h = 80 ms, 30 000 N·m/s) builds up.
    #[test]
    fn a_withdrawal_of_regeneration_follows_the_friction_brakes_response() {
        let (m, mut ecu, mut s) = setup();
        let mut f = m.rolling_frame(15.0, 0.5, 1000.0);
        let alpha_m = 1.0 - (-f.dt_s / m.motor().time_constant_s).exp();
        let mut period = |f: &mut SensorFrame, ecu: &mut BrakeEcu| {
            let out = ecu.control(f, 0.0, s.as_mut());
            f.motor_torque_nm += alpha_m * (out.command.motor_torque_nm - f.motor_torque_nm);
            out
        };
        let motor = 1000.0 * 0.97 / 8.28; // all regenerative: 117.15 N·m
        for _ in 0..30 {
            period(&mut f, &mut ecu);
        }
        // Front slip −0.15 = s_max: the cut-back factor drops to 0, series asks friction for
        // 0.7·1000 N·m and the motor for nothing.
        f.omega_front = 15.0 * (1.0 - 0.15) / m.tire_radius_m();
        let out = period(&mut f, &mut ecu);
        // The model's front friction after 10 ms: 700·(1 − e^(−0.01/0.08)) = 82.24 N·m, i.e.
        // 117.49 N·m at both axles; the motor keeps (1000 − 117.49)·0.97/8.28 = 103.39 N·m.
        let f1 = 700.0 * (1.0 - (-0.01f64 / 0.08).exp());
        let floor = (1000.0 - f1 / 0.7) * 0.97 / 8.28;
        assert!((floor - 103.39).abs() < 0.01, "{floor}");
        assert!((out.command.motor_torque_nm + floor).abs() < 1e-9, "{out:?}");
        assert!((out.command.friction_front_nm - 700.0).abs() < 1e-9, "{out:?}");
        // Period by period the floor follows the friction's first-order response down.
        let mut friction = f1;
        let mut last = out;
        for k in 2..=40 {
            friction += (1.0 - (-0.01f64 / 0.08).exp()) * (700.0 - friction);
            let out = period(&mut f, &mut ecu);
            let expect = ((1000.0 - friction / 0.7) * 0.97 / 8.28).max(0.0);
            assert!(
                (out.command.motor_torque_nm + expect).abs() < 1e-6,
                "period {k}: {out:?}, expected −{expect}"
            );
            last = out;
        }
        // After 5·τ_h the motor is down to 1 % of what it gave.
        assert!(last.command.motor_torque_nm.abs() < 0.01 * motor, "{last:?}");
        assert!(!ecu.supervisor().degraded());

        // Off: the strategy's split goes through as it is.
        let mut cfg = VehicleConfig::default();
        cfg.calibration.regen_withdrawal_follows_friction = false;
        let m = VehicleModel::new(&cfg, Road::Dry).unwrap();
        let (mut ecu, mut s) = (BrakeEcu::new(&m), StrategyKind::Series.build(&m));
        let mut f = m.rolling_frame(15.0, 0.5, 1000.0);
        for _ in 0..30 {
            ecu.control(&f, 0.0, s.as_mut());
        }
        f.omega_front = 15.0 * (1.0 - 0.15) / m.tire_radius_m();
        assert_eq!(ecu.control(&f, 0.0, s.as_mut()).command.motor_torque_nm, 0.0);
    }

    /// The floor never adds regeneration: `friction` (no motor) and a rising demand stay as
    /// the strategy asks, and under ABS the handover's own rate applies.
    #[test]
    fn the_withdrawal_floor_adds_no_regeneration_and_leaves_abs_alone() {
        let (m, mut ecu, _) = setup();
        let mut friction = StrategyKind::Friction.build(&m);
        for k in 1..=30 {
            let f = m.rolling_frame(15.0, 0.5, 100.0 * k as f64);
            let out = ecu.control(&f, 0.0, friction.as_mut());
            assert_eq!(out.command.motor_torque_nm, 0.0, "{out:?}");
        }
        // Regeneration at 117 N·m, then ABS on the front axle with the slip at s_max: the
        // handover withdraws 10 % per period, the floor does not hold the motor.
        let (m, mut ecu, mut s) = setup();
        let mut f = m.rolling_frame(15.0, 0.5, 1000.0);
        run_healthy(&m, &mut ecu, &mut f, s.as_mut(), 30);
        assert!(!ecu.supervisor().motor_limited());
        f.omega_front = 15.0 * (1.0 - 0.15) / m.tire_radius_m();
        f.abs_active = [true, false];
        assert_eq!(ecu.control(&f, 0.0, s.as_mut()).command.motor_torque_nm, 0.0);
    }

    /// Under brake-by-wire the floor takes the friction the ECU expects from both circuits:
    /// a strategy that swaps 100 N·m of regeneration for front friction at once keeps the
    /// motor at the part the front circuit has not built up yet, 100·e^(−Δt/τ_h) = 88.25 N·m
    /// after one period (the rear, unchanged, is delivered already).
    #[test]
    fn under_brake_by_wire_the_withdrawal_floor_counts_both_circuits() {
        let (m, mut ecu, _) = setup();
        let regen = m.wheel_for_motor(100.0);
        let (demand, rear) = (3000.0, 700.0);
        let front = demand - regen - rear;
        let mut f = m.rolling_frame(15.0, 0.5, demand);
        let mut strategy = Fixed(BrakeCommand {
            motor_torque_nm: -100.0,
            friction_front_nm: front,
            friction_rear_nm: Some(rear),
        });
        // 200 periods: the ECU's model of both circuits settles on the commands (e^(−25)).
        run_healthy(&m, &mut ecu, &mut f, &mut strategy, 200);
        assert!(!ecu.supervisor().motor_limited());
        strategy.0 = BrakeCommand {
            motor_torque_nm: 0.0,
            friction_front_nm: front + regen,
            friction_rear_nm: Some(rear),
        };
        let out = ecu.control(&f, 0.0, &mut strategy);
        let held = 100.0 * (-0.01f64 / m.brake().time_constant_s).exp();
        assert!((held - 88.25).abs() < 0.01, "{held}");
        assert!((out.command.motor_torque_nm + held).abs() < 1e-6, "{out:?}");
        assert_eq!(out.command.friction_rear_nm, Some(rear), "{out:?}");
        assert!(
            (out.command.friction_front_nm - (front + regen)).abs() < 1e-9,
            "{out:?}"
        );
    }

    /// Torque compensation: a motor measured short of what the ECU's model of its response
    /// expects has the deficit's wheel torque added to friction by β, while braking and
    /// healthy; in the degraded mode friction is already the whole demand and gets nothing
    /// more.
    #[test]
    fn a_motor_that_falls_short_has_its_deficit_sent_to_friction() {
        let (m, mut ecu, mut s) = setup();
        let mut f = m.rolling_frame(15.0, 0.5, 1000.0);
        run_healthy(&m, &mut ecu, &mut f, s.as_mut(), 30);
        // `series` regenerates all of 1000 N·m (117.15 N·m at the motor): no friction. The
        // motor now gives nothing; the ECU's model expects what it gave (the same lag).
        let expected = f.motor_torque_nm;
        assert!((expected + 1000.0 * 0.97 / 8.28).abs() < 1e-6, "{expected}");
        f.motor_torque_nm = 0.0;
        let out = ecu.control(&f, 0.0, s.as_mut());
        let want = 0.7 * m.wheel_for_motor(-expected);
        assert!((out.command.friction_front_nm - want).abs() < 1e-6, "{out:?} vs {want}");
        assert!(!ecu.supervisor().degraded());

        // Degraded (the BMS refuses all charge below full), the same short motor: friction is
        // β·T_total and no more.
        let (m, mut ecu, mut s) = setup();
        let mut f = m.rolling_frame(15.0, 0.5, 1000.0);
        run_healthy(&m, &mut ecu, &mut f, s.as_mut(), 30);
        f.motor_torque_nm = 0.0;
        f.charge_current_limit_a = 0.0;
        let out = ecu.control(&f, 0.0, s.as_mut());
        assert!(ecu.supervisor().degraded());
        assert!((out.command.friction_front_nm - 0.7 * 1000.0).abs() < 1e-9, "{out:?}");
    }

    /// A controller's fallback is noted once its count rises, not before, and does not
    /// degrade the ECU.
    #[test]
    fn a_controllers_fallback_is_noted_when_its_count_rises() {
        struct Counting(u64);
        impl Strategy for Counting {
            fn name(&self) -> &'static str {
                "counting"
            }
            fn command(&mut self, _: &SensorFrame) -> BrakeCommand {
                BrakeCommand {
                    motor_torque_nm: 0.0,
                    friction_front_nm: 700.0,
                    friction_rear_nm: None,
                }
            }
            fn fallbacks(&self) -> u64 {
                self.0
            }
        }
        let (m, mut ecu, _) = setup();
        let mut f = m.rolling_frame(15.0, 0.5, 1000.0);
        let mut strategy = Counting(0);
        ecu.control(&f, 0.0, &mut strategy);
        assert!(
            ecu.supervisor().detections.is_empty(),
            "{:?}",
            ecu.supervisor().detections
        );
        f.time_s = 0.01;
        strategy.0 = 1;
        ecu.control(&f, 0.0, &mut strategy);
        let d = &ecu.supervisor().detections;
        assert_eq!(d.len(), 1, "{d:?}");
        assert!(d[0].reason.contains("fell back") && d[0].at_s == 0.01, "{d:?}");
        assert!(!ecu.supervisor().degraded());
    }

    #[test]
    fn traction_control_cuts_drive_between_five_and_fifteen_percent_slip() {
        let (m, mut ecu, mut s) = setup();
        let mut f = m.rolling_frame(10.0, 0.5, 0.0);
        let full = m.motor_torque_for_wheel(1000.0 * m.tire_radius_m());
        assert!((ecu.control(&f, 1000.0, s.as_mut()).command.motor_torque_nm - full).abs() < 1e-9);
        // Front slip 0.10: half-way between the thresholds, the drive is halved at once.
        f.omega_front = 10.0 * 1.10 / m.tire_radius_m();
        let out = ecu.control(&f, 1000.0, s.as_mut());
        assert!((out.command.motor_torque_nm - 0.5 * full).abs() < 1e-9, "{out:?}");
        // Grip back: it recovers at 2/s, 0.02 per 10 ms period.
        f.omega_front = 10.0 / m.tire_radius_m();
        let out = ecu.control(&f, 1000.0, s.as_mut());
        assert!((out.command.motor_torque_nm - 0.52 * full).abs() < 1e-9, "{out:?}");
        assert_eq!(out.motor_brake_nm, 0.0);
    }

    #[test]
    fn a_non_finite_command_is_replaced_by_friction_for_the_demand() {
        struct Broken;
        impl Strategy for Broken {
            fn name(&self) -> &'static str {
                "broken"
            }
            fn command(&mut self, _: &SensorFrame) -> crate::strategy::BrakeCommand {
                crate::strategy::BrakeCommand {
                    motor_torque_nm: f64::NAN,
                    friction_front_nm: 10.0,
                    friction_rear_nm: None,
                }
            }
        }
        let (m, mut ecu, _) = setup();
        let out = ecu.control(&m.rolling_frame(15.0, 0.5, 2000.0), 0.0, &mut Broken);
        assert_eq!(out.command.motor_torque_nm, 0.0);
        assert!((out.command.friction_front_nm - 0.7 * 2000.0).abs() < 1e-9);
    }
}
