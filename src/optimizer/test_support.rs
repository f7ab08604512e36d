//! Checks the OCP test modules share (compiled for tests only): central differences of a
//! gradient, the entry-wise comparison of two Hessians, and the pieces of a generalised
//! Gauss-Newton Hessian rebuilt from its definition by differences (docs/nmpc.md §2.1):
//! ∇q of each inner quantity q from differences of a rollout, φ''(q) from differences of the
//! slope φ' the gradient uses, and second differences of the terms taken exactly.

/// ∂g/∂u (row-major, `u.len()` squared) by central differences of `gradient`, which writes
/// ∇J(u) into its second argument, with step `rel`·(1 + |u_k|) in decision k.
pub fn differenced_gradient(u: &[f64], rel: f64, mut gradient: impl FnMut(&[f64], &mut [f64])) -> Vec<f64> {
    let nd = u.len();
    let mut fd = vec![0.0; nd * nd];
    let (mut gp, mut gm) = (vec![0.0; nd], vec![0.0; nd]);
    for k in 0..nd {
        let step = rel * (1.0 + u[k].abs());
        let (mut up, mut um) = (u.to_vec(), u.to_vec());
        up[k] += step;
        um[k] -= step;
        gradient(&up, &mut gp);
        gradient(&um, &mut gm);
        for r in 0..nd {
            fd[r * nd + k] = (gp[r] - gm[r]) / (2.0 * step);
        }
    }
    fd
}

/// Every entry of `h` finite and within `tol` times the largest |entry| of `reference`
/// (finiteness first: a fold with f64::max would drop a NaN).
pub fn assert_entries_close(name: &str, h: &[f64], reference: &[f64], tol: f64) {
    assert!(h.iter().all(|v| v.is_finite()), "{name}: {h:?}");
    let scale = reference.iter().fold(0.0f64, |a, v| a.max(v.abs()));
    assert!(scale > 0.0, "{name}");
    let nd = (h.len() as f64).sqrt() as usize;
    for r in 0..nd {
        for k in 0..nd {
            let (a, b) = (h[r * nd + k], reference[r * nd + k]);
            assert!(
                (a - b).abs() <= tol * scale,
                "{name}: H[{r}][{k}]: {a} vs {b} (scale {scale})"
            );
        }
    }
}

/// Central differences of what a rollout reports: `quantities(u)` returns, for each inner
/// quantity q, its values along the horizon; the result is d[q][i][k] = ∂q_i/∂u_k, step
/// `rel`·(1 + |u_k|).
pub fn rollout_differences(u: &[f64], rel: f64, quantities: impl Fn(&[f64]) -> Vec<Vec<f64>>) -> Vec<Vec<Vec<f64>>> {
    let nd = u.len();
    let shape = quantities(u);
    let mut d: Vec<Vec<Vec<f64>>> = shape.iter().map(|q| vec![vec![0.0; nd]; q.len()]).collect();
    for k in 0..nd {
        let h = rel * (1.0 + u[k].abs());
        let (mut up, mut um) = (u.to_vec(), u.to_vec());
        up[k] += h;
        um[k] -= h;
        let (a, c) = (quantities(&up), quantities(&um));
        for q in 0..shape.len() {
            for i in 0..shape[q].len() {
                d[q][i][k] = (a[q][i] - c[q][i]) / (2.0 * h);
            }
        }
    }
    d
}

/// φ''(q) by central differences of the slope φ' at q, step h.
pub fn slope_derivative(slope: &dyn Fn(f64) -> f64, q: f64, h: f64) -> f64 {
    (slope(q + h) - slope(q - h)) / (2.0 * h)
}

/// hess += w·∇q∇qᵀ, `dq` the gradient of q (entry k: ∂q/∂u_k), row-major.
pub fn add_outer_dense(hess: &mut [f64], dq: &[f64], w: f64) {
    let nd = dq.len();
    for a in 0..nd {
        for c in 0..nd {
            hess[a * nd + c] += w * dq[a] * dq[c];
        }
    }
}

