//! Closed-loop simulation (SPEC §1): demand (drive cycle → driver, or a scripted hard stop)
//! → blending strategy → actuators → plant, with metrics at every plant step and a
//! decimated time series.

use crate::config::{Road, VehicleConfig};
use crate::cycle::Cycle;
use crate::driver::{Driver, DriverGains};
use crate::error::{Error, Result};
use crate::metrics::{Metrics, StopMetrics, Summary};
use crate::plant::{ActuatorCommand, Plant, PlantState, MAX_PLANT_STEP_S, MIN_PLANT_STEP_S};
use crate::strategy::{Strategy, StrategyInput};
use crate::units::{mps_to_kmh, G};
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
}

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

/// One recorded sample; every column's unit is in its name.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct Sample {
    pub time_s: f64,
    pub target_speed_kmh: f64,
    pub speed_kmh: f64,
    pub accel_mps2: f64,
    pub position_m: f64,
    pub omega_front_radps: f64,
    pub omega_rear_radps: f64,
    pub slip_front: f64,
    pub slip_rear: f64,
    pub demand_nm: f64,
    pub motor_cmd_nm: f64,
    pub motor_torque_nm: f64,
    pub motor_wheel_torque_nm: f64,
    pub motor_torque_min_nm: f64,
    pub friction_front_cmd_nm: f64,
    pub friction_front_nm: f64,
    pub friction_rear_nm: f64,
    pub tire_force_front_n: f64,
    pub tire_force_rear_n: f64,
    pub normal_force_front_n: f64,
    pub normal_force_rear_n: f64,
    pub motor_speed_radps: f64,
    pub electrical_power_kw: f64,
    pub battery_current_a: f64,
    pub battery_voltage_v: f64,
    pub charge_limit_a: f64,
    pub soc: f64,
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
                "energy balance error {:.3} % exceeds {:.1} %: the physics is broken (strategy {}, cycle {})",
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
    },
    Stop {
        v0: f64,
        torque_nm: f64,
        ramp_s: f64,
        onset_s: f64,
        hold_force_n: f64,
    },
}

/// Runs `strategy` on `cycle` (SPEC §4 driver) with the car `cfg`.
pub fn run_cycle(
    cfg: &VehicleConfig,
    cycle: &Cycle,
    strategy: &mut dyn Strategy,
    settings: &SimSettings,
) -> Result<RunOutput> {
    let plant = Plant::new(cfg, settings.road)?;
    let t0 = cycle.time_s()[0];
    let mut state = plant.rolling_state(cycle.speed_at(t0), settings.soc0);
    state.time_s = t0;
    let t_end = *cycle.time_s().last().unwrap_or(&t0);
    let driver = Driver::new(&plant, settings.driver);
    let mut out = simulate(
        &plant,
        state,
        t_end,
        Demand::Cycle { cycle, driver },
        strategy,
        settings,
    )?;
    out.summary.cycle = cycle.name().to_string();
    Ok(out)
}

/// Hard stop (paper §3.3): steady at `from_kmh` for `onset_s`, then T_total ramps to
/// z·m·g·R_t in `ramp_s` and holds until standstill (or 60 s).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StopSpec {
    pub from_kmh: f64,
    pub intensity: f64,
    pub ramp_s: f64,
    /// Steady running before brake onset, s.
    pub onset_s: f64,
}

