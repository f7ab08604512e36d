//! Where the NMPC's η_reg gap to `series` on WLTC 3b comes from (docs/nmpc.md §6.1).
//!
//! `cargo run --release --example nmpc_gap`
//!
//! Runs WLTC 3b (SOC 0.80, dry, default car, 1 ms plant step, recorded at every plant step)
//! with `series` and `nmpc` and prints, per strategy: E_reg per speed band (the SPEC §6 (a)
//! integrand max(0, −P_e)·dt over the braking steps, binned by the step's end speed), the peak
//! charge current and the smallest margin I_max − I_charge over the charging steps. Then the gap
//! per band, and, inside the fade band, what the NMPC commanded against what `series` would
//! have commanded from the same input (a shadow `series` fed every NMPC input).

use brakeblend::config::VehicleConfig;
use brakeblend::cycle::Cycle;
use brakeblend::optimizer::NmpcSettings;
use brakeblend::sim::{run_cycle, RunOutput, SimSettings};
use brakeblend::strategy::nmpc::Nmpc;
use brakeblend::strategy::series::Series;
use brakeblend::strategy::{BrakeCommand, ControllerStats, SensorFrame, SolveTimes, Strategy};
use brakeblend::vehicle_model::VehicleModel;

/// Speed bands, km/h (upper edges; the last is open).
const BANDS: [(f64, f64); 4] = [(0.0, 10.0), (10.0, 30.0), (30.0, 60.0), (60.0, f64::INFINITY)];

/// Per-run figures.
struct Figures {
    /// E_reg per band, kJ.
    bands_kj: [f64; 4],
    /// E_reg from the summary, kJ.
    total_kj: f64,
    /// η_reg (SPEC §6 (a)), fraction.
    eta: f64,
    /// Peak charge current, A (> 0 charging).
    peak_charge_a: f64,
    /// Smallest I_max − I_charge over the charging steps, A.
    min_margin_a: f64,
    /// Σ|ΔT_m| of the motor braking command, N·m.
    torque_variation_nm: f64,
}

fn figures(out: &RunOutput, dt: f64) -> Figures {
    let mut bands_kj = [0.0; 4];
    let mut peak_charge_a: f64 = 0.0;
    let mut min_margin_a = f64::INFINITY;
    for s in &out.series {
        let charge = -s.battery_current_a;
        if charge > 0.0 {
            peak_charge_a = peak_charge_a.max(charge);
            min_margin_a = min_margin_a.min(s.charge_limit_a - charge);
        }
        if s.demand_nm > 0.0 {
            let e = (-s.electrical_power_kw).max(0.0) * dt; // kJ
            let b = BANDS
                .iter()
                .position(|(lo, hi)| s.speed_kmh >= *lo && s.speed_kmh < *hi)
                .unwrap_or(3);
            bands_kj[b] += e;
        }
    }
    Figures {
        bands_kj,
        total_kj: out.summary.energy_kj.regen_battery,
        eta: out.summary.recovery_rate,
        peak_charge_a,
        min_margin_a,
        torque_variation_nm: out.summary.torque_variation_nm,
    }
}

/// The NMPC with a shadow `series` that sees every input. Per braking period: v (km/h), the
/// demand at the motor T_total·η_g/i_t (N·m), the fade factor, the NMPC's T_m, the series
/// T_m and the NMPC's box bound T_min (N·m).
struct Shadow {
    nmpc: Nmpc,
    series: Series,
    model: VehicleModel,
    log: Vec<[f64; 6]>,
}

impl Strategy for Shadow {
    fn name(&self) -> &'static str {
        "nmpc"
    }
    fn command(&mut self, input: &SensorFrame) -> BrakeCommand {
        let c = self.nmpc.command(input);
        let s = self.series.command(input);
        if input.demand_nm > 0.0 {
            let lo = self.nmpc.last_instance().map_or(0.0, |(p, _)| p.torque_min_nm);
            let fade = self.model.regen_fade(input.v_mps);
            self.log.push([
                input.v_mps * 3.6,
                self.model.motor_for_wheel(input.demand_nm),
                fade,
                -c.motor_torque_nm,
                -s.motor_torque_nm,
                -lo,
            ]);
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
    let car = VehicleConfig::default();
    let cycle = Cycle::embedded("wltc3b")?;
    let settings = SimSettings {
        record_dt_s: 1e-3,
        ..SimSettings::default()
    };
    let dt = settings.plant_dt_s;
    let model = VehicleModel::new(&car, settings.road)?;
    let mut series = Series::new(&model);
    let s_out = run_cycle(&car, &cycle, &mut series, &settings)?;
    let s = figures(&s_out, dt);
    drop(s_out);
    let mut shadow = Shadow {
        // The default has no wall-clock budget: the figures are the algorithm's, not the load's.
        nmpc: Nmpc::new(&model, NmpcSettings::default())?,
        series: Series::new(&model),
        model: model.clone(),
        log: Vec::new(),
    };
    let n_out = run_cycle(&car, &cycle, &mut shadow, &settings)?;
    let n = figures(&n_out, dt);
    drop(n_out);

    println!("WLTC 3b, SOC 0.80, dry, plant step 1 ms");
    println!(
        "| strategy | η_reg | E_reg kJ | <10 km/h | 10–30 | 30–60 | >60 | peak charge A | min margin to I_max A | Σ|ΔT_m| N·m |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|");
    for (name, f) in [("series", &s), ("nmpc", &n)] {
        let b = f.bands_kj;
        println!(
            "| {name} | {:.2} % | {:.1} | {:.1} | {:.1} | {:.1} | {:.1} | {:.1} | {:.1} | {:.1} |",
            100.0 * f.eta,
            f.total_kj,
            b[0],
            b[1],
            b[2],
            b[3],
            f.peak_charge_a,
            f.min_margin_a,
            f.torque_variation_nm
        );
    }
    let g: Vec<f64> = (0..4).map(|k| s.bands_kj[k] - n.bands_kj[k]).collect();
    println!(
        "| gap series − nmpc | {:.2} points | {:.1} | {:.1} | {:.1} | {:.1} | {:.1} | | | |",
        100.0 * (s.eta - n.eta),
        s.total_kj - n.total_kj,
        g[0],
        g[1],
        g[2],
        g[3]
    );
    // Fade band: the NMPC's command against the shadow series, per 1 km/h below 12 km/h
    // (regen fades in linearly from 0.5 to 3 m/s = 1.8 to 10.8 km/h).
    println!();
    println!("Braking periods below 12 km/h, NMPC against the series rule on the same input (means, N·m):");
    println!("| v km/h | periods | demand at motor | fade | series |T_m| | nmpc |T_m| | nmpc box |T_min| | periods nmpc < series − 0.5 N·m |");
    println!("|---|---|---|---|---|---|---|---|");
    for k in 0..12 {
        let (lo, hi) = (k as f64, k as f64 + 1.0);
        let rows: Vec<&[f64; 6]> = shadow.log.iter().filter(|r| r[0] >= lo && r[0] < hi).collect();
        if rows.is_empty() {
            continue;
        }
        let c = rows.len() as f64;
        let mean = |i: usize| rows.iter().map(|r| r[i]).sum::<f64>() / c;
        let less = rows.iter().filter(|r| r[3] < r[4] - 0.5).count();
        println!(
            "| {lo:.0}–{hi:.0} | {} | {:.2} | {:.3} | {:.2} | {:.2} | {:.2} | {less} |",
            rows.len(),
            mean(1),
            mean(2),
            mean(4),
            mean(3),
            mean(5)
        );
    }
    Ok(())
}
