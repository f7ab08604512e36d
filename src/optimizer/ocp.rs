//! The discrete optimal-control problem of SPEC §5.1: cost, exact gradient by a backward
//! (adjoint) sweep, and a Gauss-Newton Hessian. Units here are N·m for the decision; the
//! solver works in the scaled variable z = T_m / [`TORQUE_SCALE_NM`].
//!
//! With u_i = T_m(k+i), i = 0..N−1, u_{−1} = T_m(k−1) (the last command), x_0 the measured
//! state, x_{i+1} = Φ(x_i, u_i) ([`PredictionModel::step`]) and the corrected outputs
//! y_i = x_i + e for i ≥ 1 (y_0 = x_0; e is the one-step prediction error, zero when error
//! feedback is off):
//!
//! ```text
//! J(u) = w_u Σ_{i=0}^{N−1} (√((u_i − u_{i−1})² + ε²) − ε)          torque variation
//!      + w_s Σ_{i=1}^{N}   s₁(y_i)²                                  front slip
//!      − w_P Σ_{i=0}^{N−1} P_reg(u_i, y_i)                           regenerated power
//!      + ρ_s Σ_{i=1}^{N}   sp((−s_max − s₁(y_i))/s_max)²             soft slip limit
//!      + ρ_I·w_P·V_acc·I_ref Σ_{i=0}^{N−1} sp((I_chg,i − I_max)/I_ref)²   soft current limit
//! ```
//!
//! with I_chg,i = P_reg(u_i, y_i)/V_acc (charging current, A, V_acc = OCV held over the
//! horizon), I_ref = max(I_max, [`CURRENT_REF_FLOOR_A`]) and the smooth positive part
//! sp(g) = ½·(g + √(g² + τ²)), τ = [`CostConfig::penalty_smoothing`] (a C² stand-in for max(0, g): a
//! Newton method stalls on the curvature jump of max(0, g)² when several stages sit on their
//! limit). The box T_min ≤ u_i ≤ 0 is left to the solver.

// Numerical kernels over stage, state and horizon indices: indexed loops read like the
// formulas in the docs.
#![allow(clippy::needless_range_loop)]

use super::adjoint::difference_step;
use super::dual::{Dual, Real, D4};
use super::model::{PredictionModel, PredictionScheme};
use serde::{Deserialize, Serialize};

/// Decision scaling: z = T_m / 100 N·m, so a full regen torque is O(1).
pub const TORQUE_SCALE_NM: f64 = 100.0;
/// Floor of the current normalisation I_ref = max(I_max, this), A (keeps I_max = 0 finite).
pub const CURRENT_REF_FLOOR_A: f64 = 10.0;
/// Smooth positive part sp(g) = ½(g + √(g² + τ²)) and its derivative.
#[inline(always)]
pub(crate) fn smooth_pos(g: f64, tau: f64) -> (f64, f64) {
    let r = (g * g + tau * tau).sqrt();
    (0.5 * (g + r), 0.5 * (1.0 + g / r))
}

/// d²/dg² of sp(g)², = 2·(sp'² + sp·sp''), sp'' = τ²/(2·r³); ≥ 0 (sp² is convex).
#[inline(always)]
pub(crate) fn smooth_pos_sq_curvature(g: f64, tau: f64) -> f64 {
    let t2 = tau * tau;
    let r = (g * g + t2).sqrt();
    let (sp, dsp) = (0.5 * (g + r), 0.5 * (1.0 + g / r));
    2.0 * (dsp * dsp + sp * t2 / (2.0 * r * r * r))
}

/// Cost weights of SPEC §5.1 (eq. 24), in the units that make the formula dimensionless.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Weights {
    /// w_u, 1/(N·m): a 100 N·m step of the motor torque costs 1 (default 0.01).
    pub w_u: f64,
    /// w_s, –: a front slip of 0.1 costs 1 per step (default 100).
    pub w_s: f64,
    /// w_P, 1/W: 10 kW regenerated for one step earns 1 (default 1e-4).
    pub w_p: f64,
}

impl Default for Weights {
    fn default() -> Self {
        Self {
            w_u: 0.01,
            w_s: 100.0,
            w_p: 1e-4,
        }
    }
}

/// Everything in J besides the model.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CostConfig {
    /// w_u, w_s, w_P of J (eq. 24).
    pub weights: Weights,
    /// ε of the smoothed |ΔT_m|, N·m.
    pub smoothing_nm: f64,
    /// ρ_s of the soft slip limit, –.
    pub slip_penalty: f64,
    /// ρ_I of the soft current limit, relative to the regen reward w_P·V_acc·I_ref, –.
    pub current_penalty: f64,
    /// τ of the penalties' smooth positive part sp, in units of the normalised violation.
    pub penalty_smoothing: f64,
}

/// Parameters of one instance, held constant over the horizon.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct OcpParams {
    /// Measured state (v, ω₁, ω₂), SI.
    pub x0: [f64; 3],
    /// Motor torque of the previous period u_{−1}, N·m.
    pub prev_torque_nm: f64,
    /// T_total ≥ 0 at the wheels, N·m.
    pub demand_nm: f64,
    /// V_acc, V.
    pub ocv_v: f64,
    /// I_max ≥ 0, A.
    pub charge_limit_a: f64,
    /// s_max > 0 (magnitude).
    pub slip_limit: f64,
    /// Output correction e = (e_v, e_ω₁, e_ω₂) added to y_i, i ≥ 1.
    pub correction: [f64; 3],
    /// Box lower bound T_min ≤ 0, N·m (the upper bound is 0).
    pub torque_min_nm: f64,
}

/// The value of each term of J (all dimensionless) and the constraint violations.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct CostTerms {
    /// J, the sum of the five terms below, dimensionless.
    pub total: f64,
    /// w_u·Σ(√(ΔT_m² + ε²) − ε), dimensionless.
    pub torque_variation: f64,
    /// w_s·Σ_{i=1}^{N} s₁(y_i)², dimensionless.
    pub slip: f64,
    /// −w_P·ΣP_reg (negative when regenerating).
    pub regen_power: f64,
    /// Soft slip limit ρ_s·Σ sp((−s_max − s₁(y_i))/s_max)², dimensionless.
    pub slip_penalty: f64,
    /// Soft current limit ρ_I·w_P·V_acc·I_ref·Σ sp((I_chg,i − I_max)/I_ref)², dimensionless.
    pub current_penalty: f64,
    /// max_i max(0, −s_max − s₁(y_i)), slip units.
    pub max_slip_violation: f64,
    /// max_i max(0, I_chg,i − I_max), A.
    pub max_current_violation_a: f64,
}

/// Buffers for a horizon of up to `capacity` steps, allocated once.
#[derive(Debug, Clone)]
pub struct Workspace {
    capacity: usize,
    /// States x_0..x_N.
    pub x: Vec<[f64; 3]>,
    /// Front slip s₁(y_i), i = 0..N.
    pub slip: Vec<f64>,
    /// P_reg,i, W, i = 0..N−1.
    pub preg: Vec<f64>,
    jac_x: Vec<[[f64; 3]; 3]>,
    jac_u: Vec<[f64; 3]>,
    ds_dx: Vec<[f64; 3]>,
    dp_dx: Vec<[f64; 3]>,
    dp_du: Vec<f64>,
    dp_duu: Vec<f64>,
    sens: Vec<[f64; 3]>,
    row: Vec<f64>,
    /// Adjoints λ_i, i = 0..N.
    lam: Vec<[f64; 3]>,
    /// Stage Lagrangian Hessians ∇²L_i (4 × 4, (v, ω₁, ω₂, u)), i = 0..N.
    stage_hess: Vec<[[f64; 4]; 4]>,
}

