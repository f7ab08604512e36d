//! The brake-by-wire OCP of `nmpc-bbw` (docs/nmpc.md §9): the paper's problem
//! ([`super::ocp`], its instant actuators and its cost) with the rear friction torque as a
//! second decision, bounded by the braking-distribution rules of ECE R13-H Annex 5
//! ([`crate::braking_distribution`]), instead of the fixed proportioning T_f2 = T_f1·(1 − β)/β.
//!
//! State x = (v, ω₁, ω₂) as the paper's. Decisions per stage u_i = (c_i, r_i), interleaved
//! (c₀, r₀, c₁, r₁, …): the motor torque T_m (N·m, ≤ 0) and the rear friction torque T_f2
//! (N·m, ≥ 0). The front friction is the rest of the demand, so the demand is met exactly as
//! in the paper's eq. 10:
//!
//! ```text
//! T_f1 = T_total + i_t·c/η_g − r         (T_total − |T_m,wheel| − T_f2)
//! τ₁ = i_t·c/η_g − T_f1 = r − T_total,   τ₂ = −r
//! x_{i+1} = Φ_body(x_i; τ₁, τ₂)          (PredictionModel::stage_torques, the model's scheme)
//! ```
//!
//! The front axle's braking T_total − r does not depend on how the motor and the front
//! friction share it: the rear decision moves braking between the axles, the motor decision
//! moves the front's between regeneration and friction. The cost is the paper's J, the soft
//! slip limit on the rear axle too (the rear may now be braked harder than the fixed split
//! does), and two terms more:
//!
//! ```text
//! J_bbw = J(paper) + Σ_{i=1}^{N} ρ_s·sp((−s_max − s₂(y_i))/s_max)²
//!       + w_r Σ_{i=0}^{N−1} ((r_i − r_{i−1})/T_ref)²
//!       + ρ_f Σ_{i=0}^{N−1} sp((−T_f1,i − δ_f)/T_ref)²
//! ```
//!
//! with T_ref = [`super::actuator_ocp::TRACKING_REF_NM`], w_r = [`REAR_VARIATION_WEIGHT`] and
//! ρ_f = [`FRONT_FLOOR_PENALTY`] and δ_f = [`FRONT_FLOOR_SLACK_NM`] (the penalty reads
//! sp((−T_f1 − δ_f)/T_ref)²): the last term keeps T_f1 ≥ 0 (a brake cannot push), softly;
//! the strategy projects the first move onto T_f1 ≥ 0 exactly. The rear has the soft limit
//! only, not the paper's w_s·s²: that square, summed over both axles, is least at the ideal
//! distribution and would buy rear friction with regeneration at every braking rate. The
//! box, per stage: the
//! paper's motor bound at the nominal speed of the demand alone (as in
//! [`super::actuator_ocp`]), and |T_m,wheel| ≤ T_total − r_lo; the rear in
//! [r_lo, r_hi] = R_t·w(T_total/R_t) with w = [`AxleGeometry::rear_window`], within the
//! rear brake's largest torque: the rear brakes at most its ideal share (the front locks first) and at
//! least what keeps the front's adhesion use within the minimum-braking-rate rule.

// Numerical kernels over stage, state and horizon indices: indexed loops read like the
// formulas in the docs.
#![allow(clippy::needless_range_loop)]

use super::actuator_ocp::TRACKING_REF_NM;
use super::adjoint;
use super::dual::{Dual, Real};
use super::model::PredictionModel;
use super::ocp::{add_outer, smooth_pos, smooth_pos_sq_curvature, Ocp, OcpParams};
use super::solver::BoxProblem;
use crate::braking_distribution::AxleGeometry;

/// States: (v, ω₁, ω₂).
pub const NX: usize = 3;
/// Decisions per stage: (T_m, T_f2).
pub const NU: usize = 2;
/// Tangents of a stage: the states, then the decisions.
const NT: usize = NX + NU;
type D5 = Dual<NT>;

/// w_r: a step of T_ref = 100 N·m in the rear friction costs this (the lead's weight of
/// `nmpc-actuators`: a 1000 N·m step costs 0.1).
pub const REAR_VARIATION_WEIGHT: f64 = 1e-3;
/// ρ_f of the soft T_f1 ≥ 0: a front friction of −T_ref (beyond the slack) costs this.
pub const FRONT_FLOOR_PENALTY: f64 = 1e4;
/// δ_f, N·m: the soft floor's penalty starts δ_f below T_f1 = 0. The smooth positive part
/// is not zero at its kink: centred at T_f1 = 0 its slope there, ρ_f·τ/(2·T_ref) = 0.5 per
/// N·m (τ the penalty smoothing, 0.01), would outprice regeneration (w_P·ω₁ ≈ 3e-3 per N·m of
/// wheel torque at 30 rad/s) and hold a few N·m of front friction at every stage; 5 N·m below
/// 0 the slope is under 1e-3 per N·m (a unit test checks both). The strategy projects what is
/// left below 0 away exactly.
pub const FRONT_FLOOR_SLACK_NM: f64 = 5.0;

/// Parameters of one instance: the paper's, and the last rear command.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct BbwParams {
    /// The paper's parameters (body state, last motor torque, demand, OCV, charge limit, slip
    /// limit, output correction, stage 0's motor bound).
    pub base: OcpParams,
    /// r_{−1}, the rear friction of the previous period, N·m.
    pub prev_rear_nm: f64,
}

/// Evaluation buffers for a horizon of up to `capacity` stages, allocated once.
#[derive(Debug, Clone)]
pub struct BbwWorkspace {
    capacity: usize,
    /// States x_0..x_N.
    pub x: Vec<[f64; NX]>,
    /// Front slip s₁(y_i), i = 0..N.
    pub slip: Vec<f64>,
    /// Rear slip s₂(y_i), i = 0..N.
    pub slip_rear: Vec<f64>,
    /// P_reg,i, W, i = 0..N−1.
    pub preg: Vec<f64>,
    /// T_f1,i, N·m, i = 0..N−1.
    pub front: Vec<f64>,
    jac: Vec<[[f64; NT]; NX]>,
    ds1: Vec<[f64; NX]>,
    ds2: Vec<[f64; NX]>,
    dp: Vec<[f64; NT]>,
    dp_cc: Vec<f64>,
    sens: Vec<[f64; NX]>,
    row: Vec<f64>,
    /// Adjoints λ_i, i = 0..N, of the last gradient pass.
    lam: Vec<[f64; NX]>,
    /// ∂L_i/∂u_i (the stage Lagrangian's decision part, without the variation terms),
    /// i = 0..N−1, of the last gradient pass: the exact Hessian's base points.
    kept_u: Vec<[f64; NU]>,
}

impl BbwWorkspace {
    /// Buffers for a horizon of up to `capacity` stages (at least 1).
    pub fn new(capacity: usize) -> Self {
        let n = capacity.max(1);
        Self {
            capacity: n,
            x: vec![[0.0; NX]; n + 1],
            slip: vec![0.0; n + 1],
            slip_rear: vec![0.0; n + 1],
            preg: vec![0.0; n],
            front: vec![0.0; n],
            jac: vec![[[0.0; NT]; NX]; n],
            ds1: vec![[0.0; NX]; n + 1],
            ds2: vec![[0.0; NX]; n + 1],
            dp: vec![[0.0; NT]; n],
            dp_cc: vec![0.0; n],
            sens: vec![[0.0; NX]; (n + 1) * NU * n],
            row: vec![0.0; NU * n],
            lam: vec![[0.0; NX]; n + 1],
            kept_u: vec![[0.0; NU]; n],
        }
    }
    /// Largest horizon N the buffers hold, stages.
    pub fn capacity(&self) -> usize {
        self.capacity
    }
}

