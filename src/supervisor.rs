//! The brake ECU's safety layer between the measurements and the blending strategy.
//!
//! Every control period it checks what a production brake ECU can check, and on a failed
//! check latches a degraded mode in which regeneration is handed to the friction brakes and
//! the strategy is no longer consulted (the fault stays latched until the end of the run, as a
//! diagnostic trouble code stays until the next ignition cycle):
//! - **non-finite inputs**: any measurement that is NaN or infinite;
//! - **battery**: the BMS reports a charge limit of zero below full charge;
//! - **wheel against vehicle speed** for 0.1 s while ABS is not modulating: a wheel faster
//!   than the car by more than 25 % of max(v, 2 m/s) (traction control holds drive slip to
//!   15 %), or slower by more than the ABS release slip plus 5 % of max(v, 2 m/s) (ABS releases
//!   any wheel beyond its release slip within a period or two, so deeper slip outside ABS is
//!   not physical braking; a healthy wheel on ice sits between 25 and 30 % slip for seconds).
//!   A car without ABS may lock a wheel, so there the slow side is not checked;
//! - **stuck wheel-speed sensor**: the same reading for 0.1 s while the car's speed changes;
//! - **noisy wheel-speed sensor**: two changes faster than 1000 rad/s² (beyond what a wheel can
//!   do under any brake or tyre torque) within 1 s;
//! - **achieved against commanded motor torque**: the measured torque departs from the ECU's
//!   model of the motor's lagged, envelope- and BMS-limited response by more than
//!   max(15 N·m, 15 %) for two periods.
//!
//! The handover: friction is commanded to the whole demand at once. When the motor itself
//! failed its torque is taken as gone; for sensor faults the motor's share decays with the
//! friction brake's own time constant τ_h, so that with the brake's first-order response the
//! sum stays at the demand during the handover.

use crate::strategy::{BrakeCommand, SensorFrame};
use crate::vehicle_model::VehicleModel;
use serde::Serialize;

/// One detection: when and why.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Detection {
    /// Simulated time of the first detection of this reason (the sensor frame's time), s.
    pub at_s: f64,
    /// What was detected, in words (e.g. "front wheel-speed sensor stuck").
    pub reason: String,
}

/// The supervisor's state.
#[derive(Debug, Clone)]
pub struct Supervisor {
    model: VehicleModel,
    motor_tau_s: f64,
    brake_tau_s: f64,
    expected_motor_nm: f64,
    mismatch_periods: u32,
    implausible_s: [f64; 2],
    /// Braking-side plausibility bound on (v − R·ω)/max(v, 2 m/s) (∞ without ABS).
    plausible_braking_slip: f64,
    last_omega: [f64; 2],
    last_v: f64,
    stuck_s: [f64; 2],
    stuck_dv: [f64; 2],
    fast_changes: [Vec<f64>; 2],
    /// Latched detections, in order.
    pub detections: Vec<Detection>,
    degraded: bool,
    motor_trusted: bool,
    handover: f64,
    held_motor_nm: f64,
    /// Set once the motor has been seen not to achieve its command: from then on its deficit
    /// is compensated by friction.
    motor_limited: bool,
}

/// Drive-side plausibility bound: (R·ω − v)/max(v, 2 m/s) beyond it is not physical.
const PLAUSIBLE_SLIP: f64 = 0.25;
/// Margin beyond the ABS release slip of the braking-side plausibility bound.
const PLAUSIBLE_BRAKING_MARGIN: f64 = 0.05;
const PLAUSIBLE_FLOOR_MPS: f64 = 2.0;
/// How long a check must fail in a row before it latches, s (10 periods of 10 ms).
const CHECK_TIME_S: f64 = 0.1;
/// Whether `t_s`, a sum of control periods, has reached [`CHECK_TIME_S`] (ten 0.01 s periods
/// sum to 0.0999…: compared with a round-off margin).
fn check_time_reached(t_s: f64) -> bool {
    t_s >= CHECK_TIME_S - 1e-9
}
const MAX_WHEEL_ACCEL: f64 = 1000.0;
const MOTOR_TOLERANCE_NM: f64 = 15.0;
const MOTOR_TOLERANCE_REL: f64 = 0.15;
/// Motor torque deficit below which a motor not yet seen to fail is not compensated, N·m
/// (motor shaft): the ECU's model of the motor's response matches a healthy motor to well
/// below it, so healthy runs are untouched.
const DEFICIT_DEADBAND_NM: f64 = 1.0;

