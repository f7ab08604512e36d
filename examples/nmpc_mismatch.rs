//! Error feedback (b) under model mismatch, for the paper's `nmpc` and for `nmpc-actuators`
//! (issue 11 item 6; docs/nmpc.md §6.3 and §8.3).
//!
//! `cargo run --release --example nmpc_mismatch`
//!
//! The plant is the default car. The controller's model is that car with its mass 10 % high or
//! low, or with its tyre's peak μ (the magic formula's D) 10 % high or low, or exact; the
//! stops are the paper's hard stop (100 km/h, z = 0.8, open-loop demand) on dry and wet and
//! `stop-mu-jump` (dry, then ice from v₀/√2; the model keeps its dry tyre). Each case runs with
//! and without the feedback correction (b). Columns: η_reg (SPEC §6 (a)), braking-torque
//! tracking error, time beyond s_max, min s₁, Σ|ΔT_m|, stopping distance from brake onset,
//! fallbacks, and the mean |e_v|, |e_ω₁| that (b) adds (over the braking periods that had
//! one). Deterministic: no wall-clock budget.

use brakeblend::config::{Road, VehicleConfig};
use brakeblend::optimizer::NmpcSettings;
use brakeblend::scenario::{find, ScenarioKind};
use brakeblend::sim::{run_stop, SimSettings};
use brakeblend::strategy::nmpc::{Nmpc, NmpcStats};
use brakeblend::strategy::nmpc_actuators::NmpcActuators;
use brakeblend::strategy::{BrakeCommand, ControllerStats, SensorFrame, SolveTimes, Strategy};
use brakeblend::vehicle_model::VehicleModel;

/// Either controller.
enum Controller {
    Paper(Box<Nmpc>),
    Actuators(Box<NmpcActuators>),
}

/// The controller, recording the correction e it used in every braking period.
struct Logged {
    ctl: Controller,
    /// Σ|e_v| (m/s), Σ|e_ω₁| (rad/s), periods with a correction.
    sum: [f64; 3],
}

impl Logged {
    fn inner(&self) -> &dyn Strategy {
        match &self.ctl {
            Controller::Paper(c) => c.as_ref(),
            Controller::Actuators(c) => c.as_ref(),
        }
    }
    fn counters(&self) -> &NmpcStats {
        match &self.ctl {
            Controller::Paper(c) => c.counters(),
            Controller::Actuators(c) => c.counters(),
        }
    }
}

impl Strategy for Logged {
    fn name(&self) -> &'static str {
        self.inner().name()
    }
    fn command(&mut self, input: &SensorFrame) -> BrakeCommand {
        let (cmd, e) = match &mut self.ctl {
            Controller::Paper(c) => (c.command(input), c.correction()),
            Controller::Actuators(c) => (c.command(input), c.correction()),
        };
        if input.demand_nm > 0.0 && e != [0.0; 3] {
            self.sum[0] += e[0].abs();
            self.sum[1] += e[1].abs();
            self.sum[2] += 1.0;
        }
        cmd
    }
    fn stats(&self) -> Option<ControllerStats> {
        self.inner().stats()
    }
    fn solve_times(&self) -> Option<SolveTimes> {
        self.inner().solve_times()
    }
    fn fallbacks(&self) -> u64 {
        self.inner().fallbacks()
    }
}

fn main() -> brakeblend::Result<()> {
    let base = VehicleConfig::default();
    println!("| scenario | controller | model | error feedback | η_reg % | tracking error N·m·s | slip-limit time s | min s₁ | Σ|ΔT_m| N·m | stop dist. m | fallbacks | mean |e_v| m/s | mean |e_ω₁| rad/s |");
    println!("|---|---|---|---|---|---|---|---|---|---|---|---|---|");
    // (label, mass factor of the model, peak-μ factor of the model's tyre)
    let models = [
        ("exact", 1.0, 1.0),
        ("mass +10 %", 1.1, 1.0),
        ("mass −10 %", 0.9, 1.0),
        ("peak μ +10 %", 1.0, 1.1),
        ("peak μ −10 %", 1.0, 0.9),
    ];
    for name in ["stop-mu-jump", "stop", "stop-wet"] {
        let scenario = find(name)?;
        let ScenarioKind::Stop(spec) = scenario.kind else {
            unreachable!("{name} is a stop");
        };
        let plant_car = scenario.vehicle(&base);
        let settings = SimSettings {
            record: false,
            ..scenario.settings(&SimSettings::default())
        };
        let road: Road = settings.road;
        for actuators in [false, true] {
            for (label, mass, mu) in models {
                let mut model_car = plant_car.clone();
                model_car.body.mass_kg *= mass;
                let model = VehicleModel::new(&model_car, road)?;
                let mut tire = model.tire();
                tire.d *= mu;
                for feedback in [true, false] {
                    let nmpc = NmpcSettings {
                        error_feedback: feedback,
                        ..NmpcSettings::default()
                    };
                    let ctl = if actuators {
                        let mut c = NmpcActuators::new(&model, nmpc)?;
                        c.set_tire(tire);
                        Controller::Actuators(Box::new(c))
                    } else {
                        let mut c = Nmpc::new(&model, nmpc)?;
                        c.set_tire(tire);
                        Controller::Paper(Box::new(c))
                    };
                    let mut s = Logged { ctl, sum: [0.0; 3] };
                    let o = run_stop(&plant_car, &spec, &mut s, &settings)?.summary;
                    let st = o.stop.clone().unwrap_or_default();
                    let n = s.sum[2].max(1.0);
                    println!(
                        "| {name} | {} | {label} | {} | {:.2} | {:.1} | {:.3} | {:.3} | {:.0} | {:.2} | {} | {:.4} | {:.3} |",
                        s.name(),
                        if feedback { "on" } else { "off" },
                        100.0 * o.recovery_rate,
                        o.braking_quality.torque_tracking_error_nms,
                        o.slip_violation_s,
                        o.slip_front_min,
                        o.torque_variation_nm,
                        st.stopping_distance_m,
                        s.counters().fallbacks,
                        s.sum[0] / n,
                        s.sum[1] / n
                    );
                }
            }
        }
    }
    Ok(())
}
