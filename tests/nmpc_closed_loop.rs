//! The paper's WLTC test (WLTC 3b, SOC 0.80, dry) with `nmpc` against `series`: the NMPC
//! recovers at least 98 % of series's η_reg with less motor torque variation, no slip
//! violation and no fallback, and the run's energy balance closes (docs/nmpc.md, Results).

use brakeblend::config::{Road, VehicleConfig};
use brakeblend::cycle::Cycle;
use brakeblend::optimizer::NmpcSettings;
use brakeblend::plant::Plant;
use brakeblend::sim::{run_cycle, SimSettings};
use brakeblend::strategy::nmpc::Nmpc;
use brakeblend::strategy::series::Series;
use brakeblend::vehicle_model::VehicleModel;

#[test]
fn wltc_nmpc_recovers_like_series_with_a_smoother_torque() {
    let cfg = VehicleConfig::default();
    let cycle = Cycle::embedded("wltc3b").unwrap();
    let plant = Plant::new(&cfg, Road::Dry).unwrap();
    let sim = SimSettings {
        record: false,
        soc0: 0.8,
        road: Road::Dry,
        ..SimSettings::default()
    };
    let series = run_cycle(&cfg, &cycle, &mut Series::new(&VehicleModel::of(&plant)), &sim).unwrap();
    // The default NMPC has no wall-clock budget: "no fallback" is a property of the
    // algorithm, not of the machine's load.
    let mut nmpc = Nmpc::new(&VehicleModel::of(&plant), NmpcSettings::default()).unwrap();
    let out = run_cycle(&cfg, &cycle, &mut nmpc, &sim).unwrap();
    out.check_energy_balance(0.005).unwrap();
    let (s, n) = (&series.summary, &out.summary);
    assert!(
        n.recovery_rate >= 0.98 * s.recovery_rate,
        "η_reg nmpc {:.4} < 0.98 × series {:.4}",
        n.recovery_rate,
        s.recovery_rate
    );
    assert!(
        n.torque_variation_nm < s.torque_variation_nm,
        "Σ|ΔT_m| nmpc {:.1} ≥ series {:.1}",
        n.torque_variation_nm,
        s.torque_variation_nm
    );
    assert_eq!(n.slip_violation_s, 0.0);
    let c = n.controller.as_ref().expect("nmpc reports its statistics");
    assert_eq!(c.fallbacks, 0, "{c:?}");
    assert!(c.solves > 10_000, "{c:?}");
    assert!(c.max_current_violation_a < 0.5, "{c:?}");
}

