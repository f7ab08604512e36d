//! Solvers for the box-constrained, penalised OCP of [`super::ocp`].
//!
//! The decision is scaled, z = u/[`TORQUE_SCALE_NM`] with u in N·m, and lies in a box
//! lo ≤ z ≤ hi ([`BoxProblem::bounds`]; the paper's OCP: T_min/100 ≤ z ≤ 0).
//!
//! **Projected Gauss-Newton** ([`SolverKind::ProjectedNewton`], the default), after
//! Bertsekas (1982), "Projected Newton methods for optimization problems with simple
//! constraints": at z with gradient g and Gauss-Newton Hessian H,
//! 1. stop if the projected gradient ‖z − P(z − g)‖_∞ ≤ tol (status `Converged`);
//! 2. ε-active set A = {i : z_i ≤ lo_i + ε, g_i > 0} ∪ {i : z_i ≥ hi_i − ε, g_i < 0} with
//!    ε = min(1e-6, ‖z − P(z − g)‖_∞) (`ACTIVE_EPS`, z units); free set F = the rest;
//! 3. direction d_F = −(H_FF + μI)⁻¹ g_F (dense Cholesky, μ = 1e-9·(1 + max diag H)),
//!    d_A = −g_A/max(H_ii, 1); d_F scaled so that ‖d_F‖_∞ is at most the widest box side;
//! 4. Armijo search along the projection arc z(α) = P(z + α·d), α = 1, ½, ¼, …:
//!    J(z(α)) ≤ J(z) + 10⁻⁴·gᵀ(z(α) − z); if it fails the same search is run on the
//!    projected steepest descent d = −g; if that fails too the iterate cannot be improved in
//!    floating point and the status is `Stalled` (the best point found is returned);
//! 5. also `Stalled` if ‖z − P(z − g)‖_∞ ≤ 1000·tol and the last accepted step lowered J by
//!    no more than 1e-14·max(|J|, 1): J's floating-point floor, where the gradient's own
//!    rounding keeps the projected gradient above tol and the Armijo test, at that level
//!    `J(z(α)) ≤ J(z)`, accepts steps that move J by an ulp either way.
//!
//! With the optimum on the box's lower bound (full regen, the common case) step 1 holds at
//! the warm start and a solve costs one gradient. With the current or slip limit active it
//! converges in a few steps (the penalties are squares, which Gauss-Newton models exactly).
//!
//! **PANOC** ([`SolverKind::Panoc`]): `optimization_engine` 0.12 on the same cost, gradient
//! and box, L-BFGS memory 10, its cache allocated once. Kept for the comparison in
//! docs/nmpc.md.

// Numerical kernels over horizon indices: indexed loops read like the algorithm in the docs.
#![allow(clippy::needless_range_loop)]

use super::ocp::{Ocp, OcpParams, Workspace, TORQUE_SCALE_NM};
use super::settings::{HessianKind, SolverKind, AUTO_GAUSS_NEWTON_ITERATIONS};
use optimization_engine::constraints::Rectangle;
use optimization_engine::core::panoc::{PANOCCache, PANOCOptimizer};
use optimization_engine::core::{ExitStatus, Problem};
use optimization_engine::SolverError;
use serde::Serialize;
use std::cell::RefCell;
use std::time::Instant;

/// How a solve ended. Not converging is a status, not an error (STYLE.md).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum SolveStatus {
    /// Projected gradient within tolerance.
    Converged,
    /// No progress possible in floating point within 1000·tol of stationarity: no descent
    /// along the Newton or gradient arc, or a step that moved J by its rounding only (module
    /// docs, steps 4 and 5); the returned point is the best found and its projected gradient
    /// is reported.
    Stalled,
    /// The line search found no descent far from stationarity (a failed solve).
    LineSearchFailed,
    /// Iteration budget used up before convergence.
    MaxIterations,
    /// Time budget used up before convergence.
    OutOfTime,
    /// The cost or gradient became NaN or infinite.
    NotFinite,
}

impl SolveStatus {
    /// Snake-case name, as in reports and the `solve` output.
    pub fn name(self) -> &'static str {
        match self {
            SolveStatus::Converged => "converged",
            SolveStatus::Stalled => "stalled",
            SolveStatus::LineSearchFailed => "line_search_failed",
            SolveStatus::MaxIterations => "max_iterations",
            SolveStatus::OutOfTime => "out_of_time",
            SolveStatus::NotFinite => "not_finite",
        }
    }
    /// Whether the strategy may apply the result (`Converged`, or `Stalled` within 1000×
    /// the tolerance: a minimum where the cost is not smooth, e.g. on a speed node of the loss
    /// table or at the slip floor v = v_ε; see docs/nmpc.md).
    pub fn is_success(self) -> bool {
        matches!(self, SolveStatus::Converged | SolveStatus::Stalled)
    }
}

/// What a strategy may do with a solve's returned iterate (docs/nmpc.md §3).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SolveOutcome {
    /// A success ([`SolveStatus::is_success`]): apply it.
    Optimal,
    /// Not converged (iteration or time budget, a failed line search), but at least one step
    /// was taken and the cost fell strictly below the start's: apply it as a suboptimal plan.
    Suboptimal,
    /// Nothing to apply: fall back.
    Rejected,
}

impl SolveReport {
    /// How the strategy may use this solve's iterate. `accept_suboptimal`
    /// ([`super::settings::NmpcSettings::accept_suboptimal`]) admits a descent that did not
    /// converge: its cost is below the start's, which is the previous plan shifted (what the
    /// fallback would apply) or the cold start. A solve that took no step (a budget spent
    /// before the first iteration) is rejected, so a persistently starved solver still reaches
    /// the bounded fallback and friction only. A non-finite cost is always rejected.
    pub fn outcome(&self, accept_suboptimal: bool) -> SolveOutcome {
        if !self.cost.is_finite() {
            SolveOutcome::Rejected
        } else if self.status.is_success() {
            SolveOutcome::Optimal
        } else if accept_suboptimal
            && matches!(
                self.status,
                SolveStatus::MaxIterations | SolveStatus::OutOfTime | SolveStatus::LineSearchFailed
            )
            && self.iterations >= 1
            && self.cost < self.initial_cost
        {
            SolveOutcome::Suboptimal
        } else {
            SolveOutcome::Rejected
        }
    }
}

/// Solver limits.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SolverOptions {
    /// Algorithm.
    pub kind: SolverKind,
    /// Hessian of the projected Newton method (PANOC does not use it).
    pub hessian: HessianKind,
    /// Iteration budget, ≥ 1; reaching it ends the solve with [`SolveStatus::MaxIterations`].
    pub max_iterations: usize,
    /// Wall-clock budget of the whole solve, µs (∞: none); running out ends it with
    /// [`SolveStatus::OutOfTime`]. PANOC is handed what is left of it after the start's cost
    /// (at least 1 µs).
    pub time_budget_us: f64,
    /// On ‖z − P(z − ∇_z J)‖_∞.
    pub tolerance: f64,
}

/// What a solve did.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SolveReport {
    /// How the solve ended.
    pub status: SolveStatus,
    /// Iterations taken.
    pub iterations: usize,
    /// Wall-clock time of the whole solve, µs.
    pub solve_time_us: f64,
    /// J at the returned point.
    pub cost: f64,
    /// J at the start (the initial guess projected onto the box); NaN when no solve ran.
    pub initial_cost: f64,
    /// ‖z − P(z − ∇_z J)‖_∞ at the returned point.
    pub projected_gradient: f64,
    /// Cost and gradient evaluations (one gradient counts once).
    pub evaluations: usize,
}

/// What the solvers need of a box-constrained problem: its decisions u (N·m, scaled by the
/// solver to z = u/[`TORQUE_SCALE_NM`]), their box, J(u), ∇J and a Hessian. The paper's OCP
/// ([`Ocp`]) and the actuator-aware OCP ([`super::actuator_ocp::ActuatorOcp`]) implement it.
pub trait BoxProblem {
    /// Parameters of one instance.
    type Params;
    /// Evaluation buffers (allocated once, with the solver).
    type Workspace;
    /// Number of decisions.
    fn dim(&self) -> usize;
    /// The box lo ≤ u ≤ hi of instance `p`, N·m (lo ≤ hi).
    fn bounds(&self, p: &Self::Params, lo: &mut [f64], hi: &mut [f64]);
    /// J(u), leaving the derivative buffers of the last [`BoxProblem::gradient`] valid.
    fn cost(&self, p: &Self::Params, u: &[f64], ws: &mut Self::Workspace) -> f64;
    /// J(u) and dJ/du (1/(N·m)) into `grad`.
    fn gradient(&self, p: &Self::Params, u: &[f64], ws: &mut Self::Workspace, grad: &mut [f64]) -> f64;
    /// A positive semi-definite Gauss-Newton Hessian (1/(N·m)²) at the point of the last
    /// gradient, row-major into `hess`.
    fn gauss_newton(&self, p: &Self::Params, u: &[f64], ws: &mut Self::Workspace, hess: &mut [f64]);
    /// The exact Hessian at the point of the last gradient into `hess`, or false if the
    /// problem has none (the solver then uses [`BoxProblem::gauss_newton`]).
    fn exact_hessian(&self, p: &Self::Params, u: &[f64], ws: &mut Self::Workspace, hess: &mut [f64]) -> bool;
}

