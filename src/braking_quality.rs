//! Braking quality (issue 11): how well the blend delivers the driver's braking demand, in
//! every run, whatever the strategy.
//!
//! - **Torque tracking**: the braking torque delivered at the wheels, T_ach = T_f1 + T_f2 +
//!   max(−T_m,wheel, 0) (friction after ABS and the hold of a locked wheel, plus the motor's
//!   regenerative wheel torque), against the demand T_total; its integral ∫|T_total − T_ach| dt
//!   (N·m·s), the part of it that is short of the demand, and the deepest shortfall
//!   max(T_total − T_ach) (N·m), also as the deceleration that torque would have given,
//!   (T_total − T_ach)/(R_t·m_eff) with m_eff = m + ΣJ/R_t² (m/s²). Over every plant step
//!   with a braking demand while the car moves (v > v_ε).
//! - **Jerk**: da/dt of the car's mean deceleration over each control period, between two
//!   consecutive braking periods that end above v_ε (the stop at standstill itself, a step in
//!   a to 0, is left out); RMS and peak |da/dt|, m/s³. It includes the demand's own rise: a
//!   0.3 s ramp to 0.8 g is 0.8·g/0.3 s = 26 m/s³.
//! - **Time in each limit** while braking and moving: the motor held at what it can give (T_m
//!   < 0 and within 0.5 N·m of the plant's lower torque bound of the step: the envelope,
//!   and the BMS charge power or a fault's cap where the command would pass them; a strategy
//!   asks no more than its own model of these limits allows, so this counts faults and model
//!   error), the charge current within 1 % of the BMS limit I_max > 0 (a strategy braking at
//!   the charge limit), and ABS modulating either axle. (The slip limit's time is the
//!   summary's `slip_violation_s`.)
//! - **Braking distribution** against ECE R13-H Annex 5 (SPEC §8 "Braking regulations",
//!   [`crate::braking_distribution`]): the braking force each axle applies (front: friction
//!   and the motor's regenerative torque; rear: friction) over R_t, each step's braking rate
//!   and adhesion use, the time the rear would lock first and the time an axle uses more
//!   adhesion than the minimum-braking-rate rule allows, over the same steps.

use crate::braking_distribution::{AxleGeometry, DistributionCheck};
use crate::plant::tire::SLIP_SPEED_FLOOR_MPS;
use crate::plant::{PlantState, StepOutputs};
use serde::Serialize;

/// Distance to the motor's lower torque bound within which it counts as on it, N·m.
const MOTOR_BOUND_TOL_NM: f64 = 0.5;
/// Share of I_max above which the charge current counts as on its limit.
const CHARGE_LIMIT_SHARE: f64 = 0.99;

/// The braking-quality section of a run's summary (module docs).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct BrakingQuality {
    /// ∫|T_total − T_ach| dt while braking and moving, N·m·s.
    pub torque_tracking_error_nms: f64,
    /// Of it, the shortfall ∫max(T_total − T_ach, 0) dt, N·m·s (the rest is torque delivered
    /// beyond the demand).
    pub torque_shortfall_nms: f64,
    /// Mean |T_total − T_ach| over that time, N·m (0 without braking).
    pub torque_tracking_error_mean_nm: f64,
    /// Deepest shortfall max(T_total − T_ach), N·m (≥ 0; 0 if never short).
    pub deepest_dip_nm: f64,
    /// The deepest shortfall as a deceleration, (T_total − T_ach)/(R_t·m_eff), m/s².
    pub deepest_dip_mps2: f64,
    /// RMS of da/dt between consecutive braking control periods, m/s³.
    pub jerk_rms_mps3: f64,
    /// Peak |da/dt| between consecutive braking control periods, m/s³.
    pub jerk_peak_mps3: f64,
    /// Time braking and moving, s (the time the figures above are over).
    pub braking_time_s: f64,
    /// Time with the motor held at the plant's lower torque bound (module docs), s.
    pub motor_at_bound_s: f64,
    /// Time with the charge current on the BMS limit, s.
    pub charge_limit_s: f64,
    /// Time with ABS modulating either axle, s.
    pub abs_active_s: f64,
    /// The braking distribution against ECE R13-H Annex 5 (module docs).
    pub distribution: DistributionCheck,
}

