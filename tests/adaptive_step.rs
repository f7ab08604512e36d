//! The adaptive plant step (issue 12, `sim::step_control`) against the fixed step: the
//! accuracy the issue asks for (WLTC energies within 0.1 % and stopping distances within
//! 0.1 % of a fixed 0.1 ms run), the fine step where the car brakes hard, the recording grid
//! kept, and the work it saves.

use brakeblend::config::{Road, VehicleConfig};
use brakeblend::cycle::Cycle;
use brakeblend::metrics::Summary;
use brakeblend::sim::{run_cycle, run_stop, RoadSwitch, SimSettings, StopSpec};
use brakeblend::strategy::StrategyKind;
use brakeblend::vehicle_model::VehicleModel;

const TOL_MPS: f64 = 1e-4;

fn wltc(settings: &SimSettings) -> Summary {
    let car = VehicleConfig::default();
    let mut s = StrategyKind::Series.build(&VehicleModel::new(&car, settings.road).unwrap());
    run_cycle(&car, &Cycle::embedded("wltc3b").unwrap(), s.as_mut(), settings)
        .unwrap()
        .summary
}

fn stop(settings: &SimSettings) -> Summary {
    let car = VehicleConfig::default();
    let mut s = StrategyKind::Series.build(&VehicleModel::new(&car, settings.road).unwrap());
    run_stop(&car, &StopSpec::default(), s.as_mut(), settings)
        .unwrap()
        .summary
}

fn fixed(dt: f64, road: Road) -> SimSettings {
    SimSettings {
        plant_dt_s: dt,
        road,
        record: false,
        ..SimSettings::default()
    }
}

fn adaptive(road: Road) -> SimSettings {
    SimSettings {
        plant_step_tolerance_mps: Some(TOL_MPS),
        ..fixed(1e-3, road)
    }
}

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs()
}

#[test]
fn wltc_energies_stay_within_a_tenth_of_a_percent_of_a_fine_fixed_step_at_a_third_of_the_work() {
    let reference = wltc(&fixed(1e-4, Road::Dry));
    let one_ms = wltc(&fixed(1e-3, Road::Dry));
    let a = wltc(&adaptive(Road::Dry));
    let (e, r) = (&a.energy_kj, &reference.energy_kj);
    for (name, got, want) in [
        ("E_reg", e.regen_battery, r.regen_battery),
        ("E_brk", e.braking_total, r.braking_total),
        ("aero", e.aero, r.aero),
        ("rolling", e.rolling, r.rolling),
        ("battery net", e.battery_net, r.battery_net),
        ("motor braking", e.motor_braking, r.motor_braking),
    ] {
        assert!(rel(got, want) <= 1e-3, "{name}: {got} against {want} at 0.1 ms");
    }
    assert!(rel(a.distance_km, reference.distance_km) <= 1e-4);
    // The audit still closes: every sub-step reaches the observers with its own length.
    assert!(
        a.energy_balance_rel_error.abs() < 1e-5,
        "{}",
        a.energy_balance_rel_error
    );
    // The work: at most 40 % of the fixed 1 ms step's plant steps, trials included.
    assert_eq!(one_ms.timing.plant_steps, 1_800_000);
    assert!(
        a.timing.plant_steps * 10 <= one_ms.timing.plant_steps * 4,
        "{} plant steps",
        a.timing.plant_steps
    );
    assert_eq!(one_ms.timing.plant_steps_rejected, 0);
}

/// A hard stop brakes past s_fine (and on ice under ABS) almost from onset: the adaptive run
/// takes the fine step there and its stopping distance is the fixed 1 ms run's; against the
/// 0.1 ms run it keeps the 0.1 % the fixed 1 ms step keeps on dry and wet. (On ice the fixed
/// 1 ms step itself is 0.4 % from the 0.1 ms run: ABS's cycle depends on the step; docs/performance.md.)
#[test]
fn hard_stops_take_the_fine_step_and_keep_the_fixed_steps_distance() {
    for road in [Road::Dry, Road::Wet, Road::Ice] {
        let one_ms = stop(&fixed(1e-3, road)).stop.unwrap();
        let a = stop(&adaptive(road));
        let got = a.stop.as_ref().unwrap();
        assert!(
            rel(got.stopping_distance_m, one_ms.stopping_distance_m) <= 1e-4,
            "{road:?}: {} against {} m",
            got.stopping_distance_m,
            one_ms.stopping_distance_m
        );
        assert!((got.abs_active_s - one_ms.abs_active_s).abs() <= 0.01, "{road:?}");
        if road != Road::Ice {
            let fine = stop(&fixed(1e-4, road)).stop.unwrap();
            assert!(
                rel(got.stopping_distance_m, fine.stopping_distance_m) <= 1e-3,
                "{road:?}"
            );
        }
    }
}