/// hess += ∇²f(u) by second central differences of step h, each entry from four values of f.
pub fn add_second_differences(hess: &mut [f64], u: &[f64], h: f64, f: impl Fn(&[f64]) -> f64) {
    let nd = u.len();
    for a in 0..nd {
        for c in 0..nd {
            let at = |sa: f64, sc: f64| {
                let mut v = u.to_vec();
                v[a] += sa;
                v[c] += sc;
                f(&v)
            };
            hess[a * nd + c] += (at(h, h) - at(h, -h) - at(-h, h) + at(-h, -h)) / (4.0 * h * h);
        }
    }
}

/// The exact Hessian's base points as the gradient pass of an NU-decision OCP kept them
/// ([`super::adjoint::kept_base_point`] of `lam` and `kept_u`) equal, to the bit, `fresh(i,
/// x_i, u_i, λ_{i+1})`, the stage Lagrangian's own gradient, at every stage i = 0..N of the
/// pass's states `x` and plan `u`; every decision slope (i < N) and the first two state slopes
/// (i > 0) non-zero, so that the comparison is not one of zeros.
pub fn assert_kept_base_points<const NX: usize, const NT: usize, const NU: usize>(
    name: &str,
    x: &[[f64; NX]],
    u: &[f64],
    lam: &[[f64; NX]],
    kept_u: &[[f64; NU]],
    fresh: impl Fn(usize, [f64; NX], [f64; NU], [f64; NX]) -> [f64; NT],
) {
    let n = u.len() / NU;
    for i in 0..=n {
        let (mut ui, mut lam_next) = ([0.0; NU], [0.0; NX]);
        if i < n {
            ui.copy_from_slice(&u[NU * i..NU * i + NU]);
            lam_next = lam[i + 1];
        }
        let g = fresh(i, x[i], ui, lam_next);
        if i < n {
            assert!(g[NX..].iter().all(|d| *d != 0.0), "{name}, stage {i}: {g:?}");
        }
        if i > 0 {
            assert!(g[..2].iter().all(|d| *d != 0.0), "{name}, stage {i}: {g:?}");
        }
        let kept = super::adjoint::kept_base_point::<NX, NT, NU>(n, i, lam, kept_u);
        assert_eq!(kept, g, "{name}, stage {i}");
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// On J = u₀²·u₁ + 3u₁² (hand Hessian [[2u₁, 2u₀], [2u₀, 6]]): the differenced gradient, the
    /// second differences and the rollout differences give it; the outer product and the slope
    /// derivative by hand; the comparison rejects a NaN and a wrong entry.
    #[test]
    fn the_difference_helpers_give_hand_values() {
        let u = [1.5, -2.0];
        let hand = [2.0 * u[1], 2.0 * u[0], 2.0 * u[0], 6.0];
        let fd = differenced_gradient(&u, 1e-5, |u, g| {
            g[0] = 2.0 * u[0] * u[1];
            g[1] = u[0] * u[0] + 6.0 * u[1];
        });
        assert_entries_close("gradient", &fd, &hand, 1e-8);
        let mut h2 = vec![0.0; 4];
        add_second_differences(&mut h2, &u, 1e-3, |u| u[0] * u[0] * u[1] + 3.0 * u[1] * u[1]);
        assert_entries_close("second differences", &h2, &hand, 1e-6);
        let d = rollout_differences(&u, 1e-4, |u| vec![vec![u[0] * u[1], 2.0 * u[1]]]);
        assert_eq!((d.len(), d[0].len(), d[0][0].len()), (1, 2, 2));
        for (got, want) in [
            (d[0][0][0], u[1]),
            (d[0][0][1], u[0]),
            (d[0][1][0], 0.0),
            (d[0][1][1], 2.0),
        ] {
            assert!((got - want).abs() < 1e-9, "{got} vs {want}");
        }
        let mut outer = vec![1.0; 4];
        add_outer_dense(&mut outer, &[2.0, -3.0], 0.5);
        assert_eq!(outer, vec![3.0, -2.0, -2.0, 5.5]);
        let s = slope_derivative(&|q: f64| q * q * q, 2.0, 1e-4);
        assert!((s - 12.0).abs() < 1e-6, "{s}");
        let nan = std::panic::catch_unwind(|| assert_entries_close("nan", &[f64::NAN, 0.0, 0.0, 6.0], &hand, 1.0));
        assert!(nan.is_err());
        let off = std::panic::catch_unwind(|| assert_entries_close("off", &[-4.0, 3.0, 3.0, 6.1], &hand, 1e-3));
        assert!(off.is_err());
    }
}
