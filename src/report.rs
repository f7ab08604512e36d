//! Output files: `summary.json`, `timeseries.csv`, `comparison.json` and `comparison.md`.
//!
//! Every file is written to a temporary name in the same folder and renamed into place, so a
//! run killed midway never leaves a complete-looking but partial file.

use crate::error::{Error, Result};
use crate::metrics::Summary;
use crate::sim::{RunOutput, Sample};
use std::io::Write;
use std::path::Path;

/// Writes `bytes` to `path` atomically (temporary file + rename).
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    let dir = path.parent().unwrap_or(Path::new("."));
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let tmp = dir.join(format!(".{name}.tmp{}", std::process::id()));
    let write = || -> std::io::Result<()> {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        std::fs::rename(&tmp, path)
    };
    write().map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        Error::io(path, e)
    })
}

/// Creates `dir` (and parents), naming it in the error if that fails.
pub fn create_dir(dir: &Path) -> Result<()> {
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))
}

/// The time series as CSV text (header = `Sample` field names, which carry the units).
pub fn timeseries_csv(series: &[Sample]) -> Result<Vec<u8>> {
    let mut w = csv::Writer::from_writer(Vec::with_capacity(series.len() * 300));
    for s in series {
        w.serialize(s)
            .map_err(|e| Error::Usage(format!("cannot format time series: {e}")))?;
    }
    w.into_inner()
        .map_err(|e| Error::Usage(format!("cannot format time series: {e}")))
}

/// Writes `summary.json` and (if recorded) `timeseries.csv` into `dir`.
pub fn write_run(dir: &Path, out: &RunOutput) -> Result<()> {
    create_dir(dir)?;
    if !out.series.is_empty() {
        write_atomic(&dir.join("timeseries.csv"), &timeseries_csv(&out.series)?)?;
    }
    let json = serde_json::to_string_pretty(&out.summary).expect("summary serialises");
    write_atomic(&dir.join("summary.json"), format!("{json}\n").as_bytes())
}

/// A short human summary of one run.
pub fn human_summary(s: &Summary) -> String {
    let mut t = format!(
        "{} on {} ({} road): {:.2} km in {:.0} s\n  E_reg {:.0} kJ of E_brk {:.0} kJ: eta_reg {:.1} % (kinetic {:.1} %, motor share {:.1} %, in/out {:.1} %)\n  SOC {:.4} -> {:.4}; peak motor braking torque {:.1} N m; sum |dT_m| {:.0} N m\n  speed RMSE {:.2} km/h (max {:.2}); front slip min {:.4}, rear {:.4}; slip beyond {:.2}: {:.2} s\n  energy balance error {:.2e}",
        s.strategy,
        s.cycle,
        s.road,
        s.distance_km,
        s.duration_s,
        s.energy_kj.regen_battery,
        s.energy_kj.braking_total,
        100.0 * s.recovery_rate,
        100.0 * s.recovery_rates.battery_over_kinetic_drop,
        100.0 * s.recovery_rates.motor_share_of_wheel_braking,
        100.0 * s.recovery_rates.battery_in_over_out,
        s.soc_start,
        s.soc_end,
        s.motor_brake_torque_max_nm,
        s.torque_variation_nm,
        s.speed_rmse_kmh,
        s.speed_max_error_kmh,
        s.slip_front_min,
        s.slip_rear_min,
        s.slip_limit,
        s.slip_violation_s,
        s.energy_balance_rel_error
    );
    if let Some(stop) = &s.stop {
        t.push_str(&format!(
            "\n  stop: {:.2} m in {:.2} s, MFDD {:.2} m/s^2 ({:.3} g){}",
            stop.stopping_distance_m,
            stop.time_to_stop_s,
            stop.mfdd_mps2,
            stop.mfdd_mps2 / crate::units::G,
            if stop.stopped { "" } else { " (did not stop)" }
        ));
    }
    t
}

/// Comparison table in Markdown, like the paper's Table 2 (energies in kJ).
pub fn comparison_markdown(summaries: &[Summary]) -> String {
    let mut t = String::new();
    if let Some(first) = summaries.first() {
        t.push_str(&format!(
            "Scenario: cycle {}, road {}, SOC start {:.2}. Energies in kJ; eta_reg = E_reg / E_brk (paper eq. 29).\n\n",
            first.cycle, first.road, first.soc_start
        ));
    }
    t.push_str("| strategy | E_reg (kJ) | E_brk (kJ) | eta_reg (%) | E_reg/kinetic drop (%) | motor share (%) | in/out (%) | SOC end | peak motor brake torque (N m) | sum abs dT_m (N m) | speed RMSE (km/h) | front slip min | slip > limit (s) |\n");
    t.push_str("|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n");
    for s in summaries {
        t.push_str(&format!(
            "| {} | {:.0} | {:.0} | {:.1} | {:.1} | {:.1} | {:.1} | {:.4} | {:.1} | {:.0} | {:.2} | {:.4} | {:.2} |\n",
            s.strategy,
            s.energy_kj.regen_battery,
            s.energy_kj.braking_total,
            100.0 * s.recovery_rate,
            100.0 * s.recovery_rates.battery_over_kinetic_drop,
            100.0 * s.recovery_rates.motor_share_of_wheel_braking,
            100.0 * s.recovery_rates.battery_in_over_out,
            s.soc_end,
            s.motor_brake_torque_max_nm,
            s.torque_variation_nm,
            s.speed_rmse_kmh,
            s.slip_front_min,
            s.slip_violation_s
        ));
    }
    t
}

/// Writes `comparison.json` (the summaries) and `comparison.md` into `dir`.
pub fn write_comparison(dir: &Path, summaries: &[Summary]) -> Result<()> {
    create_dir(dir)?;
    let json = serde_json::to_string_pretty(&serde_json::json!({ "runs": summaries })).expect("summaries serialise");
    write_atomic(&dir.join("comparison.json"), format!("{json}\n").as_bytes())?;
    write_atomic(&dir.join("comparison.md"), comparison_markdown(summaries).as_bytes())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn atomic_write_leaves_no_temporary_file() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("a.json");
        write_atomic(&p, b"{}").unwrap();
        assert_eq!(std::fs::read(&p).unwrap(), b"{}");
        let names: Vec<_> = std::fs::read_dir(dir.path())
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        assert_eq!(names.len(), 1);
    }

    #[test]
    fn table_has_a_row_per_run_with_its_numbers() {
        let mut a = Summary {
            strategy: "series".into(),
            recovery_rate: 0.8766,
            ..Summary::default()
        };
        a.energy_kj.regen_battery = 3878.2;
        let md = comparison_markdown(&[
            a.clone(),
            Summary {
                strategy: "friction".into(),
                ..a
            },
        ]);
        assert!(
            md.contains("| series | 3878 |") && md.contains("| 87.7 |") && md.contains("| friction |"),
            "{md}"
        );
    }
}