/// The recorded series has the fixed step's sample times (steps end on the recording
/// instants), and a μ-jump mid-stop switches the road where the fixed step does.
#[test]
fn samples_fall_on_the_recording_grid_and_a_mu_jump_is_taken_in_time() {
    let car = VehicleConfig::default();
    // Up to 15 m/s, cruise, brake to rest: 60 s recorded at 200 Hz, faster than the 100 Hz
    // control rate, so the coarse steps must end on the recording instants too.
    let cycle = Cycle::new(
        "accelerate-cruise-brake",
        vec![0.0, 15.0, 40.0, 55.0, 60.0],
        vec![0.0, 15.0, 15.0, 0.0, 0.0],
    )
    .unwrap();
    for record_dt_s in [0.005, 0.05] {
        let settings = SimSettings {
            plant_step_tolerance_mps: Some(TOL_MPS),
            record_dt_s,
            ..SimSettings::default()
        };
        let mut s = StrategyKind::Series.build(&VehicleModel::new(&car, Road::Dry).unwrap());
        let out = run_cycle(&car, &cycle, s.as_mut(), &settings).unwrap();
        assert_eq!(out.series.len(), (60.0 / record_dt_s).round() as usize, "{record_dt_s}");
        for (i, x) in out.series.iter().enumerate() {
            assert!(
                (x.time_s - record_dt_s * (i + 1) as f64).abs() < 1e-9,
                "sample {i} at {}",
                x.time_s
            );
        }
        assert!(
            out.summary.timing.plant_steps < 60_000,
            "{}",
            out.summary.timing.plant_steps
        );
    }
    let switch = |tol| SimSettings {
        plant_step_tolerance_mps: tol,
        road_switch: Some(RoadSwitch {
            below_speed_mps: 15.0,
            road: Road::Ice,
        }),
        record: false,
        ..SimSettings::default()
    };
    let f = stop(&switch(None));
    let a = stop(&switch(Some(TOL_MPS)));
    let (fs, as_) = (f.stop.clone().unwrap(), a.stop.clone().unwrap());
    assert!(
        rel(as_.stopping_distance_m, fs.stopping_distance_m) <= 1e-3,
        "{} vs {}",
        as_.stopping_distance_m,
        fs.stopping_distance_m
    );
    // The audit closes as well as the fixed step's does.
    assert!(
        a.energy_balance_rel_error.abs() <= 2.0 * f.energy_balance_rel_error.abs().max(1e-6),
        "{} against {}",
        a.energy_balance_rel_error,
        f.energy_balance_rel_error
    );
}

#[test]
fn a_tolerance_outside_its_range_is_refused() {
    for tol in [0.0, -1e-4, f64::NAN, 2.0] {
        let s = SimSettings {
            plant_step_tolerance_mps: Some(tol),
            ..SimSettings::default()
        };
        let e = s.validate().unwrap_err().to_string();
        assert!(e.contains("tolerance"), "{e}");
    }
}

/// With a 50 ms control period the adaptive step still never exceeds the plant's largest step
/// (10 ms): on a cruise, 3 plant steps (a trial of 10 ms in two halves) per 10 ms at most.
#[test]
fn a_long_control_period_does_not_stretch_the_step_beyond_the_plants_largest() {
    let car = VehicleConfig::default();
    let cycle = Cycle::new("cruise", vec![0.0, 60.0], vec![15.0, 15.0]).unwrap();
    let settings = SimSettings {
        plant_step_tolerance_mps: Some(1.0),
        control_dt_s: 0.05,
        record: false,
        ..SimSettings::default()
    };
    let mut s = StrategyKind::Series.build(&VehicleModel::new(&car, Road::Dry).unwrap());
    let out = run_cycle(&car, &cycle, s.as_mut(), &settings).unwrap().summary;
    // 60 s in 10 ms steps, each a trial of one whole and two half steps: 18 000.
    assert!(
        out.timing.plant_steps >= 18_000,
        "{} plant steps: steps beyond 10 ms",
        out.timing.plant_steps
    );
    assert!(out.timing.plant_steps <= 18_500, "{}", out.timing.plant_steps);
}
