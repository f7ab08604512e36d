//! Property tests (issue 5): random cars, roads and cycles through the closed loop with every
//! baseline strategy, and random NMPC problems through the problem-file entry point.
//!
//! # Ranges
//!
//! Cars are the default car with these parameters drawn uniformly, then checked by
//! [`VehicleConfig::validate`]: mass 900–3000 kg, wheelbase l 2.2–3.2 m with the CG-to-front
//! distance a at 35–65 % of l, CG height h_g 0.35–0.8 m, front brake share β 0.5–0.9, tyre
//! radius R_t 0.25–0.4 m, gear ratio i_t 5–12, motor peak torque 150–500 N·m and power
//! 50–250 kW (regen peaks 50–100 % of them), battery capacity 30–120 A·h. Cycles are 20–120 s
//! at 1 Hz with |a| ≤ 3 m/s² and speeds in [0, 150 km/h]; roads are any preset, SOC₀ 0.05–0.95.
//!
//! This file found that a small battery at a low SOC could run empty and its SOC go negative
//! (no empty cut-off): [`soc_stays_at_or_above_zero_when_the_battery_runs_empty`] pins the
//! case, fixed by the BMS's empty cut-off in `plant::battery`.
//!
//! NMPC problems: v 0.5–40 m/s, front and rear slip −0.3…0.05, T_total 0–6000 N·m, SOC
//! 0.1–0.99, each weight 0.1–10 × its default, horizon 1–20, any road, solver and Hessian, an
//! optional random initial guess (possibly outside the box), on the default or a random car.
//!
//! # Regression seeds
//!
//! Failing cases are saved to `proptest-regressions/properties.txt` at the crate root (an
//! absolute path fixed at compile time, see [`config`]) and replayed first on every run; the
//! file is committed.
//!
//! Case counts are small (the whole file runs in a few seconds with `cargo test --release`);
//! raise them locally with `PROPTEST_CASES=500 cargo test --release --test properties`.

use brakeblend::config::{Road, VehicleConfig};
use brakeblend::cycle::Cycle;
use brakeblend::optimizer::problem_file::solve_str;
use brakeblend::plant::Plant;
use brakeblend::sim::{run_cycle, SimSettings};
use brakeblend::strategy::StrategyKind;
use proptest::prelude::*;
use proptest::test_runner::FileFailurePersistence;
use serde_json::{json, Value};

/// Where failing seeds are persisted (inside the repository, committed).
const REGRESSIONS: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/proptest-regressions/properties.txt");

/// Highest cycle speed, m/s (150 km/h).
const V_MAX_MPS: f64 = 150.0 / 3.6;
/// Largest cycle acceleration magnitude, m/s².
const A_MAX_MPS2: f64 = 3.0;

/// Proptest settings: `cases` cases (overridden by `PROPTEST_CASES`), seeds saved in the repo.
fn config(cases: u32) -> ProptestConfig {
    let cases = std::env::var("PROPTEST_CASES")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(cases);
    ProptestConfig {
        cases,
        failure_persistence: Some(Box::new(FileFailurePersistence::Direct(REGRESSIONS))),
        ..ProptestConfig::default()
    }
}

fn road() -> impl Strategy<Value = Road> {
    prop::sample::select(Road::ALL.to_vec())
}

/// A random car within the ranges of the module docs; always valid.
fn vehicle() -> impl Strategy<Value = VehicleConfig> {
    (
        (900.0..=3000.0f64, 2.2..=3.2f64, 0.35..=0.65f64, 0.35..=0.8f64),
        (0.5..=0.9f64, 0.25..=0.4f64, 5.0..=12.0f64),
        (150.0..=500.0f64, 50e3..=250e3f64, 0.5..=1.0f64, 0.5..=1.0f64),
        30.0..=120.0f64,
    )
        .prop_map(|((m, l, a_frac, hg), (beta, r, i_t), (t_pk, p_pk, t_reg, p_reg), q)| {
            let mut c = VehicleConfig::default();
            c.body.mass_kg = m;
            c.body.wheelbase_m = l;
            c.body.cg_to_front_axle_m = a_frac * l;
            c.body.cg_height_m = hg;
            c.brakes.front_share = beta;
            c.wheels.tire_radius_m = r;
            c.driveline.gear_ratio = i_t;
            c.motor.peak_torque_nm = t_pk;
            c.motor.peak_power_w = p_pk;
            c.motor.regen_peak_torque_nm = t_reg * t_pk;
            c.motor.regen_peak_power_w = p_reg * p_pk;
            c.battery.capacity_ah = q;
            c
        })
}

