//! The vehicle model a controller is calibrated with: what the brake ECU *believes* about the
//! car, never the car itself.
//!
//! A strategy, the brake ECU's supervisor and the driver are built from a [`VehicleModel`]
//! and see the car only through a [`SensorFrame`] each control
//! period. The model's parameters start from a [`VehicleConfig`] and a road (the controller's
//! belief of μ); they need not match the plant that is simulated. That is what makes
//! model-mismatch studies possible: build the plant from one config and the model from
//! another (a 10 % heavier car, a dry-road tyre on a wet road), and the run's provenance
//! records both (`summary.json` → `provenance.model`).
//!
//! It holds parameters only: no state, no faults (those act on the plant's actuators and on
//! the sensors).

use crate::config::{Calibration, Road, VehicleConfig};
use crate::error::Result;
use crate::plant::battery::Battery;
use crate::plant::brake::FrictionBrake;
use crate::plant::motor::Motor;
use crate::plant::tire::Pacejka;
use crate::plant::vehicle::Body;
use crate::plant::{driveline, Plant};
use crate::sensor_frame::SensorFrame;

/// The controller's model of the car: body, tyre on the road it believes, motor, battery,
/// brakes, driveline and the strategies' calibration (SPEC §3, §8).
///
/// Every parameter derives from [`VehicleModel::config`] and the road, and only those two
/// define it (the provenance hashes the config): for a model that differs from the car, build
/// it from a changed [`VehicleConfig`].
#[derive(Debug, Clone)]
pub struct VehicleModel {
    /// Body: mass, aero, rolling resistance, grade, centre of gravity (SPEC §3).
    body: Body,
    /// Tyre of the road the controller believes it is on (SPEC §3, Pacejka).
    tire: Pacejka,
    /// The road the controller believes it is on.
    road: Road,
    /// Slip limit s_max of that road, magnitude, dimensionless (SPEC §5.1).
    slip_limit: f64,
    /// Motor envelope, loss map and lag (SPEC §3, eq. 12–13, 26).
    motor: Motor,
    /// Battery model: OCV, resistance, BMS charge limits (SPEC §3, eq. 27–28).
    battery: Battery,
    /// Friction brakes: proportioning β, lag, rate limit (SPEC §3, eq. 9).
    brake: FrictionBrake,
    /// Tyre rolling radius R_t, m.
    tire_radius_m: f64,
    /// Gear ratio motor to wheel i_t, dimensionless.
    gear_ratio: f64,
    /// Driveline efficiency η_g, fraction.
    gear_efficiency: f64,
    /// Front axle inertia 2·J_w + J_rotor·i_t², kg·m² (SPEC §3).
    inertia_front: f64,
    /// Rear axle inertia 2·J_w, kg·m².
    inertia_rear: f64,
    /// Strategy calibration: regen fade, shares, slip thresholds (SPEC §8).
    calibration: Calibration,
    config: VehicleConfig,
}

impl VehicleModel {
    /// The model of the car `cfg` describes, on the road `road` (a validated config).
    pub fn new(cfg: &VehicleConfig, road: Road) -> Result<Self> {
        Ok(Self::of(&Plant::new(cfg, road)?))
    }

    /// The nominal model of `plant`: its parameters as built (not its faults, not its
    /// state), on its current road. A controller calibrated exactly to the car.
    pub fn of(plant: &Plant) -> Self {
        Self {
            body: plant.body.clone(),
            tire: plant.tire,
            road: plant.road,
            slip_limit: plant.config().roads.get(plant.road).slip_limit,
            motor: plant.motor.clone(),
            battery: plant.battery.clone(),
            brake: plant.brake.clone(),
            tire_radius_m: plant.tire_radius_m,
            gear_ratio: plant.gear_ratio,
            gear_efficiency: plant.gear_efficiency,
            inertia_front: plant.inertia_front,
            inertia_rear: plant.inertia_rear,
            calibration: plant.config().calibration.clone(),
            config: plant.config().clone(),
        }
    }