impl Supervisor {
    /// A supervisor calibrated with `model` (the ECU's healthy model of the car).
    pub fn new(model: &VehicleModel) -> Self {
        Self {
            model: model.clone(),
            motor_tau_s: model.motor().time_constant_s,
            brake_tau_s: model.brake().time_constant_s,
            expected_motor_nm: 0.0,
            mismatch_periods: 0,
            implausible_s: [0.0; 2],
            plausible_braking_slip: {
                let b = &model.config().brakes;
                if b.abs_enabled {
                    PLAUSIBLE_SLIP.max(b.abs_release_slip + PLAUSIBLE_BRAKING_MARGIN)
                } else {
                    f64::INFINITY
                }
            },
            last_omega: [f64::NAN; 2],
            last_v: f64::NAN,
            stuck_s: [0.0; 2],
            stuck_dv: [0.0; 2],
            fast_changes: [Vec::new(), Vec::new()],
            detections: Vec::new(),
            degraded: false,
            motor_trusted: true,
            handover: 1.0,
            held_motor_nm: 0.0,
            motor_limited: false,
        }
    }

    /// Whether regeneration has been withdrawn for a detected fault.
    pub fn degraded(&self) -> bool {
        self.degraded
    }

    /// Whether the motor has been seen not to achieve its command (two periods beyond the
    /// tolerance): from then on its deficit goes to friction.
    pub fn motor_limited(&self) -> bool {
        self.motor_limited
    }

    /// The regenerative motor torque the motor is missing now, N·m ≥ 0 (motor shaft): the
    /// ECU's model of its response to the commands sent minus what `input` measures, once the
    /// motor has been seen not to achieve its command (two periods beyond the tolerance);
    /// 0 before that and for a healthy motor. The ECU asks friction for its wheel torque.
    pub fn motor_deficit_nm(&self, input: &SensorFrame) -> f64 {
        let measured = input.motor_torque_nm;
        if !measured.is_finite() {
            return 0.0;
        }
        // Both ≤ 0 while braking: a deficit is a measured torque less negative than expected.
        let deficit = (measured.min(0.0) - self.expected_motor_nm.min(0.0)).max(0.0);
        if self.motor_limited || deficit > DEFICIT_DEADBAND_NM {
            deficit
        } else {
            0.0
        }
    }

    fn detect(&mut self, t: f64, reason: String, motor_failed: bool) {
        if !self.degraded {
            self.degraded = true;
            self.held_motor_nm = self.expected_motor_nm.min(0.0);
        }
        if motor_failed {
            self.motor_trusted = false;
        }
        if !self.detections.iter().any(|d| d.reason == reason) {
            self.detections.push(Detection { at_s: t, reason });
        }
    }

    /// Records a detection made elsewhere (e.g. a controller that fell back) without changing
    /// the mode.
    pub fn note(&mut self, t: f64, reason: &str) {
        if !self.detections.iter().any(|d| d.reason == reason) {
            self.detections.push(Detection {
                at_s: t,
                reason: reason.to_string(),
            });
        }
    }