/// A random 1 Hz cycle of 20–120 s: piecewise-constant accelerations in ±3 m/s² (repeated
/// until the cycle is long enough) from a random start speed, speeds clamped to [0, V_MAX].
fn cycle() -> impl Strategy<Value = Cycle> {
    (
        0.0..=V_MAX_MPS,
        prop::collection::vec((-A_MAX_MPS2..=A_MAX_MPS2, 1usize..=15), 1..=12),
        20usize..=120,
    )
        .prop_map(|(v0, segments, duration)| {
            let mut speed = vec![v0];
            let accels = segments.iter().flat_map(|&(a, n)| std::iter::repeat_n(a, n)).cycle();
            for a in accels.take(duration) {
                let v = *speed.last().unwrap();
                speed.push((v + a).clamp(0.0, V_MAX_MPS));
            }
            let time = (0..speed.len()).map(|i| i as f64).collect();
            Cycle::new("proptest", time, speed).expect("generated cycles are valid")
        })
}

/// Paths of every number in `v` that is not finite (serde_json writes NaN and ±∞ as null),
/// except the keys in `nullable`.
fn non_finite(v: &Value, path: &str, nullable: &[&str], out: &mut Vec<String>) {
    match v {
        Value::Null if !nullable.iter().any(|k| path.ends_with(k)) => out.push(path.to_string()),
        Value::Number(n) if !n.as_f64().is_some_and(f64::is_finite) => out.push(path.to_string()),
        Value::Array(a) => {
            for (i, x) in a.iter().enumerate() {
                non_finite(x, &format!("{path}[{i}]"), nullable, out);
            }
        }
        Value::Object(o) => {
            for (k, x) in o {
                non_finite(x, &format!("{path}.{k}"), nullable, out);
            }
        }
        _ => {}
    }
}

fn assert_all_finite(v: &Value, nullable: &[&str]) -> Result<(), TestCaseError> {
    let mut bad = Vec::new();
    non_finite(v, "", nullable, &mut bad);
    prop_assert!(bad.is_empty(), "non-finite values at {bad:?}");
    Ok(())
}

proptest! {
    #![proptest_config(config(24))]

    /// Every baseline strategy on a random car, road and cycle: finite results, v ≥ 0 and
    /// ω ≥ 0 in every recorded sample, SOC in [0, 1], energy balance within 0.5 %.
    #[test]
    fn closed_loop_invariants_hold_for_random_cars_roads_and_cycles(
        car in vehicle(),
        road in road(),
        cycle in cycle(),
        soc0 in 0.05..=0.95f64,
    ) {
        car.validate("proptest car").map_err(|e| TestCaseError::fail(e.to_string()))?;
        let settings = SimSettings {
            road,
            soc0,
            record_dt_s: 0.05,
            ..SimSettings::default()
        };
        let plant = Plant::new(&car, road).map_err(|e| TestCaseError::fail(e.to_string()))?;
        for kind in StrategyKind::BASELINES {
            let mut strategy = kind.build(&plant);
            let out = run_cycle(&car, &cycle, strategy.as_mut(), &settings)
                .map_err(|e| TestCaseError::fail(format!("{kind}: {e}")))?;
            let summary = serde_json::to_value(&out.summary).unwrap();
            assert_all_finite(&summary, &["scenario", "stop", "controller"])?;
            prop_assert!(!out.series.is_empty(), "{kind}: nothing recorded");
            for s in &out.series {
                let row = serde_json::to_value(s).unwrap();
                assert_all_finite(&row, &[])?;
                prop_assert!(s.speed_kmh >= 0.0, "{kind}: v = {} km/h at {} s", s.speed_kmh, s.time_s);
                prop_assert!(s.omega_front_radps >= 0.0, "{kind}: ω₁ = {} at {} s", s.omega_front_radps, s.time_s);
                prop_assert!(s.omega_rear_radps >= 0.0, "{kind}: ω₂ = {} at {} s", s.omega_rear_radps, s.time_s);
                prop_assert!((0.0..=1.0).contains(&s.soc), "{kind}: SOC {} at {} s", s.soc, s.time_s);
            }
            let sm = &out.summary;
            prop_assert!((0.0..=1.0).contains(&sm.soc_end), "{kind}: SOC end {}", sm.soc_end);
            prop_assert!(
                sm.energy_balance_rel_error < 0.005,
                "{kind}: energy balance error {}",
                sm.energy_balance_rel_error
            );
            if kind == StrategyKind::Friction {
                prop_assert_eq!(sm.energy_kj.regen_battery, 0.0);
            }
        }
    }
}