/// Prints the tables of docs/nmpc.md §6 (`cargo test --release --test nmpc_closed_loop --
/// --ignored --nocapture`); ignored by default because it runs 13 WLTC cycles and 16 stops.
/// The NMPC runs without a wall-clock budget (the default): on a shared machine a preempted
/// solve would otherwise run out of time and fall back, so the table would measure the load;
/// the solve-time columns still show what each solve took.
#[test]
#[ignore]
fn results_tables() {
    use brakeblend::optimizer::{HessianKind, PredictionScheme, SolverKind, Weights};
    use brakeblend::sim::{run_stop, StopSpec};
    use brakeblend::strategy::parallel::Parallel;
    use brakeblend::strategy::Strategy;
    let num = |v: &serde_json::Value, d: usize| match v.as_f64() {
        Some(x) => format!("{x:.d$}"),
        None => "–".into(),
    };
    let cfg = VehicleConfig::default();
    let cyc = Cycle::embedded("wltc3b").unwrap();
    let plant = Plant::new(&cfg, Road::Dry).unwrap();
    let sim = SimSettings {
        record: false,
        ..SimSettings::default()
    };
    println!("| strategy | η_reg | E_reg kJ | Σ|ΔT_m| N·m | slip viol. s | SOC end | iter. mean | fallbacks | solve p50 µs | p99 µs | max µs | run s |");
    println!("|---|---|---|---|---|---|---|---|---|---|---|---|");
    let mut rows: Vec<(String, Box<dyn Strategy>)> = vec![
        ("series".into(), Box::new(Series::new(&VehicleModel::of(&plant)))),
        ("parallel".into(), Box::new(Parallel::new(&VehicleModel::of(&plant)))),
    ];
    let variants: Vec<(&str, NmpcSettings)> = vec![
        ("nmpc (defaults)", NmpcSettings::default()),
        (
            "nmpc, error_feedback = false",
            NmpcSettings {
                error_feedback: false,
                ..NmpcSettings::default()
            },
        ),
        (
            "nmpc, N = 5",
            NmpcSettings {
                horizon: 5,
                ..NmpcSettings::default()
            },
        ),
        (
            "nmpc, N = 20",
            NmpcSettings {
                horizon: 20,
                ..NmpcSettings::default()
            },
        ),
        (
            "nmpc, w_u = 0.1",
            NmpcSettings {
                weights: Weights {
                    w_u: 0.1,
                    ..Weights::default()
                },
                ..NmpcSettings::default()
            },
        ),
        (
            "nmpc, w_s = 1000",
            NmpcSettings {
                weights: Weights {
                    w_s: 1000.0,
                    ..Weights::default()
                },
                ..NmpcSettings::default()
            },
        ),
        (
            "nmpc, hessian = gauss_newton",
            NmpcSettings {
                hessian: HessianKind::GaussNewton,
                ..NmpcSettings::default()
            },
        ),
        (
            "nmpc, hessian = exact",
            NmpcSettings {
                hessian: HessianKind::Exact,
                ..NmpcSettings::default()
            },
        ),
        (
            "nmpc, solver = panoc",
            NmpcSettings {
                solver: SolverKind::Panoc,
                ..NmpcSettings::default()
            },
        ),
        (
            "nmpc, prediction_scheme = sdirk2",
            NmpcSettings {
                prediction_scheme: PredictionScheme::Sdirk2,
                ..NmpcSettings::default()
            },
        ),
    ];
    for (l, s) in variants {
        rows.push((l.into(), Box::new(Nmpc::new(&VehicleModel::of(&plant), s).unwrap())));
    }
    for (l, s) in rows.iter_mut() {
        let o = run_cycle(&cfg, &cyc, s.as_mut(), &sim).unwrap().summary;
        let c = serde_json::to_value(&o.controller).unwrap();
        let t = serde_json::to_value(o.timing.solve_time_us).unwrap();
        println!(
            "| {l} | {:.2} % | {:.0} | {:.0} | {:.3} | {:.4} | {} | {} | {} | {} | {} | {:.2} |",
            100.0 * o.recovery_rate,
            o.energy_kj.regen_battery,
            o.torque_variation_nm,
            o.slip_violation_s,
            o.soc_end,
            num(&c["iterations_mean"], 2),
            num(&c["fallbacks"], 0),
            num(&t["p50"], 1),
            num(&t["p99"], 1),
            num(&t["max"], 0),
            o.timing.wall_time_s
        );
    }
    println!();
    println!("| road | strategy | η_reg | stop dist. m | MFDD m/s² | min s₁ | slip viol. s | Σ|ΔT_m| N·m | iter. mean | fallbacks | solve p50 µs | p99 µs | max µs |");
    println!("|---|---|---|---|---|---|---|---|---|---|---|---|---|");
    for road in [Road::Dry, Road::Wet, Road::Snow, Road::Ice] {
        let plant = Plant::new(&cfg, road).unwrap();
        let sim = SimSettings {
            record: false,
            road,
            ..SimSettings::default()
        };
        let nmpc =
            |s: NmpcSettings| -> Box<dyn Strategy> { Box::new(Nmpc::new(&VehicleModel::of(&plant), s).unwrap()) };
        let d = NmpcSettings::default;
        let mut v: Vec<(&str, Box<dyn Strategy>)> = vec![
            ("series", Box::new(Series::new(&VehicleModel::of(&plant)))),
            ("nmpc", nmpc(d())),
            (
                "nmpc, gauss_newton",
                nmpc(NmpcSettings {
                    hessian: HessianKind::GaussNewton,
                    ..d()
                }),
            ),
            (
                "nmpc, panoc",
                nmpc(NmpcSettings {
                    solver: SolverKind::Panoc,
                    ..d()
                }),
            ),
            (
                "nmpc, sdirk2",
                nmpc(NmpcSettings {
                    prediction_scheme: PredictionScheme::Sdirk2,
                    ..d()
                }),
            ),
        ];
        for (l, s) in v.iter_mut() {
            let o = run_stop(&cfg, &StopSpec::default(), s.as_mut(), &sim).unwrap().summary;
            let st = o.stop.clone().unwrap();
            let c = serde_json::to_value(&o.controller).unwrap();
            let t = serde_json::to_value(o.timing.solve_time_us).unwrap();
            println!(
                "| {road} | {l} | {:.2} % | {:.2} | {:.2} | {:.3} | {:.3} | {:.0} | {} | {} | {} | {} | {} |",
                100.0 * o.recovery_rate,
                st.stopping_distance_m,
                st.mfdd_mps2,
                o.slip_front_min,
                o.slip_violation_s,
                o.torque_variation_nm,
                num(&c["iterations_mean"], 2),
                num(&c["fallbacks"], 0),
                num(&t["p50"], 0),
                num(&t["p99"], 0),
                num(&t["max"], 0)
            );
        }
    }
}