impl Workspace {
    /// Buffers for a horizon of up to `capacity` steps (at least 1).
    pub fn new(capacity: usize) -> Self {
        let n = capacity.max(1);
        Self {
            capacity: n,
            x: vec![[0.0; 3]; n + 1],
            slip: vec![0.0; n + 1],
            preg: vec![0.0; n],
            jac_x: vec![[[0.0; 3]; 3]; n],
            jac_u: vec![[0.0; 3]; n],
            ds_dx: vec![[0.0; 3]; n + 1],
            dp_dx: vec![[0.0; 3]; n],
            dp_du: vec![0.0; n],
            dp_duu: vec![0.0; n],
            sens: vec![[0.0; 3]; (n + 1) * n],
            row: vec![0.0; n],
            lam: vec![[0.0; 3]; n + 1],
            stage_hess: vec![[[0.0; 4]; 4]; n + 1],
        }
    }
    /// Largest horizon N the buffers hold, steps.
    pub fn capacity(&self) -> usize {
        self.capacity
    }
}

/// One OCP: model, cost and discretisation. Immutable while solving.
#[derive(Debug, Clone)]
pub struct Ocp {
    /// Prediction model x_{i+1} = Φ(x_i, u_i) ([`PredictionModel::step`]).
    pub model: PredictionModel,
    /// Weights, |ΔT_m| smoothing and soft-limit penalties of J.
    pub cost: CostConfig,
    /// N ≥ 1.
    pub horizon: usize,
    /// Δt, s.
    pub dt_s: f64,
}

impl Ocp {
    /// Substeps per stage of this instance: [`super::model::Integration::substeps`] at the
    /// measured speed, held over the horizon and the solve.
    #[inline(always)]
    pub fn substeps(&self, p: &OcpParams) -> usize {
        self.model.integration.substeps(p.x0[0])
    }

    /// Corrected output y_i = x_i + e (i ≥ 1), generic.
    #[inline(always)]
    pub(crate) fn output<S: Real>(p: &OcpParams, i: usize, x: [S; 3]) -> [S; 3] {
        if i == 0 {
            x
        } else {
            [x[0] + p.correction[0], x[1] + p.correction[1], x[2] + p.correction[2]]
        }
    }

    #[inline(always)]
    pub(crate) fn i_ref(p: &OcpParams) -> f64 {
        p.charge_limit_a.max(CURRENT_REF_FLOOR_A)
    }

    /// Weight of sp(h)² in the current penalty: ρ_I·w_P·V_acc·I_ref, i.e. ρ_I relative to the
    /// regen reward of one stage per unit of h, so that the residual violation at the optimum
    /// (sp·sp' = 1/(2ρ_I)) is the same fraction of I_max at any limit, voltage or w_P.
    #[inline(always)]
    pub fn current_weight(&self, p: &OcpParams) -> f64 {
        self.cost.current_penalty * self.cost.weights.w_p * p.ocv_v * Self::i_ref(p)
    }

    /// Slip-dependent stage cost ℓ_s(s), dℓ_s/ds, and the penalty's sp(g) and sp'(g).
    #[inline(always)]
    pub(crate) fn slip_cost(&self, p: &OcpParams, s: f64) -> (f64, f64, f64, f64) {
        let c = &self.cost;
        let (g, dg) = smooth_pos((-p.slip_limit - s) / p.slip_limit, c.penalty_smoothing);
        let val = c.weights.w_s * s * s + c.slip_penalty * g * g;
        let der = 2.0 * c.weights.w_s * s - 2.0 * c.slip_penalty * g * dg / p.slip_limit;
        (val, der, g, dg)
    }

    /// Power-dependent stage cost ℓ_P(P), dℓ_P/dP, and the penalty's sp(h) and sp'(h).
    #[inline(always)]
    pub(crate) fn power_cost(&self, p: &OcpParams, preg: f64) -> (f64, f64, f64, f64) {
        let c = &self.cost;
        let iref = Self::i_ref(p);
        let (h, dh) = smooth_pos((preg / p.ocv_v - p.charge_limit_a) / iref, c.penalty_smoothing);
        let rho = self.current_weight(p);
        let val = -c.weights.w_p * preg + rho * h * h;
        let der = -c.weights.w_p + 2.0 * rho * h * dh / (iref * p.ocv_v);
        (val, der, h, dh)
    }

    /// d²ℓ_s/ds² (≥ 0): 2·w_s + ρ_s·(sp²)''(g)/s_max².
    #[inline(always)]
    pub(crate) fn slip_curvature(&self, p: &OcpParams, s: f64) -> f64 {
        let g = (-p.slip_limit - s) / p.slip_limit;
        2.0 * self.cost.weights.w_s
            + self.cost.slip_penalty * smooth_pos_sq_curvature(g, self.cost.penalty_smoothing)
                / (p.slip_limit * p.slip_limit)
    }

    /// Smoothed |Δ|: (√(Δ² + ε²) − ε, d/dΔ, d²/dΔ²).
    #[inline(always)]
    pub(crate) fn smooth_abs(&self, d: f64) -> (f64, f64, f64) {
        let e = self.cost.smoothing_nm;
        let r = (d * d + e * e).sqrt();
        (r - e, d / r, e * e / (r * r * r))
    }

    /// Simulates the horizon with inputs `u` (N·m) into `ws.x`, `ws.slip`, `ws.preg`.
    pub fn rollout(&self, p: &OcpParams, u: &[f64], ws: &mut Workspace) {
        let n = self.horizon;
        debug_assert!(u.len() >= n && ws.capacity >= n);
        let m = &self.model;
        let ms = self.substeps(p);
        ws.x[0] = p.x0;
        for i in 0..n {
            let y = Self::output(p, i, ws.x[i]);
            ws.slip[i] = m.slip(y[1], y[0]);
            ws.preg[i] = m.regen_power(u[i], y[1]);
            ws.x[i + 1] = m.stage(ws.x[i], u[i], p.demand_nm, self.dt_s, ms);
        }
        let y = Self::output(p, n, ws.x[n]);
        ws.slip[n] = m.slip(y[1], y[0]);
    }