    /// Body: mass, aero, rolling resistance, grade, centre of gravity (SPEC §3).
    pub fn body(&self) -> &Body {
        &self.body
    }

    /// Tyre of the road the controller believes it is on (SPEC §3, Pacejka).
    pub fn tire(&self) -> Pacejka {
        self.tire
    }

    /// The road the controller believes it is on.
    pub fn road(&self) -> Road {
        self.road
    }

    /// Slip limit s_max of that road, magnitude, dimensionless (SPEC §5.1).
    pub fn slip_limit(&self) -> f64 {
        self.slip_limit
    }

    /// Motor envelope, loss map and lag (SPEC §3, eq. 12–13, 26).
    pub fn motor(&self) -> &Motor {
        &self.motor
    }

    /// Battery model: OCV, resistance, BMS charge limits (SPEC §3, eq. 27–28).
    pub fn battery(&self) -> &Battery {
        &self.battery
    }

    /// Friction brakes: proportioning β, lag, rate limit (SPEC §3, eq. 9).
    pub fn brake(&self) -> &FrictionBrake {
        &self.brake
    }

    /// Tyre rolling radius R_t, m.
    pub fn tire_radius_m(&self) -> f64 {
        self.tire_radius_m
    }

    /// Gear ratio motor to wheel i_t, dimensionless.
    pub fn gear_ratio(&self) -> f64 {
        self.gear_ratio
    }

    /// Driveline efficiency η_g, fraction.
    pub fn gear_efficiency(&self) -> f64 {
        self.gear_efficiency
    }

    /// Front axle inertia 2·J_w + J_rotor·i_t², kg·m² (SPEC §3).
    pub fn inertia_front(&self) -> f64 {
        self.inertia_front
    }

    /// Rear axle inertia 2·J_w, kg·m².
    pub fn inertia_rear(&self) -> f64 {
        self.inertia_rear
    }

    /// Strategy calibration: regen fade, shares, slip thresholds (SPEC §8).
    pub fn calibration(&self) -> &Calibration {
        &self.calibration
    }

    /// The config the model was built from.
    pub fn config(&self) -> &VehicleConfig {
        &self.config
    }

    /// Changes the road the controller believes it is on (a friction estimate).
    pub fn set_road(&mut self, road: Road) {
        self.road = road;
        let r = self.config.roads.get(road);
        self.tire = Pacejka::from(r);
        self.slip_limit = r.slip_limit;
    }

    /// Motor torque at the wheels (SPEC §3): i_t·T_m·η_g driving, i_t·T_m/η_g generating, N·m.
    pub fn motor_wheel_torque(&self, motor_torque_nm: f64) -> f64 {
        driveline::wheel_torque(self.gear_ratio, self.gear_efficiency, motor_torque_nm)
    }

    /// Motor torque for a wheel torque (inverse of [`VehicleModel::motor_wheel_torque`]), N·m.
    pub fn motor_torque_for_wheel(&self, wheel_torque_nm: f64) -> f64 {
        driveline::motor_torque_for_wheel(self.gear_ratio, self.gear_efficiency, wheel_torque_nm)
    }

    /// Low-speed regen fade at speed `v_mps` (SPEC §8), fraction in [0, 1].
    pub fn regen_fade(&self, v_mps: f64) -> f64 {
        self.calibration.regen_fade(v_mps)
    }

    /// Largest regenerative motor torque magnitude the ECU allows now, N·m ≥ 0: the envelope at
    /// ω_m = i_t·ω₁ (eq. 26) and the BMS charge-power limit (eq. 28)
    /// ([`Motor::regen_torque_limit`]) times the low-speed fade (SPEC §8).
    pub fn max_regen_motor_torque(&self, frame: &SensorFrame) -> f64 {
        let w_m = self.gear_ratio * frame.omega_front;
        self.motor
            .regen_torque_limit(w_m, frame.charge_power_limit_w, f64::INFINITY)
            * self.regen_fade(frame.v_mps)
    }

