//! The receding-horizon bookkeeping the NMPC strategies share (`nmpc`, `nmpc-actuators`,
//! `nmpc-bbw`; docs/nmpc.md §3): the warm start from the previous plan shifted by one period,
//! the solve under the frame's compute budget, the accepted plan, and the fallback to that plan
//! shifted for a bounded number of periods before friction only.

use super::nmpc::NmpcStats;
use crate::optimizer::settings::NmpcSettings;
use crate::optimizer::solver::{BoxProblem, SolveOutcome, SolveReport, Solver, SolverOptions};
use crate::plant::tire::SLIP_SPEED_FLOOR_MPS;

/// At or below this speed, m/s, with no regeneration possible, the multi-decision strategies
/// (`nmpc-actuators`, `nmpc-bbw`) do not solve and apply their second decision's rule value
/// (no lead; the rear by β): the slip's speed floor v_ε = 0.5 m/s, where the regen fade ends
/// and, by default, the ABS stops working (`brakes.abs_min_speed_mps`). Below it the wheels
/// may lock and stay locked (s = −1, which the OCP's slip penalty prices in the 10⁴–10⁵) and the
/// solves fail, or, held at standstill, the cost is flat and they run to the iteration budget;
/// what is left of the stop is at most v_ε²/(2·a): 1.6 cm at 0.8 g.
pub const LOW_SPEED_HOLD_MPS: f64 = SLIP_SPEED_FLOOR_MPS;

/// A solver and the plan it keeps, for a problem of `NU` decisions per stage stored stage by
/// stage (u_{0,0}, …, u_{0,NU−1}, u_{1,0}, …). Every buffer is allocated in [`Planner::new`].
#[derive(Debug)]
pub struct Planner<P: BoxProblem, const NU: usize> {
    /// The solver and its workspace (read after a solve for the prediction it made).
    pub solver: Solver<P>,
    options: SolverOptions,
    accept_suboptimal: bool,
    fallback_limit: usize,
    plan: Vec<f64>,
    plan_valid: bool,
    plan_offset: usize,
    guess: Vec<f64>,
    /// The start of the last solve (the guess before the solver overwrote it).
    start: Vec<f64>,
    last_report: Option<SolveReport>,
    /// The counters of the solves and fallbacks.
    pub stats: NmpcStats,
}

impl<P: BoxProblem, const NU: usize> Planner<P, NU> {
    /// A planner for `stages` stages with the solver workspace `ws` and, from `settings`, the
    /// solver options (the settings' budget; a frame may grant less), `accept_suboptimal`
    /// ([`SolveReport::outcome`]) and the fallback's limit min(`fallback_periods`, N − 1).
    pub fn new(stages: usize, ws: P::Workspace, settings: &NmpcSettings) -> Self {
        let nd = NU * stages.max(1);
        Self {
            solver: Solver::with_workspace(nd, ws),
            options: settings.solver_options(),
            accept_suboptimal: settings.accept_suboptimal,
            fallback_limit: settings.fallback_periods.min(settings.horizon.max(1) - 1),
            plan: vec![0.0; nd],
            plan_valid: false,
            plan_offset: 0,
            guess: vec![0.0; nd],
            start: vec![0.0; nd],
            last_report: None,
            stats: NmpcStats::default(),
        }
    }

    /// The last accepted plan, N·m, if any.
    pub fn plan(&self) -> Option<&[f64]> {
        self.plan_valid.then_some(&self.plan[..])
    }

    /// The report of the last solve (or of a period starved of compute time).
    pub fn last_report(&self) -> Option<&SolveReport> {
        self.last_report.as_ref()
    }

    /// The start of the last solve or starved period (N·m, the decisions' layout): the shifted
    /// plan or the cold start, before the solver projects it onto the box. With [`Planner::last_report`]'s instance
    /// and the same options it reproduces that solve exactly (the `nmpc_fallbacks` example).
    pub fn last_start(&self) -> Option<&[f64]> {
        self.last_report.is_some().then_some(&self.start[..])
    }

