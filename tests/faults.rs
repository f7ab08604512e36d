//! Faults (issue 5): after any single fault the braking demand is back within 5 % within the
//! friction actuator's response (3·τ_h, plus the two control periods a detection needs), the
//! ECU detects the fault, and no wheel locks on a dry road.

use brakeblend::config::VehicleConfig;
use brakeblend::fault::FaultKind;
use brakeblend::scenario;
use brakeblend::sim::SimSettings;
use brakeblend::strategy::{StrategyKind, StrategySpec};

/// Runs every fault scenario with `kinds`; returns (runs, runs whose detection was checked).
fn check(kinds: &[StrategyKind]) -> (usize, usize) {
    let (mut runs, mut detections_checked) = (0, 0);
    let car = VehicleConfig::default();
    let limit = 3.0 * car.brakes.time_constant_s + 2.0 * SimSettings::default().control_dt_s;
    for sc in scenario::all().into_iter().filter(|s| !s.faults.is_empty()) {
        let fault = sc.faults[0];
        for &k in kinds {
            if matches!(fault.kind, FaultKind::NmpcBudgetExhausted) && k != StrategyKind::Nmpc {
                continue;
            }
            // The default NMPC has no wall-clock budget: a preempted solve on a loaded machine
            // cannot fall back and pass for a fault detection (the budget fault is injected as
            // the ECU granting no compute time).
            let spec = StrategySpec::new(k);
            let out = sc.run(&car, &SimSettings::default(), &|p| spec.build(p)).unwrap();
            runs += 1;
            let s = &out.summary;
            let r = &s.faults[0];
            let tag = format!("{}/{}", sc.name, k);
            assert_eq!(s.wheel_lock_s, 0.0, "{tag}: a wheel locked");
            assert!(s.stop.as_ref().unwrap().stopped, "{tag}: did not stop");
            assert!(
                r.recovered_after_s <= limit,
                "{tag}: braking back within 5 % only after {} s (limit {limit} s): {r:?}",
                r.recovered_after_s
            );
            // Every fault that matters for braking is detected within 0.2 s (a stuck sensor needs
            // the car's speed to move away from the frozen reading).
            let needs_detection = !(k == StrategyKind::Friction
                && matches!(fault.kind, FaultKind::MotorUnavailable | FaultKind::MotorCapped { .. }));
            if needs_detection {
                let at = r
                    .detected_at_s
                    .unwrap_or_else(|| panic!("{tag}: fault not detected: {r:?}"));
                assert!(at - fault.at_s <= 0.2, "{tag}: detected after {} s", at - fault.at_s);
                detections_checked += 1;
            }
            // The 1 ms scheme's discretisation error is ≈ 1e-5 of the largest term.
            assert!(
                s.energy_balance_rel_error < 1e-4,
                "{tag}: {}",
                s.energy_balance_rel_error
            );
        }
    }
    (runs, detections_checked)
}

#[test]
fn every_fault_scenario_keeps_braking_for_every_strategy() {
    let (runs, detections) = check(&StrategyKind::ALL);
    // 9 fault scenarios: 8 for each strategy, the NMPC budget one for nmpc only.
    assert_eq!(runs, 8 * StrategyKind::ALL.len() + 1);
    // Detection is checked in every run but friction's two motor faults (its motor is idle).
    assert_eq!(detections, runs - 2);
}