impl BoxProblem for Ocp {
    type Params = OcpParams;
    type Workspace = Workspace;
    fn dim(&self) -> usize {
        self.horizon
    }
    fn bounds(&self, p: &OcpParams, lo: &mut [f64], hi: &mut [f64]) {
        lo.iter_mut().for_each(|l| *l = p.torque_min_nm.min(0.0));
        hi.iter_mut().for_each(|h| *h = 0.0);
    }
    fn cost(&self, p: &OcpParams, u: &[f64], ws: &mut Workspace) -> f64 {
        Ocp::cost(self, p, u, ws)
    }
    fn gradient(&self, p: &OcpParams, u: &[f64], ws: &mut Workspace, grad: &mut [f64]) -> f64 {
        Ocp::gradient(self, p, u, ws, grad)
    }
    fn gauss_newton(&self, p: &OcpParams, u: &[f64], ws: &mut Workspace, hess: &mut [f64]) {
        Ocp::gauss_newton(self, p, u, ws, hess)
    }
    fn exact_hessian(&self, p: &OcpParams, u: &[f64], ws: &mut Workspace, hess: &mut [f64]) -> bool {
        Ocp::exact_hessian(self, p, u, ws, hess);
        true
    }
}

/// Solver state and every buffer, allocated once for a problem of `n` decisions (the paper's
/// OCP by default: `n` = N).
pub struct Solver<P: BoxProblem = Ocp> {
    n: usize,
    /// Model rollout buffers.
    pub ws: P::Workspace,
    z: Vec<f64>,
    u: Vec<f64>,
    g: Vec<f64>,
    /// Gradient at the first (α = 1) trial point, computed with its cost.
    g_trial: Vec<f64>,
    hess: Vec<f64>,
    chol: Vec<f64>,
    dir: Vec<f64>,
    trial: Vec<f64>,
    lo: Vec<f64>,
    hi: Vec<f64>,
    /// The box in N·m, as the problem gave it.
    lo_nm: Vec<f64>,
    hi_nm: Vec<f64>,
    free: Vec<usize>,
    rhs: Vec<f64>,
    panoc: Option<PANOCCache>,
}

impl<P: BoxProblem> std::fmt::Debug for Solver<P> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Solver").field("n", &self.n).finish_non_exhaustive()
    }
}

const SCALE: f64 = TORQUE_SCALE_NM;
const ARMIJO: f64 = 1e-4;
const MAX_BACKTRACKS: usize = 40;
/// A projected gradient within this many tolerances is accepted where the solve cannot make
/// progress in floating point (`Stalled`).
const STALL_TOLERANCES: f64 = 1e3;
/// An accepted step that lowers J by no more than this times max(|J|, 1) has reached J's
/// floating-point floor (about 45 ulps; the gradient pass and a cost-only pass may differ by
/// an ulp or two, so such a "decrease" can be of either sign).
const COST_FLOOR_REL: f64 = 1e-14;
/// ε̄ of the ε-active set, in z units (1e-4 N·m).
const ACTIVE_EPS: f64 = 1e-6;

impl Solver<Ocp> {
    /// Buffers for the paper's OCP of horizon `n` (≥ 1).
    pub fn new(n: usize) -> Self {
        Self::with_workspace(n, Workspace::new(n))
    }

    /// Horizon the buffers are sized for.
    pub fn horizon(&self) -> usize {
        self.n
    }
}

impl<P: BoxProblem> Solver<P> {
    /// Buffers for a problem of `n` decisions (≥ 1) with evaluation buffers `ws`.
    pub fn with_workspace(n: usize, ws: P::Workspace) -> Self {
        let n = n.max(1);
        Self {
            n,
            ws,
            z: vec![0.0; n],
            u: vec![0.0; n],
            g: vec![0.0; n],
            g_trial: vec![0.0; n],
            hess: vec![0.0; n * n],
            chol: vec![0.0; n * n],
            dir: vec![0.0; n],
            trial: vec![0.0; n],
            lo: vec![0.0; n],
            hi: vec![0.0; n],
            lo_nm: vec![0.0; n],
            hi_nm: vec![0.0; n],
            free: Vec::with_capacity(n),
            rhs: vec![0.0; n],
            panoc: None,
        }
    }

    /// Number of decisions the buffers are sized for.
    pub fn dim(&self) -> usize {
        self.n
    }

    /// Solves `ocp` for `p`. `u` (N·m, length [`BoxProblem::dim`]) holds the initial guess on
    /// entry (projected onto the box) and the solution on exit, which always lies in the box.
    ///
    /// # Panics
    /// If `ocp.dim()` differs from the solver's size or `u.len()` from either.
    pub fn solve(&mut self, ocp: &P, p: &P::Params, u: &mut [f64], opts: &SolverOptions) -> SolveReport {
        assert_eq!(ocp.dim(), self.n, "solver built for another horizon");
        assert_eq!(u.len(), self.n, "initial guess of the wrong length");
        let start = Instant::now();
        ocp.bounds(p, &mut self.lo_nm, &mut self.hi_nm);
        for i in 0..self.n {
            self.hi_nm[i] = self.hi_nm[i].max(self.lo_nm[i]);
            self.lo[i] = self.lo_nm[i] / SCALE;
            self.hi[i] = self.hi_nm[i] / SCALE;
            let zi = if u[i].is_finite() { u[i] / SCALE } else { 0.0 };
            self.z[i] = zi.clamp(self.lo[i], self.hi[i]);
        }
        let mut rep = match opts.kind {
            SolverKind::ProjectedNewton => self.projected_newton(ocp, p, opts, start),
            SolverKind::Panoc => self.panoc(ocp, p, opts, start),
        };
        for i in 0..self.n {
            u[i] = (self.z[i] * SCALE).clamp(self.lo_nm[i], self.hi_nm[i]);
        }
        rep.solve_time_us = start.elapsed().as_secs_f64() * 1e6;
        rep
    }

    /// J at z (scaled), into `self.u`.
    fn cost_at(&mut self, ocp: &P, p: &P::Params, z_is_trial: bool) -> f64 {
        let src = if z_is_trial { &self.trial } else { &self.z };
        scaled_cost(ocp, p, src, &mut self.u, &mut self.ws)
    }

    /// J and ∇_z J at `self.z` into `self.g`.
    fn gradient_at(&mut self, ocp: &P, p: &P::Params) -> f64 {
        scaled_gradient(ocp, p, &self.z, &mut self.u, &mut self.ws, &mut self.g)
    }

    fn projected_gradient(&self) -> f64 {
        let mut pg: f64 = 0.0;
        for i in 0..self.n {
            let step = (self.z[i] - self.g[i]).clamp(self.lo[i], self.hi[i]);
            pg = pg.max((self.z[i] - step).abs());
        }
        pg
    }

