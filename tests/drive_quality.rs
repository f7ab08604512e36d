//! Drive quality of the closed loop (SPEC §4 and §6, issue 8): the driver stays within the SAE
//! J2951 inertial work rating ±2 % and inside the ±2 km/h / ±1 s band on every embedded cycle,
//! the braking energy at the wheels falls short of the cycle's own kinematic demand only by
//! the tyre slip, and the kinematic demand and the traction check agree with hand calculations
//! on the default car.

use brakeblend::config::VehicleConfig;
use brakeblend::cycle::{Cycle, EMBEDDED};
use brakeblend::drive_quality::{cycle_braking_demand_j, traction_use, RoadLoad};
use brakeblend::metrics::Summary;
use brakeblend::plant::Plant;
use brakeblend::sim::{run_cycle, run_stop, SimSettings, StopSpec};
use brakeblend::strategy::StrategyKind;
use brakeblend::vehicle_model::VehicleModel;

fn settings() -> SimSettings {
    SimSettings {
        record: false,
        ..SimSettings::default()
    }
}

fn series(cycle: &str) -> Summary {
    let car = VehicleConfig::default();
    let s = settings();
    let mut strategy = StrategyKind::Series.build(&VehicleModel::new(&car, s.road).unwrap());
    run_cycle(&car, &Cycle::embedded(cycle).unwrap(), strategy.as_mut(), &s)
        .unwrap()
        .summary
}

/// The default car by hand: m_eff = 1928 + (2·1.12 + 0.039·8.28² + 2·1.12)/0.308² kg,
/// A = 0.009·1928·9.81 N, C = ½·1.206·0.29·2.4 N/(m/s)².
fn hand_road() -> RoadLoad {
    RoadLoad {
        mass_eff_kg: 1928.0 + (4.0 * 1.12 + 0.039 * 8.28 * 8.28) / (0.308 * 0.308),
        a_n: 0.009 * 1928.0 * 9.81,
        b_n_per_mps: 0.0,
        c_n_per_mps2: 0.5 * 1.206 * 0.29 * 2.4,
    }
}

#[test]
fn the_road_load_is_the_default_cars_own() {
    let p = Plant::new(&VehicleConfig::default(), settings().road).unwrap();
    let (got, hand) = (RoadLoad::from_plant(&p), hand_road());
    assert!((got.mass_eff_kg - hand.mass_eff_kg).abs() < 1e-9, "{got:?}");
    assert!((got.mass_eff_kg - 2003.41).abs() < 0.01, "{got:?}");
    assert!((got.a_n - hand.a_n).abs() < 1e-9 && (got.c_n_per_mps2 - hand.c_n_per_mps2).abs() < 1e-12);
    assert_eq!(got.b_n_per_mps, 0.0);
}

#[test]
fn kinematic_demand_of_a_stop_from_100_kmh_at_2_mps2_by_hand() {
    // 100 km/h to rest at a constant 2 m/s² on the flat: braking throughout (m_eff·2 = 4007 N
    // against A + C·v² ≤ 494 N), so E = (m_eff·|a| − A)·v₀²/(2|a|) − C·v₀⁴/(4|a|).
    let r = hand_road();
    let v0 = 100.0 / 3.6;
    let c = Cycle::new("stop", vec![0.0, 2.0, 2.0 + v0 / 2.0, 30.0], vec![v0, v0, 0.0, 0.0]).unwrap();
    let hand = (r.mass_eff_kg * 2.0 - r.a_n) * v0 * v0 / 4.0 - r.c_n_per_mps2 * v0.powi(4) / 8.0;
    let p = Plant::new(&VehicleConfig::default(), settings().road).unwrap();
    let e = cycle_braking_demand_j(&RoadLoad::from_plant(&p), &c);
    assert!((e - hand).abs() < 1e-6 * hand, "{e} vs {hand}");
    // (4006.8 − 170.2)·771.6/4 − 0.4197·595 374/8 = 740.09 − 31.23 kJ: the kinetic energy in
    // m_eff, ½·2003.4·771.6 = 772.9 kJ, less the rolling and drag work during the 13.9 s stop.
    assert!((e / 1000.0 - 708.85).abs() < 0.01, "{e}");
}

#[test]
fn traction_check_of_a_one_mps2_launch_by_hand() {
    // 0 → 10 m/s at 1 m/s²: the largest force is at 10 m/s, m_eff·1 + A + C·100 = 2215.6 N;
    // at ω_m = 8.28·10/0.308 = 269 rad/s the motor is torque-limited (300·269 W < 150 kW), so the
    // envelope at the wheels is 300·8.28·0.97/0.308 = 7823.0 N.
    let p = Plant::new(&VehicleConfig::default(), settings().road).unwrap();
    let r = hand_road();
    let u = traction_use(
        &p,
        &Cycle::new("launch", vec![0.0, 10.0, 20.0], vec![0.0, 10.0, 10.0]).unwrap(),
    );
    let f = r.mass_eff_kg + r.a_n + r.c_n_per_mps2 * 100.0;
    assert!(
        (u.motor_share - f / (300.0 * 8.28 * 0.97 / 0.308)).abs() < 1e-9,
        "{u:?}"
    );
    assert_eq!(u.motor_share_at_s, 10.0);
    assert!((u.power_peak_kw - f * 10.0 / 1000.0).abs() < 1e-9);
    // Front axle: F_z1 = m·g/l·(b − h_g·a/g) with b = 2.675 − 1.263 m, times the tyre's peak μ.
    let fz1 = 1928.0 * 9.81 / 2.675 * (2.675 - 1.263 - 0.53 * 1.0 / 9.81);
    assert!((u.adhesion_share - f / (p.tire.peak().1 * fz1)).abs() < 1e-9, "{u:?}");
}

