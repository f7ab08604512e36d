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
//! 4. runs traction control on the driven front axle for a drive demand;
//! 5. sends one [`ActuatorCommand`] and updates the supervisor's model of the motor response.
//!
//! It sees the car only through [`SensorFrame`]s and its [`VehicleModel`]: it runs as well
//! on recorded sensor data as in the closed loop.

use crate::plant::tire::slip;
use crate::plant::ActuatorCommand;
use crate::sensor_frame::SensorFrame;
use crate::strategy::Strategy;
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
    /// Regenerative motor command after the ABS handover, N·m ≤ 0 (0 without a braking
    /// demand): the braking part of `command.motor_torque_nm`.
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
        }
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
        if !(brake.motor_torque_nm.is_finite() && brake.friction_front_nm.is_finite()) {
            brake.motor_torque_nm = 0.0;
            brake.friction_front_nm = beta * t_total;
        }
        // ABS handover: regeneration ramps out while ABS modulates an axle, back in after.
        let dt = frame.dt_s;
        self.handover = if abs_now {
            (self.handover - ABS_HANDOVER_OUT_PER_S * dt).max(0.0)
        } else {
            (self.handover + ABS_HANDOVER_IN_PER_S * dt).min(1.0)
        };
        let asked_motor = brake.motor_torque_nm.min(0.0);
        let motor_brake = asked_motor * self.handover;
        let withdrawn = m.motor_wheel_torque(motor_brake) - m.motor_wheel_torque(asked_motor);
        brake.friction_front_nm += beta * withdrawn.max(0.0);
        // Torque compensation: what the motor does not deliver of what the ECU's model of its
        // response expects (beyond a 1 N·m deadband, or all of it once the supervisor has seen
        // the motor fail) goes to the friction brakes by β. Not in the degraded mode, whose
        // friction command is already the whole demand.
        if t_total > 0.0 && !self.supervisor.degraded() {
            brake.friction_front_nm += beta * m.wheel_for_motor(self.supervisor.motor_deficit_nm(frame));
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
        let command = ActuatorCommand {
            motor_torque_nm: if braking { motor_brake } else { traction },
            friction_front_nm: if braking { brake.friction_front_nm.max(0.0) } else { 0.0 },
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
                }
            }
        }
        let (m, mut ecu, _) = setup();
        let out = ecu.control(&m.rolling_frame(15.0, 0.5, 2000.0), 0.0, &mut Broken);
        assert_eq!(out.command.motor_torque_nm, 0.0);
        assert!((out.command.friction_front_nm - 0.7 * 2000.0).abs() < 1e-9);
    }
}
