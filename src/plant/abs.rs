//! Anti-lock braking in the hydraulic brake system: a production-like ABS on slip and wheel
//! deceleration thresholds, per axle (pressure release / hold / re-apply).
//!
//! The ABS is a sampled controller, as a brake ECU is: every `abs_period_s` (1 ms by default;
//! every plant step when the step is longer) it samples the wheel's slip velocity
//! u = R·ω − v (negative in braking) and chooses the valve phase; between samples the phase
//! holds and the pressure cap moves at its rate with every plant step (the valves are open
//! for the whole period). So the controller a run simulates does not change with the plant
//! step, and a finer step only integrates the same ABS more accurately.
//! Past the μ-slip peak a braked wheel is unstable: u falls away fast, so its rate u̇ is the
//! peak detector that works on every road without knowing μ. Per axle:
//! - **release** (pressure cap falls at `abs_release_rate_nmps`) once u̇ < −`abs_wheel_decel_mps2`
//!   while the slip magnitude exceeds `abs_min_slip`, or once the slip magnitude exceeds
//!   `abs_release_slip` (a hard limit); it keeps releasing until the wheel spins back up
//!   (u̇ > 0) below that hard limit;
//! - **hold** while the wheel still spins up fast (u̇ > `abs_wheel_decel_mps2`);
//! - **re-apply** otherwise, slowly (`abs_reapply_rate_nmps`), which walks the slip back up the
//!   stable side of the curve until the next peak detection: the cycle hunts around the peak.
//!
//! ABS engages on an axle at its first release (the cap starts at the torque then applied) and
//! disengages once the cap is back above the driver's hydraulic torque, or below
//! `abs_min_speed_mps`. The reference speed is the vehicle speed an estimator would provide.
//! Rates are for the front axle; the rear's scale with the proportioning (1 − β)/β. The torque
//! applied to an axle over a plant step is min(hydraulic, the cap's mean over the step).

use crate::config::Brakes;

/// ABS state of one axle.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct AbsAxle {
    /// Whether ABS is modulating this axle.
    pub active: bool,
    /// Whether it is in the pressure-release phase.
    pub releasing: bool,
    /// Torque cap while active, N·m.
    pub cap_nm: f64,
    /// Whether it is re-applying (the cap rising); neither this nor `releasing`: holding.
    pub reapplying: bool,
    /// Slip velocity R·ω − v at the previous sample, m/s (for u̇).
    pub last_slip_velocity: Option<f64>,
    /// Time since the previous sample, s: u̇ is the change of u over it (the adaptive plant
    /// step changes the step length; 0 before the first sample).
    pub since_sample_s: f64,
}

/// ABS thresholds and rates (from [`Brakes`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Abs {
    /// ABS on; off, the hydraulic torque passes unchanged.
    pub enabled: bool,
    /// Slip magnitude below which wheel deceleration triggers no release, dimensionless.
    pub min_slip: f64,
    /// Slip magnitude above which ABS always releases (hard limit), dimensionless.
    pub release_slip: f64,
    /// Threshold on the slip-velocity rate u̇ = d(R·ω − v)/dt, m/s²: release below −this (the
    /// μ peak passed), hold above +this (the wheel spinning back up).
    pub wheel_decel_mps2: f64,
    /// Rate at which the torque cap falls while releasing, front axle, N·m/s.
    pub release_rate_nmps: f64,
    /// Rate at which the torque cap rises while re-applying, front axle, N·m/s.
    pub reapply_rate_nmps: f64,
    /// Vehicle speed below which ABS is off, m/s.
    pub min_speed_mps: f64,
    /// Rate scale of each axle: 1 front, (1 − β)/β rear.
    pub axle_scale: [f64; 2],
    /// Sampling period of the controller, s: it samples at the first plant step that starts
    /// at least this long after the previous sample.
    pub period_s: f64,
}

