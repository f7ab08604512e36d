//! NMPC benchmarks (docs/nmpc.md, "Solver choice" and "Results").
//!
//! - `nmpc/solve/*`: one warm-started solve at N = 10 from fixed hard-braking instances,
//!   captured from a closed-loop hard stop (100 km/h, z = 0.8, dry, SOC 0.8) on the plant:
//!   `battery` at 1.0 s after onset (≈ 21 m/s, the charge-current limit binds) and `slip`
//!   at 2.5 s (≈ 9 m/s, slip cost against regen, optimum inside the box);
//!   for both solvers (projected Newton, PANOC);
//! - `nmpc/parts/*`: rollout, adjoint gradient, exact and Gauss-Newton Hessian at N = 10;
//!   rollout, gradient and exact Hessian of the same instance with the `sdirk2` prediction
//!   (`sdirk2_m<M>/*`, M its substeps); the gradient and exact Hessian of `nmpc-actuators`'
//!   and `nmpc-bbw`'s OCPs (`actuators/*`, `bbw/*`, docs/nmpc.md §8.1, §9.2) on each
//!   controller's own instance from the same stop at the same time, at its solution;
//! - `nmpc/wltc3b`: the whole WLTC 3b run with nmpc at 100 Hz (SOC 0.80, dry).
//!
//! After criterion it prints p50/p99/max of 20 000 repeated solves of each instance (criterion
//! reports means and medians only).
//!
//! With `NMPC_PROFILE_INSTANCE=battery|slip` it runs neither: it solves that instance
//! warm-started 5000 times (default settings; the prediction `NMPC_PROFILE_PREDICTION`,
//! `linearly_implicit_euler` by default or `sdirk2`) inside `profile_solves`, for an
//! instruction-count profile under callgrind (`scripts/profile_nmpc.sh`).

use brakeblend::config::{Road, VehicleConfig};
use brakeblend::cycle::Cycle;
use brakeblend::optimizer::actuator_ocp::{ActuatorOcp, ActuatorWorkspace};
use brakeblend::optimizer::bbw_ocp::{BbwOcp, BbwWorkspace};
use brakeblend::optimizer::solver::BoxProblem;
use brakeblend::optimizer::{
    HessianKind, NmpcSettings, Ocp, OcpParams, PredictionScheme, Solver, SolverKind, SolverOptions, Workspace,
};
use brakeblend::plant::{ActuatorCommand, Plant};
use brakeblend::sim::{run_cycle, SimSettings};
use brakeblend::strategy::nmpc::Nmpc;
use brakeblend::strategy::nmpc_actuators::NmpcActuators;
use brakeblend::strategy::nmpc_bbw::NmpcBbw;
use brakeblend::strategy::Strategy;
use brakeblend::vehicle_model::VehicleModel;
use criterion::{black_box, criterion_group, Criterion};
use std::time::{Duration, Instant};

/// The settings of the benchmarked instances: an unlimited time budget (deterministic).
fn settings() -> NmpcSettings {
    NmpcSettings {
        time_budget_us: None,
        max_iterations: 1000,
        ..NmpcSettings::default()
    }
}

/// Runs the closed-loop hard stop (100 km/h, z = 0.8, dry) with controller `c` on the plant
/// up to its command at `t_after_s`.
fn drive_stop(plant: &Plant, c: &mut dyn Strategy, t_after_s: f64) {
    let mut s = plant.rolling_state(100.0 / 3.6, 0.8);
    let full = 0.8 * plant.body.mass_kg * 9.81 * plant.tire_radius_m;
    let steps = (t_after_s / 0.01).round() as usize;
    for k in 0..=steps {
        let demand = full * (k as f64 * 0.01 / 0.3).min(1.0);
        let inp = plant.measure(&s, 0.01, demand);
        let cmd = c.command(&inp);
        if k == steps {
            break;
        }
        let a = ActuatorCommand {
            motor_torque_nm: cmd.motor_torque_nm,
            friction_front_nm: cmd.friction_front_nm,
            friction_rear_nm: None,
        };
        for _ in 0..10 {
            plant.step(&mut s, &a, 0.001);
        }
    }
}

/// The paper's controller's OCP and the instance (params, warm start) it solved at
/// `t_after_s` of the stop.
fn instance(t_after_s: f64) -> (Ocp, OcpParams, Vec<f64>) {
    let plant = Plant::new(&VehicleConfig::default(), Road::Dry).unwrap();
    let mut c = Nmpc::new(&VehicleModel::of(&plant), settings()).unwrap();
    drive_stop(&plant, &mut c, t_after_s);
    let (p, guess) = c.last_instance().expect("a solve happened");
    (c.ocp().clone(), *p, guess.to_vec())
}

