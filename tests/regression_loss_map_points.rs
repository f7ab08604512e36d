//! Regression: `motor.loss_map_torque_points` and `motor.loss_map_speed_points` were checked
//! only for `>= 2`, so a vehicle file with a large count passed validation and
//! `Plant::new` (`LossMap::parametric`) then tried to allocate the whole torque × speed table:
//! the process aborted ("memory allocation of 34359738376 bytes failed"), or, with
//! 3 000 000 points, spent 20 s and 1.2 GB building it. Found reviewing the `vehicle_toml`
//! fuzz target (which builds a plant from every file that validates). Fixed in
//! `VehicleConfig::validate` (src/config/mod.rs): both counts must be in 2..=1000.

use brakeblend::config::{Road, VehicleConfig};
use brakeblend::plant::Plant;

/// The exact input: 2³² + 1 points per axis.
const INPUT: &str = "[motor]\nloss_map_torque_points = 4294967297\nloss_map_speed_points = 4294967297\n";

#[test]
fn huge_point_counts_are_a_validation_error() {
    let e = VehicleConfig::from_toml_str(INPUT, "car.toml").unwrap_err().to_string();
    assert!(
        e.contains("car.toml") && e.contains("motor.loss_map_torque_points"),
        "{e}"
    );
    assert!(e.contains("2..=1000"), "{e}");
    let e = VehicleConfig::from_toml_str("[motor]\nloss_map_speed_points = 3000000\n", "car.toml")
        .unwrap_err()
        .to_string();
    assert!(e.contains("motor.loss_map_speed_points"), "{e}");
}

#[test]
fn the_largest_accepted_table_builds_quickly() {
    let cfg = VehicleConfig::from_toml_str(
        "[motor]\nloss_map_torque_points = 1000\nloss_map_speed_points = 1000\n",
        "car.toml",
    )
    .unwrap();
    let p = Plant::new(&cfg, Road::Dry).unwrap();
    assert_eq!(p.motor.map.torque_axis().len(), 1000);
    assert_eq!(p.motor.map.speed_axis().len(), 1000);
    assert!(VehicleConfig::from_toml_str("[motor]\nloss_map_torque_points = 1\n", "car.toml").is_err());
}
