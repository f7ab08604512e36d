//! Output files: `summary.json`, `timeseries.csv`, `comparison.json` and `comparison.md`.
//!
//! Every file is written to a temporary name in the same folder and renamed into place, so a
//! run killed midway never leaves a complete-looking but partial file.

use crate::error::{Error, Result};
use crate::metrics::Summary;
use crate::output::{create_dir, write_atomic};
use crate::sim::{RunOutput, Sample};
use std::path::Path;

pub use crate::timeseries::round_significant;

/// The time series as CSV text (header = `Sample` field names, which carry the units), every
/// value to 7 significant digits: far beyond the model's accuracy, a third of the full size
/// ([`crate::timeseries`]).
pub fn timeseries_csv(series: &[Sample]) -> Result<Vec<u8>> {
    Ok(crate::timeseries::csv_text(series))
}

/// Writes `summary.json` and (if recorded) `timeseries.csv` into `dir`.
pub fn write_run(dir: &Path, out: &RunOutput) -> Result<()> {
    write_timeseries(dir, out)?;
    write_summary(dir, out)
}

pub use crate::timeseries::TimeseriesCsv;

/// Writes `dir/timeseries.csv` (if the run was recorded).
pub fn write_timeseries(dir: &Path, out: &RunOutput) -> Result<()> {
    create_dir(dir)?;
    if !out.series.is_empty() {
        write_atomic(&dir.join("timeseries.csv"), &timeseries_csv(&out.series)?)?;
    }
    Ok(())
}

/// Writes `dir/summary.json`: the run's completeness marker, so write it after everything else
/// of the run.
pub fn write_summary(dir: &Path, out: &RunOutput) -> Result<()> {
    create_dir(dir)?;
    let json = serde_json::to_string_pretty(&out.summary).expect("summary serialises");
    write_atomic(&dir.join("summary.json"), format!("{json}\n").as_bytes())
}