    /// J(u) and its terms, from a fresh rollout.
    pub fn terms(&self, p: &OcpParams, u: &[f64], ws: &mut Workspace) -> CostTerms {
        self.rollout(p, u, ws);
        let n = self.horizon;
        let c = &self.cost;
        let mut t = CostTerms::default();
        let mut prev = p.prev_torque_nm;
        for i in 0..n {
            t.torque_variation += c.weights.w_u * self.smooth_abs(u[i] - prev).0;
            prev = u[i];
            let (_, _, h, _) = self.power_cost(p, ws.preg[i]);
            t.regen_power -= c.weights.w_p * ws.preg[i];
            t.current_penalty += self.current_weight(p) * h * h;
            t.max_current_violation_a = t.max_current_violation_a.max(ws.preg[i] / p.ocv_v - p.charge_limit_a);
        }
        for i in 1..=n {
            let s = ws.slip[i];
            let (_, _, g, _) = self.slip_cost(p, s);
            t.slip += c.weights.w_s * s * s;
            t.slip_penalty += c.slip_penalty * g * g;
            t.max_slip_violation = t.max_slip_violation.max(-p.slip_limit - s);
        }
        t.max_current_violation_a = t.max_current_violation_a.max(0.0);
        t.max_slip_violation = t.max_slip_violation.max(0.0);
        t.total = t.torque_variation + t.slip + t.regen_power + t.slip_penalty + t.current_penalty;
        t
    }

    /// J(u), from a fresh rollout (the line-search evaluation: no derivatives, and it leaves
    /// `ws` untouched, so the derivative buffers of the last [`Ocp::gradient`] stay valid).
    pub fn cost(&self, p: &OcpParams, u: &[f64], _ws: &mut Workspace) -> f64 {
        let n = self.horizon;
        let m = &self.model;
        let ms = self.substeps(p);
        let mut x = p.x0;
        let mut prev = p.prev_torque_nm;
        let mut j = 0.0;
        for (i, &ui) in u.iter().enumerate().take(n) {
            let y = Self::output(p, i, x);
            if i > 0 {
                j += self.slip_cost(p, m.slip(y[1], y[0])).0;
            }
            j += self.power_cost(p, m.regen_power(ui, y[1])).0;
            j += self.cost.weights.w_u * self.smooth_abs(ui - prev).0;
            prev = ui;
            x = m.stage(x, ui, p.demand_nm, self.dt_s, ms);
        }
        let y = Self::output(p, n, x);
        j += self.slip_cost(p, m.slip(y[1], y[0])).0;
        j
    }

    /// J(u) and its exact gradient dJ/du (1/(N·m)) into `grad`: one forward pass that keeps
    /// the stage Jacobians A_i = ∂Φ/∂x, B_i = ∂Φ/∂u (dual numbers, exact), then the backward
    /// sweep λ_N = ∂ℓ_N/∂x, g_i = ∂ℓ_i/∂u_i + B_iᵀλ_{i+1} + (ΔT terms),
    /// λ_i = ∂ℓ_i/∂x + A_iᵀλ_{i+1}. O(N).
    pub fn gradient(&self, p: &OcpParams, u: &[f64], ws: &mut Workspace, grad: &mut [f64]) -> f64 {
        let n = self.horizon;
        let m = &self.model;
        let ms = self.substeps(p);
        ws.x[0] = p.x0;
        for i in 0..=n {
            let x = ws.x[i];
            let xd = [D4::var(x[0], 0), D4::var(x[1], 1), D4::var(x[2], 2)];
            let y = Self::output(p, i, xd);
            let s = m.slip(y[1], y[0]);
            ws.slip[i] = s.v;
            ws.ds_dx[i] = [s.d[0], s.d[1], s.d[2]];
            if i == n {
                break;
            }
            let ud = D4::var(u[i], 3);
            let (pr, pr_uu) = m.regen_power_and_curvature(ud, y[1]);
            ws.preg[i] = pr.v;
            ws.dp_duu[i] = pr_uu;
            ws.dp_dx[i] = [pr.d[0], pr.d[1], pr.d[2]];
            ws.dp_du[i] = pr.d[3];
            let nx = m.stage(xd, ud, p.demand_nm, self.dt_s, ms);
            for r in 0..3 {
                ws.x[i + 1][r] = nx[r].v;
                ws.jac_x[i][r] = [nx[r].d[0], nx[r].d[1], nx[r].d[2]];
                ws.jac_u[i][r] = nx[r].d[3];
            }
        }
        // Backward sweep.
        let (ls, dls, _, _) = self.slip_cost(p, ws.slip[n]);
        let mut j = ls;
        let mut lam = [dls * ws.ds_dx[n][0], dls * ws.ds_dx[n][1], dls * ws.ds_dx[n][2]];
        ws.lam[n] = lam;
        let mut next_abs_der = 0.0; // d/du_i of the ΔT term of stage i+1 is −(its derivative)
        for i in (0..n).rev() {
            let prev = if i == 0 { p.prev_torque_nm } else { u[i - 1] };
            let (av, ad, _) = self.smooth_abs(u[i] - prev);
            let (lp, dlp, _, _) = self.power_cost(p, ws.preg[i]);
            j += self.cost.weights.w_u * av + lp;
            let b = ws.jac_u[i];
            grad[i] = dlp * ws.dp_du[i] + b[0] * lam[0] + b[1] * lam[1] + b[2] * lam[2] + self.cost.weights.w_u * ad
                - next_abs_der;
            next_abs_der = self.cost.weights.w_u * ad;
            let a = &ws.jac_x[i];
            let mut nl = [0.0; 3];
            for (c, nlc) in nl.iter_mut().enumerate() {
                *nlc = dlp * ws.dp_dx[i][c] + a[0][c] * lam[0] + a[1][c] * lam[1] + a[2][c] * lam[2];
            }
            if i > 0 {
                let (lsi, dlsi, _, _) = self.slip_cost(p, ws.slip[i]);
                j += lsi;
                for (c, nlc) in nl.iter_mut().enumerate() {
                    *nlc += dlsi * ws.ds_dx[i][c];
                }
            }
            lam = nl;
            ws.lam[i] = lam;
        }
        j
    }

    /// ∇ of the stage Lagrangian L_i = ℓ_i(x, u) + λ_{i+1}ᵀ·Φ(x, u) in (v, ω₁, ω₂, u), without
    /// the ΔT term (handled apart), for i = 1 … N (stage 0's state is fixed, so only its u
    /// block enters the Hessian, [`Ocp::exact_hessian`]); for i = N, L_N = ℓ_N(x).
    fn stage_lagrangian_gradient(&self, p: &OcpParams, i: usize, x: [f64; 3], u: f64, lam_next: [f64; 3]) -> [f64; 4] {
        debug_assert!(i >= 1, "stage 0 has no state block");
        let m = &self.model;
        let ms = self.substeps(p);
        let xd = [D4::var(x[0], 0), D4::var(x[1], 1), D4::var(x[2], 2)];
        let ud = D4::var(u, 3);
        let y = Self::output(p, i, xd);
        let mut g = [0.0; 4];
        let s = m.slip(y[1], y[0]);
        let (_, dls, _, _) = self.slip_cost(p, s.v);
        for (gk, dk) in g.iter_mut().zip(s.d) {
            *gk += dls * dk;
        }
        if i < self.horizon {
            let pr = m.regen_power(ud, y[1]);
            let (_, dlp, _, _) = self.power_cost(p, pr.v);
            let nx = m.stage(xd, ud, p.demand_nm, self.dt_s, ms);
            for k in 0..4 {
                g[k] += dlp * pr.d[k] + lam_next[0] * nx[0].d[k] + lam_next[1] * nx[1].d[k] + lam_next[2] * nx[2].d[k];
            }
        }
        g
    }

