//! Tables: the one place where the crate looks values up on a grid (the motor's loss map, the
//! NMPC's smooth copy of it, the battery's OCV and charge-limit curves, a drive cycle's
//! samples). Axes are strictly increasing (the callers validate them on input). A uniformly
//! spaced axis is looked up in O(1), any other by binary search, with the same result.

/// Relative tolerance under which an axis counts as uniformly spaced: every point within
/// 1e-9 × max(spacing, |first|, |last|) of x₀ + i·Δx.
pub const UNIFORM_TOL: f64 = 1e-9;

/// The spacing Δx of `points` (at least 2) if they are uniformly spaced within
/// [`UNIFORM_TOL`], else `None`.
pub fn uniform_step(points: &[f64]) -> Option<f64> {
    let n = points.len();
    if n < 2 {
        return None;
    }
    let dx = (points[n - 1] - points[0]) / (n - 1) as f64;
    let tol = UNIFORM_TOL * dx.abs().max(points[0].abs()).max(points[n - 1].abs());
    let uniform = dx > 0.0
        && points
            .iter()
            .enumerate()
            .all(|(i, &x)| (x - (points[0] + i as f64 * dx)).abs() <= tol);
    uniform.then_some(dx)
}

/// Index i (0 ≤ i ≤ n − 2) of the segment [x_i, x_{i+1}) of `points` holding `x`: the last
/// segment from x_{n−1} on, the first below x₀ (and for NaN). `step` is the axis's
/// [`uniform_step`]: with it the index is computed directly and kept only where it brackets
/// `x` (round-off at a node, or an axis uniform only within the tolerance), else searched.
pub fn segment(points: &[f64], step: Option<f64>, x: f64) -> usize {
    let last = points.len() - 2;
    if let Some(dx) = step {
        // `as usize` saturates: negative and NaN give 0.
        let mut i = (((x - points[0]) / dx) as usize).min(last);
        if i > 0 && x < points[i] {
            i -= 1;
        } else if i < last && x >= points[i + 1] {
            i += 1;
        }
        if (x >= points[i] && (i == last || x < points[i + 1])) || x.is_nan() || x < points[0] {
            return i;
        }
    }
    points.partition_point(|&p| p <= x).saturating_sub(1).min(last)
}

/// The cell of `x` for linear interpolation: (i, w) with the value y_i + w·(y_{i+1} − y_i);
/// clamped to the table's ends (w = 0 at or below x₀, w = 1 at or above x_{n−1}).
pub fn cell(points: &[f64], step: Option<f64>, x: f64) -> (usize, f64) {
    let n = points.len();
    if x <= points[0] {
        return (0, 0.0);
    }
    if x >= points[n - 1] {
        return (n - 2, 1.0);
    }
    let i = segment(points, step, x);
    (i, (x - points[i]) / (points[i + 1] - points[i]))
}

/// Linear interpolation of `ys` over the strictly increasing `xs` at `x`, clamped at the ends;
/// NaN for a NaN `x`.
pub fn interp(xs: &[f64], ys: &[f64], x: f64) -> f64 {
    if x.is_nan() {
        return f64::NAN;
    }
    let (i, w) = cell(xs, None, x);
    ys[i] + w * (ys[i + 1] - ys[i])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn uniform_lookup_equals_binary_search_between_and_at_the_nodes() {
        // A motor speed axis: 0 to 12 000 rpm in 48 steps (π/… spacing, not representable).
        let axis: Vec<f64> = (0..49).map(|j| 1256.6370614359173 * j as f64 / 48.0).collect();
        let h = uniform_step(&axis);
        assert!(h.is_some());
        for k in 0..5000 {
            let x = -5.0 + 1270.0 * k as f64 / 4999.0;
            assert_eq!(segment(&axis, h, x), segment(&axis, None, x), "x = {x}");
        }
        for (j, x) in axis.iter().enumerate() {
            assert_eq!(segment(&axis, h, *x), segment(&axis, None, *x), "node {j}");
            assert_eq!(segment(&axis, h, *x), j.min(47), "node {j}");
        }
        assert_eq!(segment(&axis, h, f64::NAN), 0);
    }

    #[test]
    fn uniform_within_tolerance_only_still_finds_the_right_segment() {
        // Epoch-like time stamps: uniform to 1e-9 of their size, but off by up to 2 samples.
        let t: Vec<f64> = (0..100)
            .map(|i| 1.7e9 + i as f64 + if i % 7 == 0 { 0.4 } else { 0.0 })
            .collect();
        let h = uniform_step(&t);
        assert!(h.is_some(), "1e-9 of 1.7e9 is 1.7 s");
        for k in 0..2000 {
            let x = 1.7e9 - 1.0 + 101.0 * k as f64 / 1999.0;
            assert_eq!(segment(&t, h, x), segment(&t, None, x), "x = {x}");
        }
    }

    #[test]
    fn non_uniform_axes_are_recognised() {
        assert_eq!(uniform_step(&[0.0, 1.0, 3.0]), None);
        assert_eq!(uniform_step(&[0.0, 1.0, 2.0]), Some(1.0));
        assert_eq!(uniform_step(&[5.0]), None);
    }

    #[test]
    fn interpolation_is_linear_clamped_and_nan_aware() {
        let (xs, ys) = ([0.0, 1.0, 3.0], [2.0, 3.0, 7.0]);
        assert_eq!(interp(&xs, &ys, 0.5), 2.5);
        assert_eq!(interp(&xs, &ys, 2.0), 5.0);
        assert_eq!(interp(&xs, &ys, 1.0), 3.0);
        assert_eq!(interp(&xs, &ys, -1.0), 2.0);
        assert_eq!(interp(&xs, &ys, 9.0), 7.0);
        assert!(interp(&xs, &ys, f64::NAN).is_nan());
        assert_eq!(cell(&xs, None, 3.0), (1, 1.0));
    }
}
