//! `optimizer::problem_file`: the example solves, outputs are consistent, bad files name the
//! file and the field.

use brakeblend::optimizer::problem_file::{evaluate_str, example_json, solve_file, solve_str};
use serde_json::Value;

/// The solution as summary readers see it (its JSON).
fn solve(text: &str) -> Value {
    serde_json::to_value(solve_str(text, "problem.json").unwrap()).unwrap()
}

fn err(text: &str) -> String {
    solve_str(text, "problem.json").unwrap_err().to_string()
}

fn with(mut v: Value, path: &[&str], x: Value) -> String {
    let mut cur = &mut v;
    for p in &path[..path.len() - 1] {
        cur = cur.get_mut(*p).unwrap();
    }
    cur[path[path.len() - 1]] = x;
    v.to_string()
}

#[test]
fn example_solves_and_the_output_is_consistent() {
    let out = solve(&example_json());
    assert_eq!(out["status"], "converged", "{out:#}");
    let n = out["horizon"].as_u64().unwrap() as usize;
    let t: Vec<f64> = serde_json::from_value(out["motor_torque_nm"].clone()).unwrap();
    assert_eq!(t.len(), n);
    let lo = out["bounds"]["motor_torque_min_nm"].as_f64().unwrap();
    assert!(t.iter().all(|x| *x >= lo - 1e-12 && *x <= 0.0));
    for key in ["v_mps", "omega_front_radps", "omega_rear_radps", "slip_front", "time_s"] {
        assert_eq!(out["predicted"][key].as_array().unwrap().len(), n + 1, "{key}");
    }
    for key in ["battery_current_a", "regen_power_w"] {
        assert_eq!(out["predicted"][key].as_array().unwrap().len(), n, "{key}");
    }
    // The example's 150 A limit binds: charge current (negative) at or under it, up to the
    // soft limit's residual (0.5 % at the default penalty).
    let i: Vec<f64> = serde_json::from_value(out["predicted"]["battery_current_a"].clone()).unwrap();
    assert!(i.iter().all(|x| *x >= -150.0 * 1.005), "{i:?}");
    assert!(i.iter().any(|x| *x < -149.0), "the limit should bind: {i:?}");
    let c = &out["cost"];
    let sum = [
        "torque_variation",
        "slip",
        "regen_power",
        "slip_penalty",
        "current_penalty",
    ]
    .iter()
    .map(|k| c[*k].as_f64().unwrap())
    .sum::<f64>();
    assert!((sum - c["total"].as_f64().unwrap()).abs() < 1e-9);
    // Friction is eq. 11 with the planned torques.
    let f: Vec<f64> = serde_json::from_value(out["friction_front_nm"].clone()).unwrap();
    for (fi, ti) in f.iter().zip(&t) {
        assert!((fi - 0.7 * (3000.0 + ti * 8.28 / 0.97)).abs() < 1e-9);
    }
    assert_eq!(out["prediction_scheme"], "linearly_implicit_euler");
    assert_eq!(out["substeps"], 1);
    // With sdirk2 at 16.7 m/s: M = ⌈25/16.7⌉ = 2 (docs/nmpc.md §1.2), and it still converges.
    let v: Value = serde_json::from_str(&example_json()).unwrap();
    let sd = solve(&with(v, &["solver", "prediction_scheme"], "sdirk2".into()));
    assert_eq!(sd["status"], "converged", "{sd:#}");
    assert_eq!(sd["prediction_scheme"], "sdirk2");
    assert_eq!(sd["substeps"], 2);
}

#[test]
fn file_on_disk_and_relative_vehicle_path() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("car.toml"), "[motor]\nregen_peak_torque_nm = 50.0\n").unwrap();
    let v: Value = serde_json::from_str(&example_json()).unwrap();
    let text = with(v, &["vehicle"], "car.toml".into());
    let path = dir.path().join("p.json");
    std::fs::write(&path, text).unwrap();
    let out = solve_file(&path).unwrap();
    assert!(
        (out.bounds.motor_torque_min_nm + 50.0).abs() < 1e-12,
        "{:?}",
        out.bounds
    );
    let e = solve_file(&dir.path().join("missing.json")).unwrap_err().to_string();
    assert!(e.contains("missing.json"), "{e}");
}

#[test]
fn bad_files_name_the_file_and_the_field() {
    let v: Value = serde_json::from_str(&example_json()).unwrap();
    let e = err("{ \"state\": ");
    assert!(e.contains("problem.json") && e.contains("line 1"), "{e}");
    let e = err(&with(v.clone(), &["horizon"], 0.into()));
    assert!(e.contains("problem.json") && e.contains("`horizon`"), "{e}");
    let e = err(&with(v.clone(), &["horizon"], 10000.into()));
    assert!(e.contains("`horizon`"), "{e}");
    let e = err(&with(v.clone(), &["dt_s"], 0.5.into()));
    assert!(e.contains("`dt_s`"), "{e}");
    let e = err(&with(v.clone(), &["soc"], 1.5.into()));
    assert!(e.contains("`soc`"), "{e}");
    let e = err(&with(v.clone(), &["state", "v_mps"], (-1.0).into()));
    assert!(e.contains("`state.v_mps`"), "{e}");
    let e = err(&with(v.clone(), &["weights", "w_u"], (-1.0).into()));
    assert!(e.contains("`weights.w_u`"), "{e}");
    let e = err(&with(v.clone(), &["solver", "max_iterations"], 0.into()));
    assert!(e.contains("`max_iterations`"), "{e}");
    let e = err(&with(v.clone(), &["solver", "max_substeps"], 0.into()));
    assert!(e.contains("`max_substeps`"), "{e}");
    let e = err(&with(v.clone(), &["solver", "substep_speed_mps"], (-1.0).into()));
    assert!(e.contains("`substep_speed_mps`"), "{e}");
    let e = err(&with(v.clone(), &["solver", "prediction_scheme"], "rk4".into()));
    assert!(e.contains("rk4"), "{e}");
    let e = err(&with(v.clone(), &["initial_guess_nm"], serde_json::json!([1.0, 2.0])));
    assert!(e.contains("`initial_guess_nm`") && e.contains("horizon"), "{e}");
    let e = err(&with(v.clone(), &["demand"], 5.into()));
    assert!(e.contains("unknown field `demand`"), "{e}");
    let e = err(&with(v.clone(), &["road"], "mud".into()));
    assert!(e.contains("mud"), "{e}");
    let e = err(&with(v.clone(), &["vehicle"], "nope.toml".into()));
    assert!(e.contains("nope.toml"), "{e}");
    let e = err(&with(v, &["demand_nm"], "lots".into()));
    assert!(e.contains("problem.json") && e.contains("line"), "{e}");
}

