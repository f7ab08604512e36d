//! `LossMap::from_csv_str` on any text must return a map or an error, never panic. A map it
//! returns must interpolate anywhere (inside, on the edges, outside, at ±∞ and NaN) without
//! panicking, and inside the table it must equal a plain bilinear interpolation of the CSV's
//! values (a reference computed here with a binary search; the map's O(1) lookup of uniform
//! axes must agree with it).
#![no_main]

use brakeblend::plant::motor::LossMap;
use libfuzzer_sys::fuzz_target;

/// Index of the cell `[axis[i], axis[i+1]]` holding `x` (inside the axis) and its weight.
fn reference_cell(axis: &[f64], x: f64) -> (usize, f64) {
    let i = axis.partition_point(|&a| a <= x).saturating_sub(1).min(axis.len() - 2);
    (i, (x - axis[i]) / (axis[i + 1] - axis[i]))
}

/// The loss values of the CSV, row-major, as the format defines them (the map accepted it).
fn values(text: &str) -> Vec<Vec<f64>> {
    text.lines()
        .map(|l| l.trim().trim_start_matches('\u{feff}'))
        .filter(|l| !l.is_empty())
        .skip(1)
        .map(|l| l.split(',').skip(1).map(|c| c.trim().parse().unwrap()).collect())
        .collect()
}

fuzz_target!(|data: &[u8]| {
    let text = String::from_utf8_lossy(data);
    let Ok(map) = LossMap::from_csv_str(&text, "fuzz.csv") else {
        return;
    };
    let (t, w) = (map.torque_axis().to_vec(), map.speed_axis().to_vec());
    let mut probes = vec![f64::NEG_INFINITY, -1e300, 0.0, 1e300, f64::INFINITY, f64::NAN];
    for axis in [&t, &w] {
        probes.extend_from_slice(axis);
        probes.extend(axis.windows(2).map(|p| 0.5 * (p[0] + p[1])));
    }
    for &x in &probes {
        for &y in &probes {
            let _ = map.loss_and_slopes(x, y);
        }
    }
    // Inside the table, at cell midpoints and at nodes (speeds ≥ 0: the map looks up |ω|).
    let table = values(&text);
    let scale = table.iter().flatten().fold(0.0_f64, |m, l| m.max(*l));
    let points = |axis: &[f64]| -> Vec<f64> {
        let mut p: Vec<f64> = axis.windows(2).map(|p| p[0] + 0.5 * (p[1] - p[0])).collect();
        p.extend_from_slice(&axis[1..axis.len() - 1]);
        p
    };
    for &x in &points(&t) {
        for &y in points(&w)
            .iter()
            .filter(|y| **y > 0.0 && **y > w[0] && **y < w[w.len() - 1])
        {
            if !(x > t[0] && x < t[t.len() - 1]) {
                continue;
            }
            let (i, ft) = reference_cell(&t, x);
            let (j, fw) = reference_cell(&w, y);
            let lo = table[i][j] + (table[i][j + 1] - table[i][j]) * fw;
            let hi = table[i + 1][j] + (table[i + 1][j + 1] - table[i + 1][j]) * fw;
            let expected = lo + (hi - lo) * ft;
            let got = map.loss(x, y);
            assert!(
                (got - expected).abs() <= 1e-9 * scale + 1e-300,
                "loss({x}, {y}) = {got}, bilinear interpolation gives {expected}"
            );
        }
    }
});
