//! `nmpc-actuators` side by side with `series` and the paper's `nmpc` (docs/nmpc.md §8), and
//! what the friction-energy price w_F and the slip penalty decide.
//!
//! ```text
//! cargo run --release --example nmpc_actuators
//! ```
//!
//! Prints one markdown table: for each scenario, `series`, `nmpc` and `nmpc-actuators` with
//! w_F = 1, 3, 10 (the default) and 30, with the paper's slip penalty ρ_s = 1e3 instead of
//! 1e4, and solving also while ABS modulates (`hold_under_abs = false`): η_reg, the
//! braking-torque tracking error, the deepest dip, Σ|ΔT_m|, time beyond the slip limit,
//! stopping distance, RMS jerk while braking, fallbacks and mean solver iterations. Deterministic (no wall-clock budget); the solve times are in
//! `brakeblend suite`'s summaries.

use brakeblend::config::VehicleConfig;
use brakeblend::optimizer::NmpcSettings;
use brakeblend::scenario::find;
use brakeblend::sim::SimSettings;
use brakeblend::strategy::{Strategy, StrategyKind, StrategySpec};
use brakeblend::vehicle_model::VehicleModel;

fn main() -> brakeblend::Result<()> {
    let base = VehicleConfig::default();
    let sim = SimSettings {
        record: false,
        ..SimSettings::default()
    };
    println!("| scenario | strategy | η_reg % | tracking error N·m·s | deepest dip N·m | Σ|ΔT_m| N·m | slip-limit time s | stopping distance m | jerk RMS m/s³ | fallbacks | iterations |");
    println!("|---|---|---|---|---|---|---|---|---|---|---|");
    // (label, strategy, w_F, ρ_s of the actuator OCP, hold under ABS); None keeps the default.
    type Variant = (&'static str, StrategyKind, Option<f64>, Option<f64>, bool);
    let variants: [Variant; 8] = [
        ("series", StrategyKind::Series, None, None, true),
        ("nmpc", StrategyKind::Nmpc, None, None, true),
        (
            "nmpc-actuators, w_F = 1",
            StrategyKind::NmpcActuators,
            Some(1.0),
            None,
            true,
        ),
        (
            "nmpc-actuators, w_F = 3",
            StrategyKind::NmpcActuators,
            Some(3.0),
            None,
            true,
        ),
        (
            "nmpc-actuators (w_F = 10)",
            StrategyKind::NmpcActuators,
            None,
            None,
            true,
        ),
        (
            "nmpc-actuators, w_F = 30",
            StrategyKind::NmpcActuators,
            Some(30.0),
            None,
            true,
        ),
        (
            "nmpc-actuators, ρ_s = 1e3",
            StrategyKind::NmpcActuators,
            None,
            Some(1e3),
            true,
        ),
        (
            "nmpc-actuators, solving under ABS",
            StrategyKind::NmpcActuators,
            None,
            None,
            false,
        ),
    ];
    for name in [
        "wltc",
        "stop",
        "stop-wet",
        "stop-mu-jump",
        "stop-ice",
        "fault-wheel-noise",
    ] {
        let scenario = find(name)?;
        for (label, kind, w_f, rho, hold) in variants {
            let mut nmpc = NmpcSettings {
                hold_under_abs: hold,
                ..NmpcSettings::default()
            };
            if let Some(w) = w_f {
                nmpc.actuator_weights.friction_energy = w;
            }
            if let Some(r) = rho {
                nmpc.actuator_weights.slip_penalty = r;
            }
            let spec = StrategySpec { kind, nmpc };
            let build = |m: &VehicleModel| -> brakeblend::Result<Box<dyn Strategy>> { spec.build(m) };
            let s = scenario.run(&base, &sim, &build)?.summary;
            let q = &s.braking_quality;
            let dist = s
                .stop
                .as_ref()
                .map_or("–".to_string(), |st| format!("{:.2}", st.stopping_distance_m));
            let (fallbacks, iterations) = s.controller.as_ref().map_or(("–".to_string(), "–".to_string()), |c| {
                (c.fallbacks.to_string(), format!("{:.2}", c.iterations_mean))
            });
            println!(
                "| {name} | {label} | {:.2} | {:.1} | {:.0} | {:.0} | {:.3} | {dist} | {:.2} | {fallbacks} | {iterations} |",
                100.0 * s.recovery_rate,
                q.torque_tracking_error_nms,
                q.deepest_dip_nm,
                s.torque_variation_nm,
                s.slip_violation_s,
                q.jerk_rms_mps3,
            );
        }
    }
    Ok(())
}