/// A random problem file (JSON) and, for a random car, its vehicle TOML.
#[derive(Debug, Clone)]
struct RandomProblem {
    json: Value,
    car: Option<VehicleConfig>,
}

fn problem() -> impl Strategy<Value = RandomProblem> {
    (
        (0.5..=40.0f64, -0.3..=0.05f64, -0.3..=0.05f64, -300.0..=0.0f64),
        (0.0..=6000.0f64, 0.1..=0.99f64, prop::option::of(0.0..=400.0f64)),
        (0.1..=10.0f64, 0.1..=10.0f64, 0.1..=10.0f64),
        (
            1usize..=20,
            road(),
            prop::sample::select(vec!["projected_newton", "panoc"]),
        ),
        prop::sample::select(vec!["auto", "exact", "gauss_newton"]),
        prop::option::of(prop::collection::vec(-600.0..=100.0f64, 20)),
        prop::option::of(vehicle()),
    )
        .prop_map(
            |((v, s1, s2, t_prev), (demand, soc, i_max), (ku, ks, kp), (n, road, solver), hessian, guess, car)| {
                let r = car.as_ref().map_or(VehicleConfig::default().wheels.tire_radius_m, |c| {
                    c.wheels.tire_radius_m
                });
                let mut j = json!({
                    "road": road,
                    "state": {
                        "v_mps": v,
                        "omega_front_radps": v * (1.0 + s1) / r,
                        "omega_rear_radps": v * (1.0 + s2) / r,
                        "motor_torque_prev_nm": t_prev,
                    },
                    "demand_nm": demand,
                    "soc": soc,
                    "horizon": n,
                    "weights": { "w_u": 0.01 * ku, "w_s": 100.0 * ks, "w_p": 1e-4 * kp },
                    "solver": { "solver": solver, "hessian": hessian },
                });
                if let Some(i) = i_max {
                    j["charge_current_limit_a"] = json!(i);
                }
                if let Some(g) = guess {
                    j["initial_guess_nm"] = json!(g[..n]);
                }
                RandomProblem { json: j, car }
            },
        )
}

proptest! {
    #![proptest_config(config(32))]

    /// Random OCP instances: the solve returns a status, and a finite plan inside the box
    /// T_min ≤ T_m ≤ 0 with finite predictions and costs.
    #[test]
    fn nmpc_solution_is_finite_and_inside_the_torque_box(p in problem()) {
        let dir = tempfile::tempdir().unwrap();
        let mut j = p.json.clone();
        if let Some(car) = &p.car {
            std::fs::write(dir.path().join("car.toml"), toml::to_string(car).unwrap()).unwrap();
            j["vehicle"] = json!("car.toml");
        }
        let file = dir.path().join("problem.json");
        let out = solve_str(&j.to_string(), &file.display().to_string())
            .map_err(|e| TestCaseError::fail(format!("{e}\n{j:#}")))?;
        let status = out["status"].as_str().unwrap_or("");
        prop_assert!(
            ["converged", "stalled", "line_search_failed", "max_iterations", "out_of_time", "not_finite"]
                .contains(&status),
            "status {:?}", out["status"]
        );
        assert_all_finite(&out, &["measured_accel_mps2"])?;
        let n = j["horizon"].as_u64().unwrap() as usize;
        let lo = out["bounds"]["motor_torque_min_nm"].as_f64().unwrap();
        prop_assert!(lo <= 0.0, "lower bound {lo}");
        let u: Vec<f64> = serde_json::from_value(out["motor_torque_nm"].clone()).unwrap();
        prop_assert_eq!(u.len(), n);
        for (k, t) in u.iter().enumerate() {
            prop_assert!(
                t.is_finite() && *t >= lo - 1e-9 * lo.abs().max(1.0) && *t <= 0.0,
                "T_m[{k}] = {t} outside [{lo}, 0] (status {status})"
            );
        }
    }
}