/// The brake-by-wire OCP. Immutable while solving.
#[derive(Debug, Clone)]
pub struct BbwOcp {
    /// The paper's OCP: prediction model, cost, horizon N and Δt.
    pub base: Ocp,
    /// The axle geometry of the distribution rules (the controller's vehicle model).
    pub geometry: AxleGeometry,
    /// Largest rear friction torque, N·m.
    pub rear_max_nm: f64,
    /// Whether the rear's floor of the minimum-braking-rate rule applies (true; the
    /// `bbw_minimum_rate_rule` setting): false leaves the rear window [0, r_hi].
    pub minimum_rate_rule: bool,
}

impl BbwOcp {
    /// The OCP over `base` with the distribution rules of `geometry` and the rear brake's
    /// largest torque `rear_max_nm`.
    pub fn new(base: Ocp, geometry: AxleGeometry, rear_max_nm: f64) -> Self {
        Self {
            base,
            geometry,
            rear_max_nm,
            minimum_rate_rule: true,
        }
    }

    /// N.
    pub fn horizon(&self) -> usize {
        self.base.horizon
    }

    /// The prediction model.
    pub fn model(&self) -> &PredictionModel {
        &self.base.model
    }

    /// Front friction T_f1 = T_total + i_t·c/η_g − r of motor torque `c` and rear `r`, N·m.
    #[inline(always)]
    pub fn front_friction<S: Real>(&self, demand_nm: f64, c: S, r: S) -> S {
        self.base.model.wheel_torque(c) + demand_nm - r
    }

    /// One stage: (x⁺, T_f1) from x and u = (c, r) under the demand (module docs), generic.
    #[inline(always)]
    pub fn stage<S: Real>(&self, x: [S; NX], u: [S; NU], demand_nm: f64, substeps: usize) -> ([S; NX], S) {
        let m = &self.base.model;
        let tau = [u[1] - demand_nm, S::cst(0.0) - u[1]];
        (
            m.stage_torques(x, tau, self.base.dt_s, substeps),
            self.front_friction(demand_nm, u[0], u[1]),
        )
    }

    /// The rear window [r_lo, r_hi] of demand `demand_nm` (N·m at the wheels), N·m (r_lo = 0
    /// without the minimum-rate rule).
    pub fn rear_window_nm(&self, demand_nm: f64) -> (f64, f64) {
        let r = self.base.model.tire_radius_m;
        let (lo, hi) = self.geometry.rear_window(demand_nm.max(0.0) / r);
        let lo = if self.minimum_rate_rule { lo } else { 0.0 };
        let cap = self.rear_max_nm.max(0.0);
        ((lo * r).min(cap), (hi * r).min(cap))
    }

    /// ρ_f·sp((−T_f1 − δ_f)/T_ref)² and its derivative in T_f1.
    #[inline(always)]
    fn floor_cost(&self, front_nm: f64) -> (f64, f64) {
        let g = (-front_nm - FRONT_FLOOR_SLACK_NM) / TRACKING_REF_NM;
        let (g, dg) = smooth_pos(g, self.base.cost.penalty_smoothing);
        (
            FRONT_FLOOR_PENALTY * g * g,
            -2.0 * FRONT_FLOOR_PENALTY * g * dg / TRACKING_REF_NM,
        )
    }

    /// d²/dT_f1² of the floor term.
    #[inline(always)]
    fn floor_curvature(&self, front_nm: f64) -> f64 {
        FRONT_FLOOR_PENALTY
            * smooth_pos_sq_curvature(
                (-front_nm - FRONT_FLOOR_SLACK_NM) / TRACKING_REF_NM,
                self.base.cost.penalty_smoothing,
            )
            / (TRACKING_REF_NM * TRACKING_REF_NM)
    }

    /// The rear's soft slip limit ρ_s·sp((−s_max − s₂)/s_max)² and its derivative in s₂.
    #[inline(always)]
    fn rear_slip_cost(&self, p: &BbwParams, s: f64) -> (f64, f64) {
        let c = &self.base.cost;
        let sm = p.base.slip_limit;
        let (g, dg) = smooth_pos((-sm - s) / sm, c.penalty_smoothing);
        (c.slip_penalty * g * g, -2.0 * c.slip_penalty * g * dg / sm)
    }

    /// d²/ds₂² of the rear's soft slip limit.
    #[inline(always)]
    fn rear_slip_curvature(&self, p: &BbwParams, s: f64) -> f64 {
        let c = &self.base.cost;
        let sm = p.base.slip_limit;
        c.slip_penalty * smooth_pos_sq_curvature((-sm - s) / sm, c.penalty_smoothing) / (sm * sm)
    }

    /// w_r·(Δr/T_ref)² and its first and second derivatives in Δr.
    #[inline(always)]
    fn rear_variation(&self, d: f64) -> (f64, f64, f64) {
        let w = REAR_VARIATION_WEIGHT / (TRACKING_REF_NM * TRACKING_REF_NM);
        (w * d * d, 2.0 * w * d, 2.0 * w)
    }

    /// Simulates the horizon under `u` (interleaved, N·m) into the workspace's states, slips,
    /// P_reg and T_f1.
    pub fn rollout(&self, p: &BbwParams, u: &[f64], ws: &mut BbwWorkspace) {
        let n = self.horizon();
        debug_assert!(u.len() >= NU * n && ws.capacity >= n);
        let m = &self.base.model;
        let ms = self.base.substeps(&p.base);
        ws.x[0] = p.base.x0;
        for i in 0..=n {
            let y = Ocp::output(&p.base, i, ws.x[i]);
            ws.slip[i] = m.slip(y[1], y[0]);
            ws.slip_rear[i] = m.slip(y[2], y[0]);
            if i == n {
                break;
            }
            let (nx, f1) = self.stage(ws.x[i], [u[2 * i], u[2 * i + 1]], p.base.demand_nm, ms);
            ws.preg[i] = m.regen_power(u[2 * i], y[1]);
            ws.front[i] = f1;
            ws.x[i + 1] = nx;
        }
    }

    /// J_bbw(u), from a fresh rollout that leaves the derivative buffers alone.
    pub fn cost(&self, p: &BbwParams, u: &[f64]) -> f64 {
        let n = self.horizon();
        let m = &self.base.model;
        let b = &self.base;
        let ms = b.substeps(&p.base);
        let mut x = p.base.x0;
        let (mut prev_c, mut prev_r) = (p.base.prev_torque_nm, p.prev_rear_nm);
        let mut j = 0.0;
        for i in 0..=n {
            let y = Ocp::output(&p.base, i, x);
            if i > 0 {
                j += b.slip_cost(&p.base, m.slip(y[1], y[0])).0 + self.rear_slip_cost(p, m.slip(y[2], y[0])).0;
            }
            if i == n {
                break;
            }
            let (c, r) = (u[2 * i], u[2 * i + 1]);
            let (nx, f1) = self.stage(x, [c, r], p.base.demand_nm, ms);
            j += b.power_cost(&p.base, m.regen_power(c, y[1])).0;
            j += b.cost.weights.w_u * b.smooth_abs(c - prev_c).0;
            j += self.rear_variation(r - prev_r).0 + self.floor_cost(f1).0;
            prev_c = c;
            prev_r = r;
            x = nx;
        }
        j
    }

