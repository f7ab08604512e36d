//! How accurate is the NMPC's prediction model at its own step? (issue 11, item 1: measured
//! before any change to the model.)
//!
//! `cargo run --release --example nmpc_model_accuracy`
//!
//! For every point of a grid — road (dry, wet, snow, ice), speed v₀ 0.5–40 m/s, front slip s₁
//! 0 to −0.5 (rear s₂ = s₁/2), braking demand 0–1 g (T_total = z·m·g·R_t), motor torque 0 or
//! −100 N·m — it predicts one horizon (N = 10 stages of the controller's 10 ms) with
//! [`PredictionModel::step`] and compares each stage's slips with the same continuous model
//! integrated at 10 µs (1000 steps a stage; the scheme is consistent whatever its
//! linearisation, so the fine-step limit is the continuous model's). Stages after either run
//! falls below 0.05 m/s are not compared. It prints the issue's own case first (dry, 2 m/s,
//! s₁ = −0.12, 0.5 g, T_m = 0), then per road and speed the largest slip error over the grid's
//! other dimensions and the number of points beyond 0.01 (issue 11's target), and how many of
//! those have a demand within the road's adhesion.

use brakeblend::config::{Road, VehicleConfig};
use brakeblend::optimizer::PredictionModel;
use brakeblend::units::G;
use brakeblend::vehicle_model::VehicleModel;

const DT: f64 = 0.01;
const STAGES: usize = 10;
const FINE_PER_STAGE: usize = 1000;

/// Slips (front, rear) of each stage from `x0`, coarse and fine; `None` once stopped.
fn horizon(m: &PredictionModel, x0: [f64; 3], t_m: f64, demand: f64) -> Vec<Option<([f64; 2], [f64; 2])>> {
    let (mut coarse, mut fine) = (x0, x0);
    let mut out = Vec::with_capacity(STAGES);
    let mut stopped = false;
    for _ in 0..STAGES {
        coarse = m.step(coarse, t_m, demand, DT);
        for _ in 0..FINE_PER_STAGE {
            if fine[0] < 0.05 {
                break;
            }
            fine = m.step(fine, t_m, demand, DT / FINE_PER_STAGE as f64);
        }
        stopped |= coarse[0] < 0.05 || fine[0] < 0.05 || !coarse.iter().all(|x| x.is_finite());
        out.push(if stopped {
            None
        } else {
            Some((
                [m.slip(coarse[1], coarse[0]), m.slip(coarse[2], coarse[0])],
                [m.slip(fine[1], fine[0]), m.slip(fine[2], fine[0])],
            ))
        });
    }
    out
}

fn main() {
    let car = VehicleConfig::default();
    let r = car.wheels.tire_radius_m;
    let t_of = |z: f64| z * car.body.mass_kg * G * r;
    let x_of = |v: f64, s1: f64| [v, v * (1.0 + s1) / r, v * (1.0 + 0.5 * s1) / r];

    // The case.
    let m = PredictionModel::new(&VehicleModel::new(&car, Road::Dry).unwrap());
    let (x0, demand) = (x_of(2.0, -0.12), t_of(0.5));
    let mut x = x0;
    let mut coarse = Vec::new();
    for _ in 0..7 {
        x = m.step(x, 0.0, demand, DT);
        coarse.push(m.slip(x[1], x[0]));
    }
    let mut fine = x0;
    for _ in 0..20 {
        fine = m.step(fine, 0.0, demand, 5e-4);
    }
    println!(
        "dry, 2 m/s, s1 = -0.12, 0.5 g, T_m = 0: front slips of seven 10 ms steps {:?}; the same model at 0.5 ms after one period: {:.3}",
        coarse.iter().map(|s| (s * 1000.0).round() / 1000.0).collect::<Vec<_>>(),
        m.slip(fine[1], fine[0])
    );
    println!();

    let speeds = [0.5, 1.0, 2.0, 5.0, 10.0, 20.0, 40.0];
    let slips = [0.0, -0.05, -0.1, -0.2, -0.3, -0.5];
    let demands = [0.0, 0.25, 0.5, 0.75, 1.0];
    let torques = [0.0, -100.0];
    println!("| road | v0 m/s | largest slip error over the horizon | at (s1, z, T_m, stage) | points beyond 0.01 |");
    println!("|---|---:|---:|---|---:|");
    let (mut total, mut beyond_total) = (0usize, 0usize);
    // Points whose demand is within the road's adhesion (z below the peak factor D).
    let (mut within, mut beyond_within) = (0usize, 0usize);
    for road in [Road::Dry, Road::Wet, Road::Snow, Road::Ice] {
        let m = PredictionModel::new(&VehicleModel::new(&car, road).unwrap());
        let peak = car.roads.get(road).d;
        for &v in &speeds {
            let mut worst = (0.0f64, 0.0, 0.0, 0.0, 0usize);
            let mut beyond = 0usize;
            let mut points = 0usize;
            for &s1 in &slips {
                for &z in &demands {
                    for &t_m in &torques {
                        points += 1;
                        let mut point_worst = 0.0f64;
                        for (k, st) in horizon(&m, x_of(v, s1), t_m, t_of(z)).into_iter().enumerate() {
                            let Some((c, f)) = st else { break };
                            let e = (c[0] - f[0]).abs().max((c[1] - f[1]).abs());
                            point_worst = point_worst.max(e);
                            if e > worst.0 {
                                worst = (e, s1, z, t_m, k + 1);
                            }
                        }
                        if point_worst > 0.01 {
                            beyond += 1;
                        }
                        if z < peak {
                            within += 1;
                            beyond_within += usize::from(point_worst > 0.01);
                        }
                    }
                }
            }
            total += points;
            beyond_total += beyond;
            println!(
                "| {road} | {v} | {:.4} | ({}, {} g, {} N·m, {}) | {beyond} of {points} |",
                worst.0, worst.1, worst.2, worst.3, worst.4
            );
        }
    }
    println!();
    println!("{beyond_total} of {total} grid points have a slip error beyond 0.01 at some stage;");
    println!("{beyond_within} of the {within} whose demand is within the road's adhesion (z below its peak factor D).");
    println!("(The model does not hold ω ≥ 0: past a lock-up its slip runs below −1, hence errors above 1.)");
}
