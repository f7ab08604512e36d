//! End-to-end CLI checks: outputs of `run`/`compare`, and every input error gives a clear
//! message naming the file/line/key and a non-zero exit, never a panic.

use std::path::Path;
use std::process::{Command, Output};

fn bb(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_brakeblend"))
        .args(args)
        .output()
        .expect("binary runs")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Asserts a clean failure: exit code 2, no panic, and every `needle` in the message.
fn fails_with(args: &[&str], needles: &[&str]) {
    let o = bb(args);
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "args {args:?}: {e}");
    assert!(!e.contains("panicked"), "args {args:?} panicked: {e}");
    for n in needles {
        assert!(e.contains(n), "args {args:?}: message lacks `{n}`: {e}");
    }
}

fn write(dir: &Path, name: &str, text: &str) -> String {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p.display().to_string()
}

#[test]
fn bad_vehicle_files_name_the_file_and_key() {
    let d = tempfile::tempdir().unwrap();
    let cases = [
        (
            "neg.toml",
            "[body]\nmass_kg = -1928.0\n",
            vec!["neg.toml", "body.mass_kg"],
        ),
        (
            "nan.toml",
            "[body]\nmass_kg = nan\n",
            vec!["nan.toml", "body.mass_kg", "finite"],
        ),
        (
            "beta.toml",
            "[brakes]\nfront_share = 1.2\n",
            vec!["beta.toml", "brakes.front_share"],
        ),
        (
            "hg.toml",
            "[body]\ncg_height_m = 2.675\n",
            vec!["hg.toml", "body.cg_height_m"],
        ),
        ("key.toml", "[body]\nmass = 1.0\n", vec!["key.toml", "mass"]),
        ("syntax.toml", "[body\n", vec!["syntax.toml"]),
        (
            "table.toml",
            "[battery]\nocv_soc = [0.0, 0.6, 0.5, 1.0]\nocv_cell_v = [3.0, 3.6, 3.7, 4.2]\n",
            vec!["table.toml", "battery.ocv_soc[2]"],
        ),
        ("map.toml", "[motor]\nloss_map_csv = \"nomap.csv\"\n", vec!["nomap.csv"]),
    ];
    for (name, text, needles) in cases {
        let f = write(d.path(), name, text);
        let out = d.path().join("out").display().to_string();
        fails_with(&["run", "--vehicle", &f, "--out", &out], &needles);
    }
    fails_with(
        &["run", "--vehicle", "/nonexistent/car.toml"],
        &["/nonexistent/car.toml"],
    );
}

#[test]
fn bad_cycle_files_name_the_file_and_line() {
    let d = tempfile::tempdir().unwrap();
    let cases = [
        ("nohdr.csv", "0,0\n1,5\n", vec!["nohdr.csv", "line 1"]),
        (
            "cell.csv",
            "time_s,speed_kmh\n0,0\n1,fast\n",
            vec!["cell.csv", "line 3", "speed_kmh"],
        ),
        (
            "back.csv",
            "time_s,speed_kmh\n0,0\n2,5\n1,5\n",
            vec!["back.csv", "line 4"],
        ),
        ("neg.csv", "time_s,speed_kmh\n0,0\n1,-5\n", vec!["neg.csv", "line 3"]),
        ("nan.csv", "time_s,speed_kmh\n0,0\n1,NaN\n", vec!["nan.csv", "line 3"]),
        ("empty.csv", "", vec!["empty.csv"]),
    ];
    for (name, text, needles) in cases {
        let f = write(d.path(), name, text);
        fails_with(
            &["run", "--cycle", &f, "--out", &d.path().join("o").display().to_string()],
            &needles,
        );
    }
    fails_with(&["run", "--cycle", "nosuchcycle"], &["nosuchcycle", "wltc3b"]);
    fails_with(&["run", "--cycle", "/nonexistent/c.csv"], &["/nonexistent/c.csv"]);
}