impl Default for StopSpec {
    fn default() -> Self {
        Self {
            from_kmh: 100.0,
            intensity: 0.8,
            ramp_s: 0.3,
            onset_s: 0.5,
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
    let plant = Plant::new(cfg, settings.road)?;
    let v0 = crate::units::kmh_to_mps(stop.from_kmh);
    let state = plant.rolling_state(v0, settings.soc0);
    let b = &plant.body;
    let hold = b.aero_force(v0) + b.rolling_force(v0) + b.grade_force();
    let demand = Demand::Stop {
        v0,
        torque_nm: stop.intensity * b.mass_kg * G * plant.tire_radius_m,
        ramp_s: stop.ramp_s,
        onset_s: stop.onset_s,
        hold_force_n: hold,
    };
    let mut out = simulate(&plant, state, stop.onset_s + 60.0, demand, strategy, settings)?;
    out.summary.cycle = format!("stop {} km/h z={}", stop.from_kmh, stop.intensity);
    if let Some(m) = out.summary.stop.as_mut() {
        m.from_kmh = stop.from_kmh;
        m.intensity = stop.intensity;
    }
    Ok(out)
}

/// Tracks the hard-stop figures.
#[derive(Debug, Default)]
struct StopTracker {
    onset_pos: Option<(f64, f64)>,
    at_08: Option<(f64, f64)>,
    at_01: Option<(f64, f64)>,
    stopped: Option<(f64, f64)>,
}

fn simulate(
    plant: &Plant,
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
        series.reserve(n_control * per_control / per_record + 2);
    }
    let mut metrics = Metrics::new(plant, &state);
    let mut tracker = StopTracker::default();
    let beta = plant.brake.front_share;
    let t_start = state.time_s;
    let mut step_count: usize = 0;

    for k in 0..n_control {
        let t = t_start + k as f64 * control_dt;
        // Demand (SPEC §4): wheel force F > 0 traction, T_total ≥ 0 braking.
        let (target, force, t_total) = match &mut demand {
            Demand::Cycle { cycle, driver } => {
                let d = driver.demand(cycle, t, state.v_mps, control_dt);
                (d.target_mps, d.force_n, d.brake_torque_nm)
            }
            Demand::Stop {
                v0,
                torque_nm,
                ramp_s,
                onset_s,
                hold_force_n,
            } => {
                let since = t - t_start - *onset_s;
                if since < 0.0 {
                    (*v0, *hold_force_n, 0.0)
                } else {
                    let ramp = if *ramp_s > 0.0 { (since / *ramp_s).min(1.0) } else { 1.0 };
                    (0.0, -ramp * *torque_nm / plant.tire_radius_m, ramp * *torque_nm)
                }
            }
        };
        let input = StrategyInput {
            time_s: t,
            dt_s: control_dt,
            v_mps: state.v_mps,
            omega_front: state.omega_front,
            omega_rear: state.omega_rear,
            soc: state.soc,
            charge_current_limit_a: plant.battery.max_charge_current(state.soc),
            charge_power_limit_w: plant.battery.max_charge_power(state.soc),
            battery_ocv_v: plant.battery.ocv(state.soc),
            motor_torque_nm: state.motor_torque_nm,
            slip_limit: plant.slip_limit(),
            demand_nm: t_total,
        };
        let mut brake = strategy.command(&input);
        // The simulator never lets a broken command through: friction takes the demand.
        if !(brake.motor_torque_nm.is_finite() && brake.friction_front_nm.is_finite()) {
            brake.motor_torque_nm = 0.0;
            brake.friction_front_nm = beta * t_total;
        }
        let motor_brake = brake.motor_torque_nm.min(0.0);
        let traction = if force > 0.0 {
            plant.motor_torque_for_wheel(force * plant.tire_radius_m)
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
        metrics.control_period(target - state.v_mps, if t_total > 0.0 { motor_brake } else { 0.0 });
        let braking = t_total > 0.0;
        if braking && tracker.onset_pos.is_none() {
            tracker.onset_pos = Some((state.time_s, state.position_m));
        }

        for _ in 0..per_control {
            let kin_before = plant.kinetic_energy(&state);
            let v_before = state.v_mps;
            let o = plant.step(&mut state, &cmd, dt);
            step_count += 1;
            // Time from the step counter: no drift from summing dt.
            state.time_s = t_start + step_count as f64 * dt;
            let kin_after = plant.kinetic_energy(&state);
            metrics.plant_step(&o, &state, kin_before, kin_after, braking, dt);
            if let Demand::Stop { v0, .. } = demand {
                if tracker.onset_pos.is_some() {
                    if tracker.at_08.is_none() && state.v_mps <= 0.8 * v0 {
                        tracker.at_08 = Some((state.time_s, state.position_m));
                    }
                    if tracker.at_01.is_none() && state.v_mps <= 0.1 * v0 {
                        tracker.at_01 = Some((state.time_s, state.position_m));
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
                });
            }
        }
        if matches!(demand, Demand::Stop { .. }) && tracker.stopped.is_some() {
            break;
        }
    }

    let mut summary = metrics.finish(plant, &state);
    summary.strategy = strategy.name().to_string();
    summary.road = settings.road.name().to_string();
    summary.controller = strategy.stats();
    if let Demand::Stop { v0, .. } = demand {
        let (t_on, x_on) = tracker.onset_pos.unwrap_or((state.time_s, state.position_m));
        let (t_stop, x_stop) = tracker.stopped.unwrap_or((state.time_s, state.position_m));
        let mfdd = match (tracker.at_08, tracker.at_01) {
            (Some((_, x8)), Some((_, x1))) if x1 > x8 => ((0.8 * v0).powi(2) - (0.1 * v0).powi(2)) / (2.0 * (x1 - x8)),
            _ => 0.0,
        };
        summary.stop = Some(StopMetrics {
            from_kmh: 0.0,
            intensity: 0.0,
            stopping_distance_m: x_stop - x_on,
            time_to_stop_s: t_stop - t_on,
            mfdd_mps2: mfdd,
            stopped: tracker.stopped.is_some(),
        });
    }
    summary.wall_time_s = wall.elapsed().as_secs_f64();
    Ok(RunOutput { summary, series })
}
