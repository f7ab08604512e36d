//! The energy audit (SPEC §6) at three plant steps: every term of WLTC 3b with `series` at
//! 1 ms, then the audit's residual at 10, 1 and 0.1 ms for WLTC 3b and for the paper's dry hard
//! stop (open loop), so that anyone can see it is the scheme's discretisation error (it
//! shrinks with the step) and not round-off of a balance that closes by construction.
//!
//! `cargo run --release --example energy_audit`

use brakeblend::config::{Road, VehicleConfig};
use brakeblend::cycle::Cycle;
use brakeblend::sim::{run_cycle, run_stop, SimSettings, StopSpec};
use brakeblend::strategy::StrategyKind;
use brakeblend::vehicle_model::VehicleModel;

fn main() -> brakeblend::Result<()> {
    let car = VehicleConfig::default();
    let cycle = Cycle::embedded("wltc3b")?;
    let run = |dt: f64, stop: bool| -> brakeblend::Result<brakeblend::metrics::Summary> {
        let settings = SimSettings {
            plant_dt_s: dt,
            record: false,
            ..SimSettings::default()
        };
        let mut s = StrategyKind::Series.build(&VehicleModel::new(&car, Road::Dry)?);
        Ok(if stop {
            run_stop(&car, &StopSpec::default(), s.as_mut(), &settings)?.summary
        } else {
            run_cycle(&car, &cycle, s.as_mut(), &settings)?.summary
        })
    };
    let s = run(1e-3, false)?;
    let e = &s.energy_kj;
    println!("WLTC 3b, series, 1 ms plant step: the audit's terms, kJ");
    println!(
        "  motor work at the wheel  ∫T_m,wheel·ω₁ dt   {:>12.3}",
        e.motor_wheel_net
    );
    for (name, v) in [
        ("kinetic change ΔE_kin", e.kinetic_change),
        ("rotational change ΔE_rot", e.rotational_change),
        ("aerodynamic drag", e.aero),
        ("rolling resistance", e.rolling),
        ("grade", e.grade),
        ("friction front ∫T_f1·ω₁", e.friction_front),
        ("friction rear ∫T_f2·ω₂", e.friction_rear),
        ("tyre slip ∫−F_x(v − Rω)", e.slip),
        ("standstill constraint", e.standstill_clamp),
        ("wheel-hold constraint", e.wheel_hold),
    ] {
        println!("  = {name:<36} {v:>12.6}");
    }
    println!(
        "  residual {:.6} kJ ({:.2e} of the largest term)\n",
        s.energy_balance_residual_kj, s.energy_balance_rel_error
    );
    println!("| run | plant step (ms) | residual (kJ) | residual / largest term |");
    println!("|---|---:|---:|---:|");
    for (label, stop) in [
        ("WLTC 3b, series", false),
        ("hard stop 100 km/h z = 0.8 dry, series", true),
    ] {
        for dt in [1e-2, 1e-3, 1e-4] {
            let s = run(dt, stop)?;
            println!(
                "| {label} | {} | {:.3e} | {:.2e} |",
                dt * 1e3,
                s.energy_balance_residual_kj,
                s.energy_balance_rel_error
            );
        }
    }
    Ok(())
}