    fn projected_newton(&mut self, ocp: &P, p: &P::Params, opts: &SolverOptions, start: Instant) -> SolveReport {
        let n = self.n;
        // The widest box side (every side equal in the paper's OCP).
        let width = (0..n).fold(0.0_f64, |w, i| w.max(self.hi[i] - self.lo[i]));
        let mut evals = 1;
        let mut f = self.gradient_at(ocp, p);
        let f0 = f;
        let mut iterations = 0;
        let mut reuse_exact = false;
        let mut reused = false;
        let mut last_pg = f64::INFINITY;
        let mut last_decrease = f64::INFINITY;
        let mut auto_exact = false;
        let report = |status, iterations, f, pg, evals| SolveReport {
            status,
            iterations,
            solve_time_us: 0.0,
            cost: f,
            initial_cost: f0,
            projected_gradient: pg,
            evaluations: evals,
        };
        loop {
            if !f.is_finite() || self.g.iter().any(|g| !g.is_finite()) {
                return report(SolveStatus::NotFinite, iterations, f, f64::NAN, evals);
            }
            let pg = self.projected_gradient();
            if pg <= opts.tolerance || width <= 0.0 {
                return report(SolveStatus::Converged, iterations, f, pg, evals);
            }
            if pg <= STALL_TOLERANCES * opts.tolerance && last_decrease <= COST_FLOOR_REL * f.abs().max(1.0) {
                // The last step moved J by its rounding only: the projected gradient sits at
                // the gradient's own floating-point floor (sums of penalty terms that cancel),
                // and further steps only zig-zag at an unchanged cost to the budget.
                return report(SolveStatus::Stalled, iterations, f, pg, evals);
            }
            if iterations >= opts.max_iterations {
                return report(SolveStatus::MaxIterations, iterations, f, pg, evals);
            }
            if start.elapsed().as_secs_f64() * 1e6 > opts.time_budget_us {
                return report(SolveStatus::OutOfTime, iterations, f, pg, evals);
            }
            iterations += 1;

            // Newton direction on the ε-free set.
            self.u.iter_mut().zip(&self.z).for_each(|(ui, zi)| *ui = zi * SCALE);
            // Auto: Gauss-Newton while it converges fast; exact (for good) once, after the
            // first AUTO_GAUSS_NEWTON_ITERATIONS iterations, a step cut the projected gradient
            // by less than 4× (Gauss-Newton's linear regime near the μ peak).
            if opts.hessian == HessianKind::Auto
                && !auto_exact
                && iterations > AUTO_GAUSS_NEWTON_ITERATIONS
                && pg > 0.25 * last_pg
            {
                auto_exact = true;
            }
            let mut exact = match opts.hessian {
                HessianKind::Exact => true,
                HessianKind::GaussNewton => false,
                HessianKind::Auto => auto_exact,
            };
            let s2 = SCALE * SCALE;
            if exact && reuse_exact && pg <= 0.25 * last_pg {
                // Previous iteration: exact Hessian, full Newton step, pg cut ≥ 4×: keep it.
                reused = true;
            } else if exact && ocp.exact_hessian(p, &self.u, &mut self.ws, &mut self.hess) {
                self.hess.iter_mut().for_each(|h| *h *= s2);
            } else {
                exact = false;
                ocp.gauss_newton(p, &self.u, &mut self.ws, &mut self.hess);
                self.hess.iter_mut().for_each(|h| *h *= s2);
            }
            let eps = pg.min(ACTIVE_EPS);
            last_pg = pg;
            self.free.clear();
            for i in 0..n {
                let at_lo = self.z[i] <= self.lo[i] + eps && self.g[i] > 0.0;
                let at_hi = self.z[i] >= self.hi[i] - eps && self.g[i] < 0.0;
                if at_lo || at_hi {
                    self.dir[i] = -self.g[i] / self.hess[i * n + i].max(1.0);
                } else {
                    self.free.push(i);
                }
            }
            if !self.newton_on_free_set(exact) && exact {
                // Exact Hessian indefinite on the free set: Gauss-Newton instead.
                exact = false;
                ocp.gauss_newton(p, &self.u, &mut self.ws, &mut self.hess);
                self.hess.iter_mut().for_each(|h| *h *= s2);
                for i in 0..n {
                    if !self.free.contains(&i) {
                        self.dir[i] = -self.g[i] / self.hess[i * n + i].max(1.0);
                    }
                }
                self.newton_on_free_set(exact);
            }
            // Cap the free part at the box width (a longer step only gets projected); the
            // active part is projected onto its bound whatever its length.
            let dmax = self.free.iter().fold(0.0_f64, |m, &i| m.max(self.dir[i].abs()));
            if dmax > width {
                let k = width / dmax;
                for &i in &self.free {
                    self.dir[i] *= k;
                }
            }
            let mut accepted = self.arc_search(ocp, p, f, &mut evals);
            // Reuse this exact Hessian once if the full Newton step is taken and the next
            // projected gradient shows fast convergence (checked at the top of the loop).
            reuse_exact = exact && !reused && matches!(accepted, Some((_, true)));
            reused = false;
            if accepted.is_none() {
                // Projected steepest descent, first step to the box's width.
                let gmax = self.g.iter().fold(0.0_f64, |m, g| m.max(g.abs()));
                let k = if gmax > 0.0 { width / gmax } else { 0.0 };
                for i in 0..n {
                    self.dir[i] = -self.g[i] * k;
                }
                accepted = self.arc_search(ocp, p, f, &mut evals);
            }
            match accepted {
                Some((ft, with_gradient)) => {
                    let f_before = f;
                    std::mem::swap(&mut self.z, &mut self.trial);
                    if with_gradient {
                        // The α = 1 trial was evaluated by a gradient pass: reuse it.
                        std::mem::swap(&mut self.g, &mut self.g_trial);
                        f = ft;
                    } else {
                        f = self.gradient_at(ocp, p);
                        evals += 1;
                    }
                    last_decrease = f_before - f;
                }
                None => {
                    // The trials left their data in the workspace: restore the returned point's.
                    f = self.gradient_at(ocp, p);
                    evals += 1;
                    let status = if pg <= STALL_TOLERANCES * opts.tolerance {
                        SolveStatus::Stalled
                    } else {
                        SolveStatus::LineSearchFailed
                    };
                    return report(status, iterations, f, pg, evals);
                }
            }
        }
    }

    /// dir[F] = −(H_FF + μI)⁻¹ g_F by Cholesky, μ = 1e-9·(1 + max diag), raised ×1000 up to
    /// five times if needed. With `strict` (exact Hessian) only μ ≤ 1e-6·(1 + max diag) is
    /// tried and false returned if that fails; otherwise falls back to a scaled gradient.
    fn newton_on_free_set(&mut self, strict: bool) -> bool {
        let n = self.n;
        let nf = self.free.len();
        if nf == 0 {
            return true;
        }
        let maxdiag = self.free.iter().fold(0.0_f64, |m, &i| m.max(self.hess[i * n + i]));
        let mut mu = 1e-9 * (1.0 + maxdiag);
        let tries = if strict { 2 } else { 6 };
        for _ in 0..tries {
            for (a, &ia) in self.free.iter().enumerate() {
                for (b, &ib) in self.free.iter().enumerate().take(a + 1) {
                    self.chol[a * nf + b] = self.hess[ia * n + ib] + if a == b { mu } else { 0.0 };
                }
            }
            if cholesky_in_place(&mut self.chol, nf) {
                for (a, &ia) in self.free.iter().enumerate() {
                    self.rhs[a] = -self.g[ia];
                }
                cholesky_solve(&self.chol, nf, &mut self.rhs[..nf]);
                for (a, &ia) in self.free.iter().enumerate() {
                    self.dir[ia] = self.rhs[a];
                }
                return true;
            }
            mu *= 1e3;
        }
        if strict {
            return false;
        }
        for &i in &self.free {
            self.dir[i] = -self.g[i] / self.hess[i * n + i].max(1.0);
        }
        true
    }

    /// Armijo search along z(α) = P(z + α·dir), α = 1, ½, ¼, …, into `self.trial`;
    /// Some((J(z(α)), α == 1)) if accepted. The α = 1 trial is evaluated by a gradient pass
    /// (into `g_trial` and the workspace), since a full step is usually taken; the backtracks
    /// by plain rollouts. (Quadratic-interpolation backtracking was tried and took more
    /// iterations on the hard-stop instances: the penalty walls make the arc far from a parabola.)
    fn arc_search(&mut self, ocp: &P, p: &P::Params, f: f64, evals: &mut usize) -> Option<(f64, bool)> {
        let mut alpha = 1.0;
        for _ in 0..MAX_BACKTRACKS {
            let mut pred = 0.0;
            for i in 0..self.n {
                let zi = (self.z[i] + alpha * self.dir[i]).clamp(self.lo[i], self.hi[i]);
                self.trial[i] = zi;
                pred += self.g[i] * (zi - self.z[i]);
            }
            if pred >= 0.0 {
                // Not a descent direction for the linear model (or no move at all).
                if pred == 0.0 {
                    return None;
                }
                alpha *= 0.5;
                continue;
            }
            let full = alpha == 1.0;
            let ft = if full {
                scaled_gradient(ocp, p, &self.trial, &mut self.u, &mut self.ws, &mut self.g_trial)
            } else {
                self.cost_at(ocp, p, true)
            };
            *evals += 1;
            if ft.is_finite() && ft <= f + ARMIJO * pred {
                return Some((ft, full));
            }
            alpha *= 0.5;
        }
        None
    }

