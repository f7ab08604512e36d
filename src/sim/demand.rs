//! Where the braking demand comes from (SPEC §4, §7): a [`DemandSource`] gives the driver's
//! demand each control period from the measured speed. Two are built in: a drive cycle
//! followed by the SPEC §4 driver ([`CycleDriver`], which also rates the drive, SAE J2951) and
//! the scripted hard stop ([`ScriptedStop`]). A user's own (a recorded pedal trace, a driver
//! model of their own) implements the trait.

use crate::cycle::Cycle;
use crate::drive_quality::{DriveQuality, DriveQualityMeter, RoadLoad};
use crate::driver::{Driver, DriverGains};
use crate::plant::Plant;
use crate::settings::StopSpec;
use crate::units::G;
use crate::vehicle_model::VehicleModel;

/// The driver's demand for one control period.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct DemandSample {
    /// Target speed now, m/s (what the time series records; a stop's is v₀ before brake
    /// onset and 0 after).
    pub target_mps: f64,
    /// Wheel force demand F, N (> 0 traction, < 0 braking).
    pub force_n: f64,
    /// Braking demand T_total ≥ 0 at the wheels, N·m.
    pub brake_torque_nm: f64,
    /// Whether braking has begun (for a stop, from the instant its demand starts to rise).
    pub braking_onset: bool,
}

/// A source of the driver's demand, one call per control period.
pub trait DemandSource {
    /// The demand at time `t_s` (s since the start of the run's clock) with measured speed
    /// `v_mps` for a control period `dt_s`.
    fn demand(&mut self, t_s: f64, v_mps: f64, dt_s: f64) -> DemandSample;
    /// Whether the demand has a speed target to track (its tracking error is counted).
    fn tracks_speed(&self) -> bool;
    /// SAE J2951 ratings of the drive so far, for a source with a speed trace (else `None`).
    fn drive_quality(&self) -> Option<DriveQuality> {
        None
    }
    /// The demand's own kinematic braking energy for the car, kJ (a drive cycle's, SPEC §6;
    /// 0 for a source without a speed trace).
    fn braking_demand_kj(&self) -> f64 {
        0.0
    }
}

/// A drive cycle followed by the SPEC §4 driver, rating the drive as it goes (SAE J2951).
#[derive(Debug, Clone)]
pub struct CycleDriver<'a> {
    cycle: &'a Cycle,
    driver: Driver,
    quality: DriveQualityMeter,
    road: RoadLoad,
}

impl<'a> CycleDriver<'a> {
    /// The driver with `gains` on `cycle`, driving the car `plant` (a driver knows the car
    /// they drive: the feed-forward uses its mass and road load, so a controller's model
    /// mismatch does not change the demand); the drive is rated against the same road load.
    pub fn new(cycle: &'a Cycle, plant: &Plant, gains: DriverGains) -> Self {
        Self {
            cycle,
            driver: Driver::new(&VehicleModel::of(plant), gains),
            quality: DriveQualityMeter::new(RoadLoad::from_plant(plant)),
            road: RoadLoad::from_plant(plant),
        }
    }
}

impl DemandSource for CycleDriver<'_> {
    fn demand(&mut self, t_s: f64, v_mps: f64, dt_s: f64) -> DemandSample {
        let d = self.driver.demand(self.cycle, t_s, v_mps, dt_s);
        self.quality.push(t_s, d.target_mps, v_mps);
        DemandSample {
            target_mps: d.target_mps,
            force_n: d.force_n,
            brake_torque_nm: d.brake_torque_nm,
            braking_onset: d.brake_torque_nm > 0.0,
        }
    }

    fn tracks_speed(&self) -> bool {
        true
    }

    fn drive_quality(&self) -> Option<DriveQuality> {
        Some(self.quality.finish())
    }

    fn braking_demand_kj(&self) -> f64 {
        crate::units::j_to_kj(crate::drive_quality::cycle_braking_demand_j(&self.road, self.cycle))
    }
}

/// Hard-stop driver with the deceleration-holding option: proportional gain on the
/// deceleration error, dimensionless (m/s² of demand per m/s² of error).
pub const STOP_DRIVER_KP: f64 = 0.3;
/// Hard-stop driver: integral gain on the deceleration error, 1/s.
pub const STOP_DRIVER_KI: f64 = 3.0;
/// The test driver's integral stays within this share of z·g above the reference ...
pub const STOP_DRIVER_TRIM_UP: f64 = 0.5;
/// ... and this share below it, fraction.
pub const STOP_DRIVER_TRIM_DOWN: f64 = 0.3;
/// The test driver integrates only above this speed, m/s (near standstill the measured
/// deceleration is the wheel lock's and the stop's end, not the brakes').
pub const STOP_DRIVER_MIN_SPEED_MPS: f64 = 1.0;

/// The scripted hard stop of SPEC §7 ([`StopSpec`]): steady at v₀ until brake onset, then
/// T_total ramps linearly to z·m·g·R_t and holds, open loop (or trimmed by the
/// deceleration-holding test driver when the spec asks for it).
#[derive(Debug, Clone)]
pub struct ScriptedStop {
    spec: StopSpec,
    /// Start speed v₀, m/s.
    v0_mps: f64,
    /// Target deceleration z·g, m/s².
    decel_mps2: f64,
    /// Force that holds v₀ before onset (drag, rolling, grade at v₀), N.
    hold_force_n: f64,
    /// Mass m (the demand is z·m·g·R_t), kg.
    mass_kg: f64,
    /// Tyre radius R_t, m.
    radius_m: f64,
    /// Start of the run's clock, s.
    t_start_s: f64,
    /// The test driver's integral of the deceleration error, m/s².
    integral_mps2: f64,
    /// Speed at the previous control period, m/s.
    last_v_mps: f64,
}

