//! What a run was made from (`summary.json` → `schema_version`, `provenance`): the crate
//! version, the vehicle and the controller's model (source and a hash of every resolved
//! parameter), the resolved simulation settings, the demand, faults and the command line. Two
//! summaries with the same provenance come from the same computation; `timing` is the only
//! section that may differ between them.

use crate::config::{Road, VehicleConfig};
use crate::driver::DriverGains;
use crate::fault::Fault;
pub use crate::settings::RunInputs;
use crate::settings::{SimSettings, StopSpec};
use serde::Serialize;

/// Version of the `summary.json` layout. 8: `controller.error_feedback_gain`. 7: `controller.hold_under_abs`. 6: `controller.suboptimal_plans`,
/// `controller.accept_suboptimal` and `controller.max_iterations`. 5: `timing.plant_steps`,
/// `timing.plant_steps_rejected`, `provenance.settings.plant_step_tolerance_mps` (the adaptive
/// step) and `braking_quality.distribution`. 4: `controller.prediction_scheme`. 3:
/// `braking_quality`. 2: `provenance`, `timing`,
/// `consumption_wh_per_km`, `energy_kj.battery_net`, typed `controller` (1: the layout before,
/// unversioned).
pub const SCHEMA_VERSION: u32 = 8;

/// A parameter set: where it came from and a hash of every resolved value.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ParameterSet {
    /// The file it was read from, or `embedded defaults`.
    pub source: String,
    /// FNV-1a 64-bit hash of the resolved parameters serialised as TOML, hex. Equal hashes:
    /// the same car to the last digit.
    pub hash: String,
    /// The road of the tyre in use (the plant's at the start; the model's belief).
    pub road: Road,
}

/// Resolved simulation settings.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SettingsRecord {
    /// Plant integration step, s (the finest, with the adaptive step).
    pub plant_dt_s: f64,
    /// The adaptive step's local error tolerance, m/s; absent: the fixed step.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub plant_step_tolerance_mps: Option<f64>,
    /// Control period, s.
    pub control_dt_s: f64,
    /// Recording period of the time series, s.
    pub record_dt_s: f64,
    /// Initial state of charge, fraction.
    pub soc0: f64,
    /// Road at the start.
    pub road: Road,
    /// Road after a μ-jump below this speed, m/s, if any.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub road_switch_below_mps: Option<f64>,
    /// The road after the μ-jump, if any.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub road_switch_to: Option<Road>,
    /// Whether ABS is fitted (`brakes.abs_enabled`).
    pub abs_enabled: bool,
    /// Driver gains of cycle runs.
    pub driver: DriverGains,
    /// The fault schedule.
    pub faults: Vec<Fault>,
}

/// `summary.json` → `provenance`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Provenance {
    /// brakeblend's version (Cargo package version).
    pub crate_version: String,
    /// The simulated car.
    pub vehicle: ParameterSet,
    /// The vehicle model the brake ECU (supervisor) is calibrated with.
    pub ecu_model: ParameterSet,
    /// Whether the ECU's model has exactly the simulated car's parameters and road.
    pub ecu_model_matches_vehicle: bool,
    /// Resolved settings.
    pub settings: SettingsRecord,
    /// The hard stop's definition (stop runs).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub stop: Option<StopSpec>,
    /// Files and command line as the caller gave them.
    pub inputs: RunInputs,
}

/// FNV-1a, 64 bit (Fowler–Noll–Vo), of `bytes`, as 16 hex digits: a stable fingerprint (not
/// a cryptographic hash).
pub fn fnv1a64(bytes: &[u8]) -> String {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in bytes {
        h ^= u64::from(*b);
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    format!("{h:016x}")
}

/// The hash of every resolved parameter of `cfg` ([`fnv1a64`] of its TOML).
pub fn vehicle_hash(cfg: &VehicleConfig) -> String {
    match toml::to_string(cfg) {
        Ok(text) => fnv1a64(text.as_bytes()),
        Err(_) => "unserialisable".to_string(),
    }
}

impl Provenance {
    /// The provenance of a run of the car `car` whose ECU is calibrated with `ecu_car` on
    /// `ecu_road`, with `settings` and, for a stop, `stop`.
    pub fn new(
        car: &VehicleConfig,
        ecu_car: &VehicleConfig,
        ecu_road: Road,
        settings: &SimSettings,
        stop: Option<&StopSpec>,
    ) -> Self {
        let source = settings
            .inputs
            .vehicle_file
            .clone()
            .unwrap_or_else(|| "embedded defaults".to_string());
        let vehicle = ParameterSet {
            source: source.clone(),
            hash: vehicle_hash(car),
            road: settings.road,
        };
        let ecu_model = ParameterSet {
            source: if ecu_car == car {
                source
            } else {
                "set by the caller".to_string()
            },
            hash: vehicle_hash(ecu_car),
            road: ecu_road,
        };
        Self {
            crate_version: env!("CARGO_PKG_VERSION").to_string(),
            ecu_model_matches_vehicle: ecu_car == car && ecu_road == settings.road,
            vehicle,
            ecu_model,
            settings: SettingsRecord {
                plant_dt_s: settings.plant_dt_s,
                plant_step_tolerance_mps: settings.plant_step_tolerance_mps,
                control_dt_s: settings.control_dt_s,
                record_dt_s: settings.record_dt_s,
                soc0: settings.soc0,
                road: settings.road,
                road_switch_below_mps: settings.road_switch.map(|s| s.below_speed_mps),
                road_switch_to: settings.road_switch.map(|s| s.road),
                abs_enabled: car.brakes.abs_enabled,
                driver: settings.driver,
                faults: settings.faults.clone(),
            },
            stop: stop.copied(),
            inputs: settings.inputs.clone(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fnv1a64_matches_the_published_test_vectors() {
        // FNV-1a 64 of "" is the offset basis; of "a" 0xaf63dc4c8601ec8c (Fowler–Noll–Vo
        // reference test vectors).
        assert_eq!(fnv1a64(b""), "cbf29ce484222325");
        assert_eq!(fnv1a64(b"a"), "af63dc4c8601ec8c");
        assert_eq!(fnv1a64(b"foobar"), "85944171f73967e8");
    }

    #[test]
    fn the_vehicle_hash_changes_with_any_parameter() {
        let a = VehicleConfig::default();
        let mut b = a.clone();
        b.body.mass_kg *= 1.0 + 1e-12;
        assert_eq!(vehicle_hash(&a), vehicle_hash(&a.clone()));
        assert_ne!(vehicle_hash(&a), vehicle_hash(&b));
    }

    #[test]
    fn a_mismatched_model_is_recorded_as_such() {
        let car = VehicleConfig::default();
        let s = SimSettings::default();
        let same = Provenance::new(&car, &car, s.road, &s, None);
        assert!(same.ecu_model_matches_vehicle);
        assert_eq!(same.ecu_model.source, "embedded defaults");
        assert_eq!(same.vehicle.source, "embedded defaults");
        assert!(!Provenance::new(&car, &car, Road::Wet, &s, None).ecu_model_matches_vehicle);
        let mut heavy = car.clone();
        heavy.body.mass_kg *= 1.1;
        let p = Provenance::new(&car, &heavy, s.road, &s, None);
        assert!(!p.ecu_model_matches_vehicle);
        assert_ne!(p.vehicle.hash, p.ecu_model.hash);
        assert_eq!(p.ecu_model.source, "set by the caller");
    }
}