    /// λ_{i+1}ᵀ·∂Φ/∂u at (x, u), the model part of ∂L_i/∂u: one tangent (u) only, which
    /// [`Dual`] computes by the same operations as the gradient pass's fourth tangent.
    fn stage_model_gradient(&self, p: &OcpParams, x: [f64; 3], u: f64, lam_next: [f64; 3]) -> f64 {
        let xd = [Dual::<1>::cst(x[0]), Dual::<1>::cst(x[1]), Dual::<1>::cst(x[2])];
        let nx = self
            .model
            .stage(xd, Dual::<1>::var(u, 0), p.demand_nm, self.dt_s, self.substeps(p));
        lam_next[0] * nx[0].d[0] + lam_next[1] * nx[1].d[0] + lam_next[2] * nx[2].d[0]
    }

    /// [`Ocp::stage_lagrangian_gradient`] at the last [`Ocp::gradient`] call's own point
    /// (x_i, u_i, λ_{i+1}), i = 1 … N, from the slopes and stage Jacobian that pass kept,
    /// in the same operations and order (so to the bit): the base point of the exact
    /// Hessian's differences without another dual-number stage.
    fn stage_lagrangian_gradient_kept(&self, p: &OcpParams, ws: &Workspace, i: usize) -> [f64; 4] {
        let mut g = [0.0; 4];
        let (_, dls, _, _) = self.slip_cost(p, ws.slip[i]);
        let ds = [ws.ds_dx[i][0], ws.ds_dx[i][1], ws.ds_dx[i][2], 0.0];
        for (gk, dk) in g.iter_mut().zip(ds) {
            *gk += dls * dk;
        }
        if i < self.horizon {
            let lam_next = ws.lam[i + 1];
            let (_, dlp, _, _) = self.power_cost(p, ws.preg[i]);
            let a = &ws.jac_x[i];
            let b = ws.jac_u[i];
            for k in 0..4 {
                let (dp, j) = if k < 3 {
                    (ws.dp_dx[i][k], [a[0][k], a[1][k], a[2][k]])
                } else {
                    (ws.dp_du[i], b)
                };
                g[k] += dlp * dp + lam_next[0] * j[0] + lam_next[1] * j[1] + lam_next[2] * j[2];
            }
        }
        g
    }

    /// Forward sensitivities S_i = ∂x_i/∂u (into `ws.sens`, zero for j ≥ i), from the stage
    /// Jacobians of the last [`Ocp::gradient`] call.
    fn sensitivities(&self, ws: &mut Workspace) {
        let n = self.horizon;
        for j in 0..n {
            ws.sens[j] = [0.0; 3];
        }
        for i in 0..n {
            propagate_sensitivity(ws, n, i);
        }
    }

    /// Exact Hessian d²J/du² (1/(N·m)²) at the point of the last [`Ocp::gradient`] call,
    /// row-major into `hess`: the second-order adjoint identity
    /// d²J/du² = Σ_i Z_iᵀ·∇²L_i·Z_i + (exact ΔT terms), with Z_i = ∂(x_i, u_i)/∂u built from the
    /// forward sensitivities and L_i the stage Lagrangian with the adjoints λ_{i+1} of the
    /// gradient pass. The state columns of each 4 × 4 ∇²L_i are forward differences (step
    /// 1e-8·(1 + |x_k|)) of its exact dual-number gradient, symmetrised; ∂²L_i/∂u² is
    /// analytic in the power cost plus a forward difference of the exact λ_{i+1}ᵀ·∂Φ/∂u; stage 0
    /// needs only that (x_0 is fixed). The differences' base points are the gradient pass's
    /// own (kept in `ws`), so the stages cost 3(N − 1) four-tangent evaluations of Φ, and for
    /// [`PredictionScheme::Sdirk2`] N one-tangent ones more; O(N³) assembly.
    pub fn exact_hessian(&self, p: &OcpParams, u: &[f64], ws: &mut Workspace, hess: &mut [f64]) {
        let n = self.horizon;
        hess[..n * n].iter_mut().for_each(|h| *h = 0.0);
        self.sensitivities(ws);
        for i in 0..=n {
            let x = ws.x[i];
            let ui = if i < n { u[i] } else { 0.0 };
            let lam_next = if i < n { ws.lam[i + 1] } else { [0.0; 3] };
            let mut hs = [[0.0; 4]; 4];
            // ∂²L_i/∂u² = ℓ_P''·P_u² + ℓ_P'·P_uu (analytic) + λ_{i+1}ᵀ·∂²Φ/∂u² (a forward
            // difference of the exact dual ∂Φ/∂u; zero for the linearly implicit Euler stage,
            // which is affine in u).
            if i < n {
                if self.model.integration.scheme != PredictionScheme::LinearlyImplicitEuler {
                    let hu = difference_step(HESSIAN_DIFFERENCE_STEP, ui);
                    // At u_i itself λ_{i+1}ᵀ·B_i, B_i kept by the gradient pass.
                    let b = ws.jac_u[i];
                    let d0 = lam_next[0] * b[0] + lam_next[1] * b[1] + lam_next[2] * b[2];
                    let d1 = self.stage_model_gradient(p, x, ui + hu, lam_next);
                    hs[3][3] += (d1 - d0) / hu;
                }
                let (_, dlp, _, _) = self.power_cost(p, ws.preg[i]);
                let iref = Self::i_ref(p);
                let hnorm = (ws.preg[i] / p.ocv_v - p.charge_limit_a) / iref;
                let ddlp = self.current_weight(p) * smooth_pos_sq_curvature(hnorm, self.cost.penalty_smoothing)
                    / (iref * iref * p.ocv_v * p.ocv_v);
                hs[3][3] += ddlp * ws.dp_du[i] * ws.dp_du[i] + dlp * ws.dp_duu[i];
            }
            // x_0 is fixed (S_0 = 0): only the u block of stage 0 enters the reduced Hessian.
            if i > 0 {
                let g0 = self.stage_lagrangian_gradient_kept(p, ws, i);
                for k in 0..3 {
                    let mut xp = x;
                    let h = difference_step(HESSIAN_DIFFERENCE_STEP, x[k]);
                    xp[k] += h;
                    let gk = self.stage_lagrangian_gradient(p, i, xp, ui, lam_next);
                    for r in 0..4 {
                        hs[r][k] = (gk[r] - g0[r]) / h;
                    }
                }
                for r in 0..3 {
                    for c in 0..r {
                        let v = 0.5 * (hs[r][c] + hs[c][r]);
                        hs[r][c] = v;
                        hs[c][r] = v;
                    }
                    hs[r][3] = hs[3][r];
                }
            }
            ws.stage_hess[i] = hs;
        }
        // Assembly: Z_i has rows (S_i, e_iᵀ); nonzero columns j ≤ i (j < i for the states).
        for i in 0..=n {
            let hs = ws.stage_hess[i];
            let cols = if i < n { i + 1 } else { n };
            for a in 0..cols {
                // z_a = column a of Z_i (4-vector).
                let za = zcol(ws, n, i, a);
                let mut hza = [0.0; 4];
                for (r, h) in hza.iter_mut().enumerate() {
                    *h = hs[r][0] * za[0] + hs[r][1] * za[1] + hs[r][2] * za[2] + hs[r][3] * za[3];
                }
                for b in 0..=a {
                    let zb = zcol(ws, n, i, b);
                    let v = zb[0] * hza[0] + zb[1] * hza[1] + zb[2] * hza[2] + zb[3] * hza[3];
                    hess[a * n + b] += v;
                    if b != a {
                        hess[b * n + a] += v;
                    }
                }
            }
        }
        self.add_abs_hessian(p, u, hess);
    }

