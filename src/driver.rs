//! Driver model (SPEC §4): follows the cycle's target speed.
//!
//! Wheel force demand F = m_eff·a_ff + F_road(v_target) + K_p·e + K_i·∫e, e = v_target − v, with
//! m_eff the mass plus the wheels' and rotor's reflected inertia. F > 0 is traction (sent to the
//! motor); F < 0 is the total braking demand T_total = −F·R_t handed to the blending strategy.
//!
//! The feed-forward is the target's mean acceleration over the coming preview Δ (one control
//! period), led by the actuator lag τ (the motor's torque lag τ_m):
//! a_ff = [v_t(t + τ + Δ) − v_t(t + τ)]/Δ. The force asked now is applied over the next control
//! period and reaches the wheel about τ later, so the car's acceleration follows the trace's
//! second-by-second slope, corners included; the PI term only corrects what the model leaves out
//! (tyre slip, traction control, the friction brake's slower lag). An earlier version averaged
//! the target's acceleration over 0.5 s ahead with no lead: that leads the trace by 0.25 s and
//! smooths every speed change shorter than about a second, which on US06 cost 4.2 % of the
//! inertial work (SAE J2951 IWR) and 7.5 % of the braking energy the trace asks for
//! (`docs/drive_quality.md`).
//!
//! At standstill with a target of zero now and for `release_lead_s` ahead, the driver holds the
//! car on the brake; it lets go `release_lead_s` before the trace moves off, long enough for the
//! friction brake to release (≈ 3·τ_h), and a driver that needs no brake pedal coasts.

use crate::cycle::Cycle;
use crate::drive_quality::RoadLoad;
use crate::vehicle_model::VehicleModel;

