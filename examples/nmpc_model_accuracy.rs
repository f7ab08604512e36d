//! How accurate is the NMPC's prediction model at its own 10 ms period? (issue 11, item 1;
//! docs/nmpc.md §6.4)
//!
//! `cargo run --release --example nmpc_model_accuracy`
//!
//! Runs [`brakeblend::optimizer::accuracy::accuracy_grid`] (module docs: road × speed × slip ×
//! demand × motor torque, one 10-period horizon each, against the continuous model with the
//! wheel lock integrated at 10 µs by a different method) for `sdirk2` (substeps from the
//! measured speed) and for the default one-step `linearly_implicit_euler` model, and prints per road and speed the largest slip error and the points beyond 0.01
//! (issue 11's target), then the totals, within adhesion (z below the road's D) and beyond.

use brakeblend::config::{Road, VehicleConfig};
use brakeblend::optimizer::accuracy::{accuracy_grid, GridPoint, GRID_SPEEDS_MPS};
use brakeblend::optimizer::{Integration, PredictionScheme};

fn main() -> brakeblend::error::Result<()> {
    let car = VehicleConfig::default();
    for scheme in [PredictionScheme::Sdirk2, PredictionScheme::LinearlyImplicitEuler] {
        let integration = Integration {
            scheme,
            ..Integration::default()
        };
        let grid = accuracy_grid(&car, integration, 1000)?;
        println!(
            "## {} (v_sub = {} m/s, M_max = {})",
            scheme.name(),
            integration.substep_speed_mps,
            integration.max_substeps
        );
        println!();
        println!(
            "| road | v0 m/s | substeps | largest slip error | at (s1, z g, T_m N·m, period) | points beyond 0.01 |"
        );
        println!("|---|---:|---:|---:|---|---:|");
        for road in [Road::Dry, Road::Wet, Road::Snow, Road::Ice] {
            for &v in &GRID_SPEEDS_MPS {
                let pts: Vec<&GridPoint> = grid.iter().filter(|p| p.road == road && p.v0_mps == v).collect();
                let worst = pts
                    .iter()
                    .max_by(|a, b| a.max_slip_error.total_cmp(&b.max_slip_error))
                    .expect("grid points");
                let beyond = pts.iter().filter(|p| p.max_slip_error > 0.01).count();
                println!(
                    "| {road} | {v} | {} | {:.4} | ({}, {}, {:.0}, {}) | {beyond} of {} |",
                    worst.substeps,
                    worst.max_slip_error,
                    worst.slip_front,
                    worst.demand_g,
                    worst.motor_torque_nm,
                    worst.worst_stage,
                    pts.len()
                );
            }
        }
        let beyond = |f: &dyn Fn(&GridPoint) -> bool| grid.iter().filter(|p| f(p) && p.max_slip_error > 0.01).count();
        let count = |f: &dyn Fn(&GridPoint) -> bool| grid.iter().filter(|p| f(p)).count();
        let worst_within = grid
            .iter()
            .filter(|p| p.within_adhesion)
            .map(|p| p.max_slip_error)
            .fold(0.0, f64::max);
        let worst_all = grid.iter().map(|p| p.max_slip_error).fold(0.0, f64::max);
        let diverged = grid.iter().filter(|p| p.diverged).count();
        println!();
        println!(
            "{}: {} of {} points beyond 0.01 (largest error {:.4}); within adhesion {} of {} (largest {:.4}); beyond adhesion {} of {}; {diverged} diverged.",
            scheme.name(),
            beyond(&|_| true),
            grid.len(),
            worst_all,
            beyond(&|p| p.within_adhesion),
            count(&|p| p.within_adhesion),
            worst_within,
            beyond(&|p| !p.within_adhesion),
            count(&|p| !p.within_adhesion),
        );
        println!();
    }
    Ok(())
}