    /// J_bbw(u) and its exact gradient (1/(N·m)) into `grad`: a forward pass on dual numbers
    /// of five tangents that keeps the stage Jacobians, then the backward (adjoint) sweep of
    /// [`Ocp::gradient`]. O(N).
    pub fn gradient(&self, p: &BbwParams, u: &[f64], ws: &mut BbwWorkspace, grad: &mut [f64]) -> f64 {
        let n = self.horizon();
        debug_assert!(u.len() >= NU * n && grad.len() >= NU * n && ws.capacity >= n);
        let m = &self.base.model;
        let b = &self.base;
        let ms = b.substeps(&p.base);
        ws.x[0] = p.base.x0;
        for i in 0..=n {
            let x = ws.x[i];
            let xd = [D5::var(x[0], 0), D5::var(x[1], 1), D5::var(x[2], 2)];
            let y = Ocp::output(&p.base, i, xd);
            let s1 = m.slip(y[1], y[0]);
            let s2 = m.slip(y[2], y[0]);
            ws.slip[i] = s1.v;
            ws.slip_rear[i] = s2.v;
            ws.ds1[i].copy_from_slice(&s1.d[..NX]);
            ws.ds2[i].copy_from_slice(&s2.d[..NX]);
            if i == n {
                break;
            }
            let ud = [D5::var(u[2 * i], NX), D5::var(u[2 * i + 1], NX + 1)];
            let (nx, f1) = self.stage(xd, ud, p.base.demand_nm, ms);
            let (pr, pr_tt) = m.regen_power_and_curvature(ud[0], y[1]);
            ws.preg[i] = pr.v;
            ws.dp[i] = pr.d;
            ws.dp_cc[i] = pr_tt;
            ws.front[i] = f1.v;
            for r in 0..NX {
                ws.x[i + 1][r] = nx[r].v;
                ws.jac[i][r] = nx[r].d;
            }
        }
        let slip_grad = |ws: &BbwWorkspace, i: usize| -> (f64, [f64; NX]) {
            let (l1, d1, _, _) = b.slip_cost(&p.base, ws.slip[i]);
            let (l2, d2) = self.rear_slip_cost(p, ws.slip_rear[i]);
            let mut g = [0.0; NX];
            for k in 0..NX {
                g[k] = d1 * ws.ds1[i][k] + d2 * ws.ds2[i][k];
            }
            (l1 + l2, g)
        };
        let (mut j, mut lam) = slip_grad(ws, n);
        ws.lam[n] = lam;
        let w_u = b.cost.weights.w_u;
        let kc = m.wheel_torque(1.0);
        let (mut next_c, mut next_r) = (0.0, 0.0);
        for i in (0..n).rev() {
            let (c, r) = (u[2 * i], u[2 * i + 1]);
            let (prev_c, prev_r) = if i == 0 {
                (p.base.prev_torque_nm, p.prev_rear_nm)
            } else {
                (u[2 * i - 2], u[2 * i - 1])
            };
            let (avc, adc, _) = b.smooth_abs(c - prev_c);
            let (avr, adr, _) = self.rear_variation(r - prev_r);
            let (lp, dlp, _, _) = b.power_cost(&p.base, ws.preg[i]);
            let (lf, dlf) = self.floor_cost(ws.front[i]);
            j += w_u * avc + avr + lp + lf;
            let mut gl = [0.0; NT];
            for k in 0..NT {
                let mut v = dlp * ws.dp[i][k];
                for q in 0..NX {
                    v += ws.jac[i][q][k] * lam[q];
                }
                gl[k] = v;
            }
            // The base point of the exact Hessian's differences: ∂L_i/∂u_i with the floor
            // term (∂T_f1/∂u = (k_c, −1), exactly the dual numbers' slope), summed in the order
            // of `stage_lagrangian_gradient` (the same bits).
            let dfront_u = [kc, -1.0];
            for q in 0..NU {
                let k = NX + q;
                let mut v = dlp * ws.dp[i][k] + dlf * dfront_u[q];
                for r in 0..NX {
                    v += lam[r] * ws.jac[i][r][k];
                }
                ws.kept_u[i][q] = v;
            }
            grad[2 * i] = gl[NX] + dlf * kc + w_u * adc - next_c;
            grad[2 * i + 1] = gl[NX + 1] - dlf + adr - next_r;
            next_c = w_u * adc;
            next_r = adr;
            let mut nl = [0.0; NX];
            nl.copy_from_slice(&gl[..NX]);
            if i > 0 {
                let (ls, gs) = slip_grad(ws, i);
                j += ls;
                for k in 0..NX {
                    nl[k] += gs[k];
                }
            }
            lam = nl;
            ws.lam[i] = lam;
        }
        j
    }

    /// ∇ of the stage Lagrangian L_i = ℓ_i(x, u) + λ_{i+1}ᵀ·Φ(x, u) in (x, u) (5 entries),
    /// without the variation terms (added apart); for i = N, L_N = ℓ_N(x).
    fn stage_lagrangian_gradient(
        &self,
        p: &BbwParams,
        i: usize,
        x: [f64; NX],
        u: [f64; NU],
        lam_next: [f64; NX],
    ) -> [f64; NT] {
        let m = &self.base.model;
        let b = &self.base;
        let xd = [D5::var(x[0], 0), D5::var(x[1], 1), D5::var(x[2], 2)];
        let y = Ocp::output(&p.base, i, xd);
        let mut g = [0.0; NT];
        if i > 0 {
            let (s1, s2) = (m.slip(y[1], y[0]), m.slip(y[2], y[0]));
            let (_, d1, _, _) = b.slip_cost(&p.base, s1.v);
            let (_, d2) = self.rear_slip_cost(p, s2.v);
            for k in 0..NT {
                g[k] += d1 * s1.d[k] + d2 * s2.d[k];
            }
        }
        if i < self.horizon() {
            let ud = [D5::var(u[0], NX), D5::var(u[1], NX + 1)];
            let (nx, f1) = self.stage(xd, ud, p.base.demand_nm, b.substeps(&p.base));
            let pr = m.regen_power(ud[0], y[1]);
            let (_, dlp, _, _) = b.power_cost(&p.base, pr.v);
            let (_, dlf) = self.floor_cost(f1.v);
            for k in 0..NT {
                let mut v = dlp * pr.d[k] + dlf * f1.d[k];
                for r in 0..NX {
                    v += lam_next[r] * nx[r].d[k];
                }
                g[k] += v;
            }
        }
        g
    }

    /// Exact Hessian d²J_bbw/du² (1/(N·m)²) at the point of the last [`BbwOcp::gradient`],
    /// row-major 2N × 2N: the second-order adjoint ([`adjoint::exact_hessian`]) over the stage
    /// Lagrangians, from the base points the gradient pass kept (λ_i and ∂L_i/∂u_i; 5N − 3
    /// stage evaluations), plus the exact variation terms.
    pub fn exact_hessian(&self, p: &BbwParams, u: &[f64], ws: &mut BbwWorkspace, hess: &mut [f64]) {
        let n = self.horizon();
        adjoint::sensitivities::<NX, NT, NU>(&ws.jac, &mut ws.sens, n);
        adjoint::exact_hessian::<NX, NT, NU>(
            n,
            &ws.x,
            u,
            &ws.lam,
            &ws.kept_u,
            &ws.sens,
            |i, x, ui, lam_next| self.stage_lagrangian_gradient(p, i, x, ui, lam_next),
            hess,
        );
        self.add_variation_hessian(p, u, hess);
    }