#[test]
fn every_cycle_stays_in_the_band_and_within_two_percent_of_the_inertial_work() {
    for cycle in EMBEDDED {
        let s = series(cycle);
        let q = s.drive_quality.clone().expect("cycle runs carry drive quality");
        assert!(q.iwr_pct.abs() <= 2.0, "{cycle}: IWR {} %", q.iwr_pct);
        assert_eq!(q.time_outside_band_s, 0.0, "{cycle}: {q:?}");
        assert!(
            q.samples as f64 >= 10.0 * s.duration_s - 1.0,
            "{cycle}: {} samples",
            q.samples
        );
        // The meter sees the car, not the target again: its RMSSE (10 Hz, smoothed) is of the
        // size of the run's own speed RMSE (every 10 ms), and its distance is the car's.
        let ratio = q.rmsse_kmh / s.speed_rmse_kmh;
        assert!(
            ratio > 0.5 && ratio < 1.5,
            "{cycle}: RMSSE {} vs RMSE {}",
            q.rmsse_kmh,
            s.speed_rmse_kmh
        );
        assert!(
            (q.distance_driven_m / (1000.0 * s.distance_km) - 1.0).abs() < 1e-3,
            "{cycle}: {q:?}"
        );
        // The other ratings of a trace this close are small too.
        for (name, x) in [("ER", q.er_pct), ("DR", q.dr_pct), ("ASCR", q.ascr_pct)] {
            assert!(x.abs() < 1.0, "{cycle}: {name} {x} %");
        }
        // The car's wheels can only lose to slip what the trace asks for; the rest arrives.
        let e = &s.energy_kj;
        assert!(e.cycle_braking_demand > 0.0);
        let share = e.braking_total / e.cycle_braking_demand;
        assert!(
            share > 0.98 && share < 1.0,
            "{cycle}: E_brk {} of {} kJ",
            e.braking_total,
            e.cycle_braking_demand
        );
        let eta = s.recovery_rates.battery_over_cycle_braking_demand;
        assert!((eta - e.regen_battery / e.cycle_braking_demand).abs() < 1e-12 && eta < s.recovery_rate);
    }
}

#[test]
fn wltc3b_and_us06_figures() {
    let w = series("wltc3b");
    // The cycle asks the default car for 4513 kJ of braking at the wheels (hand-checked
    // integral above); the driver did 0.065 km/h RMSE before the feed-forward fix.
    assert!(
        (w.energy_kj.cycle_braking_demand - 4513.0).abs() < 1.0,
        "{}",
        w.energy_kj.cycle_braking_demand
    );
    assert!(w.speed_rmse_kmh < 0.065, "{}", w.speed_rmse_kmh);
    let u = series("us06");
    let q = u.drive_quality.unwrap();
    // Before the fix: IWR −4.2 %, E_brk 7.5 % below the demand, 1.90 km/h largest error.
    assert!(q.iwr_pct.abs() < 1.0, "{}", q.iwr_pct);
    assert!(u.speed_max_error_kmh < 1.0, "{}", u.speed_max_error_kmh);
    assert!(u.energy_kj.braking_total > 0.98 * u.energy_kj.cycle_braking_demand);
}

#[test]
fn stops_carry_no_drive_quality_and_the_json_names_it_for_cycles() {
    let car = VehicleConfig::default();
    let s = settings();
    let mut strategy = StrategyKind::Series.build(&VehicleModel::new(&car, s.road).unwrap());
    let stop = run_stop(&car, &StopSpec::default(), strategy.as_mut(), &s)
        .unwrap()
        .summary;
    assert!(stop.drive_quality.is_none());
    assert_eq!(stop.energy_kj.cycle_braking_demand, 0.0);
    assert_eq!(stop.recovery_rates.battery_over_cycle_braking_demand, 0.0);
    let json = serde_json::to_value(&stop).unwrap();
    assert!(json.get("drive_quality").is_none());
    let json = serde_json::to_value(series("hwfet")).unwrap();
    let q = &json["drive_quality"];
    for key in [
        "er_pct",
        "dr_pct",
        "eer_pct",
        "ascr_pct",
        "iwr_pct",
        "rmsse_kmh",
        "time_outside_band_s",
    ] {
        assert!(q[key].is_number(), "{key}: {q}");
    }
    assert!(json["energy_kj"]["cycle_braking_demand"].as_f64().unwrap() > 900.0);
    assert!(json["recovery_rates"]["battery_over_cycle_braking_demand"].is_number());
}