#[test]
fn bad_loss_map_and_flags_are_clear_errors() {
    let d = tempfile::tempdir().unwrap();
    write(d.path(), "map.csv", "torque_nm\\speed_rpm,0,1000\n-100,1,x\n0,1,2\n");
    let car = write(d.path(), "car.toml", "[motor]\nloss_map_csv = \"map.csv\"\n");
    fails_with(&["run", "--vehicle", &car], &["map.csv", "line 2"]);
    write(d.path(), "empty.csv", "");
    let car = write(d.path(), "car2.toml", "[motor]\nloss_map_csv = \"empty.csv\"\n");
    fails_with(&["run", "--vehicle", &car], &["empty.csv", "empty"]);
    fails_with(&["run", "--soc0", "1.5"], &["SOC"]);
    fails_with(&["run", "--plant-dt", "0.02"], &["plant step"]);
    fails_with(&["run", "--plant-dt", "0.003"], &["multiple"]);
    fails_with(&["stop", "--intensity=-1"], &["intensity"]);
    let o = bb(&["run", "--strategy", "nosuch"]);
    assert_ne!(o.status.code(), Some(0));
    assert!(stderr(&o).contains("nosuch"));
}

/// Issue 10: the impossible cars and demands a hostile user tried (each used to run to
/// garbage with exit 0) are refused, naming the field and its range.
#[test]
fn impossible_cars_and_demands_are_refused_naming_the_field() {
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("o").display().to_string();
    let cars = [
        (
            "[wheels]\nwheel_inertia_kgm2 = 1e-300\n[driveline]\nrotor_inertia_kgm2 = 0.0\n",
            "wheels.wheel_inertia_kgm2",
        ),
        ("[body]\ndrag_coefficient = 1e6\n", "body.drag_coefficient"),
        ("[body]\nmass_kg = 1.0\n", "body.mass_kg"),
        ("[body]\nmass_kg = 1e300\n", "body.mass_kg"),
        ("[motor]\nloss_constant_w = 1e12\n", "motor.loss_constant_w"),
        ("[battery]\ncells_in_series = 4000000000\n", "battery.cells_in_series"),
        ("[wheels]\nwheel_inertia_kgm2 = 15.0\n", "rotating parts"),
        // A loss map that is not there: `vehicle --check` reads it too.
        ("[motor]\nloss_map_csv = \"no_such_map.csv\"\n", "no_such_map.csv"),
    ];
    for (i, (toml, key)) in cars.iter().enumerate() {
        let f = write(d.path(), &format!("car{i}.toml"), toml);
        fails_with(&["run", "--cycle", "us06", "--vehicle", &f, "--out", &out], &[&f, key]);
        // `vehicle --check` shares the validation.
        fails_with(&["vehicle", "--check", &f], &[key]);
    }
    let fast = write(d.path(), "fast.csv", "time_s,speed_kmh\n0,0\n10,1e308\n");
    fails_with(
        &["run", "--cycle", &fast, "--out", &out],
        &["fast.csv", "line 3", "500 km/h"],
    );
    let too_fast = write(d.path(), "too_fast.csv", "time_s,speed_kmh\n0,0\n10,200\n20,0\n");
    fails_with(
        &["run", "--cycle", &too_fast, "--out", &out],
        &["top speed", "motor.max_speed_rpm"],
    );
    fails_with(
        &["stop", "--from-kmh", "300", "--out", &out],
        &["--from-kmh", "top speed"],
    );
}

#[test]
fn a_suite_naming_a_scenario_twice_is_refused() {
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("s");
    fails_with(
        &["suite", "--scenarios", "stop,stop", "--out", out.to_str().unwrap()],
        &["`stop` more than once"],
    );
    assert!(!out.exists());
}