    /// Exact Hessian of the smoothed |ΔT| terms, added to `hess`.
    fn add_abs_hessian(&self, p: &OcpParams, u: &[f64], hess: &mut [f64]) {
        let n = self.horizon;
        let mut prev = p.prev_torque_nm;
        for i in 0..n {
            let (_, _, dd) = self.smooth_abs(u[i] - prev);
            let w = self.cost.weights.w_u * dd;
            hess[i * n + i] += w;
            if i > 0 {
                hess[(i - 1) * n + i - 1] += w;
                hess[i * n + i - 1] -= w;
                hess[(i - 1) * n + i] -= w;
            }
            prev = u[i];
        }
    }

    /// Generalised Gauss-Newton Hessian (1/(N·m)²) at the point of the last [`Ocp::gradient`]
    /// call, row-major `n × n` into `hess`: exact for the smoothed |ΔT| terms; for each convex
    /// outer function of an inner quantity q (w_s·s² and ρ_s·sp(g)² of the slip, ρ_I·sp(h)² of
    /// the current) φ''(q)·∇q∇qᵀ, which drops only ∇²q; and for −w_P·P_reg only its direct
    /// curvature in u_i, dℓ_P/dP·∂²P_reg/∂u_i² (the loss's ∂²L/∂T²), where that is ≥ 0.
    /// Forward sensitivities S_{i+1} = A_i·S_i + B_i·e_iᵀ: O(N²). The rows ∇q = ∂q/∂x_i·S_i
    /// skip the structural zeros: s₁ depends on (v, ω₁) and P_reg on ω₁ alone.
    pub fn gauss_newton(&self, p: &OcpParams, u: &[f64], ws: &mut Workspace, hess: &mut [f64]) {
        let n = self.horizon;
        hess[..n * n].iter_mut().for_each(|h| *h = 0.0);
        let iref = Self::i_ref(p);
        // sens[i*n + j] = ∂x_i/∂u_j (zero for j ≥ i).
        for j in 0..n {
            ws.sens[j] = [0.0; 3];
        }
        for i in 0..n {
            // Stage i: slip (i ≥ 1) and current, using S_i.
            if i > 0 {
                let w = self.slip_curvature(p, ws.slip[i]);
                let ds = ws.ds_dx[i];
                debug_assert!(zero_or_not_finite(ds[2]), "s₁ does not depend on ω₂");
                for j in 0..i {
                    let sj = ws.sens[i * n + j];
                    ws.row[j] = ds[0] * sj[0] + ds[1] * sj[1];
                }
                add_outer(hess, n, &ws.row[..i], w);
            }
            let (_, dlp, _, _) = self.power_cost(p, ws.preg[i]);
            // Direct curvature of P_reg in u_i (−∂²Loss/∂T²), times dℓ_P/dP, if convex.
            hess[i * n + i] += (dlp * ws.dp_duu[i]).max(0.0);
            let hnorm = (ws.preg[i] / p.ocv_v - p.charge_limit_a) / iref;
            let w = self.current_weight(p) * smooth_pos_sq_curvature(hnorm, self.cost.penalty_smoothing)
                / (iref * iref * p.ocv_v * p.ocv_v);
            if w > 1e-300 {
                let dp = ws.dp_dx[i];
                debug_assert!(
                    zero_or_not_finite(dp[0]) && zero_or_not_finite(dp[2]),
                    "P_reg depends on ω₁ alone"
                );
                for j in 0..i {
                    ws.row[j] = dp[1] * ws.sens[i * n + j][1];
                }
                ws.row[i] = ws.dp_du[i];
                add_outer(hess, n, &ws.row[..=i], w);
            }
            // S_{i+1}.
            propagate_sensitivity(ws, n, i);
        }
        // Terminal slip.
        let w = self.slip_curvature(p, ws.slip[n]);
        let ds = ws.ds_dx[n];
        debug_assert!(zero_or_not_finite(ds[2]), "s₁ does not depend on ω₂");
        for j in 0..n {
            let sj = ws.sens[n * n + j];
            ws.row[j] = ds[0] * sj[0] + ds[1] * sj[1];
        }
        add_outer(hess, n, &ws.row[..n], w);
        self.add_abs_hessian(p, u, hess);
    }
}

/// Relative step of the exact Hessian's forward differences: at a coordinate of value x the
/// step is [`difference_step`]`(HESSIAN_DIFFERENCE_STEP, x)` = 1e-8·(1 + |x|) (the variants'
/// OCPs take [`super::adjoint::STAGE_DIFFERENCE_STEP`]).
const HESSIAN_DIFFERENCE_STEP: f64 = 1e-8;

/// A partial that is zero by construction reads 0, or not finite where a non-finite state
/// spoilt every tangent (which the solver then reports as `not_finite`).
fn zero_or_not_finite(d: f64) -> bool {
    d == 0.0 || !d.is_finite()
}

/// Column `a` of Z_i = ∂(x_i, u_i)/∂u: (S_i[:, a], [a == i]).
#[inline(always)]
fn zcol(ws: &Workspace, n: usize, i: usize, a: usize) -> [f64; 4] {
    let s = if a < i { ws.sens[i * n + a] } else { [0.0; 3] };
    [s[0], s[1], s[2], if a == i { 1.0 } else { 0.0 }]
}

/// hess[:k, :k] += w·r·rᵀ (row-major n × n).
#[inline(always)]
pub(crate) fn add_outer(hess: &mut [f64], n: usize, r: &[f64], w: f64) {
    for (a, ra) in r.iter().enumerate() {
        let wa = w * ra;
        if wa == 0.0 {
            continue;
        }
        let row = &mut hess[a * n..a * n + r.len()];
        for (h, rb) in row.iter_mut().zip(r) {
            *h += wa * rb;
        }
    }
}