/// Benchmarks the gradient and exact Hessian of `ocp` for `p` at its solution from the box's
/// upper bound (the plan a solve ends on, where the exact Hessian is asked for).
fn bench_variant_parts<P: BoxProblem>(
    g: &mut criterion::BenchmarkGroup<'_, criterion::measurement::WallTime>,
    name: &str,
    ocp: &P,
    p: &P::Params,
    ws: P::Workspace,
) {
    let nd = ocp.dim();
    let (mut lo, mut hi) = (vec![0.0; nd], vec![0.0; nd]);
    ocp.bounds(p, &mut lo, &mut hi);
    let mut u = hi.clone();
    let mut solver = Solver::with_workspace(nd, ws);
    let report = solver.solve(ocp, p, &mut u, &options(SolverKind::ProjectedNewton));
    assert!(report.status.is_success(), "{name}: {report:?}");
    let ws = &mut solver.ws;
    let mut grad = vec![0.0; nd];
    let mut hess = vec![0.0; nd * nd];
    g.bench_function(format!("{name}/adjoint_gradient"), |b| {
        b.iter(|| black_box(ocp.gradient(p, &u, ws, &mut grad)))
    });
    ocp.gradient(p, &u, ws, &mut grad);
    g.bench_function(format!("{name}/exact_hessian"), |b| {
        b.iter(|| ocp.exact_hessian(p, &u, ws, black_box(&mut hess)))
    });
}

fn options(kind: SolverKind) -> SolverOptions {
    let d = NmpcSettings::default();
    SolverOptions {
        kind,
        hessian: d.hessian,
        max_iterations: d.max_iterations,
        time_budget_us: d.time_budget_us.unwrap_or(f64::INFINITY),
        tolerance: d.tolerance,
    }
}

fn bench_solves(c: &mut Criterion) {
    let mut g = c.benchmark_group("nmpc/solve");
    g.measurement_time(Duration::from_secs(3))
        .warm_up_time(Duration::from_millis(500));
    for (name, t) in [("battery", 1.0), ("slip", 2.5)] {
        let (ocp, p, warm) = instance(t);
        for kind in [SolverKind::ProjectedNewton, SolverKind::Panoc] {
            let mut solver = Solver::new(ocp.horizon);
            let mut u = warm.clone();
            let opts = options(kind);
            g.bench_function(format!("{name}/{}", kind.name()), |b| {
                b.iter(|| {
                    u.copy_from_slice(&warm);
                    black_box(solver.solve(&ocp, &p, &mut u, &opts))
                })
            });
        }
    }
    g.finish();
}

fn bench_parts(c: &mut Criterion) {
    let (ocp, p, warm) = instance(2.5);
    let n = ocp.horizon;
    let mut ws = Workspace::new(n);
    let mut grad = vec![0.0; n];
    let mut hess = vec![0.0; n * n];
    let mut g = c.benchmark_group("nmpc/parts");
    g.measurement_time(Duration::from_secs(2))
        .warm_up_time(Duration::from_millis(300));
    g.bench_function("cost_rollout", |b| b.iter(|| black_box(ocp.cost(&p, &warm, &mut ws))));
    g.bench_function("adjoint_gradient", |b| {
        b.iter(|| black_box(ocp.gradient(&p, &warm, &mut ws, &mut grad)))
    });
    ocp.gradient(&p, &warm, &mut ws, &mut grad);
    g.bench_function("exact_hessian", |b| {
        b.iter(|| ocp.exact_hessian(&p, &warm, &mut ws, black_box(&mut hess)))
    });
    g.bench_function("gauss_newton_hessian", |b| {
        b.iter(|| ocp.gauss_newton(&p, &warm, &mut ws, black_box(&mut hess)))
    });
    // The same instance and plan on the accurate prediction (docs/nmpc.md §1.2, §6.4), at
    // the instance's speed's substeps.
    let mut accurate = ocp.clone();
    accurate.model.integration.scheme = PredictionScheme::Sdirk2;
    g.bench_function(format!("sdirk2_m{}/cost_rollout", accurate.substeps(&p)), |b| {
        b.iter(|| black_box(accurate.cost(&p, &warm, &mut ws)))
    });
    g.bench_function(format!("sdirk2_m{}/adjoint_gradient", accurate.substeps(&p)), |b| {
        b.iter(|| black_box(accurate.gradient(&p, &warm, &mut ws, &mut grad)))
    });
    accurate.gradient(&p, &warm, &mut ws, &mut grad);
    g.bench_function(format!("sdirk2_m{}/exact_hessian", accurate.substeps(&p)), |b| {
        b.iter(|| accurate.exact_hessian(&p, &warm, &mut ws, black_box(&mut hess)))
    });
    let plant = Plant::new(&VehicleConfig::default(), Road::Dry).unwrap();
    let model = VehicleModel::of(&plant);
    let mut act = NmpcActuators::new(&model, settings()).unwrap();
    drive_stop(&plant, &mut act, 2.5);
    let ap = *act.last_instance().expect("a solve happened");
    let aocp: &ActuatorOcp = act.ocp();
    bench_variant_parts(&mut g, "actuators", aocp, &ap, ActuatorWorkspace::new(n));
    let mut bbw = NmpcBbw::new(&model, settings()).unwrap();
    drive_stop(&plant, &mut bbw, 2.5);
    let bp = *bbw.last_instance().expect("a solve happened");
    let bocp: &BbwOcp = bbw.ocp();
    bench_variant_parts(&mut g, "bbw", bocp, &bp, BbwWorkspace::new(n));
    g.finish();
}