    fn panoc(&mut self, ocp: &P, p: &P::Params, opts: &SolverOptions, start: Instant) -> SolveReport {
        let n = self.n;
        // The start's cost, for [`SolveReport::outcome`] (one evaluation, counted).
        let f0 = self.cost_at(ocp, p, false);
        let cache = self.panoc.get_or_insert_with(|| PANOCCache::new(n, 1e-6, 10));
        cache.reset();
        let evals = RefCell::new(0usize);
        let bufs = RefCell::new((&mut self.ws, &mut self.u, &mut self.g));
        let f = |z: &[f64], c: &mut f64| -> Result<(), SolverError> {
            let mut b = bufs.borrow_mut();
            let (ws, u, _) = &mut *b;
            *c = scaled_cost(ocp, p, z, u, ws);
            *evals.borrow_mut() += 1;
            if c.is_finite() {
                Ok(())
            } else {
                Err(SolverError::NotFiniteComputation("NMPC cost"))
            }
        };
        let df = |z: &[f64], grad: &mut [f64]| -> Result<(), SolverError> {
            let mut b = bufs.borrow_mut();
            let (ws, u, _) = &mut *b;
            scaled_gradient(ocp, p, z, u, ws, grad);
            *evals.borrow_mut() += 1;
            if grad.iter().all(|g| g.is_finite()) {
                Ok(())
            } else {
                Err(SolverError::NotFiniteComputation("NMPC gradient"))
            }
        };
        let bounds = Rectangle::new(Some(&self.lo[..]), Some(&self.hi[..]));
        let problem = Problem::new(&bounds, df, f);
        let mut optimizer = PANOCOptimizer::new(problem, cache)
            .with_tolerance(opts.tolerance)
            .with_max_iter(opts.max_iterations);
        if opts.time_budget_us.is_finite() {
            let budget = (opts.time_budget_us - start.elapsed().as_secs_f64() * 1e6).max(1.0);
            optimizer = optimizer.with_max_duration(std::time::Duration::from_secs_f64(budget * 1e-6));
        }
        let result = optimizer.solve(&mut self.z);
        let evals = evals.into_inner();
        let (status, iterations) = match result {
            Ok(s) => (
                match s.exit_status() {
                    ExitStatus::Converged => SolveStatus::Converged,
                    ExitStatus::NotConvergedIterations => SolveStatus::MaxIterations,
                    ExitStatus::NotConvergedOutOfTime => SolveStatus::OutOfTime,
                },
                s.iterations(),
            ),
            Err(_) => (SolveStatus::NotFinite, 0),
        };
        if status == SolveStatus::NotFinite {
            self.z.iter_mut().for_each(|z| *z = 0.0);
        }
        let f = self.gradient_at(ocp, p);
        SolveReport {
            status,
            iterations,
            solve_time_us: 0.0,
            cost: f,
            initial_cost: f0,
            projected_gradient: self.projected_gradient(),
            evaluations: evals + 2,
        }
    }
}

/// J at the scaled point z (u = 100·z N·m, written into `u`): the cost both solvers see.
fn scaled_cost<P: BoxProblem>(ocp: &P, p: &P::Params, z: &[f64], u: &mut [f64], ws: &mut P::Workspace) -> f64 {
    for (ui, zi) in u.iter_mut().zip(z) {
        *ui = zi * SCALE;
    }
    ocp.cost(p, u, ws)
}

/// J and ∇_z J = 100·∇_u J at the scaled point z (u = 100·z N·m into `u`, the gradient into
/// `grad`).
fn scaled_gradient<P: BoxProblem>(
    ocp: &P,
    p: &P::Params,
    z: &[f64],
    u: &mut [f64],
    ws: &mut P::Workspace,
    grad: &mut [f64],
) -> f64 {
    for (ui, zi) in u.iter_mut().zip(z) {
        *ui = zi * SCALE;
    }
    let j = ocp.gradient(p, u, ws, grad);
    grad.iter_mut().for_each(|g| *g *= SCALE);
    j
}

/// In-place Cholesky A = L·Lᵀ of the lower triangle of row-major `a` (n × n); false if not
/// positive definite.
fn cholesky_in_place(a: &mut [f64], n: usize) -> bool {
    for j in 0..n {
        let mut d = a[j * n + j];
        for k in 0..j {
            d -= a[j * n + k] * a[j * n + k];
        }
        if d <= 0.0 || !d.is_finite() {
            return false;
        }
        let d = d.sqrt();
        a[j * n + j] = d;
        for i in j + 1..n {
            let mut s = a[i * n + j];
            for k in 0..j {
                s -= a[i * n + k] * a[j * n + k];
            }
            a[i * n + j] = s / d;
        }
    }
    true
}

