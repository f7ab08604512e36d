//! Closed-loop simulation (SPEC §1): demand (drive cycle → driver, or a scripted hard stop)
//! → blending strategy → actuators → plant, with metrics at every plant step and a
//! decimated time series.

use crate::config::{Road, VehicleConfig};
use crate::cycle::Cycle;
use crate::drive_quality::{DriveQualityMeter, RoadLoad};
use crate::driver::{Driver, DriverGains};
use crate::error::{Error, Result};
use crate::fault::{Fault, FaultKind, Sensors};
use crate::metrics::{FaultReport, Metrics, StopMetrics, Summary};
use crate::plant::{ActuatorCommand, Plant, PlantState, MAX_PLANT_STEP_S, MIN_PLANT_STEP_S};
use crate::strategy::{SensorFrame, Strategy};
use crate::supervisor::Supervisor;
use crate::units::{mps_to_kmh, G};
use crate::vehicle_model::VehicleModel;
use serde::Serialize;

/// Step sizes, recording rate and initial conditions of a run.
#[derive(Debug, Clone, PartialEq)]
pub struct SimSettings {
    /// Plant integration step, s (default 1 ms; 0.01 ms to 10 ms accepted).
    pub plant_dt_s: f64,
    /// Control period Δt of driver and strategy, s (default 10 ms; a multiple of the plant step).
    pub control_dt_s: f64,
    /// Recording period of the time series, s (default 10 ms = 100 Hz; a multiple of the
    /// plant step). Memory grows with duration / this, never with the plant step.
    pub record_dt_s: f64,
    /// Initial state of charge, fraction.
    pub soc0: f64,
    /// Road surface.
    pub road: Road,
    /// Driver gains (cycle runs).
    pub driver: DriverGains,
    /// Keep the time series (off for benchmarks and sweeps that need only the summary).
    pub record: bool,
    /// Optional change of road during the run (a μ-jump).
    pub road_switch: Option<RoadSwitch>,
    /// Injected faults (issue 5), by onset time since the start of the run.
    pub faults: Vec<Fault>,
}

/// A road change once the car slows below a speed (e.g. dry → ice halfway through a stop).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RoadSwitch {
    /// Switch when v falls to or below this, m/s.
    pub below_speed_mps: f64,
    /// The new road.
    pub road: Road,
}

/// Rate at which the brake ECU withdraws regeneration while ABS is active, 1/s: the motor's
/// share ramps to zero in 0.1 s (about the hydraulic response) and friction takes it over.
const ABS_HANDOVER_OUT_PER_S: f64 = 10.0;
/// Rate at which regeneration comes back after ABS ends, 1/s.
const ABS_HANDOVER_IN_PER_S: f64 = 1.0;
/// Traction control: drive torque is cut linearly from this front slip ...
const TCS_SLIP_ON: f64 = 0.05;
/// ... to zero at this one (a production-like threshold; the driver model alone would spin the
/// driven wheels on snow and ice).
const TCS_SLIP_FULL: f64 = 0.15;
/// Rate at which the traction-control factor recovers, 1/s.
const TCS_RECOVERY_PER_S: f64 = 2.0;
/// Most samples a recorded run may hold (about 2.3 GB; 28 h at 100 Hz).
pub const MAX_RECORDED_SAMPLES: usize = 10_000_000;

impl Default for SimSettings {
    fn default() -> Self {
        Self {
            plant_dt_s: 1e-3,
            control_dt_s: 1e-2,
            record_dt_s: 1e-2,
            soc0: 0.8,
            road: Road::Dry,
            driver: DriverGains::default(),
            record: true,
            road_switch: None,
            faults: Vec::new(),
        }
    }
}

/// Number of whole `step`s in `period`, or an error naming `what`.
fn multiple(period: f64, step: f64, what: &str) -> Result<usize> {
    let n = (period / step).round();
    if n.is_nan() || n < 1.0 || (n * step - period).abs() > 1e-9 * period.max(1.0) {
        return Err(Error::Usage(format!(
            "{what} {period} s must be a whole multiple (≥ 1) of the plant step {step} s"
        )));
    }
    Ok(n as usize)
}