    /// Checks this period's measurements (`abs_active` from the hydraulic unit).
    pub fn check(&mut self, input: &SensorFrame, abs_active: bool) {
        let t = input.time_s;
        let dt = input.dt_s;
        let signals = [
            ("vehicle speed", input.v_mps),
            ("front wheel speed", input.omega_front),
            ("rear wheel speed", input.omega_rear),
            ("motor torque", input.motor_torque_nm),
            ("state of charge", input.soc),
        ];
        for (name, x) in signals {
            if !x.is_finite() {
                self.detect(t, format!("non-finite {name} measurement"), false);
            }
        }
        // The BMS refusing all charge below full is a battery fault: regeneration is pointless.
        if input.charge_current_limit_a <= 0.0 && input.soc.is_finite() && input.soc < 0.99 {
            self.detect(
                t,
                "battery accepts no charge (BMS charge limit 0 below full)".into(),
                false,
            );
        }
        if !input.v_mps.is_finite() {
            return;
        }
        let r = self.model.tire_radius_m();
        let omegas = [input.omega_front, input.omega_rear];
        let names = ["front", "rear"];
        let mut deviating = [false; 2];
        for i in 0..2 {
            let w = omegas[i];
            if !w.is_finite() {
                continue;
            }
            // Plausibility against the vehicle speed.
            let scale = input.v_mps.max(PLAUSIBLE_FLOOR_MPS);
            let ahead = w * r - input.v_mps;
            if !abs_active && (ahead > PLAUSIBLE_SLIP * scale || -ahead > self.plausible_braking_slip * scale) {
                self.implausible_s[i] += dt;
            } else {
                self.implausible_s[i] = 0.0;
            }
            deviating[i] = check_time_reached(self.implausible_s[i]);
            // Stuck: the same reading while the car's speed changes.
            if self.last_omega[i] == w && input.v_mps > 1.0 {
                self.stuck_s[i] += dt;
                self.stuck_dv[i] += (input.v_mps - self.last_v).abs();
            } else {
                self.stuck_s[i] = 0.0;
                self.stuck_dv[i] = 0.0;
            }
            if check_time_reached(self.stuck_s[i]) && self.stuck_dv[i] > 0.05 {
                self.detect(t, format!("{} wheel-speed sensor stuck", names[i]), false);
            }
            // Noise: changes no wheel can make.
            if self.last_omega[i].is_finite() && (w - self.last_omega[i]).abs() > MAX_WHEEL_ACCEL * dt {
                self.fast_changes[i].retain(|&x| t - x < 1.0);
                self.fast_changes[i].push(t);
                if self.fast_changes[i].len() >= 2 {
                    self.detect(t, format!("{} wheel-speed sensor noisy", names[i]), false);
                }
            }
            self.last_omega[i] = w;
        }
        self.last_v = input.v_mps;
        match deviating {
            [true, true] => self.detect(
                t,
                "vehicle speed estimate implausible against both wheel speeds".into(),
                false,
            ),
            [true, false] => self.detect(t, "front wheel speed implausible against vehicle speed".into(), false),
            [false, true] => self.detect(t, "rear wheel speed implausible against vehicle speed".into(), false),
            _ => {}
        }
        // Achieved against commanded motor torque.
        if input.motor_torque_nm.is_finite() {
            let e = (input.motor_torque_nm - self.expected_motor_nm).abs();
            if e > MOTOR_TOLERANCE_NM.max(MOTOR_TOLERANCE_REL * self.expected_motor_nm.abs()) {
                self.mismatch_periods += 1;
            } else {
                self.mismatch_periods = 0;
            }
            if self.mismatch_periods >= 2 {
                // A degraded motor is still used within what it gives: the ECU's torque
                // compensation ([`Supervisor::motor_deficit_nm`]) hands the rest to friction;
                // the mode is not latched, so a still-working motor is never dropped.
                self.motor_limited = true;
                self.note(t, "motor torque not achieved (commanded vs measured)");
            }
        }
    }

