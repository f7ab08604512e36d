//! The actuator-aware OCP of `nmpc-actuators` (docs/nmpc.md §8): the paper's problem
//! ([`super::ocp`]) with the actuators' dynamics in the prediction and the friction command
//! as a second decision, so that the controller can lead the hydraulic lag at brake onset
//! and pre-fill the friction brake before the motor leaves (the low-speed regen fade).
//!
//! State x = (v, ω₁, ω₂, T_m, T_f1): the body states of the paper's model, the motor's actual
//! shaft torque T_m (N·m, ≤ 0 generating) and the front friction torque T_f1 the hydraulics
//! deliver (N·m, ≥ 0; the rear follows by β, eq. 9). Decisions per stage u_i = (c_i, e_i):
//! the motor command T_m,cmd (N·m) and the friction command's lead e ≥ 0 (N·m), stored
//! interleaved (c₀, e₀, c₁, e₁, …). The front friction command is the rest of the demand by
//! β plus the lead, h = β·(T_total + i_t·c/η_g) + e: the commanded braking is never less than
//! the demand, and a positive lead drives the slow hydraulics ahead of it. One stage
//! x_{i+1} = Φ(x_i, u_i) of length Δt:
//!
//! ```text
//! T_m⁺  = T_m + α_m·(c − T_m),                 α_m = 1 − e^{−Δt/τ_m}
//! T̄_m  = T_m + κ_m·(c − T_m),                 κ_m = 1 − (τ_m/Δt)·α_m      (period mean)
//! ΔT_f  = sat_R(α_h·(h − T_f1)),               α_h = 1 − e^{−Δt/τ_h},  R = ṙ_h·Δt
//! T_f1⁺ = T_f1 + ΔT_f
//! T̄_f1 = T_f1 + (κ_h/α_h)·ΔT_f,              κ_h = 1 − (τ_h/Δt)·α_h
//! (v, ω₁, ω₂)⁺ = Φ_body((v, ω₁, ω₂); τ₁ = i_t·T̄_m/η_g − T̄_f1, τ₂ = −T̄_f1·(1 − β)/β)
//! ```
//!
//! The lags are the plant's first-order lags (SPEC §3) solved exactly over a period under a
//! held command; T̄ is the exact period mean of that response, so the command of stage i
//! already acts within it. The rate limit ṙ_h is the smooth saturation
//! sat_R(y) = y − sp(y − R) + sp(−y − R) of the lag's step (sp as in [`super::ocp`], width
//! [`RATE_SMOOTHING`]·R), which the plant applies per step of its own. Φ_body is
//! [`PredictionModel::stage_torques`] of the model's scheme.
//!
//! The cost is the paper's J with P_reg evaluated at the mean motor torque, its torque
//! variation on the motor command, its slip penalty ρ_s replaced by
//! [`ActuatorWeights::slip_penalty`], and three terms more:
//!
//! ```text
//! J_act = J(paper; T_m → T̄_m in P_reg, u → c in ΔT)
//!       + w_T Σ_{i=0}^{N−1} ((T_total − T_ach,i)/T_ref)²,  T_ach,i = −i_t·T̄_m,i/η_g + T̄_f1,i/β
//!       + w_h Σ_{i=0}^{N−1} ((e_i − e_{i−1})/T_ref)²
//!       + w_F·w_P Σ_{i=0}^{N−1} P_fric,i,                P_fric,i = T̄_f1,i·(ω₁,i + ω₂,i·(1 − β)/β)
//! ```
//!
//! with T_ref = [`TRACKING_REF_NM`]: T_ach is the braking torque at the wheels the actuators
//! achieve over stage i, P_fric the friction braking power (W) at the stage's start. The box:
//! T_min,i ≤ c_i ≤ 0 with T_min,i the paper's bound ([`PredictionModel::torque_lower_bound`])
//! at the nominal speed v̂_i = max(v₀ − i·Δt·T_total/(R_t·m), 0) the demand alone would give
//! (so the box shows the regen fade ahead), and 0 ≤ e_i ≤ T_f1,max.

// Numerical kernels over stage, state and horizon indices: indexed loops read like the
// formulas in the docs.
#![allow(clippy::needless_range_loop)]

use super::adjoint;
use super::dual::{Real, D7};
use super::model::PredictionModel;
use super::ocp::{add_outer, smooth_pos_sq_curvature, Ocp, OcpParams};
use super::solver::BoxProblem;
use serde::{Deserialize, Serialize};

/// States: (v, ω₁, ω₂, T_m, T_f1).
pub const NX: usize = 5;
/// Decisions per stage: (T_m,cmd, the friction command's lead e).
pub const NU: usize = 2;
/// Tangents of a stage: the states, then the decisions.
const NT: usize = NX + NU;
/// T_ref of the tracking term, N·m: an error of 100 N·m at the wheels over one stage costs w_T.
pub const TRACKING_REF_NM: f64 = 100.0;
/// Width of the rate limit's smooth saturation, fraction of the step limit R.
pub const RATE_SMOOTHING: f64 = 0.05;

/// The weights the actuator-aware OCP adds to the paper's.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ActuatorWeights {
    /// w_T, –: a braking-torque error of T_ref = 100 N·m at the wheels over one period costs
    /// this (default 1).
    pub tracking: f64,
    /// w_h, –: a step of T_ref = 100 N·m in the friction command's lead costs this (default
    /// 1e-3: a 1000 N·m step costs 0.1, a tenth of a 100 N·m braking-torque error held for
    /// one period).
    pub friction_variation: f64,
    /// ρ_s of this OCP's soft slip limit, in place of the paper's `slip_penalty` (default
    /// 1e4): the tracking term holds the front axle's braking against the slip term, so the
    /// limit needs a harder wall than the paper's 1e3 (docs/nmpc.md §8.2 measures both).
    pub slip_penalty: f64,
    /// w_F, –: the price of a watt of friction braking relative to the regen reward w_P
    /// (default 10). It sets the exchange rate between tracking and recovery: every watt of
    /// friction that leads a lag is a watt not regenerated. With 10 the dry and wet stops
    /// recover at least what `series` does; 1 tracks closer and recovers less (docs/nmpc.md
    /// §8.2).
    pub friction_energy: f64,
}

impl Default for ActuatorWeights {
    fn default() -> Self {
        Self {
            tracking: 1.0,
            friction_variation: 1e-3,
            slip_penalty: 1e4,
            friction_energy: 10.0,
        }
    }
}

/// The actuator constants the controller is calibrated with (its [`crate::vehicle_model::VehicleModel`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ActuatorModel {
    /// τ_m of the motor's torque lag, s.
    pub motor_tau_s: f64,
    /// τ_h of the hydraulic lag of T_f1, s.
    pub brake_tau_s: f64,
    /// ṙ_h, the rate limit of T_f1, N·m/s.
    pub brake_rate_nmps: f64,
    /// T_f1,max, N·m.
    pub brake_max_nm: f64,
}

impl ActuatorModel {
    /// The actuators of the controller's vehicle model `m`.
    pub fn of(m: &crate::vehicle_model::VehicleModel) -> Self {
        let b = m.brake();
        Self {
            motor_tau_s: m.motor().time_constant_s,
            brake_tau_s: b.time_constant_s,
            brake_rate_nmps: b.rate_limit_nmps,
            brake_max_nm: b.max_front_torque_nm,
        }
    }
}

/// Parameters of one instance: the paper's, and the actuators' state and last commands.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ActuatorParams {
    /// The paper's parameters: body state, last motor command (`prev_torque_nm`), demand,
    /// OCV, charge limit, slip limit, output correction, and the motor box's lower bound at
    /// the measured state (`torque_min_nm`, used for stage 0).
    pub base: OcpParams,
    /// T_m at the start, N·m (measured).
    pub motor_nm: f64,
    /// T_f1 at the start, N·m (the controller's estimate).
    pub friction_nm: f64,
    /// e_{−1}, the last lead of the friction command, N·m.
    pub prev_lead_nm: f64,
}

/// Evaluation buffers for a horizon of up to `capacity` stages, allocated once.
#[derive(Debug, Clone)]
pub struct ActuatorWorkspace {
    capacity: usize,
    /// States x_0..x_N.
    pub x: Vec<[f64; NX]>,
    /// Front slip s₁(y_i), i = 0..N.
    pub slip: Vec<f64>,
    /// P_reg,i at the mean motor torque, W, i = 0..N−1.
    pub preg: Vec<f64>,
    /// T_ach,i, N·m, i = 0..N−1.
    pub achieved: Vec<f64>,
    jac: Vec<[[f64; NT]; NX]>,
    ds_dx: Vec<[f64; NX]>,
    dp: Vec<[f64; NT]>,
    dp_cc: Vec<f64>,
    dach: Vec<[f64; NT]>,
    pfric: Vec<f64>,
    dpf: Vec<[f64; NT]>,
    sens: Vec<[f64; NX]>,
    row: Vec<f64>,
    /// Adjoints λ_i, i = 0..N, of the last gradient pass.
    lam: Vec<[f64; NX]>,
    /// ∂L_i/∂u_i (the stage Lagrangian's decision part, without the variation terms),
    /// i = 0..N−1, of the last gradient pass: the exact Hessian's base points.
    kept_u: Vec<[f64; NU]>,
}