    /// Changes the per-solve budgets the settings gave ([`NmpcSettings::solver_options`]).
    pub fn set_budget(&mut self, max_iterations: usize, time_budget_us: f64) {
        self.options.max_iterations = max_iterations;
        self.options.time_budget_us = time_budget_us;
    }

    /// Forgets the plan (no demand, or a period the controller did not solve).
    pub fn forget(&mut self) {
        self.plan_valid = false;
        self.plan_offset = 0;
    }

    /// Solves `ocp` for `params` within `compute_budget_us` (µs; NaN or ≤ 0: starved, no
    /// solve). The start is the previous plan shifted by one period (its last stage repeated),
    /// or what `cold` writes into the guess when there is none. A solve whose iterate may be
    /// applied ([`SolveReport::outcome`], every value finite) is handed to `accepted` (the
    /// solver's workspace and the counters, to record the prediction's violations) and its
    /// first move is returned; a converged one becomes the plan, a suboptimal one advances
    /// the plan's bookkeeping as a fallback would. Otherwise None.
    pub fn solve(
        &mut self,
        ocp: &P,
        params: &P::Params,
        compute_budget_us: f64,
        cold: impl FnOnce(&mut [f64]),
        accepted: impl FnOnce(&P::Workspace, &mut NmpcStats),
    ) -> Option<[f64; NU]> {
        let nd = self.guess.len();
        if self.plan_valid {
            for i in 0..nd {
                self.guess[i] = self.plan[(self.plan_offset * NU + NU + i).min(nd - NU + i % NU)];
            }
        } else {
            cold(&mut self.guess);
        }
        self.start.copy_from_slice(&self.guess);
        if compute_budget_us.is_nan() || compute_budget_us <= 0.0 {
            self.last_report = Some(self.stats.starved());
            return None;
        }
        let opts = if compute_budget_us < self.options.time_budget_us {
            SolverOptions {
                time_budget_us: compute_budget_us,
                ..self.options
            }
        } else {
            self.options
        };
        let rep = self.solver.solve(ocp, params, &mut self.guess, &opts);
        self.stats.record(&rep);
        self.last_report = Some(rep);
        let outcome = rep.outcome(self.accept_suboptimal);
        if outcome == SolveOutcome::Rejected || self.guess.iter().any(|u| !u.is_finite()) {
            return None;
        }
        accepted(&self.solver.ws, &mut self.stats);
        if outcome == SolveOutcome::Suboptimal {
            // Applied, but not kept as the plan: the plan's bookkeeping is the fallback's, so
            // the next solve starts where a fallback's would (docs/nmpc.md §3 step 4).
            self.stats.suboptimal_plans += 1;
            if self.plan_valid && self.plan_offset < self.fallback_limit {
                self.plan_offset += 1;
            } else {
                self.plan_valid = false;
            }
            let mut u = [0.0; NU];
            u.copy_from_slice(&self.guess[..NU]);
            return Some(u);
        }
        self.plan.copy_from_slice(&self.guess);
        self.plan_valid = true;
        self.plan_offset = 0;
        Some(self.first(0))
    }

    /// After a failed solve (counted): the plan's next move, for at most min(`fallback_periods`,
    /// N − 1) periods after the last converged solve, or None (friction only, counted; the
    /// plan is dropped).
    pub fn fallback(&mut self) -> Option<[f64; NU]> {
        self.stats.fallbacks += 1;
        if self.plan_valid && self.plan_offset < self.fallback_limit {
            self.plan_offset += 1;
            Some(self.first(self.plan_offset))
        } else {
            self.stats.fallbacks_friction_only += 1;
            self.plan_valid = false;
            None
        }
    }

    /// The start of the last solve (for tests of the warm start).
    #[cfg(test)]
    fn guess(&self) -> &[f64] {
        &self.guess
    }