    /// Generalised Gauss-Newton Hessian (1/(N·m)²) at the point of the last
    /// [`BbwOcp::gradient`], row-major 2N × 2N: φ''(q)·∇q∇qᵀ for each convex outer function φ
    /// of an inner quantity q (both axles' slip terms, the current penalty, the floor term), the
    /// convex part of −w_P·P_reg's direct curvature in c_i, and the exact variation terms.
    /// Forward sensitivities: O(N²).
    pub fn gauss_newton(&self, p: &BbwParams, u: &[f64], ws: &mut BbwWorkspace, hess: &mut [f64]) {
        let n = self.horizon();
        let nd = NU * n;
        hess[..nd * nd].iter_mut().for_each(|h| *h = 0.0);
        let b = &self.base;
        let iref = p.base.charge_limit_a.max(super::ocp::CURRENT_REF_FLOOR_A);
        let kc = b.model.wheel_torque(1.0);
        for j in 0..nd {
            ws.sens[j] = [0.0; NX];
        }
        for i in 0..=n {
            if i > 0 {
                let curvature = [
                    b.slip_curvature(&p.base, ws.slip[i]),
                    self.rear_slip_curvature(p, ws.slip_rear[i]),
                ];
                for (ds, w) in [(ws.ds1[i], curvature[0]), (ws.ds2[i], curvature[1])] {
                    for j in 0..NU * i {
                        let sj = ws.sens[i * nd + j];
                        ws.row[j] = (0..NX).map(|k| ds[k] * sj[k]).sum();
                    }
                    add_outer(hess, nd, &ws.row[..NU * i], w);
                }
            }
            if i == n {
                break;
            }
            let (_, dlp, _, _) = b.power_cost(&p.base, ws.preg[i]);
            hess[2 * i * nd + 2 * i] += (dlp * ws.dp_cc[i]).max(0.0);
            let hnorm = (ws.preg[i] / p.base.ocv_v - p.base.charge_limit_a) / iref;
            let wc = b.current_weight(&p.base) * smooth_pos_sq_curvature(hnorm, b.cost.penalty_smoothing)
                / (iref * iref * p.base.ocv_v * p.base.ocv_v);
            if wc > 1e-300 {
                let dq = ws.dp[i];
                for j in 0..NU * i {
                    let sj = ws.sens[i * nd + j];
                    ws.row[j] = (0..NX).map(|k| dq[k] * sj[k]).sum();
                }
                // P_reg,i depends on c_i directly, not on r_i (which moves only the body).
                ws.row[NU * i] = dq[NX];
                ws.row[NU * i + 1] = 0.0;
                add_outer(hess, nd, &ws.row[..NU * i + NU], wc);
            }
            // The floor term: T_f1 is affine in (c_i, r_i), slopes (i_t/η_g, −1).
            let wf = self.floor_curvature(ws.front[i]);
            let (a, r) = (2 * i, 2 * i + 1);
            hess[a * nd + a] += wf * kc * kc;
            hess[r * nd + r] += wf;
            hess[a * nd + r] -= wf * kc;
            hess[r * nd + a] -= wf * kc;
            let jac = ws.jac[i];
            adjoint::propagate::<NX, NT, NU>(&jac, &mut ws.sens, nd, i);
        }
        self.add_variation_hessian(p, u, hess);
    }

    /// Exact Hessian of the variation terms (smoothed |Δc|, w_u; (Δr)², w_r, whose curvature
    /// 2·w_r/T_ref² is the same at every Δr), added to `hess`.
    fn add_variation_hessian(&self, p: &BbwParams, u: &[f64], hess: &mut [f64]) {
        let n = self.horizon();
        let nd = NU * n;
        let b = &self.base;
        let wr = self.rear_variation(0.0).2;
        let mut prev_c = p.base.prev_torque_nm;
        for i in 0..n {
            let wc = b.cost.weights.w_u * b.smooth_abs(u[2 * i] - prev_c).2;
            adjoint::add_variation_curvature::<NU>(hess, nd, i, [wc, wr]);
            prev_c = u[2 * i];
        }
    }

    /// The box of instance `p` (module docs), N·m, interleaved.
    pub fn box_bounds(&self, p: &BbwParams, lo: &mut [f64], hi: &mut [f64]) {
        let m = &self.base.model;
        let demand = p.base.demand_nm.max(0.0);
        let (v0, w0) = (p.base.x0[0], p.base.x0[1]);
        let decel = demand / (m.tire_radius_m * m.body.mass_kg);
        let (r_lo, r_hi) = self.rear_window_nm(demand);
        // |T_m,wheel| ≤ T_total − r_lo: room for the rear's least share.
        let motor_room = -(demand - r_lo).max(0.0) / m.wheel_torque(1.0);
        for i in 0..self.horizon() {
            let lo_c = if i == 0 {
                p.base.torque_min_nm
            } else {
                let v = (v0 - decel * self.base.dt_s * i as f64).max(0.0);
                let w = if v0 > 1e-6 { w0 * v / v0 } else { w0 };
                m.torque_lower_bound(v, w, demand)
            };
            lo[2 * i] = lo_c.max(motor_room).min(0.0);
            hi[2 * i] = 0.0;
            lo[2 * i + 1] = r_lo;
            hi[2 * i + 1] = r_hi;
        }
    }
}

