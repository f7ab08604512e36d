//! The solver's optimum against an independent, derivative-free search on short horizons
//! (N ≤ 3), and the constraints at the solution (SPEC §5.1).
//!
//! Reference: a dense grid over the box [T_min, 0]^N followed by a compass (pattern) search
//! from the best grid points, step halving down to 1e-7 N·m. It uses only `Ocp::cost`, so it
//! shares the model and the cost with the solver but none of the derivative or solver code.

// Indexed loops mirror the formulas being checked.
#![allow(clippy::needless_range_loop)]

use brakeblend::config::{Road, VehicleConfig};
use brakeblend::optimizer::{
    HessianKind, NmpcSettings, Ocp, OcpParams, PredictionModel, Solver, SolverKind, SolverOptions, Workspace,
};
use brakeblend::plant::Plant;
use brakeblend::vehicle_model::VehicleModel;

fn ocp(road: Road, n: usize) -> Ocp {
    let plant = Plant::new(&VehicleConfig::default(), road).unwrap();
    let s = NmpcSettings::default();
    Ocp {
        model: PredictionModel::new(&VehicleModel::of(&plant)),
        cost: s.cost_config(),
        horizon: n,
        dt_s: s.dt_s,
    }
}

fn params(v: f64, s1: f64, s2: f64, demand: f64, imax: f64, smax: f64, prev: f64) -> OcpParams {
    let r = 0.308;
    let plant = Plant::new(&VehicleConfig::default(), Road::Dry).unwrap();
    let m = PredictionModel::new(&VehicleModel::of(&plant));
    let w1 = v * (1.0 + s1) / r;
    OcpParams {
        x0: [v, w1, v * (1.0 + s2) / r],
        prev_torque_nm: prev,
        demand_nm: demand,
        ocv_v: 387.0,
        charge_limit_a: imax,
        slip_limit: smax,
        correction: [0.0; 3],
        torque_min_nm: m.torque_lower_bound(v, w1, demand),
    }
}

/// Grid of `k` points per axis, then compass search from the best 5 grid points.
fn reference(o: &Ocp, p: &OcpParams, k: usize) -> (f64, Vec<f64>) {
    let n = o.horizon;
    let lo = p.torque_min_nm;
    let mut ws = Workspace::new(n);
    let mut best: Vec<(f64, Vec<f64>)> = Vec::new();
    let total = k.pow(n as u32);
    let mut u = vec![0.0; n];
    for idx in 0..total {
        let mut r = idx;
        for ui in u.iter_mut() {
            *ui = lo * (r % k) as f64 / (k - 1) as f64;
            r /= k;
        }
        let j = o.cost(p, &u, &mut ws);
        best.push((j, u.clone()));
        if best.len() > 64 {
            best.sort_by(|a, b| a.0.total_cmp(&b.0));
            best.truncate(5);
        }
    }
    best.sort_by(|a, b| a.0.total_cmp(&b.0));
    best.truncate(5);
    let mut out = (f64::INFINITY, vec![]);
    for (mut j, mut u) in best {
        let mut step = (-lo / (k - 1) as f64).max(1e-3);
        while step > 1e-7 {
            let mut improved = false;
            for i in 0..n {
                for sgn in [-1.0, 1.0] {
                    let mut t = u.clone();
                    t[i] = (t[i] + sgn * step).clamp(lo, 0.0);
                    let jt = o.cost(p, &t, &mut ws);
                    if jt < j {
                        j = jt;
                        u = t;
                        improved = true;
                    }
                }
            }
            if !improved {
                step *= 0.5;
            }
        }
        if j < out.0 {
            out = (j, u);
        }
    }
    out
}

fn solve(o: &Ocp, p: &OcpParams, hessian: HessianKind) -> (f64, Vec<f64>, String) {
    let n = o.horizon;
    let mut solver = Solver::new(n);
    let mut u = vec![p.torque_min_nm; n];
    let rep = solver.solve(
        o,
        p,
        &mut u,
        &SolverOptions {
            kind: SolverKind::ProjectedNewton,
            hessian,
            max_iterations: 100,
            time_budget_us: 1e7,
            tolerance: 1e-8,
        },
    );
    assert!(rep.status.is_success(), "{rep:?}");
    (rep.cost, u, rep.status.name().to_string())
}

