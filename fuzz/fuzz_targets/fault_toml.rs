//! `fault::parse` on any text must return a fault schedule or an error, never panic. A
//! schedule it accepts must leave the car able to stop (issue 10: braking is never lost): a
//! short hard stop (40 km/h, z = 0.6, dry, `series`, 2 ms plant step) with those faults either
//! refuses the run with an error or stops the car, with a finite stopping distance.
#![no_main]

use brakeblend::config::VehicleConfig;
use brakeblend::settings::{SimSettings, StopSpec};
use brakeblend::sim::run_stop;
use brakeblend::strategy::StrategyKind;
use brakeblend::vehicle_model::VehicleModel;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let text = String::from_utf8_lossy(data);
    let Ok(faults) = brakeblend::fault::parse(&text, "fuzz.toml") else {
        return;
    };
    let car = VehicleConfig::default();
    let settings = SimSettings {
        faults,
        plant_dt_s: 2e-3,
        record: false,
        ..SimSettings::default()
    };
    let spec = StopSpec {
        from_kmh: 40.0,
        intensity: 0.6,
        ..StopSpec::default()
    };
    let model = VehicleModel::new(&car, settings.road).unwrap();
    let mut strategy = StrategyKind::Series.build(&model);
    let Ok(out) = run_stop(&car, &spec, strategy.as_mut(), &settings) else {
        return;
    };
    let stop = out.summary.stop.expect("a stop run has a stop section");
    assert!(stop.stopped, "the car did not stop with faults {:?}", settings.faults);
    assert!(stop.stopping_distance_m.is_finite() && stop.stopping_distance_m > 0.0);
});
