//! Regression: `Cycle::speed_at` and `acceleration_at` used the wrong segment for cycles whose
//! samples are uniform only within the uniform-spacing tolerance, which is 1e-9 of the *time*
//! (1.7 s for epoch time stamps). The O(1) lookup guessed a sample index and corrected it by
//! at most one, so after a gap in a 10 Hz log stamped with epoch seconds it interpolated on a
//! segment several samples away (found by the `cycle_csv` fuzz target's check that
//! `speed_at` between two samples lies between their speeds). Fixed in `Cycle::segment`
//! (src/cycle.rs): the guess is kept only where it brackets `t`, else it binary-searches.

use brakeblend::cycle::Cycle;

/// The fuzz target's input, minimised: 10 samples 1 s apart at t = 1e10 s, then one 11 s
/// later; speed = sample number, m/s.
const FUZZ_INPUT: &str = "time_s,speed_mps
10000000000,0
10000000001,1
10000000002,2
10000000003,3
10000000004,4
10000000005,5
10000000006,6
10000000007,7
10000000008,8
10000000009,9
10000000020,10
";

#[test]
fn fuzz_input_interpolates_on_the_right_segment() {
    let c = Cycle::from_csv_str(FUZZ_INPUT, "fuzz.csv").unwrap();
    // Was 4 (segment 4's start): the guess 5 was corrected one sample the wrong way.
    assert_eq!(c.speed_at(1e10 + 5.5), 5.5);
    for i in 0..9 {
        let t = 1e10 + i as f64 + 0.5;
        assert_eq!(c.speed_at(t), i as f64 + 0.5, "t = {t}");
        assert_eq!(c.acceleration_at(t), 1.0, "t = {t}");
    }
    // The last segment: 1 m/s over 11 s.
    assert_eq!(c.speed_at(1e10 + 14.5), 9.5);
    assert!((c.acceleration_at(1e10 + 14.5) - 1.0 / 11.0).abs() < 1e-15);
}

/// A 10 Hz log with epoch time stamps and a 1 s dropout: speed = time since the start (m/s),
/// so the right answer is known everywhere.
#[test]
fn epoch_stamped_log_with_a_dropout() {
    let t0 = 1.7e9;
    let mut text = String::from("time_s,speed_mps\n");
    for k in (0..=100).filter(|k| !(11..=19).contains(k)) {
        text.push_str(&format!("{:.1},{:.1}\n", t0 + 0.1 * k as f64, 0.1 * k as f64));
    }
    let c = Cycle::from_csv_str(&text, "log.csv").unwrap();
    assert_eq!(c.time_s().len(), 92);
    for k in 0..100 {
        let dt = 0.1 * k as f64 + 0.05;
        let v = c.speed_at(t0 + dt);
        // Was 5.3 at 5.05 s: interpolated (and clamped) on the segment 5.3–5.4 s.
        assert!((v - dt).abs() < 1e-6, "speed_at(t0 + {dt}) = {v}");
        let a = c.acceleration_at(t0 + dt);
        assert!((a - 1.0).abs() < 1e-5, "acceleration_at(t0 + {dt}) = {a}");
    }
}
