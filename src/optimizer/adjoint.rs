//! Horizon-structure kernels shared by the OCPs with several decisions per stage
//! ([`super::actuator_ocp`], [`super::bbw_ocp`]): forward sensitivities of the states to the
//! decisions, the exact Hessian by the second-order adjoint identity, and the curvature of
//! the decisions' stage-to-stage variation terms.
//!
//! A horizon of N stages x_{i+1} = Φ(x_i, u_i), NX states and NU decisions per stage
//! (NT = NX + NU tangents), decisions stored stage by stage (u_{i,0}, …, u_{i,NU−1}), ND = NU·N.
//! `jac[i]` is the stage Jacobian [A_i | B_i] = ∂Φ/∂(x_i, u_i) (NX rows of NT), `sens` the
//! (N + 1) row blocks S_i = ∂x_i/∂u of ND columns each (S_0 = 0).

// Kernels over state, tangent and decision indices: indexed loops read like the formulas.
#![allow(clippy::needless_range_loop)]

/// S_{i+1} = A_i·S_i for the decisions of stages before i, B_i's columns for stage i's, zero
/// for the later ones (row block i + 1 of `sens`, `nd` columns).
pub fn propagate<const NX: usize, const NT: usize, const NU: usize>(
    jac: &[[f64; NT]; NX],
    sens: &mut [[f64; NX]],
    nd: usize,
    i: usize,
) {
    debug_assert_eq!(NX + NU, NT);
    for j in 0..NU * i {
        let sj = sens[i * nd + j];
        let mut out = [0.0; NX];
        for r in 0..NX {
            let mut v = 0.0;
            for k in 0..NX {
                v += jac[r][k] * sj[k];
            }
            out[r] = v;
        }
        sens[(i + 1) * nd + j] = out;
    }
    for q in 0..NU {
        let mut col = [0.0; NX];
        for r in 0..NX {
            col[r] = jac[r][NX + q];
        }
        sens[(i + 1) * nd + NU * i + q] = col;
    }
    for j in NU * (i + 1)..nd {
        sens[(i + 1) * nd + j] = [0.0; NX];
    }
}

/// Every S_i from the stage Jacobians `jac` (N of them), into `sens`.
pub fn sensitivities<const NX: usize, const NT: usize, const NU: usize>(
    jac: &[[[f64; NT]; NX]],
    sens: &mut [[f64; NX]],
    n: usize,
) {
    let nd = NU * n;
    for j in 0..nd {
        sens[j] = [0.0; NX];
    }
    for i in 0..n {
        propagate::<NX, NT, NU>(&jac[i], sens, nd, i);
    }
}

/// Column `a` of Z_i = ∂(x_i, u_i)/∂u: (S_i[:, a], 1 at stage i's own decision a), for the
/// decisions of stages ≤ i (a < NU·(i + 1)): a later stage's column is zero, and
/// [`exact_hessian`] does not ask for it.
#[inline(always)]
fn zcol<const NX: usize, const NT: usize, const NU: usize>(
    sens: &[[f64; NX]],
    nd: usize,
    i: usize,
    a: usize,
) -> [f64; NT] {
    debug_assert!(a < NU * i + NU, "Z_i has no column for a later stage's decision");
    let mut z = [0.0; NT];
    if a < NU * i {
        z[..NX].copy_from_slice(&sens[i * nd + a]);
    } else {
        z[NX + a - NU * i] = 1.0;
    }
    z
}

