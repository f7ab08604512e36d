//! One WLTC 3b run with the `series` strategy through the library API.
//!
//! `cargo run --release --example wltc_run`

use brakeblend::config::VehicleConfig;
use brakeblend::cycle::Cycle;
use brakeblend::sim::{run_cycle, SimSettings};
use brakeblend::strategy::StrategyKind;
use brakeblend::vehicle_model::VehicleModel;

fn main() -> brakeblend::Result<()> {
    let car = VehicleConfig::default();
    let cycle = Cycle::embedded("wltc3b")?;
    let settings = SimSettings::default();
    let plant = brakeblend::plant::Plant::new(&car, settings.road)?;
    let mut strategy = StrategyKind::Series.build(&VehicleModel::of(&plant));
    let out = run_cycle(&car, &cycle, strategy.as_mut(), &settings)?;
    let s = &out.summary;
    println!(
        "{}: E_reg {:.0} kJ of E_brk {:.0} kJ, eta_reg {:.1} %, SOC {:.3} -> {:.3}, speed RMSE {:.2} km/h",
        s.strategy,
        s.energy_kj.regen_battery,
        s.energy_kj.braking_total,
        100.0 * s.recovery_rate,
        s.soc_start,
        s.soc_end,
        s.speed_rmse_kmh
    );
    println!("{}", serde_json::to_string_pretty(s).unwrap());
    Ok(())
}
