//! Plugging a strategy of your own into the closed loop: regeneration capped at a fixed motor
//! torque, friction for the rest, compared with `series` on WLTC 3b.
//!
//! `cargo run --release --example custom_strategy`

use brakeblend::config::VehicleConfig;
use brakeblend::cycle::Cycle;
use brakeblend::sim::{run_cycle, SimSettings};
use brakeblend::strategy::{BrakeCommand, SensorFrame, Strategy, StrategyKind};
use brakeblend::vehicle_model::VehicleModel;

/// Series blending with the motor's braking torque capped at `cap_nm`.
struct CappedSeries {
    model: VehicleModel,
    cap_nm: f64,
}

impl Strategy for CappedSeries {
    fn name(&self) -> &'static str {
        "capped-series"
    }

    fn command(&mut self, input: &SensorFrame) -> BrakeCommand {
        let wanted = self.model.motor_for_wheel(input.demand_nm);
        let motor = wanted.min(self.model.max_regen_motor_torque(input)).min(self.cap_nm);
        BrakeCommand {
            motor_torque_nm: -motor,
            friction_front_nm: self
                .model
                .friction_front(input.demand_nm, self.model.wheel_for_motor(motor)),
        }
    }
}

fn main() -> brakeblend::Result<()> {
    let car = VehicleConfig::default();
    let cycle = Cycle::embedded("wltc3b")?;
    let settings = SimSettings {
        record: false,
        ..SimSettings::default()
    };
    let model = VehicleModel::new(&car, settings.road)?;
    let mut mine = CappedSeries {
        model: model.clone(),
        cap_nm: 50.0,
    };
    let mut series = StrategyKind::Series.build(&model);
    for strategy in [&mut mine as &mut dyn Strategy, series.as_mut()] {
        let s = run_cycle(&car, &cycle, strategy, &settings)?.summary;
        println!(
            "{:<14} eta_reg {:5.1} %  E_reg {:6.0} kJ  peak motor braking torque {:5.1} N m",
            s.strategy,
            100.0 * s.recovery_rate,
            s.energy_kj.regen_battery,
            s.motor_brake_torque_max_nm
        );
    }
    Ok(())
}