/// The exact Hessian d²J/du² (row-major ND × ND, overwritten) by the second-order adjoint
/// identity d²J/du² = Σ_i Z_iᵀ·∇²L_i·Z_i, with L_i = ℓ_i(x_i, u_i) + λ_{i+1}ᵀ·Φ(x_i, u_i) the
/// stage Lagrangian under the gradient pass's adjoints `lam` (λ_0..λ_N), and Z_i from the
/// sensitivities `sens` (as [`sensitivities`] leaves them). `lagrangian_gradient(i, x, u,
/// λ_{i+1})` is ∇L_i in (x, u), exact (dual numbers); for i = N it is ∇ℓ_N(x) (u and λ zero).
/// Each NT × NT ∇²L_i is forward differences of it (step 1e-6·(1 + |·|),
/// [`STAGE_DIFFERENCE_STEP`]), symmetrised: only its decision columns at stage 0 (x_0 is
/// fixed) and its state columns at N, so NT·N evaluations in all. The differences' base
/// point ∇L_i(x_i, u_i) is not evaluated again: the gradient pass has it. Its state part is the adjoint λ_i (∂L_i/∂x_i is the backward
/// sweep's λ_i, the slip terms ℓ_i included), its decision part `kept_decisions[i]`
/// (= ∂L_i/∂u_i without the variation terms, i < N; zero at N), both to the bit what
/// `lagrangian_gradient` returns there (each OCP's test checks it). Terms of J outside the
/// stage Lagrangians (the variation terms) are the caller's to add.
#[allow(clippy::too_many_arguments)]
pub fn exact_hessian<const NX: usize, const NT: usize, const NU: usize>(
    n: usize,
    x: &[[f64; NX]],
    u: &[f64],
    lam: &[[f64; NX]],
    kept_decisions: &[[f64; NU]],
    sens: &[[f64; NX]],
    lagrangian_gradient: impl Fn(usize, [f64; NX], [f64; NU], [f64; NX]) -> [f64; NT],
    hess: &mut [f64],
) {
    let nd = NU * n;
    hess[..nd * nd].iter_mut().for_each(|h| *h = 0.0);
    for i in 0..=n {
        let xi = x[i];
        let mut ui = [0.0; NU];
        if i < n {
            ui.copy_from_slice(&u[NU * i..NU * i + NU]);
        }
        let lam_next = if i < n { lam[i + 1] } else { [0.0; NX] };
        let ks = if i == 0 {
            NX..NT
        } else if i == n {
            0..NX
        } else {
            0..NT
        };
        let g0 = kept_base_point::<NX, NT, NU>(n, i, lam, kept_decisions);
        let mut hs = [[0.0; NT]; NT];
        for k in ks.clone() {
            let (mut xp, mut up) = (xi, ui);
            let h = if k < NX {
                let h = difference_step(STAGE_DIFFERENCE_STEP, xi[k]);
                xp[k] += h;
                h
            } else {
                let h = difference_step(STAGE_DIFFERENCE_STEP, ui[k - NX]);
                up[k - NX] += h;
                h
            };
            let gk = lagrangian_gradient(i, xp, up, lam_next);
            for r in 0..NT {
                hs[r][k] = (gk[r] - g0[r]) / h;
            }
        }
        for r in ks.clone() {
            for c in ks.start..r {
                let v = 0.5 * (hs[r][c] + hs[c][r]);
                hs[r][c] = v;
                hs[c][r] = v;
            }
        }
        // Z_i's columns are nonzero for the decisions of stages ≤ i only (at N, for all of
        // them). Only work is saved: more columns would add Z_i's zero columns.
        let cols = if i < n { NU * i + NU } else { nd };
        for a in 0..cols {
            let za = zcol::<NX, NT, NU>(sens, nd, i, a);
            let mut hza = [0.0; NT];
            for r in ks.clone() {
                for c in ks.clone() {
                    hza[r] += hs[r][c] * za[c];
                }
            }
            for b in 0..=a {
                let zb = zcol::<NX, NT, NU>(sens, nd, i, b);
                let v: f64 = ks.clone().map(|r| zb[r] * hza[r]).sum();
                hess[a * nd + b] += v;
                if b != a {
                    hess[b * nd + a] += v;
                }
            }
        }
    }
}

/// Relative forward-difference step of [`exact_hessian`]'s stage Hessians: the step at x is
/// [`difference_step`]`(STAGE_DIFFERENCE_STEP, x)`.
pub const STAGE_DIFFERENCE_STEP: f64 = 1e-6;

/// A forward-difference step at x: `scale`·(1 + |x|), > 0 for `scale` > 0 (relative for
/// |x| ≫ 1, absolute near zero, where a zero decision, the torque box's upper bound, is the
/// commonest point). Same units as x.
#[inline(always)]
pub fn difference_step(scale: f64, x: f64) -> f64 {
    scale * (1.0 + x.abs())
}

/// ∇L_i(x_i, u_i) as the gradient pass kept it: (λ_i, `kept_decisions[i]`), (λ_N, 0) at N
/// (see [`exact_hessian`]).
#[inline(always)]
pub fn kept_base_point<const NX: usize, const NT: usize, const NU: usize>(
    n: usize,
    i: usize,
    lam: &[[f64; NX]],
    kept_decisions: &[[f64; NU]],
) -> [f64; NT] {
    debug_assert_eq!(NX + NU, NT);
    let mut g = [0.0; NT];
    g[..NX].copy_from_slice(&lam[i]);
    if i < n {
        g[NX..].copy_from_slice(&kept_decisions[i]);
    }
    g
}

