//! Closed-loop invariants (issue 2): energy balance on every embedded cycle for every
//! strategy, recovery ordering, speed tracking, and hand-checkable totals.

use brakeblend::config::VehicleConfig;
use brakeblend::cycle::{Cycle, EMBEDDED};
use brakeblend::metrics::Summary;
use brakeblend::plant::Plant;
use brakeblend::sim::{run_cycle, SimSettings};
use brakeblend::strategy::StrategyKind;

fn run(cycle: &str, kind: StrategyKind) -> Summary {
    let car = VehicleConfig::default();
    let settings = SimSettings {
        record: false,
        ..SimSettings::default()
    };
    let plant = Plant::new(&car, settings.road).unwrap();
    let mut s = kind.build(&plant);
    run_cycle(&car, &Cycle::embedded(cycle).unwrap(), s.as_mut(), &settings)
        .unwrap()
        .summary
}

#[test]
fn energy_balance_closes_on_every_cycle_for_every_strategy() {
    for cycle in EMBEDDED {
        for kind in StrategyKind::ALL {
            let s = run(cycle, kind);
            assert!(
                s.energy_balance_rel_error < 0.005,
                "{cycle}/{kind}: energy balance error {}",
                s.energy_balance_rel_error
            );
            assert!(s.speed_rmse_kmh < 1.0, "{cycle}/{kind}: RMSE {}", s.speed_rmse_kmh);
            assert!(s.soc_end.is_finite() && s.energy_kj.braking_total > 0.0);
            if kind == StrategyKind::Friction {
                assert_eq!(
                    s.energy_kj.regen_battery, 0.0,
                    "{cycle}: friction must recover exactly 0"
                );
                assert_eq!(s.energy_kj.motor_braking, 0.0);
            }
        }
    }
}

#[test]
fn wltc3b_recovery_ordering_tracking_and_sanity_figures() {
    let f = run("wltc3b", StrategyKind::Friction);
    let p = run("wltc3b", StrategyKind::Parallel);
    let s = run("wltc3b", StrategyKind::Series);
    assert!(
        s.recovery_rate > p.recovery_rate && p.recovery_rate > 0.0,
        "series {} parallel {}",
        s.recovery_rate,
        p.recovery_rate
    );
    for x in [&f, &p, &s] {
        assert!(x.speed_rmse_kmh < 1.0, "{}: RMSE {}", x.strategy, x.speed_rmse_kmh);
        // The simulated car covers the cycle's distance (23.266 km) within tracking error.
        assert!(
            (x.distance_km - 23.266).abs() < 0.05,
            "{}: {} km",
            x.strategy,
            x.distance_km
        );
        // SPEC §8 sanity figures, hand-integrated from the cycle: braking energy at the wheels
        // ≈ 4.3 MJ, kinetic-energy drop ≈ 6.9 MJ.
        assert!(
            (x.energy_kj.braking_total - 4300.0).abs() < 0.05 * 4300.0,
            "{}",
            x.energy_kj.braking_total
        );
        assert!(
            (x.energy_kj.kinetic_drop - 6900.0).abs() < 0.03 * 6900.0,
            "{}",
            x.energy_kj.kinetic_drop
        );
        assert_eq!(x.slip_violation_s, 0.0);
    }
    // SPEC §8: ≈ 86 % of the braking energy can reach the battery at realistic efficiencies.
    assert!(s.recovery_rate > 0.80 && s.recovery_rate < 0.92, "{}", s.recovery_rate);
    // Parallel gives the motor half the demand: its motor share is ≈ r_par = 0.5.
    assert!(
        (p.recovery_rates.motor_share_of_wheel_braking - 0.5).abs() < 0.03,
        "{}",
        p.recovery_rates.motor_share_of_wheel_braking
    );
    // Regeneration leaves more charge: SOC end ordered like the recovery.
    assert!(s.soc_end > p.soc_end && p.soc_end > f.soc_end);
}

#[test]
fn recorded_series_does_not_grow_with_the_plant_step() {
    // 20 s: accelerate to 50 km/h, brake to rest. 100 Hz recording at 1 ms and 0.1 ms.
    let cycle = Cycle::new("ramp", vec![0.0, 8.0, 12.0, 20.0], vec![0.0, 13.9, 13.9, 0.0]).unwrap();
    let car = VehicleConfig::default();
    let mut lens = Vec::new();
    let mut regen = Vec::new();
    for dt in [1e-3, 1e-4] {
        let settings = SimSettings {
            plant_dt_s: dt,
            ..SimSettings::default()
        };
        let plant = Plant::new(&car, settings.road).unwrap();
        let mut s = StrategyKind::Series.build(&plant);
        let out = run_cycle(&car, &cycle, s.as_mut(), &settings).unwrap();
        lens.push(out.series.len());
        regen.push(out.summary.energy_kj.regen_battery);
    }
    assert_eq!(lens, vec![2000, 2000]);
    // And the result is converged in the step: E_reg agrees within 0.5 %.
    assert!((regen[0] - regen[1]).abs() < 5e-3 * regen[1], "{regen:?}");
}