    /// The command to send: the strategy's while healthy (`None` when it was not asked),
    /// else the degraded handover to friction for demand `input.demand_nm`.
    pub fn arbitrate(&mut self, input: &SensorFrame, asked: Option<BrakeCommand>) -> BrakeCommand {
        if !self.degraded {
            if let Some(c) = asked {
                return c;
            }
        }
        let decay = if self.motor_trusted {
            (-input.dt_s / self.brake_tau_s).exp()
        } else {
            0.0
        };
        self.handover *= decay;
        // Friction is asked for the whole demand at once; the motor's share decays as the
        // friction's first-order response builds, so motor + friction ≈ demand throughout.
        // The motor never brakes more than a demand that has fallen below its held share.
        let motor = if input.demand_nm > 0.0 {
            (self.held_motor_nm * self.handover).max(-self.model.motor_for_wheel(input.demand_nm))
        } else {
            0.0
        };
        BrakeCommand {
            motor_torque_nm: motor,
            friction_front_nm: self.model.friction_front(input.demand_nm, 0.0),
            friction_rear_nm: None,
        }
    }

    /// Advances the ECU's model of the motor's response to the command `motor_cmd_nm` sent for
    /// the coming period: clipped to the envelope at the measured motor speed i_t·ω₁ and to the
    /// BMS charge-power limit of `input`, then the first-order lag τ_m over one period.
    pub fn expect(&mut self, motor_cmd_nm: f64, input: &SensorFrame) {
        let m = &self.model;
        let w_m = m.gear_ratio() * input.omega_front;
        // Only a regenerative command needs the bound (a driving one is clamped from above).
        let lo = -m
            .motor()
            .regen_torque_bound_for(w_m, input.charge_power_limit_w, (-motor_cmd_nm).max(0.0));
        let hi = if w_m.is_finite() {
            m.motor().max_drive_torque(w_m)
        } else {
            m.motor().peak_torque_nm
        };
        let target = motor_cmd_nm.clamp(lo.min(0.0), hi);
        let alpha = 1.0 - (-input.dt_s / self.motor_tau_s).exp();
        self.expected_motor_nm += alpha * (target - self.expected_motor_nm);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::{Road, VehicleConfig};

    fn model(abs_enabled: bool) -> VehicleModel {
        let mut cfg = VehicleConfig::default();
        cfg.brakes.abs_enabled = abs_enabled;
        VehicleModel::new(&cfg, Road::Ice).unwrap()
    }

    /// Runs `periods` control periods at 20 m/s with the front wheel at braking slip `slip`
    /// (the rear rolling freely), outside ABS; whether the supervisor latched a fault.
    fn degraded_after(m: &VehicleModel, slip: f64, periods: usize) -> bool {
        let mut sup = Supervisor::new(m);
        let mut f = m.rolling_frame(20.0, 0.5, 500.0);
        f.omega_front = 20.0 * (1.0 - slip) / m.tire_radius_m();
        for k in 0..periods {
            f.time_s = k as f64 * f.dt_s;
            sup.check(&f, false);
        }
        sup.degraded()
    }

    #[test]
    fn braking_slip_up_to_the_abs_release_slip_is_plausible() {
        // Default car: ABS releases beyond 30 % slip, so the bound is 35 %. A wheel on ice at
        // 28 % slip for 2 s (ABS idle: no release yet) is a healthy wheel, not a sensor fault.
        let m = model(true);
        assert!(!degraded_after(&m, 0.28, 200));
        assert!(!degraded_after(&m, 0.34, 200));
        // 40 % for 0.1 s outside ABS cannot happen with ABS on: latched after 10 periods, not 9.
        assert!(!degraded_after(&m, 0.40, 9));
        assert!(degraded_after(&m, 0.40, 10));
        // Without ABS a wheel may lock: no braking-side bound.
        assert!(!degraded_after(&model(false), 1.0, 200));
    }

    #[test]
    fn a_wheel_ahead_of_the_car_by_more_than_a_quarter_is_implausible() {
        let m = model(true);
        // Drive side: (R·ω − v)/v = 0.26 for 0.1 s.
        assert!(degraded_after(&m, -0.26, 10));
        assert!(!degraded_after(&m, -0.24, 200));
    }

    /// The motor's deficit: the measured regenerative torque short of the expected one,
    /// counted beyond a 1 N·m deadband until the motor is seen to fail (two periods beyond
    /// max(15 N·m, 15 %)), then all of it; never for over-delivery or a NaN reading.
    #[test]
    fn the_motor_deficit_counts_beyond_a_deadband_then_all_of_it() {
        let m = model(true);
        let mut sup = Supervisor::new(&m);
        sup.expected_motor_nm = -100.0;
        let mut f = m.rolling_frame(20.0, 0.5, 1000.0);
        let deficit = |sup: &Supervisor, f: &mut SensorFrame, measured: f64| {
            f.motor_torque_nm = measured;
            sup.motor_deficit_nm(f)
        };
        assert_eq!(deficit(&sup, &mut f, -99.5), 0.0);
        assert_eq!(deficit(&sup, &mut f, -99.0), 0.0, "exactly the deadband");
        assert_eq!(deficit(&sup, &mut f, -98.5), 1.5);
        assert_eq!(deficit(&sup, &mut f, -101.0), 0.0, "more than expected");
        assert_eq!(deficit(&sup, &mut f, 5.0), 100.0, "driving: all of the regeneration");
        assert_eq!(deficit(&sup, &mut f, f64::NAN), 0.0);
        // The motor gives nothing: seen to fail on the second period, noted once (a third
        // adds no record), and the mode is not latched.
        f.motor_torque_nm = 0.0;
        sup.check(&f, false);
        assert!(!sup.motor_limited());
        sup.check(&f, false);
        assert!(sup.motor_limited() && !sup.degraded());
        sup.check(&f, false);
        assert_eq!(sup.detections.len(), 1, "{:?}", sup.detections);
        assert!(sup.detections[0].reason.contains("motor torque not achieved"));
        // From then on a deficit inside the deadband counts too.
        assert_eq!(deficit(&sup, &mut f, -99.5), 0.5);
    }

    /// Stuck: the same front reading for 0.1 s while the car slows by 0.01 m/s per period
    /// latches on the eleventh period (the first has nothing to compare with); not at a
    /// constant speed (a wheel rolling steadily reads the same), nor below 1 m/s.
    #[test]
    fn a_wheel_speed_sensor_that_stops_changing_while_the_car_slows_is_stuck() {
        let m = model(true);
        let r = m.tire_radius_m();
        let run = |v0: f64, dv: f64, periods: usize| {
            let mut sup = Supervisor::new(&m);
            let mut f = m.rolling_frame(v0, 0.5, 500.0);
            for k in 0..periods {
                f.time_s = k as f64 * f.dt_s;
                f.v_mps = v0 - dv * k as f64;
                f.omega_rear = f.v_mps / r;
                sup.check(&f, false);
            }
            sup
        };
        assert!(!run(20.0, 0.01, 10).degraded());
        let sup = run(20.0, 0.01, 11);
        let got: Vec<&str> = sup.detections.iter().map(|d| d.reason.as_str()).collect();
        assert_eq!(got, ["front wheel-speed sensor stuck"]);
        assert_eq!(sup.detections[0].at_s, 0.1);
        assert!(!run(20.0, 0.0, 100).degraded(), "constant speed");
        assert!(!run(0.95, 0.01, 60).degraded(), "below 1 m/s");
    }

    /// Noise: two changes of the front reading faster than 1000 rad/s² (10 rad/s in a 10 ms
    /// period) within 1 s latch; one does not, changes of exactly 10 rad/s do not count, and
    /// two 1.5 s apart do not latch.
    #[test]
    fn two_impossible_wheel_speed_changes_within_a_second_are_noise() {
        let m = model(true);
        let r = m.tire_radius_m();
        // (time, front reading) after a first period at 60 rad/s (v = 60·R).
        let run = |steps: &[(f64, f64)]| {
            let mut sup = Supervisor::new(&m);
            let mut f = m.rolling_frame(60.0 * r, 0.5, 500.0);
            f.omega_front = 60.0;
            f.omega_rear = 60.0;
            sup.check(&f, false);
            for &(t, w) in steps {
                f.time_s = t;
                f.omega_front = w;
                sup.check(&f, false);
            }
            sup
        };
        assert!(!run(&[(0.01, 72.0)]).degraded(), "one change");
        assert!(
            !run(&[(0.01, 70.0), (0.02, 60.0), (0.03, 70.0), (0.04, 60.0)]).degraded(),
            "exactly 10 rad/s"
        );
        let sup = run(&[(2.0, 72.0), (2.5, 60.0)]);
        let got: Vec<(f64, &str)> = sup.detections.iter().map(|d| (d.at_s, d.reason.as_str())).collect();
        assert_eq!(got, [(2.5, "front wheel-speed sensor noisy")]);
        assert!(!run(&[(2.0, 72.0), (3.5, 60.0)]).degraded(), "1.5 s apart");
    }

    /// Which wheel is implausible is named: both (the vehicle speed is then the suspect), or
    /// the rear alone.
    #[test]
    fn an_implausible_speed_names_the_wheels_that_disagree() {
        let m = model(true);
        let r = m.tire_radius_m();
        let reasons = |front_slip: f64, rear_slip: f64| {
            let mut sup = Supervisor::new(&m);
            let mut f = m.rolling_frame(20.0, 0.5, 500.0);
            f.omega_front = 20.0 * (1.0 - front_slip) / r;
            f.omega_rear = 20.0 * (1.0 - rear_slip) / r;
            for k in 0..10 {
                f.time_s = k as f64 * f.dt_s;
                sup.check(&f, false);
            }
            sup.detections.iter().map(|d| d.reason.clone()).collect::<Vec<_>>()
        };
        assert_eq!(
            reasons(0.4, 0.4),
            ["vehicle speed estimate implausible against both wheel speeds"]
        );
        assert_eq!(
            reasons(0.0, 0.4),
            ["rear wheel speed implausible against vehicle speed"]
        );
        assert_eq!(
            reasons(0.4, 0.0),
            ["front wheel speed implausible against vehicle speed"]
        );
    }

    /// The motor check's tolerance is max(15 N·m, 15 % of the expected torque): expecting
    /// −200 N·m, 25 and exactly 30 N·m off pass, 35 N·m off for two periods in a row is a
    /// motor seen to fail (one period, then a good one, is not).
    #[test]
    fn the_motor_check_allows_fifteen_percent_for_two_periods() {
        let m = model(true);
        assert_eq!(MOTOR_TOLERANCE_REL * 200.0, 30.0);
        let limited_after = |measured: &[f64]| {
            let mut sup = Supervisor::new(&m);
            let mut f = m.rolling_frame(20.0, 0.5, 1000.0);
            for &t in measured {
                sup.expected_motor_nm = -200.0;
                f.motor_torque_nm = t;
                sup.check(&f, false);
            }
            sup.motor_limited()
        };
        assert!(!limited_after(&[-175.0, -175.0, -175.0]));
        assert!(!limited_after(&[-170.0, -170.0, -170.0]), "exactly the tolerance");
        assert!(!limited_after(&[-165.0, -200.0, -165.0, -200.0]), "never two in a row");
        assert!(limited_after(&[-165.0, -165.0]));
        assert!(limited_after(&[-235.0, -235.0]), "too much as well");
    }

    /// The ECU's model of the motor's response is limited by the BMS charge power at the
    /// measured motor speed: asked for 300 N·m at 20 m/s with 5 kW of charge accepted, it
    /// settles where the electrical power is −5 kW.
    #[test]
    fn the_expected_motor_torque_respects_the_charge_power_limit() {
        let m = model(true);
        let mut sup = Supervisor::new(&m);
        let mut f = m.rolling_frame(20.0, 0.5, 1000.0);
        f.charge_power_limit_w = 5000.0;
        for _ in 0..200 {
            sup.expect(-300.0, &f);
        }
        let w_m = m.gear_ratio() * 20.0 / m.tire_radius_m();
        let t = sup.expected_motor_nm;
        let p = m.motor().electrical_power(t, w_m);
        assert!(t < -10.0 && t > -m.motor().max_regen_torque(w_m), "{t}");
        assert!((p + 5000.0).abs() < 1e-3, "{t} N·m gives {p} W");
    }

    /// Detections and notes are recorded once per reason, at their first time; a note does
    /// not degrade, a detection does.
    #[test]
    fn each_reason_is_recorded_once_at_its_first_time() {
        let m = model(true);
        let mut sup = Supervisor::new(&m);
        sup.note(1.0, "controller fell back");
        sup.note(2.0, "controller fell back");
        assert!(!sup.degraded());
        sup.detect(3.0, "front wheel-speed sensor stuck".into(), false);
        sup.detect(4.0, "front wheel-speed sensor stuck".into(), false);
        sup.detect(5.0, "rear wheel-speed sensor noisy".into(), false);
        assert!(sup.degraded());
        let got: Vec<(f64, &str)> = sup.detections.iter().map(|d| (d.at_s, d.reason.as_str())).collect();
        assert_eq!(
            got,
            [
                (1.0, "controller fell back"),
                (3.0, "front wheel-speed sensor stuck"),
                (5.0, "rear wheel-speed sensor noisy")
            ]
        );
    }

    /// A BMS that accepts no charge below 99 % SOC is a battery fault; at 99 % and above a
    /// zero limit is a full pack.
    #[test]
    fn a_zero_charge_limit_below_full_is_a_battery_fault() {
        let m = model(true);
        for (soc, fault) in [(0.5, true), (0.989, true), (0.99, false), (0.995, false)] {
            let mut sup = Supervisor::new(&m);
            let mut f = m.rolling_frame(20.0, soc, 1000.0);
            f.charge_current_limit_a = 0.0;
            sup.check(&f, false);
            assert_eq!(sup.degraded(), fault, "SOC {soc}: {:?}", sup.detections);
            // A small positive limit is no fault.
            let mut sup = Supervisor::new(&m);
            f.charge_current_limit_a = 0.1;
            sup.check(&f, false);
            assert!(!sup.degraded(), "SOC {soc}");
        }
    }

    #[test]
    fn degraded_handover_never_brakes_beyond_a_falling_demand() {
        let m = model(true);
        let mut sup = Supervisor::new(&m);
        let mut f = m.rolling_frame(20.0, 0.5, 1000.0);
        // The ECU's model of the motor settles on a 100 N·m regenerative command.
        for _ in 0..100 {
            sup.expect(-100.0, &f);
        }
        sup.detect(0.0, "test".into(), false);
        // Handover with τ_h = 80 ms: after one 10 ms period the held share is
        // −100·exp(−0.125) = −88.25 N·m while the demand still needs more than that.
        let c = sup.arbitrate(&f, None);
        let held = sup.held_motor_nm;
        assert!((held + 100.0).abs() < 1e-6, "{held}");
        assert!((c.motor_torque_nm - held * (-0.125f64).exp()).abs() < 1e-9, "{c:?}");
        assert!((c.friction_front_nm - m.friction_front(1000.0, 0.0)).abs() < 1e-9);
        // The demand falls to 100 N·m at the wheels: the motor brakes no more than it.
        f.demand_nm = 100.0;
        let c = sup.arbitrate(&f, None);
        assert!((c.motor_torque_nm + m.motor_for_wheel(100.0)).abs() < 1e-9, "{c:?}");
        assert!((m.wheel_for_motor(-c.motor_torque_nm) - 100.0).abs() < 1e-9);
    }
}