/// Adds stage i's variation terms φ_q(u_{i,q} − u_{i−1,q}) to `hess` (`nd` × `nd`, row-major),
/// `curvature[q]` = φ_q'' at the stage's difference: w on the diagonal entries of u_{i,q} and,
/// for i > 0, of u_{i−1,q}, and −w on their two cross entries (u_{−1} is a fixed parameter, so
/// stage 0 adds only its diagonal).
pub fn add_variation_curvature<const NU: usize>(hess: &mut [f64], nd: usize, i: usize, curvature: [f64; NU]) {
    for (q, &w) in curvature.iter().enumerate() {
        let a = NU * i + q;
        hess[a * nd + a] += w;
        if i > 0 {
            let b = a - NU;
            hess[b * nd + b] += w;
            hess[a * nd + b] -= w;
            hess[b * nd + a] -= w;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_stage_difference_step_is_positive_relative_and_absolute_near_zero() {
        let h = |x| difference_step(STAGE_DIFFERENCE_STEP, x);
        assert_eq!(h(0.0), 1e-6);
        assert_eq!(h(1.0), 2e-6);
        for x in [-50.0, 50.0] {
            assert!((h(x) - 51e-6).abs() < 1e-20, "step at {x}: {}", h(x));
        }
    }

    /// A stage Jacobian [A_i | B_i] with entries of both signs, distinct per stage.
    fn jacobian<const NX: usize, const NT: usize>(i: usize) -> [[f64; NT]; NX] {
        let mut j = [[0.0; NT]; NX];
        for (r, row) in j.iter_mut().enumerate() {
            for (c, e) in row.iter_mut().enumerate() {
                *e = (1.3 * (i * NT * NX + r * NT + c) as f64 + 0.7).sin();
            }
        }
        j
    }

    /// S_i = ∂x_i/∂u from [`sensitivities`] against the rollout of the affine horizon
    /// x_{i+1} = A_i·x_i + B_i·u_i from x_0 = 0 under each unit decision e_a (whose states are
    /// S_i's column a, a different computation), and causal: exactly zero for the decisions of
    /// stages ≥ i. The buffer starts as NaN, so every entry must be written.
    #[test]
    fn sensitivities_are_the_affine_rollouts_states_and_causal() {
        const NX: usize = 3;
        const NU: usize = 2;
        const NT: usize = NX + NU;
        let n = 5;
        let nd = NU * n;
        let jac: Vec<[[f64; NT]; NX]> = (0..n).map(jacobian::<NX, NT>).collect();
        let mut sens = vec![[f64::NAN; NX]; (n + 1) * nd];
        sensitivities::<NX, NT, NU>(&jac, &mut sens, n);
        for a in 0..nd {
            let mut x = [0.0; NX];
            for i in 0..=n {
                let s = sens[i * nd + a];
                if a >= NU * i {
                    assert_eq!(s, [0.0; NX], "S_{i} column {a} (a decision of stage {})", a / NU);
                } else {
                    for r in 0..NX {
                        assert!(
                            (s[r] - x[r]).abs() < 1e-12,
                            "S_{i}[{r}, {a}] = {} against {}",
                            s[r],
                            x[r]
                        );
                    }
                }
                if i < n {
                    let mut next = [0.0; NX];
                    for r in 0..NX {
                        // B_i·e_a: B_i's column q where a is stage i's decision q.
                        let unit = if a / NU == i { jac[i][r][NX + a % NU] } else { 0.0 };
                        next[r] = (0..NX).map(|k| jac[i][r][k] * x[k]).sum::<f64>() + unit;
                    }
                    x = next;
                }
            }
        }
    }

    // A small nonlinear horizon with NX = 2, NU = 1, written out by hand, for the Hessian
    // kernel's own test: Φ(x, u) = (x₀ + 0.3·x₁·u + 0.2·u², x₁ + 0.5·sin(x₀)·u − 0.1·x₀),
    // ℓ_i = x₀² + 0.5·x₁·u + u⁴/4 (i < N), ℓ_N = x₀²·x₁ + x₁².
    fn phi(x: [f64; 2], u: f64) -> [f64; 2] {
        [
            x[0] + 0.3 * x[1] * u + 0.2 * u * u,
            x[1] + 0.5 * x[0].sin() * u - 0.1 * x[0],
        ]
    }
    fn phi_jacobian(x: [f64; 2], u: f64) -> [[f64; 3]; 2] {
        [
            [1.0, 0.3 * u, 0.3 * x[1] + 0.4 * u],
            [0.5 * x[0].cos() * u - 0.1, 1.0, 0.5 * x[0].sin()],
        ]
    }
    fn stage_cost(x: [f64; 2], u: f64) -> f64 {
        x[0] * x[0] + 0.5 * x[1] * u + u.powi(4) / 4.0
    }
    fn stage_cost_gradient(x: [f64; 2], u: f64) -> [f64; 3] {
        [2.0 * x[0], 0.5 * u, 0.5 * x[1] + u.powi(3)]
    }
    fn terminal_gradient(x: [f64; 2]) -> [f64; 2] {
        [2.0 * x[0] * x[1], x[0] * x[0] + 2.0 * x[1]]
    }
    fn rollout(x0: [f64; 2], u: &[f64]) -> Vec<[f64; 2]> {
        let mut x = vec![x0];
        for &ui in u {
            x.push(phi(*x.last().unwrap(), ui));
        }
        x
    }
    fn total_cost(x0: [f64; 2], u: &[f64]) -> f64 {
        let x = rollout(x0, u);
        let n = u.len();
        let xn = x[n];
        (0..n).map(|i| stage_cost(x[i], u[i])).sum::<f64>() + xn[0] * xn[0] * xn[1] + xn[1] * xn[1]
    }

    /// [`exact_hessian`] on the hand-written horizon above against central second differences
    /// of its total cost J(u) (an independent computation: no adjoint, no sensitivities), at a
    /// point with decisions of both signs and a non-zero start, into a NaN-filled buffer of
    /// exactly N × N. The base points are the backward sweep's adjoints and ∂L_i/∂u_i,
    /// `lagrangian_gradient` the exact ∇(ℓ_i + λ_{i+1}ᵀΦ). The kernel's forward differences
    /// leave errors of order 10⁻⁶ of the largest entry, the second differences (h = 10⁻⁴)
    /// of order 10⁻⁸; a dropped stage or a stage under the wrong adjoint moves entries by
    /// their own size.
    #[test]
    fn the_exact_hessian_is_the_second_differences_of_the_cost() {
        let n = 4;
        let x0 = [0.7, -0.4];
        let u = [0.8, -0.5, 1.1, -0.9];
        let x = rollout(x0, &u);
        let jac: Vec<[[f64; 3]; 2]> = (0..n).map(|i| phi_jacobian(x[i], u[i])).collect();
        let mut lam = vec![[0.0; 2]; n + 1];
        lam[n] = terminal_gradient(x[n]);
        let mut kept = vec![[0.0; 1]; n];
        for i in (0..n).rev() {
            let (l, a) = (stage_cost_gradient(x[i], u[i]), jac[i]);
            for k in 0..2 {
                lam[i][k] = l[k] + a[0][k] * lam[i + 1][0] + a[1][k] * lam[i + 1][1];
            }
            kept[i] = [l[2] + a[0][2] * lam[i + 1][0] + a[1][2] * lam[i + 1][1]];
        }
        let lagrangian_gradient = |i: usize, xi: [f64; 2], ui: [f64; 1], ln: [f64; 2]| -> [f64; 3] {
            if i == n {
                let g = terminal_gradient(xi);
                return [g[0], g[1], 0.0];
            }
            let (l, a) = (stage_cost_gradient(xi, ui[0]), phi_jacobian(xi, ui[0]));
            [0, 1, 2].map(|k| l[k] + a[0][k] * ln[0] + a[1][k] * ln[1])
        };
        let mut sens = vec![[f64::NAN; 2]; (n + 1) * n];
        sensitivities::<2, 3, 1>(&jac, &mut sens, n);
        let mut hess = vec![f64::NAN; n * n];
        exact_hessian::<2, 3, 1>(n, &x, &u, &lam, &kept, &sens, lagrangian_gradient, &mut hess);
        let h = 1e-4;
        let j = |da: usize, sa: f64, db: usize, sb: f64| {
            let mut v = u;
            v[da] += sa * h;
            v[db] += sb * h;
            total_cost(x0, &v)
        };
        let mut scale: f64 = 0.0;
        let mut reference = vec![0.0; n * n];
        for a in 0..n {
            for b in 0..n {
                let d =
                    (j(a, 1.0, b, 1.0) - j(a, 1.0, b, -1.0) - j(a, -1.0, b, 1.0) + j(a, -1.0, b, -1.0)) / (4.0 * h * h);
                reference[a * n + b] = d;
                scale = scale.max(d.abs());
            }
        }
        assert!(scale > 0.5, "a degenerate test horizon: largest |∂²J| {scale}");
        for a in 0..n {
            for b in 0..n {
                let (got, want) = (hess[a * n + b], reference[a * n + b]);
                assert!(
                    (got - want).abs() < 1e-5 * scale,
                    "∂²J/∂u_{a}∂u_{b}: {got} against {want} (scale {scale})"
                );
            }
        }
    }
}