impl SimSettings {
    /// Checks ranges; returns (plant steps per control period, per record).
    pub fn validate(&self) -> Result<(usize, usize)> {
        let dt = self.plant_dt_s;
        if !(dt.is_finite() && (MIN_PLANT_STEP_S..=MAX_PLANT_STEP_S).contains(&dt)) {
            return Err(Error::Usage(format!(
                "plant step {dt} s outside [{MIN_PLANT_STEP_S}, {MAX_PLANT_STEP_S}] s"
            )));
        }
        if !(self.control_dt_s.is_finite() && self.control_dt_s > 0.0 && self.control_dt_s <= 0.1) {
            return Err(Error::Usage(format!(
                "control period {} s outside (0, 0.1] s",
                self.control_dt_s
            )));
        }
        if !(self.soc0.is_finite() && (0.0..=1.0).contains(&self.soc0)) {
            return Err(Error::Usage(format!("initial SOC {} outside [0, 1]", self.soc0)));
        }
        let per_control = multiple(self.control_dt_s, dt, "control period")?;
        let per_record = multiple(self.record_dt_s, dt, "recording period")?;
        Ok((per_control, per_record))
    }
}

/// Defines [`Sample`] and the field-wise map used to round it for CSV output.
macro_rules! sample {
    ($($(#[doc = $doc:expr])* $name:ident),* $(,)?) => {
        /// One recorded sample; every column's unit is in its name.
        #[derive(Debug, Clone, Copy, Serialize)]
        pub struct Sample {
            $($(#[doc = $doc])* pub $name: f64,)*
        }

        impl Sample {
            /// The sample with `f` applied to every field.
            pub fn map(&self, f: impl Fn(f64) -> f64) -> Sample {
                Sample { $($name: f(self.$name),)* }
            }
        }
    };
}

sample! {
    time_s,
    target_speed_kmh,
    speed_kmh,
    accel_mps2,
    position_m,
    omega_front_radps,
    omega_rear_radps,
    #[doc = "Front slip s₁ (SPEC §2), dimensionless."]
    slip_front,
    #[doc = "Rear slip s₂, dimensionless."]
    slip_rear,
    #[doc = "Total braking demand T_total at the wheels."]
    demand_nm,
    #[doc = "Motor torque command (after the ABS handover)."]
    motor_cmd_nm,
    motor_torque_nm,
    motor_wheel_torque_nm,
    #[doc = "Lower motor torque bound (envelope and battery) this step."]
    motor_torque_min_nm,
    #[doc = "Front friction command."]
    friction_front_cmd_nm,
    #[doc = "Front friction torque applied (after lag and ABS)."]
    friction_front_nm,
    friction_rear_nm,
    tire_force_front_n,
    tire_force_rear_n,
    normal_force_front_n,
    normal_force_rear_n,
    motor_speed_radps,
    #[doc = "Electrical power at the battery terminals (< 0 charging)."]
    electrical_power_kw,
    battery_current_a,
    battery_voltage_v,
    charge_limit_a,
    #[doc = "State of charge, fraction."]
    soc,
    #[doc = "1 while ABS modulates the front axle, else 0."]
    abs_front,
    #[doc = "1 while ABS modulates the rear axle, else 0."]
    abs_rear,
}

/// What a run produces.
#[derive(Debug, Clone)]
pub struct RunOutput {
    pub summary: Summary,
    /// Decimated time series (empty when `record` is off).
    pub series: Vec<Sample>,
}

impl RunOutput {
    /// Err(Physics) if the energy balance residual exceeds `tolerance` (a fraction).
    pub fn check_energy_balance(&self, tolerance: f64) -> Result<()> {
        let e = self.summary.energy_balance_rel_error;
        if e.is_nan() || e > tolerance {
            return Err(Error::Physics(format!(
                "energy audit residual {:.3} % of its largest term exceeds {:.1} %: energy appeared or vanished that no physical term accounts for (strategy {}, cycle {})",
                e * 100.0,
                tolerance * 100.0,
                self.summary.strategy,
                self.summary.cycle
            )));
        }
        Ok(())
    }
}

/// Where the braking demand comes from.
enum Demand<'a> {
    Cycle {
        cycle: &'a Cycle,
        driver: Driver,
        quality: &'a mut DriveQualityMeter,
    },
    Stop {
        v0: f64,
        /// Target deceleration z·g, m/s².
        decel: f64,
        ramp_s: f64,
        onset_s: f64,
        hold_force_n: f64,
        /// Whether the deceleration-holding test driver trims the demand (not the SPEC stop).
        hold_decel: bool,
        /// The test driver's integral of the deceleration error, m/s².
        integral: f64,
        /// Speed at the previous control period, m/s.
        last_v: f64,
    },
}

/// Hard-stop driver: proportional gain on the deceleration error, –.
const STOP_DRIVER_KP: f64 = 0.3;
/// Hard-stop driver: integral gain on the deceleration error, 1/s.
const STOP_DRIVER_KI: f64 = 3.0;

/// Runs `strategy` on `cycle` (SPEC §4 driver) with the car `cfg`.
pub fn run_cycle(
    cfg: &VehicleConfig,
    cycle: &Cycle,
    strategy: &mut dyn Strategy,
    settings: &SimSettings,
) -> Result<RunOutput> {
    let mut plant = Plant::new(cfg, settings.road)?;
    let t0 = cycle.time_s()[0];
    let mut state = plant.rolling_state(cycle.speed_at(t0), settings.soc0);
    state.time_s = t0;
    let t_end = *cycle.time_s().last().unwrap_or(&t0);
    let driver = Driver::new(&VehicleModel::of(&plant), settings.driver);
    let road = RoadLoad::from_plant(&plant);
    let mut quality = DriveQualityMeter::new(road);
    let mut out = simulate(
        &mut plant,
        state,
        t_end,
        Demand::Cycle {
            cycle,
            driver,
            quality: &mut quality,
        },
        strategy,
        settings,
    )?;
    out.summary.cycle = cycle.name().to_string();
    // Drive quality (SPEC §6, J2951) and the cycle's own braking demand.
    crate::drive_quality::fill_summary(&mut out.summary, &quality, &road, cycle);
    Ok(out)
}

/// Hard stop (paper §3.3, SPEC §7): steady at `from_kmh` for `onset_s`, then T_total ramps
/// linearly to z·m·g·R_t in `ramp_s` and holds, **open loop**, until standstill (or 60 s).
/// Brake onset is the instant the demand starts to rise (`onset_s` after the start); stopping
/// distance and time count from there.
///
/// With `hold_deceleration` a closed-loop *test driver* trims the demand after the ramp to
/// hold the deceleration z·g instead (PI on the deceleration error, at most +50 % / −30 % of
/// z·g). It is not the SPEC's stop: it hides what the brakes deliver (a strategy's motor
/// shortfall, the rotating inertia, a low-μ road), so it is never the default and every output
/// names it (`stop.demand` in `summary.json`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StopSpec {
    /// Start speed v₀, km/h.
    pub from_kmh: f64,
    /// Braking intensity z: the demand is z·m·g·R_t, N·m at the wheels.
    pub intensity: f64,
    /// Time for the demand to ramp from 0 to z·m·g·R_t, s.
    pub ramp_s: f64,
    /// Steady running before brake onset, s.
    pub onset_s: f64,
    /// Closed-loop deceleration-holding test driver instead of the open-loop demand.
    pub hold_deceleration: bool,
}

impl StopSpec {
    /// `stop.demand` in `summary.json`: how the demand was generated.
    pub fn demand_name(&self) -> &'static str {
        if self.hold_deceleration {
            "hold_deceleration_test_driver"
        } else {
            "open_loop"
        }
    }
}

impl Default for StopSpec {
    fn default() -> Self {
        Self {
            from_kmh: 100.0,
            intensity: 0.8,
            ramp_s: 0.3,
            onset_s: 0.5,
            hold_deceleration: false,
        }
    }
}

/// Runs a hard stop with `strategy`.
pub fn run_stop(
    cfg: &VehicleConfig,
    stop: &StopSpec,
    strategy: &mut dyn Strategy,
    settings: &SimSettings,
) -> Result<RunOutput> {
    if !(stop.from_kmh.is_finite() && stop.from_kmh > 0.0 && stop.from_kmh <= 300.0) {
        return Err(Error::Usage(format!(
            "start speed {} km/h outside (0, 300]",
            stop.from_kmh
        )));
    }
    if !(stop.intensity.is_finite() && stop.intensity > 0.0 && stop.intensity <= 1.5) {
        return Err(Error::Usage(format!("intensity {} outside (0, 1.5]", stop.intensity)));
    }
    let ramp_ok = stop.ramp_s.is_finite() && (0.0..=5.0).contains(&stop.ramp_s);
    if !(ramp_ok && stop.onset_s.is_finite() && stop.onset_s >= 0.0) {
        return Err(Error::Usage("ramp time must be in [0, 5] s and onset time >= 0".into()));
    }
    let mut plant = Plant::new(cfg, settings.road)?;
    let v0 = crate::units::kmh_to_mps(stop.from_kmh);
    let state = plant.rolling_state(v0, settings.soc0);
    let b = &plant.body;
    let hold = b.aero_force(v0) + b.rolling_force(v0) + b.grade_force();
    let demand = Demand::Stop {
        v0,
        decel: stop.intensity * G,
        ramp_s: stop.ramp_s,
        onset_s: stop.onset_s,
        hold_force_n: hold,
        hold_decel: stop.hold_deceleration,
        integral: 0.0,
        last_v: v0,
    };
    let mut out = simulate(&mut plant, state, stop.onset_s + 60.0, demand, strategy, settings)?;
    out.summary.cycle = format!("stop {} km/h z={}", stop.from_kmh, stop.intensity);
    if let Some(m) = out.summary.stop.as_mut() {
        m.from_kmh = stop.from_kmh;
        m.intensity = stop.intensity;
        m.demand = stop.demand_name().to_string();
    }
    Ok(out)
}

/// Tracks the hard-stop figures.
#[derive(Debug, Default)]
struct StopTracker {
    onset_pos: Option<(f64, f64)>,
    /// Positions where v crossed 0.8·v₀ and 0.1·v₀, m (interpolated within the step).
    at_08: Option<f64>,
    at_01: Option<f64>,
    stopped: Option<(f64, f64)>,
    /// (time, |T_m|) when the front slip first passed −s_max with regen on.
    slip_passed: Option<(f64, f64)>,
    withdrawn_at: Option<f64>,
    abs_active_s: f64,
}

fn simulate(
    plant: &mut Plant,
    mut state: PlantState,
    t_end: f64,
    mut demand: Demand,
    strategy: &mut dyn Strategy,
    settings: &SimSettings,
) -> Result<RunOutput> {
    let wall = std::time::Instant::now();
    let (per_control, per_record) = settings.validate()?;
    let dt = settings.plant_dt_s;
    let control_dt = dt * per_control as f64;
    let n_control = ((t_end - state.time_s) / control_dt).round().max(0.0) as usize;
    let mut series = Vec::new();
    if settings.record {
        // The series is reserved whole: refuse one that cannot fit rather than abort on it.
        let n_samples = n_control.saturating_mul(per_control) / per_record + 2;
        if n_samples > MAX_RECORDED_SAMPLES {
            return Err(Error::Usage(format!(
                "the run would record {n_samples} samples, more than {MAX_RECORDED_SAMPLES}: \
                 shorten the cycle or record at a lower rate (--record-hz)"
            )));
        }
        series.reserve(n_samples);
    }
    let mut metrics = Metrics::new(plant, &state);
    let mut tracker = StopTracker::default();
    let beta = plant.brake.front_share;
    let t_start = state.time_s;
    let mut step_count: usize = 0;
    let mut handover = 1.0_f64;
    let mut sensors = Sensors::new(&settings.faults);
    let mut supervisor = Supervisor::new(&VehicleModel::of(plant));
    let mut fault_reports: Vec<FaultReport> = settings.faults.iter().map(|f| FaultReport::new(*f)).collect();
    let mut fallbacks_seen = 0;
    let mut tcs = 1.0_f64;
    let mut road_switch = settings.road_switch;

    for k in 0..n_control {
        let t = t_start + k as f64 * control_dt;
        // Demand (SPEC §4): wheel force F > 0 traction, T_total ≥ 0 braking.
        // `onset`: braking has begun (for a stop, the instant its demand starts to rise).
        let (target, force, t_total, onset) = match &mut demand {
            Demand::Cycle { cycle, driver, quality } => {
                let d = driver.demand(cycle, t, state.v_mps, control_dt);
                quality.push(t, d.target_mps, state.v_mps);
                (d.target_mps, d.force_n, d.brake_torque_nm, d.brake_torque_nm > 0.0)
            }
            Demand::Stop {
                v0,
                decel,
                ramp_s,
                onset_s,
                hold_force_n,
                hold_decel,
                integral,
                last_v,
            } => {
                let since = t - t_start - *onset_s;
                let measured = (*last_v - state.v_mps) / control_dt;
                *last_v = state.v_mps;
                if since < 0.0 {
                    (*v0, *hold_force_n, 0.0, false)
                } else {
                    // SPEC §7: T_total ramps to z·m·g·R_t and holds, open loop. Only the
                    // optional test driver adds what the car lacks (PI on the deceleration
                    // error), as a driver holding a target deceleration would.
                    let ramp = if *ramp_s > 0.0 { (since / *ramp_s).min(1.0) } else { 1.0 };
                    let reference = ramp * *decel;
                    let error = reference - measured;
                    let trim = *hold_decel && ramp >= 1.0;
                    if trim && state.v_mps > 1.0 {
                        *integral =
                            (*integral + STOP_DRIVER_KI * error * control_dt).clamp(-0.3 * *decel, 0.5 * *decel);
                    }
                    let p = if trim { STOP_DRIVER_KP * error } else { 0.0 };
                    let t_total = (plant.body.mass_kg * plant.tire_radius_m * (reference + p + *integral)).max(0.0);
                    (0.0, -t_total / plant.tire_radius_m, t_total, true)
                }
            }
        };
        // Actuator faults and the ECU's compute overrun, in force from their onset.
        let run_t = t - t_start;
        let mut compute_budget_us = f64::INFINITY;
        for f in &settings.faults {
            if run_t >= f.at_s {
                match f.kind {
                    FaultKind::MotorUnavailable => plant.faults.motor_available = false,
                    FaultKind::MotorCapped { cap_nm } => plant.faults.motor_cap_nm = cap_nm,
                    FaultKind::ChargeRefused => plant.faults.charge_refused = true,
                    FaultKind::NmpcBudgetExhausted => compute_budget_us = 0.0,
                    _ => {}
                }
            }
        }
        let measured = sensors.measure(run_t, state.v_mps, state.omega_front, state.omega_rear);
        let input = SensorFrame {
            time_s: t,
            v_mps: measured.v_mps,
            omega_front: measured.omega_front,
            omega_rear: measured.omega_rear,
            compute_budget_us,
            ..plant.measure(&state, control_dt, t_total)
        };
        // The brake ECU checks the measurements; once a fault is latched the strategy is no
        // longer consulted and friction takes over (supervisor docs).
        supervisor.check(&input, state.abs[0].active || state.abs[1].active);
        let asked = if supervisor.degraded() {
            None
        } else {
            Some(strategy.command(&input))
        };
        if strategy.fallbacks() > fallbacks_seen {
            fallbacks_seen = strategy.fallbacks();
            supervisor.note(t, "controller fell back (solve failed or out of budget)");
        }
        let mut brake = supervisor.arbitrate(&input, asked);
        // The simulator never lets a broken command through: friction takes the demand.
        if !(brake.motor_torque_nm.is_finite() && brake.friction_front_nm.is_finite()) {
            brake.motor_torque_nm = 0.0;
            brake.friction_front_nm = beta * t_total;
        }
        // Brake-ECU arbitration: while ABS modulates an axle, regeneration hands over to
        // friction (ramp of ABS_HANDOVER_OUT_PER_S); the withdrawn wheel torque goes to the
        // friction brakes by β, as eq. 11 would place it.
        let abs_now = state.abs[0].active || state.abs[1].active;
        handover = if abs_now {
            (handover - ABS_HANDOVER_OUT_PER_S * control_dt).max(0.0)
        } else {
            (handover + ABS_HANDOVER_IN_PER_S * control_dt).min(1.0)
        };
        let asked = brake.motor_torque_nm.min(0.0);
        let motor_brake = asked * handover;
        let withdrawn = plant.motor_wheel_torque(motor_brake) - plant.motor_wheel_torque(asked);
        brake.friction_front_nm += beta * withdrawn.max(0.0);
        // Traction control on the driven (front) axle: cut at once, recover slowly.
        let s1 = crate::plant::tire::slip(state.omega_front, plant.tire_radius_m, state.v_mps);
        let tcs_target = ((TCS_SLIP_FULL - s1) / (TCS_SLIP_FULL - TCS_SLIP_ON)).clamp(0.0, 1.0);
        tcs = tcs_target.min(tcs + TCS_RECOVERY_PER_S * control_dt);
        let traction = if force > 0.0 {
            tcs * plant.motor_torque_for_wheel(force * plant.tire_radius_m)
        } else {
            0.0
        };
        let cmd = ActuatorCommand {
            motor_torque_nm: if t_total > 0.0 { motor_brake } else { traction },
            friction_front_nm: if t_total > 0.0 {
                brake.friction_front_nm.max(0.0)
            } else {
                0.0
            },
        };
        supervisor.expect(cmd.motor_torque_nm, &input);
        // A stop has no speed target to track: its tracking error is not counted.
        let speed_error = if matches!(demand, Demand::Cycle { .. }) {
            target - state.v_mps
        } else {
            0.0
        };
        metrics.control_period(speed_error, if t_total > 0.0 { motor_brake } else { 0.0 });
        let braking = t_total > 0.0;
        if onset && tracker.onset_pos.is_none() {
            tracker.onset_pos = Some((state.time_s, state.position_m));
        }

        for _ in 0..per_control {
            let kin_before = plant.kinetic_energy(&state);
            let v_before = state.v_mps;
            let x_before = state.position_m;
            let o = plant.step(&mut state, &cmd, dt);
            step_count += 1;
            // Time from the step counter: no drift from summing dt.
            state.time_s = t_start + step_count as f64 * dt;
            let kin_after = plant.kinetic_energy(&state);
            metrics.plant_step(&o, &state, kin_before, kin_after, braking, plant.slip_limit(), dt);
            if o.abs_active[0] || o.abs_active[1] {
                tracker.abs_active_s += dt;
            }
            // Shortfall while the car moves and the road is not the limit (ABS idle).
            if braking && t_total > 50.0 && state.v_mps > 1.0 && !(o.abs_active[0] || o.abs_active[1]) {
                let delivered = o.friction_front_nm + o.friction_rear_nm + (-o.motor_wheel_torque_nm).max(0.0);
                let since_start = state.time_s - t_start;
                for r in fault_reports.iter_mut().filter(|r| since_start >= r.fault.at_s) {
                    r.max_shortfall_nm = r.max_shortfall_nm.max(t_total - delivered);
                    if delivered < 0.95 * t_total {
                        r.shortfall_s += dt;
                        let after = since_start - r.fault.at_s;
                        if after <= 5.0 {
                            r.recovered_after_s = r.recovered_after_s.max(after);
                        }
                    }
                }
            }
            if state.v_mps > crate::plant::tire::SLIP_SPEED_FLOOR_MPS {
                if tracker.slip_passed.is_none() && o.slip[0] < -plant.slip_limit() {
                    tracker.slip_passed = Some((state.time_s, -o.motor_torque_nm));
                }
                if let (Some((t_a, m_a)), None) = (tracker.slip_passed, tracker.withdrawn_at) {
                    if -o.motor_torque_nm <= (0.05 * m_a).max(1.0) {
                        tracker.withdrawn_at = Some(state.time_s - t_a);
                    }
                }
            }
            if let Some(sw) = road_switch {
                if state.v_mps <= sw.below_speed_mps {
                    plant.set_road(sw.road);
                    road_switch = None;
                }
            }
            if let Demand::Stop { v0, .. } = demand {
                if tracker.onset_pos.is_some() {
                    // ECE R13-H crossings, interpolated linearly in v² within the step (exact
                    // for its constant deceleration: x − x₀ ∝ v₀² − v²).
                    let crossing = |vc: f64| {
                        let w = (v_before * v_before - vc * vc) / (v_before * v_before - state.v_mps * state.v_mps);
                        x_before + w.clamp(0.0, 1.0) * (state.position_m - x_before)
                    };
                    if tracker.at_08.is_none() && state.v_mps <= 0.8 * v0 && v_before > 0.8 * v0 {
                        tracker.at_08 = Some(crossing(0.8 * v0));
                    }
                    if tracker.at_01.is_none() && state.v_mps <= 0.1 * v0 && v_before > 0.1 * v0 {
                        tracker.at_01 = Some(crossing(0.1 * v0));
                    }
                    if tracker.stopped.is_none() && state.v_mps <= 0.0 && v_before > 0.0 {
                        tracker.stopped = Some((state.time_s, state.position_m));
                    }
                }
            }
            if settings.record && step_count.is_multiple_of(per_record) {
                series.push(Sample {
                    time_s: state.time_s,
                    target_speed_kmh: mps_to_kmh(target),
                    speed_kmh: mps_to_kmh(state.v_mps),
                    accel_mps2: o.accel_mps2,
                    position_m: state.position_m,
                    omega_front_radps: state.omega_front,
                    omega_rear_radps: state.omega_rear,
                    slip_front: o.slip[0],
                    slip_rear: o.slip[1],
                    demand_nm: t_total,
                    motor_cmd_nm: cmd.motor_torque_nm,
                    motor_torque_nm: o.motor_torque_nm,
                    motor_wheel_torque_nm: o.motor_wheel_torque_nm,
                    motor_torque_min_nm: o.motor_torque_min_nm,
                    friction_front_cmd_nm: cmd.friction_front_nm,
                    friction_front_nm: o.friction_front_nm,
                    friction_rear_nm: o.friction_rear_nm,
                    tire_force_front_n: o.tire_force_n[0],
                    tire_force_rear_n: o.tire_force_n[1],
                    normal_force_front_n: o.normal_force_n[0],
                    normal_force_rear_n: o.normal_force_n[1],
                    motor_speed_radps: o.motor_speed_radps,
                    electrical_power_kw: o.electrical_power_w / 1000.0,
                    battery_current_a: o.battery_current_a,
                    battery_voltage_v: o.battery_voltage_v,
                    charge_limit_a: o.charge_limit_a,
                    soc: state.soc,
                    abs_front: if o.abs_active[0] { 1.0 } else { 0.0 },
                    abs_rear: if o.abs_active[1] { 1.0 } else { 0.0 },
                });
            }
        }
        if matches!(demand, Demand::Stop { .. }) && tracker.stopped.is_some() {
            break;
        }
    }

    let mut summary = metrics.finish(plant, &state);
    summary.strategy = strategy.name().to_string();
    summary.road = match settings.road_switch {
        Some(sw) => format!("{}->{}", settings.road.name(), sw.road.name()),
        None => settings.road.name().to_string(),
    };
    summary.controller = strategy.stats();
    summary.timing.solve_time_us = strategy.solve_times();
    for r in &mut fault_reports {
        if let Some(d) = supervisor
            .detections
            .iter()
            .find(|d| d.at_s - t_start >= r.fault.at_s - 1e-9)
        {
            r.detected_at_s = Some(d.at_s - t_start);
            r.detection = Some(d.reason.clone());
        }
    }
    summary.faults = fault_reports;
    if let Demand::Stop { v0, .. } = demand {
        let (t_on, x_on) = tracker.onset_pos.unwrap_or((state.time_s, state.position_m));
        let (t_stop, x_stop) = tracker.stopped.unwrap_or((state.time_s, state.position_m));
        let mfdd = match (tracker.at_08, tracker.at_01) {
            (Some(x8), Some(x1)) if x1 > x8 => ((0.8 * v0).powi(2) - (0.1 * v0).powi(2)) / (2.0 * (x1 - x8)),
            _ => 0.0,
        };
        summary.stop = Some(StopMetrics {
            from_kmh: 0.0,
            intensity: 0.0,
            demand: String::new(),
            brake_onset_s: t_on - t_start,
            stopping_distance_m: x_stop - x_on,
            time_to_stop_s: t_stop - t_on,
            mfdd_mps2: mfdd,
            stopped: tracker.stopped.is_some(),
            // Never withdrawn: it lasted at least until the end of the run.
            regen_withdrawal_s: tracker
                .slip_passed
                .map(|(t_a, _)| tracker.withdrawn_at.unwrap_or(state.time_s - t_a)),
            abs_active_s: tracker.abs_active_s,
        });
    }
    summary.timing.wall_time_s = wall.elapsed().as_secs_f64();
    Ok(RunOutput { summary, series })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::strategy::StrategyKind;

    /// Accelerate to 60 km/h, cruise, brake to rest, with `series` (motor and friction both
    /// work), through the same closed loop as `run_cycle`, on a plant with a phantom.
    fn phantom_run(force_n: f64, torque_nm: f64) -> RunOutput {
        let cfg = VehicleConfig::default();
        let t: Vec<f64> = (0..=60).map(f64::from).collect();
        let v: Vec<f64> = t
            .iter()
            .map(|&t| {
                crate::units::kmh_to_mps(if t < 15.0 {
                    4.0 * t
                } else if t < 40.0 {
                    60.0
                } else {
                    (60.0 - 4.0 * (t - 40.0)).max(0.0)
                })
            })
            .collect();
        let cycle = Cycle::new("phantom", t, v).unwrap();
        let settings = SimSettings::default();
        let mut plant = Plant::new(&cfg, settings.road).unwrap();
        plant.phantom.force_n = force_n;
        plant.phantom.torque_nm = torque_nm;
        let mut strategy = StrategyKind::Series.build(&VehicleModel::of(&plant));
        let state = plant.rolling_state(0.0, settings.soc0);
        let driver = Driver::new(&VehicleModel::of(&plant), settings.driver);
        let mut quality = DriveQualityMeter::new(RoadLoad::from_plant(&plant));
        let demand = Demand::Cycle {
            cycle: &cycle,
            driver,
            quality: &mut quality,
        };
        simulate(&mut plant, state, 60.0, demand, strategy.as_mut(), &settings).unwrap()
    }

    /// Issue 8: a force or torque the bookkeeping does not know about must show in the audit.
    /// Without one the residual is the 1 ms scheme's discretisation error (≈ 1e-5); a 300 N
    /// phantom force on the body or a 20 N·m phantom torque on the front wheel (each about
    /// 15 % of the cruise's road load) breaks the 1 % check behind exit status 3.
    #[test]
    fn phantom_force_and_torque_fail_the_energy_audit() {
        let clean = phantom_run(0.0, 0.0);
        assert!(
            clean.summary.energy_balance_rel_error < 1e-4,
            "{}",
            clean.summary.energy_balance_rel_error
        );
        clean.check_energy_balance(0.01).unwrap();
        for (force, torque) in [(300.0, 0.0), (-300.0, 0.0), (0.0, 20.0), (0.0, -20.0)] {
            let out = phantom_run(force, torque);
            let e = out.summary.energy_balance_rel_error;
            assert!(e > 0.02, "phantom {force} N / {torque} N·m: audit error only {e}");
            assert!(out.check_energy_balance(0.01).is_err());
        }
        // The phantom's work is what the residual holds: 300 N over the distance driven.
        let pushed = phantom_run(300.0, 0.0).summary;
        let work_kj = 300.0 * pushed.distance_km;
        assert!(
            (pushed.energy_balance_residual_kj + work_kj).abs() < 0.02 * work_kj,
            "residual {} kJ vs phantom work {work_kj} kJ",
            pushed.energy_balance_residual_kj
        );
    }
}
