//! The adaptive plant step (issue 12): coarse steps while the car cruises, the fine step while
//! it brakes hard, chosen by local error control.
//!
//! The plant's step is linearly implicit and stable at every step it accepts, so a large step
//! loses accuracy, not stability. The controller works in whole *units* of the fine step
//! h₀ (`SimSettings::plant_dt_s`), so every step ends on the fine grid and the control-period
//! and recording instants are hit exactly. A trial of H units (H even, H ≤ what is left of the
//! control period and of the recording period) is made by **step doubling**: one step of H
//! and two of H/2 from the same state. Their difference estimates the local error of the
//! two-step result (first-order method: the error of the half steps is about half the
//! difference, and this takes the whole difference),
//!
//!   err = max(|Δv|, R_t·|Δω₁|, R_t·|Δω₂|)   (m/s),
//!
//! and the two half steps are kept if err ≤ tol, else H is halved and the trial repeated. H
//! doubles after a step with err < tol/4, up to the control period and the plant's largest
//! step ([`crate::plant::MAX_PLANT_STEP_S`]).
//!
//! Fine steps are forced (one unit, no trial) where the error estimate does not see what
//! matters:
//! - while ABS acts on either axle: its logic is discrete (thresholds on the slip and on the
//!   slip velocity's rate) and was tuned at the fine step;
//! - while either wheel's slip magnitude is at or above s_fine = ½·min(s*, `abs_min_slip`),
//!   with s* the road's μ-peak slip: near the peak the tyre's stiffness collapses, and above
//!   `abs_min_slip` ABS may engage;
//! - and a trial whose half steps end there (or with ABS acting) is rejected for fine steps.
//!
//! Every sub-step goes to the observers (metrics, trackers, audit) with its own length, so the
//! energy audit is as exact as at a fixed step.

use crate::plant::{ActuatorCommand, Plant, PlantState, StepOutputs};

/// One accepted step: the state before and after, what happened, and its length in units of
/// the fine step.
#[derive(Debug, Clone, Copy)]
pub struct Substep {
    /// State at the step's start.
    pub before: PlantState,
    /// State at its end.
    pub after: PlantState,
    /// The plant's outputs over the step.
    pub out: StepOutputs,
    /// Its length, fine steps.
    pub units: usize,
}

/// The adaptive step's tolerance, size and counters.
#[derive(Debug, Clone)]
pub struct StepControl {
    /// Local error tolerance, m/s.
    tol_mps: f64,
    /// Largest step, fine steps (the control period).
    max_units: usize,
    /// Next trial size, fine steps.
    next_units: usize,
    /// Slip magnitude at and above which the fine step is used.
    fine_slip: f64,
    /// Plant steps taken (trials included) and sub-steps accepted.
    pub plant_steps: usize,
    /// Trials rejected for their error or for ending in the fine-step region.
    pub rejected: usize,
}

impl StepControl {
    /// A controller with tolerance `tol_mps` (> 0) and steps of at most `max_units` fine
    /// steps, for the plant's current road.
    pub fn new(plant: &Plant, tol_mps: f64, max_units: usize) -> Self {
        let mut c = Self {
            tol_mps,
            max_units: max_units.max(1),
            next_units: max_units.max(1),
            fine_slip: 0.0,
            plant_steps: 0,
            rejected: 0,
        };
        c.set_road(plant);
        c
    }

    /// Updates the fine-step slip for the plant's road (after a μ-jump).
    pub fn set_road(&mut self, plant: &Plant) {
        let (s_peak, _) = plant.tire.peak();
        self.fine_slip = 0.5 * s_peak.min(plant.abs.min_slip);
    }

    /// The slip magnitude at and above which the fine step is used.
    pub fn fine_slip(&self) -> f64 {
        self.fine_slip
    }