fn bench_wltc(c: &mut Criterion) {
    let cfg = VehicleConfig::default();
    let plant = Plant::new(&cfg, Road::Dry).unwrap();
    let cycle = Cycle::embedded("wltc3b").unwrap();
    let sim = SimSettings {
        record: false,
        ..SimSettings::default()
    };
    let mut g = c.benchmark_group("nmpc");
    g.sample_size(10).measurement_time(Duration::from_secs(15));
    g.bench_function("wltc3b", |b| {
        b.iter(|| {
            let mut s = Nmpc::new(&VehicleModel::of(&plant), NmpcSettings::default()).unwrap();
            black_box(run_cycle(&cfg, &cycle, &mut s, &sim).unwrap().summary.recovery_rate)
        })
    });
    g.finish();
}

/// p50/p99/max of repeated solves (criterion gives no tail quantiles).
fn tails() {
    println!("\nRepeated warm-started solves, N = 10 (20 000 each):");
    println!(
        "{:<28} {:>9} {:>9} {:>9} {:>6} {:>10}",
        "instance/solver", "p50 µs", "p99 µs", "max µs", "iters", "status"
    );
    for (name, t) in [("battery", 1.0), ("slip", 2.5)] {
        let (ocp, p, warm) = instance(t);
        for kind in [SolverKind::ProjectedNewton, SolverKind::Panoc] {
            for hessian in [HessianKind::Auto, HessianKind::Exact, HessianKind::GaussNewton] {
                if kind == SolverKind::Panoc && hessian != HessianKind::Auto {
                    continue;
                }
                let mut solver = Solver::new(ocp.horizon);
                let mut u = warm.clone();
                let opts = SolverOptions {
                    hessian,
                    ..options(kind)
                };
                let mut times = Vec::with_capacity(20_000);
                let mut last = None;
                for _ in 0..20_000 {
                    u.copy_from_slice(&warm);
                    let t0 = Instant::now();
                    let r = solver.solve(&ocp, &p, &mut u, &opts);
                    times.push(t0.elapsed().as_secs_f64() * 1e6);
                    last = Some(r);
                }
                times.sort_by(|a, b| a.total_cmp(b));
                let q = |f: f64| times[((times.len() - 1) as f64 * f).round() as usize];
                let r = last.unwrap();
                let label = if kind == SolverKind::Panoc {
                    format!("{name}/panoc")
                } else {
                    format!("{name}/newton_{}", hessian.name())
                };
                println!(
                    "{label:<28} {:>9.1} {:>9.1} {:>9.1} {:>6} {:>10}  J = {:.9}",
                    q(0.5),
                    q(0.99),
                    times[times.len() - 1],
                    r.iterations,
                    r.status.name(),
                    r.cost
                );
            }
        }
    }
}

criterion_group!(benches, bench_solves, bench_parts, bench_wltc);

/// The profiled loop: `scripts/profile_nmpc.sh` collects inside this function only.
#[inline(never)]
fn profile_solves(ocp: &Ocp, p: &OcpParams, warm: &[f64], opts: &SolverOptions, n: usize) -> usize {
    let mut solver = Solver::new(ocp.horizon);
    let mut u = warm.to_vec();
    let mut iterations = 0;
    for _ in 0..n {
        u.copy_from_slice(warm);
        iterations += solver.solve(ocp, p, &mut u, opts).iterations;
    }
    iterations
}

fn main() {
    if let Ok(name) = std::env::var("NMPC_PROFILE_INSTANCE") {
        let t = match name.as_str() {
            "battery" => 1.0,
            "slip" => 2.5,
            other => panic!("NMPC_PROFILE_INSTANCE={other}: battery or slip"),
        };
        let (mut ocp, p, warm) = instance(t);
        let schemes = [PredictionScheme::LinearlyImplicitEuler, PredictionScheme::Sdirk2];
        let scheme = match std::env::var("NMPC_PROFILE_PREDICTION") {
            Err(_) => PredictionScheme::default(),
            Ok(v) => *schemes
                .iter()
                .find(|s| s.name() == v)
                .unwrap_or_else(|| panic!("NMPC_PROFILE_PREDICTION={v}: linearly_implicit_euler or sdirk2")),
        };
        ocp.model.integration.scheme = scheme;
        let n = 5000;
        let it = profile_solves(&ocp, &p, &warm, &options(SolverKind::ProjectedNewton), n);
        println!(
            "{name}, {}, {} substeps: {n} warm-started solves, {:.2} iterations each",
            scheme.name(),
            ocp.substeps(&p),
            it as f64 / n as f64
        );
        return;
    }
    benches();
    Criterion::default().configure_from_args().final_summary();
    if std::env::args().all(|a| a != "--list") {
        tails();
    }
}
