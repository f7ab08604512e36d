//! What `accept_suboptimal` decides (docs/nmpc.md §3 step 4, §6.5): every named scenario with
//! the three NMPC strategies, with unconverged descents applied as suboptimal plans
//! (`accept_suboptimal = true`) and with every unconverged solve a fallback (the default).
//!
//! ```text
//! cargo run --release --example nmpc_suboptimal
//! ```
//!
//! Prints one markdown table of the runs where the two settings differ or fall back (η_reg, Σ|ΔT_m|,
//! time beyond the slip limit, stopping distance, fallbacks, of them friction only, suboptimal
//! plans, mean iterations), then the fallbacks and suboptimal plans summed over all scenarios
//! per strategy and setting. Deterministic (no wall-clock budget); runs in parallel (rayon)
//! and prints in a fixed order.

use brakeblend::config::VehicleConfig;
use brakeblend::metrics::Summary;
use brakeblend::optimizer::NmpcSettings;
use brakeblend::scenario::all;
use brakeblend::sim::SimSettings;
use brakeblend::strategy::{Strategy, StrategyKind, StrategySpec};
use brakeblend::vehicle_model::VehicleModel;
use rayon::prelude::*;

const KINDS: [StrategyKind; 3] = [StrategyKind::Nmpc, StrategyKind::NmpcActuators, StrategyKind::NmpcBbw];

fn main() -> brakeblend::Result<()> {
    let base = VehicleConfig::default();
    let sim = SimSettings {
        record: false,
        ..SimSettings::default()
    };
    let scenarios = all();
    let mut jobs = Vec::new();
    for (i, _) in scenarios.iter().enumerate() {
        for kind in KINDS {
            for accept in [true, false] {
                jobs.push((i, kind, accept));
            }
        }
    }
    let results: Vec<brakeblend::Result<Summary>> = jobs
        .par_iter()
        .map(|&(i, kind, accept)| {
            let spec = StrategySpec {
                kind,
                nmpc: NmpcSettings {
                    accept_suboptimal: accept,
                    ..NmpcSettings::default()
                },
            };
            let build = |m: &VehicleModel| -> brakeblend::Result<Box<dyn Strategy>> { spec.build(m) };
            Ok(scenarios[i].run(&base, &sim, &build)?.summary)
        })
        .collect();
    let mut summaries = Vec::with_capacity(results.len());
    for r in results {
        summaries.push(r?);
    }

    println!("| scenario | strategy | accept_suboptimal | η_reg % | Σ|ΔT_m| N·m | slip-limit time s | stopping distance m | fallbacks (friction only) | suboptimal plans | iterations |");
    println!("|---|---|---|---|---|---|---|---|---|---|");
    // Totals per strategy and setting: (fallbacks, friction only, suboptimal plans).
    let mut totals = [[(0u64, 0u64, 0u64); 2]; 3];
    for (k, chunk) in summaries.chunks(2).enumerate() {
        let (i, kind, _) = jobs[2 * k];
        let ki = KINDS.iter().position(|x| *x == kind).unwrap_or(0);
        for (a, s) in chunk.iter().enumerate() {
            if let Some(c) = &s.controller {
                let t = &mut totals[ki][a];
                t.0 += c.fallbacks;
                t.1 += c.fallbacks_friction_only;
                t.2 += c.suboptimal_plans;
            }
        }
        let (on, off) = (&chunk[0], &chunk[1]);
        let fallbacks = |s: &Summary| s.controller.as_ref().map_or(0, |c| c.fallbacks);
        let same = on.recovery_rate == off.recovery_rate
            && on.torque_variation_nm == off.torque_variation_nm
            && fallbacks(on) == fallbacks(off);
        if same && fallbacks(on) == 0 {
            continue;
        }
        for (accept, s) in [(true, on), (false, off)] {
            let dist = s
                .stop
                .as_ref()
                .map_or("–".to_string(), |st| format!("{:.2}", st.stopping_distance_m));
            let (fb, sub, it) = s.controller.as_ref().map_or(("–".into(), "–".into(), "–".into()), |c| {
                (
                    format!("{} ({})", c.fallbacks, c.fallbacks_friction_only),
                    c.suboptimal_plans.to_string(),
                    format!("{:.2}", c.iterations_mean),
                )
            });
            println!(
                "| {} | {} | {accept} | {:.2} | {:.0} | {:.3} | {dist} | {fb} | {sub} | {it} |",
                scenarios[i].name,
                kind.name(),
                100.0 * s.recovery_rate,
                s.torque_variation_nm,
                s.slip_violation_s,
            );
        }
    }
    println!();
    println!("All {} scenarios:", scenarios.len());
    println!();
    println!("| strategy | accept_suboptimal | fallbacks (friction only) | suboptimal plans |");
    println!("|---|---|---|---|");
    for (ki, kind) in KINDS.iter().enumerate() {
        for (a, accept) in [true, false].iter().enumerate() {
            let (f, fo, s) = totals[ki][a];
            println!("| {} | {accept} | {f} ({fo}) | {s} |", kind.name());
        }
    }
    Ok(())
}