/// Accumulates [`BrakingQuality`] over a run: [`BrakingQualityTracker::plant_step`] after every
/// plant step, [`BrakingQualityTracker::control_period`] at the start of every control period.
#[derive(Debug, Clone)]
pub struct BrakingQualityTracker {
    /// Tyre radius R_t, m.
    radius_m: f64,
    /// m_eff = m + ΣJ/R_t², kg.
    effective_mass_kg: f64,
    geometry: AxleGeometry,
    q: BrakingQuality,
    /// Speed and braking flag at the start of the last control period.
    last_period: Option<(f64, bool)>,
    /// Mean acceleration of the last braking period that ended above v_ε, m/s².
    last_accel: Option<f64>,
    jerk_sq_sum: f64,
    jerk_count: usize,
}

impl BrakingQualityTracker {
    /// A tracker for a car of tyre radius `radius_m` (m), effective mass `effective_mass_kg`
    /// (m + ΣJ/R_t², kg) and axle geometry `geometry`.
    pub fn new(radius_m: f64, effective_mass_kg: f64, geometry: AxleGeometry) -> Self {
        Self {
            radius_m,
            effective_mass_kg,
            geometry,
            q: BrakingQuality::default(),
            last_period: None,
            last_accel: None,
            jerk_sq_sum: 0.0,
            jerk_count: 0,
        }
    }

    /// One plant step of `dt` s that ended in state `s` with outputs `o`, under the braking
    /// demand `demand_nm` (N·m at the wheels, > 0 braking).
    pub fn plant_step(&mut self, demand_nm: f64, s: &PlantState, o: &StepOutputs, dt: f64) {
        let braking = demand_nm > 0.0;
        if !braking || s.v_mps <= SLIP_SPEED_FLOOR_MPS {
            return;
        }
        let q = &mut self.q;
        let achieved = o.friction_front_nm + o.friction_rear_nm + (-o.motor_wheel_torque_nm).max(0.0);
        let short = demand_nm - achieved;
        q.braking_time_s += dt;
        q.torque_tracking_error_nms += short.abs() * dt;
        q.torque_shortfall_nms += short.max(0.0) * dt;
        if short > q.deepest_dip_nm {
            q.deepest_dip_nm = short;
        }
        let regenerating = o.motor_torque_nm < 0.0;
        if regenerating && o.motor_torque_nm <= o.motor_torque_min_nm + MOTOR_BOUND_TOL_NM {
            q.motor_at_bound_s += dt;
        }
        if o.charge_limit_a > 0.0 && -o.battery_current_a >= CHARGE_LIMIT_SHARE * o.charge_limit_a {
            q.charge_limit_s += dt;
        }
        if o.abs_active[0] || o.abs_active[1] {
            q.abs_active_s += dt;
        }
        let front = o.friction_front_nm + (-o.motor_wheel_torque_nm).max(0.0);
        let forces = [front / self.radius_m, o.friction_rear_nm / self.radius_m];
        q.distribution.add(&self.geometry, forces, dt);
    }

    /// The start of a control period of `dt_s` s at speed `v_mps` (m/s), `braking` when the
    /// period has a braking demand. The mean acceleration of the period that just ended is
    /// (v − v_start)/dt_s; the jerk between two consecutive braking periods that both end
    /// above v_ε is their difference over dt_s.
    pub fn control_period(&mut self, v_mps: f64, braking: bool, dt_s: f64) {
        if let Some((v_start, was_braking)) = self.last_period {
            if was_braking && v_mps > SLIP_SPEED_FLOOR_MPS && dt_s > 0.0 {
                let a = (v_mps - v_start) / dt_s;
                if let Some(a_prev) = self.last_accel {
                    let jerk = (a - a_prev) / dt_s;
                    self.jerk_sq_sum += jerk * jerk;
                    self.jerk_count += 1;
                    self.q.jerk_peak_mps3 = self.q.jerk_peak_mps3.max(jerk.abs());
                }
                self.last_accel = Some(a);
            } else {
                self.last_accel = None;
            }
        }
        self.last_period = Some((v_mps, braking));
    }