/// Solves L·Lᵀ·x = b in place.
fn cholesky_solve(l: &[f64], n: usize, b: &mut [f64]) {
    for i in 0..n {
        let mut s = b[i];
        for k in 0..i {
            s -= l[i * n + k] * b[k];
        }
        b[i] = s / l[i * n + i];
    }
    for i in (0..n).rev() {
        let mut s = b[i];
        for k in i + 1..n {
            s -= l[k * n + i] * b[k];
        }
        b[i] = s / l[i * n + i];
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The test problems' box, ±10⁴ N·m (±100 in z) on every decision: wide enough that
    /// only the tests that set their own bounds meet one.
    fn wide_box(lo: &mut [f64], hi: &mut [f64]) {
        lo.fill(-1e4);
        hi.fill(1e4);
    }

    /// J(u) = 1000 + c·(u − 50)^p (N·m; z = u/100), p even. With p = 2 (c = 1e-4: 1000 +
    /// (z − ½)²) the gradient carries a rounding-like error of ±3e-6 in z units, alternating in
    /// sign from one evaluation to the next: the projected gradient cannot fall below 1e-6,
    /// and the Newton steps zig-zag about the optimum at a cost that is the same double. With
    /// p = 4 (c = 1e-8: 1000 + (z − ½)⁴) and no error, Newton closes a third of the distance
    /// per iteration: slow, but every step lowers J by far more than its rounding.
    /// `drift` lowers J by that much per gradient evaluation (a floor that creeps down by
    /// rounding-sized steps).
    struct Floor {
        power: i32,
        coefficient: f64,
        noise: f64,
        drift: f64,
    }
    impl BoxProblem for Floor {
        type Params = ();
        /// Gradient evaluations so far (the noise's sign).
        type Workspace = u64;
        fn dim(&self) -> usize {
            1
        }
        fn bounds(&self, _: &(), lo: &mut [f64], hi: &mut [f64]) {
            wide_box(lo, hi);
        }
        fn cost(&self, _: &(), u: &[f64], calls: &mut u64) -> f64 {
            1000.0 + self.coefficient * (u[0] - 50.0).powi(self.power) - self.drift * *calls as f64
        }
        fn gradient(&self, p: &(), u: &[f64], calls: &mut u64, g: &mut [f64]) -> f64 {
            *calls += 1;
            let sign = if calls.is_multiple_of(2) { 1.0 } else { -1.0 };
            let k = self.power as f64;
            g[0] = k * self.coefficient * (u[0] - 50.0).powi(self.power - 1) + sign * self.noise;
            self.cost(p, u, calls)
        }
        fn gauss_newton(&self, _: &(), u: &[f64], _: &mut u64, h: &mut [f64]) {
            let k = self.power as f64;
            h[0] = (k * (k - 1.0) * self.coefficient * (u[0] - 50.0).powi(self.power - 2)).max(1e-12);
        }
        fn exact_hessian(&self, _: &(), _: &[f64], _: &mut u64, _: &mut [f64]) -> bool {
            false
        }
    }

    /// The floor rule (module docs, step 5) ends the noisy solve `Stalled` within a few
    /// iterations (without it: `MaxIterations` after 30), does not cut short a slow solve
    /// that still lowers J (a floor threshold 1e5 times too large stalls the quartic early),
    /// and accepts nothing beyond 1000·tol.
    #[test]
    fn a_solve_at_the_costs_floating_point_floor_ends_stalled_not_at_the_budget() {
        let opts = SolverOptions {
            kind: SolverKind::ProjectedNewton,
            hessian: HessianKind::GaussNewton,
            max_iterations: 30,
            time_budget_us: f64::INFINITY,
            tolerance: 1e-6,
        };
        let noisy = Floor {
            power: 2,
            coefficient: 1e-4,
            noise: 3e-8,
            drift: 0.0,
        };
        let mut solver = Solver::with_workspace(1, 0u64);
        let mut u = [0.0];
        let rep = solver.solve(&noisy, &(), &mut u, &opts);
        assert_eq!(rep.status, SolveStatus::Stalled, "{rep:?}");
        assert!(rep.iterations <= 4, "{rep:?}");
        assert!(
            rep.projected_gradient > opts.tolerance,
            "the floor is above tol: {rep:?}"
        );
        assert!((u[0] - 50.0).abs() < 1e-3, "u = {}", u[0]);
        assert!(rep.outcome(false) == SolveOutcome::Optimal);

        let slow = Floor {
            power: 4,
            coefficient: 1e-8,
            noise: 0.0,
            drift: 0.0,
        };
        let mut solver = Solver::with_workspace(1, 0u64);
        let mut u = [0.0];
        let rep = solver.solve(&slow, &(), &mut u, &opts);
        assert_eq!(rep.status, SolveStatus::Converged, "{rep:?}");
        assert!(rep.iterations > 5, "a slow solve: {rep:?}");

        // Rounding a thousand times larger (±3e-3 in z): the projected gradient stays beyond
        // 1000·tol, so the solve is no success, whichever way it ends.
        let coarse = Floor { noise: 3e-5, ..noisy };
        let mut solver = Solver::with_workspace(1, 0u64);
        let mut u = [0.0];
        let rep = solver.solve(&coarse, &(), &mut u, &opts);
        assert!(!rep.status.is_success(), "{rep:?}");

        // The floor is relative to |J|: a floor that creeps down by 10⁻¹² per step (nine of
        // J = 1000's ulps of 1.1·10⁻¹³, under 10⁻¹⁴·|J| = 10⁻¹¹) still stalls.
        let creeping = Floor { drift: 1e-12, ..noisy };
        let mut solver = Solver::with_workspace(1, 0u64);
        let mut u = [0.0];
        let rep = solver.solve(&creeping, &(), &mut u, &opts);
        assert_eq!(rep.status, SolveStatus::Stalled, "{rep:?}");
        assert!(rep.iterations <= 4, "{rep:?}");
    }

    /// The outcome rule of docs/nmpc.md §3 step 4, case by case.
    #[test]
    fn outcome_applies_converged_solves_and_descents_only() {
        let rep = |status, iterations, cost, initial_cost| SolveReport {
            status,
            iterations,
            solve_time_us: 0.0,
            cost,
            initial_cost,
            projected_gradient: 1.0,
            evaluations: 1,
        };
        use SolveOutcome::*;
        use SolveStatus::*;
        for accept in [true, false] {
            assert_eq!(rep(Converged, 0, 1.0, 1.0).outcome(accept), Optimal);
            assert_eq!(rep(Stalled, 3, 1.0, 2.0).outcome(accept), Optimal);
            assert_eq!(rep(Converged, 2, f64::NAN, 2.0).outcome(accept), Rejected);
            assert_eq!(rep(NotFinite, 2, 1.0, 2.0).outcome(accept), Rejected);
        }
        for status in [MaxIterations, OutOfTime, LineSearchFailed] {
            assert_eq!(rep(status, 1, 1.0, 2.0).outcome(true), Suboptimal, "{status:?}");
            assert_eq!(rep(status, 1, 1.0, 2.0).outcome(false), Rejected, "{status:?}");
            // No step taken, no descent, or a start that could not be evaluated.
            assert_eq!(rep(status, 0, 1.0, 2.0).outcome(true), Rejected, "{status:?}");
            assert_eq!(rep(status, 4, 2.0, 2.0).outcome(true), Rejected, "{status:?}");
            assert_eq!(rep(status, 4, 3.0, 2.0).outcome(true), Rejected, "{status:?}");
            assert_eq!(rep(status, 4, 1.0, f64::NAN).outcome(true), Rejected, "{status:?}");
            assert_eq!(rep(status, 4, f64::INFINITY, 2.0).outcome(true), Rejected, "{status:?}");
        }
    }

    #[test]
    fn cholesky_solves_a_known_system() {
        // A = [[4, 2], [2, 3]], b = [2, 1] → x = [0.5, 0].
        let mut a = vec![4.0, 0.0, 2.0, 3.0];
        assert!(cholesky_in_place(&mut a, 2));
        let mut b = vec![2.0, 1.0];
        cholesky_solve(&a, 2, &mut b);
        assert!((b[0] - 0.5).abs() < 1e-15 && b[1].abs() < 1e-15);
        let mut bad = vec![1.0, 0.0, 2.0, 1.0];
        assert!(!cholesky_in_place(&mut bad, 2));
    }

    /// J(z) = 1000 + (z − ½)², z = u/100, whose Gauss-Newton "Hessian" is `gn_factor` times
    /// the true curvature (2) and whose exact Hessian is exact; `nan_cost` / `nan_gradient`
    /// make the cost or the gradient non-finite; each cost evaluation sleeps `sleep_us`. The
    /// workspace logs what is asked for, in order: 'c' a cost, 'd' a gradient (with its
    /// cost), 'g' a Gauss-Newton Hessian, 'e' an exact one. J = +∞ above u = `wall_above_nm`.
    struct Parabola {
        gn_factor: f64,
        nan_cost: bool,
        nan_gradient: bool,
        sleep_us: u64,
        wall_above_nm: f64,
    }
    impl Parabola {
        const GOOD: Parabola = Parabola {
            gn_factor: 2.0,
            nan_cost: false,
            nan_gradient: false,
            sleep_us: 0,
            wall_above_nm: f64::INFINITY,
        };
        fn j(&self, u: &[f64]) -> f64 {
            if self.sleep_us > 0 {
                std::thread::sleep(std::time::Duration::from_micros(self.sleep_us));
            }
            if self.nan_cost {
                return f64::NAN;
            }
            if u[0] > self.wall_above_nm {
                return f64::INFINITY;
            }
            1000.0 + (u[0] / 100.0 - 0.5).powi(2)
        }
    }

    /// The Hessians a solve asked for, in order (the log without its evaluations).
    fn hessians(log: &[char]) -> String {
        log.iter().filter(|c| matches!(c, 'g' | 'e')).collect()
    }
    impl BoxProblem for Parabola {
        type Params = ();
        type Workspace = Vec<char>;
        fn dim(&self) -> usize {
            1
        }
        fn bounds(&self, _: &(), lo: &mut [f64], hi: &mut [f64]) {
            wide_box(lo, hi);
        }
        fn cost(&self, _: &(), u: &[f64], log: &mut Vec<char>) -> f64 {
            log.push('c');
            self.j(u)
        }
        fn gradient(&self, _: &(), u: &[f64], log: &mut Vec<char>, g: &mut [f64]) -> f64 {
            log.push('d');
            g[0] = if self.nan_gradient {
                f64::NAN
            } else {
                2.0 * (u[0] / 100.0 - 0.5) / 100.0
            };
            self.j(u)
        }
        fn gauss_newton(&self, _: &(), _: &[f64], log: &mut Vec<char>, h: &mut [f64]) {
            log.push('g');
            h[0] = self.gn_factor * 2.0 / 1e4;
        }
        fn exact_hessian(&self, _: &(), _: &[f64], log: &mut Vec<char>, h: &mut [f64]) -> bool {
            log.push('e');
            h[0] = 2.0 / 1e4;
            true
        }
    }

    fn options(hessian: HessianKind) -> SolverOptions {
        SolverOptions {
            kind: SolverKind::ProjectedNewton,
            hessian,
            max_iterations: 50,
            time_budget_us: f64::INFINITY,
            tolerance: 1e-9,
        }
    }

    /// `auto` (docs/nmpc.md §2.2): Gauss-Newton while it converges fast, exact from the first
    /// iteration after the [`AUTO_GAUSS_NEWTON_ITERATIONS`]th whose step cut the projected
    /// gradient by less than 4×. A Gauss-Newton curvature twice the true one halves the
    /// distance per step (a 2× cut): two Gauss-Newton iterations, then the exact Hessian,
    /// whose full Newton step ends the solve. One exactly right converges without ever
    /// asking for the exact Hessian.
    #[test]
    fn auto_switches_to_the_exact_hessian_after_two_slow_gauss_newton_steps() {
        let mut solver = Solver::with_workspace(1, Vec::new());
        let mut u = [0.0];
        let rep = solver.solve(&Parabola::GOOD, &(), &mut u, &options(HessianKind::Auto));
        assert_eq!(rep.status, SolveStatus::Converged, "{rep:?}");
        assert_eq!(hessians(&solver.ws), "gge", "{rep:?}");
        assert!((u[0] - 50.0).abs() < 1e-6, "u = {}", u[0]);
        // The costs reported are J at the start u = 0 (z = 0) and at the solution.
        assert_eq!(rep.initial_cost, 1000.25, "{rep:?}");
        assert!((rep.cost - 1000.0).abs() < 1e-12, "{rep:?}");

        let exact_gn = Parabola {
            gn_factor: 1.0,
            ..Parabola::GOOD
        };
        let mut solver = Solver::with_workspace(1, Vec::new());
        let mut u = [0.0];
        let rep = solver.solve(&exact_gn, &(), &mut u, &options(HessianKind::Auto));
        assert_eq!(rep.status, SolveStatus::Converged, "{rep:?}");
        assert!(
            hessians(&solver.ws).chars().all(|c| c == 'g'),
            "{:?} {rep:?}",
            solver.ws
        );

        // The two fixed choices ask for theirs only.
        for (kind, want) in [(HessianKind::GaussNewton, 'g'), (HessianKind::Exact, 'e')] {
            let mut solver = Solver::with_workspace(1, Vec::new());
            let mut u = [0.0];
            solver.solve(&Parabola::GOOD, &(), &mut u, &options(kind));
            let asked = hessians(&solver.ws);
            assert!(
                !asked.is_empty() && asked.chars().all(|c| c == want),
                "{kind:?}: {:?}",
                solver.ws
            );
        }
    }

    /// Both solvers evaluate J and ∇_z J = 100·∇_u J at u = 100·z (module docs).
    #[test]
    fn the_scaled_cost_and_gradient_are_the_problems_at_a_hundred_times_z() {
        let (mut u, mut ws, mut g) = ([0.0], Vec::new(), [0.0]);
        let j = scaled_cost(&Parabola::GOOD, &(), &[0.3], &mut u, &mut ws);
        assert_eq!(u, [30.0]);
        assert!((j - 1000.04).abs() < 1e-12, "{j}");
        let j = scaled_gradient(&Parabola::GOOD, &(), &[0.3], &mut u, &mut ws, &mut g);
        assert_eq!(u, [30.0]);
        assert!((j - 1000.04).abs() < 1e-12, "{j}");
        // dJ/dz = 2·(z − ½) = −0.4.
        assert!((g[0] + 0.4).abs() < 1e-12, "{g:?}");
    }

    /// A non-finite cost or a non-finite gradient, either alone, ends the solve `NotFinite`
    /// with the start kept in the box (docs/nmpc.md §2.2 statuses).
    #[test]
    fn a_non_finite_cost_or_gradient_alone_ends_not_finite() {
        for (nan_cost, nan_gradient) in [(true, false), (false, true), (true, true)] {
            let bad = Parabola {
                nan_cost,
                nan_gradient,
                ..Parabola::GOOD
            };
            let mut solver = Solver::with_workspace(1, Vec::new());
            let mut u = [20.0];
            let rep = solver.solve(&bad, &(), &mut u, &options(HessianKind::Auto));
            assert_eq!(
                rep.status,
                SolveStatus::NotFinite,
                "cost NaN {nan_cost}, gradient NaN {nan_gradient}: {rep:?}"
            );
            assert!(u[0].is_finite(), "{u:?}");
        }
    }

    /// The report's solve time is the solve's own wall time in µs: within the time measured
    /// around the call, and at least the sleeps of the cost evaluations it made (2 ms each:
    /// a bound a sleep guarantees, not a speed).
    #[test]
    fn the_reported_solve_time_is_within_the_callers_clock() {
        let slow = Parabola {
            sleep_us: 2000,
            ..Parabola::GOOD
        };
        for kind in [SolverKind::ProjectedNewton, SolverKind::Panoc] {
            let mut solver = Solver::with_workspace(1, Vec::new());
            let mut u = [0.0];
            let t0 = Instant::now();
            let rep = solver.solve(
                &slow,
                &(),
                &mut u,
                &SolverOptions {
                    kind,
                    ..options(HessianKind::Auto)
                },
            );
            let outer_us = t0.elapsed().as_secs_f64() * 1e6;
            let slept_us = 2000.0 * solver.ws.iter().filter(|c| matches!(c, 'c' | 'd')).count() as f64;
            assert!(slept_us >= 2000.0, "{kind:?}: no evaluation logged");
            assert!(
                rep.solve_time_us >= slept_us && rep.solve_time_us <= outer_us,
                "{kind:?}: {} µs reported, {slept_us} slept, {outer_us} around the call",
                rep.solve_time_us
            );
        }
    }

    /// The report's evaluation count is the cost and gradient passes the problem saw, for
    /// both solvers (one gradient counts once).
    #[test]
    fn the_reported_evaluations_are_the_problems_cost_and_gradient_calls() {
        for kind in [SolverKind::ProjectedNewton, SolverKind::Panoc] {
            for gn_factor in [2.0, 0.25] {
                let problem = Parabola {
                    gn_factor,
                    ..Parabola::GOOD
                };
                let mut solver = Solver::with_workspace(1, Vec::new());
                let mut u = [0.0];
                let rep = solver.solve(
                    &problem,
                    &(),
                    &mut u,
                    &SolverOptions {
                        kind,
                        ..options(HessianKind::Auto)
                    },
                );
                let calls = solver.ws.iter().filter(|c| matches!(c, 'c' | 'd')).count();
                assert!(rep.status.is_success(), "{kind:?}: {rep:?}");
                assert_eq!(
                    rep.evaluations, calls,
                    "{kind:?}, GN factor {gn_factor}: {:?}",
                    solver.ws
                );
            }
        }
        // A wall just past the start fails both searches, Newton's and steepest descent's:
        // the count includes the start's data restored after them.
        let walled = Parabola {
            wall_above_nm: 0.0,
            ..Parabola::GOOD
        };
        let mut solver = Solver::with_workspace(1, Vec::new());
        let mut u = [0.0];
        let rep = solver.solve(&walled, &(), &mut u, &options(HessianKind::Auto));
        let calls = solver.ws.iter().filter(|c| matches!(c, 'c' | 'd')).count();
        assert_eq!(rep.status, SolveStatus::LineSearchFailed, "{rep:?}");
        assert_eq!((rep.evaluations, u[0]), (calls, 0.0), "{rep:?}");
    }

    /// J = (z₁ − ½)² + (z₂ + 1)² on z₂ ≥ 0 (z = u/100), whose exact Hessian diag(−1, 2) is
    /// indefinite on the free set {z₁}: the solver falls back to Gauss-Newton's diag(2, 2)
    /// (docs/nmpc.md §2.2 step 3) and recomputes the ε-active z₂'s step from it. The log
    /// records the Hessians asked for, 'e' exact and 'g' Gauss-Newton.
    struct IndefiniteExact;
    impl BoxProblem for IndefiniteExact {
        type Params = ();
        type Workspace = Vec<char>;
        fn dim(&self) -> usize {
            2
        }
        fn bounds(&self, _: &(), lo: &mut [f64], hi: &mut [f64]) {
            lo.copy_from_slice(&[-1e4, 0.0]);
            hi.fill(1e4);
        }
        fn cost(&self, _: &(), u: &[f64], _: &mut Vec<char>) -> f64 {
            (u[0] / 100.0 - 0.5).powi(2) + (u[1] / 100.0 + 1.0).powi(2)
        }
        fn gradient(&self, p: &(), u: &[f64], log: &mut Vec<char>, g: &mut [f64]) -> f64 {
            g[0] = 2.0 * (u[0] / 100.0 - 0.5) / 100.0;
            g[1] = 2.0 * (u[1] / 100.0 + 1.0) / 100.0;
            self.cost(p, u, log)
        }
        fn gauss_newton(&self, _: &(), _: &[f64], log: &mut Vec<char>, h: &mut [f64]) {
            log.push('g');
            h.copy_from_slice(&[2e-4, 0.0, 0.0, 2e-4]);
        }
        fn exact_hessian(&self, _: &(), _: &[f64], log: &mut Vec<char>, h: &mut [f64]) -> bool {
            log.push('e');
            h.copy_from_slice(&[-1e-4, 0.0, 0.0, 2e-4]);
            true
        }
    }

    /// An exact Hessian that is indefinite on the free set gives way to Gauss-Newton, scaled
    /// to z units like the first: its Newton step lands on z₁ = ½ in one iteration (to the
    /// regularisation's 10⁻⁹), with z₂ held on its bound, and the solve ends converged there.
    #[test]
    fn an_indefinite_exact_hessian_gives_way_to_gauss_newton_in_the_same_iteration() {
        let mut solver = Solver::with_workspace(2, Vec::new());
        let mut u = [0.0, 0.0];
        // A tolerance above the step's error from the regularisation μ = 3·10⁻⁹ (§2.2 step 3).
        let opts = SolverOptions {
            tolerance: 1e-6,
            ..options(HessianKind::Exact)
        };
        let rep = solver.solve(&IndefiniteExact, &(), &mut u, &opts);
        assert_eq!(rep.status, SolveStatus::Converged, "{rep:?}");
        assert_eq!(rep.iterations, 1, "{rep:?}");
        assert_eq!(hessians(&solver.ws), "eg", "{rep:?}");
        assert!((u[0] - 50.0).abs() < 1e-6 && u[1] == 0.0, "{u:?}");
    }

    /// The Armijo search backtracks by halving (docs/nmpc.md §2.2 step 4): a Gauss-Newton
    /// curvature a quarter of the true one makes the Newton step four times too long, which
    /// overshoots to J(z = 2) > J(0); α = ½ lands on J(1) = J(0), short of the Armijo
    /// decrease; α = ¼ is the minimum, to rounding (the solve then ends within 1000
    /// tolerances of it, `stalled`).
    #[test]
    fn the_line_search_halves_an_overlong_step() {
        let short = Parabola {
            gn_factor: 0.25,
            ..Parabola::GOOD
        };
        let mut solver = Solver::with_workspace(1, Vec::new());
        let mut u = [0.0];
        let rep = solver.solve(&short, &(), &mut u, &options(HessianKind::GaussNewton));
        assert!(rep.status.is_success(), "{rep:?}");
        assert!((u[0] - 50.0).abs() < 1e-6, "u = {}", u[0]);
        // The start's gradient, the full step's gradient pass, then two plain rollouts.
        assert_eq!(solver.ws[..4], ['d', 'g', 'd', 'c'], "{:?}", solver.ws);
    }

    /// J(z) = d²/2 + d⁴, d = z − ½ (z = u/100), with its exact Hessian 1 + 12·d² (in z),
    /// logging 'e' for each exact Hessian asked for.
    struct Quartic {
        /// J's scale (the Newton steps do not depend on it; the projected gradient does).
        scale: f64,
    }
    impl BoxProblem for Quartic {
        type Params = ();
        type Workspace = Vec<char>;
        fn dim(&self) -> usize {
            1
        }
        fn bounds(&self, _: &(), lo: &mut [f64], hi: &mut [f64]) {
            wide_box(lo, hi);
        }
        fn cost(&self, _: &(), u: &[f64], _: &mut Vec<char>) -> f64 {
            let d = u[0] / 100.0 - 0.5;
            self.scale * (d * d / 2.0 + d.powi(4))
        }
        fn gradient(&self, p: &(), u: &[f64], log: &mut Vec<char>, g: &mut [f64]) -> f64 {
            let d = u[0] / 100.0 - 0.5;
            g[0] = self.scale * (d + 4.0 * d.powi(3)) / 100.0;
            self.cost(p, u, log)
        }
        fn gauss_newton(&self, _: &(), _: &[f64], _: &mut Vec<char>, h: &mut [f64]) {
            h[0] = self.scale / 1e4;
        }
        fn exact_hessian(&self, _: &(), u: &[f64], log: &mut Vec<char>, h: &mut [f64]) -> bool {
            log.push('e');
            let d = u[0] / 100.0 - 0.5;
            h[0] = self.scale * (1.0 + 12.0 * d * d) / 1e4;
            true
        }
    }

    /// An exact Hessian is reused once, for the next iteration, when its full Newton step was
    /// taken and cut the projected gradient at least 4× (docs/nmpc.md §2.2), and never twice
    /// in a row. From d = −½ Newton's steps cut |∇J| by 3.2×, 4.3×, … (quadratic
    /// convergence): the first step's Hessian is not reused, the second's is, and from then on
    /// every other iteration asks for one. Stopped after 2, 3 and 4 iterations, a solve has
    /// asked for 2, 2 and 3, also with J a tenth as large (a projected gradient below 1, where
    /// a rule on pg alone rather than on its ratio would differ).
    #[test]
    fn an_exact_hessian_is_reused_once_after_a_fast_full_step() {
        let mut solver = Solver::with_workspace(1, Vec::new());
        let mut u = [0.0];
        let rep = solver.solve(&Quartic { scale: 1.0 }, &(), &mut u, &options(HessianKind::Exact));
        assert_eq!(rep.status, SolveStatus::Converged, "{rep:?}");
        assert!((u[0] - 50.0).abs() < 1e-6, "u = {}", u[0]);
        let asked = solver.ws.len();
        assert!(rep.iterations >= 4, "{rep:?}");
        assert!(
            asked < rep.iterations,
            "{asked} exact Hessians in {} iterations",
            rep.iterations
        );
        assert!(
            2 * asked >= rep.iterations,
            "{asked} exact Hessians in {} iterations",
            rep.iterations
        );
        assert!(solver.ws.len() >= 2, "the first two iterations each ask for their own");
        for scale in [1.0, 0.1] {
            for (max_iterations, asked) in [(2, 2), (3, 2), (4, 3)] {
                let mut solver = Solver::with_workspace(1, Vec::new());
                let mut u = [0.0];
                let opts = SolverOptions {
                    max_iterations,
                    ..options(HessianKind::Exact)
                };
                let rep = solver.solve(&Quartic { scale }, &(), &mut u, &opts);
                assert_eq!(rep.status, SolveStatus::MaxIterations, "{rep:?}");
                assert_eq!(
                    solver.ws.len(),
                    asked,
                    "J × {scale}, {max_iterations} iterations: {:?}",
                    solver.ws
                );
            }
        }
    }

    /// A two-decision problem in z = u/100 given by J(z) and ∇_z J, z₁ ≤ `hi_z1`, with the
    /// Gauss-Newton "Hessian" H = [[1, 0.9], [0.9, 1]] (z units), whose Newton direction
    /// −H⁻¹g turns well away from −g.
    struct Coupled {
        j: fn([f64; 2]) -> f64,
        g: fn([f64; 2]) -> [f64; 2],
        hi_z1: f64,
    }
    impl BoxProblem for Coupled {
        type Params = ();
        type Workspace = ();
        fn dim(&self) -> usize {
            2
        }
        fn bounds(&self, _: &(), lo: &mut [f64], hi: &mut [f64]) {
            lo.fill(-1e4);
            hi.copy_from_slice(&[100.0 * self.hi_z1, 1e4]);
        }
        fn cost(&self, _: &(), u: &[f64], _: &mut ()) -> f64 {
            (self.j)([u[0] / 100.0, u[1] / 100.0])
        }
        fn gradient(&self, p: &(), u: &[f64], ws: &mut (), g: &mut [f64]) -> f64 {
            let gz = (self.g)([u[0] / 100.0, u[1] / 100.0]);
            g[0] = gz[0] / 100.0;
            g[1] = gz[1] / 100.0;
            self.cost(p, u, ws)
        }
        fn gauss_newton(&self, _: &(), _: &[f64], _: &mut (), h: &mut [f64]) {
            h.copy_from_slice(&[1e-4, 0.9e-4, 0.9e-4, 1e-4]);
        }
        fn exact_hessian(&self, _: &(), _: &[f64], _: &mut (), _: &mut [f64]) -> bool {
            false
        }
    }

    /// One Gauss-Newton iteration of `problem` from `u` (N·m): its report and where it ends.
    fn one_gauss_newton_iteration(problem: &Coupled, mut u: [f64; 2]) -> (SolveReport, [f64; 2]) {
        let mut solver = Solver::with_workspace(2, ());
        let opts = SolverOptions {
            max_iterations: 1,
            ..options(HessianKind::GaussNewton)
        };
        let rep = solver.solve(problem, &(), &mut u, &opts);
        (rep, u)
    }

    /// Where no step along the Newton direction passes the Armijo test, projected steepest
    /// descent stands in (docs/nmpc.md §2.2 step 4). J = (z₁ − 5)² with a wall (J = +∞)
    /// below z₂ = 1 − 10⁻¹³, from z = (0, 1): g = (−10, 0), and −H⁻¹g = (52.6, −47.4) runs into
    /// the wall at every one of the 40 backtracks, while −g moves z₁ alone. Its first trial
    /// is the box's width (200) along −g/max|g|, z₁ = 200, halved to 100, 50, 25, 12.5 (each
    /// above J(0) = 25) and 6.25, which passes: one iteration lowers J, ends at z₁ = 6.25
    /// and leaves z₂ where it was.
    #[test]
    fn steepest_descent_stands_in_where_the_newton_search_fails() {
        let walled = Coupled {
            j: |z| {
                if z[1] < 1.0 - 1e-13 {
                    f64::INFINITY
                } else {
                    (z[0] - 5.0).powi(2)
                }
            },
            g: |z| [2.0 * (z[0] - 5.0), 0.0],
            hi_z1: 100.0,
        };
        let (rep, u) = one_gauss_newton_iteration(&walled, [0.0, 100.0]);
        assert_eq!(rep.status, SolveStatus::MaxIterations, "{rep:?}");
        assert!(rep.cost < rep.initial_cost, "{rep:?}");
        assert!((u[0] - 625.0).abs() < 1e-9 && u[1] == 100.0, "u = {u:?}");
    }

    /// Where the projection makes the arc's linear decrease g·(z(α) − z) non-negative, the
    /// search halves α until it is a descent again (docs/nmpc.md §2.2 step 4), rather than
    /// giving the Newton direction up. J = 1000 − z₁ − ½z₂ (g = (−1, −½)) from z = (0.9, 0)
    /// with z₁ ≤ 1: −H⁻¹g = (2.89, −2.11) is a descent, but z₁ stops at its bound 0.1 away,
    /// so α = 1, ½, ¼, ⅛ have g·Δz > 0 and α = 1/16 is the first descent: z₂ = −2.11/16.
    /// (Steepest descent, had the search given up, would have raised z₂.)
    #[test]
    fn the_line_search_halves_past_a_projection_that_undoes_the_descent() {
        let cornered = Coupled {
            j: |z| 1000.0 - z[0] - 0.5 * z[1],
            g: |_| [-1.0, -0.5],
            hi_z1: 1.0,
        };
        let (rep, u) = one_gauss_newton_iteration(&cornered, [90.0, 0.0]);
        assert!(rep.cost < rep.initial_cost, "{rep:?}");
        let dz2 = -(0.9 - 0.5 * 1.0) / 0.19 / 16.0;
        assert_eq!(u[0], 100.0, "z₁ ends on its bound: {u:?}");
        // Within the regularisation μ = 2·10⁻⁹ of H's inverse.
        assert!((u[1] / 100.0 - dz2).abs() < 1e-6, "z₂ = {} against {dz2}", u[1] / 100.0);
    }

    /// Rosenbrock's valley in z = u/100, J = (1 − z₁)² + 100·(z₂ − z₁²)², z in ±100, whose
    /// first cost evaluation sleeps `first_sleep_ms`; the workspace counts the evaluations.
    struct SlowStartRosenbrock {
        first_sleep_ms: u64,
    }
    impl BoxProblem for SlowStartRosenbrock {
        type Params = ();
        type Workspace = usize;
        fn dim(&self) -> usize {
            2
        }
        fn bounds(&self, _: &(), lo: &mut [f64], hi: &mut [f64]) {
            wide_box(lo, hi);
        }
        fn cost(&self, _: &(), u: &[f64], calls: &mut usize) -> f64 {
            if *calls == 0 {
                std::thread::sleep(std::time::Duration::from_millis(self.first_sleep_ms));
            }
            *calls += 1;
            let (z1, z2) = (u[0] / 100.0, u[1] / 100.0);
            (1.0 - z1).powi(2) + 100.0 * (z2 - z1 * z1).powi(2)
        }
        fn gradient(&self, p: &(), u: &[f64], calls: &mut usize, g: &mut [f64]) -> f64 {
            let j = self.cost(p, u, calls);
            let (z1, z2) = (u[0] / 100.0, u[1] / 100.0);
            g[0] = (-2.0 * (1.0 - z1) - 400.0 * z1 * (z2 - z1 * z1)) / 100.0;
            g[1] = 200.0 * (z2 - z1 * z1) / 100.0;
            j
        }
        fn gauss_newton(&self, _: &(), _: &[f64], _: &mut usize, h: &mut [f64]) {
            h.copy_from_slice(&[1e-4, 0.0, 0.0, 1e-4]);
        }
        fn exact_hessian(&self, _: &(), _: &[f64], _: &mut usize, _: &mut [f64]) -> bool {
            false
        }
    }

    /// The time budget is the whole solve's, counted from its start, for both solvers; PANOC
    /// is handed what is left of it after the start's cost. A start that takes 50 ms of a
    /// 40 ms budget ends `out_of_time`: projected Newton before its first iteration, PANOC
    /// after the one iteration OpEn always makes (it gets 1 µs). Without the sleep, and both
    /// without a budget and with 0.9 s (far beyond the cheap iterations' time, and under 1 s,
    /// so that a clock read in seconds, not µs, would bind), both run for many iterations. The starved case holds on any machine, since a sleep only lasts
    /// longer.
    #[test]
    fn the_time_budget_counts_from_the_solves_start_for_both_solvers() {
        let solve = |kind: SolverKind, first_sleep_ms: u64, time_budget_us: f64| {
            let mut solver = Solver::with_workspace(2, 0usize);
            let mut u = [-120.0, 100.0];
            let opts = SolverOptions {
                kind,
                time_budget_us,
                ..options(HessianKind::GaussNewton)
            };
            let rep = solver.solve(&SlowStartRosenbrock { first_sleep_ms }, &(), &mut u, &opts);
            assert_eq!(rep.evaluations, solver.ws, "{kind:?}: {rep:?}");
            rep
        };
        for (kind, starved_iterations) in [(SolverKind::ProjectedNewton, 0), (SolverKind::Panoc, 1)] {
            for budget_us in [f64::INFINITY, 9e5] {
                let free = solve(kind, 0, budget_us);
                assert!(
                    free.iterations > 5 && free.status != SolveStatus::OutOfTime,
                    "{kind:?}, budget {budget_us} µs: {free:?}"
                );
            }
            let starved = solve(kind, 50, 4e4);
            assert_eq!(starved.status, SolveStatus::OutOfTime, "{kind:?}: {starved:?}");
            assert_eq!(starved.iterations, starved_iterations, "{kind:?}: {starved:?}");
            assert!(starved.solve_time_us >= 5e4, "{kind:?}: {starved:?}");
        }
    }

    /// The free part of the Newton step is capped at the box's width along its own direction
    /// (docs/nmpc.md §2.2 step 3), before the projection: from z = 0 on z₁ ≤ 1, |z₂| ≤ 100
    /// (width 200), a linear J whose Newton direction is (3000, 300) steps by (200, 20), which
    /// projects to (1, 20); uncapped, or scaled by the width itself, it would project to
    /// (1, 100).
    #[test]
    fn the_free_step_is_capped_at_the_box_width_along_its_direction() {
        let linear = Coupled {
            j: |z| -3270.0 * z[0] - 3000.0 * z[1],
            g: |_| [-3270.0, -3000.0],
            hi_z1: 1.0,
        };
        let (rep, u) = one_gauss_newton_iteration(&linear, [0.0, 0.0]);
        assert_eq!(rep.status, SolveStatus::MaxIterations, "{rep:?}");
        assert_eq!(u[0], 100.0, "{u:?}");
        assert!((u[1] - 2000.0).abs() < 1e-3, "{u:?}");
    }

    /// The solver's `Debug` names it and its size; `dim` is the size it was made for.
    #[test]
    fn the_solver_reports_its_size() {
        let solver: Solver<Parabola> = Solver::with_workspace(3, Vec::new());
        assert_eq!(solver.dim(), 3);
        let shown = format!("{solver:?}");
        assert!(shown.starts_with("Solver") && shown.contains("n: 3"), "{shown}");
        assert_eq!(Solver::new(4).horizon(), 4);
    }

    /// The regularised Newton direction on the free set (docs/nmpc.md §2.2 step 3): a
    /// singular positive semi-definite H_FF = [[2, 2], [2, 2]] with g = (1, 1) gives
    /// −(H + μI)⁻¹g ≈ −(¼, ¼), μ = 1e-9·(1 + max diag H_ii), also where max diag H_ii = 0; an
    /// indefinite one, beyond every μ tried, falls back to −g_i/max(H_ii, 1) (with `strict`,
    /// the exact Hessian's rule, it reports failure instead).
    #[test]
    fn the_free_set_direction_regularises_a_singular_hessian_and_falls_back_on_an_indefinite_one() {
        let mut s: Solver<Parabola> = Solver::with_workspace(2, Vec::new());
        s.free = vec![0, 1];
        s.g.copy_from_slice(&[1.0, 1.0]);
        s.hess.copy_from_slice(&[2.0, 2.0, 2.0, 2.0]);
        assert!(s.newton_on_free_set(false));
        for d in &s.dir {
            assert!((d + 0.25).abs() < 1e-6, "{:?}", s.dir);
        }
        // μ scales with the largest diagonal entry: with H = diag(0, 1e12), μ ≈ 1000 and the
        // flat coordinate moves by −1/μ, not −1/1e-9.
        s.hess.copy_from_slice(&[0.0, 0.0, 0.0, 1e12]);
        assert!(s.newton_on_free_set(false));
        let mu = 1e-9 * (1.0 + 1e12);
        assert!((s.dir[0] + 1.0 / mu).abs() < 1e-12, "{:?}", s.dir);
        assert!((s.dir[1] + 1.0 / (1e12 + mu)).abs() < 1e-20, "{:?}", s.dir);
        // A flat coordinate alone: μ = 1e-9·(1 + 0) regularises it (−g/μ), no fallback.
        s.free = vec![0];
        s.g.copy_from_slice(&[2.0, 0.0]);
        s.hess.copy_from_slice(&[0.0, 0.0, 0.0, 0.0]);
        assert!(s.newton_on_free_set(false));
        assert!((s.dir[0] + 2.0 / 1e-9).abs() < 1e-6 * 2e9, "{:?}", s.dir);
        // The fallback divides by each coordinate's own diagonal entry (not an off-diagonal
        // one, which differs here).
        s.free = vec![0, 1];
        s.g.copy_from_slice(&[2.0, 3.0]);
        s.hess.copy_from_slice(&[4.0, 2.0, 2.0, -1e9]);
        assert!(!s.newton_on_free_set(true));
        assert!(s.newton_on_free_set(false));
        assert_eq!(s.dir, vec![-0.5, -3.0]);
    }
}