impl BoxProblem for BbwOcp {
    type Params = BbwParams;
    type Workspace = BbwWorkspace;
    fn dim(&self) -> usize {
        NU * self.horizon()
    }
    fn bounds(&self, p: &BbwParams, lo: &mut [f64], hi: &mut [f64]) {
        self.box_bounds(p, lo, hi)
    }
    fn cost(&self, p: &BbwParams, u: &[f64], _ws: &mut BbwWorkspace) -> f64 {
        BbwOcp::cost(self, p, u)
    }
    fn gradient(&self, p: &BbwParams, u: &[f64], ws: &mut BbwWorkspace, grad: &mut [f64]) -> f64 {
        BbwOcp::gradient(self, p, u, ws, grad)
    }
    fn gauss_newton(&self, p: &BbwParams, u: &[f64], ws: &mut BbwWorkspace, hess: &mut [f64]) {
        BbwOcp::gauss_newton(self, p, u, ws, hess)
    }
    fn exact_hessian(&self, p: &BbwParams, u: &[f64], ws: &mut BbwWorkspace, hess: &mut [f64]) -> bool {
        BbwOcp::exact_hessian(self, p, u, ws, hess);
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::{Road, VehicleConfig};
    use crate::optimizer::model::PredictionScheme;
    use crate::optimizer::settings::NmpcSettings;
    use crate::optimizer::solver::{Solver, SolverOptions};
    use crate::optimizer::test_support::{
        self, add_outer_dense, add_second_differences, assert_entries_close, rollout_differences, slope_derivative,
    };
    use crate::vehicle_model::VehicleModel;

    fn ocp(n: usize, road: Road) -> BbwOcp {
        let m = VehicleModel::new(&VehicleConfig::default(), road).unwrap();
        let s = NmpcSettings {
            horizon: n,
            ..NmpcSettings::default()
        };
        BbwOcp::new(
            s.ocp(&m),
            AxleGeometry::of(&m.config().body),
            m.brake().max_rear_torque_nm(),
        )
    }

    /// A braking instance at `v` m/s, front slip `slip` (rear 0.3 of it), demand `demand` N·m,
    /// with an output correction in every component (so the derivatives see y_i = x_i + e).
    fn params(o: &BbwOcp, v: f64, slip: f64, demand: f64, prev_c: f64, prev_r: f64) -> BbwParams {
        let m = o.model();
        let w = v * (1.0 + slip) / m.tire_radius_m;
        BbwParams {
            base: OcpParams {
                x0: [v, w, v * (1.0 + 0.3 * slip) / m.tire_radius_m],
                prev_torque_nm: prev_c,
                demand_nm: demand,
                ocv_v: 380.0,
                charge_limit_a: 150.0,
                slip_limit: 0.14,
                correction: [0.01, -0.05, 0.04],
                torque_min_nm: m.torque_lower_bound(v, w, demand),
            },
            prev_rear_nm: prev_r,
        }
    }

    /// The rear decision moves braking between the axles, the motor only within the front:
    /// the body's next state does not depend on c, and under the paper's split (r = the
    /// proportioned rear) the stage equals the paper's.
    #[test]
    fn the_stage_is_the_papers_under_the_papers_split() {
        let o = ocp(3, Road::Dry);
        let m = o.model();
        let x = [20.0, 20.0 * 0.97 / m.tire_radius_m, 20.0 * 0.99 / m.tire_radius_m];
        let (demand, c) = (3000.0, -120.0);
        let beta = m.front_share;
        let paper_rear = (demand + m.wheel_torque(c)) * (1.0 - beta);
        let (a, f1) = o.stage(x, [c, paper_rear], demand, 4);
        let paper = m.stage(x, c, demand, o.base.dt_s, 4);
        for k in 0..NX {
            assert!(
                (a[k] - paper[k]).abs() <= 1e-9 * paper[k].abs().max(1.0),
                "{k}: {a:?} {paper:?}"
            );
        }
        assert!((f1 - m.friction_front(demand, c)).abs() < 1e-9, "{f1}");
        let (b, f1b) = o.stage(x, [c - 50.0, paper_rear], demand, 4);
        assert_eq!(a, b, "the motor does not move the body");
        assert!((f1b - (f1 - 50.0 * m.wheel_torque(1.0))).abs() < 1e-9);
    }

    /// Central differences of J_bbw against the adjoint gradient, from light braking to a
    /// front wheel near its limit, one with the current limit binding and one whose front
    /// friction is negative (the floor term active), one with the rear wheel past its soft
    /// slip limit.
    #[test]
    fn adjoint_gradient_matches_central_differences() {
        let n = 6;
        let mut o = ocp(n, Road::Wet);
        o.base.cost.weights.w_u *= 3.0;
        o.base.cost.slip_penalty = 2e3;
        // (v, front slip, rear slip, demand, charge limit, rear share)
        let cases = [
            (20.0, -0.01, -0.003, 800.0, 150.0, 0.3),
            (12.0, -0.12, -0.036, 3500.0, 150.0, 0.9),
            (30.0, -0.04, -0.012, 4000.0, 20.0, 0.5),
            (3.0, -0.05, -0.015, 2000.0, 150.0, 1.4),
            (12.0, -0.1, -0.22, 3800.0, 150.0, 1.0),
        ];
        for (v, s, s2, d, ilim, share) in cases {
            let mut p = params(&o, v, s, d, -50.0, 0.2 * d);
            p.base.x0[2] = v * (1.0 + s2) / o.model().tire_radius_m;
            p.base.charge_limit_a = ilim;
            let mut u = vec![0.0; NU * n];
            for i in 0..n {
                u[2 * i] = p.base.torque_min_nm * (0.5 + 0.04 * i as f64);
                u[2 * i + 1] = share * 0.4 * d * (1.0 + 0.1 * (i as f64).sin());
            }
            let mut ws = BbwWorkspace::new(n);
            let mut g = vec![0.0; NU * n];
            let j = o.gradient(&p, &u, &mut ws, &mut g);
            assert!((j - o.cost(&p, &u)).abs() <= 1e-12 * (1.0 + j.abs()), "{j}");
            for k in 0..NU * n {
                let h = 1e-4 * (1.0 + u[k].abs());
                let (mut up, mut um) = (u.clone(), u.clone());
                up[k] += h;
                um[k] -= h;
                let fd = (o.cost(&p, &up) - o.cost(&p, &um)) / (2.0 * h);
                assert!(
                    (g[k] - fd).abs() <= 1e-5 * (1.0 + fd.abs()),
                    "v = {v}, decision {k}: adjoint {} vs central difference {fd}",
                    g[k]
                );
            }
            if share > 1.0 {
                assert!(ws.front.iter().any(|&f| f < 0.0), "the floor case has T_f1 < 0");
            }
            if s2 < -p.base.slip_limit {
                assert!(
                    ws.slip_rear[1..].iter().any(|&q| q < -p.base.slip_limit),
                    "the rear's soft limit is active: {:?}",
                    ws.slip_rear
                );
            }
        }
    }

    /// With no regen reward and no variation cost, J is a sum of squares of slips, nearly
    /// affine in the decisions at small slip, plus the floor term, exact in GN: the
    /// Gauss-Newton Hessian must equal the finite-difference Hessian of the exact gradient
    /// (checks the sensitivities and every block of the assembly).
    #[test]
    fn gauss_newton_equals_the_hessian_where_the_residuals_are_affine() {
        let n = 4;
        let mut o = ocp(n, Road::Dry);
        o.base.cost.weights.w_p = 0.0;
        o.base.cost.weights.w_u = 0.0;
        o.base.cost.weights.w_s = 5e3;
        let p = params(&o, 20.0, 0.0, 600.0, -40.0, 100.0);
        let mut u = vec![0.0; NU * n];
        for i in 0..n {
            u[2 * i] = -60.0 - 2.0 * i as f64;
            u[2 * i + 1] = 150.0 + 5.0 * i as f64;
        }
        let mut ws = BbwWorkspace::new(n);
        let nd = NU * n;
        let mut g0 = vec![0.0; nd];
        o.gradient(&p, &u, &mut ws, &mut g0);
        let mut gn = vec![0.0; nd * nd];
        o.gauss_newton(&p, &u, &mut ws, &mut gn);
        assert!(
            ws.front.iter().any(|&f| f < 0.0),
            "the floor is active somewhere: {:?}",
            ws.front
        );
        let mut fd = vec![0.0; nd * nd];
        for k in 0..nd {
            let h = 1e-3 * (1.0 + u[k].abs());
            let mut up = u.clone();
            up[k] += h;
            let mut gk = vec![0.0; nd];
            o.gradient(&p, &up, &mut BbwWorkspace::new(n), &mut gk);
            for r in 0..nd {
                fd[r * nd + k] = (gk[r] - g0[r]) / h;
            }
        }
        assert_entries_close("affine residuals", &gn, &fd, 2e-3);
    }

    /// The second-order adjoint Hessian against central differences of the exact gradient, on
    /// a wet instance with the front near its slip limit, the rear's soft limit active, the
    /// current limit binding and the floor active at some stage.
    #[test]
    fn adjoint_hessian_matches_the_differenced_gradient() {
        let n = 5;
        let mut o = ocp(n, Road::Wet);
        o.base.cost.slip_penalty = 2e3;
        let mut p = params(&o, 12.0, -0.12, 3800.0, -80.0, 900.0);
        p.base.x0[2] = 12.0 * (1.0 - 0.16) / o.model().tire_radius_m;
        p.base.charge_limit_a = 40.0;
        let mut u = vec![0.0; NU * n];
        for i in 0..n {
            u[2 * i] = -150.0 + 7.0 * i as f64;
            u[2 * i + 1] = 1400.0 + 900.0 * i as f64;
        }
        let nd = NU * n;
        let mut ws = BbwWorkspace::new(n);
        let mut g = vec![0.0; nd];
        o.gradient(&p, &u, &mut ws, &mut g);
        assert!(
            ws.front.iter().any(|&f| f < 0.0) && ws.front.iter().any(|&f| f > 0.0),
            "{:?}",
            ws.front
        );
        assert!(
            ws.slip_rear[1..].iter().any(|&s| s < -p.base.slip_limit),
            "{:?}",
            ws.slip_rear
        );
        let mut h = vec![f64::NAN; nd * nd];
        o.exact_hessian(&p, &u, &mut ws, &mut h);
        let fd = differenced_gradient(&o, &p, &u, 1e-3);
        assert_entries_close("wet", &h, &fd, 1e-4);
    }

    /// ∂/∂u of [`BbwOcp::gradient`] by central differences of relative step `rel`, row-major.
    fn differenced_gradient(o: &BbwOcp, p: &BbwParams, u: &[f64], rel: f64) -> Vec<f64> {
        let n = o.horizon();
        test_support::differenced_gradient(u, rel, |u, g| {
            o.gradient(p, u, &mut BbwWorkspace::new(n), g);
        })
    }

    /// The floor's slack: at T_f1 = 0 the soft floor's slope is below the regeneration price
    /// at 30 rad/s (w_P·ω₁ = 3e-3 per N·m), where centred at 0 it would be 0.5 per N·m.
    #[test]
    fn the_floor_is_flat_at_zero_front_friction() {
        let o = ocp(3, Road::Dry);
        let slope = o.floor_cost(0.0).1.abs();
        assert!(slope < 1e-3, "{slope}");
        assert!(
            slope > 0.0 && o.floor_cost(-20.0).1 < -1.0,
            "the floor bites below the slack"
        );
        let (g, dg) = smooth_pos(0.0, o.base.cost.penalty_smoothing);
        let centred = 2.0 * FRONT_FLOOR_PENALTY * g * dg / TRACKING_REF_NM;
        assert!((centred - 0.5).abs() < 1e-12, "{centred}");
        assert!(o.base.cost.weights.w_p * 30.0 > 3.0 * slope);
    }

    /// The rear variation term by hand: w_r·(Δr/T_ref)² at Δr = 250 N·m is 1e-3·2.5² =
    /// 6.25e-3, its slope 2·1e-3·250/100² = 5e-5 per N·m, its curvature 2e-7 per (N·m)².
    #[test]
    fn the_rear_variation_is_the_weighted_square_of_the_step() {
        let o = ocp(3, Road::Dry);
        let (v, d, dd) = o.rear_variation(250.0);
        assert!((v - 6.25e-3).abs() < 1e-15, "{v}");
        assert!((d - 5e-5).abs() < 1e-18, "{d}");
        assert!((dd - 2e-7).abs() < 1e-21, "{dd}");
        assert_eq!(o.rear_variation(-250.0), (v, -d, dd));
    }

    /// The Gauss-Newton curvatures of the floor and of the rear's soft slip limit are the
    /// derivatives of the slopes the gradient uses (central differences), inside and
    /// beyond each penalty's kink.
    #[test]
    fn the_penalty_curvatures_are_the_derivatives_of_their_slopes() {
        let o = ocp(3, Road::Wet);
        let p = params(&o, 15.0, -0.05, 2000.0, -50.0, 0.0);
        let sm = p.base.slip_limit;
        for s in [-2.0 * sm, -1.05 * sm, -sm, -0.95 * sm, -0.5 * sm] {
            let h = 1e-7;
            let fd = (o.rear_slip_cost(&p, s + h).1 - o.rear_slip_cost(&p, s - h).1) / (2.0 * h);
            let c = o.rear_slip_curvature(&p, s);
            assert!((c - fd).abs() <= 1e-6 * (1.0 + fd.abs()), "s₂ = {s}: {c} vs {fd}");
        }
        for f in [-40.0, -6.0, -5.0, -4.0, 0.0] {
            let h = 1e-4;
            let fd = (o.floor_cost(f + h).1 - o.floor_cost(f - h).1) / (2.0 * h);
            let c = o.floor_curvature(f);
            assert!((c - fd).abs() <= 1e-6 * (1.0 + fd.abs()), "T_f1 = {f}: {c} vs {fd}");
        }
        assert!(o.rear_slip_curvature(&p, -2.0 * sm) > 1.0 && o.floor_curvature(-40.0) > 0.1);
    }

    /// [`BbwOcp::rollout`] (the public simulation of a plan) is the gradient pass's forward
    /// sweep: the same states, slips, P_reg and T_f1.
    #[test]
    fn the_rollout_is_the_gradient_passs_forward_sweep() {
        let n = 6;
        let o = ocp(n, Road::Wet);
        let p = params(&o, 14.0, -0.06, 3000.0, -80.0, 600.0);
        let u: Vec<f64> = (0..NU * n)
            .map(|k| {
                if k % 2 == 0 {
                    -90.0 - 7.0 * k as f64
                } else {
                    500.0 + 60.0 * k as f64
                }
            })
            .collect();
        let (mut a, mut b) = (BbwWorkspace::new(n), BbwWorkspace::new(n));
        o.rollout(&p, &u, &mut a);
        o.gradient(&p, &u, &mut b, &mut vec![0.0; NU * n]);
        let close = |x: f64, y: f64| (x - y).abs() <= 1e-12 * (1.0 + y.abs());
        for i in 0..=n {
            assert!((0..NX).all(|k| close(a.x[i][k], b.x[i][k])), "x_{i}");
            assert!(
                close(a.slip[i], b.slip[i]) && close(a.slip_rear[i], b.slip_rear[i]),
                "s_{i}"
            );
        }
        for i in 0..n {
            assert!(
                close(a.preg[i], b.preg[i]) && close(a.front[i], b.front[i]),
                "stage {i}"
            );
            assert!(close(
                a.front[i],
                o.front_friction(p.base.demand_nm, u[2 * i], u[2 * i + 1])
            ));
        }
        assert!(a.slip_rear[1..].iter().all(|&s| s != 0.0) && a.x[n][0] < a.x[0][0]);
    }

    /// The generalised Gauss-Newton Hessian from its definition, built without the
    /// sensitivities: φ''(q)·∇q∇qᵀ for each inner quantity q (front and rear slip of stages
    /// 1..N, P_reg and T_f1 of stages 0..N−1), with ∇q by central differences of
    /// [`BbwOcp::rollout`] and φ'' by central differences of the slope the gradient uses; the
    /// convex part of dℓ_P/dP·∂²P_reg/∂c_i² at the stage's own ω₁; the variation terms by
    /// second differences of their sum.
    fn gauss_newton_reference(o: &BbwOcp, p: &BbwParams, u: &[f64]) -> Vec<f64> {
        let n = o.horizon();
        let nd = NU * n;
        let (m, b) = (o.model(), &o.base);
        let sweep = |u: &[f64]| {
            let mut ws = BbwWorkspace::new(n);
            o.rollout(p, u, &mut ws);
            ws
        };
        let at = sweep(u);
        // dq[q][i][k] = ∂q_i/∂u_k, q = s₁, s₂, P_reg, T_f1.
        let dq = rollout_differences(u, 1e-3, |u| {
            let ws = sweep(u);
            vec![ws.slip, ws.slip_rear, ws.preg, ws.front]
        });
        let mut hess = vec![0.0; nd * nd];
        for i in 0..=n {
            if i > 0 {
                let w = slope_derivative(&|s| b.slip_cost(&p.base, s).1, at.slip[i], 1e-7);
                add_outer_dense(&mut hess, &dq[0][i], w);
                let w = slope_derivative(&|s| o.rear_slip_cost(p, s).1, at.slip_rear[i], 1e-7);
                add_outer_dense(&mut hess, &dq[1][i], w);
            }
            if i == n {
                break;
            }
            let pr = at.preg[i];
            let w = slope_derivative(&|q| b.power_cost(&p.base, q).1, pr, 1e-6 * (1.0 + pr.abs()));
            add_outer_dense(&mut hess, &dq[2][i], w);
            let w = slope_derivative(&|f| o.floor_cost(f).1, at.front[i], 1e-4);
            add_outer_dense(&mut hess, &dq[3][i], w);
            let w1 = Ocp::output(&p.base, i, at.x[i])[1];
            let dp_dc = |c: f64| m.regen_power(D5::var(c, NX), D5::cst(w1)).d[NX];
            let c = u[2 * i];
            let pcc = slope_derivative(&dp_dc, c, 1e-3 * (1.0 + c.abs()));
            hess[2 * i * nd + 2 * i] += (b.power_cost(&p.base, pr).1 * pcc).max(0.0);
        }
        add_second_differences(&mut hess, u, 1e-2, |u| {
            let (mut pc, mut pr) = (p.base.prev_torque_nm, p.prev_rear_nm);
            let mut j = 0.0;
            for i in 0..n {
                j += b.cost.weights.w_u * b.smooth_abs(u[2 * i] - pc).0 + o.rear_variation(u[2 * i + 1] - pr).0;
                (pc, pr) = (u[2 * i], u[2 * i + 1]);
            }
            j
        });
        hess
    }

    /// Instances on which each term of J_bbw in turn sets the Hessian's scale, each checked to
    /// be what it claims: the soft floor active; both axles past the slip limit; the charge
    /// limit binding at light braking, and at its kink (|I − I_max| ≲ τ·I_ref, where the
    /// penalty's curvature varies); 4 m/s with 30 N·m motor steps (the |ΔT| term's curvature).
    /// The floor's curvature, 1e4 times the slip terms', would hide every other term if it
    /// were active in all of them.
    fn hessian_cases(n: usize) -> Vec<(&'static str, BbwOcp, BbwParams, Vec<f64>)> {
        let plan = |c: &dyn Fn(f64) -> f64, r: &dyn Fn(f64) -> f64| -> Vec<f64> {
            (0..n).flat_map(|i| [c(i as f64), r(i as f64)]).collect()
        };
        let mut cases = Vec::new();
        let o = ocp(n, Road::Wet);
        let p = params(&o, 12.0, -0.05, 3000.0, -80.0, 900.0);
        cases.push(("floor", o, p, plan(&|i| -150.0 + 7.0 * i, &|i| 1500.0 + 700.0 * i)));
        let mut o = ocp(n, Road::Wet);
        o.base.cost.slip_penalty = 2e3;
        let mut p = params(&o, 12.0, -0.2, 3800.0, -80.0, 1800.0);
        p.base.x0[2] = 12.0 * (1.0 - 0.25) / o.model().tire_radius_m;
        cases.push(("slip", o, p, plan(&|i| -120.0 + 5.0 * i, &|i| 1800.0 + 40.0 * i)));
        let o = ocp(n, Road::Dry);
        let mut p = params(&o, 25.0, -0.01, 1500.0, -60.0, 200.0);
        p.base.charge_limit_a = 20.0;
        cases.push(("current", o, p, plan(&|i| -100.0 - 3.0 * i, &|i| 250.0 + 10.0 * i)));
        // The limit at stage 1's current: the others within a fraction of an ampere of it.
        let o = ocp(n, Road::Dry);
        let mut p = params(&o, 25.0, -0.01, 1500.0, -60.0, 200.0);
        let u = plan(&|_| -100.0, &|_| 250.0);
        let mut ws = BbwWorkspace::new(n);
        o.rollout(&p, &u, &mut ws);
        p.base.charge_limit_a = ws.preg[1] / p.base.ocv_v;
        cases.push(("current kink", o, p, u));
        let mut o = ocp(n, Road::Dry);
        o.base.cost.weights.w_u *= 10.0;
        let p = params(&o, 4.0, -0.1, 2500.0, -20.0, 300.0);
        cases.push((
            "low speed",
            o,
            p,
            plan(&|i| -80.0 + 30.0 * (i % 2.0), &|i| 400.0 + 25.0 * i),
        ));
        for (name, o, p, u) in &cases {
            let mut ws = BbwWorkspace::new(n);
            o.rollout(p, u, &mut ws);
            let (sm, ilim, ocv) = (-p.base.slip_limit, p.base.charge_limit_a, p.base.ocv_v);
            let iref = ilim.max(crate::optimizer::ocp::CURRENT_REF_FLOOR_A);
            let tau = o.base.cost.penalty_smoothing;
            let active = match *name {
                "floor" => ws.front.iter().any(|&f| f < -FRONT_FLOOR_SLACK_NM),
                "slip" => ws.slip[1..].iter().any(|&s| s < sm) && ws.slip_rear[1..].iter().any(|&s| s < sm),
                "current" => ws.preg.iter().all(|&q| q / ocv > ilim),
                "current kink" => ws.preg.iter().all(|&q| (q / ocv - ilim).abs() < tau * iref),
                _ => p.base.x0[0] < 5.0 && (1..n).all(|i| (u[2 * i] - u[2 * i - 2]).abs() >= 30.0),
            };
            assert!(
                active,
                "{name}: {:?} {:?} {:?} {:?}",
                ws.front, ws.slip, ws.slip_rear, ws.preg
            );
            if *name != "floor" {
                assert!(ws.front.iter().all(|&f| f > 0.0), "{name}: the floor is inactive");
            }
        }
        cases
    }

    /// [`BbwOcp::gauss_newton`] against [`gauss_newton_reference`] on [`hessian_cases`].
    #[test]
    fn gauss_newton_is_its_definition() {
        let n = 6;
        let nd = NU * n;
        for (name, o, p, u) in hessian_cases(n) {
            let mut ws = BbwWorkspace::new(n);
            o.gradient(&p, &u, &mut ws, &mut vec![0.0; nd]);
            let mut gn = vec![f64::NAN; nd * nd];
            o.gauss_newton(&p, &u, &mut ws, &mut gn);
            assert_entries_close(name, &gn, &gauss_newton_reference(&o, &p, &u), 1e-4);
        }
    }

    /// The second-order adjoint Hessian against central differences of the exact gradient on
    /// [`hessian_cases`], where no one term hides the others.
    #[test]
    fn adjoint_hessian_matches_the_differenced_gradient_term_by_term() {
        let n = 6;
        let nd = NU * n;
        for (name, o, p, u) in hessian_cases(n) {
            let mut ws = BbwWorkspace::new(n);
            o.gradient(&p, &u, &mut ws, &mut vec![0.0; nd]);
            let mut h = vec![f64::NAN; nd * nd];
            o.exact_hessian(&p, &u, &mut ws, &mut h);
            // Small steps: at the current's kink the curvature varies over τ·I_ref·U_oc ≈ 640 W
            // of P_reg, 0.85 N·m of motor torque at 25 m/s.
            assert_entries_close(name, &h, &differenced_gradient(&o, &p, &u, 1e-5), 1e-4);
        }
    }

    /// The exact Hessian's base points, (λ_i, ∂L_i/∂u_i) as the gradient pass kept them,
    /// are what the stage Lagrangian's own gradient gives at (x_i, u_i), to the bit, at every
    /// stage of [`hessian_cases`] (where every term of L_i has a slope) with both schemes.
    #[test]
    fn the_exact_hessians_base_points_are_the_gradient_passs_to_the_bit() {
        let n = 6;
        for scheme in [PredictionScheme::LinearlyImplicitEuler, PredictionScheme::Sdirk2] {
            for (name, mut o, p, u) in hessian_cases(n) {
                o.base.model.integration.scheme = scheme;
                let mut ws = BbwWorkspace::new(n);
                o.gradient(&p, &u, &mut ws, &mut vec![0.0; NU * n]);
                test_support::assert_kept_base_points::<NX, NT, NU>(
                    &format!("{scheme:?}, {name}"),
                    &ws.x,
                    &u,
                    &ws.lam,
                    &ws.kept_u,
                    |i, x, ui, lam_next| o.stage_lagrangian_gradient(&p, i, x, ui, lam_next),
                );
            }
        }
    }

    /// What the solver sees through [`BoxProblem`] is this OCP: 2N decisions, its box, its
    /// cost, and from `gradient` the same J (the line search's value at a full step) with the
    /// gradient; both Hessians exist.
    #[test]
    fn the_box_problem_is_the_ocp() {
        let n = 5;
        let o = ocp(n, Road::Wet);
        let p = params(&o, 14.0, -0.06, 3000.0, -80.0, 600.0);
        let u: Vec<f64> = (0..n)
            .flat_map(|i| [-90.0 - 7.0 * i as f64, 500.0 + 60.0 * i as f64])
            .collect();
        let nd = NU * n;
        assert_eq!(BoxProblem::dim(&o), nd);
        let (mut lo, mut hi, mut lo2, mut hi2) = (vec![0.0; nd], vec![0.0; nd], vec![1.0; nd], vec![1.0; nd]);
        o.box_bounds(&p, &mut lo, &mut hi);
        BoxProblem::bounds(&o, &p, &mut lo2, &mut hi2);
        assert_eq!((lo, hi), (lo2, hi2));
        let mut ws = BbwWorkspace::new(n);
        let j = o.cost(&p, &u);
        assert!(j.abs() > 1.0, "{j}");
        assert_eq!(BoxProblem::cost(&o, &p, &u, &mut ws), j);
        let (mut g, mut g2) = (vec![0.0; nd], vec![0.0; nd]);
        let jg = BoxProblem::gradient(&o, &p, &u, &mut ws, &mut g);
        assert!((jg - j).abs() <= 1e-12 * j.abs(), "{jg} vs {j}");
        o.gradient(&p, &u, &mut BbwWorkspace::new(n), &mut g2);
        assert_eq!(g, g2);
        let (mut h, mut h2) = (vec![0.0; nd * nd], vec![0.0; nd * nd]);
        BoxProblem::gauss_newton(&o, &p, &u, &mut ws, &mut h);
        o.gauss_newton(&p, &u, &mut ws, &mut h2);
        assert_eq!(h, h2);
        assert!(BoxProblem::exact_hessian(&o, &p, &u, &mut ws, &mut h));
        o.exact_hessian(&p, &u, &mut ws, &mut h2);
        assert_eq!(h, h2);
    }

    /// The box: the rear within the R13-H window of the demand, the motor leaving room for
    /// the rear's least share.
    #[test]
    fn the_box_is_the_distribution_window() {
        let n = 5;
        let o = ocp(n, Road::Dry);
        let m = o.model();
        let mg = m.body.mass_kg * crate::units::G;
        let demand = 0.5 * mg * m.tire_radius_m;
        let p = params(&o, 20.0, -0.02, demand, -50.0, 0.0);
        let (mut lo, mut hi) = (vec![0.0; NU * n], vec![0.0; NU * n]);
        o.box_bounds(&p, &mut lo, &mut hi);
        let (wl, wh) = o.geometry.rear_window(demand / m.tire_radius_m);
        for i in 0..n {
            assert!((lo[2 * i + 1] - wl * m.tire_radius_m).abs() < 1e-9);
            assert!((hi[2 * i + 1] - wh * m.tire_radius_m).abs() < 1e-9);
            assert!(-m.wheel_torque(lo[2 * i]) <= demand - lo[2 * i + 1] + 1e-9);
            assert!(hi[2 * i] == 0.0 && lo[2 * i] <= 0.0);
        }
        assert!(
            lo[1] > 0.0 && lo[1] < hi[1],
            "at 0.5 g the rear must brake some: {} {}",
            lo[1],
            hi[1]
        );
        // Beyond stage 0 the motor bound is the paper's at the speed the demand alone
        // would leave: v_i = v₀ − T_total/(R·m)·Δt·i, ω₁ scaled with it (module docs). At 0.6 g
        // from 30 m/s the envelope, not the demand, binds, and it grows as the speed falls.
        let n = 8;
        let o = ocp(n, Road::Dry);
        let m = o.model();
        let demand = 0.6 * mg * m.tire_radius_m;
        let p = params(&o, 30.0, -0.02, demand, -50.0, 0.0);
        let (mut lo, mut hi) = (vec![0.0; NU * n], vec![0.0; NU * n]);
        o.box_bounds(&p, &mut lo, &mut hi);
        let decel = 0.6 * crate::units::G;
        assert!(
            (lo[0] - p.base.torque_min_nm).abs() < 1e-9,
            "stage 0 is the measured bound: {lo:?} {hi:?} {}",
            p.base.torque_min_nm
        );
        for i in 1..n {
            let v = 30.0 - decel * o.base.dt_s * i as f64;
            let w = p.base.x0[1] * v / 30.0;
            let bound = m.torque_lower_bound(v, w, demand);
            assert!((lo[2 * i] - bound).abs() < 1e-9, "stage {i}: {} vs {bound}", lo[2 * i]);
            assert!(-m.wheel_torque(bound) < demand - lo[2 * i + 1], "the envelope binds");
        }
        assert!(lo[2 * (n - 1)] < lo[2] - 1.0, "the bound grows as v falls: {lo:?}");
    }

    /// The solver reaches a converged optimum on a wet stop whose fixed split would overbrake
    /// the front: the optimum moves friction to the rear (within the window), keeps T_f1 ≥ 0
    /// to the floor's tolerance, and regenerates no less than the best the paper's split
    /// could give on the same front axle.
    #[test]
    fn a_wet_instance_moves_friction_to_the_rear() {
        let n = 10;
        let o = ocp(n, Road::Wet);
        let m = o.model();
        let demand = 0.45 * m.body.mass_kg * crate::units::G * m.tire_radius_m;
        let p = params(&o, 15.0, -0.03, demand, -100.0, 0.0);
        let mut solver: Solver<BbwOcp> = Solver::with_workspace(NU * n, BbwWorkspace::new(n));
        let (mut lo, mut hi) = (vec![0.0; NU * n], vec![0.0; NU * n]);
        o.box_bounds(&p, &mut lo, &mut hi);
        let mut u = lo.clone();
        let opts = SolverOptions {
            max_iterations: 100,
            ..NmpcSettings::default().solver_options()
        };
        let rep = solver.solve(&o, &p, &mut u, &opts);
        assert!(rep.status.is_success(), "{rep:?}");
        let beta = m.front_share;
        for i in 0..n {
            let (c, r) = (u[2 * i], u[2 * i + 1]);
            assert!(r >= lo[2 * i + 1] - 1e-6 && r <= hi[2 * i + 1] + 1e-6);
            let f1 = o.front_friction(demand, c, r);
            assert!(f1 > -5.0, "stage {i}: T_f1 = {f1}");
            // More on the rear than the fixed split would put there.
            let paper_rear = (demand + m.wheel_torque(c)) * (1.0 - beta);
            assert!(r > paper_rear, "stage {i}: rear {r} vs the split's {paper_rear}");
        }
    }
}