/// A problem with every cost parameter at its bound (and the state and demand at theirs)
/// still gives finite numbers: the bounds of `NmpcSettings::validate_in` do what they say
/// (issue 10: weights of 1e308 used to end every solve `not_finite`, with exit 0).
#[test]
fn a_solve_with_every_cost_parameter_at_its_bound_stays_finite() {
    use brakeblend::optimizer::settings::{MAX_PENALTY, MAX_WEIGHT};
    let mut p: serde_json::Value = serde_json::from_str(&example_json()).unwrap();
    for w in ["w_u", "w_s", "w_p"] {
        p["weights"][w] = MAX_WEIGHT.into();
    }
    p["solver"]["slip_penalty"] = MAX_PENALTY.into();
    p["solver"]["current_penalty"] = MAX_PENALTY.into();
    p["solver"]["smoothing_nm"] = 1e-6.into();
    p["solver"]["penalty_smoothing"] = 1e-9.into();
    p["state"]["v_mps"] = 100.0.into();
    p["state"]["omega_front_radps"] = 100.0.into();
    p["state"]["omega_rear_radps"] = 400.0.into();
    p["demand_nm"] = 100_000.0.into();
    let sol = solve_str(&p.to_string(), "extreme.json").unwrap();
    assert_ne!(sol.status, "not_finite", "{sol:?}");
    assert!(sol
        .motor_torque_nm
        .iter()
        .chain(&sol.friction_front_nm)
        .all(|x| x.is_finite()));
    assert!(sol.projected_gradient.is_finite(), "{sol:?}");
    // One past a bound is refused, naming the key and the file.
    p["weights"]["w_u"] = 1e308.into();
    let e = solve_str(&p.to_string(), "extreme.json").unwrap_err().to_string();
    assert!(e.contains("extreme.json") && e.contains("`weights.w_u`"), "{e}");
}

/// `solve --evaluate` (benches/peers/ checks IPOPT's plan with it): at the solver's own plan
/// it reports the solver's cost and prediction, with no iterations; at a worse plan a higher
/// cost; a plan outside the box, or none, is refused and names the key.
#[test]
fn evaluating_a_plan_gives_its_cost_without_solving() {
    let ex: Value = serde_json::from_str(&example_json()).unwrap();
    let solved = solve(&example_json());
    let plan = solved["motor_torque_nm"].clone();
    let at_opt: Value = serde_json::to_value(
        evaluate_str(&with(ex.clone(), &["initial_guess_nm"], plan.clone()), "problem.json").unwrap(),
    )
    .unwrap();
    assert_eq!(at_opt["status"], "evaluated");
    assert_eq!(at_opt["iterations"], 0);
    assert_eq!(at_opt["motor_torque_nm"], plan, "the plan is left as given");
    let (j_opt, j_solved) = (
        at_opt["cost"]["total"].as_f64().unwrap(),
        solved["cost"]["total"].as_f64().unwrap(),
    );
    assert!(
        (j_opt - j_solved).abs() <= 1e-12 * j_solved.abs(),
        "{j_opt} vs {j_solved}"
    );
    assert_eq!(at_opt["predicted"], solved["predicted"]);
    // The optimum's optimality measure is the solver's (small); a plan moved off it is worse.
    assert!(at_opt["projected_gradient"].as_f64().unwrap() < 1e-5, "{at_opt:#}");
    let lo = solved["bounds"]["motor_torque_min_nm"].as_f64().unwrap();
    let moved: Vec<f64> = plan
        .as_array()
        .unwrap()
        .iter()
        .map(|t| 0.5 * t.as_f64().unwrap())
        .collect();
    let worse = evaluate_str(
        &with(ex.clone(), &["initial_guess_nm"], serde_json::json!(moved)),
        "p.json",
    )
    .unwrap();
    assert!(worse.cost.total > j_opt + 1e-6, "{} vs {j_opt}", worse.cost.total);
    assert!(worse.projected_gradient > 1e-3);
    // Outside the box, or no plan: an error naming the key, not a silently clipped plan.
    let mut outside = moved.clone();
    outside[3] = lo - 1.0;
    let e = evaluate_str(
        &with(ex.clone(), &["initial_guess_nm"], serde_json::json!(outside)),
        "p.json",
    )
    .unwrap_err()
    .to_string();
    assert!(
        e.contains("p.json") && e.contains("initial_guess_nm[3]") && e.contains("outside the box"),
        "{e}"
    );
    let mut bare = ex.clone();
    bare.as_object_mut().unwrap().remove("initial_guess_nm");
    let e = evaluate_str(&bare.to_string(), "p.json").unwrap_err().to_string();
    assert!(e.contains("initial_guess_nm"), "{e}");
}
