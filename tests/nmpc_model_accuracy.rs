//! The prediction model against a fine-step reference of the same continuous model (issue 11,
//! item 1; docs/nmpc.md §1.2, §6.4): the grid of `optimizer::accuracy`.

use brakeblend::config::{Road, VehicleConfig};
use brakeblend::optimizer::accuracy::{accuracy_grid, reference_stage};
use brakeblend::optimizer::{Integration, PredictionModel, PredictionScheme};
use brakeblend::units::G;
use brakeblend::vehicle_model::VehicleModel;

/// `sdirk2`: slip error ≤ 0.01 at every period wherever the demand is within
/// adhesion, and ≤ 0.03 everywhere (the 1 g lock-ups within the first period at ≤ 1 m/s are
/// the only points past 0.01: docs/nmpc.md §6.4). The one-step scheme of before fails the
/// same grid at most points, so the grid can fail.
#[test]
fn sdirk2_tracks_the_fine_step_reference_on_the_grid() {
    let car = VehicleConfig::default();
    let sdirk2 = Integration {
        scheme: PredictionScheme::Sdirk2,
        ..Integration::default()
    };
    let grid = accuracy_grid(&car, sdirk2, 1000).unwrap();
    assert_eq!(grid.len(), 1680);
    for p in &grid {
        let bound = if p.within_adhesion { 0.01 } else { 0.03 };
        assert!(
            !p.diverged && p.max_slip_error <= bound,
            "{} {} m/s s1 {} z {} T_m {}: slip error {} at period {} (bound {bound}, diverged {})",
            p.road,
            p.v0_mps,
            p.slip_front,
            p.demand_g,
            p.motor_torque_nm,
            p.max_slip_error,
            p.worst_stage,
            p.diverged
        );
    }
    let beyond = grid.iter().filter(|p| p.max_slip_error > 0.01).count();
    assert!(beyond <= 3, "{beyond} points beyond 0.01");

    let old = Integration {
        scheme: PredictionScheme::LinearlyImplicitEuler,
        ..Integration::default()
    };
    let grid = accuracy_grid(&car, old, 1000).unwrap();
    let beyond = grid
        .iter()
        .filter(|p| p.within_adhesion && p.max_slip_error > 0.01)
        .count();
    assert!(
        beyond > 400,
        "the one-step scheme passes the grid ({beyond} within adhesion beyond 0.01)"
    );
}

/// The issue's case: dry, 2 m/s, front slip −0.12, 0.5 g, T_m = 0. The one-step model's
/// 10 ms steps oscillate (+0.163, −0.869, …); sdirk2 settles with the reference, and the
/// reference itself has converged (1000 against 4000 steps a period).
#[test]
fn the_low_speed_case_of_issue_11_settles() {
    let car = VehicleConfig::default();
    let mut m = PredictionModel::new(&VehicleModel::new(&car, Road::Dry).unwrap());
    m.integration.scheme = PredictionScheme::Sdirk2;
    let r = car.wheels.tire_radius_m;
    let demand = 0.5 * car.body.mass_kg * G * r;
    let x0 = [2.0, 2.0 * 0.88 / r, 2.0 * 0.94 / r];
    let ms = m.integration.substeps(x0[0]);
    assert_eq!(ms, 10);
    let (mut x, mut f, mut ff, mut old) = (x0, x0, x0, x0);
    let mut old_swing = 0.0f64;
    for k in 0..7 {
        x = m.stage(x, 0.0, demand, 0.01, ms);
        f = reference_stage(&m, f, 0.0, demand, 0.01, 1000);
        ff = reference_stage(&m, ff, 0.0, demand, 0.01, 4000);
        old = m.step(old, 0.0, demand, 0.01);
        let (s, sf, sff) = (m.slip(x[1], x[0]), m.slip(f[1], f[0]), m.slip(ff[1], ff[0]));
        assert!(
            (sf - sff).abs() < 1e-3,
            "reference not converged at period {k}: {sf} vs {sff}"
        );
        assert!((s - sf).abs() < 0.01, "period {k}: sdirk2 {s} vs reference {sf}");
        assert!(s < 0.0 && s > -0.1, "period {k}: slip {s}");
        old_swing = old_swing.max(m.slip(old[1], old[0]).abs());
    }
    assert!(old_swing > 0.5, "the one-step model no longer oscillates ({old_swing})");
}
