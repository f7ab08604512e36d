//! Single-speed reduction between motor and front wheels (SPEC §3): ratio i_t, efficiency η_g.
//! Losses always reduce the power that arrives: driving, the wheel gets i_t·T_m·η_g; generating,
//! the motor is loaded by the wheel torque times η_g, so the wheel sees i_t·T_m/η_g.

/// Motor torque `motor_torque_nm` (N·m, < 0 generating) as wheel torque, N·m:
/// i_t·T_m·η_g driving, i_t·T_m/η_g generating (SPEC §3).
pub fn wheel_torque(gear_ratio: f64, efficiency: f64, motor_torque_nm: f64) -> f64 {
    if motor_torque_nm >= 0.0 {
        gear_ratio * motor_torque_nm * efficiency
    } else {
        gear_ratio * motor_torque_nm / efficiency
    }
}

/// The motor torque whose wheel torque is `wheel_torque_nm` (inverse of [`wheel_torque`]), N·m.
pub fn motor_torque_for_wheel(gear_ratio: f64, efficiency: f64, wheel_torque_nm: f64) -> f64 {
    if wheel_torque_nm >= 0.0 {
        wheel_torque_nm / (gear_ratio * efficiency)
    } else {
        wheel_torque_nm * efficiency / gear_ratio
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn losses_reduce_the_power_that_arrives_both_ways() {
        // Driving 100 N·m through 8.28 at 97 %: 803.16 N·m at the wheel.
        assert!((wheel_torque(8.28, 0.97, 100.0) - 803.16).abs() < 1e-9);
        // Generating −100 N·m: the wheel must supply 828/0.97 = 853.6 N·m of braking.
        assert!((wheel_torque(8.28, 0.97, -100.0) + 828.0 / 0.97).abs() < 1e-9);
        for t in [-250.0, -1.0, 0.0, 3.0, 250.0] {
            let w = wheel_torque(8.28, 0.97, t);
            assert!((motor_torque_for_wheel(8.28, 0.97, w) - t).abs() < 1e-12);
        }
    }
}