    /// Stage `k`'s move of the plan.
    fn first(&self, k: usize) -> [f64; NU] {
        let mut u = [0.0; NU];
        u.copy_from_slice(&self.plan[NU * k..NU * k + NU]);
        u
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::optimizer::solver::SolveStatus;

    /// J(u) = Σ c·(u_k − t_k)^p, t_k = 10·k + shift (N·m), in a wide box: the optimum is t.
    /// [`bowl`] (p = 2, c = 1): Newton lands on it in one step. [`quartic`] (p = 4, c = 1/100):
    /// Newton closes a third of the error per iteration, so one iteration never converges from
    /// a point off the optimum.
    struct Power {
        n: usize,
        p: i32,
        c: f64,
    }
    fn bowl(n: usize) -> Power {
        Power { n, p: 2, c: 1.0 }
    }
    fn quartic(n: usize) -> Power {
        Power { n, p: 4, c: 0.01 }
    }
    impl BoxProblem for Power {
        type Params = f64;
        type Workspace = ();
        fn dim(&self) -> usize {
            self.n
        }
        fn bounds(&self, _: &f64, lo: &mut [f64], hi: &mut [f64]) {
            lo.iter_mut().for_each(|l| *l = -1e4);
            hi.iter_mut().for_each(|h| *h = 1e4);
        }
        fn cost(&self, shift: &f64, u: &[f64], _: &mut ()) -> f64 {
            u.iter()
                .enumerate()
                .map(|(k, x)| self.c * (x - 10.0 * k as f64 - shift).powi(self.p))
                .sum()
        }
        fn gradient(&self, shift: &f64, u: &[f64], ws: &mut (), g: &mut [f64]) -> f64 {
            let p = self.p as f64;
            for (k, x) in u.iter().enumerate() {
                g[k] = p * self.c * (x - 10.0 * k as f64 - shift).powi(self.p - 1);
            }
            self.cost(shift, u, ws)
        }
        fn gauss_newton(&self, shift: &f64, u: &[f64], _: &mut (), h: &mut [f64]) {
            let (n, p) = (self.n, self.p as f64);
            h.iter_mut().for_each(|x| *x = 0.0);
            for (k, x) in u.iter().enumerate() {
                h[k * n + k] = p * (p - 1.0) * self.c * (x - 10.0 * k as f64 - shift).powi(self.p - 2);
            }
        }
        fn exact_hessian(&self, _: &f64, _: &[f64], _: &mut (), _: &mut [f64]) -> bool {
            false
        }
    }

    /// With a budget of one iteration, a warm start off the optimum ends at the budget with a
    /// lower cost. `accept_suboptimal`: its first move is applied and counted, and the plan
    /// stays the converged one, advanced as a fallback would (the next start is that plan
    /// shifted by two stages). Off: the same solve returns None.
    #[test]
    fn a_suboptimal_solve_is_applied_but_the_converged_plan_is_kept() {
        let stages = 4;
        for accept in [true, false] {
            let settings = NmpcSettings {
                max_iterations: 1,
                accept_suboptimal: accept,
                ..NmpcSettings::default()
            };
            let mut p: Planner<Power, 2> = Planner::new(stages, (), &settings);
            let q = quartic(2 * stages);
            // A cold start at the optimum converges at once and becomes the plan.
            let optimum = |shift: f64| (0..2 * stages).map(|k| 10.0 * k as f64 + shift).collect::<Vec<_>>();
            let first = p.solve(&q, &0.0, 1e9, |g| g.copy_from_slice(&optimum(0.0)), |_, _| {});
            assert_eq!(first, Some([0.0, 10.0]));
            let plan = p.plan().unwrap().to_vec();
            // Shifted by one stage the warm start is the optimum bar its repeated last stage.
            let mut accepted = false;
            let second = p.solve(
                &q,
                &20.0,
                1e9,
                |_| panic!("warm start expected"),
                |_, _| accepted = true,
            );
            let rep = *p.last_report().unwrap();
            assert_eq!((rep.status, rep.iterations), (SolveStatus::MaxIterations, 1), "{rep:?}");
            assert!(rep.cost < rep.initial_cost, "{rep:?}");
            if accept {
                assert!(accepted);
                // The iterate's first stage: already optimal, so unchanged by the step.
                let u = second.unwrap();
                assert!((u[0] - 20.0).abs() < 1e-9 && (u[1] - 30.0).abs() < 1e-9, "{u:?}");
                assert_eq!((p.stats.suboptimal_plans, p.stats.fallbacks), (1, 0));
                assert_eq!(p.plan().unwrap(), &plan[..], "the converged plan is kept");
                // The next start: the kept plan shifted by two stages, the last one repeated.
                assert!(p.solve(&q, &0.0, 0.0, |_| {}, |_, _| {}).is_none());
                let mut shifted = plan[4..].to_vec();
                shifted.extend_from_slice(&plan[6..8]);
                shifted.extend_from_slice(&plan[6..8]);
                assert_eq!(p.guess(), &shifted[..]);
            } else {
                assert!(second.is_none() && !accepted);
                assert_eq!(p.stats.suboptimal_plans, 0);
            }
        }
    }

    /// The fallback walks a plan for min(`fallback_periods`, N − 1) periods: a plan of N
    /// stages has N − 1 moves after the one applied.
    #[test]
    fn the_fallback_limit_is_at_most_the_plans_remaining_moves() {
        for (horizon, periods, limit) in [(4, 50, 3), (1, 50, 0), (10, 2, 2), (10, 9, 9)] {
            let settings = NmpcSettings {
                horizon,
                fallback_periods: periods,
                ..NmpcSettings::default()
            };
            let p: Planner<Power, 2> = Planner::new(horizon, (), &settings);
            assert_eq!(p.fallback_limit, limit, "N = {horizon}, fallback_periods = {periods}");
        }
    }

    /// The budgets: [`Planner::set_budget`] replaces the settings' iteration budget; a frame
    /// that grants less time than the settings' budget (here none: unlimited) is held to it,
    /// and one that grants more is not.
    #[test]
    fn the_budgets_the_settings_and_the_frame_give() {
        let stages = 4;
        let q = quartic(2 * stages);
        let cold = |g: &mut [f64]| g.iter_mut().for_each(|x| *x = 0.0);
        let mut p: Planner<Power, 2> = Planner::new(stages, (), &NmpcSettings::default());
        p.set_budget(1, f64::INFINITY);
        assert!(p.solve(&q, &0.0, 1e12, cold, |_, _| {}).is_none());
        let rep = *p.last_report().unwrap();
        assert_eq!((rep.status, rep.iterations), (SolveStatus::MaxIterations, 1));
        let mut p: Planner<Power, 2> = Planner::new(stages, (), &NmpcSettings::default());
        assert!(p.solve(&q, &0.0, 1e-3, cold, |_, _| {}).is_none());
        let rep = *p.last_report().unwrap();
        assert_eq!((rep.status, rep.iterations), (SolveStatus::OutOfTime, 0), "{rep:?}");
        assert!(p.solve(&q, &0.0, 1e12, cold, |_, _| {}).is_some());
        assert!(p.last_report().unwrap().status.is_success());
    }

    /// Suboptimal solves in a row advance the kept plan as fallbacks would, for
    /// `fallback_periods` (2) periods, then drop it.
    #[test]
    fn suboptimal_solves_in_a_row_drop_the_plan_after_the_fallback_limit() {
        let stages = 4;
        let settings = NmpcSettings {
            max_iterations: 1,
            accept_suboptimal: true,
            fallback_periods: 2,
            ..NmpcSettings::default()
        };
        let mut p: Planner<Power, 2> = Planner::new(stages, (), &settings);
        let q = quartic(2 * stages);
        let optimum: Vec<f64> = (0..2 * stages).map(|k| 10.0 * k as f64).collect();
        assert!(p
            .solve(&q, &0.0, 1e9, |g| g.copy_from_slice(&optimum), |_, _| {})
            .is_some());
        for (k, shift) in [50.0, 90.0, 130.0].into_iter().enumerate() {
            assert!(p.solve(&q, &shift, 1e9, |g| g.fill(0.0), |_, _| {}).is_some());
            assert_eq!(p.stats.suboptimal_plans, k as u64 + 1);
            assert_eq!(p.plan().is_some(), k < 2, "after {} suboptimal solves", k + 1);
        }
    }

    /// `last_start` is the start the solver was given (the shifted plan), not its result, and
    /// a fresh solver from it reproduces the solve to the bit (what the `nmpc_fallbacks`
    /// example relies on to re-solve a fallback's instance).
    #[test]
    fn the_last_start_reproduces_the_solve() {
        let stages = 4;
        let settings = NmpcSettings {
            max_iterations: 2,
            ..NmpcSettings::default()
        };
        let mut p: Planner<Power, 2> = Planner::new(stages, (), &settings);
        let q = quartic(2 * stages);
        assert!(p.last_start().is_none());
        let cold = |g: &mut [f64]| g.iter_mut().enumerate().for_each(|(k, x)| *x = 10.0 * k as f64);
        assert!(p.solve(&q, &0.0, 1e9, cold, |_, _| {}).is_some());
        let plan = p.plan().unwrap().to_vec();
        assert!(p
            .solve(&q, &25.0, 1e9, |_| panic!("warm start expected"), |_, _| {})
            .is_none());
        let rep = *p.last_report().unwrap();
        assert_eq!(rep.status, SolveStatus::MaxIterations);
        let mut shifted = plan[2..].to_vec();
        shifted.extend_from_slice(&plan[6..8]);
        let start = p.last_start().unwrap().to_vec();
        assert_eq!(start, shifted);
        let mut u = start;
        let again = Solver::with_workspace(2 * stages, ()).solve(&q, &25.0, &mut u, &settings.solver_options());
        assert_eq!((again.status, again.iterations), (rep.status, rep.iterations));
        assert_eq!(again.cost.to_bits(), rep.cost.to_bits());
        assert_eq!(again.initial_cost.to_bits(), rep.initial_cost.to_bits());
    }

    /// A solve becomes the plan and returns its first stage; a starved period does not solve;
    /// the fallback walks the plan for `fallback_periods` (2) periods, then gives friction only
    /// and drops it.
    #[test]
    fn solve_plan_and_bounded_fallback() {
        let stages = 4;
        let mut p: Planner<Power, 2> = Planner::new(stages, (), &NmpcSettings::default());
        let bowl = bowl(2 * stages);
        let mut cold_called = false;
        let mut accepted = false;
        let first = p.solve(
            &bowl,
            &0.0,
            1e9,
            |g| {
                cold_called = true;
                g.iter_mut().for_each(|x| *x = 0.0);
            },
            |_, _| accepted = true,
        );
        assert!(cold_called && accepted);
        let first = first.unwrap();
        assert!(
            (first[0] - 0.0).abs() < 1e-6 && (first[1] - 10.0).abs() < 1e-6,
            "{first:?}"
        );
        assert_eq!(p.stats.solves, 1);
        assert!(p.plan().is_some());
        // Warm: no cold start, and the shifted plan is already the optimum of the shifted bowl
        // (t_k + 20 for the stage shift), bar the repeated last stage.
        let again = p.solve(&bowl, &20.0, 1e9, |_| panic!("warm start expected"), |_, _| {});
        let again = again.unwrap();
        assert!(
            (again[0] - 20.0).abs() < 1e-6 && (again[1] - 30.0).abs() < 1e-6,
            "{again:?}"
        );
        // Starved: no solve, counted, the plan kept; the start it prepared is the plan shifted
        // by one stage, the last stage repeated.
        let plan = p.plan().unwrap().to_vec();
        assert!(p.solve(&bowl, &0.0, 0.0, |_| {}, |_, _| panic!("no solve")).is_none());
        let mut shifted = plan[2..].to_vec();
        shifted.extend_from_slice(&plan[6..8]);
        assert_eq!(p.guess(), &shifted[..]);
        assert_eq!(p.stats.solves, 2);
        assert!(p.plan().is_some());
        // Fallback: stages 1 and 2 of the plan, then friction only.
        let plan = p.plan().unwrap().to_vec();
        assert_eq!(p.fallback(), Some([plan[2], plan[3]]));
        assert_eq!(p.fallback(), Some([plan[4], plan[5]]));
        assert_eq!(p.fallback(), None);
        assert_eq!((p.stats.fallbacks, p.stats.fallbacks_friction_only), (3, 1));
        assert!(p.plan().is_none());
    }
}