/// Issue 10's fault sweep, reduced (both stops, every fault kind and strategy, onsets during
/// the demand ramp, just after it and mid-stop), each case against the same stop without the
/// fault at the same speed (src/fault_sweep.rs). Every kind is checked: actuator and detected
/// sensor faults by their recovery time, undetected sensor errors by the braking they cost.
#[test]
fn the_reduced_fault_sweep_recovers_actuator_faults_within_the_friction_response() {
    use brakeblend::fault_sweep::{run, SweepGrid};
    let car = VehicleConfig::default();
    // Every strategy, the two NMPC variants too (the CLI's default is the paper's comparison).
    let grid = SweepGrid {
        strategies: brakeblend::strategy::StrategyKind::ALL.to_vec(),
        ..SweepGrid::reduced()
    };
    let cases = run(&car, &grid, &|| {}).unwrap();
    assert!(cases.len() > 400, "{} cases", cases.len());
    let tau3 = 3.0 * car.brakes.time_constant_s;
    let period = SimSettings::default().control_dt_s;
    for c in &cases {
        assert!(
            c.excess_short_s.is_finite() && c.recovered_after_s.is_finite() && c.max_excess_nm.is_finite(),
            "{c:?}"
        );
        let actuator = matches!(
            c.fault.kind,
            FaultKind::MotorUnavailable
                | FaultKind::MotorCapped { .. }
                | FaultKind::ChargeRefused
                | FaultKind::NmpcBudgetExhausted
                | FaultKind::SensorNan { .. }
                | FaultKind::WheelSpeedStuck { .. }
        );
        let tag = format!(
            "{} {} {:?} at {:+} s: short beyond the baseline for {} s, until {} s after the onset",
            c.stop, c.strategy, c.fault.kind, c.onset_after_brake_s, c.excess_short_s, c.recovered_after_s
        );
        if c.onset_after_brake_s < 0.3 {
            // At or during the ramp a fault can leave friction alone braking the rising demand
            // (the baseline's motor does not lag): never worse than the friction-only car in
            // the same stop, plus the period a detection takes.
            assert!(
                c.within_friction_only(),
                "{tag}; friction-only {} s",
                c.friction_only_short_s
            );
        } else if actuator {
            // After the ramp a degraded or failed motor (and the detected sensor faults) is
            // made up by friction within its own response: 3·τ_h and one control period.
            assert!(c.recovered_after_s <= tau3 + period + 1e-9, "{tag}");
        } else {
            // Wheel-speed and speed-estimate errors the ECU may never detect: the blending
            // then works on wrong slips, but a withdrawal of regeneration follows the friction
            // brake's response, so braking is never starved: at most two periods short beyond
            // the baseline with `series` and `nmpc` (a speed estimate 20 % low moves the regen
            // fade's hand-over above 3 m/s), and with `parallel`, which by SPEC §5 does not make
            // up a motor shortfall, less than 3·τ_h in all.
            let bound = if c.strategy == "parallel" {
                tau3
            } else {
                2.0 * period + 1e-9
            };
            assert!(c.excess_short_s <= bound, "{tag}");
        }
    }
    // A capped motor is compensated, not dropped: even a 200 N·m cap on the 0.8 g stop, which
    // the ECU detects late (the deficit is within the mismatch tolerance for a while), loses
    // less than 3·τ_h of braking.
    let capped = cases
        .iter()
        .find(|c| {
            c.stop.starts_with("100")
                && c.strategy == "series"
                && c.fault.kind == FaultKind::MotorCapped { cap_nm: 200.0 }
                && c.onset_after_brake_s == 0.4
        })
        .unwrap();
    assert!(capped.recovered_after_s <= tau3, "{capped:?}");
}

/// What the withdrawal floor (`calibration.regen_withdrawal_follows_friction`) is for: with
/// 1 rad/s of noise on the front wheel speed, which the ECU does not detect, `series` cuts its
/// regeneration back on every apparent slip excursion. Without the floor each cut leaves the
/// demand short while friction builds up (0.79 s in all in this stop when it was measured);
/// with it, not once beyond the baseline.
#[test]
fn an_undetected_noisy_wheel_speed_starves_braking_only_without_the_withdrawal_floor() {
    use brakeblend::fault::Axle;
    use brakeblend::fault_sweep::{run, SweepGrid};
    let grid = SweepGrid {
        faults: vec![FaultKind::WheelSpeedNoise {
            axle: Axle::Front,
            std_radps: 1.0,
            seed: 3,
        }],
        onsets_s: vec![0.15],
        strategies: vec![StrategyKind::Series],
        stops: vec![(80.0, 0.3)],
    };
    let mut car = VehicleConfig::default();
    let with = run(&car, &grid, &|| {}).unwrap();
    car.calibration.regen_withdrawal_follows_friction = false;
    let without = run(&car, &grid, &|| {}).unwrap();
    assert_eq!((with.len(), without.len()), (1, 1));
    assert!(with[0].detected_after_s.is_none() && without[0].detected_after_s.is_none());
    assert!(with[0].excess_short_s <= 1e-9, "{:?}", with[0]);
    assert!(without[0].excess_short_s > 0.5, "{:?}", without[0]);
}

/// The named fault scenarios act on the front wheel; the rear wheel-speed sensor reaches the
/// ECU through the same closed loop, and its faults are detected as the rear's (a stuck
/// reading once the car's speed has moved 0.05 m/s away from it, a NaN at once). A case's
/// detection time is set only by a detection that explains its fault
/// (`brakeblend::sim::record::explains`: one naming the rear wheel, or both wheel speeds).
#[test]
fn rear_wheel_speed_sensor_faults_are_detected_as_the_rears() {
    use brakeblend::fault::{Axle, Signal};
    use brakeblend::fault_sweep::{run, SweepGrid};
    let grid = SweepGrid {
        faults: vec![
            FaultKind::WheelSpeedStuck { axle: Axle::Rear },
            FaultKind::SensorNan {
                signal: Signal::WheelRear,
            },
        ],
        onsets_s: vec![0.15],
        strategies: vec![StrategyKind::Series],
        stops: vec![(80.0, 0.3)],
    };
    let rows = run(&VehicleConfig::default(), &grid, &|| {}).unwrap();
    assert_eq!(rows.len(), 2);
    for r in &rows {
        let after = r.detected_after_s.unwrap_or_else(|| panic!("not detected: {r:?}"));
        assert!((0.0..=0.2).contains(&after), "{r:?}");
    }
}
