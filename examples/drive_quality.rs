//! Drive quality (SAE J2951) of the default car with the `series` strategy on every embedded
//! cycle, the braking energy at the wheels beside the cycle's own kinematic demand, and what
//! each trace asks of the drive. The tables in `docs/drive_quality.md` are this command's
//! output.
//!
//! `cargo run --release --example drive_quality [-- --previous-driver]`
//!
//! `--previous-driver` runs the driver as it was before the feed-forward fix (the target's
//! acceleration averaged over 0.5 s ahead, no lead, brake hold released 0.5 s ahead).

use brakeblend::config::VehicleConfig;
use brakeblend::cycle::{Cycle, EMBEDDED};
use brakeblend::drive_quality::{cycle_braking_demand_j, traction_use, RoadLoad};
use brakeblend::driver::DriverGains;
use brakeblend::plant::Plant;
use brakeblend::sim::{run_cycle, SimSettings};
use brakeblend::strategy::StrategyKind;
use brakeblend::vehicle_model::VehicleModel;

fn main() -> brakeblend::Result<()> {
    let previous = std::env::args().any(|a| a == "--previous-driver");
    let driver = if previous {
        DriverGains {
            preview_s: 0.5,
            lead_s: 0.0,
            release_lead_s: 0.5,
            ..DriverGains::default()
        }
    } else {
        DriverGains::default()
    };
    let car = VehicleConfig::default();
    let settings = SimSettings {
        driver,
        ..SimSettings::default()
    };
    println!(
        "driver: preview {} s, lead {} s, hold released {} s ahead, K_p {} N/(m/s), K_i {} N/m{}\n",
        driver.preview_s,
        driver.lead_s,
        driver.release_lead_s,
        driver.kp_n_per_mps,
        driver.ki_n_per_m,
        if previous { " (previous driver)" } else { "" }
    );
    let road = RoadLoad::from_plant(&Plant::new(&car, settings.road)?);
    println!(
        "car: m_eff {:.1} kg, road load A {:.1} N + B {:.1} N/(m/s)·v + C {:.4} N/(m/s)²·v²\n",
        road.mass_eff_kg, road.a_n, road.b_n_per_mps, road.c_n_per_mps2
    );
    let mut quality = Vec::new();
    let mut energy = Vec::new();
    let mut slips = Vec::new();
    for name in EMBEDDED {
        let cycle = Cycle::embedded(name)?;
        let plant = Plant::new(&car, settings.road)?;
        let mut strategy = StrategyKind::Series.build(&VehicleModel::of(&plant));
        let out = run_cycle(&car, &cycle, strategy.as_mut(), &settings)?;
        let s = &out.summary;
        let q = s.drive_quality.clone().unwrap_or_default();
        // Where E_brk departs from the cycle's demand: the driven trace's own kinematic demand
        // (the same integral over the car's recorded 100 Hz speed), and the tyre slip loss
        // while braking, Σ −F_x·(v − R·ω)·Δt over the 100 Hz record.
        let (times, speeds): (Vec<f64>, Vec<f64>) = out.series.iter().map(|x| (x.time_s, x.speed_kmh / 3.6)).unzip();
        let driven_demand = Cycle::new("driven", times, speeds).map_or(0.0, |c| cycle_braking_demand_j(&road, &c));
        let dt_rec = settings.record_dt_s;
        let slip_braking: f64 = out
            .series
            .iter()
            .filter(|x| x.demand_nm > 0.0)
            .map(|x| {
                let v = x.speed_kmh / 3.6;
                let r = plant.tire_radius_m;
                -(x.tire_force_front_n * (v - r * x.omega_front_radps)
                    + x.tire_force_rear_n * (v - r * x.omega_rear_radps))
                    * dt_rec
            })
            .sum();
        let e = &s.energy_kj;
        let share = if e.cycle_braking_demand > 0.0 {
            100.0 * e.braking_total / e.cycle_braking_demand
        } else {
            0.0
        };
        // When the largest speed error happened, and the peak front (driven) slip while moving.
        let worst = out.series.iter().max_by(|a, b| {
            let e = |x: &brakeblend::sim::Sample| (x.target_speed_kmh - x.speed_kmh).abs();
            e(a).total_cmp(&e(b))
        });
        let worst_at = worst.map_or(0.0, |x| x.time_s);
        let traction_slip = out
            .series
            .iter()
            .filter(|x| x.speed_kmh > 3.6)
            .fold(0.0_f64, |m, x| m.max(x.slip_front));
        slips.push(traction_slip);
        quality.push(format!(
            "| {name} | {:.2} | {:.2} | {:.2} | {:.2} | {:.2} | {:.3} | {:.1} | {:.2} | {:.3} | {:.2} | {:.2} |",
            q.er_pct,
            q.dr_pct,
            q.eer_pct,
            q.ascr_pct,
            q.iwr_pct,
            q.rmsse_kmh,
            q.time_outside_band_s,
            q.band_violation_max_kmh,
            s.speed_rmse_kmh,
            s.speed_max_error_kmh,
            worst_at,
        ));
        energy.push(format!(
            "| {name} | {:.0} | {:.0} | {:.1} | {:.0} | {:.0} | {:.0} | {:.1} | {:.1} | {:.3} | {:.0} |",
            e.braking_total,
            e.cycle_braking_demand,
            share,
            driven_demand / 1000.0,
            slip_braking / 1000.0,
            e.regen_battery,
            100.0 * s.recovery_rate,
            100.0 * s.recovery_rates.battery_over_cycle_braking_demand,
            s.slip_front_min,
            s.torque_variation_nm,
        ));
    }
    println!(
        "| cycle | ER % | DR % | EER % | ASCR % | IWR % | RMSSE km/h | outside band s | max band excess km/h \
         | speed RMSE km/h | max speed error km/h | at s |"
    );
    println!("|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|");
    quality.iter().for_each(|l| println!("{l}"));
    println!();
    println!(
        "| cycle | E_brk kJ | cycle demand kJ | E_brk/demand % | driven trace's demand kJ \
         | slip loss braking kJ | E_reg kJ | η_reg % | η_reg vs demand % | min front slip | Σ|ΔT_m| N·m |"
    );
    println!("|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|");
    energy.iter().for_each(|l| println!("{l}"));
    println!();
    // What the trace itself asks of the drive (independent of the driver).
    println!(
        "| cycle | peak traction power kW | motor envelope use | at s | front-axle adhesion use (of μ_peak {:.3}) \
         | at s | peak front slip in the run |",
        Plant::new(&car, settings.road)?.tire.peak().1
    );
    println!("|---|---:|---:|---:|---:|---:|---:|");
    let plant = Plant::new(&car, settings.road)?;
    for (name, slip) in EMBEDDED.iter().zip(&slips) {
        let u = traction_use(&plant, &Cycle::embedded(name)?);
        println!(
            "| {name} | {:.1} | {:.3} | {:.0} | {:.3} | {:.0} | {:.3} |",
            u.power_peak_kw, u.motor_share, u.motor_share_at_s, u.adhesion_share, u.adhesion_share_at_s, slip
        );
    }
    Ok(())
}