    /// Whether state `s` needs the fine step (ABS acting, or a slip at or above the fine-step
    /// slip).
    fn needs_fine(&self, plant: &Plant, s: &PlantState) -> bool {
        if s.abs[0].active || s.abs[1].active {
            return true;
        }
        let r = plant.tire_radius_m;
        let s1 = crate::plant::tire::slip(s.omega_front, r, s.v_mps);
        let s2 = crate::plant::tire::slip(s.omega_rear, r, s.v_mps);
        s1.abs() >= self.fine_slip || s2.abs() >= self.fine_slip
    }

    /// Advances `s` by one accepted step of at most `left_units` fine steps of `dt_s` under
    /// `cmd`, pushing the accepted sub-steps (one or two) into `out` (cleared first).
    pub fn advance(
        &mut self,
        plant: &Plant,
        s: &mut PlantState,
        cmd: &ActuatorCommand,
        dt_s: f64,
        left_units: usize,
        out: &mut Vec<Substep>,
    ) {
        out.clear();
        let fine = |c: &mut Self, s: &mut PlantState, out: &mut Vec<Substep>| {
            let before = *s;
            let o = plant.step(s, cmd, dt_s);
            c.plant_steps += 1;
            out.push(Substep {
                before,
                after: *s,
                out: o,
                units: 1,
            });
        };
        if self.needs_fine(plant, s) {
            self.next_units = 2;
            return fine(self, s, out);
        }
        let r = plant.tire_radius_m;
        loop {
            // The size the error control asks for; a boundary may cut the trial shorter
            // without that being taken as the size to use next.
            let want = self.next_units.clamp(2, self.max_units.max(2));
            let mut h = want.min(left_units);
            if h % 2 == 1 {
                h -= 1;
            }
            if h < 2 {
                return fine(self, s, out);
            }
            let half = (h / 2) as f64 * dt_s;
            let mut whole = *s;
            plant.step(&mut whole, cmd, h as f64 * dt_s);
            let mut mid = *s;
            let o1 = plant.step(&mut mid, cmd, half);
            let mut end = mid;
            let o2 = plant.step(&mut end, cmd, half);
            self.plant_steps += 3;
            let err = (whole.v_mps - end.v_mps)
                .abs()
                .max(r * (whole.omega_front - end.omega_front).abs())
                .max(r * (whole.omega_rear - end.omega_rear).abs());
            let into_fine = self.needs_fine(plant, &mid) || self.needs_fine(plant, &end);
            if err.is_finite() && err <= self.tol_mps && !into_fine {
                out.push(Substep {
                    before: *s,
                    after: mid,
                    out: o1,
                    units: h / 2,
                });
                out.push(Substep {
                    before: mid,
                    after: end,
                    out: o2,
                    units: h / 2,
                });
                *s = end;
                self.next_units = if err < 0.25 * self.tol_mps { 2 * want } else { want };
                return;
            }
            self.rejected += 1;
            if into_fine || h == 2 {
                self.next_units = 2;
                return fine(self, s, out);
            }
            self.next_units = h / 2;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::{Road, VehicleConfig};

    fn plant() -> Plant {
        Plant::new(&VehicleConfig::default(), Road::Dry).unwrap()
    }

    /// Cruising at constant torque the controller takes the whole control period in two
    /// halves, the result is the plant's two half steps exactly, and the error it accepted is
    /// the difference to one whole step.
    #[test]
    fn a_steady_cruise_takes_the_whole_period_in_two_halves() {
        let p = plant();
        let (mut s, cmd) = cruise(&p);
        let mut c = StepControl::new(&p, 1e-4, 10);
        let mut out = Vec::new();
        let start = s;
        c.advance(&p, &mut s, &cmd, 1e-3, 10, &mut out);
        assert_eq!(out.len(), 2);
        assert_eq!((out[0].units, out[1].units), (5, 5));
        let mut twice = start;
        p.step(&mut twice, &cmd, 5e-3);
        p.step(&mut twice, &cmd, 5e-3);
        assert_eq!(s, twice);
        assert_eq!(out[1].after, s);
        assert_eq!(out[0].after, out[1].before);
        assert_eq!(c.plant_steps, 3);
        assert_eq!(c.rejected, 0);
    }

    /// A torque step right after a change of command is a fast slip transient: the trial at
    /// the whole period fails the tolerance and the step is halved until it passes (a loose
    /// tolerance takes it whole, an impossible one ends in the fine step).
    #[test]
    fn a_transient_is_refused_at_a_coarse_step_and_halved() {
        let p = plant();
        let mut s = p.rolling_state(20.0, 0.8);
        let cmd = ActuatorCommand {
            motor_torque_nm: 250.0,
            ..Default::default()
        };
        let mut c = StepControl::new(&p, 1e-5, 8);
        let mut out = Vec::new();
        c.advance(&p, &mut s, &cmd, 1e-3, 8, &mut out);
        assert!(c.rejected >= 1, "a 250 N·m step at 20 m/s is a transient");
        assert!(
            out.iter().all(|o| o.units < 4),
            "{:?}",
            out.iter().map(|o| o.units).collect::<Vec<_>>()
        );
        // A loose tolerance takes it whole.
        let mut s = p.rolling_state(20.0, 0.8);
        let mut loose = StepControl::new(&p, 1.0, 8);
        loose.advance(&p, &mut s, &cmd, 1e-3, 8, &mut out);
        assert_eq!((loose.rejected, out.len(), out[0].units), (0, 2, 4));
        // One that fails at every size is halved down to two units and then taken as one
        // fine step: 8, 4 and 2 rejected, 3 trials of 3 plant steps and the fine one.
        let mut s = p.rolling_state(20.0, 0.8);
        let mut tight = StepControl::new(&p, 1e-12, 8);
        tight.advance(&p, &mut s, &cmd, 1e-3, 8, &mut out);
        assert_eq!((out.len(), out[0].units), (1, 1));
        assert_eq!((tight.rejected, tight.plant_steps, tight.next_units), (3, 10, 2));
    }

    /// A cruise: the car at 20 m/s under 40 N·m, its slip settled at the fine step.
    fn cruise(p: &Plant) -> (PlantState, ActuatorCommand) {
        let mut s = p.rolling_state(20.0, 0.8);
        let cmd = ActuatorCommand {
            motor_torque_nm: 40.0,
            ..Default::default()
        };
        for _ in 0..200 {
            p.step(&mut s, &cmd, 1e-3);
        }
        (s, cmd)
    }

    /// The size control by hand: the error of a trial of `units` fine steps from `s` is the
    /// difference between one whole step and two halves. With that error e, a tolerance of
    /// 8·e doubles the next trial (e < tol/4), 4·e (e = tol/4 exactly) and 2·e keep it.
    #[test]
    fn the_trial_doubles_below_a_quarter_of_the_tolerance_and_holds_above() {
        let p = plant();
        let (s0, cmd) = cruise(&p);
        let r = p.tire_radius_m;
        let err = |units: usize| {
            let (mut whole, mut end) = (s0, s0);
            p.step(&mut whole, &cmd, units as f64 * 1e-3);
            p.step(&mut end, &cmd, units as f64 * 0.5e-3);
            p.step(&mut end, &cmd, units as f64 * 0.5e-3);
            (whole.v_mps - end.v_mps)
                .abs()
                .max(r * (whole.omega_front - end.omega_front).abs())
                .max(r * (whole.omega_rear - end.omega_rear).abs())
        };
        let e = err(4);
        assert!(e > 0.0 && e < 1e-3, "{e}");
        for (k, next) in [(8.0, 8), (4.0, 4), (2.0, 4)] {
            let mut c = StepControl::new(&p, k * e, 16);
            c.next_units = 4;
            let (mut s, mut out) = (s0, Vec::new());
            c.advance(&p, &mut s, &cmd, 1e-3, 16, &mut out);
            assert_eq!((out.len(), out[0].units, c.rejected), (2, 2, 0), "tol {k}·e");
            assert_eq!(c.next_units, next, "tol {k}·e");
        }
    }

    /// What is left of the period bounds the trial to an even number of units: 7 left is a
    /// trial of 6 (two halves of 3), 2 left a trial of 2 (two halves of 1), not a fine step.
    #[test]
    fn the_trial_is_the_even_part_of_what_is_left() {
        let p = plant();
        let (s0, cmd) = cruise(&p);
        for (left, half) in [(7, 3), (2, 1)] {
            let mut c = StepControl::new(&p, 1e-4, 10);
            let (mut s, mut out) = (s0, Vec::new());
            c.advance(&p, &mut s, &cmd, 1e-3, left, &mut out);
            let units: Vec<usize> = out.iter().map(|o| o.units).collect();
            assert_eq!(
                (units, c.plant_steps, c.rejected),
                (vec![half, half], 3, 0),
                "{left} left"
            );
        }
    }

    /// A trial whose second half ends in the fine-step region, its first half not, is
    /// rejected for the fine step even where its error passes (a loose tolerance): hard
    /// friction braking from just below s_fine, the start searched for where the slip
    /// crosses s_fine between the trial's middle and its end.
    #[test]
    fn a_trial_that_ends_in_the_fine_step_region_is_rejected() {
        let p = plant();
        let c0 = StepControl::new(&p, 1.0, 10);
        let cmd = ActuatorCommand {
            friction_front_nm: 2500.0,
            ..Default::default()
        };
        let start = |frac: f64| {
            let mut s = p.rolling_state(20.0, 0.8);
            s.omega_front = (1.0 - frac * c0.fine_slip()) * 20.0 / p.tire_radius_m;
            s.friction_front_nm = 2500.0;
            s
        };
        let crossing = (1..100).map(|k| 1.0 - 0.01 * k as f64).find(|&frac| {
            let s = start(frac);
            let mut mid = s;
            p.step(&mut mid, &cmd, 5e-3);
            let mut end = mid;
            p.step(&mut end, &cmd, 5e-3);
            !c0.needs_fine(&p, &s) && !c0.needs_fine(&p, &mid) && c0.needs_fine(&p, &end)
        });
        let frac = crossing.expect("a start whose slip crosses s_fine in the second half");
        let mut s = start(frac);
        let mut c = c0.clone();
        let mut out = Vec::new();
        c.advance(&p, &mut s, &cmd, 1e-3, 10, &mut out);
        assert_eq!(
            (out.len(), out[0].units, c.rejected),
            (1, 1, 1),
            "start at {frac}·s_fine"
        );
    }

    /// Hard braking past s_fine, and ABS acting, take the fine step without a trial.
    #[test]
    fn near_the_peak_and_under_abs_the_fine_step_is_used() {
        let p = plant();
        let c0 = StepControl::new(&p, 1.0, 10);
        assert!(c0.fine_slip() > 0.0 && c0.fine_slip() <= 0.5 * p.abs.min_slip);
        let mut s = p.rolling_state(20.0, 0.8);
        s.omega_front = (1.0 - 2.0 * c0.fine_slip()) * 20.0 / p.tire_radius_m;
        let mut c = c0.clone();
        let mut out = Vec::new();
        c.advance(&p, &mut s, &ActuatorCommand::default(), 1e-3, 10, &mut out);
        assert_eq!((out.len(), out[0].units, c.plant_steps), (1, 1, 1));
        let mut s = p.rolling_state(20.0, 0.8);
        s.abs[1].active = true;
        let mut c = c0.clone();
        c.advance(&p, &mut s, &ActuatorCommand::default(), 1e-3, 10, &mut out);
        assert_eq!((out.len(), out[0].units), (1, 1));
        // One unit left: the fine step, whatever the state.
        let mut s = p.rolling_state(20.0, 0.8);
        let mut c = c0.clone();
        c.advance(&p, &mut s, &ActuatorCommand::default(), 1e-3, 1, &mut out);
        assert_eq!((out.len(), out[0].units), (1, 1));
    }
}
