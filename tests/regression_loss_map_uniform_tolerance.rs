//! Regression: `LossMap` took an axis as uniformly spaced (and looked cells up in O(1) by
//! `(x − x₀)/Δx`) when every point was within `1e-9 · max(Δx, 1)` of the uniform grid, an
//! *absolute* 1e-9 for spacings under 1. An axis with sub-1e-9 spacings then counted as
//! uniform although it is not, and the lookup interpolated (extrapolated) on the wrong cell:
//! the loss at a point inside the table came out 0 W instead of 500 W. Found by the
//! `loss_map_csv` fuzz target's comparison with a plain bilinear interpolation. Fixed in
//! `uniform_spacing` (src/plant/motor.rs): the tolerance is 1e-9 · Δx, relative as documented.

use brakeblend::plant::motor::LossMap;
use brakeblend::units::rpm_to_radps;

/// Speeds (rpm) 0, 1e-12, 2e-12, 1e-9: the last cell holds almost the whole axis.
const SPEED_AXIS_INPUT: &str = "x,0,0.000000000001,0.000000000002,0.000000001
0,0,0,0,1000
1,0,0,0,1000
";

/// Torques (N·m) 0, 1e-12, 2e-12, 1e-9.
const TORQUE_AXIS_INPUT: &str = "x,0,1000
0,0,0
0.000000000001,0,0
0.000000000002,0,0
0.000000001,1000,1000
";

#[test]
fn sub_nanometre_speed_axis_interpolates_on_the_right_cell() {
    let map = LossMap::from_csv_str(SPEED_AXIS_INPUT, "map.csv").unwrap();
    // Midway through the last speed cell: half of 1000 W (was 0).
    let w = rpm_to_radps(0.5 * (2e-12 + 1e-9));
    let got = map.loss(0.5, w);
    assert!((got - 500.0).abs() < 1e-6, "{got}");
}

#[test]
fn sub_nanometre_torque_axis_interpolates_on_the_right_cell() {
    let map = LossMap::from_csv_str(TORQUE_AXIS_INPUT, "map.csv").unwrap();
    let got = map.loss(0.5 * (2e-12 + 1e-9), rpm_to_radps(500.0));
    assert!((got - 500.0).abs() < 1e-6, "{got}");
}

#[test]
fn ordinary_uniform_maps_are_unchanged() {
    let map = LossMap::from_csv_str(
        "x,0,1000,2000\n-100,600,900,1300\n0,100,300,600\n100,600,900,1300\n",
        "map.csv",
    )
    .unwrap();
    let expected = 0.5 * (0.5 * (600.0 + 900.0) + 0.5 * (100.0 + 300.0));
    assert!((map.loss(-50.0, rpm_to_radps(500.0)) - expected).abs() < 1e-9);
}
