//! `Cycle::from_csv_str` on any text must return a cycle or an error, never panic. A cycle it
//! returns must answer every query without panicking, and answer it right: between two samples
//! `speed_at` lies between their speeds and `acceleration_at` is their segment's slope (the
//! O(1) lookup of uniformly spaced cycles must agree with the definition).
#![no_main]

use brakeblend::cycle::Cycle;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let text = String::from_utf8_lossy(data);
    let Ok(c) = Cycle::from_csv_str(&text, "fuzz.csv") else {
        return;
    };
    let (t, v) = (c.time_s(), c.speed_mps());
    let (t0, t1) = (t[0], t[t.len() - 1]);
    for x in [
        f64::NEG_INFINITY,
        -1.0,
        t0,
        0.5 * (t0 + t1),
        t1,
        t1 + 1.0,
        f64::INFINITY,
        f64::NAN,
    ] {
        let _ = c.speed_at(x);
        let _ = c.acceleration_at(x);
    }
    let _ = c.summary();
    for i in 0..t.len() - 1 {
        let slope = (v[i + 1] - v[i]) / (t[i + 1] - t[i]);
        let a = c.acceleration_at(t[i]);
        assert!(
            a == slope || (a - slope).abs() <= 1e-9 * slope.abs(),
            "acceleration_at({}) = {a}, segment {i} has slope {slope}",
            t[i]
        );
        let mid = t[i] + 0.5 * (t[i + 1] - t[i]);
        if mid > t[i] && mid < t[i + 1] {
            let s = c.speed_at(mid);
            let (lo, hi) = (v[i].min(v[i + 1]), v[i].max(v[i + 1]));
            let tol = 1e-12 * hi;
            assert!(
                s >= lo - tol && s <= hi + tol,
                "speed_at({mid}) = {s}, outside segment {i}'s speeds [{lo}, {hi}]"
            );
        }
    }
});
