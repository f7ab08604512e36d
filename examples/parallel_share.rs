//! What the calibration decides: `parallel`'s fixed regen share r_par against `series` and
//! `nmpc` on the paper's WLTC test (WLTC 3b, SOC 0.80, dry). The NMPC's margin over
//! `parallel` is a statement about r_par as much as about the NMPC.
//!
//! `cargo run --release --example parallel_share`

use brakeblend::config::{Road, VehicleConfig};
use brakeblend::cycle::Cycle;
use brakeblend::sim::{run_cycle, SimSettings};
use brakeblend::strategy::StrategyKind;
use brakeblend::vehicle_model::VehicleModel;

fn main() -> brakeblend::Result<()> {
    let cycle = Cycle::embedded("wltc3b")?;
    let settings = SimSettings {
        record: false,
        ..SimSettings::default()
    };
    let eta = |car: &VehicleConfig, kind: StrategyKind| -> brakeblend::Result<f64> {
        let mut s = kind.build(&VehicleModel::new(car, Road::Dry)?);
        Ok(run_cycle(car, &cycle, s.as_mut(), &settings)?.summary.recovery_rate)
    };
    let base = VehicleConfig::default();
    let nmpc = eta(&base, StrategyKind::Nmpc)?;
    let series = eta(&base, StrategyKind::Series)?;
    println!(
        "series eta_reg {:.2} %, nmpc eta_reg {:.2} %",
        100.0 * series,
        100.0 * nmpc
    );
    println!("| r_par | parallel eta_reg (%) | nmpc / parallel |");
    println!("|---:|---:|---:|");
    for r in [0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 1.0] {
        let mut car = base.clone();
        car.calibration.parallel_regen_share = r;
        car.validate("parallel_share example")?;
        let p = eta(&car, StrategyKind::Parallel)?;
        println!("| {r:.1} | {:.2} | {:.2}x |", 100.0 * p, nmpc / p);
    }
    Ok(())
}