/// One step of the forward sensitivities: S_{i+1} = A_i·S_i for the earlier inputs, B_i for
/// input i, zero for the later ones (row block i + 1 of `ws.sens`, N columns).
fn propagate_sensitivity(ws: &mut Workspace, n: usize, i: usize) {
    let a = ws.jac_x[i];
    for j in 0..i {
        let sj = ws.sens[i * n + j];
        let mut out = [0.0; 3];
        for (r, o) in out.iter_mut().enumerate() {
            *o = a[r][0] * sj[0] + a[r][1] * sj[1] + a[r][2] * sj[2];
        }
        ws.sens[(i + 1) * n + j] = out;
    }
    ws.sens[(i + 1) * n + i] = ws.jac_u[i];
    for j in i + 1..n {
        ws.sens[(i + 1) * n + j] = [0.0; 3];
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::{Road, VehicleConfig};
    use crate::optimizer::NmpcSettings;
    use crate::plant::Plant;
    use crate::vehicle_model::VehicleModel;

    fn ocp(horizon: usize, scheme: PredictionScheme) -> Ocp {
        let plant = Plant::new(&VehicleConfig::default(), Road::Wet).unwrap();
        let s = NmpcSettings {
            horizon,
            prediction_scheme: scheme,
            ..NmpcSettings::default()
        };
        s.ocp(&VehicleModel::of(&plant))
    }

    /// Braking at `v` m/s, the front wheel at slip −0.05 and the rear at −0.02 on the default
    /// car's tyre radius.
    fn params(v: f64) -> OcpParams {
        let r = ocp(1, PredictionScheme::default()).model.tire_radius_m;
        OcpParams {
            x0: [v, 0.95 * v / r, 0.98 * v / r],
            prev_torque_nm: -40.0,
            demand_nm: 1800.0,
            ocv_v: 387.0,
            charge_limit_a: 150.0,
            slip_limit: 0.12,
            correction: [0.02, -0.1, 0.05],
            torque_min_nm: -200.0,
        }
    }

    #[test]
    fn the_difference_step_is_positive_relative_and_absolute_near_zero() {
        let h = |x| difference_step(HESSIAN_DIFFERENCE_STEP, x);
        assert_eq!(h(0.0), 1e-8);
        assert_eq!(h(-50.0), 51e-8);
        assert_eq!(h(50.0), 51e-8);
        assert_eq!(h(1.0), 2e-8);
    }

    /// The outputs of docs/nmpc.md §1.2, by hand: y_0 = x_0 (the measured state, uncorrected)
    /// and y_i = x_i + e for i ≥ 1, each of (v, ω₁, ω₂) shifted by its own part of e.
    #[test]
    fn the_outputs_are_the_states_plus_the_correction_after_stage_0() {
        let p = params(10.0);
        let x = [10.0, 31.0, 32.0];
        assert_eq!(Ocp::output(&p, 0, x), x);
        for i in [1, 4] {
            let y = Ocp::output(&p, i, x);
            for (k, want) in [10.02, 30.9, 32.05].into_iter().enumerate() {
                assert!((y[k] - want).abs() < 1e-12, "y_{i}[{k}] = {}, want {want}", y[k]);
            }
        }
    }

    /// The smoothed |Δ| of docs/nmpc.md §1.3 by hand at ε = 2 N·m (away from the default 1,
    /// where ε² = ε/ε = 1 would hide a wrong power of ε): at Δ = 1.5 N·m, r = √(Δ² + ε²) = 2.5,
    /// the value r − ε = 0.5, the slope Δ/r = 0.6, the curvature ε²/r³ = 0.256; at Δ = 0 the
    /// curvature is 1/ε; and the slope and curvature are the value's central differences.
    #[test]
    fn the_smoothed_abs_is_its_formula() {
        let mut o = ocp(1, PredictionScheme::default());
        o.cost.smoothing_nm = 2.0;
        let close = |a: f64, b: f64| (a - b).abs() < 1e-12;
        let (v, d1, d2) = o.smooth_abs(1.5);
        assert!(close(v, 0.5) && close(d1, 0.6) && close(d2, 0.256), "{v} {d1} {d2}");
        assert_eq!(o.smooth_abs(0.0), (0.0, 0.0, 0.5));
        for d in [-7.0, -0.3, 0.8, 40.0] {
            use crate::optimizer::test_support::slope_derivative;
            let slope = slope_derivative(&|x| o.smooth_abs(x).0, d, 1e-4);
            let curv = slope_derivative(&|x| o.smooth_abs(x).1, d, 1e-4);
            let (_, d1, d2) = o.smooth_abs(d);
            assert!((slope - d1).abs() < 1e-8 && (curv - d2).abs() < 1e-7, "at {d}");
        }
    }

    /// The rollout integrates every stage with the substeps of the measured speed v₀ = x₀[0],
    /// M = clamp(⌈v_sub/v₀⌉, 1, M_max) (docs/nmpc.md §1.2), held over the horizon: with
    /// `sdirk2` M_max = 10 at 2 m/s and 2 at 12.5 m/s, where fewer substeps give other states;
    /// the one-step scheme takes 1 at any speed. Its states are the model's stages with that
    /// M, to the bit. The workspace holds the horizon it was made for, at least 1.
    #[test]
    fn the_rollout_takes_the_substeps_of_the_measured_speed() {
        use PredictionScheme::{LinearlyImplicitEuler, Sdirk2};
        for (scheme, v, m) in [(Sdirk2, 2.0, 10), (Sdirk2, 12.5, 2), (LinearlyImplicitEuler, 2.0, 1)] {
            let o = ocp(3, scheme);
            let p = params(v);
            assert_eq!(o.substeps(&p), m, "{scheme:?} at {v} m/s");
            let u = [-30.0, -50.0, -70.0];
            let mut ws = Workspace::new(3);
            o.rollout(&p, &u, &mut ws);
            let mut x = p.x0;
            for (i, &ui) in u.iter().enumerate() {
                x = o.model.stage(x, ui, p.demand_nm, o.dt_s, m);
                assert_eq!(ws.x[i + 1], x, "{scheme:?} at {v} m/s, stage {i}");
            }
            if m > 1 {
                let one = o.model.stage(p.x0, u[0], p.demand_nm, o.dt_s, 1);
                assert_ne!(one, ws.x[1], "{scheme:?} at {v} m/s: M does not matter here");
            }
        }
        assert_eq!(Workspace::new(7).capacity(), 7);
        assert_eq!(Workspace::new(0).capacity(), 1);
    }

    /// J three ways: the line search's `cost`, the value `gradient` returns and the report's
    /// `terms` (three separate passes over the horizon) agree, and each of `terms`' parts is its
    /// sum over the rollout's slips and powers (docs/nmpc.md §1.3), sp(x) = ½(x + √(x² + τ²)):
    /// on an instance where every term is active (a slip limit of 0.01 the front is beyond, a
    /// charge limit of 20 A the regeneration is beyond) and on one where neither limit binds,
    /// with both schemes.
    #[test]
    fn the_cost_the_gradient_and_the_terms_agree_and_the_terms_are_their_sums() {
        use PredictionScheme::{LinearlyImplicitEuler, Sdirk2};
        let u = [-180.0, -120.0, -150.0, -60.0];
        for scheme in [LinearlyImplicitEuler, Sdirk2] {
            let o = ocp(4, scheme);
            for (slip_limit, charge_limit_a, binding) in [(0.01, 20.0, true), (0.5, 1000.0, false)] {
                let p = OcpParams {
                    slip_limit,
                    charge_limit_a,
                    ..params(12.0)
                };
                let mut ws = Workspace::new(4);
                let mut g = [0.0; 4];
                let j_cost = o.cost(&p, &u, &mut ws);
                let j_grad = o.gradient(&p, &u, &mut ws, &mut g);
                let t = o.terms(&p, &u, &mut ws);
                let tol = 1e-12 * t.total.abs().max(1.0);
                let case = format!("{scheme:?}, s_max {slip_limit}, I_max {charge_limit_a} A");
                assert!(
                    (j_cost - t.total).abs() < tol && (j_grad - t.total).abs() < tol,
                    "{case}: {j_cost} {j_grad} {t:?}"
                );

                let (c, w) = (&o.cost, &o.cost.weights);
                let sp = |x: f64| 0.5 * (x + (x * x + c.penalty_smoothing * c.penalty_smoothing).sqrt());
                let i_ref = charge_limit_a.max(CURRENT_REF_FLOOR_A);
                let rho_i = c.current_penalty * w.w_p * p.ocv_v * i_ref;
                let (mut tv, mut prev) = (0.0, p.prev_torque_nm);
                for &ui in &u {
                    let d: f64 = ui - prev;
                    tv += w.w_u * ((d * d + c.smoothing_nm * c.smoothing_nm).sqrt() - c.smoothing_nm);
                    prev = ui;
                }
                let current = |i: usize| ws.preg[i] / p.ocv_v;
                let violation = |i: usize| -slip_limit - ws.slip[i];
                let expected = [
                    (tv, t.torque_variation),
                    ((1..=4).map(|i| w.w_s * ws.slip[i].powi(2)).sum(), t.slip),
                    (-w.w_p * ws.preg.iter().take(4).sum::<f64>(), t.regen_power),
                    (
                        (1..=4)
                            .map(|i| c.slip_penalty * sp(violation(i) / slip_limit).powi(2))
                            .sum(),
                        t.slip_penalty,
                    ),
                    (
                        (0..4)
                            .map(|i| rho_i * sp((current(i) - charge_limit_a) / i_ref).powi(2))
                            .sum(),
                        t.current_penalty,
                    ),
                    ((1..=4).map(violation).fold(0.0, f64::max), t.max_slip_violation),
                    (
                        (0..4).map(|i| current(i) - charge_limit_a).fold(0.0, f64::max),
                        t.max_current_violation_a,
                    ),
                ];
                for (k, (want, got)) in expected.iter().enumerate() {
                    assert!(
                        (want - got).abs() <= 1e-12 * want.abs().max(1e-3),
                        "{case}, part {k}: {got} against {want}"
                    );
                }
                assert_eq!(t.max_slip_violation > 0.0, binding, "{case}: {t:?}");
                assert_eq!(t.max_current_violation_a > 0.0, binding, "{case}: {t:?}");
            }
        }
    }

    /// The Gauss-Newton Hessian (docs/nmpc.md §2.2) against its definition, built without the
    /// sensitivities: φ''(q)·∇q∇qᵀ for the slip of stages 1..N and P_reg of stages 0..N−1,
    /// with ∇q by central differences of [`Ocp::rollout`] and φ'' by central differences of
    /// the slope the gradient uses; the convex part of dℓ_P/dP·∂²P_reg/∂u_i² at the stage's
    /// own ω₁; the |ΔT| terms by second differences of their sum. On three instances, each
    /// with a different term setting the scale (the slip limit binding; the charge limit
    /// binding; neither, with sub-N·m torque steps where the |ΔT| term's curvature is large),
    /// with both schemes.
    #[test]
    fn gauss_newton_is_its_definition() {
        use crate::optimizer::test_support::{
            add_outer_dense, add_second_differences, assert_entries_close, rollout_differences, slope_derivative,
        };
        let n = 4;
        let steps = [-180.0, -120.0, -150.0, -60.0];
        let fine = [-60.0, -60.4, -59.7, -60.2];
        // A charge limit of `None` is set at stage 1's current, the others within 5·τ·I_ref of
        // it: the penalty's kink, where its curvature varies with the current.
        let cases = [
            ("slip limit", 0.01, Some(1000.0), steps),
            ("charge limit", 0.5, Some(20.0), steps),
            ("charge kink", 0.5, None, [-60.0; 4]),
            ("neither", 0.5, Some(1000.0), fine),
        ];
        for scheme in [PredictionScheme::LinearlyImplicitEuler, PredictionScheme::Sdirk2] {
            let o = ocp(n, scheme);
            for (name, slip_limit, charge_limit_a, u) in cases {
                let name = format!("{scheme:?}, {name}");
                let mut p = OcpParams {
                    slip_limit,
                    ..params(12.0)
                };
                let mut ws = Workspace::new(n);
                o.rollout(&p, &u, &mut ws);
                p.charge_limit_a = charge_limit_a.unwrap_or(ws.preg[1] / p.ocv_v);
                if charge_limit_a.is_none() {
                    let (iref, tau) = (Ocp::i_ref(&p), o.cost.penalty_smoothing);
                    let h: Vec<f64> = ws.preg[..n]
                        .iter()
                        .map(|q| (q / p.ocv_v - p.charge_limit_a) / iref)
                        .collect();
                    assert!(
                        h.iter().all(|h| h.abs() < 5.0 * tau) && h.iter().any(|h| h.abs() > 0.1 * tau),
                        "{name}: {h:?}"
                    );
                }
                o.gradient(&p, &u, &mut ws, &mut [0.0; 4]);
                let mut gn = vec![f64::NAN; n * n];
                o.gauss_newton(&p, &u, &mut ws, &mut gn);

                let sweep = |u: &[f64]| {
                    let mut ws = Workspace::new(n);
                    o.rollout(&p, u, &mut ws);
                    ws
                };
                let at = sweep(&u);
                let dq = rollout_differences(&u, 1e-3, |u| {
                    let ws = sweep(u);
                    vec![ws.slip, ws.preg]
                });
                let mut reference = vec![0.0; n * n];
                for i in 0..n {
                    let s = at.slip[i + 1];
                    let w = slope_derivative(&|s| o.slip_cost(&p, s).1, s, 1e-7);
                    add_outer_dense(&mut reference, &dq[0][i + 1], w);
                    let pr = at.preg[i];
                    let w = slope_derivative(&|q| o.power_cost(&p, q).1, pr, 1e-6 * (1.0 + pr.abs()));
                    add_outer_dense(&mut reference, &dq[1][i], w);
                    let w1 = Ocp::output(&p, i, at.x[i])[1];
                    let dp_du = |t: f64| o.model.regen_power(D4::var(t, 3), D4::cst(w1)).d[3];
                    let puu = slope_derivative(&dp_du, u[i], 1e-3 * (1.0 + u[i].abs()));
                    reference[i * n + i] += (o.power_cost(&p, pr).1 * puu).max(0.0);
                }
                add_second_differences(&mut reference, &u, 1e-2, |u| {
                    let mut prev = p.prev_torque_nm;
                    let mut j = 0.0;
                    for &ui in u {
                        j += o.cost.weights.w_u * o.smooth_abs(ui - prev).0;
                        prev = ui;
                    }
                    j
                });
                assert_entries_close(&name, &gn, &reference, 1e-4);
            }
        }
    }

    /// S_i = ∂x_i/∂u (docs/nmpc.md §2.1) against central differences of the rollout's states,
    /// and causal: exactly zero for u_j with j ≥ i. The workspace first serves a longer
    /// horizon, whose layout leaves non-zeros where the shorter one keeps its zeros.
    #[test]
    fn forward_sensitivities_are_the_rollouts_derivatives_and_causal() {
        for scheme in [PredictionScheme::LinearlyImplicitEuler, PredictionScheme::Sdirk2] {
            let p = params(12.0);
            let mut ws = Workspace::new(9);
            let long = ocp(9, scheme);
            let mut g = vec![0.0; 9];
            long.gradient(&p, &[-60.0; 9], &mut ws, &mut g);
            long.sensitivities(&mut ws);
            let n = 5;
            let o = ocp(n, scheme);
            let u = [-30.0, -55.0, -80.0, -20.0, -65.0];
            o.gradient(&p, &u, &mut ws, &mut g[..n]);
            o.sensitivities(&mut ws);
            let mut fd_ws = Workspace::new(n);
            for j in 0..n {
                let h = 1e-3;
                let (mut up, mut um) = (u, u);
                up[j] += h;
                um[j] -= h;
                o.rollout(&p, &up, &mut fd_ws);
                let xp = fd_ws.x.clone();
                o.rollout(&p, &um, &mut fd_ws);
                let xm = fd_ws.x.clone();
                for i in 1..=n {
                    let s = ws.sens[i * n + j];
                    for k in 0..3 {
                        let d = (xp[i][k] - xm[i][k]) / (2.0 * h);
                        if j >= i {
                            assert_eq!(s[k], 0.0, "{scheme:?}: S_{i}[{k}][{j}] must be zero");
                            assert_eq!(d, 0.0, "{scheme:?}: x_{i} cannot depend on u_{j}");
                        } else {
                            assert!(
                                (s[k] - d).abs() <= 1e-6 * (1.0 + d.abs()),
                                "{scheme:?}: S_{i}[{k}][{j}] = {} vs {d}",
                                s[k]
                            );
                        }
                    }
                }
            }
        }
    }

    /// The exact Hessian's base points come from the gradient pass's kept slopes and
    /// Jacobians: the same bits as the dual-number stage gradient recomputed there, at every
    /// stage and with either scheme, on an instance where the slip, current and power terms
    /// all have slopes (a slip limit at the front slip, a charge limit under the regen power);
    /// and the one-tangent λᵀ·∂Φ/∂u equals the four-tangent one, to the bit.
    #[test]
    fn the_exact_hessians_base_points_are_the_gradient_passs_to_the_bit() {
        for scheme in [PredictionScheme::LinearlyImplicitEuler, PredictionScheme::Sdirk2] {
            let n = 5;
            let o = ocp(n, scheme);
            let mut p = params(12.0);
            p.slip_limit = 0.05;
            p.charge_limit_a = 20.0;
            let u = [-30.0, -55.0, -80.0, -20.0, -65.0];
            let mut ws = Workspace::new(n);
            let mut g = vec![0.0; n];
            o.gradient(&p, &u, &mut ws, &mut g);
            for i in 1..=n {
                let ui = if i < n { u[i] } else { 0.0 };
                let lam_next = if i < n { ws.lam[i + 1] } else { [0.0; 3] };
                let fresh = o.stage_lagrangian_gradient(&p, i, ws.x[i], ui, lam_next);
                // ℓ_N is the front slip's alone: no slope in ω₂ or u there.
                let sloped = if i < n { 4 } else { 2 };
                assert!(
                    fresh[..sloped].iter().all(|d| *d != 0.0),
                    "{scheme:?}, stage {i}: {fresh:?}"
                );
                assert_eq!(
                    o.stage_lagrangian_gradient_kept(&p, &ws, i),
                    fresh,
                    "{scheme:?}, stage {i}"
                );
            }
            for i in 0..n {
                let b = ws.jac_u[i];
                let lam = ws.lam[i + 1];
                let kept = lam[0] * b[0] + lam[1] * b[1] + lam[2] * b[2];
                assert_ne!(kept, 0.0, "{scheme:?}, stage {i}");
                assert_eq!(
                    o.stage_model_gradient(&p, ws.x[i], u[i], lam),
                    kept,
                    "{scheme:?}, stage {i}"
                );
            }
        }
    }

    /// The exact Hessian overwrites its buffer (here filled with NaN first) and equals central
    /// differences of the exact gradient inside the box, where the charge limit binds (its
    /// current penalty's curvature counts) and each u_i differs (the differences are taken at
    /// the stage's own u_i), with either scheme; w_u = 0 as in the test below.
    #[test]
    fn the_exact_hessian_inside_the_box_under_the_charge_limit_matches_the_gradients_differences() {
        for scheme in [PredictionScheme::LinearlyImplicitEuler, PredictionScheme::Sdirk2] {
            let n = 4;
            let mut o = ocp(n, scheme);
            o.cost.weights.w_u = 0.0;
            let mut p = params(12.0);
            p.charge_limit_a = 20.0;
            let u = [-150.0, -60.0, -110.0, -20.0];
            let mut ws = Workspace::new(n);
            o.gradient(&p, &u, &mut ws, &mut vec![0.0; n]);
            assert!(
                ws.preg[..n].iter().any(|&pr| pr / p.ocv_v > p.charge_limit_a),
                "the charge limit binds somewhere: {:?}",
                &ws.preg[..n]
            );
            assert_exact_hessian_is_the_gradients_differences(&o, &p, &u, &mut vec![f64::NAN; n * n]);
        }
    }

    /// The exact Hessian at u = 0, the box's upper bound and the commonest point (a cold start,
    /// a withdrawal), is finite and equals central differences of the exact gradient, with
    /// either scheme (with `sdirk2` its ∂²Φ/∂u² term is a difference in u at u = 0). Without
    /// the |ΔT| term (w_u = 0; its analytic Hessian is checked in `tests/nmpc_gradient.rs`),
    /// whose curvature w_u/ε at ΔT = 0 would hide the model's terms.
    #[test]
    fn the_exact_hessian_at_zero_torque_matches_differences_of_the_gradient() {
        for scheme in [PredictionScheme::LinearlyImplicitEuler, PredictionScheme::Sdirk2] {
            let n = 4;
            let mut o = ocp(n, scheme);
            o.cost.weights.w_u = 0.0;
            let p = params(8.0);
            let u = [0.0; 4];
            assert_exact_hessian_is_the_gradients_differences(&o, &p, &u, &mut vec![0.0; n * n]);
        }
    }

    /// The exact Hessian of `o` at `u` into `h` (whatever `h` held), after a gradient pass at
    /// `u`: finite, and equal to central differences (step 1e-3 N·m) of the exact gradient
    /// to 1e-4 of its largest entry.
    fn assert_exact_hessian_is_the_gradients_differences(o: &Ocp, p: &OcpParams, u: &[f64], h: &mut [f64]) {
        let n = o.horizon;
        let scheme = o.model.integration.scheme;
        let mut ws = Workspace::new(n);
        o.gradient(p, u, &mut ws, &mut vec![0.0; n]);
        o.exact_hessian(p, u, &mut ws, h);
        assert!(h.iter().all(|x| x.is_finite()), "{scheme:?}: {h:?}");
        let scale = h.iter().fold(1e-12f64, |m, x| m.max(x.abs()));
        for k in 0..n {
            let step = 1e-3;
            let (mut up, mut um) = (u.to_vec(), u.to_vec());
            up[k] += step;
            um[k] -= step;
            let (mut gp, mut gm) = (vec![0.0; n], vec![0.0; n]);
            o.gradient(p, &up, &mut ws, &mut gp);
            o.gradient(p, &um, &mut ws, &mut gm);
            for r in 0..n {
                let d = (gp[r] - gm[r]) / (2.0 * step);
                assert!(
                    (h[r * n + k] - d).abs() <= 1e-4 * scale,
                    "{scheme:?}: H[{r}][{k}] = {} vs {d} (scale {scale})",
                    h[r * n + k]
                );
            }
        }
    }
}