/// Speeds (m/s, 1 Hz) of the case below: a saw-tooth up to 150 km/h with ±2.35 m/s² steps.
const EMPTYING_CYCLE_MPS: [f64; 101] = [
    0.0,
    0.0,
    0.0,
    2.3539732531196713,
    4.707946506239343,
    7.061919759359014,
    4.7211812094441585,
    2.3804426595293027,
    4.7344159126489735,
    7.088389165768644,
    9.442362418888315,
    7.101623868973459,
    4.760885319058604,
    7.114858572178274,
    9.468831825297945,
    11.822805078417616,
    9.48206652850276,
    7.141327978587904,
    9.495301231707575,
    11.849274484827246,
    14.203247737946917,
    11.86250918803206,
    9.521770638117204,
    11.875743891236874,
    14.229717144356545,
    16.583690397476218,
    14.242951847561361,
    11.902213297646504,
    14.256186550766175,
    16.610159803885846,
    18.96413305700552,
    16.623394507090662,
    14.282655957175805,
    16.636629210295478,
    18.99060246341515,
    21.344575716534823,
    19.003837166619967,
    16.66309861670511,
    19.017071869824782,
    21.371045122944455,
    23.725018376064128,
    21.38427982614927,
    19.043541276234414,
    21.397514529354087,
    23.75148778247376,
    26.105461035593432,
    23.764722485678575,
    21.42398393576372,
    23.77795718888339,
    26.131930442003064,
    28.485903695122737,
    26.14516514520788,
    23.804426595293023,
    26.158399848412696,
    28.51237310153237,
    30.86634635465204,
    28.525607804737184,
    26.184869254822328,
    28.538842507942,
    30.892815761061673,
    33.246789014181346,
    30.90605046426649,
    28.565311914351632,
    30.919285167471305,
    33.27325842059098,
    35.62723167371065,
    33.28649312379579,
    30.945754573880937,
    33.29972782700061,
    35.65370108012028,
    38.00767433323995,
    35.666935783325094,
    33.32619723341024,
    35.68017048652991,
    38.03414373964958,
    40.38811699276925,
    38.047378442854395,
    35.70663989293954,
    38.06061314605921,
    40.41458639917888,
    41.666666666666664,
    39.32592811675181,
    36.98518956683696,
    39.33916281995663,
    41.666666666666664,
    41.666666666666664,
    39.32592811675181,
    36.98518956683696,
    39.33916281995663,
    41.666666666666664,
    41.666666666666664,
    39.32592811675181,
    36.98518956683696,
    39.33916281995663,
    41.666666666666664,
    41.666666666666664,
    39.32592811675181,
    36.98518956683696,
    39.33916281995663,
    41.666666666666664,
    41.666666666666664,
];

/// Found by `closed_loop_invariants_hold_for_random_cars_roads_and_cycles` with SOC₀ = 0.2
/// (shrunk case): a 2.7 t car with a 30 A·h pack and 207 kW of drive power empties the battery
/// after about 87 s of this cycle, and the SOC then fell below 0 (−0.00013 at 87.55 s with
/// `friction`): nothing limited discharge at an empty battery, and the motor's idle losses
/// drained it even at zero torque. Fixed by the BMS's empty cut-off (`plant::battery`).
#[test]
fn soc_stays_at_or_above_zero_when_the_battery_runs_empty() {
    let mut car = VehicleConfig::default();
    car.body.mass_kg = 2675.369443148363;
    car.body.wheelbase_m = 2.2;
    car.body.cg_to_front_axle_m = 0.77;
    car.body.cg_height_m = 0.35;
    car.brakes.front_share = 0.5;
    car.wheels.tire_radius_m = 0.25;
    car.driveline.gear_ratio = 5.0;
    car.motor.peak_torque_nm = 279.06595969819125;
    car.motor.peak_power_w = 207238.75029172155;
    car.motor.regen_peak_torque_nm = 139.53297984909563;
    car.motor.regen_peak_power_w = 103619.37514586077;
    car.battery.capacity_ah = 30.0;
    car.validate("car").unwrap();
    let time = (0..EMPTYING_CYCLE_MPS.len()).map(|i| i as f64).collect();
    let cycle = Cycle::new("emptying", time, EMPTYING_CYCLE_MPS.to_vec()).unwrap();
    let settings = SimSettings {
        soc0: 0.2,
        record: false,
        ..SimSettings::default()
    };
    let plant = Plant::new(&car, settings.road).unwrap();
    for kind in StrategyKind::BASELINES {
        let mut strategy = kind.build(&plant);
        let out = run_cycle(&car, &cycle, strategy.as_mut(), &settings).unwrap();
        assert!(out.summary.soc_end >= 0.0, "{kind}: SOC end {}", out.summary.soc_end);
    }
}
