use brakeblend::config::{Road, VehicleConfig};
use brakeblend::optimizer::*;
use brakeblend::plant::Plant;

#[test]
fn tiny_box() {
    let plant = Plant::new(&VehicleConfig::default(), Road::Dry).unwrap();
    let s = NmpcSettings {
        weights: Weights {
            w_u: 0.1,
            ..Weights::default()
        },
        ..NmpcSettings::default()
    };
    let ocp = Ocp {
        model: PredictionModel::new(&plant),
        cost: s.cost_config(),
        horizon: 10,
        dt_s: 0.01,
    };
    let p = OcpParams {
        x0: [8.14706017517243, 26.453411794000772, 26.451841967951555],
        prev_torque_nm: 0.30136525124687946,
        demand_nm: 0.6042557079267037,
        ocv_v: 386.8354674092558,
        charge_limit_a: 163.6453259074426,
        slip_limit: 0.1425,
        correction: [0.0, 0.0, 0.0],
        torque_min_nm: -0.07078841022812833,
    };
    let mut u = vec![p.torque_min_nm; 10];
    let mut solver = Solver::new(10);
    let r = solver.solve(
        &ocp,
        &p,
        &mut u,
        &SolverOptions {
            kind: SolverKind::ProjectedNewton,
            hessian: HessianKind::Auto,
            max_iterations: 8,
            time_budget_us: 1e9,
            tolerance: 1e-6,
        },
    );
    println!("{:?}", r);
}

#[test]
fn tiny_box_hess() {
    let plant = Plant::new(&VehicleConfig::default(), Road::Dry).unwrap();
    let s = NmpcSettings {
        weights: Weights {
            w_u: 0.1,
            ..Weights::default()
        },
        ..NmpcSettings::default()
    };
    let ocp = Ocp {
        model: PredictionModel::new(&plant),
        cost: s.cost_config(),
        horizon: 10,
        dt_s: 0.01,
    };
    let p = OcpParams {
        x0: [8.14706017517243, 26.453411794000772, 26.451841967951555],
        prev_torque_nm: 0.30136525124687946,
        demand_nm: 0.6042557079267037,
        ocv_v: 386.8354674092558,
        charge_limit_a: 163.6453259074426,
        slip_limit: 0.1425,
        correction: [0.0, 0.0, 0.0],
        torque_min_nm: -0.07078841022812833,
    };
    let mut ws = Workspace::new(10);
    let mut g = vec![0.0; 10];
    let mut h = vec![0.0; 100];
    for u0 in [-0.07, -0.05, -0.03, -0.01, -0.001] {
        let mut u = vec![p.torque_min_nm; 10];
        u[0] = u0;
        let j = ocp.gradient(&p, &u, &mut ws, &mut g);
        ocp.exact_hessian(&p, &u, &mut ws, &mut h);
        let mut hg = vec![0.0; 100];
        ocp.gradient(&p, &u, &mut ws, &mut g);
        ocp.gauss_newton(&p, &u, &mut ws, &mut hg);
        println!(
            "u0 {u0}: J {j:.12} g0 {:.6e} H00 exact {:.6e} gn {:.6e}",
            g[0], h[0], hg[0]
        );
    }
}
