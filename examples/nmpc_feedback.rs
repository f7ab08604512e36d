//! What the NMPC's error feedback (b) does under model mismatch (SPEC §5.1, docs/nmpc.md §6.3).
//!
//! `cargo run --release --example nmpc_feedback`
//!
//! The controller's model is the default car on the scenario's starting road; the plant is
//! that car with its mass scaled by −10 %, 0 or +10 % (the stop demand z·m·g·R_t follows the
//! plant's mass, so the model under-predicts the heavier car's speed and over-predicts the
//! lighter one's), on the paper's hard stop (100 km/h, z = 0.8, open-loop demand) on dry and
//! wet, and on `stop-mu-jump` (dry, then ice from v₀/√2: the model keeps the dry tyre). Each
//! case runs `nmpc` with and without feedback correction (b), the NMPC without a wall-clock budget (the default)
//! (the figures are the algorithm's, not the machine load's). Columns: η_reg (SPEC §6 (a)),
//! time with |s₁| > s_max, min s₁, Σ|ΔT_m|, stopping distance from brake onset, fallbacks
//! with the failed solves' statuses, and the mean |e_v|, |e_ω₁| of the one-step prediction
//! error that (b) adds (over the braking periods that had one).

use brakeblend::config::{Road, VehicleConfig};
use brakeblend::optimizer::NmpcSettings;
use brakeblend::scenario::{find, ScenarioKind};
use brakeblend::sim::{run_stop, SimSettings};
use brakeblend::strategy::nmpc::Nmpc;
use brakeblend::strategy::{BrakeCommand, ControllerStats, SensorFrame, SolveTimes, Strategy};
use brakeblend::vehicle_model::VehicleModel;

/// The NMPC, recording the correction e it used in every braking period.
struct Logged {
    nmpc: Nmpc,
    /// Σ|e_v| (m/s), Σ|e_ω₁| (rad/s), periods with a correction.
    sum: [f64; 3],
}

impl Strategy for Logged {
    fn name(&self) -> &'static str {
        "nmpc"
    }
    fn command(&mut self, input: &SensorFrame) -> BrakeCommand {
        let c = self.nmpc.command(input);
        let e = self.nmpc.correction();
        if input.demand_nm > 0.0 && e != [0.0; 3] {
            self.sum[0] += e[0].abs();
            self.sum[1] += e[1].abs();
            self.sum[2] += 1.0;
        }
        c
    }
    fn stats(&self) -> Option<ControllerStats> {
        self.nmpc.stats()
    }
    fn solve_times(&self) -> Option<SolveTimes> {
        self.nmpc.solve_times()
    }
    fn fallbacks(&self) -> u64 {
        self.nmpc.fallbacks()
    }
}

fn main() -> brakeblend::Result<()> {
    let base = VehicleConfig::default();
    println!("| scenario | plant mass | error feedback | η_reg | slip viol. s | min s₁ | Σ|ΔT_m| N·m | stop dist. m | fallbacks (line search/iterations/time/non-finite) | mean |e_v| m/s | mean |e_ω₁| rad/s |");
    println!("|---|---|---|---|---|---|---|---|---|---|---|");
    for name in ["stop", "stop-wet", "stop-mu-jump"] {
        let scenario = find(name)?;
        let ScenarioKind::Stop(spec) = scenario.kind else {
            unreachable!("{name} is a stop");
        };
        let model_car = scenario.vehicle(&base);
        let settings = SimSettings {
            record: false,
            ..scenario.settings(&SimSettings::default())
        };
        let road: Road = settings.road;
        for scale in [0.9, 1.0, 1.1] {
            let mut plant_car = model_car.clone();
            plant_car.body.mass_kg *= scale;
            for feedback in [true, false] {
                let nmpc_settings = NmpcSettings {
                    error_feedback: feedback,
                    ..NmpcSettings::default()
                };
                let mut s = Logged {
                    nmpc: Nmpc::new(&VehicleModel::new(&model_car, road)?, nmpc_settings)?,
                    sum: [0.0; 3],
                };
                let o = run_stop(&plant_car, &spec, &mut s, &settings)?.summary;
                let st = o.stop.clone().unwrap_or_default();
                let n = s.sum[2].max(1.0);
                // Why solves failed: line search, iterations, time, non-finite.
                let c = s.nmpc.counters();
                let why = format!(
                    "{} ({}/{}/{}/{})",
                    c.fallbacks,
                    c.status.line_search_failed,
                    c.status.max_iterations,
                    c.status.out_of_time,
                    c.status.not_finite
                );
                println!(
                    "| {name} | {:+.0} % | {} | {:.2} % | {:.3} | {:.3} | {:.0} | {:.2} | {why} | {:.4} | {:.3} |",
                    100.0 * (scale - 1.0),
                    if feedback { "on" } else { "off" },
                    100.0 * o.recovery_rate,
                    o.slip_violation_s,
                    o.slip_front_min,
                    o.torque_variation_nm,
                    st.stopping_distance_m,
                    s.sum[0] / n,
                    s.sum[1] / n
                );
            }
        }
    }
    Ok(())
}