    /// min(`wanted_nm`, [`VehicleModel::max_regen_motor_torque`]), N·m: the same number to
    /// the last bit, with the battery limit's root search only where the wish reaches it
    /// ([`Motor::regen_torque_bound_for`]).
    pub fn regen_motor_torque_up_to(&self, frame: &SensorFrame, wanted_nm: f64) -> f64 {
        let fade = self.regen_fade(frame.v_mps);
        if wanted_nm.is_nan() || wanted_nm < 0.0 || fade <= 0.0 || fade.is_nan() {
            return wanted_nm.min(self.max_regen_motor_torque(frame));
        }
        let w_m = self.gear_ratio * frame.omega_front;
        let bound = self
            .motor
            .regen_torque_bound_for(w_m, frame.charge_power_limit_w, wanted_nm / fade);
        wanted_nm.min(bound * fade)
    }

    /// Regenerative motor torque magnitude whose wheel torque magnitude is `wheel_nm`
    /// (generating: |T_m| = |T_m,wheel|·η_g/i_t), N·m.
    pub fn motor_for_wheel(&self, wheel_nm: f64) -> f64 {
        -self.motor_torque_for_wheel(-wheel_nm)
    }

    /// Wheel torque magnitude of a regenerative motor torque magnitude `motor_nm`, N·m.
    pub fn wheel_for_motor(&self, motor_nm: f64) -> f64 {
        -self.motor_wheel_torque(-motor_nm)
    }

    /// The frame of a car rolling freely at `v_mps` (wheel speeds v/R_t, no torque) with SOC
    /// `soc` and braking demand `demand_nm` ≥ 0 (N·m at the wheels), as this model's BMS would
    /// report it, at t = 0 with a 10 ms period. A starting point for tests and for driving a
    /// strategy by hand.
    pub fn rolling_frame(&self, v_mps: f64, soc: f64, demand_nm: f64) -> SensorFrame {
        let b = &self.battery;
        SensorFrame {
            dt_s: 0.01,
            v_mps,
            omega_front: v_mps / self.tire_radius_m,
            omega_rear: v_mps / self.tire_radius_m,
            soc,
            charge_current_limit_a: b.max_charge_current(soc),
            charge_power_limit_w: b.max_charge_power(soc),
            battery_ocv_v: b.ocv(soc),
            battery_temperature_c: self.config.battery.temperature_c,
            slip_limit: self.slip_limit,
            demand_nm,
            ..SensorFrame::default()
        }
    }