/// `suite --prediction` reaches every NMPC strategy's settings and each summary records the
/// scheme; without it the default one-step model.
#[test]
fn a_suites_prediction_flag_reaches_every_nmpc() {
    let d = tempfile::tempdir().unwrap();
    for (flag, want) in [(None, "linearly_implicit_euler"), (Some("sdirk2"), "sdirk2")] {
        let out = d.path().join(want);
        let mut args = vec![
            "suite",
            "--strategies",
            "series,nmpc,nmpc-bbw",
            "--scenarios",
            "fault-motor",
            "--no-figures",
            "--out",
            out.to_str().unwrap(),
        ];
        if let Some(f) = flag {
            args.extend_from_slice(&["--prediction", f]);
        }
        let o = bb(&args);
        assert!(o.status.success(), "{}", stderr(&o));
        for strategy in ["nmpc", "nmpc-bbw"] {
            let path = out.join("fault-motor").join(strategy).join("summary.json");
            let s: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
            assert_eq!(s["controller"]["prediction_scheme"], want, "{strategy} {flag:?}");
        }
    }
}

#[test]
fn unwritable_output_folder_is_a_clear_error() {
    let d = tempfile::tempdir().unwrap();
    let file = write(d.path(), "plain_file", "x");
    let out = format!("{file}/sub");
    fails_with(&["run", "--cycle", "us06", "--out", &out], &["plain_file"]);
}