impl Abs {
    /// From the validated config; the rear axle's rate scale is (1 − β)/β.
    pub fn new(b: &Brakes) -> Self {
        Self {
            enabled: b.abs_enabled,
            min_slip: b.abs_min_slip,
            release_slip: b.abs_release_slip,
            wheel_decel_mps2: b.abs_wheel_decel_mps2,
            release_rate_nmps: b.abs_release_rate_nmps,
            reapply_rate_nmps: b.abs_reapply_rate_nmps,
            min_speed_mps: b.abs_min_speed_mps,
            axle_scale: [1.0, (1.0 - b.front_share) / b.front_share],
            period_s: b.abs_period_s,
        }
    }

    /// Advances axle `i`'s state by the plant step `dt` for slip `slip` and slip velocity
    /// `slip_velocity` (R·ω − v, m/s) at vehicle speed `v` with hydraulic torque `hydraulic_nm`
    /// available; returns the torque applied to the axle over the step, N·m. The phase is
    /// chosen only when a sample is due (module docs); the cap moves every step.
    #[allow(clippy::too_many_arguments)]
    pub fn step(
        &self,
        axle: &mut AbsAxle,
        i: usize,
        slip: f64,
        slip_velocity: f64,
        v: f64,
        hydraulic_nm: f64,
        dt: f64,
    ) -> f64 {
        // 1e-9 relative: ten 0.1 ms steps sum to a hair under 1 ms in floating point.
        let due = axle.last_slip_velocity.is_none() || axle.since_sample_s >= self.period_s * (1.0 - 1e-9);
        if due {
            let since = if axle.since_sample_s > 0.0 {
                axle.since_sample_s
            } else {
                dt
            };
            let rate = axle.last_slip_velocity.map_or(0.0, |u0| (slip_velocity - u0) / since);
            axle.last_slip_velocity = Some(slip_velocity);
            axle.since_sample_s = 0.0;
            self.choose_phase(axle, -slip, rate, v, hydraulic_nm);
        }
        axle.since_sample_s += dt;
        if !axle.active {
            return hydraulic_nm;
        }
        let k = self.axle_scale[i];
        let before = axle.cap_nm;
        if axle.releasing {
            axle.cap_nm = (axle.cap_nm - k * self.release_rate_nmps * dt).max(0.0);
        } else if axle.reapplying {
            axle.cap_nm += k * self.reapply_rate_nmps * dt;
        }
        // The cap never runs ahead of what the driver's pressure gives.
        if axle.cap_nm >= hydraulic_nm {
            axle.active = false;
            axle.releasing = false;
            axle.reapplying = false;
            return hydraulic_nm;
        }
        // The cap ramps linearly through the step, so the step's torque is its mean: the
        // end value would run half a step ahead of the valves (a first-order error, 2 % of
        // the ice stop's distance at 1 ms).
        (0.5 * (before + axle.cap_nm)).min(hydraulic_nm)
    }

