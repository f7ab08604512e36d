//! The paper's WLTC test (WLTC 3b, SOC 0.80, dry) with `nmpc` against `series`: the NMPC
//! recovers at least 98 % of series's η_reg with less motor torque variation, no slip
//! violation and no fallback, and the run's energy balance closes (docs/nmpc.md, Results).

use brakeblend::config::{Road, VehicleConfig};
use brakeblend::cycle::Cycle;
use brakeblend::optimizer::NmpcSettings;
use brakeblend::plant::Plant;
use brakeblend::sim::{run_cycle, SimSettings};
use brakeblend::strategy::nmpc::Nmpc;
use brakeblend::strategy::series::Series;

#[test]
fn wltc_nmpc_recovers_like_series_with_a_smoother_torque() {
    let cfg = VehicleConfig::default();
    let cycle = Cycle::embedded("wltc3b").unwrap();
    let plant = Plant::new(&cfg, Road::Dry).unwrap();
    let sim = SimSettings {
        record: false,
        soc0: 0.8,
        road: Road::Dry,
        ..SimSettings::default()
    };
    let series = run_cycle(&cfg, &cycle, &mut Series::new(&plant), &sim).unwrap();
    let mut nmpc = Nmpc::new(&plant, NmpcSettings::default()).unwrap();
    let out = run_cycle(&cfg, &cycle, &mut nmpc, &sim).unwrap();
    out.check_energy_balance(0.005).unwrap();
    let (s, n) = (&series.summary, &out.summary);
    assert!(
        n.recovery_rate >= 0.98 * s.recovery_rate,
        "η_reg nmpc {:.4} < 0.98 × series {:.4}",
        n.recovery_rate,
        s.recovery_rate
    );
    assert!(
        n.torque_variation_nm < s.torque_variation_nm,
        "Σ|ΔT_m| nmpc {:.1} ≥ series {:.1}",
        n.torque_variation_nm,
        s.torque_variation_nm
    );
    assert_eq!(n.slip_violation_s, 0.0);
    let c = n.controller.as_ref().expect("nmpc reports its statistics");
    assert_eq!(c["fallbacks"], 0, "{c}");
    assert!(c["solves"].as_u64().unwrap() > 10_000, "{c}");
    assert!(c["max_current_violation_a"].as_f64().unwrap() < 0.5, "{c}");
}