impl ActuatorWorkspace {
    /// Buffers for a horizon of up to `capacity` stages (at least 1).
    pub fn new(capacity: usize) -> Self {
        let n = capacity.max(1);
        Self {
            capacity: n,
            x: vec![[0.0; NX]; n + 1],
            slip: vec![0.0; n + 1],
            preg: vec![0.0; n],
            achieved: vec![0.0; n],
            jac: vec![[[0.0; NT]; NX]; n],
            ds_dx: vec![[0.0; NX]; n + 1],
            dp: vec![[0.0; NT]; n],
            dp_cc: vec![0.0; n],
            dach: vec![[0.0; NT]; n],
            pfric: vec![0.0; n],
            dpf: vec![[0.0; NT]; n],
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

/// The actuator-aware OCP. Immutable while solving.
#[derive(Debug, Clone)]
pub struct ActuatorOcp {
    /// The paper's OCP: prediction model, cost, horizon N and Δt.
    pub base: Ocp,
    /// w_T and w_h.
    pub weights: ActuatorWeights,
    /// τ_m, τ_h, ṙ_h and T_f1,max.
    pub actuators: ActuatorModel,
    alpha_m: f64,
    kappa_m: f64,
    alpha_h: f64,
    /// κ_h/α_h.
    mean_h: f64,
}

/// Smooth saturation sat_R(y) = y − sp(y − R) + sp(−y − R), generic (odd, sat(0) = 0).
#[inline(always)]
fn sat<S: Real>(y: S, r: f64) -> S {
    let tau = RATE_SMOOTHING * r;
    let sp = |g: S| (g + (g * g + tau * tau).sqrt()) * 0.5;
    y - sp(y - r) + sp(-y - r)
}

impl ActuatorOcp {
    /// The OCP over `base` (the paper's model, cost, N and Δt; its slip penalty is replaced by
    /// `weights.slip_penalty`) with the actuators `actuators`.
    pub fn new(mut base: Ocp, weights: ActuatorWeights, actuators: ActuatorModel) -> Self {
        base.cost.slip_penalty = weights.slip_penalty;
        let dt = base.dt_s;
        let alpha_m = 1.0 - (-dt / actuators.motor_tau_s).exp();
        let alpha_h = 1.0 - (-dt / actuators.brake_tau_s).exp();
        let kappa_h = 1.0 - actuators.brake_tau_s / dt * alpha_h;
        Self {
            base,
            weights,
            actuators,
            alpha_m,
            kappa_m: 1.0 - actuators.motor_tau_s / dt * alpha_m,
            alpha_h,
            mean_h: kappa_h / alpha_h,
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

    /// The front friction command h = β·(T_total + i_t·c/η_g) + e of a motor command `c` and
    /// a lead `e` under the demand `demand_nm`, N·m: the rest of the demand by β, plus the lead.
    #[inline(always)]
    pub fn friction_command<S: Real>(&self, demand_nm: f64, c: S, e: S) -> S {
        let m = &self.base.model;
        (m.wheel_torque(c) + demand_nm) * m.front_share + e
    }

    /// One stage: (x⁺, T̄_m, T_ach, P_fric) from x and u = (c, e) under the demand
    /// `demand_nm` (module docs), generic; P_fric = T̄_f1·ω₁ + T̄_f1·(1 − β)/β·ω₂, W.
    #[inline(always)]
    pub fn stage<S: Real>(&self, x: [S; NX], u: [S; NU], demand_nm: f64, substeps: usize) -> ([S; NX], S, S, S) {
        let m = &self.base.model;
        let dt = self.base.dt_s;
        let beta = m.front_share;
        let (tm, tf) = (x[3], x[4]);
        let tm_next = tm + (u[0] - tm) * self.alpha_m;
        let tm_mean = tm + (u[0] - tm) * self.kappa_m;
        let h = self.friction_command(demand_nm, u[0], u[1]);
        let df = sat((h - tf) * self.alpha_h, self.actuators.brake_rate_nmps * dt);
        let tf_next = tf + df;
        let tf_mean = tf + df * self.mean_h;
        let tw = m.wheel_torque(tm_mean);
        let tau = [tw - tf_mean, -tf_mean * ((1.0 - beta) / beta)];
        let body = m.stage_torques([x[0], x[1], x[2]], tau, dt, substeps);
        let achieved = -tw + tf_mean / beta;
        // Friction braking power at the period's start speeds, W.
        let friction_power = tf_mean * x[1] + tf_mean * ((1.0 - beta) / beta) * x[2];
        (
            [body[0], body[1], body[2], tm_next, tf_next],
            tm_mean,
            achieved,
            friction_power,
        )
    }

    /// The initial state x_0 of `p`.
    fn x0(p: &ActuatorParams) -> [f64; NX] {
        let b = p.base.x0;
        [b[0], b[1], b[2], p.motor_nm, p.friction_nm]
    }

    /// The price of friction braking power, w_F·w_P, 1/W.
    #[inline(always)]
    fn friction_price(&self) -> f64 {
        self.weights.friction_energy * self.base.cost.weights.w_p
    }

    /// Tracking term w_T·((T_total − T_ach)/T_ref)² and its derivative in T_ach.
    #[inline(always)]
    fn tracking_cost(&self, p: &ActuatorParams, achieved: f64) -> (f64, f64) {
        let e = (p.base.demand_nm - achieved) / TRACKING_REF_NM;
        let w = self.weights.tracking;
        (w * e * e, -2.0 * w * e / TRACKING_REF_NM)
    }

    /// The lead's variation term w_h·(Δe/T_ref)² and its first and second derivatives in Δe.
    /// A square, not the motor's smoothed |Δ|: a smooth term keeps the Newton steps' model
    /// good where the lead changes by thousands of N·m.
    #[inline(always)]
    fn friction_variation(&self, d: f64) -> (f64, f64, f64) {
        let w = self.weights.friction_variation / (TRACKING_REF_NM * TRACKING_REF_NM);
        (w * d * d, 2.0 * w * d, 2.0 * w)
    }

    /// Simulates the horizon under `u` (interleaved, N·m) into `ws.x`, `ws.slip`, `ws.preg`,
    /// `ws.achieved`.
    pub fn rollout(&self, p: &ActuatorParams, u: &[f64], ws: &mut ActuatorWorkspace) {
        let n = self.horizon();
        debug_assert!(u.len() >= NU * n && ws.capacity >= n);
        let m = &self.base.model;
        let ms = self.base.substeps(&p.base);
        ws.x[0] = Self::x0(p);
        for i in 0..n {
            let x = ws.x[i];
            let y = Ocp::output(&p.base, i, [x[0], x[1], x[2]]);
            ws.slip[i] = m.slip(y[1], y[0]);
            let (nx, tm_mean, ach, _) = self.stage(x, [u[2 * i], u[2 * i + 1]], p.base.demand_nm, ms);
            ws.preg[i] = m.regen_power(tm_mean, y[1]);
            ws.achieved[i] = ach;
            ws.x[i + 1] = nx;
        }
        let x = ws.x[n];
        let y = Ocp::output(&p.base, n, [x[0], x[1], x[2]]);
        ws.slip[n] = m.slip(y[1], y[0]);
    }

    /// J_act(u), from a fresh rollout that leaves `ws` untouched.
    pub fn cost(&self, p: &ActuatorParams, u: &[f64]) -> f64 {
        let n = self.horizon();
        let m = &self.base.model;
        let ms = self.base.substeps(&p.base);
        let mut x = Self::x0(p);
        let (mut prev_c, mut prev_e) = (p.base.prev_torque_nm, p.prev_lead_nm);
        let mut j = 0.0;
        for i in 0..n {
            let y = Ocp::output(&p.base, i, [x[0], x[1], x[2]]);
            if i > 0 {
                j += self.base.slip_cost(&p.base, m.slip(y[1], y[0])).0;
            }
            let (c, e) = (u[2 * i], u[2 * i + 1]);
            let (nx, tm_mean, ach, pf) = self.stage(x, [c, e], p.base.demand_nm, ms);
            j += self.base.power_cost(&p.base, m.regen_power(tm_mean, y[1])).0;
            j += self.tracking_cost(p, ach).0 + self.friction_price() * pf;
            j += self.base.cost.weights.w_u * self.base.smooth_abs(c - prev_c).0;
            j += self.friction_variation(e - prev_e).0;
            prev_c = c;
            prev_e = e;
            x = nx;
        }
        let y = Ocp::output(&p.base, n, [x[0], x[1], x[2]]);
        j + self.base.slip_cost(&p.base, m.slip(y[1], y[0])).0
    }

    /// J_act(u) and its exact gradient (1/(N·m)) into `grad`: a forward pass on [`D7`] that
    /// keeps the stage Jacobians, then the backward (adjoint) sweep of [`Ocp::gradient`] over
    /// the five states. O(N).
    pub fn gradient(&self, p: &ActuatorParams, u: &[f64], ws: &mut ActuatorWorkspace, grad: &mut [f64]) -> f64 {
        let n = self.horizon();
        debug_assert!(u.len() >= NU * n && grad.len() >= NU * n && ws.capacity >= n);
        let m = &self.base.model;
        let ms = self.base.substeps(&p.base);
        ws.x[0] = Self::x0(p);
        for i in 0..=n {
            let x = ws.x[i];
            let mut xd = [D7::cst(0.0); NX];
            for k in 0..NX {
                xd[k] = D7::var(x[k], k);
            }
            let y = Ocp::output(&p.base, i, [xd[0], xd[1], xd[2]]);
            let s = m.slip(y[1], y[0]);
            ws.slip[i] = s.v;
            ws.ds_dx[i].copy_from_slice(&s.d[..NX]);
            if i == n {
                break;
            }
            let ud = [D7::var(u[2 * i], NX), D7::var(u[2 * i + 1], NX + 1)];
            let (nx, tm_mean, ach, pf) = self.stage(xd, ud, p.base.demand_nm, ms);
            ws.pfric[i] = pf.v;
            ws.dpf[i] = pf.d;
            let (pr, pr_tt) = m.regen_power_and_curvature(tm_mean, y[1]);
            ws.preg[i] = pr.v;
            ws.dp[i] = pr.d;
            // T̄_m is affine in c with slope κ_m: ∂²P_reg/∂c² = κ_m²·∂²P_reg/∂T².
            ws.dp_cc[i] = pr_tt * self.kappa_m * self.kappa_m;
            ws.achieved[i] = ach.v;
            ws.dach[i] = ach.d;
            for r in 0..NX {
                ws.x[i + 1][r] = nx[r].v;
                ws.jac[i][r] = nx[r].d;
            }
        }
        let (ls, dls, _, _) = self.base.slip_cost(&p.base, ws.slip[n]);
        let mut j = ls;
        let mut lam = [0.0; NX];
        for k in 0..NX {
            lam[k] = dls * ws.ds_dx[n][k];
        }
        ws.lam[n] = lam;
        let w_u = self.base.cost.weights.w_u;
        let (mut next_c, mut next_h) = (0.0, 0.0);
        for i in (0..n).rev() {
            let (c, e) = (u[2 * i], u[2 * i + 1]);
            let (prev_c, prev_e) = if i == 0 {
                (p.base.prev_torque_nm, p.prev_lead_nm)
            } else {
                (u[2 * i - 2], u[2 * i - 1])
            };
            let (avc, adc, _) = self.base.smooth_abs(c - prev_c);
            let (avh, adh, _) = self.friction_variation(e - prev_e);
            let (lp, dlp, _, _) = self.base.power_cost(&p.base, ws.preg[i]);
            let (lt, dlt) = self.tracking_cost(p, ws.achieved[i]);
            let wf = self.friction_price();
            j += w_u * avc + avh + lp + lt + wf * ws.pfric[i];
            // ∂L_i/∂(x_i, u_i) with L_i = ℓ_i + λ_{i+1}ᵀΦ.
            let mut gl = [0.0; NT];
            for k in 0..NT {
                let mut v = dlp * ws.dp[i][k] + dlt * ws.dach[i][k] + wf * ws.dpf[i][k];
                for r in 0..NX {
                    v += ws.jac[i][r][k] * lam[r];
                }
                gl[k] = v;
            }
            ws.kept_u[i] = [gl[NX], gl[NX + 1]];
            grad[2 * i] = gl[NX] + w_u * adc - next_c;
            grad[2 * i + 1] = gl[NX + 1] + adh - next_h;
            next_c = w_u * adc;
            next_h = adh;
            let mut nl = [0.0; NX];
            nl.copy_from_slice(&gl[..NX]);
            if i > 0 {
                let (lsi, dlsi, _, _) = self.base.slip_cost(&p.base, ws.slip[i]);
                j += lsi;
                for k in 0..NX {
                    nl[k] += dlsi * ws.ds_dx[i][k];
                }
            }
            lam = nl;
            ws.lam[i] = lam;
        }
        j
    }

    /// Generalised Gauss-Newton Hessian (1/(N·m)²) at the point of the last
    /// [`ActuatorOcp::gradient`], row-major 2N × 2N: φ''(q)·∇q∇qᵀ for each convex outer
    /// function φ of an inner quantity q (the slip terms, the current penalty, the tracking
    /// square), the convex part of −w_P·P_reg's direct curvature in c_i, and the exact
    /// smoothed |Δc| and (Δe)² terms. Forward sensitivities: O(N²).
    pub fn gauss_newton(&self, p: &ActuatorParams, u: &[f64], ws: &mut ActuatorWorkspace, hess: &mut [f64]) {
        let n = self.horizon();
        let nd = NU * n;
        hess[..nd * nd].iter_mut().for_each(|h| *h = 0.0);
        let b = &self.base;
        let iref = p.base.charge_limit_a.max(super::ocp::CURRENT_REF_FLOOR_A);
        let w_track = 2.0 * self.weights.tracking / (TRACKING_REF_NM * TRACKING_REF_NM);
        for j in 0..nd {
            ws.sens[j] = [0.0; NX];
        }
        // row[j] = ∂q/∂x_i·S_i[:, j] (j < 2i) and ∂q/∂u_i (j = 2i, 2i + 1).
        fn fill(ws: &mut ActuatorWorkspace, nd: usize, i: usize, dq: &[f64; NT]) {
            for j in 0..NU * i {
                let sj = ws.sens[i * nd + j];
                let mut v = 0.0;
                for k in 0..NX {
                    v += dq[k] * sj[k];
                }
                ws.row[j] = v;
            }
            ws.row[NU * i] = dq[NX];
            ws.row[NU * i + 1] = dq[NX + 1];
        }
        for i in 0..=n {
            let w = b.slip_curvature(&p.base, ws.slip[i]);
            if i > 0 {
                // The slip depends on x_i only: its row is ds/dx·S_i over j < 2i.
                let ds = ws.ds_dx[i];
                for j in 0..NU * i {
                    let sj = ws.sens[i * nd + j];
                    let mut v = 0.0;
                    for k in 0..NX {
                        v += ds[k] * sj[k];
                    }
                    ws.row[j] = v;
                }
                add_outer(hess, nd, &ws.row[..NU * i], w);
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
                fill(ws, nd, i, &dq);
                add_outer(hess, nd, &ws.row[..NU * i + NU], wc);
            }
            let dq = ws.dach[i];
            fill(ws, nd, i, &dq);
            add_outer(hess, nd, &ws.row[..NU * i + NU], w_track);
            let jac = ws.jac[i];
            adjoint::propagate::<NX, NT, NU>(&jac, &mut ws.sens, nd, i);
        }
        self.add_variation_hessian(p, u, hess);
    }

    /// ∇ of the stage Lagrangian L_i = ℓ_i(x, u) + λ_{i+1}ᵀ·Φ(x, u) in (x, u) (7 entries),
    /// without the variation terms (handled apart); for i = N, L_N = ℓ_N(x).
    fn stage_lagrangian_gradient(
        &self,
        p: &ActuatorParams,
        i: usize,
        x: [f64; NX],
        u: [f64; NU],
        lam_next: [f64; NX],
    ) -> [f64; NT] {
        let m = &self.base.model;
        let mut xd = [D7::cst(0.0); NX];
        for k in 0..NX {
            xd[k] = D7::var(x[k], k);
        }
        let y = Ocp::output(&p.base, i, [xd[0], xd[1], xd[2]]);
        let mut g = [0.0; NT];
        if i > 0 {
            let s = m.slip(y[1], y[0]);
            let (_, dls, _, _) = self.base.slip_cost(&p.base, s.v);
            for k in 0..NT {
                g[k] += dls * s.d[k];
            }
        }
        if i < self.horizon() {
            let ud = [D7::var(u[0], NX), D7::var(u[1], NX + 1)];
            let (nx, tm_mean, ach, pf) = self.stage(xd, ud, p.base.demand_nm, self.base.substeps(&p.base));
            let pr = m.regen_power(tm_mean, y[1]);
            let (_, dlp, _, _) = self.base.power_cost(&p.base, pr.v);
            let (_, dlt) = self.tracking_cost(p, ach.v);
            let wf = self.friction_price();
            for k in 0..NT {
                let mut v = dlp * pr.d[k] + dlt * ach.d[k] + wf * pf.d[k];
                for r in 0..NX {
                    v += lam_next[r] * nx[r].d[k];
                }
                g[k] += v;
            }
        }
        g
    }

    /// Exact Hessian of the variation terms (smoothed |Δc|, w_u; (Δe)², w_h, whose curvature
    /// 2·w_h/T_ref² is the same at every Δe), added to `hess`.
    fn add_variation_hessian(&self, p: &ActuatorParams, u: &[f64], hess: &mut [f64]) {
        let n = self.horizon();
        let nd = NU * n;
        let b = &self.base;
        let we = self.friction_variation(0.0).2;
        let mut prev_c = p.base.prev_torque_nm;
        for i in 0..n {
            let wc = b.cost.weights.w_u * b.smooth_abs(u[2 * i] - prev_c).2;
            adjoint::add_variation_curvature::<NU>(hess, nd, i, [wc, we]);
            prev_c = u[2 * i];
        }
    }

    /// Exact Hessian d²J_act/du² (1/(N·m)²) at the point of the last
    /// [`ActuatorOcp::gradient`], row-major 2N × 2N, by the second-order adjoint identity
    /// d²J/du² = Σ_i Z_iᵀ·∇²L_i·Z_i + (exact variation terms), with Z_i = ∂(x_i, u_i)/∂u from
    /// the forward sensitivities and L_i the stage Lagrangian with the gradient pass's adjoints
    /// λ_{i+1}. Each 7 × 7 ∇²L_i is forward differences (step 1e-6·(1 + |·|)) of its exact
    /// dual-number gradient, symmetrised: only its decision columns at stage 0 (x_0 is fixed)
    /// and its state columns at N, from the base point the gradient pass kept (λ_i and
    /// ∂L_i/∂u_i). 7N − 5 stage evaluations, against the 2N + 2 whole gradient passes
    /// (2N² + 2N stages) of differencing ∇J itself.
    pub fn exact_hessian(&self, p: &ActuatorParams, u: &[f64], ws: &mut ActuatorWorkspace, hess: &mut [f64]) {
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

    /// The box of instance `p` (module docs), N·m, interleaved.
    pub fn box_bounds(&self, p: &ActuatorParams, lo: &mut [f64], hi: &mut [f64]) {
        let m = &self.base.model;
        let (v0, w0) = (p.base.x0[0], p.base.x0[1]);
        let decel = p.base.demand_nm.max(0.0) / (m.tire_radius_m * m.body.mass_kg);
        for i in 0..self.horizon() {
            let lo_c = if i == 0 {
                p.base.torque_min_nm
            } else {
                let v = (v0 - decel * self.base.dt_s * i as f64).max(0.0);
                let w = if v0 > 1e-6 { w0 * v / v0 } else { w0 };
                m.torque_lower_bound(v, w, p.base.demand_nm)
            };
            lo[2 * i] = lo_c.min(0.0);
            hi[2 * i] = 0.0;
            // The lead e ≥ 0: the commanded braking is never below the demand.
            lo[2 * i + 1] = 0.0;
            hi[2 * i + 1] = self.actuators.brake_max_nm.max(0.0);
        }
    }
}

impl BoxProblem for ActuatorOcp {
    type Params = ActuatorParams;
    type Workspace = ActuatorWorkspace;
    fn dim(&self) -> usize {
        NU * self.horizon()
    }
    fn bounds(&self, p: &ActuatorParams, lo: &mut [f64], hi: &mut [f64]) {
        self.box_bounds(p, lo, hi)
    }
    fn cost(&self, p: &ActuatorParams, u: &[f64], _ws: &mut ActuatorWorkspace) -> f64 {
        ActuatorOcp::cost(self, p, u)
    }
    fn gradient(&self, p: &ActuatorParams, u: &[f64], ws: &mut ActuatorWorkspace, grad: &mut [f64]) -> f64 {
        ActuatorOcp::gradient(self, p, u, ws, grad)
    }
    fn gauss_newton(&self, p: &ActuatorParams, u: &[f64], ws: &mut ActuatorWorkspace, hess: &mut [f64]) {
        ActuatorOcp::gauss_newton(self, p, u, ws, hess)
    }
    fn exact_hessian(&self, p: &ActuatorParams, u: &[f64], ws: &mut ActuatorWorkspace, hess: &mut [f64]) -> bool {
        ActuatorOcp::exact_hessian(self, p, u, ws, hess);
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::{Road, VehicleConfig};
    use crate::optimizer::model::PredictionScheme;
    use crate::optimizer::settings::NmpcSettings;
    use crate::optimizer::solver::Solver;
    use crate::optimizer::test_support::{
        self, add_outer_dense, add_second_differences, assert_entries_close, rollout_differences, slope_derivative,
    };
    use crate::plant::brake::lag_step;
    use crate::vehicle_model::VehicleModel;

    fn model() -> VehicleModel {
        VehicleModel::new(&VehicleConfig::default(), Road::Dry).unwrap()
    }

    fn ocp_with(n: usize, weights: ActuatorWeights) -> ActuatorOcp {
        let m = model();
        let s = NmpcSettings {
            horizon: n,
            ..NmpcSettings::default()
        };
        ActuatorOcp::new(s.ocp(&m), weights, ActuatorModel::of(&m))
    }

    /// A braking instance at `v` m/s with demand `demand` N·m and actuator states (T_m, T_f1),
    /// with an output correction in every component (so the derivatives see y_i = x_i + e).
    fn params(ocp: &ActuatorOcp, v: f64, slip: f64, demand: f64, tm: f64, tf: f64) -> ActuatorParams {
        let m = ocp.model();
        let w = v * (1.0 + slip) / m.tire_radius_m;
        let lo = m.torque_lower_bound(v, w, demand);
        ActuatorParams {
            base: OcpParams {
                x0: [v, w, v * (1.0 + 0.3 * slip) / m.tire_radius_m],
                prev_torque_nm: tm,
                demand_nm: demand,
                ocv_v: 380.0,
                charge_limit_a: 150.0,
                slip_limit: 0.14,
                correction: [0.01, -0.05, 0.04],
                torque_min_nm: lo,
            },
            motor_nm: tm,
            friction_nm: tf,
            prev_lead_nm: 0.0,
        }
    }

    /// Every weight away from its default and from 1, so that each term counts and a factor
    /// on the wrong side of a weight shows.
    fn off_default_weights() -> ActuatorWeights {
        ActuatorWeights {
            tracking: 2.5,
            friction_variation: 0.3,
            slip_penalty: 3e3,
            friction_energy: 4.0,
        }
    }

    fn guess(n: usize, lo: f64, h: f64) -> Vec<f64> {
        let mut u = vec![0.0; NU * n];
        for i in 0..n {
            u[2 * i] = lo * (0.5 + 0.04 * i as f64);
            u[2 * i + 1] = h * (1.0 + 0.1 * (i as f64).sin());
        }
        u
    }

    /// sat_R (module docs) by hand at R = 200 N·m, τ = RATE_SMOOTHING·R = 10 N·m, with
    /// sp(g) = (g + √(g² + τ²))/2: zero at zero, R − τ/2 + (√(4R² + τ²) − 2R)/2 =
    /// 195.0624902… at y = R, odd, and within its tails τ²/(4·||y| − R|) of y inside and of
    /// ±R beyond.
    #[test]
    fn sat_is_the_documented_smooth_saturation() {
        let r = 200.0;
        assert_eq!(RATE_SMOOTHING * r, 10.0);
        assert_eq!(sat(0.0, r), 0.0);
        assert!((sat(r, r) - 195.062_490_2).abs() < 1e-7, "{}", sat(r, r));
        assert!((sat(-r, r) + 195.062_490_2).abs() < 1e-7, "{}", sat(-r, r));
        for y in [-2000.0, -450.0, -120.0, -30.0, 45.0, 150.0, 600.0, 2000.0] {
            let tail = 100.0 / (4.0 * (f64::abs(y) - r).abs());
            let hard = f64::clamp(y, -r, r);
            let v = sat(y, r);
            assert!((v - hard).abs() < tail && (v - hard).abs() > 0.0, "sat({y}) = {v}");
            assert!((sat(-y, r) + v).abs() < 1e-12 * r, "odd at {y}");
        }
    }

    /// The workspace's capacity is the horizon it was made for (at least 1), and serves it.
    #[test]
    fn the_workspace_holds_the_horizon_it_was_made_for() {
        assert_eq!(ActuatorWorkspace::new(0).capacity(), 1);
        let ocp = ocp_with(7, ActuatorWeights::default());
        let mut ws = ActuatorWorkspace::new(7);
        assert_eq!(ws.capacity(), 7);
        let p = params(&ocp, 12.0, -0.05, 2000.0, -50.0, 800.0);
        let u = guess(7, p.base.torque_min_nm, 800.0);
        let mut g = vec![0.0; NU * 7];
        assert!(ocp.gradient(&p, &u, &mut ws, &mut g).is_finite());
    }

    /// Central differences of J_act against the adjoint gradient, on instances from light
    /// braking to a front wheel near its limit, with the current limit binding in one.
    #[test]
    fn adjoint_gradient_matches_central_differences() {
        let n = 6;
        let ocp = ocp_with(n, off_default_weights());
        let cases = [
            (20.0, -0.01, 800.0, -40.0, 0.0, 150.0),
            (12.0, -0.12, 3500.0, -150.0, 1500.0, 150.0),
            (30.0, -0.04, 4000.0, -90.0, 2500.0, 20.0),
            (3.0, -0.05, 2000.0, -60.0, 800.0, 150.0),
        ];
        for (v, s, d, tm, tf, ilim) in cases {
            let mut p = params(&ocp, v, s, d, tm, tf);
            p.base.charge_limit_a = ilim;
            let u = guess(n, p.base.torque_min_nm, 0.2 * d);
            let mut ws = ActuatorWorkspace::new(n);
            let mut g = vec![0.0; NU * n];
            let j = ocp.gradient(&p, &u, &mut ws, &mut g);
            assert!((j - ocp.cost(&p, &u)).abs() <= 1e-12 * (1.0 + j.abs()), "{j}");
            for k in 0..NU * n {
                let h = 1e-4 * (1.0 + u[k].abs());
                let (mut up, mut um) = (u.clone(), u.clone());
                up[k] += h;
                um[k] -= h;
                let fd = (ocp.cost(&p, &up) - ocp.cost(&p, &um)) / (2.0 * h);
                assert!(
                    (g[k] - fd).abs() <= 1e-5 * (1.0 + fd.abs()),
                    "v = {v}, decision {k}: adjoint {} vs central difference {fd}",
                    g[k]
                );
            }
        }
    }

    /// With only the tracking, variation and slip terms, at free rolling with T_ach close to
    /// the demand, J is nearly a sum of squares of nearly affine residuals: the Gauss-Newton
    /// Hessian must then equal the finite-difference Hessian of the exact gradient (which
    /// checks the five-state sensitivities and every block of the assembly).
    #[test]
    fn gauss_newton_equals_the_hessian_where_the_residuals_are_affine() {
        let n = 5;
        let mut ocp = ocp_with(n, ActuatorWeights::default());
        ocp.base.cost.weights.w_p = 0.0;
        ocp.weights.friction_energy = 0.0;
        let p = params(&ocp, 20.0, 0.0, 600.0, -40.0, 300.0);
        let mut u = vec![0.0; NU * n];
        for i in 0..n {
            u[2 * i] = -40.0 - 2.0 * i as f64;
            u[2 * i + 1] = 30.0 + 5.0 * i as f64;
        }
        let mut ws = ActuatorWorkspace::new(n);
        let mut g = vec![0.0; NU * n];
        ocp.gradient(&p, &u, &mut ws, &mut g);
        let nd = NU * n;
        let mut gn = vec![0.0; nd * nd];
        ocp.gauss_newton(&p, &u, &mut ws, &mut gn);
        let fd = differenced_hessian(&ocp, &p, &u);
        let scale = fd.iter().fold(0.0_f64, |m, v| m.max(v.abs()));
        for r in 0..nd {
            for c in 0..nd {
                let (a, b) = (gn[r * nd + c], fd[r * nd + c]);
                assert!(
                    (a - b).abs() <= 2e-3 * scale,
                    "H[{r}][{c}]: Gauss-Newton {a} vs differenced {b} (scale {scale})"
                );
            }
        }
    }

    /// Forward differences of the whole adjoint gradient, one per decision: an independent
    /// Hessian (2N + 2 gradient passes).
    fn differenced_hessian(ocp: &ActuatorOcp, p: &ActuatorParams, u: &[f64]) -> Vec<f64> {
        let nd = u.len();
        let mut ws = ActuatorWorkspace::new(ocp.horizon());
        let (mut g0, mut g1) = (vec![0.0; nd], vec![0.0; nd]);
        ocp.gradient(p, u, &mut ws, &mut g0);
        let mut h = vec![0.0; nd * nd];
        for j in 0..nd {
            let mut up = u.to_vec();
            let step = 1e-6 * (1.0 + u[j].abs());
            up[j] += step;
            ocp.gradient(p, &up, &mut ws, &mut g1);
            for r in 0..nd {
                h[r * nd + j] = (g1[r] - g0[r]) / step;
            }
        }
        h
    }

    /// The second-order adjoint Hessian against differences of the whole gradient, on the
    /// gradient test's instances (the slip term near its limit, the current limit binding).
    #[test]
    fn adjoint_hessian_matches_differences_of_the_gradient() {
        let n = 6;
        let ocp = ocp_with(n, ActuatorWeights::default());
        for (v, s, d, tm, tf, ilim) in [
            (20.0, -0.01, 800.0, -40.0, 0.0, 150.0),
            (12.0, -0.12, 3500.0, -150.0, 1500.0, 150.0),
            (30.0, -0.04, 4000.0, -90.0, 2500.0, 20.0),
        ] {
            let mut p = params(&ocp, v, s, d, tm, tf);
            p.base.charge_limit_a = ilim;
            let u = guess(n, p.base.torque_min_nm, 0.2 * d);
            let nd = NU * n;
            let mut ws = ActuatorWorkspace::new(n);
            let mut g = vec![0.0; nd];
            ocp.gradient(&p, &u, &mut ws, &mut g);
            let mut h = vec![0.0; nd * nd];
            ocp.exact_hessian(&p, &u, &mut ws, &mut h);
            let fd = differenced_hessian(&ocp, &p, &u);
            let scale = fd.iter().fold(0.0_f64, |m, x| m.max(x.abs()));
            for r in 0..nd {
                for c in 0..nd {
                    let (a, b) = (h[r * nd + c], 0.5 * (fd[r * nd + c] + fd[c * nd + r]));
                    assert!(
                        (a - b).abs() <= 1e-4 * scale + 1e-6 * b.abs(),
                        "v = {v}: H[{r}][{c}] adjoint {a} vs differenced {b} (scale {scale})"
                    );
                }
            }
        }
    }

    /// ∂/∂u of [`ActuatorOcp::gradient`] by central differences of relative step `rel`,
    /// row-major.
    fn differenced_gradient(ocp: &ActuatorOcp, p: &ActuatorParams, u: &[f64], rel: f64) -> Vec<f64> {
        let n = ocp.horizon();
        test_support::differenced_gradient(u, rel, |u, g| {
            ocp.gradient(p, u, &mut ActuatorWorkspace::new(n), g);
        })
    }

    /// The generalised Gauss-Newton Hessian from its definition, built without the
    /// sensitivities: φ''(q)·∇q∇qᵀ for each inner quantity q (the front slip of stages 1..N,
    /// P_reg and T_ach of stages 0..N−1), with ∇q by central differences of
    /// [`ActuatorOcp::rollout`] and φ'' by central differences of the slope the gradient uses;
    /// the convex part of dℓ_P/dP·∂²P_reg/∂c_i² at the stage's own state (∂P_reg/∂c_i by a
    /// dual number through [`ActuatorOcp::stage`], then differenced); the variation terms by
    /// second differences of their sum.
    fn gauss_newton_reference(ocp: &ActuatorOcp, p: &ActuatorParams, u: &[f64]) -> Vec<f64> {
        let n = ocp.horizon();
        let nd = NU * n;
        let (m, b) = (ocp.model(), &ocp.base);
        let sweep = |u: &[f64]| {
            let mut ws = ActuatorWorkspace::new(n);
            ocp.rollout(p, u, &mut ws);
            ws
        };
        let at = sweep(u);
        // dq[q][i][k] = ∂q_i/∂u_k, q = s₁, P_reg, T_ach.
        let dq = rollout_differences(u, 1e-3, |u| {
            let ws = sweep(u);
            vec![ws.slip, ws.preg, ws.achieved]
        });
        let mut hess = vec![0.0; nd * nd];
        let ms = b.substeps(&p.base);
        for i in 0..=n {
            if i > 0 {
                let w = slope_derivative(&|s| b.slip_cost(&p.base, s).1, at.slip[i], 1e-7);
                add_outer_dense(&mut hess, &dq[0][i], w);
            }
            if i == n {
                break;
            }
            let pr = at.preg[i];
            let w = slope_derivative(&|q| b.power_cost(&p.base, q).1, pr, 1e-6 * (1.0 + pr.abs()));
            add_outer_dense(&mut hess, &dq[1][i], w);
            let ach = at.achieved[i];
            let w = slope_derivative(&|a| ocp.tracking_cost(p, a).1, ach, 1e-3 * (1.0 + ach.abs()));
            add_outer_dense(&mut hess, &dq[2][i], w);
            let x = at.x[i];
            let w1 = Ocp::output(&p.base, i, [x[0], x[1], x[2]])[1];
            let e = u[2 * i + 1];
            let dp_dc = |c: f64| {
                let xd = x.map(D7::cst);
                let tm_mean = ocp.stage(xd, [D7::var(c, NX), D7::cst(e)], p.base.demand_nm, ms).1;
                m.regen_power(tm_mean, D7::cst(w1)).d[NX]
            };
            let c = u[2 * i];
            let pcc = slope_derivative(&dp_dc, c, 1e-3 * (1.0 + c.abs()));
            hess[2 * i * nd + 2 * i] += (b.power_cost(&p.base, pr).1 * pcc).max(0.0);
        }
        add_second_differences(&mut hess, u, 1e-2, |u| {
            let (mut pc, mut pe) = (p.base.prev_torque_nm, p.prev_lead_nm);
            let mut j = 0.0;
            for i in 0..n {
                j += b.cost.weights.w_u * b.smooth_abs(u[2 * i] - pc).0 + ocp.friction_variation(u[2 * i + 1] - pe).0;
                (pc, pe) = (u[2 * i], u[2 * i + 1]);
            }
            j
        });
        hess
    }

    /// Instances on which each term of J_act in turn sets the Hessian's scale, each checked to
    /// be what it claims: the front past its slip limit; the charge limit binding at light
    /// braking, and at its kink (|I − I_max| ≲ τ·I_ref, where the penalty's curvature
    /// varies); 4 m/s with 30 N·m motor steps (the |ΔT| term's curvature); the regen term's
    /// direct curvature, with the tracking weight cut so that it is not hidden. The
    /// tracking square is in all of them.
    fn hessian_cases(n: usize) -> Vec<(&'static str, ActuatorOcp, ActuatorParams, Vec<f64>)> {
        let plan = |c: &dyn Fn(f64) -> f64, e: &dyn Fn(f64) -> f64| -> Vec<f64> {
            (0..n).flat_map(|i| [c(i as f64), e(i as f64)]).collect()
        };
        let mut cases = Vec::new();
        let ocp = ocp_with(n, ActuatorWeights::default());
        let mut p = params(&ocp, 12.0, -0.2, 3800.0, -80.0, 1800.0);
        // The wheel recovers from −0.2 to −0.05 within the horizon: a lower limit keeps the
        // penalty active along it.
        p.base.slip_limit = 0.04;
        cases.push(("slip", ocp, p, plan(&|i| -120.0 + 5.0 * i, &|i| 40.0 + 10.0 * i)));
        let ocp = ocp_with(n, ActuatorWeights::default());
        let mut p = params(&ocp, 25.0, -0.01, 1500.0, -60.0, 200.0);
        p.base.charge_limit_a = 20.0;
        cases.push(("current", ocp, p, plan(&|i| -100.0 - 3.0 * i, &|i| 25.0 + 10.0 * i)));
        // The limit at stage 1's current: the others within a fraction of an ampere of it.
        let ocp = ocp_with(n, ActuatorWeights::default());
        let mut p = params(&ocp, 25.0, -0.01, 1500.0, -100.0, 200.0);
        let u = plan(&|_| -100.0, &|_| 25.0);
        let mut ws = ActuatorWorkspace::new(n);
        ocp.rollout(&p, &u, &mut ws);
        p.base.charge_limit_a = ws.preg[1] / p.base.ocv_v;
        cases.push(("current kink", ocp, p, u));
        let mut ocp = ocp_with(n, ActuatorWeights::default());
        ocp.base.cost.weights.w_u *= 10.0;
        let p = params(&ocp, 4.0, -0.05, 2500.0, -20.0, 300.0);
        cases.push((
            "low speed",
            ocp,
            p,
            plan(&|i| -80.0 + 30.0 * (i % 2.0), &|i| 40.0 + 25.0 * i),
        ));
        let mut ocp = ocp_with(n, ActuatorWeights::default());
        ocp.weights.tracking = 1e-4;
        ocp.weights.friction_variation = 1e-6;
        ocp.base.cost.weights.w_u = 0.0;
        let p = params(&ocp, 25.0, -0.01, 1500.0, -100.0, 200.0);
        cases.push((
            "regen curvature",
            ocp,
            p,
            plan(&|i| -60.0 - 3.0 * i, &|i| 25.0 + 10.0 * i),
        ));
        for (name, ocp, p, u) in &cases {
            let mut ws = ActuatorWorkspace::new(n);
            ocp.rollout(p, u, &mut ws);
            let (sm, ilim, ocv) = (-p.base.slip_limit, p.base.charge_limit_a, p.base.ocv_v);
            let iref = ilim.max(crate::optimizer::ocp::CURRENT_REF_FLOOR_A);
            let tau = ocp.base.cost.penalty_smoothing;
            let current_off = ws.preg.iter().all(|&q| q / ocv < ilim - 3.0 * tau * iref);
            let active = match *name {
                "slip" => ws.slip[1..].iter().all(|&s| s < sm),
                "current" => ws.preg.iter().all(|&q| q / ocv > ilim),
                "current kink" => ws.preg.iter().all(|&q| (q / ocv - ilim).abs() < tau * iref),
                "low speed" => {
                    p.base.x0[0] < 5.0 && (1..n).all(|i| (u[2 * i] - u[2 * i - 2]).abs() >= 30.0) && current_off
                }
                _ => current_off && ws.slip[1..].iter().all(|&s| s > 0.5 * sm),
            };
            assert!(active, "{name}: {:?} {:?}", ws.slip, ws.preg);
        }
        cases
    }

    /// [`ActuatorOcp::gauss_newton`] against [`gauss_newton_reference`] on [`hessian_cases`].
    #[test]
    fn gauss_newton_is_its_definition() {
        let n = 6;
        let nd = NU * n;
        for (name, ocp, p, u) in hessian_cases(n) {
            let mut ws = ActuatorWorkspace::new(n);
            ocp.gradient(&p, &u, &mut ws, &mut vec![0.0; nd]);
            let mut gn = vec![f64::NAN; nd * nd];
            ocp.gauss_newton(&p, &u, &mut ws, &mut gn);
            assert_entries_close(name, &gn, &gauss_newton_reference(&ocp, &p, &u), 1e-4);
        }
    }

    /// The second-order adjoint Hessian against central differences of the exact gradient on
    /// [`hessian_cases`], where no one term hides the others.
    #[test]
    fn adjoint_hessian_matches_the_differenced_gradient_term_by_term() {
        let n = 6;
        let nd = NU * n;
        for (name, ocp, p, u) in hessian_cases(n) {
            let mut ws = ActuatorWorkspace::new(n);
            ocp.gradient(&p, &u, &mut ws, &mut vec![0.0; nd]);
            let mut h = vec![f64::NAN; nd * nd];
            ocp.exact_hessian(&p, &u, &mut ws, &mut h);
            assert_entries_close(name, &h, &differenced_gradient(&ocp, &p, &u, 1e-5), 1e-4);
        }
    }

    /// The exact Hessian's base points, (λ_i, ∂L_i/∂u_i) as the gradient pass kept them,
    /// are what the stage Lagrangian's own gradient gives at (x_i, u_i), to the bit, at every
    /// stage of [`hessian_cases`] (where every term of L_i has a slope) with both schemes.
    #[test]
    fn the_exact_hessians_base_points_are_the_gradient_passs_to_the_bit() {
        let n = 6;
        for scheme in [PredictionScheme::LinearlyImplicitEuler, PredictionScheme::Sdirk2] {
            for (name, mut ocp, p, u) in hessian_cases(n) {
                ocp.base.model.integration.scheme = scheme;
                let mut ws = ActuatorWorkspace::new(n);
                ocp.gradient(&p, &u, &mut ws, &mut vec![0.0; NU * n]);
                test_support::assert_kept_base_points::<NX, NT, NU>(
                    &format!("{scheme:?}, {name}"),
                    &ws.x,
                    &u,
                    &ws.lam,
                    &ws.kept_u,
                    |i, x, ui, lam_next| ocp.stage_lagrangian_gradient(&p, i, x, ui, lam_next),
                );
            }
        }
    }

    /// What the solver sees through [`BoxProblem`] is this OCP: 2N decisions, its box, its
    /// cost, and from `gradient` the same J (the line search's value at a full step) with the
    /// gradient; both Hessians are this OCP's, and Gauss-Newton is not the exact one here.
    #[test]
    fn the_box_problem_is_the_ocp() {
        let n = 5;
        let ocp = ocp_with(n, off_default_weights());
        let p = params(&ocp, 14.0, -0.06, 3000.0, -80.0, 600.0);
        let u = guess(n, p.base.torque_min_nm, 300.0);
        let nd = NU * n;
        assert_eq!(BoxProblem::dim(&ocp), nd);
        let (mut lo, mut hi, mut lo2, mut hi2) = (vec![0.0; nd], vec![0.0; nd], vec![1.0; nd], vec![1.0; nd]);
        ocp.box_bounds(&p, &mut lo, &mut hi);
        BoxProblem::bounds(&ocp, &p, &mut lo2, &mut hi2);
        assert_eq!((lo, hi), (lo2, hi2));
        let mut ws = ActuatorWorkspace::new(n);
        let j = ocp.cost(&p, &u);
        assert!(j.abs() > 1.0, "{j}");
        assert_eq!(BoxProblem::cost(&ocp, &p, &u, &mut ws), j);
        let (mut g, mut g2) = (vec![0.0; nd], vec![0.0; nd]);
        let jg = BoxProblem::gradient(&ocp, &p, &u, &mut ws, &mut g);
        assert!((jg - j).abs() <= 1e-12 * j.abs(), "{jg} vs {j}");
        ocp.gradient(&p, &u, &mut ActuatorWorkspace::new(n), &mut g2);
        assert_eq!(g, g2);
        let (mut h, mut h2) = (vec![0.0; nd * nd], vec![0.0; nd * nd]);
        BoxProblem::gauss_newton(&ocp, &p, &u, &mut ws, &mut h);
        ocp.gauss_newton(&p, &u, &mut ws, &mut h2);
        assert_eq!(h, h2);
        let gn = h.clone();
        assert!(BoxProblem::exact_hessian(&ocp, &p, &u, &mut ws, &mut h));
        ocp.exact_hessian(&p, &u, &mut ws, &mut h2);
        assert_eq!(h, h2);
        assert!(gn != h, "the two Hessians differ on this instance");
    }

    /// The stage's actuator states against the plant's lag (SPEC §3) run at 1 ms: exact
    /// (the lag is solved in closed form) when the rate limit does not bind, the rate limit
    /// itself when it does; and the period mean against a fine quadrature of the response.
    #[test]
    fn actuator_states_follow_the_plants_lags_and_their_means() {
        let ocp = ocp_with(1, ActuatorWeights::default());
        let a = ocp.actuators;
        let dt = ocp.base.dt_s;
        let r = ocp.model().tire_radius_m;
        let x = [20.0, 20.0 / r, 20.0 / r, -30.0, 500.0];
        for (c, h) in [(-120.0, 900.0), (-10.0, 150.0), (-200.0, 8000.0)] {
            // No demand: the command is h = β·i_t·c/η_g + e, so e = h − β·i_t·c/η_g.
            let e = h - ocp.friction_command(0.0, c, 0.0);
            assert!((ocp.friction_command(0.0, c, e) - h).abs() < 1e-9);
            let (nx, tm_mean, ach, _) = ocp.stage(x, [c, e], 0.0, 1);
            let steps = 10_000;
            let hstep = dt / steps as f64;
            let (mut tm, mut tf) = (x[3], x[4]);
            let (mut sum_m, mut sum_f) = (0.0, 0.0);
            for _ in 0..steps {
                let tm1 = tm + (1.0 - (-hstep / a.motor_tau_s).exp()) * (c - tm);
                let tf1 = lag_step(tf, h, a.brake_tau_s, a.brake_rate_nmps, hstep);
                sum_m += 0.5 * (tm + tm1) * hstep;
                sum_f += 0.5 * (tf + tf1) * hstep;
                tm = tm1;
                tf = tf1;
            }
            let (mean_m, mean_f) = (sum_m / dt, sum_f / dt);
            assert!((nx[3] - tm).abs() < 1e-9 * (1.0 + tm.abs()), "T_m {} vs {tm}", nx[3]);
            assert!(
                (tm_mean - mean_m).abs() < 1e-6 * (1.0 + mean_m.abs()),
                "{tm_mean} vs {mean_m}"
            );
            let rate_binds = a.brake_rate_nmps * dt < (1.0 - (-dt / a.brake_tau_s).exp()) * (h - x[4]);
            let m = ocp.model();
            let beta = m.front_share;
            let mean_f_model = (ach + m.wheel_torque(tm_mean)) * beta;
            if rate_binds {
                // A ramp at the rate limit: the step is R and the mean is halfway, both to the
                // smooth saturation's width.
                let r = a.brake_rate_nmps * dt;
                assert!((nx[4] - tf).abs() < 0.02 * r, "T_f1 {} vs {tf} (R = {r})", nx[4]);
                assert!((mean_f_model - mean_f).abs() < 0.02 * r, "{mean_f_model} vs {mean_f}");
            } else {
                // Exact but for the saturation's smooth tails, each at most τ²/(4(R − |y|)).
                let r = a.brake_rate_nmps * dt;
                let y = (1.0 - (-dt / a.brake_tau_s).exp()) * (h - x[4]);
                let tail = (RATE_SMOOTHING * r).powi(2) / (2.0 * (r - y.abs()));
                assert!(
                    (nx[4] - tf).abs() < tail + 1e-6,
                    "T_f1 {} vs {tf} (tails {tail})",
                    nx[4]
                );
                assert!(
                    (mean_f_model - mean_f).abs() < tail + 1e-6,
                    "{mean_f_model} vs {mean_f}"
                );
            }
        }
    }

    /// J_act of docs/nmpc.md §8.1 evaluated term by term here, from the instance's own
    /// numbers and the plant brake's rear torque, equals [`ActuatorOcp::cost`] and the value
    /// of [`ActuatorOcp::gradient`], with every weight away from its default so that each term
    /// counts (the stage map itself is checked by the lag and settled-stage tests).
    #[test]
    fn cost_equals_the_documented_formula() {
        let n = 4;
        let w = off_default_weights();
        let ocp = ocp_with(n, w);
        let m = ocp.model();
        let brake = model().brake().clone();
        let c = &ocp.base.cost;
        let mut p = params(&ocp, 14.0, -0.11, 3800.0, -70.0, 900.0);
        p.base.correction = [0.01, -0.2, 0.1];
        p.base.charge_limit_a = 40.0;
        p.prev_lead_nm = 35.0;
        let u = guess(n, p.base.torque_min_nm, 400.0);
        let sp = |g: f64| 0.5 * (g + (g * g + c.penalty_smoothing.powi(2)).sqrt());
        let slip_terms = |x: &[f64; NX], i: usize| {
            let y = [x[0] + p.base.correction[0], x[1] + p.base.correction[1]];
            let vf = y[0].max(crate::plant::tire::SLIP_SPEED_FLOOR_MPS);
            let s1 = (y[1] * m.tire_radius_m - y[0]) / vf;
            let g = (-p.base.slip_limit - s1) / p.base.slip_limit;
            assert!(i > 0);
            c.weights.w_s * s1 * s1 + w.slip_penalty * sp(g) * sp(g)
        };
        let mut x = [p.base.x0[0], p.base.x0[1], p.base.x0[2], p.motor_nm, p.friction_nm];
        let (mut prev_c, mut prev_e) = (p.base.prev_torque_nm, p.prev_lead_nm);
        let mut j = 0.0;
        for i in 0..n {
            if i > 0 {
                j += slip_terms(&x, i);
            }
            let (ci, ei) = (u[2 * i], u[2 * i + 1]);
            let (nx, tm_mean, ach, _) = ocp.stage(x, [ci, ei], p.base.demand_nm, 1);
            let w1 = if i > 0 { x[1] + p.base.correction[1] } else { x[1] };
            let preg = m.regen_power(tm_mean, w1);
            let iref = p.base.charge_limit_a.max(10.0);
            let h = sp((preg / p.base.ocv_v - p.base.charge_limit_a) / iref);
            let tf_mean = m.front_share * (ach + m.wheel_torque(tm_mean));
            let p_fric = tf_mean * x[1] + brake.rear_torque(tf_mean) * x[2];
            j += -c.weights.w_p * preg
                + c.current_penalty * c.weights.w_p * p.base.ocv_v * iref * h * h
                + w.tracking * ((p.base.demand_nm - ach) / 100.0).powi(2)
                + w.friction_variation * ((ei - prev_e) / 100.0).powi(2)
                + w.friction_energy * c.weights.w_p * p_fric
                + c.weights.w_u * (((ci - prev_c).powi(2) + c.smoothing_nm.powi(2)).sqrt() - c.smoothing_nm);
            prev_c = ci;
            prev_e = ei;
            x = nx;
        }
        j += slip_terms(&x, n);
        let code = ocp.cost(&p, &u);
        assert!(
            (code - j).abs() <= 1e-12 * j.abs().max(1.0),
            "code {code} vs formula {j}"
        );
        let mut ws = ActuatorWorkspace::new(n);
        let mut g = vec![0.0; NU * n];
        let jg = ocp.gradient(&p, &u, &mut ws, &mut g);
        assert!(
            (jg - j).abs() <= 1e-12 * j.abs().max(1.0),
            "gradient pass {jg} vs formula {j}"
        );
    }

    /// With the actuators settled on their commands and no lead, the stage is the paper's:
    /// its body states equal [`PredictionModel::stage`] under the paper's split of the same
    /// demand (eq. 10–11), written independently of this module's wheel torques; the
    /// friction power is T_f1·ω₁ + T_f2·ω₂ with the plant brake's own rear torque (eq. 9).
    #[test]
    fn settled_actuators_give_the_papers_stage() {
        let ocp = ocp_with(1, ActuatorWeights::default());
        let m = ocp.model();
        let brake = model().brake().clone();
        for (v, slip, demand, c) in [(20.0, -0.03, 2500.0, -120.0), (8.0, -0.08, 4000.0, -60.0)] {
            let w1 = v * (1.0 + slip) / m.tire_radius_m;
            let w2 = v * (1.0 + 0.4 * slip) / m.tire_radius_m;
            let h = ocp.friction_command(demand, c, 0.0);
            let (nx, tm_mean, ach, pf) = ocp.stage([v, w1, w2, c, h], [c, 0.0], demand, 1);
            let p_hand = h * w1 + brake.rear_torque(h) * w2;
            assert!((pf - p_hand).abs() < 1e-9 * p_hand, "P_fric {pf} vs {p_hand} W");
            let paper = m.stage([v, w1, w2], c, demand, ocp.base.dt_s, 1);
            for k in 0..3 {
                assert!(
                    (nx[k] - paper[k]).abs() < 1e-9 * (1.0 + paper[k].abs()),
                    "{k}: {nx:?} vs {paper:?}"
                );
            }
            assert_eq!((nx[3], tm_mean), (c, c));
            assert!((nx[4] - h).abs() < 1e-9 * h);
            assert!((ach - demand).abs() < 1e-9 * demand, "T_ach {ach} vs demand {demand}");
        }
    }

    /// The box: motor bounds along the horizon follow the nominal speed into the regen fade,
    /// and the lead is non-negative, so the friction command is never below the rest of the
    /// demand (the series split) of the motor command it comes with.
    #[test]
    fn box_forecasts_the_fade_and_floors_the_friction_at_the_series_split() {
        let n = 20;
        let ocp = ocp_with(n, ActuatorWeights::default());
        let m = ocp.model();
        let p = params(&ocp, 3.0, -0.05, 4000.0, -80.0, 2000.0);
        let (mut lo, mut hi) = (vec![0.0; NU * n], vec![0.0; NU * n]);
        ocp.box_bounds(&p, &mut lo, &mut hi);
        assert_eq!(lo[0], p.base.torque_min_nm);
        let decel = 4000.0 / (m.tire_radius_m * m.body.mass_kg);
        for i in 1..n {
            let v = (3.0 - decel * 0.01 * i as f64).max(0.0);
            let w = p.base.x0[1] * v / 3.0;
            assert_eq!(lo[2 * i], m.torque_lower_bound(v, w, 4000.0).min(0.0));
            assert!(lo[2 * i] >= lo[2 * i - 2] - 1e-9, "the fade shrinks the box: {lo:?}");
        }
        assert!(
            lo[2 * (n - 1)] > 0.5 * lo[0],
            "the box fades within 0.2 s at 3 m/s: {lo:?}"
        );
        for i in 0..n {
            assert_eq!(lo[2 * i + 1], 0.0);
            assert_eq!(hi[2 * i], 0.0);
            assert_eq!(hi[2 * i + 1], ocp.actuators.brake_max_nm);
            let c = lo[2 * i];
            let series = m.front_share * (4000.0 + m.wheel_torque(c));
            assert!((ocp.friction_command(4000.0, c, 0.0) - series).abs() < 1e-9);
        }
        // At 30 m/s the motor is on its power-limited envelope, whose torque rises as the
        // forecast motor speed ω₁·v/v₀ falls: the box follows the wheel, not the start's ω₁.
        let p = params(&ocp, 30.0, -0.05, 8000.0, -80.0, 2000.0);
        ocp.box_bounds(&p, &mut lo, &mut hi);
        let decel = 8000.0 / (m.tire_radius_m * m.body.mass_kg);
        for i in 1..n {
            let v = 30.0 - decel * 0.01 * i as f64;
            let w = p.base.x0[1] * v / 30.0;
            assert_eq!(lo[2 * i], m.torque_lower_bound(v, w, 8000.0).min(0.0));
            assert!(lo[2 * i] < lo[2 * i - 2], "more torque at a lower motor speed: {lo:?}");
            assert!(
                lo[2 * i] < m.torque_lower_bound(v, p.base.x0[1], 8000.0) - 0.1,
                "{lo:?}"
            );
        }
    }

    /// At brake onset (friction at zero, full demand), with w_F = 1, the optimum leads the
    /// hydraulic lag:
    /// the first friction command exceeds the series split, the hydraulics rise at their rate
    /// limit, and the predicted braking-torque error over the horizon is below the series
    /// plan's (by what the rate limit allows: 300 N·m of T_f1 per period against a 3500 N·m
    /// step).
    #[test]
    fn at_brake_onset_the_friction_command_leads_the_lag() {
        let n = 10;
        // w_F = 1: the default 10 prices the leading friction's energy so that the lead is
        // small at 25 m/s (docs/nmpc.md §8.2).
        let weights = ActuatorWeights {
            friction_energy: 1.0,
            ..ActuatorWeights::default()
        };
        let ocp = ocp_with(n, weights);
        let p = params(&ocp, 25.0, -0.01, 3500.0, -60.0, 0.0);
        let (mut lo, mut hi) = (vec![0.0; NU * n], vec![0.0; NU * n]);
        ocp.box_bounds(&p, &mut lo, &mut hi);
        let series: Vec<f64> = (0..NU * n).map(|k| lo[k]).collect();
        let mut u = series.clone();
        let mut solver = Solver::<ActuatorOcp>::with_workspace(NU * n, ActuatorWorkspace::new(n));
        let opts = NmpcSettings::default().solver_options();
        let rep = solver.solve(&ocp, &p, &mut u, &opts);
        assert!(rep.status.is_success(), "{rep:?}");
        let (h_opt, h_series) = (
            ocp.friction_command(3500.0, u[0], u[1]),
            ocp.friction_command(3500.0, series[0], series[1]),
        );
        assert!(h_opt > 1.5 * h_series, "friction command {h_opt} vs series {h_series}");
        let run = |plan: &[f64]| {
            let mut ws = ActuatorWorkspace::new(n);
            ocp.rollout(&p, plan, &mut ws);
            ws
        };
        let (opt, ser) = (run(&u), run(&series));
        let error = |ws: &ActuatorWorkspace| ws.achieved.iter().map(|a| (3500.0 - a).abs()).sum::<f64>();
        let (e_opt, e_series) = (error(&opt), error(&ser));
        assert!(e_opt < 0.85 * e_series, "predicted error {e_opt} vs series {e_series}");
        let r = ocp.actuators.brake_rate_nmps * ocp.base.dt_s;
        for i in 0..3 {
            let rise = opt.x[i + 1][4] - opt.x[i][4];
            assert!(
                rise > 0.9 * r,
                "stage {i}: T_f1 rises {rise} N·m, the rate limit allows {r}"
            );
        }
        assert!(ocp.cost(&p, &u) < ocp.cost(&p, &series));
    }
}