    /// The sample's decision for slip magnitude `depth` and slip-velocity rate `rate` (m/s²):
    /// engage (the cap starts at the hydraulic torque), release, hold or re-apply.
    fn choose_phase(&self, axle: &mut AbsAxle, depth: f64, rate: f64, v: f64, hydraulic_nm: f64) {
        if !self.enabled || v < self.min_speed_mps {
            axle.active = false;
            axle.releasing = false;
            axle.reapplying = false;
            return;
        }
        let peak_passed = (depth > self.min_slip && rate < -self.wheel_decel_mps2) || depth > self.release_slip;
        if !axle.active {
            if !peak_passed {
                return;
            }
            axle.active = true;
            axle.cap_nm = hydraulic_nm;
        }
        if axle.releasing {
            if rate > 0.0 && depth < self.release_slip {
                axle.releasing = false;
            }
        } else if peak_passed {
            axle.releasing = true;
        }
        axle.reapplying = !axle.releasing && rate <= self.wheel_decel_mps2;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn abs() -> Abs {
        Abs::new(&Brakes::default())
    }

    /// The release ends only once the wheel spins back up (u̇ > 0): a wheel whose slip velocity
    /// has stopped changing (u̇ = 0 exactly, e.g. held) stays released.
    #[test]
    fn a_wheel_not_yet_spinning_up_stays_released() {
        let a = abs();
        let mut ax = AbsAxle {
            active: true,
            releasing: true,
            cap_nm: 500.0,
            reapplying: false,
            last_slip_velocity: Some(-2.0),
            since_sample_s: 1e-3,
        };
        let depth = 0.5 * (a.min_slip + a.release_slip);
        a.step(&mut ax, 0, -depth, -2.0, 20.0, 1500.0, 1e-3);
        assert!(ax.releasing, "u̇ = 0: still releasing");
        a.step(&mut ax, 0, -depth, -1.9, 20.0, 1500.0, 1e-3);
        assert!(!ax.releasing, "u̇ > 0 below the release slip: re-apply");
    }

    /// u̇ is the change of u over the previous step's length, which the adaptive plant step
    /// varies: past min_slip, u falls at half the release threshold over a 5 ms step and the
    /// next step is 1 ms long (over 1 ms the same fall would read as 2.5 times the threshold).
    #[test]
    fn the_slip_velocity_rate_is_over_the_previous_steps_length() {
        let a = abs();
        let depth = 0.5 * (a.min_slip + a.release_slip);
        let fall = 0.5 * a.wheel_decel_mps2 * 5e-3;
        let mut ax = AbsAxle::default();
        assert_eq!(a.step(&mut ax, 0, -depth, -2.0, 20.0, 1500.0, 5e-3), 1500.0);
        assert_eq!(a.step(&mut ax, 0, -depth, -2.0 - fall, 20.0, 1500.0, 1e-3), 1500.0);
        assert!(!ax.active, "no peak passed");
        // Twice the threshold over the next 1 ms: released.
        let u = -2.0 - fall - 2.0 * a.wheel_decel_mps2 * 1e-3;
        a.step(&mut ax, 0, -depth, u, 20.0, 1500.0, 1e-3);
        assert!(ax.active && ax.releasing);
    }

    #[test]
    fn releases_on_fast_wheel_deceleration_then_reapplies_slowly() {
        let a = abs();
        let mut ax = AbsAxle::default();
        let dt = 1e-3;
        // Settled mild slip: untouched.
        assert_eq!(a.step(&mut ax, 0, -0.05, -1.0, 20.0, 3000.0, dt), 3000.0);
        assert_eq!(a.step(&mut ax, 0, -0.05, -1.0, 20.0, 3000.0, dt), 3000.0);
        assert!(!ax.active);
        // Slip velocity falls by 0.05 m/s in 1 ms (−50 m/s²) at 8 % slip: the peak is passed.
        let t = a.step(&mut ax, 0, -0.08, -1.05, 20.0, 3000.0, dt);
        assert!(ax.active && ax.releasing);
        // The step's torque is the mean of the cap ramping down from the hydraulic torque.
        let drop = a.release_rate_nmps * dt;
        assert!((t - (3000.0 - 0.5 * drop)).abs() < 1e-9);
        assert!((ax.cap_nm - (3000.0 - drop)).abs() < 1e-9);
        // Still falling: keeps releasing.
        let t2 = a.step(&mut ax, 0, -0.10, -1.06, 20.0, 3000.0, dt);
        assert!((t2 - (3000.0 - 1.5 * drop)).abs() < 1e-9);
        // Spinning back up fast: release ends, hold while u̇ > threshold.
        let t3 = a.step(&mut ax, 0, -0.09, -1.00, 20.0, 3000.0, dt);
        assert!(!ax.releasing && !ax.reapplying);
        assert!((t3 - (3000.0 - 2.0 * drop)).abs() < 1e-9);
        // Spin-up over: slow re-apply.
        let t4 = a.step(&mut ax, 0, -0.06, -1.00, 20.0, 3000.0, dt);
        assert!(ax.reapplying);
        assert!((t4 - (t3 + 0.5 * a.reapply_rate_nmps * dt)).abs() < 1e-9);
        // Rear axle rates scale with (1 − β)/β.
        let mut rear = AbsAxle::default();
        let tr = a.step(&mut rear, 1, -0.6, -12.0, 20.0, 1000.0, dt);
        assert!((1000.0 - tr - 0.5 * a.release_rate_nmps * dt * 0.3 / 0.7).abs() < 1e-9);
    }

    #[test]
    fn hard_slip_limit_releases_and_disengages_when_the_driver_asks_less() {
        let a = abs();
        let mut ax = AbsAxle::default();
        a.step(&mut ax, 0, -0.6, -12.0, 20.0, 3000.0, 1e-3);
        a.step(&mut ax, 0, -0.6, -12.0, 20.0, 3000.0, 1e-3);
        assert!(ax.active && ax.releasing);
        assert_eq!(a.step(&mut ax, 0, -0.01, -0.2, 20.0, 100.0, 1e-3), 100.0);
        assert!(!ax.active);
        a.step(&mut ax, 0, -0.6, -12.0, 20.0, 3000.0, 1e-3);
        assert_eq!(a.step(&mut ax, 0, -0.6, -12.0, 0.2, 3000.0, 1e-3), 3000.0);
        assert!(!ax.active);
        let off = Abs {
            enabled: false,
            ..abs()
        };
        assert_eq!(off.step(&mut ax, 0, -0.9, -18.0, 20.0, 3000.0, 1e-3), 3000.0);
    }

    /// The controller samples every `period_s` whatever the plant step: fed the same wheel
    /// signal, an ABS stepped at 0.1 ms chooses the same phases as one stepped at 1 ms, ends
    /// each millisecond with the same cap (its cap moves in ten small steps instead of one),
    /// and applies the same mean torque over it (the ten steps' torques average to the one
    /// step's). An ABS that decided at every 0.1 ms step would release up to 0.9 ms earlier;
    /// one that applied the step's end cap would lead the fine one by half a step.
    #[test]
    fn the_phase_is_chosen_at_the_controller_period_whatever_the_plant_step() {
        let a = abs();
        assert_eq!(a.period_s, 1e-3);
        // A wheel at 8 % slip that runs away (u̇ = −40 m/s²) from 3.35 ms to 6.35 ms, then
        // spins back up (+30 m/s²) until 12 ms and settles: the peak is passed between samples.
        let u = |t: f64| {
            let run = (t.min(6.35e-3) - 3.35e-3).max(0.0);
            let back = (t.min(12e-3) - 6.35e-3).max(0.0);
            -1.0 - 40.0 * run + 30.0 * back
        };
        let slip = |t: f64| -0.08 + u(t) * 1e-3;
        let (mut coarse, mut fine) = (AbsAxle::default(), AbsAxle::default());
        let mut released_at = [None, None];
        for ms in 0..25 {
            let t0 = ms as f64 * 1e-3;
            let tc = a.step(&mut coarse, 0, slip(t0), u(t0), 20.0, 3000.0, 1e-3);
            let mut tf = 0.0;
            for k in 0..10 {
                let t = t0 + k as f64 * 1e-4;
                tf += 0.1 * a.step(&mut fine, 0, slip(t), u(t), 20.0, 3000.0, 1e-4);
                if fine.releasing && released_at[1].is_none() {
                    released_at[1] = Some(t);
                }
            }
            if coarse.releasing && released_at[0].is_none() {
                released_at[0] = Some(t0);
            }
            assert_eq!(
                (coarse.active, coarse.releasing, coarse.reapplying),
                (fine.active, fine.releasing, fine.reapplying),
                "{ms} ms"
            );
            assert!(
                (tc - tf).abs() < 1e-6,
                "{ms} ms: mean torque {tc} at 1 ms steps, {tf} at 0.1 ms"
            );
            assert!((coarse.cap_nm - fine.cap_nm).abs() < 1e-6, "{ms} ms: cap");
        }
        // It released (at the first sample after the peak) and re-applied within the window.
        assert_eq!(released_at[0], Some(4e-3));
        assert!((released_at[1].unwrap() - 4e-3).abs() < 1e-12);
        assert!(coarse.active && coarse.reapplying && coarse.cap_nm < 3000.0);
    }
}
