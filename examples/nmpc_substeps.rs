//! What `sdirk2`'s substep calibration decides (issue 11; docs/nmpc.md §6.4): accuracy
//! against cost.
//!
//! `cargo run --release --example nmpc_substeps`
//!
//! The accurate prediction takes M = clamp(⌈v_sub/v₀⌉, 1, M_max) substeps per period
//! ([`brakeblend::optimizer::Integration::substeps`]; defaults v_sub = 25 m/s, M_max = 10).
//! For each calibration (v_sub, M_max) below it prints
//! - the accuracy grid of `nmpc_model_accuracy` ([`accuracy_grid`]): the largest slip error
//!   within adhesion and the points beyond issue 11's 0.01, within adhesion and in all;
//! - the four SPEC §7 hard stops (100 km/h, 0.8 g) with the paper's `nmpc` on that prediction:
//!   η_reg, Σ|ΔT_m|, slip-limit time, fallbacks and the solve-time p50 / p99 / max
//!   (timings are this machine's: run it with nothing else running).

use brakeblend::config::{Road, VehicleConfig};
use brakeblend::optimizer::accuracy::accuracy_grid;
use brakeblend::optimizer::{Integration, NmpcSettings, PredictionScheme};
use brakeblend::plant::Plant;
use brakeblend::sim::{run_stop, SimSettings, StopSpec};
use brakeblend::strategy::nmpc::Nmpc;
use brakeblend::vehicle_model::VehicleModel;

/// (v_sub m/s, M_max): the default first.
const CALIBRATIONS: [(f64, usize); 5] = [(25.0, 10), (25.0, 5), (12.5, 5), (10.0, 4), (25.0, 3)];

fn main() -> brakeblend::error::Result<()> {
    let car = VehicleConfig::default();
    println!(
        "| v_sub m/s | M_max | largest slip error within adhesion | beyond 0.01 within adhesion | beyond 0.01 in all |"
    );
    println!("|---:|---:|---:|---:|---:|");
    for (v_sub, m_max) in CALIBRATIONS {
        let integration = Integration {
            scheme: PredictionScheme::Sdirk2,
            substep_speed_mps: v_sub,
            max_substeps: m_max,
        };
        let grid = accuracy_grid(&car, integration, 1000)?;
        let within: Vec<_> = grid.iter().filter(|p| p.within_adhesion).collect();
        let worst = within.iter().map(|p| p.max_slip_error).fold(0.0f64, f64::max);
        println!(
            "| {v_sub} | {m_max} | {worst:.4} | {} of {} | {} of {} |",
            within.iter().filter(|p| p.max_slip_error > 0.01 || p.diverged).count(),
            within.len(),
            grid.iter().filter(|p| p.max_slip_error > 0.01 || p.diverged).count(),
            grid.len()
        );
    }
    println!();
    println!("| v_sub m/s | M_max | road | η_reg | Σ|ΔT_m| N·m | slip viol. s | stop dist. m | fallbacks | iter. mean | solve p50 µs | p99 µs | max µs |");
    println!("|---:|---:|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|");
    for (v_sub, m_max) in CALIBRATIONS {
        for road in [Road::Dry, Road::Wet, Road::Snow, Road::Ice] {
            let plant = Plant::new(&car, road)?;
            let settings = NmpcSettings {
                prediction_scheme: PredictionScheme::Sdirk2,
                substep_speed_mps: v_sub,
                max_substeps: m_max,
                ..NmpcSettings::default()
            };
            let mut nmpc = Nmpc::new(&VehicleModel::of(&plant), settings)?;
            let sim = SimSettings {
                record: false,
                road,
                ..SimSettings::default()
            };
            let o = run_stop(&car, &StopSpec::default(), &mut nmpc, &sim)?.summary;
            let st = o.stop.clone().expect("a stop run has stop metrics");
            let c = serde_json::to_value(&o.controller).expect("controller stats serialise");
            let t = o.timing.solve_time_us.expect("an NMPC run times its solves");
            println!(
                "| {v_sub} | {m_max} | {road} | {:.2} % | {:.0} | {:.3} | {:.2} | {} | {:.2} | {:.0} | {:.0} | {:.0} |",
                100.0 * o.recovery_rate,
                o.torque_variation_nm,
                o.slip_violation_s,
                st.stopping_distance_m,
                c["fallbacks"],
                c["iterations_mean"].as_f64().unwrap_or(f64::NAN),
                t.p50,
                t.p99,
                t.max
            );
        }
    }
    Ok(())
}
