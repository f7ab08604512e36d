//! `series`: motor first up to every limit, friction makes up the rest (SPEC §5).
//!
//! Regen = min(T_total at the motor, envelope, battery charge power, low-speed fade), times a
//! slip cut-back factor k: once the front slip magnitude passes `series_slip_threshold_fraction`
//! × s_max, the target of k falls linearly to 0 at s_max; k drops at once and recovers at
//! `series_recovery_rate_per_s`. Friction takes the rest, T_f1 = β·(T_total − |T_m,wheel|).

use super::{BrakeCommand, SensorFrame, Strategy, VehicleModel};
use crate::plant::tire::slip;

/// Regen-first series blending.
#[derive(Debug, Clone)]
pub struct Series {
    model: VehicleModel,
    threshold_fraction: f64,
    recovery_rate: f64,
    /// Slip cut-back factor k ∈ [0, 1].
    cutback: f64,
}

impl Series {
    /// Series blending calibrated with `model`: its slip cut-back threshold and recovery
    /// rate (`calibration.series_*`), motor and battery limits, fade and β; it starts with no
    /// cut-back (k = 1).
    pub fn new(model: &VehicleModel) -> Self {
        let cal = &model.calibration();
        Self {
            model: model.clone(),
            threshold_fraction: cal.series_slip_threshold_fraction,
            recovery_rate: cal.series_recovery_rate_per_s,
            cutback: 1.0,
        }
    }
}

impl Strategy for Series {
    fn name(&self) -> &'static str {
        "series"
    }

    fn command(&mut self, input: &SensorFrame) -> BrakeCommand {
        let demand = input.demand_nm.max(0.0);
        let s1 = slip(input.omega_front, self.model.tire_radius_m(), input.v_mps);
        let s_max = input.slip_limit;
        let thr = self.threshold_fraction * s_max;
        // 1 while s₁ ≥ −thr, falling linearly to 0 at s₁ = −s_max (thr < s_max: the calibration
        // keeps the fraction in (0, 1)).
        let target = ((s_max + s1) / (s_max - thr)).clamp(0.0, 1.0);
        self.cutback = target.min(self.cutback + self.recovery_rate * input.dt_s);
        let wanted = self.model.motor_for_wheel(demand);
        let motor = self.model.regen_motor_torque_up_to(input, wanted) * self.cutback;
        let regen_wheel = self.model.wheel_for_motor(motor);
        BrakeCommand {
            motor_torque_nm: -motor,
            friction_front_nm: self.model.friction_front(demand, regen_wheel),
            friction_rear_nm: None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::strategy::test_support::{input, model as plant};

    #[test]
    fn motor_takes_all_it_can_and_friction_the_rest() {
        let p = plant();
        let mut s = Series::new(&p);
        // 1000 N·m at 15 m/s: motor needs 1000·0.97/8.28 = 117.1 N·m, within every limit.
        let c = s.command(&input(&p, 15.0, 1000.0));
        assert!((c.motor_torque_nm + 1000.0 * 0.97 / 8.28).abs() < 1e-9);
        assert!(c.friction_front_nm.abs() < 1e-9);
        // 4000 N·m (motor 468.6 N·m): the motor saturates. At 15 m/s ω_m = 15/0.308·8.28 =
        // 403.2 rad/s, below the 500 rad/s corner, so the envelope is the 300 N·m peak; the
        // battery at SOC 0.5 takes (358.9 V + 36 V)·360 A = 142 kW, ≈ 350 N·m: not binding.
        // Friction takes β of the rest: 0.7·(4000 − 300·8.28/0.97) = 1007.4 N·m.
        let c = s.command(&input(&p, 15.0, 4000.0));
        assert!((c.motor_torque_nm + 300.0).abs() < 1e-9, "{c:?}");
        assert!((c.friction_front_nm - 0.7 * (4000.0 - 300.0 * 8.28 / 0.97)).abs() < 1e-9);
        assert!((c.friction_front_nm - 1007.4).abs() < 0.05);
    }

    #[test]
    fn slip_past_the_threshold_cuts_regen_back_and_it_recovers_slowly() {
        let p = plant();
        let mut s = Series::new(&p);
        let mut inp = input(&p, 15.0, 1000.0);
        // s1 = −0.12 with s_max 0.15, threshold 0.09 → k = (0.15 − 0.12)/(0.06) = 0.5.
        inp.omega_front = 15.0 * (1.0 - 0.12) / p.tire_radius_m();
        let c = s.command(&inp);
        assert!((c.motor_torque_nm + 0.5 * 1000.0 * 0.97 / 8.28).abs() < 1e-9);
        // Slip gone: k recovers by 2/s × 0.01 s per period.
        inp.omega_front = 15.0 / p.tire_radius_m();
        let c = s.command(&inp);
        assert!((c.motor_torque_nm + 0.52 * 1000.0 * 0.97 / 8.28).abs() < 1e-9);
    }
}
