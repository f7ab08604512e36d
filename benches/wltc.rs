//! Whole WLTC 3b run (1800 s simulated, 1 ms plant, 100 Hz recording) for each baseline strategy.
//! Target (issue 2): > 2000× real time, i.e. < 0.9 s per run with `series` on 2 cores.
//!
//! `cargo bench --bench wltc`

use brakeblend::config::VehicleConfig;
use brakeblend::cycle::Cycle;
use brakeblend::plant::Plant;
use brakeblend::sim::{run_cycle, SimSettings};
use brakeblend::strategy::StrategyKind;
use brakeblend::vehicle_model::VehicleModel;
use criterion::{criterion_group, criterion_main, Criterion};

fn wltc(c: &mut Criterion) {
    let car = VehicleConfig::default();
    let cycle = Cycle::embedded("wltc3b").unwrap();
    let settings = SimSettings::default();
    let plant = Plant::new(&car, settings.road).unwrap();
    let mut group = c.benchmark_group("wltc3b");
    group.sample_size(10);
    for kind in StrategyKind::BASELINES {
        group.bench_function(kind.name(), |b| {
            b.iter(|| {
                let mut s = kind.build(&VehicleModel::of(&plant));
                run_cycle(&car, &cycle, s.as_mut(), &settings).unwrap()
            })
        });
    }
    group.finish();
}

criterion_group!(benches, wltc);
criterion_main!(benches);