    /// Front friction for the rest of the demand (eq. 11): β·(T_total − |T_m,wheel|) ≥ 0, N·m.
    pub fn friction_front(&self, demand_nm: f64, regen_wheel_nm: f64) -> f64 {
        self.brake.front_share * (demand_nm - regen_wheel_nm).max(0.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The rolling frame carries the car's own battery temperature (a cold car's 0 °C, not the
    /// frame default's 25 °C).
    #[test]
    fn the_rolling_frame_reports_the_cars_battery_temperature() {
        let mut cfg = VehicleConfig::default();
        cfg.battery.temperature_c = 0.0;
        let m = VehicleModel::new(&cfg, Road::Dry).unwrap();
        assert_eq!(m.rolling_frame(10.0, 0.5, 0.0).battery_temperature_c, 0.0);
    }

    #[test]
    fn regen_limit_is_the_envelope_at_speed_and_the_battery_at_high_power() {
        let cfg = VehicleConfig::default();
        let m = VehicleModel::new(&cfg, Road::Dry).unwrap();
        // 20 m/s → ω_m = 20/0.308·8.28 = 537.7 rad/s: envelope 150 kW/537.7 = 279.0 N·m,
        // but the battery at SOC 0.5 takes at most (OCV + I·R)·I ≈ 360 A × 398 V ≈ 143 kW.
        let mut f = m.rolling_frame(20.0, 0.5, 3000.0);
        let t = m.max_regen_motor_torque(&f);
        let w_m = 20.0 / 0.308 * 8.28;
        let p_e = m.motor.electrical_power(-t, w_m);
        assert!((p_e + f.charge_power_limit_w).abs() < 1.0, "{p_e}");
        f.charge_power_limit_w = 1e9;
        assert!((m.max_regen_motor_torque(&f) - 150000.0 / w_m).abs() < 1e-9);
        // Halfway through the fade (0.5 → 3 m/s) at low speed, where the envelope is 300 N·m.
        f.v_mps = 1.75;
        f.omega_front = 1.75 / 0.308;
        assert!((m.max_regen_motor_torque(&f) - 0.5 * 300.0).abs() < 1e-9);
    }

    /// The wish-aware bound is min(wish, bound) to the last bit, across speeds (the fade band
    /// included), battery limits that bind and that do not, and wishes below, at and above
    /// the bound (NaN and negative ones too); and it skips the root search it exists to skip.
    #[test]
    fn the_bound_up_to_a_wish_is_the_lesser_of_the_two_exactly() {
        let cfg = VehicleConfig::default();
        let m = VehicleModel::new(&cfg, Road::Dry).unwrap();
        let mut checked = 0;
        for v in [0.3, 1.0, 1.75, 2.9, 5.0, 12.0, 20.0, 33.0, 40.0] {
            for p_chg in [0.0, 5e3, 4e4, 9.5e4, 1.43e5, 1e9] {
                let mut f = m.rolling_frame(v, 0.8, 0.0);
                f.charge_power_limit_w = p_chg;
                let bound = m.max_regen_motor_torque(&f);
                for wish in [f64::NAN, -5.0, 0.0, 1.0, 0.5 * bound, bound, 1.5 * bound + 1.0, 1e6] {
                    let got = m.regen_motor_torque_up_to(&f, wish);
                    let want = wish.min(bound);
                    assert!(
                        got.to_bits() == want.to_bits(),
                        "v {v}, P {p_chg}, wish {wish}: {got} vs {want}"
                    );
                    checked += 1;
                }
            }
        }
        assert_eq!(checked, 9 * 6 * 8);
        // No binding wish: the envelope comes back without a root search (the bound itself,
        // at 20 m/s with the battery binding at full torque, needs one).
        let mut f = m.rolling_frame(20.0, 0.8, 0.0);
        f.charge_power_limit_w = 4e4;
        let w_m = m.gear_ratio * f.omega_front;
        assert_eq!(
            m.motor.regen_torque_bound_for(w_m, 4e4, 1.0),
            m.motor.max_regen_torque(w_m),
            "a 1 N·m wish is far below the 40 kW limit"
        );
        assert!(m.motor.regen_torque_limit(w_m, 4e4, f64::INFINITY) < m.motor.max_regen_torque(w_m));
    }

    #[test]
    fn a_believed_road_changes_tyre_and_slip_limit_only() {
        let cfg = VehicleConfig::default();
        let mut m = VehicleModel::new(&cfg, Road::Dry).unwrap();
        let mass = m.body.mass_kg;
        m.set_road(Road::Snow);
        assert_eq!(m.road, Road::Snow);
        assert_eq!(m.slip_limit, cfg.roads.get(Road::Snow).slip_limit);
        assert_eq!(m.tire, Pacejka::from(cfg.roads.get(Road::Snow)));
        assert_eq!(m.body.mass_kg, mass);
    }

    #[test]
    fn wheel_and_motor_torques_invert_each_other() {
        let m = VehicleModel::new(&VehicleConfig::default(), Road::Dry).unwrap();
        // Generating: |T_wheel| = i_t·|T_m|/η_g = 8.28·100/0.97.
        assert!((m.wheel_for_motor(100.0) - 828.0 / 0.97).abs() < 1e-9);
        assert!((m.motor_for_wheel(m.wheel_for_motor(100.0)) - 100.0).abs() < 1e-12);
        // Driving: T_wheel = i_t·T_m·η_g.
        assert!((m.motor_wheel_torque(100.0) - 828.0 * 0.97).abs() < 1e-9);
        assert!((m.friction_front(2000.0, 500.0) - 0.7 * 1500.0).abs() < 1e-9);
        assert_eq!(m.friction_front(400.0, 500.0), 0.0);
    }
}