/// A short human summary of one run.
pub fn human_summary(s: &Summary) -> String {
    let e = &s.energy_kj;
    let r = &s.recovery_rates;
    let mut lines = vec![
        format!("{} on {} ({} road): {:.2} km in {:.0} s", s.strategy, s.cycle, s.road, s.distance_km, s.duration_s),
        format!(
            "  E_reg {:.0} kJ of E_brk {:.0} kJ: eta_reg {:.1} % (kinetic {:.1} %, motor share {:.1} %, in/out {:.1} %)",
            e.regen_battery,
            e.braking_total,
            100.0 * s.recovery_rate,
            100.0 * r.battery_over_kinetic_drop,
            100.0 * r.motor_share_of_wheel_braking,
            100.0 * r.battery_in_over_out
        ),
        format!(
            "  SOC {:.4} -> {:.4}; peak motor braking torque {:.1} N m; sum |dT_m| {:.0} N m",
            s.soc_start, s.soc_end, s.motor_brake_torque_max_nm, s.torque_variation_nm
        ),
        format!(
            "  front slip min {:.4}, rear {:.4}; slip beyond {:.2}: {:.2} s; wheel lock {:.2} s",
            s.slip_front_min, s.slip_rear_min, s.slip_limit, s.slip_violation_s, s.wheel_lock_s
        ),
        {
            let q = &s.braking_quality;
            format!(
                "  braking: torque tracking error {:.1} N m s ({:.1} short), deepest dip {:.0} N m ({:.2} m/s^2); jerk RMS {:.2} m/s^3, peak {:.1}; motor on its bound {:.2} s, charge limit {:.2} s, ABS {:.2} s",
                q.torque_tracking_error_nms,
                q.torque_shortfall_nms,
                q.deepest_dip_nm,
                q.deepest_dip_mps2,
                q.jerk_rms_mps3,
                q.jerk_peak_mps3,
                q.motor_at_bound_s,
                q.charge_limit_s,
                q.abs_active_s
            )
        },
    ];
    match &s.stop {
        Some(stop) => lines.push(format!(
            "  stop ({}): {:.2} m{} in {:.2} s, MFDD {:.2} m/s^2 ({:.3} g){}; ABS active {:.2} s",
            stop.demand.replace('_', " "),
            stop.stopping_distance_m,
            stop.adhesion_limited_distance_m
                .map_or(String::new(), |x| format!(" (adhesion-limited ideal {x:.2} m)")),
            stop.time_to_stop_s,
            stop.mfdd_mps2,
            stop.mfdd_mps2 / crate::units::G,
            if stop.stopped { "" } else { " (did not stop)" },
            stop.abs_active_s
        )),
        None => lines.push(format!(
            "  speed RMSE {:.2} km/h (max {:.2})",
            s.speed_rmse_kmh, s.speed_max_error_kmh
        )),
    }
    if let Some(q) = &s.drive_quality {
        lines.push(format!(
            "  drive quality (SAE J2951): IWR {:+.2} %, ASCR {:+.2} %, ER {:+.2} %, RMSSE {:.3} km/h; outside the 2 km/h / 1 s band {:.1} s",
            q.iwr_pct, q.ascr_pct, q.er_pct, q.rmsse_kmh, q.time_outside_band_s
        ));
        lines.push(format!(
            "  cycle's own braking demand {:.0} kJ (E_brk {:.1} % of it); eta_reg against it {:.1} %",
            s.energy_kj.cycle_braking_demand,
            100.0 * s.energy_kj.braking_total / s.energy_kj.cycle_braking_demand.max(f64::MIN_POSITIVE),
            100.0 * s.recovery_rates.battery_over_cycle_braking_demand
        ));
    }
    for f in &s.faults {
        lines.push(format!(
            "  fault {} at {:.2} s: {}; largest shortfall {:.0} N m, back within 5 % after {:.3} s",
            f.fault.kind.name(),
            f.fault.at_s,
            match (&f.detection, f.detected_at_s) {
                (Some(d), Some(t)) => format!("detected at {t:.2} s ({d})"),
                _ => "not detected".to_string(),
            },
            f.max_shortfall_nm,
            f.recovered_after_s
        ));
    }
    if let Some(c) = &s.controller {
        let (p50, p99) = s.timing.solve_time_us.map_or((f64::NAN, f64::NAN), |t| (t.p50, t.p99));
        lines.push(format!(
            "  controller: {} solves, median {p50:.1} us, p99 {p99:.1} us, {} fallbacks",
            c.solves, c.fallbacks
        ));
    }
    lines.push(format!(
        "  energy audit residual {:.3e} kJ ({:.2e} of its largest term)",
        s.energy_balance_residual_kj, s.energy_balance_rel_error
    ));
    lines.join("\n")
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
    write_atomic(&dir.join("comparison.md"), comparison_markdown(summaries).as_bytes())?;
    // The comparison's completeness marker, last.
    write_atomic(&dir.join("comparison.json"), format!("{json}\n").as_bytes())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rounding_keeps_seven_significant_digits() {
        assert_eq!(round_significant(12.345678912, 7), 12.34568);
        assert_eq!(round_significant(-0.000123456789, 7), -0.0001234568);
        assert_eq!(round_significant(0.0, 7), 0.0);
        assert_eq!(format!("{}", round_significant(0.1 + 0.2, 7)), "0.3");
        // Tiny and subnormal values: the decimal scale would overflow to ∞ (and give NaN).
        assert_eq!(round_significant(-1.079714123e-305, 7), -1.079714e-305);
        assert_eq!(round_significant(4.9e-324, 7), 4.9e-324);
        assert_eq!(round_significant(1.23456789e300, 3), 1.23e300);
        for x in [1e-300, 2.2e-308, 1e-310, -5e-320, 1.7e308, -9.9e-291] {
            assert!(round_significant(x, 7).is_finite(), "{x}");
            assert!((round_significant(x, 7) - x).abs() <= 1e-6 * x.abs(), "{x}");
        }
    }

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
        // A real summary (a short stop), with the figures the table shows set by hand.
        let car = crate::config::VehicleConfig::default();
        let settings = crate::sim::SimSettings {
            record: false,
            ..crate::sim::SimSettings::default()
        };
        let stop = crate::sim::StopSpec {
            from_kmh: 20.0,
            ..crate::sim::StopSpec::default()
        };
        let model = crate::vehicle_model::VehicleModel::new(&car, settings.road).unwrap();
        let mut series = crate::strategy::StrategyKind::Series.build(&model);
        let mut a = crate::sim::run_stop(&car, &stop, series.as_mut(), &settings)
            .unwrap()
            .summary;
        a.strategy = "series".into();
        a.recovery_rate = 0.8766;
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

/// One scenario of a suite: each strategy's summary or its error, and the comparison figures.
#[derive(Debug, Clone)]
pub struct SuiteScenario {
    /// The scenario's name (also its output folder within the suite's).
    pub name: String,
    /// One line saying what was run (cycle or stop, road, SOC start), for the report.
    pub description: String,
    /// The vehicle the scenario ran with (its own overrides applied), for the report's car
    /// table.
    pub vehicle: crate::config::VehicleConfig,
    /// (strategy, summary or error message), in the order run.
    pub rows: Vec<(String, std::result::Result<Summary, String>)>,
    /// The scenario's comparison figures (PNG files), in the order the report shows them.
    pub figures: Vec<std::path::PathBuf>,
}

/// A suite column: its header and how a summary's value is formatted.
type SuiteColumn = (&'static str, fn(&Summary) -> String);

/// Suite columns — one place for CSV and Markdown.
fn suite_columns() -> Vec<SuiteColumn> {
    fn opt(x: Option<f64>) -> String {
        x.map_or(String::new(), |v| format!("{v:.3}"))
    }
    vec![
        ("E_reg_kj", |s| format!("{:.1}", s.energy_kj.regen_battery)),
        ("E_brk_kj", |s| format!("{:.1}", s.energy_kj.braking_total)),
        ("eta_reg_pct", |s| format!("{:.2}", 100.0 * s.recovery_rate)),
        ("motor_share_pct", |s| {
            format!("{:.2}", 100.0 * s.recovery_rates.motor_share_of_wheel_braking)
        }),
        ("soc_end", |s| format!("{:.4}", s.soc_end)),
        ("motor_brake_torque_max_nm", |s| {
            format!("{:.1}", s.motor_brake_torque_max_nm)
        }),
        ("torque_variation_nm", |s| format!("{:.0}", s.torque_variation_nm)),
        ("speed_rmse_kmh", |s| {
            if s.stop.is_some() {
                String::new()
            } else {
                format!("{:.3}", s.speed_rmse_kmh)
            }
        }),
        ("slip_front_min", |s| format!("{:.4}", s.slip_front_min)),
        ("slip_violation_s", |s| format!("{:.3}", s.slip_violation_s)),
        ("wheel_lock_s", |s| format!("{:.3}", s.wheel_lock_s)),
        ("tracking_error_nms", |s| {
            format!("{:.1}", s.braking_quality.torque_tracking_error_nms)
        }),
        ("shortfall_nms", |s| {
            format!("{:.1}", s.braking_quality.torque_shortfall_nms)
        }),
        ("deepest_dip_nm", |s| format!("{:.0}", s.braking_quality.deepest_dip_nm)),
        ("jerk_rms_mps3", |s| format!("{:.2}", s.braking_quality.jerk_rms_mps3)),
        ("motor_bound_s", |s| {
            format!("{:.3}", s.braking_quality.motor_at_bound_s)
        }),
        ("charge_limit_s", |s| format!("{:.3}", s.braking_quality.charge_limit_s)),
        ("abs_s", |s| format!("{:.3}", s.braking_quality.abs_active_s)),
        ("stopping_distance_m", |s| {
            opt(s.stop.as_ref().map(|m| m.stopping_distance_m))
        }),
        ("mfdd_mps2", |s| opt(s.stop.as_ref().map(|m| m.mfdd_mps2))),
        ("energy_balance_rel_error", |s| {
            format!("{:.2e}", s.energy_balance_rel_error)
        }),
    ]
}

/// The suite table in Markdown (a failed run shows its error).
pub fn suite_markdown(scenarios: &[SuiteScenario]) -> String {
    let cols = suite_columns();
    let mut t = String::from("| scenario | strategy | status |");
    for (h, _) in &cols {
        t.push_str(&format!(" {h} |"));
    }
    t.push_str("\n|---|---|---|");
    t.push_str(&"---:|".repeat(cols.len()));
    t.push('\n');
    for sc in scenarios {
        for (k, r) in &sc.rows {
            match r {
                Ok(s) => {
                    t.push_str(&format!("| {} | {} | ok |", sc.name, k));
                    for (_, f) in &cols {
                        t.push_str(&format!(" {} |", f(s)));
                    }
                }
                Err(e) => {
                    t.push_str(&format!(
                        "| {} | {} | failed: {} |",
                        sc.name,
                        k,
                        e.replace('|', "/").replace('\n', " ")
                    ));
                    t.push_str(&" |".repeat(cols.len()));
                }
            }
            t.push('\n');
        }
    }
    t
}

/// Writes `suite.csv`, `suite.md` and `report.html` of a suite into `dir`.
pub fn write_suite(dir: &Path, scenarios: &[SuiteScenario]) -> Result<()> {
    let cols = suite_columns();
    let mut w = csv::Writer::from_writer(Vec::new());
    let fmt_err = |e: csv::Error| Error::Output {
        what: "suite table",
        message: e.to_string(),
    };
    let mut header = vec!["scenario", "strategy", "status"];
    header.extend(cols.iter().map(|c| c.0));
    w.write_record(&header).map_err(fmt_err)?;
    for sc in scenarios {
        for (k, r) in &sc.rows {
            let mut rec = vec![sc.name.clone(), k.clone()];
            match r {
                Ok(s) => {
                    rec.push("ok".into());
                    rec.extend(cols.iter().map(|(_, f)| f(s)));
                }
                Err(e) => {
                    rec.push(format!("failed: {e}"));
                    rec.extend(cols.iter().map(|_| String::new()));
                }
            }
            w.write_record(&rec).map_err(fmt_err)?;
        }
    }
    let bytes = w.into_inner().map_err(|e| Error::Output {
        what: "suite table",
        message: e.to_string(),
    })?;
    write_atomic(&dir.join("suite.md"), suite_markdown(scenarios).as_bytes())?;
    let mut body = String::from("<h1>brakeblend suite</h1>\n");
    for sc in scenarios {
        let ok: Vec<Summary> = sc.rows.iter().filter_map(|(_, r)| r.as_ref().ok().cloned()).collect();
        body.push_str(&format!("<section>\n<h2>{}</h2>\n", crate::html::escape(&sc.name)));
        for (k, r) in &sc.rows {
            if let Err(e) = r {
                body.push_str(&format!(
                    "<p class=\"error\">{}: failed: {}</p>\n",
                    crate::html::escape(k),
                    crate::html::escape(e)
                ));
            }
        }
        if !ok.is_empty() {
            body.push_str(&crate::html::report_body(
                &sc.description,
                &sc.vehicle,
                &ok,
                &sc.figures,
            )?);
        }
        body.push_str("</section>\n");
    }
    write_atomic(
        &dir.join("report.html"),
        crate::html::page("brakeblend suite", &body).as_bytes(),
    )?;
    // The suite's completeness marker, last.
    write_atomic(&dir.join("suite.csv"), &bytes)
}
