//! `nmpc-bbw` side by side with `series` and the paper's `nmpc` (docs/nmpc.md §9), and what
//! the minimum-braking-rate rule of ECE R13-H costs.
//!
//! ```text
//! cargo run --release --example nmpc_bbw
//! ```
//!
//! Prints one markdown table: for each scenario, `series`, `nmpc`, `nmpc-bbw`, `nmpc-bbw`
//! without the rear's floor of the minimum-braking-rate rule (`bbw_minimum_rate_rule =
//! false`), `nmpc-bbw` solving also while ABS modulates (`hold_under_abs = false`) and
//! `nmpc-bbw` with the Gauss-Newton Hessian alone (`hessian = gauss_newton`): η_reg, the
//! braking-torque tracking error, Σ|ΔT_m|, time beyond the slip limit, ABS time, stopping distance, and the delivered distribution against R13-H Annex 5 (time
//! and worst excess of the rear using more adhesion than the front for 0.15 ≤ z ≤ 0.8, time
//! and worst excess of an axle above the rate rule's (z + 0.07)/0.85), fallbacks and mean
//! iterations. Deterministic (no wall-clock budget); the solve times are in `brakeblend
//! suite`'s summaries.

use brakeblend::config::VehicleConfig;
use brakeblend::optimizer::{HessianKind, NmpcSettings};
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
    println!("| scenario | strategy | η_reg % | tracking error N·m·s | Σ|ΔT_m| N·m | slip-limit time s | ABS s | stopping distance m | rear first s (worst) | rate rule s (worst) | fallbacks | iterations |");
    println!("|---|---|---|---|---|---|---|---|---|---|---|---|");
    // (label, strategy, the rate rule's floor, the hold under ABS, the projected Newton's Hessian).
    let variants: [(&str, StrategyKind, bool, bool, HessianKind); 6] = [
        ("series", StrategyKind::Series, true, true, HessianKind::Auto),
        ("nmpc", StrategyKind::Nmpc, true, true, HessianKind::Auto),
        ("nmpc-bbw", StrategyKind::NmpcBbw, true, true, HessianKind::Auto),
        (
            "nmpc-bbw, no rate-rule floor",
            StrategyKind::NmpcBbw,
            false,
            true,
            HessianKind::Auto,
        ),
        (
            "nmpc-bbw, solving under ABS",
            StrategyKind::NmpcBbw,
            true,
            false,
            HessianKind::Auto,
        ),
        (
            "nmpc-bbw, hessian = gauss_newton",
            StrategyKind::NmpcBbw,
            true,
            true,
            HessianKind::GaussNewton,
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
        for (label, kind, rate_rule, hold, hessian) in variants {
            let nmpc = NmpcSettings {
                bbw_minimum_rate_rule: rate_rule,
                hold_under_abs: hold,
                hessian,
                ..NmpcSettings::default()
            };
            let spec = StrategySpec { kind, nmpc };
            let build = |m: &VehicleModel| -> brakeblend::Result<Box<dyn Strategy>> { spec.build(m) };
            let s = scenario.run(&base, &sim, &build)?.summary;
            let q = &s.braking_quality;
            let d = &q.distribution;
            let dist = s
                .stop
                .as_ref()
                .map_or("–".to_string(), |st| format!("{:.2}", st.stopping_distance_m));
            let (fallbacks, iterations) = s.controller.as_ref().map_or(("–".to_string(), "–".to_string()), |c| {
                (c.fallbacks.to_string(), format!("{:.2}", c.iterations_mean))
            });
            println!(
                "| {name} | {label} | {:.2} | {:.1} | {:.0} | {:.3} | {:.3} | {dist} | {:.3} ({:.3}) | {:.2} ({:.4}) | {fallbacks} | {iterations} |",
                100.0 * s.recovery_rate,
                q.torque_tracking_error_nms,
                s.torque_variation_nm,
                s.slip_violation_s,
                q.abs_active_s,
                d.rear_locks_first_s,
                d.worst_rear_excess,
                d.below_minimum_rate_s,
                d.worst_rate_excess,
            );
        }
    }
    Ok(())
}
