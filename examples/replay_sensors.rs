//! A strategy run against recorded sensor data, outside the closed loop.
//!
//! 1. A closed-loop WLTC 3b run with `series` writes its time series (`timeseries.csv`, 100 Hz
//!    = one row per control period, 7 significant digits) to a temporary folder.
//! 2. The file is read back as a log of what the ECU measured: each braking period's
//!    [`SensorFrame`] is built from the previous row (speeds, wheel speeds, SOC, the measured
//!    motor torque, ABS flags) and the BMS limits of the calibration model at that SOC; its
//!    demand is the row's own.
//! 3. A fresh `series`, built from the same [`VehicleModel`], is asked for each period's
//!    blending, and its answers are compared with the commands the closed loop recorded.
//!
//! They agree to the CSV's rounding: the strategy depends on nothing but the frame and its
//! model. `cargo run --release --example replay_sensors`

use brakeblend::config::VehicleConfig;
use brakeblend::cycle::Cycle;
use brakeblend::sim::{run_cycle, SimSettings};
use brakeblend::strategy::{SensorFrame, StrategyKind};
use brakeblend::units::kmh_to_mps;
use brakeblend::vehicle_model::VehicleModel;
use std::collections::HashMap;

fn main() -> brakeblend::Result<()> {
    let car = VehicleConfig::default();
    let settings = SimSettings::default(); // records one row per 10 ms control period
    let model = VehicleModel::new(&car, settings.road)?;
    let cycle = Cycle::embedded("wltc3b")?;
    let mut live = StrategyKind::Series.build(&model);
    let out = run_cycle(&car, &cycle, live.as_mut(), &settings)?;
    let dir = std::env::temp_dir().join(format!("brakeblend-replay-{}", std::process::id()));
    brakeblend::report::write_run(&dir, &out)?;
    let path = dir.join("timeseries.csv");

    // The log: one map column → value per row.
    let mut reader = csv::Reader::from_path(&path).map_err(|e| brakeblend::Error::Parse {
        file: path.display().to_string(),
        message: e.to_string(),
    })?;
    let header: Vec<String> = reader
        .headers()
        .map_err(|e| brakeblend::Error::Parse {
            file: path.display().to_string(),
            message: e.to_string(),
        })?
        .iter()
        .map(str::to_string)
        .collect();
    let mut rows: Vec<HashMap<String, f64>> = Vec::new();
    for rec in reader.records() {
        let rec = rec.map_err(|e| brakeblend::Error::Parse {
            file: path.display().to_string(),
            message: e.to_string(),
        })?;
        rows.push(
            header
                .iter()
                .zip(rec.iter())
                .map(|(k, v)| (k.clone(), v.parse().unwrap_or(f64::NAN)))
                .collect(),
        );
    }
    let _ = std::fs::remove_dir_all(&dir);

    let mut replayed = StrategyKind::Series.build(&model);
    let (mut periods, mut max_motor, mut max_friction, mut sum_motor) = (0, 0.0_f64, 0.0_f64, 0.0_f64);
    for pair in rows.windows(2) {
        let (prev, row) = (&pair[0], &pair[1]);
        let demand = row["demand_nm"];
        // ABS active: the ECU's handover changed the recorded command after the strategy.
        if demand <= 0.0 || prev["abs_front"] > 0.0 || prev["abs_rear"] > 0.0 {
            continue;
        }
        let soc = prev["soc"];
        let b = model.battery();
        let frame = SensorFrame {
            time_s: prev["time_s"],
            dt_s: settings.control_dt_s,
            v_mps: kmh_to_mps(prev["speed_kmh"]),
            omega_front: prev["omega_front_radps"],
            omega_rear: prev["omega_rear_radps"],
            soc,
            charge_current_limit_a: b.max_charge_current(soc),
            charge_power_limit_w: b.max_charge_power(soc),
            battery_ocv_v: b.ocv(soc),
            battery_temperature_c: car.battery.temperature_c,
            motor_torque_nm: prev["motor_torque_nm"],
            slip_limit: model.slip_limit(),
            abs_active: [false, false],
            demand_nm: demand,
            compute_budget_us: f64::INFINITY,
        };
        let c = replayed.command(&frame);
        let dm = (c.motor_torque_nm - row["motor_cmd_nm"]).abs();
        max_motor = max_motor.max(dm);
        sum_motor += row["motor_cmd_nm"].abs();
        max_friction = max_friction.max((c.friction_front_nm - row["friction_front_cmd_nm"]).abs());
        periods += 1;
    }
    println!(
        "replayed {periods} braking periods of {} logged rows: largest difference from the recorded command \
         {max_motor:.2e} N·m motor (mean recorded |T_m| {:.1} N·m), {max_friction:.2e} N·m front friction",
        rows.len(),
        sum_motor / periods.max(1) as f64
    );
    Ok(())
}