    /// The section at the end of the run.
    pub fn finish(&self) -> BrakingQuality {
        let mut q = self.q;
        if q.braking_time_s > 0.0 {
            q.torque_tracking_error_mean_nm = q.torque_tracking_error_nms / q.braking_time_s;
        }
        if self.jerk_count > 0 {
            q.jerk_rms_mps3 = (self.jerk_sq_sum / self.jerk_count as f64).sqrt();
        }
        let scale = self.radius_m * self.effective_mass_kg;
        if scale > 0.0 {
            q.deepest_dip_mps2 = q.deepest_dip_nm / scale;
        }
        q
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn geometry() -> AxleGeometry {
        AxleGeometry::of(&crate::config::Body::default())
    }

    fn state(v: f64) -> PlantState {
        let p = crate::plant::Plant::new(&crate::config::VehicleConfig::default(), crate::config::Road::Dry).unwrap();
        p.rolling_state(v, 0.5)
    }

    /// Hand values: three braking steps at 10 m/s of different lengths (0.5, 0.25 and 0.2 s,
    /// so that a time counted in the wrong step shows), one at v_ε and one without demand.
    #[test]
    fn tracking_limits_and_abs_time_from_hand_made_steps() {
        let mut t = BrakingQualityTracker::new(0.3, 2000.0, geometry());
        // A: demand 1000 N·m, friction 300 + 100, motor −500 N·m at the wheel: short 100 N·m;
        // motor on its bound (−60 against −60.3), charging 99.5 A of I_max 100 A.
        let a = StepOutputs {
            friction_front_nm: 300.0,
            friction_rear_nm: 100.0,
            motor_wheel_torque_nm: -500.0,
            motor_torque_nm: -60.0,
            motor_torque_min_nm: -60.3,
            battery_current_a: -99.5,
            charge_limit_a: 100.0,
            ..StepOutputs::default()
        };
        t.plant_step(1000.0, &state(10.0), &a, 0.5);
        // B: demand 800, friction 700 + 300 (over-delivers by 200 N·m), motor driving +50 N·m
        // at the wheel (not braking torque), 0.6 N·m above its bound, 98.9 A; ABS on the rear.
        let b = StepOutputs {
            friction_front_nm: 700.0,
            friction_rear_nm: 300.0,
            motor_wheel_torque_nm: 50.0,
            motor_torque_nm: -59.7,
            motor_torque_min_nm: -60.3,
            battery_current_a: -98.9,
            charge_limit_a: 100.0,
            abs_active: [false, true],
            ..StepOutputs::default()
        };
        t.plant_step(800.0, &state(10.0), &b, 0.25);
        // C: short by 400 N·m; the motor idle (T_m = 0) within 0.5 N·m of a bound of −0.3 N·m
        // (a nearly full pack): not held at a limit, it is not braking. I_max = 0.
        let c = StepOutputs {
            friction_front_nm: 400.0,
            motor_torque_min_nm: -0.3,
            ..StepOutputs::default()
        };
        t.plant_step(800.0, &state(10.0), &c, 0.2);
        // Not counted: exactly at v_ε, and no demand.
        t.plant_step(5000.0, &state(SLIP_SPEED_FLOOR_MPS), &c, 0.5);
        t.plant_step(0.0, &state(10.0), &c, 0.5);
        let q = t.finish();
        let near = |a: f64, b: f64, what: &str| assert!((a - b).abs() < 1e-9 * b.abs().max(1.0), "{what}: {a} vs {b}");
        near(q.braking_time_s, 0.95, "braking time");
        near(
            q.torque_tracking_error_nms,
            0.5 * 100.0 + 0.25 * 200.0 + 0.2 * 400.0,
            "∫|error|",
        );
        near(q.torque_shortfall_nms, 0.5 * 100.0 + 0.2 * 400.0, "∫ shortfall");
        near(q.torque_tracking_error_mean_nm, 180.0 / 0.95, "mean |error|");
        near(q.deepest_dip_nm, 400.0, "deepest dip");
        near(
            q.deepest_dip_mps2,
            400.0 / (0.3 * 2000.0),
            "deepest dip as deceleration",
        );
        near(q.motor_at_bound_s, 0.5, "motor on its bound");
        near(q.charge_limit_s, 0.5, "charge limit");
        near(q.abs_active_s, 0.25, "ABS");
        assert_eq!((q.jerk_rms_mps3, q.jerk_peak_mps3), (0.0, 0.0));
        // Axle forces: the front's friction plus the motor's braking torque (not B's drive).
        let g = geometry();
        let f = |front: f64, rear: f64| g.adhesion_use([front / 0.3, rear / 0.3]);
        let (fa, fb, fc) = (f(800.0, 100.0), f(700.0, 300.0), f(400.0, 0.0));
        near(
            q.distribution.max_front_adhesion,
            fa[0].max(fb[0]).max(fc[0]),
            "front adhesion",
        );
        near(q.distribution.max_rear_adhesion, fa[1].max(fb[1]), "rear adhesion");
    }

    /// Jerk from the speeds at period starts: accelerations −1, −3, −2, −2 m/s² over 0.1 s
    /// periods give jerks −20, +10 and 0 m/s³ (RMS √(500/3), peak 20). A coasting period
    /// breaks the chain (the −10 m/s² after it has no predecessor), and a period that ends at
    /// standstill is not counted.
    #[test]
    fn jerk_is_the_change_of_the_periods_mean_deceleration() {
        let mut t = BrakingQualityTracker::new(0.3, 2000.0, geometry());
        let dt = 0.1;
        let mut v = 20.0;
        t.control_period(v, true, dt);
        for a in [-1.0, -3.0, -2.0] {
            v += a * dt;
            t.control_period(v, true, dt);
        }
        let q = t.finish();
        assert!((q.jerk_rms_mps3 - 250f64.sqrt()).abs() < 1e-9, "{q:?}");
        assert!((q.jerk_peak_mps3 - 20.0).abs() < 1e-9, "{q:?}");
        // The braking period goes on at −2 m/s², then a coasting period starts.
        v -= 0.2;
        t.control_period(v, false, dt);
        v -= 0.01;
        t.control_period(v, true, dt);
        v -= 1.0;
        t.control_period(v, true, dt);
        t.control_period(0.0, true, dt);
        let q = t.finish();
        assert!((q.jerk_peak_mps3 - 20.0).abs() < 1e-9, "{q:?}");
        assert!((q.jerk_rms_mps3 - (500.0f64 / 3.0).sqrt()).abs() < 1e-9, "{q:?}");
    }

    /// A control period of zero length (a run that ends on a period start) has no mean
    /// acceleration: it breaks the chain and adds no jerk, and no NaN reaches the summary.
    #[test]
    fn a_zero_length_period_adds_no_jerk() {
        let mut t = BrakingQualityTracker::new(0.3, 2000.0, geometry());
        t.control_period(20.0, true, 0.1);
        t.control_period(19.9, true, 0.1);
        t.control_period(19.9, true, 0.0);
        let q = t.finish();
        assert_eq!((q.jerk_rms_mps3, q.jerk_peak_mps3), (0.0, 0.0), "{q:?}");
        // The chain starts again after it: −1 then −3 m/s² over 0.1 s is 20 m/s³.
        t.control_period(19.8, true, 0.1);
        t.control_period(19.5, true, 0.1);
        let q = t.finish();
        assert!(
            (q.jerk_peak_mps3 - 20.0).abs() < 1e-9 && (q.jerk_rms_mps3 - 20.0).abs() < 1e-9,
            "{q:?}"
        );
    }

    /// A run without braking reports zeros, not 0/0: the mean error over no braking time, the
    /// RMS jerk over no pairs of periods, the dip as a deceleration with no scale (R_t·m_eff
    /// = 0, which a checked car never has).
    #[test]
    fn a_run_without_braking_reports_zeros_not_nan() {
        let q = BrakingQualityTracker::new(0.3, 2000.0, geometry()).finish();
        assert_eq!(q, BrakingQuality::default());
        let q = BrakingQualityTracker::new(0.0, 0.0, geometry()).finish();
        assert_eq!(q, BrakingQuality::default());
    }

    /// A period that ends exactly at v_ε is left out like one that ends at standstill (the
    /// jerk counts periods that end above it).
    #[test]
    fn a_period_that_ends_at_the_speed_floor_adds_no_jerk() {
        let v_eps = SLIP_SPEED_FLOOR_MPS;
        let mut t = BrakingQualityTracker::new(0.3, 2000.0, geometry());
        t.control_period(v_eps + 0.3, true, 0.1);
        t.control_period(v_eps + 0.2, true, 0.1);
        t.control_period(v_eps, true, 0.1);
        let q = t.finish();
        assert_eq!((q.jerk_rms_mps3, q.jerk_peak_mps3), (0.0, 0.0), "{q:?}");
    }
}