#[test]
fn run_writes_summary_and_timeseries_and_refuses_to_overwrite() {
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("r");
    let o = bb(&[
        "run",
        "--cycle",
        "us06",
        "--strategy",
        "series",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    for key in [
        "strategy",
        "cycle",
        "road",
        "duration_s",
        "distance_km",
        "energy_kj",
        "recovery_rate",
        "recovery_rates",
        "soc_start",
        "soc_end",
        "speed_rmse_kmh",
        "speed_max_error_kmh",
        "motor_brake_torque_max_nm",
        "torque_variation_nm",
        "slip_front_min",
        "slip_rear_min",
        "slip_violation_s",
        "energy_balance_rel_error",
        "consumption_wh_per_km",
        "braking_quality",
        "schema_version",
        "provenance",
        "timing",
    ] {
        assert!(summary.get(key).is_some(), "summary.json lacks {key}");
    }
    assert_eq!(summary["schema_version"], 8);
    let prov = &summary["provenance"];
    assert_eq!(prov["vehicle"]["source"], "embedded defaults");
    assert_eq!(prov["ecu_model_matches_vehicle"], true);
    assert_eq!(prov["settings"]["plant_dt_s"], 0.001);
    assert!(prov["inputs"]["command_line"][1] == "run", "{prov}");
    for key in [
        "regen_battery",
        "braking_total",
        "friction_front",
        "friction_rear",
        "motor_braking",
        "aero",
        "rolling",
        "traction_battery",
    ] {
        assert!(summary["energy_kj"].get(key).is_some(), "energy_kj lacks {key}");
    }
    assert_eq!(summary["cycle"], "us06");
    assert!((summary["duration_s"].as_f64().unwrap() - 600.0).abs() < 1e-9);
    let csv = std::fs::read_to_string(out.join("timeseries.csv")).unwrap();
    let header = csv.lines().next().unwrap();
    assert!(header.starts_with("time_s,target_speed_kmh,speed_kmh,"), "{header}");
    // 100 Hz over 600 s: 60 000 rows + header.
    assert_eq!(csv.lines().count(), 60_001);
    // A second run into the same folder is refused without --force.
    fails_with(
        &["run", "--cycle", "us06", "--out", out.to_str().unwrap()],
        &["--force"],
    );
    // --force replaces the result whole: nothing of the old folder survives, nothing is left
    // beside it (lock, staging folder, old copy).
    std::fs::write(out.join("stale.txt"), "from before").unwrap();
    let o = bb(&[
        "run",
        "--cycle",
        "us06",
        "--out",
        out.to_str().unwrap(),
        "--force",
        "--record-hz",
        "10",
    ]);
    assert!(o.status.success());
    assert!(!out.join("stale.txt").exists());
    let beside: Vec<_> = std::fs::read_dir(d.path())
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(beside, vec![std::ffi::OsString::from("r")], "{beside:?}");
    assert_eq!(
        std::fs::read_to_string(out.join("timeseries.csv"))
            .unwrap()
            .lines()
            .count(),
        6_001
    );
}

#[test]
fn compare_writes_table_json_and_a_folder_per_strategy() {
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("c");
    let o = bb(&[
        "compare",
        "--cycle",
        "us06",
        "--strategies",
        "friction,series",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let table = String::from_utf8_lossy(&o.stdout);
    assert!(
        table.contains("| friction |") && table.contains("| series |"),
        "{table}"
    );
    assert!(
        out.join("comparison.md").exists()
            && out.join("friction/summary.json").exists()
            && out.join("series/timeseries.csv").exists()
    );
    let cmp: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("comparison.json")).unwrap()).unwrap();
    assert_eq!(cmp["runs"].as_array().unwrap().len(), 2);
}

#[test]
fn cycles_and_default_vehicle_print() {
    let o = bb(&["cycles"]);
    let t = String::from_utf8_lossy(&o.stdout);
    assert!(
        o.status.success() && t.contains("wltc3b") && t.contains("23.266"),
        "{t}"
    );
    let o = bb(&["vehicle", "--print-default"]);
    let t = String::from_utf8_lossy(&o.stdout);
    assert!(t.contains("mass_kg = 1928.0") && t.contains("# Vehicle mass in kg"));
}

#[test]
fn remaining_failure_classes_of_issue_5() {
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("o").display().to_string();
    // Unreadable file: a folder where a file is expected.
    let folder = d.path().join("folder.csv");
    std::fs::create_dir(&folder).unwrap();
    fails_with(
        &["run", "--cycle", folder.to_str().unwrap(), "--out", &out],
        &["folder.csv"],
    );
    fails_with(
        &["run", "--vehicle", folder.to_str().unwrap(), "--out", &out],
        &["folder.csv"],
    );
    // Duplicated time and a cycle with a header but no rows.
    let dup = write(d.path(), "dup.csv", "time_s,speed_kmh\n0,0\n1,5\n1,6\n");
    fails_with(
        &["run", "--cycle", &dup, "--out", &out],
        &["dup.csv", "line 4", "duplicated time"],
    );
    let zero = write(d.path(), "zero.csv", "time_s,speed_kmh\n");
    fails_with(
        &["run", "--cycle", &zero, "--out", &out],
        &["zero.csv", "at least 2 rows"],
    );
    // Impossible horizons and weights.
    fails_with(
        &["run", "--strategy", "nmpc", "--horizon", "0", "--out", &out],
        &["horizon"],
    );
    fails_with(
        &["run", "--strategy", "nmpc", "--horizon", "10000", "--out", &out],
        &["horizon"],
    );
    fails_with(
        &["run", "--strategy", "nmpc", "--weights", "1,2", "--out", &out],
        &["--weights"],
    );
    fails_with(
        &["run", "--strategy", "nmpc", "--max-iterations", "0", "--out", &out],
        &["nmpc.max_iterations"],
    );
    fails_with(
        &[
            "suite",
            "--strategies",
            "nmpc",
            "--scenarios",
            "stop",
            "--max-iterations",
            "0",
            "--out",
            &out,
        ],
        &["nmpc.max_iterations"],
    );
    // Fault files.
    let bad = write(
        d.path(),
        "bad_fault.toml",
        "[[fault]]\nkind = \"motor_capped\"\nat_s = 1.0\n",
    );
    fails_with(
        &["run", "--fault", &bad, "--out", &out],
        &["bad_fault.toml", "fault[0].cap_nm"],
    );
    let unknown = write(
        d.path(),
        "unknown_fault.toml",
        "[[fault]]\nkind = \"gremlins\"\nat_s = 1.0\n",
    );
    fails_with(
        &["run", "--fault", &unknown, "--out", &out],
        &["unknown_fault.toml", "gremlins"],
    );
    fails_with(&["run", "--scenario", "nope", "--out", &out], &["nope", "stop-mu-jump"]);
}

#[test]
fn fault_file_run_reports_the_fault_section() {
    let d = tempfile::tempdir().unwrap();
    let f = write(
        d.path(),
        "f.toml",
        "[[fault]]\nkind = \"motor_unavailable\"\nat_s = 1.5\n",
    );
    let out = d.path().join("o");
    let o = bb(&[
        "stop",
        "--from-kmh",
        "80",
        "--intensity",
        "0.3",
        "--fault",
        &f,
        "--no-figures",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let fault = &s["faults"][0];
    assert_eq!(fault["kind"], "motor_unavailable");
    assert!(fault["detected_at_s"].as_f64().unwrap() >= 1.5);
    assert!(fault["max_shortfall_nm"].as_f64().unwrap() > 0.0);
}

#[test]
fn solve_example_round_trip_and_bad_problem_files() {
    let d = tempfile::tempdir().unwrap();
    let o = bb(&["solve", "--example"]);
    assert!(o.status.success());
    let p = write(d.path(), "p.json", &String::from_utf8_lossy(&o.stdout));
    let o = bb(&["solve", "--problem", &p]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert!(v.get("cost").is_some(), "{v}");
    let bad = write(d.path(), "bad.json", "{ \"horizon\": ");
    fails_with(&["solve", "--problem", &bad], &["bad.json"]);
    fails_with(&["solve", "--problem", "/nonexistent/p.json"], &["/nonexistent/p.json"]);
}

#[test]
fn a_closed_pipe_is_not_a_panic() {
    use std::process::Stdio;
    let mut child = Command::new(env!("CARGO_BIN_EXE_brakeblend"))
        .args(["vehicle", "--print-default"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    drop(child.stdout.take());
    let o = child.wait_with_output().unwrap();
    assert!(!String::from_utf8_lossy(&o.stderr).contains("panicked"));
}

/// `cli::check_args` (the CLI fuzz target's entry point) goes through the program's own
/// validation without running or writing anything.
#[test]
fn check_args_validates_a_command_line_without_running_it() {
    use brakeblend::cli::check_args;
    let dir = std::env::temp_dir().join(format!("bb-check-args-{}", std::process::id()));
    let out = dir.join("never");
    let o = out.to_str().unwrap();
    check_args(["brakeblend", "run", "--strategy", "nmpc", "--horizon", "5", "--out", o]).unwrap();
    check_args(["brakeblend", "stop", "--from-kmh", "100", "--road", "wet", "--out", o]).unwrap();
    check_args(["brakeblend", "suite", "--scenarios", "stop,stop-wet", "--out", o]).unwrap();
    assert!(!out.exists(), "check_args wrote {}", out.display());
    let err = |args: &[&str]| {
        let mut v = vec!["brakeblend"];
        v.extend_from_slice(args);
        check_args(v).unwrap_err().to_string()
    };
    assert!(err(&["stop", "--from-kmh", "300"]).contains("top speed"));
    assert!(err(&["run", "--weights", "1e308,1,1"]).contains("nmpc.weights.w_u"));
    assert!(err(&["suite", "--scenarios", "stop,stop"]).contains("more than once"));
    assert!(err(&["run", "--plant-dt", "NaN"]).contains("plant"));
    assert!(err(&["bench", "--runs", "0"]).contains("--runs"));
    assert!(err(&["fly"]).contains("fly"));
}

/// `--timeseries-format parquet` writes timeseries.parquet (and no CSV) beside the summary;
/// the adaptive step's tolerance outside (0, 1] m/s is refused naming the value.
#[test]
fn the_parquet_series_and_the_adaptive_step_from_the_command_line() {
    let d = tempfile::tempdir().unwrap();
    let cycle = write(d.path(), "c.csv", "time_s,speed_kmh\n0,0\n10,40\n20,0\n");
    let out = d.path().join("run");
    let o = bb(&[
        "run",
        "--cycle",
        &cycle,
        "--no-figures",
        "--timeseries-format",
        "parquet",
        "--plant-step-tol",
        "1e-4",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let names: Vec<String> = std::fs::read_dir(&out)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert!(names.contains(&"timeseries.parquet".to_string()), "{names:?}");
    assert!(!names.contains(&"timeseries.csv".to_string()), "{names:?}");
    let summary = std::fs::read_to_string(out.join("summary.json")).unwrap();
    assert!(summary.contains("\"plant_step_tolerance_mps\": 0.0001"), "{summary}");
    fails_with(
        &[
            "run",
            "--cycle",
            &cycle,
            "--plant-step-tol",
            "0",
            "--out",
            out.to_str().unwrap(),
        ],
        &["tolerance", "0"],
    );
}

/// `--solve-under-abs` reaches the variants' settings and the summary records it: on the
/// μ-jump `nmpc-actuators` holds under ABS by default (no fallback, docs/nmpc.md §8.2) and
/// solving there falls back; the paper's `nmpc` always solves, and says so.
#[test]
fn solve_under_abs_switches_the_variants_hold_and_is_recorded() {
    let d = tempfile::tempdir().unwrap();
    let summary =
        |strategy: &str, extra: &[&str]| run_summary(d.path(), &["run", "--scenario", "stop-mu-jump"], strategy, extra);
    let held = summary("nmpc-actuators", &[]);
    let solving = summary("nmpc-actuators", &["--solve-under-abs"]);
    assert_eq!(held["controller"]["hold_under_abs"], true);
    assert_eq!(solving["controller"]["hold_under_abs"], false);
    assert_eq!(held["controller"]["fallbacks"], 0, "{}", held["controller"]);
    assert!(
        solving["controller"]["fallbacks"].as_u64().unwrap() > 0,
        "{}",
        solving["controller"]
    );
    let paper = summary("nmpc", &[]);
    assert_eq!(paper["controller"]["hold_under_abs"], false);
}

/// `--error-feedback-gain` reaches the settings and the summary records the gain in force:
/// each strategy's own without the flag (1 for the paper's `nmpc`, 0.3 for the variants),
/// the flag's with it; a gain outside (0, 1] is refused naming the key.
#[test]
fn error_feedback_gain_flag_is_recorded_and_checked() {
    let d = tempfile::tempdir().unwrap();
    let gain = |strategy: &str, extra: &[&str]| {
        run_summary(d.path(), &["stop"], strategy, extra)["controller"]["error_feedback_gain"].clone()
    };
    assert_eq!(gain("nmpc", &[]), 1.0);
    assert_eq!(gain("nmpc-actuators", &[]), 0.3);
    assert_eq!(gain("nmpc", &["--error-feedback-gain", "0.5"]), 0.5);
    let bad = d.path().join("bad");
    fails_with(
        &[
            "stop",
            "--strategy",
            "nmpc",
            "--error-feedback-gain",
            "1.5",
            "--out",
            bad.to_str().unwrap(),
        ],
        &["nmpc.error_feedback_gain", "1.5"],
    );
    assert!(!bad.exists(), "a refused run writes nothing");
}

/// The `summary.json` of `command` (e.g. `["run", "--scenario", "stop"]`) with `--strategy
/// strategy` and `extra` flags, run into a folder of `dir` named for the strategy and the
/// flags' count; the run must succeed.
fn run_summary(dir: &Path, command: &[&str], strategy: &str, extra: &[&str]) -> serde_json::Value {
    let out = dir.join(format!("{strategy}{}", extra.len()));
    let mut args = command.to_vec();
    args.extend_from_slice(&["--strategy", strategy, "--no-figures", "--out", out.to_str().unwrap()]);
    args.extend_from_slice(extra);
    let o = bb(&args);
    assert!(o.status.success(), "{}", stderr(&o));
    serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap()
}
