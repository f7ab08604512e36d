//! Determinism (issue 5): identical inputs give a byte-identical `summary.json` apart from the
//! wall-clock section (`timing`: `wall_time_s`, `solve_time_us`), across runs and across the
//! thread counts of `suite`; a golden test pins the WLTC 3b totals of each strategy so
//! that a change in physics shows up as a failing test with a clear diff.

use brakeblend::config::VehicleConfig;
use brakeblend::cycle::Cycle;
use brakeblend::sim::{run_cycle, SimSettings};
use brakeblend::strategy::{StrategyKind, StrategySpec};
use brakeblend::vehicle_model::VehicleModel;
use std::path::Path;
use std::process::Command;

fn bb(args: &[&str]) {
    let o = Command::new(env!("CARGO_BIN_EXE_brakeblend"))
        .args(args)
        .output()
        .unwrap();
    assert!(o.status.success(), "{args:?}: {}", String::from_utf8_lossy(&o.stderr));
}

/// summary.json with the wall-clock section removed, re-serialised; the recorded command
/// line is checked to name the output folder the file is in (the two runs differ in `--out`
/// only) and removed too.
fn without_wall_clock(path: &Path) -> String {
    let text = std::fs::read_to_string(path).unwrap();
    let mut v: serde_json::Value = serde_json::from_str(&text).unwrap();
    let o = v.as_object_mut().unwrap();
    // Everything that is not deterministic lives in one section.
    assert!(o.remove("timing").is_some(), "summary.json has a timing section");
    let inputs = o["provenance"]["inputs"].as_object_mut().unwrap();
    let cmd = inputs.remove("command_line").unwrap();
    let out = path.parent().unwrap().to_str().unwrap();
    let named = |a: &serde_json::Value| a.as_str().is_some_and(|a| a.len() > 1 && out.starts_with(a));
    assert!(cmd.as_array().unwrap().iter().any(named), "{cmd}");
    serde_json::to_string_pretty(&v).unwrap()
}

#[test]
fn the_same_run_twice_gives_the_same_summary() {
    let d = tempfile::tempdir().unwrap();
    for kind in ["series", "parallel"] {
        let a = d.path().join(format!("{kind}-a"));
        let b = d.path().join(format!("{kind}-b"));
        for dir in [&a, &b] {
            bb(&[
                "run",
                "--cycle",
                "us06",
                "--strategy",
                kind,
                "--no-figures",
                "--record-hz",
                "10",
                "--out",
                dir.to_str().unwrap(),
            ]);
        }
        assert_eq!(
            without_wall_clock(&a.join("summary.json")),
            without_wall_clock(&b.join("summary.json"))
        );
        assert_eq!(
            std::fs::read(a.join("timeseries.csv")).unwrap(),
            std::fs::read(b.join("timeseries.csv")).unwrap()
        );
    }
}

/// Issue 10: with the default (no wall-clock) NMPC budget the results do not depend on the
/// thread count or on the machine's load: the two suites run while two busy threads load
/// every core of a 2-core machine.
#[test]
fn suite_results_do_not_depend_on_the_thread_count() {
    let d = tempfile::tempdir().unwrap();
    let one = d.path().join("one");
    let two = d.path().join("two");
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let load: Vec<_> = (0..2)
        .map(|_| {
            let stop = stop.clone();
            std::thread::spawn(move || {
                let mut x = 1.0_f64;
                while !stop.load(std::sync::atomic::Ordering::Relaxed) {
                    x = (x * 1.000_000_1).sin() + 1.0;
                }
                x
            })
        })
        .collect();
    for (dir, threads) in [(&one, "1"), (&two, "2")] {
        bb(&[
            "suite",
            "--scenarios",
            "stop,stop-mu-jump,fault-motor,fault-wheel-noise",
            "--strategies",
            "friction,series,nmpc",
            "--threads",
            threads,
            "--no-figures",
            "--out",
            dir.to_str().unwrap(),
        ]);
    }
    stop.store(true, std::sync::atomic::Ordering::Relaxed);
    for l in load {
        l.join().unwrap();
    }
    assert_eq!(
        std::fs::read_to_string(one.join("suite.csv")).unwrap(),
        std::fs::read_to_string(two.join("suite.csv")).unwrap()
    );
    for sc in ["stop", "stop-mu-jump", "fault-motor", "fault-wheel-noise"] {
        for k in ["friction", "series", "nmpc"] {
            let rel = format!("{sc}/{k}/summary.json");
            assert_eq!(
                without_wall_clock(&one.join(&rel)),
                without_wall_clock(&two.join(&rel)),
                "{rel}"
            );
        }
    }
}

/// Golden WLTC 3b totals of every strategy (paper's test: SOC 0.80, dry, default car, 1 ms plant step),
/// from `brakeblend run --strategy NAME`. Relative tolerance 1e-9: the physics is
/// deterministic; only a change of model, parameters or integration moves these.
#[test]
fn golden_wltc3b_totals_of_each_strategy() {
    // (strategy, E_reg kJ, E_brk kJ, E_friction_front kJ, E_motor_braking kJ, SOC end, Σ|ΔT_m| N·m, distance km)
    let golden = [
        (
            StrategyKind::Friction,
            0.0,
            4503.413865874849,
            3149.9727247170745,
            0.0,
            0.7356579084999657,
            0.0,
            23.266260039176192,
        ),
        (
            StrategyKind::Parallel,
            1830.2033797765707,
            4492.249685155101,
            1566.4478183975166,
            2250.9532741600406,
            0.7444283738483343,
            4218.09491199589,
            23.267030453195453,
        ),
        (
            StrategyKind::Series,
            3934.3557000548635,
            4478.370763249913,
            2.4084706751490303,
            4474.924989227304,
            0.7528806735947284,
            7664.958150399176,
            23.266348465687805,
        ),
        (
            StrategyKind::Nmpc,
            3934.352366980066,
            4478.370778944326,
            2.4111978554553724,
            4474.92110004996,
            0.7528806601182889,
            7662.427206552408,
            23.266348462371866,
        ),
    ];
    let car = VehicleConfig::default();
    let cycle = Cycle::embedded("wltc3b").unwrap();
    let settings = SimSettings {
        record: false,
        ..SimSettings::default()
    };
    let close = |name: &str, got: f64, want: f64| {
        assert!(
            (got - want).abs() <= 1e-9 * want.abs().max(1.0),
            "{name}: got {got:?}, golden {want:?}"
        );
    };
    for (kind, e_reg, e_brk, e_ff, e_m, soc, dt, km) in golden {
        // The default NMPC has no wall-clock budget: the golden figures are the algorithm's.
        let spec = StrategySpec::new(kind);
        let mut s = spec.build(&VehicleModel::new(&car, settings.road).unwrap()).unwrap();
        let out = run_cycle(&car, &cycle, s.as_mut(), &settings).unwrap().summary;
        let n = kind.name();
        close(&format!("{n} E_reg"), out.energy_kj.regen_battery, e_reg);
        close(&format!("{n} E_brk"), out.energy_kj.braking_total, e_brk);
        close(&format!("{n} E_friction_front"), out.energy_kj.friction_front, e_ff);
        close(&format!("{n} E_motor_braking"), out.energy_kj.motor_braking, e_m);
        close(&format!("{n} SOC end"), out.soc_end, soc);
        close(&format!("{n} torque variation"), out.torque_variation_nm, dt);
        close(&format!("{n} distance"), out.distance_km, km);
    }
}
