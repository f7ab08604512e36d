//! Closed-loop invariants (issue 2): energy balance on every embedded cycle for every
//! strategy, recovery ordering, speed tracking, and hand-checkable totals.

use brakeblend::config::VehicleConfig;
use brakeblend::cycle::{Cycle, EMBEDDED};
use brakeblend::metrics::Summary;
use brakeblend::plant::Plant;
use brakeblend::scenario;
use brakeblend::sim::{run_cycle, RunOutput, SimSettings};
use brakeblend::strategy::StrategyKind;
use brakeblend::vehicle_model::VehicleModel;
use rayon::prelude::*;

fn run(cycle: &str, kind: StrategyKind) -> Summary {
    let car = VehicleConfig::default();
    let settings = SimSettings {
        record: false,
        ..SimSettings::default()
    };
    let plant = Plant::new(&car, settings.road).unwrap();
    let mut s = kind.build(&VehicleModel::of(&plant));
    run_cycle(&car, &Cycle::embedded(cycle).unwrap(), s.as_mut(), &settings)
        .unwrap()
        .summary
}

#[test]
fn energy_balance_closes_on_every_cycle_for_every_strategy() {
    // 42 whole-cycle runs, the longest test of the suite: in parallel (rayon), checked in order.
    let runs: Vec<(&str, StrategyKind)> = EMBEDDED
        .iter()
        .flat_map(|c| StrategyKind::ALL.iter().map(move |k| (*c, *k)))
        .collect();
    let summaries: Vec<Summary> = runs.par_iter().map(|&(c, k)| run(c, k)).collect();
    assert_eq!(summaries.len(), EMBEDDED.len() * StrategyKind::ALL.len());
    for (&(cycle, kind), s) in runs.iter().zip(&summaries) {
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
        let mut s = StrategyKind::Series.build(&VehicleModel::of(&plant));
        let out = run_cycle(&car, &cycle, s.as_mut(), &settings).unwrap();
        lens.push(out.series.len());
        regen.push(out.summary.energy_kj.regen_battery);
    }
    assert_eq!(lens, vec![2000, 2000]);
    // And the result is converged in the step: E_reg agrees within 0.5 %.
    assert!((regen[0] - regen[1]).abs() < 5e-3 * regen[1], "{regen:?}");
}

/// Time (s) a recorded run spends charging at the BMS limit (within 1 %).
fn time_at_charge_limit(out: &RunOutput, record_dt_s: f64) -> f64 {
    let at_limit = out
        .series
        .iter()
        .filter(|x| x.charge_limit_a > 0.0 && -x.battery_current_a >= 0.99 * x.charge_limit_a)
        .count();
    at_limit as f64 * record_dt_s
}

/// SPEC §7's cold pack: at 0 °C the charge limit at SOC 0.8 is 360 A × 0.136 = 49 A (the
/// table's 0 °C row), while `series` charges at up to ≈ 99 A on the warm WLTC run, whose 162 A
/// limit (V_max) it never reaches. So on `wltc-cold` the limit binds and costs recovery; if
/// the pack temperature or the table's cold rows were ignored, the run would equal `wltc`.
#[test]
fn cold_pack_charge_limit_binds_on_wltc_and_costs_recovery() {
    let car = VehicleConfig::default();
    let base = SimSettings::default();
    let run = |name: &str| {
        scenario::find(name)
            .unwrap()
            .run(&car, &base, &|p| Ok(StrategyKind::Series.build(p)))
            .unwrap()
    };
    let warm = run("wltc");
    let cold = run("wltc-cold");
    let peak = |o: &RunOutput| o.series.iter().map(|x| -x.battery_current_a).fold(0.0, f64::max);
    // Warm, the peak charge current (≈ 99 A) is twice the cold limit and under the warm one.
    assert!(
        peak(&warm) > 2.0 * 49.0 && peak(&warm) < 162.0,
        "warm peak charge {} A",
        peak(&warm)
    );
    assert_eq!(time_at_charge_limit(&warm, base.record_dt_s), 0.0);
    let t_cold = time_at_charge_limit(&cold, base.record_dt_s);
    assert!(t_cold > 10.0, "cold pack at its charge limit for {t_cold} s only");
    // The limit, never passed (1 %: the plant bounds the torque at the step's start speed).
    let over = cold
        .series
        .iter()
        .map(|x| -x.battery_current_a - x.charge_limit_a)
        .fold(f64::NEG_INFINITY, f64::max);
    assert!(over <= 0.01 * 49.0, "charge current {over} A over the limit");
    let (w, c) = (&warm.summary, &cold.summary);
    assert!(
        c.recovery_rate < w.recovery_rate - 0.03,
        "η_reg cold {} vs warm {}",
        c.recovery_rate,
        w.recovery_rate
    );
    // Same car, same cycle: the braking energy is the same within the tracking differences.
    assert!((c.energy_kj.braking_total - w.energy_kj.braking_total).abs() < 0.01 * w.energy_kj.braking_total);
    assert!(c.energy_balance_rel_error < 0.005, "{}", c.energy_balance_rel_error);
}
