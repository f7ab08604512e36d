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

/// Column `a` of Z_i = ∂(x_i, u_i)/∂u: (S_i[:, a], 1 at stage i's own decision a).
#[inline(always)]
fn zcol<const NX: usize, const NT: usize, const NU: usize>(
    sens: &[[f64; NX]],
    nd: usize,
    i: usize,
    a: usize,
) -> [f64; NT] {
    let mut z = [0.0; NT];
    if a < NU * i {
        z[..NX].copy_from_slice(&sens[i * nd + a]);
    } else if a < NU * i + NU {
        z[NX + a - NU * i] = 1.0;
    }
    z
}

/// The exact Hessian d²J/du² (row-major ND × ND, overwritten) by the second-order adjoint
/// identity d²J/du² = Σ_i Z_iᵀ·∇²L_i·Z_i, with L_i = ℓ_i(x_i, u_i) + λ_{i+1}ᵀ·Φ(x_i, u_i) the
/// stage Lagrangian under the gradient pass's adjoints `lam` (λ_0..λ_N), and Z_i from the
/// sensitivities `sens` (as [`sensitivities`] leaves them). `lagrangian_gradient(i, x, u,
/// λ_{i+1})` is ∇L_i in (x, u), exact (dual numbers); for i = N it is ∇ℓ_N(x) (u and λ zero).
/// Each NT × NT ∇²L_i is forward differences of it (step 1e-6·(1 + |·|)), symmetrised: only
/// its decision columns at stage 0 (x_0 is fixed) and its state columns at N, so NT·N
/// evaluations in all. The differences' base point ∇L_i(x_i, u_i) is not evaluated again:
/// the gradient pass has it. Its state part is the adjoint λ_i (∂L_i/∂x_i is the backward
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
                let h = 1e-6 * (1.0 + xi[k].abs());
                xp[k] += h;
                h
            } else {
                let h = 1e-6 * (1.0 + ui[k - NX].abs());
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
        // Z_i's columns are nonzero for the decisions of stages ≤ i only.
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