/// Instances that exercise every term: full regen at the box bound, a binding current limit,
/// slip against regen (optimum inside the box), a slip penalty at the limit (wet), the regen
/// fade at low speed, a large torque step from the previous command.
fn cases() -> Vec<(&'static str, Road, OcpParams)> {
    let mut v = vec![
        (
            "bound",
            Road::Dry,
            params(20.0, -0.01, -0.005, 1500.0, 400.0, 0.15, -150.0),
        ),
        (
            "current",
            Road::Dry,
            params(20.0, -0.02, -0.01, 3000.0, 100.0, 0.15, -200.0),
        ),
        (
            "slip_tradeoff",
            Road::Dry,
            params(9.0, -0.12, -0.05, 4660.0, 160.0, 0.15, -280.0),
        ),
        (
            "slip_limit_wet",
            Road::Wet,
            params(12.0, -0.07, -0.03, 3300.0, 300.0, 0.08, -100.0),
        ),
        (
            "slip_penalty_wet",
            Road::Wet,
            params(12.0, -0.075, -0.03, 3900.0, 300.0, 0.08, -150.0),
        ),
        (
            "slip_penalty_dry",
            Road::Dry,
            params(10.0, -0.13, -0.05, 5200.0, 300.0, 0.15, -250.0),
        ),
        ("fade", Road::Dry, params(1.8, -0.02, -0.01, 1500.0, 160.0, 0.15, -40.0)),
        (
            "torque_step",
            Road::Dry,
            params(15.0, -0.01, -0.005, 2000.0, 160.0, 0.15, 0.0),
        ),
    ];
    // Deterministic pseudo-random instances (xorshift).
    let mut x: u64 = 0x2545F4914F6CDD1D;
    let mut rnd = move || {
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        (x >> 11) as f64 / (1u64 << 53) as f64
    };
    for _ in 0..10 {
        let vv = 2.0 + 30.0 * rnd();
        let p = params(
            vv,
            -0.15 * rnd(),
            -0.08 * rnd(),
            5000.0 * rnd() + 200.0,
            30.0 + 300.0 * rnd(),
            0.15,
            -300.0 * rnd(),
        );
        v.push(("random", if rnd() < 0.5 { Road::Dry } else { Road::Wet }, p));
    }
    v
}

#[test]
fn optimum_matches_an_independent_search_on_short_horizons() {
    for (name, road, p) in cases() {
        for n in 1..=3 {
            let o = ocp(road, n);
            let k: usize = [0, 401, 61, 21][n];
            let (j_ref, u_ref) = reference(&o, &p, k);
            for h in [HessianKind::Auto, HessianKind::Exact, HessianKind::GaussNewton] {
                let (j, u, status) = solve(&o, &p, h);
                let tol = 1e-4 * j_ref.abs().max(1.0);
                if std::env::var("NMPC_SHOW").is_ok() && h == HessianKind::Auto {
                    let mut ws = Workspace::new(n);
                    let t = o.terms(&p, &u, &mut ws);
                    println!("{name} N={n}: J {j:.9} ref {j_ref:.9} diff {:.2e} lo {:.1} u {:?} slipv {:.2e} curv {:.3} pen {:.3e} {:.3e}", j - j_ref, p.torque_min_nm, u.iter().map(|x| (x * 100.0).round() / 100.0).collect::<Vec<_>>(), t.max_slip_violation, t.max_current_violation_a, t.slip_penalty, t.current_penalty);
                }
                assert!(
                    (j - j_ref).abs() <= tol,
                    "{name} N={n} {h:?}: J = {j} ({status}, u = {u:?}) vs reference {j_ref} (u = {u_ref:?})"
                );
            }
        }
    }
}

#[test]
fn constraints_hold_at_the_solution_when_the_instance_is_feasible() {
    // Feasible = some input satisfies both limits over the horizon (checked on the
    // reference grid); then the soft limits must hold at the solution up to the penalty's
    // residual (ρ = 1e3, τ = 0.01; docs/nmpc.md): 1 % of s_lim and 0.5 % of I_max. Every case
    // is feasible (their slips start inside s_lim, and a small enough regen torque keeps them
    // there and the current under I_max); the grid must confirm it, so no case goes unchecked
    // (the infeasible instance has its own test below).
    for (name, road, p) in cases() {
        for n in 1..=3 {
            let o = ocp(road, n);
            let mut ws = Workspace::new(n);
            let k: usize = [0, 201, 41, 15][n];
            let mut feasible = false;
            let mut u = vec![0.0; n];
            for idx in 0..k.pow(n as u32) {
                let mut r = idx;
                for ui in u.iter_mut() {
                    *ui = p.torque_min_nm * (r % k) as f64 / (k - 1) as f64;
                    r /= k;
                }
                let t = o.terms(&p, &u, &mut ws);
                if t.max_slip_violation == 0.0 && t.max_current_violation_a == 0.0 {
                    feasible = true;
                    break;
                }
            }
            let (_, u, _) = solve(&o, &p, HessianKind::Auto);
            let t = o.terms(&p, &u, &mut ws);
            assert!(feasible, "{name} N={n}: no input on the grid meets both limits");
            assert!(
                t.max_slip_violation <= 1e-2 * p.slip_limit,
                "{name} N={n}: slip violation {}",
                t.max_slip_violation
            );
            assert!(
                t.max_current_violation_a <= 5e-3 * p.charge_limit_a,
                "{name} N={n}: current violation {} A",
                t.max_current_violation_a
            );
            // The box always holds exactly.
            assert!(u.iter().all(|x| *x >= p.torque_min_nm && *x <= 0.0), "{name}: {u:?}");
        }
    }
}

#[test]
fn infeasible_instance_still_solves_and_reports_its_violation() {
    // Ice with a dry-road demand: friction alone locks the front wheel, no input satisfies the
    // slip limit. The soft constraint keeps the problem solvable; the best is no regen, and the
    // violation is reported.
    let p = params(15.0, -0.2, -0.1, 3000.0, 160.0, 0.3, -50.0);
    let o = ocp(Road::Ice, 3);
    let (_, u, _) = solve(&o, &p, HessianKind::Auto);
    let mut ws = Workspace::new(3);
    let t = o.terms(&p, &u, &mut ws);
    assert!(t.max_slip_violation > 0.1, "{t:?}");
    assert!(u.iter().all(|x| x.abs() < 1e-3), "regen withdrawn: {u:?}");
}
