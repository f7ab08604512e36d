//! `parallel`: regeneration superimposed as a fixed share r_par of the demand (SPEC §5).
//!
//! The friction brakes act as in a conventional car on the rest, (1 − r_par)·T_total split by
//! β; the motor is asked for r_par·T_total at the wheels within its limits and the low-speed
//! fade. There is no coordination: a motor shortfall is not made up by friction (the
//! driver's speed loop makes it up by pressing harder).
//!
//! Default r_par = 0.5 (`calibration.parallel_regen_share`): a non-decoupled system cannot
//! take the friction share below what the pedal's hydraulics apply, and half the demand is
//! the middle of the range such systems are calibrated to; it keeps the braking far below
//! the motor's limits on WLTC, so the baseline's loss against `series` comes from the
//! blending itself, not from saturation. Change it in the vehicle file to study others.

use super::{BrakeCommand, SensorFrame, Strategy, VehicleModel};

/// Fixed-share parallel blending.
#[derive(Debug, Clone)]
pub struct Parallel {
    model: VehicleModel,
    share: f64,
}

impl Parallel {
    /// Parallel blending calibrated with `model`: its share r_par
    /// (`calibration.parallel_regen_share`), motor and battery limits, fade and β.
    pub fn new(model: &VehicleModel) -> Self {
        Self {
            model: model.clone(),
            share: model.calibration().parallel_regen_share,
        }
    }
}

impl Strategy for Parallel {
    fn name(&self) -> &'static str {
        "parallel"
    }

    fn command(&mut self, input: &SensorFrame) -> BrakeCommand {
        let demand = input.demand_nm.max(0.0);
        let wanted = self.model.motor_for_wheel(self.share * demand);
        let motor = self.model.regen_motor_torque_up_to(input, wanted);
        BrakeCommand {
            motor_torque_nm: -motor,
            friction_front_nm: self.model.friction_front((1.0 - self.share) * demand, 0.0),
            friction_rear_nm: None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::strategy::test_support::{input, model as plant};

    #[test]
    fn half_the_demand_to_the_motor_the_rest_by_beta() {
        let p = plant();
        let mut s = Parallel::new(&p);
        let c = s.command(&input(&p, 15.0, 1000.0));
        // 500 N·m at the wheel = 500·0.97/8.28 = 58.57 N·m at the motor.
        assert!((c.motor_torque_nm + 500.0 * 0.97 / 8.28).abs() < 1e-9);
        assert!((c.friction_front_nm - 0.7 * 500.0).abs() < 1e-9);
        // Below the fade the motor share is lost, friction is not raised.
        let c = s.command(&input(&p, 0.4, 1000.0));
        assert_eq!(c.motor_torque_nm, 0.0);
        assert!((c.friction_front_nm - 350.0).abs() < 1e-9);
    }
}
