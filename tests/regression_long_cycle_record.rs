//! Regression: a cycle file with a huge duration aborted the process. `sim::simulate`
//! reserved the whole recorded series up front from the cycle's duration, so
//! `time_s,speed_kmh\n0,0\n1e12,0\n` (a valid cycle) made `brakeblend run --cycle` die with
//! "memory allocation of 23200000000000464 bytes failed" (and `n_control * per_control`
//! could overflow). Found reviewing what the `cycle_csv` fuzz target's accepted inputs do
//! downstream. Fixed in `ClosedLoop::simulate` (src/sim/mod.rs): a recorded run of more than
//! `MAX_RECORDED_SAMPLES` samples is an `Error::Usage` (exit status 2) before it starts.

use brakeblend::config::VehicleConfig;
use brakeblend::cycle::Cycle;
use brakeblend::error::Error;
use brakeblend::plant::Plant;
use brakeblend::sim::{run_cycle, SimSettings, MAX_RECORDED_SAMPLES};
use brakeblend::strategy::StrategyKind;
use brakeblend::vehicle_model::VehicleModel;

/// A day recorded at 100 Hz still fits.
const _: () = assert!(MAX_RECORDED_SAMPLES >= 100 * 3600 * 24);

/// The exact input.
const INPUT: &str = "time_s,speed_kmh\n0,0\n1e12,0\n";

fn run(text: &str) -> brakeblend::Result<usize> {
    let car = VehicleConfig::default();
    let settings = SimSettings::default();
    let plant = Plant::new(&car, settings.road).unwrap();
    let mut s = StrategyKind::Series.build(&VehicleModel::of(&plant));
    let cycle = Cycle::from_csv_str(text, "long.csv").unwrap();
    run_cycle(&car, &cycle, s.as_mut(), &settings).map(|o| o.series.len())
}

#[test]
fn a_huge_recorded_run_is_a_usage_error() {
    // A time beyond a week (the fuzzer's 1e12 s, or 1e300 s) is refused when the cycle is read
    // (issue 10), naming the line.
    for text in [INPUT, "time_s,speed_kmh\n0,0\n1e300,0\n"] {
        let e = Cycle::from_csv_str(text, "long.csv").unwrap_err().to_string();
        assert!(
            e.contains("long.csv")
                && e.contains("line 3")
                && e.contains("one week")
                && e.contains("after the first sample"),
            "{e}"
        );
    }
    // Within a week but more samples than the recorder holds: a usage error before any work.
    for text in ["time_s,speed_kmh\n0,0\n100001,0\n", "time_s,speed_kmh\n0,0\n600000,0\n"] {
        match run(text) {
            Err(Error::Usage(m)) => assert!(m.contains("samples") && m.contains("--record-hz"), "{m}"),
            other => panic!("{text:?}: expected a usage error, got {other:?}"),
        }
    }
}

#[test]
fn a_long_but_feasible_run_still_records() {
    // 10 s at 100 Hz: 1000 samples, far under the limit.
    assert_eq!(run("time_s,speed_kmh\n0,0\n10,0\n").unwrap(), 1000);
}