/// Driver gains. The feed-forward carries the trace; the PI gains (unchanged since they were
/// tuned for WLTC 3b within 1 km/h RMSE with every strategy) correct the remainder. The checks
/// are `tests/closed_loop.rs` and `tests/drive_quality.rs` (IWR within ±2 %, no time outside
/// the ±2 km/h / ±1 s band).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct DriverGains {
    /// Proportional gain, N per m/s of speed error.
    pub kp_n_per_mps: f64,
    /// Integral gain, N per m of integrated speed error.
    pub ki_n_per_m: f64,
    /// Preview Δ over which the feed-forward averages the target's acceleration, s (one control
    /// period, 0.01).
    pub preview_s: f64,
    /// Lead τ of the feed-forward: the actuator lag it makes up for, s (the motor's torque lag
    /// τ_m, 0.01).
    pub lead_s: f64,
    /// How far ahead the target must stay zero for the driver to hold the car at standstill, s
    /// (0.3: the friction brake's release, ≈ 3·τ_h = 0.24 s, with margin).
    pub release_lead_s: f64,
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
            preview_s: 0.01,
            lead_s: 0.01,
            release_lead_s: 0.3,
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
    /// A driver who knows the car as `model` describes it.
    pub fn new(model: &VehicleModel, gains: DriverGains) -> Self {
        // m_eff = m + (J_front + J_rear)/R_t², road load f_r·m·g·cosθ + m·g·sinθ + ½ρC_dA_F·v².
        let road = RoadLoad::from_model(model);
        Self {
            gains,
            integral_n: 0.0,
            mass_eff_kg: road.mass_eff_kg,
            radius_m: model.tire_radius_m(),
            aero_coeff: road.c_n_per_mps2,
            road_n: road.a_n,
        }
    }

    /// The demand at time `t` for measured speed `v`, advancing the integral by `dt`.
    pub fn demand(&mut self, cycle: &Cycle, t: f64, v: f64, dt: f64) -> DriverDemand {
        let g = &self.gains;
        let target = cycle.speed_at(t);
        // Mean target acceleration over [t + τ, t + τ + Δ] (module docs); Δ ≤ 0 means one period.
        let window = if g.preview_s > 0.0 { g.preview_s } else { dt.max(1e-6) };
        let a_ff = (cycle.speed_at(t + g.lead_s + window) - cycle.speed_at(t + g.lead_s)) / window;
        let ahead = cycle.speed_at(t + g.release_lead_s);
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

    fn setup() -> (VehicleModel, Driver) {
        let p = VehicleModel::new(&VehicleConfig::default(), Road::Dry).unwrap();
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
        let r = p.tire_radius_m();
        let m_eff = 1928.0 + (p.inertia_front() + p.inertia_rear()) / (r * r);
        let road = 0.009 * 1928.0 * 9.81 + p.body().aero_coeff * v * v;
        let f = -2.0 * m_eff + road;
        assert!((out.force_n - f).abs() < 1e-6, "{} vs {f}", out.force_n);
        assert!((out.brake_torque_nm + f * r).abs() < 1e-6);
    }

    #[test]
    fn the_feed_forward_turns_a_corner_of_the_trace_within_one_control_period() {
        // 2 m/s² up to 10 s, then held: with τ = Δ = 10 ms the feed-forward averages the
        // target's slope over [t + 0.01, t + 0.02]: 2 m/s² until t = 9.98 s, half of it at
        // 9.985 s, 0 from 9.99 s. (A 0.5 s average would already be at 1 m/s² at t = 9.75 s.)
        let (p, d) = setup();
        let c = Cycle::new("corner", vec![0.0, 10.0, 100.0], vec![0.0, 20.0, 20.0]).unwrap();
        let m_eff = 1928.0 + (p.inertia_front() + p.inertia_rear()) / (p.tire_radius_m() * p.tire_radius_m());
        let ff = |t: f64| {
            let v = c.speed_at(t);
            let road = 0.009 * 1928.0 * 9.81 + p.body().aero_coeff * v * v;
            (d.clone().demand(&c, t, v, 0.01).force_n - road) / m_eff
        };
        assert!((ff(9.75) - 2.0).abs() < 1e-6, "{}", ff(9.75));
        assert!((ff(9.98) - 2.0).abs() < 1e-6, "{}", ff(9.98));
        assert!((ff(9.985) - 1.0).abs() < 1e-6, "{}", ff(9.985));
        assert!(ff(9.99).abs() < 1e-6, "{}", ff(9.99));
    }

    #[test]
    fn the_hold_lets_go_before_the_trace_moves_off() {
        // Target 0 until 10 s: held on the brake at 9.6 s (0 still 0.3 s ahead), let go at
        // 9.75 s with no force at all (coasting at rest), so the brake is off by 10 s.
        let (_, d) = setup();
        let c = Cycle::new("launch", vec![0.0, 10.0, 20.0], vec![0.0, 0.0, 20.0]).unwrap();
        let held = d.clone().demand(&c, 9.6, 0.0, 0.01);
        assert_eq!(held.brake_torque_nm, DriverGains::default().hold_torque_nm);
        let free = d.clone().demand(&c, 9.75, 0.0, 0.01);
        assert_eq!((free.force_n, free.brake_torque_nm), (0.0, 0.0));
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

    /// The hold is a braking force: −T_hold/R_t at the wheels, N (mutation testing found the
    /// force unchecked).
    #[test]
    fn the_standstill_hold_is_a_braking_force_of_hold_torque_over_radius() {
        let (p, mut d) = setup();
        let stop = Cycle::new("stop", vec![0.0, 100.0], vec![0.0, 0.0]).unwrap();
        let h = d.demand(&stop, 5.0, 0.2, 0.01);
        let hold = DriverGains::default().hold_torque_nm;
        assert!((h.force_n + hold / p.tire_radius_m()).abs() < 1e-9, "{}", h.force_n);
        // At 0.5 m/s and above the car is still rolling: the PI term brakes it, not the hold
        // (e = −0.5 m/s: F = −K_p·0.5 − K_i·0.5·0.01 = −3007.5 N).
        let rolling = d.demand(&stop, 5.0, 0.5, 0.01);
        assert!((rolling.force_n + 3007.5).abs() < 1e-9, "{}", rolling.force_n);
    }

    /// The feed-forward window: the preview when one is set (the target's mean slope over
    /// [t + τ, t + τ + preview]), else one control period.
    #[test]
    fn the_feed_forward_averages_over_the_preview_or_one_period() {
        let (p, _) = setup();
        // 2 m/s² until 10 s, then held at 20 m/s; evaluated at t = 9.8 s with τ = 0.
        let c = Cycle::new("corner", vec![0.0, 10.0, 100.0], vec![0.0, 20.0, 20.0]).unwrap();
        let m_eff = 1928.0 + (p.inertia_front() + p.inertia_rear()) / (p.tire_radius_m() * p.tire_radius_m());
        let ff = |preview_s: f64| {
            let gains = DriverGains {
                preview_s,
                lead_s: 0.0,
                ..DriverGains::default()
            };
            let mut d = Driver::new(&p, gains);
            let v = c.speed_at(9.8);
            let road = 0.009 * 1928.0 * 9.81 + p.body().aero_coeff * v * v;
            (d.demand(&c, 9.8, v, 0.01).force_n - road) / m_eff
        };
        // 0.5 s preview: 2 m/s² for 0.2 s of the 0.5 s, then 0: mean 0.8 m/s².
        assert!((ff(0.5) - 0.8).abs() < 1e-6, "{}", ff(0.5));
        // No preview: one 10 ms period, still on the ramp.
        assert!((ff(0.0) - 2.0).abs() < 1e-6, "{}", ff(0.0));
    }
}