impl ScriptedStop {
    /// The stop `spec` for the car `plant` (the demand z·m·g·R_t is the test's, of the real
    /// car's mass), its clock starting at `t_start_s`.
    pub fn new(spec: &StopSpec, plant: &Plant, t_start_s: f64) -> Self {
        let v0 = crate::units::kmh_to_mps(spec.from_kmh);
        let b = &plant.body;
        Self {
            spec: *spec,
            v0_mps: v0,
            decel_mps2: spec.intensity * G,
            hold_force_n: b.aero_force(v0) + b.rolling_force(v0) + b.grade_force(),
            mass_kg: b.mass_kg,
            radius_m: plant.tire_radius_m,
            t_start_s,
            integral_mps2: 0.0,
            last_v_mps: v0,
        }
    }

    /// Start speed v₀, m/s.
    pub fn start_speed_mps(&self) -> f64 {
        self.v0_mps
    }
}

impl DemandSource for ScriptedStop {
    fn demand(&mut self, t_s: f64, v_mps: f64, dt_s: f64) -> DemandSample {
        let since = t_s - self.t_start_s - self.spec.onset_s;
        let measured = (self.last_v_mps - v_mps) / dt_s;
        self.last_v_mps = v_mps;
        if since < 0.0 {
            return DemandSample {
                target_mps: self.v0_mps,
                force_n: self.hold_force_n,
                brake_torque_nm: 0.0,
                braking_onset: false,
            };
        }
        // SPEC §7: T_total ramps to z·m·g·R_t and holds, open loop. Only the optional test
        // driver adds what the car lacks (PI on the deceleration error), as a driver holding a
        // target deceleration would.
        let ramp = if self.spec.ramp_s > 0.0 {
            (since / self.spec.ramp_s).min(1.0)
        } else {
            1.0
        };
        let decel = self.decel_mps2;
        let reference = ramp * decel;
        let error = reference - measured;
        let trim = self.spec.hold_deceleration && ramp >= 1.0;
        if trim && v_mps > STOP_DRIVER_MIN_SPEED_MPS {
            self.integral_mps2 = (self.integral_mps2 + STOP_DRIVER_KI * error * dt_s)
                .clamp(-STOP_DRIVER_TRIM_DOWN * decel, STOP_DRIVER_TRIM_UP * decel);
        }
        let p = if trim { STOP_DRIVER_KP * error } else { 0.0 };
        let t_total = (self.mass_kg * self.radius_m * (reference + p + self.integral_mps2)).max(0.0);
        DemandSample {
            target_mps: 0.0,
            force_n: -t_total / self.radius_m,
            brake_torque_nm: t_total,
            braking_onset: true,
        }
    }

    fn tracks_speed(&self) -> bool {
        false
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::{Road, VehicleConfig};

    /// SPEC §7's open-loop stop by hand, on a 5 % grade (so that the grade force's sign
    /// shows): before the onset the drive force holds v₀ against drag, rolling resistance
    /// and the grade, ½ρC_dA·v₀² + f_r·m·g·cosθ + m·g·sinθ; from the onset the demand ramps
    /// to z·m·g·R_t over `ramp_s` and holds.
    #[test]
    fn the_scripted_stop_holds_v0_then_ramps_to_z_m_g_r() {
        let mut cfg = VehicleConfig::default();
        cfg.body.grade_pct = 5.0;
        let plant = Plant::new(&cfg, Road::Dry).unwrap();
        let spec = StopSpec {
            from_kmh: 90.0,
            intensity: 0.6,
            ramp_s: 0.4,
            onset_s: 0.5,
            hold_deceleration: false,
        };
        let mut stop = ScriptedStop::new(&spec, &plant, 2.0);
        let v0 = 25.0;
        assert!((stop.start_speed_mps() - v0).abs() < 1e-12);
        let b = &cfg.body;
        let theta = (0.05f64).atan();
        let hold = 0.5 * b.air_density_kgpm3 * b.drag_coefficient * b.frontal_area_m2 * v0 * v0
            + b.rolling_resistance * b.mass_kg * 9.81 * theta.cos()
            + b.mass_kg * 9.81 * theta.sin();
        let before = stop.demand(2.3, v0, 0.01);
        assert!((before.force_n - hold).abs() < 1e-9 * hold, "{before:?} vs {hold}");
        assert_eq!(
            (before.brake_torque_nm, before.target_mps, before.braking_onset),
            (0.0, v0, false)
        );
        let full = 0.6 * 9.81 * b.mass_kg * cfg.wheels.tire_radius_m;
        let half = stop.demand(2.7, v0, 0.01);
        assert!(
            (half.brake_torque_nm - 0.5 * full).abs() < 1e-9 * full,
            "{half:?} vs {full}"
        );
        assert!(
            (half.force_n + 0.5 * full / cfg.wheels.tire_radius_m).abs() < 1e-6,
            "{half:?}"
        );
        assert!(half.braking_onset && half.target_mps == 0.0);
        let held = stop.demand(5.0, 10.0, 0.01);
        assert!((held.brake_torque_nm - full).abs() < 1e-9 * full, "{held:?} vs {full}");
    }
}
