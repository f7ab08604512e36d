//! Driver model (SPEC §4): follows the cycle's target speed.
//!
//! Wheel force demand F = m_eff·a_ff + F_road(v_target) + K_p·e + K_i·∫e, e = v_target − v, with
//! a_ff the target's acceleration over a short preview and m_eff the mass plus the wheels'
//! and rotor's reflected inertia. F > 0 is traction (sent to the motor); F < 0 is the total
//! braking demand T_total = −F·R_t handed to the blending strategy. At a target of zero
//! the driver holds the car on the brake.

use crate::cycle::Cycle;
use crate::plant::Plant;
use crate::units::G;

/// Driver gains (tuned once so that every strategy tracks WLTC 3b within 1 km/h RMSE; the
/// check is `tests/closed_loop.rs`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DriverGains {
    /// Proportional gain, N per m/s of speed error.
    pub kp_n_per_mps: f64,
    /// Integral gain, N per m of integrated speed error.
    pub ki_n_per_m: f64,
    /// Preview of the feed-forward acceleration, s.
    pub preview_s: f64,
    /// Largest magnitude of the integral term, N.
    pub integral_limit_n: f64,
    /// Braking torque held at standstill when the target is zero, N·m at the wheels.
    pub hold_torque_nm: f64,
}

impl Default for DriverGains {
    fn default() -> Self {
        Self {
            kp_n_per_mps: 6000.0,
            ki_n_per_m: 1500.0,
            preview_s: 0.5,
            integral_limit_n: 2000.0,
            hold_torque_nm: 600.0,
        }
    }
}

/// What the driver asks for.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DriverDemand {
    /// Target speed now, m/s.
    pub target_mps: f64,
    /// Wheel force demand F, N (> 0 traction, < 0 braking).
    pub force_n: f64,
    /// Braking demand T_total = max(0, −F)·R_t, N·m at the wheels.
    pub brake_torque_nm: f64,
}

/// PI driver with feed-forward.
#[derive(Debug, Clone)]
pub struct Driver {
    gains: DriverGains,
    integral_n: f64,
    mass_eff_kg: f64,
    radius_m: f64,
    aero_coeff: f64,
    road_n: f64,
}

impl Driver {
    /// A driver for the car `plant` models.
    pub fn new(plant: &Plant, gains: DriverGains) -> Self {
        let r = plant.tire_radius_m;
        let b = &plant.body;
        Self {
            gains,
            integral_n: 0.0,
            mass_eff_kg: b.mass_kg + (plant.inertia_front + plant.inertia_rear) / (r * r),
            radius_m: r,
            aero_coeff: b.aero_coeff,
            road_n: b.rolling_resistance * b.mass_kg * G * b.grade_rad.cos() + b.grade_force(),
        }
    }

    /// The demand at time `t` for measured speed `v`, advancing the integral by `dt`.
    pub fn demand(&mut self, cycle: &Cycle, t: f64, v: f64, dt: f64) -> DriverDemand {
        let g = &self.gains;
        let target = cycle.speed_at(t);
        let ahead = cycle.speed_at(t + g.preview_s);
        let a_ff = (ahead - target) / g.preview_s;
        let e = target - v;
        if target <= 0.0 && ahead <= 0.0 && v < 0.5 {
            self.integral_n = 0.0;
            return DriverDemand {
                target_mps: target,
                force_n: -g.hold_torque_nm / self.radius_m,
                brake_torque_nm: g.hold_torque_nm,
            };
        }
        self.integral_n = (self.integral_n + g.ki_n_per_m * e * dt).clamp(-g.integral_limit_n, g.integral_limit_n);
        let road = if target > 0.0 {
            self.road_n + self.aero_coeff * target * target
        } else {
            0.0
        };
        let force = self.mass_eff_kg * a_ff + road + g.kp_n_per_mps * e + self.integral_n;
        DriverDemand {
            target_mps: target,
            force_n: force,
            brake_torque_nm: (-force).max(0.0) * self.radius_m,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::{Road, VehicleConfig};

    fn setup() -> (Plant, Driver) {
        let p = Plant::new(&VehicleConfig::default(), Road::Dry).unwrap();
        let d = Driver::new(&p, DriverGains::default());
        (p, d)
    }

    #[test]
    fn on_target_at_constant_speed_the_demand_is_the_road_load() {
        // 20 m/s held: F = f_r·m·g + ½ρC_dA·v² = 0.009·1928·9.81 + 0.419688·400 = 170.2 + 167.9 N.
        let (_, mut d) = setup();
        let c = Cycle::new("flat", vec![0.0, 100.0], vec![20.0, 20.0]).unwrap();
        let out = d.demand(&c, 10.0, 20.0, 0.01);
        let hand = 0.009 * 1928.0 * 9.81 + 0.5 * 1.206 * 0.29 * 2.4 * 400.0;
        assert!((out.force_n - hand).abs() < 1e-9, "{} vs {hand}", out.force_n);
        assert_eq!(out.brake_torque_nm, 0.0);
    }

    #[test]
    fn a_decelerating_target_becomes_a_braking_torque() {
        // Target falls at 2 m/s² from 20 m/s; on target the feed-forward is
        // m_eff·(−2) + road load, m_eff = m + (J₁ + J₂)/R², and T_total = −F·R_t.
        let (p, mut d) = setup();
        let c = Cycle::new("brake", vec![0.0, 10.0], vec![20.0, 0.0]).unwrap();
        let v = c.speed_at(2.0);
        let out = d.demand(&c, 2.0, v, 0.01);
        let r = p.tire_radius_m;
        let m_eff = 1928.0 + (p.inertia_front + p.inertia_rear) / (r * r);
        let road = 0.009 * 1928.0 * 9.81 + p.body.aero_coeff * v * v;
        let f = -2.0 * m_eff + road;
        assert!((out.force_n - f).abs() < 1e-6, "{} vs {f}", out.force_n);
        assert!((out.brake_torque_nm + f * r).abs() < 1e-6);
    }

    #[test]
    fn proportional_term_and_standstill_hold() {
        let (_, mut d) = setup();
        let c = Cycle::new("flat", vec![0.0, 100.0], vec![20.0, 20.0]).unwrap();
        let on = d.clone().demand(&c, 10.0, 20.0, 0.01).force_n;
        // 1 m/s too slow: + K_p·1 plus one period of integral K_i·1·0.01.
        let slow = d.demand(&c, 10.0, 19.0, 0.01).force_n;
        assert!((slow - on - (6000.0 + 15.0)).abs() < 1e-9, "{}", slow - on);
        let stop = Cycle::new("stop", vec![0.0, 100.0], vec![0.0, 0.0]).unwrap();
        let h = d.demand(&stop, 5.0, 0.0, 0.01);
        assert_eq!(h.brake_torque_nm, DriverGains::default().hold_torque_nm);
    }
}
