//! `nmpc-actuators` against `series` in the closed loop (docs/nmpc.md §8): the claims the
//! docs make for it, each one a comparison that fails if the actuator model or the friction
//! decision is wrong (a prediction without the hydraulic lag loses the tracking win; a lead
//! allowed below zero lets the controller brake less than the demand). The figures are the
//! ones `cargo run --release --example nmpc_actuators` prints.

use brakeblend::config::VehicleConfig;
use brakeblend::metrics::Summary;
use brakeblend::scenario::find;
use brakeblend::sim::SimSettings;
use brakeblend::strategy::{Strategy, StrategyKind};
use brakeblend::vehicle_model::VehicleModel;

fn run(scenario: &str, kind: StrategyKind) -> Summary {
    let sim = SimSettings {
        record: false,
        ..SimSettings::default()
    };
    let build = |m: &VehicleModel| -> brakeblend::Result<Box<dyn Strategy>> { Ok(kind.build(m)) };
    find(scenario)
        .unwrap()
        .run(&VehicleConfig::default(), &sim, &build)
        .unwrap()
        .summary
}

fn pair(scenario: &str) -> (Summary, Summary) {
    (
        run(scenario, StrategyKind::Series),
        run(scenario, StrategyKind::NmpcActuators),
    )
}

fn tracking(s: &Summary) -> f64 {
    s.braking_quality.torque_tracking_error_nms
}

fn distance(s: &Summary) -> f64 {
    s.stop.as_ref().expect("a stop").stopping_distance_m
}

/// Dry 0.8 g stop: the friction command leads the hydraulic lag at brake onset and pre-fills
/// the brake before the regen fade, so the braking-torque error falls by a third (measured
/// 318 against 482 N·m·s) and the car stops 0.7 m shorter, recovering no less (27.77 against
/// 27.33 %).
#[test]
fn dry_stop_tracks_the_demand_and_stops_shorter() {
    let (s, a) = pair("stop");
    let (ts, ta) = (tracking(&s), tracking(&a));
    assert!(ta < 0.75 * ts, "tracking error {ta} vs series {ts}");
    assert!(
        a.braking_quality.deepest_dip_nm < 0.7 * s.braking_quality.deepest_dip_nm,
        "dip {} vs {}",
        a.braking_quality.deepest_dip_nm,
        s.braking_quality.deepest_dip_nm
    );
    assert!(
        distance(&a) < distance(&s) - 0.5,
        "{} vs {}",
        distance(&a),
        distance(&s)
    );
    assert!(
        a.recovery_rate >= s.recovery_rate,
        "{} vs {}",
        a.recovery_rate,
        s.recovery_rate
    );
    assert_eq!(a.controller.as_ref().unwrap().fallbacks, 0);
}

/// Wet stop: no less recovery than `series` (8.73 against 8.37 %), a third less tracking
/// error (210 against 308 N·m·s) and a shorter stop; the slip-limit time is longer (0.190
/// against 0.144 s), bounded here at 1.5× so that a worse regression fails.
#[test]
fn wet_stop_tracks_better_for_no_less_recovery() {
    let (s, a) = pair("stop-wet");
    assert!(
        a.recovery_rate >= s.recovery_rate,
        "η_reg {} vs series {}",
        a.recovery_rate,
        s.recovery_rate
    );
    let (ts, ta) = (tracking(&s), tracking(&a));
    assert!(ta < 0.75 * ts, "tracking error {ta} vs series {ts}");
    assert!(distance(&a) <= distance(&s), "{} vs {}", distance(&a), distance(&s));
    assert!(
        a.slip_violation_s <= 1.5 * s.slip_violation_s,
        "{} vs {}",
        a.slip_violation_s,
        s.slip_violation_s
    );
}

/// Ice: the friction command is the rest of the demand plus a lead e ≥ 0, so the controller
/// never commands less braking than the demand to keep its slip limit (ABS modulates at the
/// adhesion): the stop is as long as `series`'.
#[test]
fn ice_stop_is_no_longer_than_series() {
    let (s, a) = pair("stop-ice");
    assert!(
        distance(&a) <= 1.002 * distance(&s),
        "{} vs {}",
        distance(&a),
        distance(&s)
    );
}

/// WLTC 3b: recovery within 0.05 point of `series` (measured 87.84 vs 87.85 %) with a fifth
/// less braking-torque error (632 vs 791 N·m·s); issue 11's WLTC targets (η_reg ≥ `series`,
/// error ≤ 50 %, Σ|ΔT_m| ≤ `series`') are not met, docs/nmpc.md §8.2 says by how much.
#[test]
fn wltc_tracks_better_for_the_same_recovery() {
    let (s, a) = pair("wltc");
    assert!(
        a.recovery_rate > s.recovery_rate - 0.0005,
        "{} vs {}",
        a.recovery_rate,
        s.recovery_rate
    );
    let (ts, ta) = (tracking(&s), tracking(&a));
    assert!(ta < 0.85 * ts, "tracking error {ta} vs series {ts}");
    assert_eq!(a.controller.as_ref().unwrap().fallbacks, 0);
}
