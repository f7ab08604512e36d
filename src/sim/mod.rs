//! Closed-loop simulation (SPEC §1). One control period:
//!
//! ```text
//!  DemandSource ──T_total, F──▶ SensorFrame ──▶ BrakeEcu (supervisor, Strategy, ABS
//!  (driver/stop)                 ▲   (sensors,     handover, TCS) ──ActuatorCommand──▶ Plant
//!       ▲                        │    faults)                                          │
//!       └──── measured v ────────┴──────────────── plant steps (Δt/h of them) ◀────────┘
//!                                                    │ StepOutputs
//!                                                    ▼
//!                                 Metrics, StopTracker, FaultTracker, time series
//! ```
//!
//! [`ClosedLoop`] holds the plant (the truth), the ECU's [`VehicleModel`] and the settings and
//! runs any [`DemandSource`]; [`run_cycle`] and [`run_stop`] are the two usual runs.

pub mod demand;
pub mod record;
pub mod step_control;

pub use crate::settings::{RoadSwitch, SimSettings, StopSpec, MAX_RECORDED_SAMPLES};

use crate::braking_quality::BrakingQualityTracker;
use crate::config::VehicleConfig;
use crate::cycle::Cycle;
use crate::ecu::BrakeEcu;
use crate::error::{Error, Result};
use crate::fault::{Fault, FaultKind, Sensors};
use crate::metrics::{Metrics, RunContext, Summary, Timing};
use crate::plant::Plant;
use crate::provenance::Provenance;
use crate::strategy::{SensorFrame, Strategy};
use crate::vehicle_model::VehicleModel;
use demand::{CycleDriver, DemandSource, ScriptedStop};
use record::{FaultTracker, StopTracker};
pub use record::{Sample, SAMPLE_FIELDS};
pub use step_control::{StepControl, Substep};

/// What a run produces.
#[derive(Debug, Clone)]
pub struct RunOutput {
    /// Every figure of the run (`summary.json`).
    pub summary: Summary,
    /// The time series at the recording period (empty when `record` is off); with a
    /// [`SampleSink`] at most [`KEPT_SAMPLES_WITH_SINK`] of it, thinned evenly.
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

/// Where a run's samples go as they are recorded (e.g. straight into a CSV file), so that a
/// long run does not hold its whole time series in memory.
pub trait SampleSink: Send {
    /// One recorded sample.
    fn push(&mut self, sample: &Sample) -> Result<()>;
    /// The run is complete (called once, after its last sample; not called if it failed).
    fn finish(&mut self) -> Result<()>;
}

/// How many samples a run with a [`SampleSink`] keeps in memory ([`RunOutput::series`], for
/// figures): beyond it the kept copy is thinned to every 2nd, 4th, ... sample (the sink gets
/// every one). 50 000 samples are 14 MB; a figure is a few thousand pixels wide, and a WLTC
/// run at 100 Hz keeps every 4th sample (25 Hz).
pub const KEPT_SAMPLES_WITH_SINK: usize = 50_000;

/// The closed loop: the simulated car (plant), the brake ECU's model of it and the settings.
///
/// ```
/// use brakeblend::config::VehicleConfig;
/// use brakeblend::cycle::Cycle;
/// use brakeblend::sim::{ClosedLoop, SimSettings};
/// use brakeblend::strategy::StrategyKind;
///
/// let car = VehicleConfig::default();
/// let settings = SimSettings { record: false, ..SimSettings::default() };
/// let cycle = Cycle::new("brake", vec![0.0, 5.0, 10.0], vec![15.0, 15.0, 0.0]).unwrap();
/// let run = ClosedLoop::new(&car, &settings).unwrap();
/// let mut series = StrategyKind::Series.build(run.ecu_model());
/// let out = run.run_cycle(&cycle, series.as_mut()).unwrap();
/// assert!(out.summary.recovery_rate > 0.5);
/// ```
pub struct ClosedLoop {
    plant: Plant,
    ecu_model: VehicleModel,
    settings: SimSettings,
    scenario: Option<String>,
    sink: Option<Box<dyn SampleSink>>,
}

impl ClosedLoop {
    /// The car `car` (validated) with `settings` (validated); the brake ECU is calibrated
    /// with the car's nominal model on the settings' road.
    pub fn new(car: &VehicleConfig, settings: &SimSettings) -> Result<Self> {
        settings.validate()?;
        let plant = Plant::new(car, settings.road)?;
        let ecu_model = VehicleModel::of(&plant);
        Ok(Self {
            plant,
            ecu_model,
            settings: settings.clone(),
            scenario: None,
            sink: None,
        })
    }

    /// Sends every recorded sample to `sink` as the run goes; the run's own
    /// [`RunOutput::series`] then keeps at most [`KEPT_SAMPLES_WITH_SINK`] of them (thinned
    /// evenly), so its memory does not grow with the run's duration.
    pub fn with_sink(mut self, sink: Box<dyn SampleSink>) -> Self {
        self.sink = Some(sink);
        self
    }

    /// Calibrates the brake ECU (its supervisor) with `model` instead of the nominal one; build
    /// the strategy from the same model for a model-mismatch study. The provenance records
    /// whether it matches the car.
    pub fn with_ecu_model(mut self, model: VehicleModel) -> Self {
        self.ecu_model = model;
        self
    }

    /// Names the scenario the run belongs to (`summary.json` `scenario`).
    pub fn with_scenario(mut self, name: &str) -> Self {
        self.scenario = Some(name.to_string());
        self
    }

    /// The ECU's model: the one to build the strategy from.
    pub fn ecu_model(&self) -> &VehicleModel {
        &self.ecu_model
    }

    /// The simulated car.
    pub fn plant(&self) -> &Plant {
        &self.plant
    }

    /// The simulated car, to change before the run (e.g. a test's phantom force).
    pub fn plant_mut(&mut self) -> &mut Plant {
        &mut self.plant
    }

    /// Runs `strategy` on `cycle`, followed by the SPEC §4 driver from the cycle's first speed.
    pub fn run_cycle(self, cycle: &Cycle, strategy: &mut dyn Strategy) -> Result<RunOutput> {
        self.check_within_top_speed(cycle.max_speed_mps(), &format!("cycle {}", cycle.name()))?;
        let t0 = cycle.time_s()[0];
        let t_end = *cycle.time_s().last().unwrap_or(&t0);
        let mut driver = CycleDriver::new(cycle, &self.plant, self.settings.driver);
        let label = Label {
            cycle: cycle.name().to_string(),
            stop: None,
        };
        let v0 = cycle.speed_at(t0);
        Ok(self.simulate(v0, t0, t_end, &mut driver, strategy, label)?.0)
    }

    /// Runs the hard stop `stop` with `strategy` (see [`StopSpec`]).
    pub fn run_stop(self, stop: &StopSpec, strategy: &mut dyn Strategy) -> Result<RunOutput> {
        stop.validate()?;
        let v0 = crate::units::kmh_to_mps(stop.from_kmh);
        self.check_within_top_speed(v0, "the stop's start speed (--from-kmh)")?;
        let mut demand = ScriptedStop::new(stop, &self.plant, 0.0);
        let label = Label {
            cycle: format!("stop {} km/h z={}", stop.from_kmh, stop.intensity),
            stop: Some(*stop),
        };
        let (out, _) = self.simulate(v0, 0.0, stop.onset_s + STOP_TIME_LIMIT_S, &mut demand, strategy, label)?;
        Ok(out)
    }

    /// Runs `strategy` against any demand source from a free-rolling start at `v0_mps`, clock
    /// from `t0_s` to `t_end_s`. The summary names the run `name`.
    pub fn run(
        self,
        name: &str,
        v0_mps: f64,
        t0_s: f64,
        t_end_s: f64,
        demand: &mut dyn DemandSource,
        strategy: &mut dyn Strategy,
    ) -> Result<RunOutput> {
        let label = Label {
            cycle: name.to_string(),
            stop: None,
        };
        Ok(self.simulate(v0_mps, t0_s, t_end_s, demand, strategy, label)?.0)
    }

    /// Err unless `v_mps` is within the car's top speed through the gear (a faster demand
    /// would run the motor beyond its `max_speed_rpm`).
    pub(crate) fn check_within_top_speed(&self, v_mps: f64, what: &str) -> Result<()> {
        let cfg = self.plant.config();
        let top = cfg.top_speed_mps();
        if v_mps > top * (1.0 + 1e-9) {
            return Err(Error::Usage(format!(
                "{what} reaches {:.1} km/h, above the car's top speed of {:.1} km/h (motor.max_speed_rpm {} through driveline.gear_ratio {} and wheels.tire_radius_m {})",
                crate::units::mps_to_kmh(v_mps),
                crate::units::mps_to_kmh(top),
                cfg.motor.max_speed_rpm,
                cfg.driveline.gear_ratio,
                cfg.wheels.tire_radius_m
            )));
        }
        Ok(())
    }

    /// The loop. Returns the output and the final plant.
    fn simulate(
        self,
        v0_mps: f64,
        t0_s: f64,
        t_end: f64,
        demand: &mut dyn DemandSource,
        strategy: &mut dyn Strategy,
        label: Label,
    ) -> Result<(RunOutput, Plant)> {
        let wall = std::time::Instant::now();
        let Self {
            mut plant,
            ecu_model,
            settings,
            scenario,
            mut sink,
        } = self;
        let (per_control, per_record) = settings.validate()?;
        let dt = settings.plant_dt_s;
        let control_dt = dt * per_control as f64;
        let mut state = plant.rolling_state(v0_mps, settings.soc0);
        state.time_s = t0_s;
        let t_start = t0_s;
        let n_control = ((t_end - t_start) / control_dt).round().max(0.0) as usize;
        let mut series = Vec::new();
        // Every `keep_stride`-th recorded sample is kept in memory (1 without a sink).
        let mut keep_stride: usize = 1;
        let mut recorded: usize = 0;
        if settings.record {
            // Refuse a run that would record more than the limit rather than fill the memory
            // (without a sink) or the disk (with one) with it.
            let n_samples = n_control.saturating_mul(per_control) / per_record + 2;
            if n_samples > MAX_RECORDED_SAMPLES {
                return Err(Error::Usage(format!(
                    "the run would record {n_samples} samples, more than {MAX_RECORDED_SAMPLES}: \
                     shorten the cycle or record at a lower rate (--record-hz)"
                )));
            }
            series.reserve(if sink.is_some() {
                KEPT_SAMPLES_WITH_SINK.min(n_samples)
            } else {
                n_samples
            });
        }
        let mut metrics = Metrics::new(&plant, &state);
        let mut stop_tracker = label.stop.map(|_| StopTracker::new(v0_mps));
        let mut fault_tracker = FaultTracker::new(&settings.faults);
        let mut braking_quality = BrakingQualityTracker::new(
            plant.tire_radius_m,
            plant.effective_mass_kg(),
            crate::braking_distribution::AxleGeometry::of(&plant.config().body),
        );
        let mut ecu = BrakeEcu::new(&ecu_model);
        let mut sensors = Sensors::new(&settings.faults);
        let mut road_switch = settings.road_switch;
        let mut step_count: usize = 0;
        // The adaptive step (`step_control`), or the fixed one; its accepted sub-steps.
        let mut step_control = settings.plant_step_tolerance_mps.map(|tol| {
            // At most the control period, and never beyond the plant's largest step.
            let most = ((crate::plant::MAX_PLANT_STEP_S / dt) * (1.0 + 1e-9)).floor() as usize;
            StepControl::new(&plant, tol, per_control.min(most.max(1)))
        });
        let mut substeps: Vec<Substep> = Vec::with_capacity(2);

        for k in 0..n_control {
            let t = t_start + k as f64 * control_dt;
            // Demand (SPEC §4): wheel force F > 0 traction, T_total ≥ 0 braking.
            let d = demand.demand(t, state.v_mps, control_dt);
            let t_total = d.brake_torque_nm;
            braking_quality.control_period(state.v_mps, t_total > 0.0, control_dt);
            // Actuator faults and the ECU's compute overrun, in force from their onset.
            let run_t = t - t_start;
            let compute_budget_us = apply_faults(&settings.faults, run_t, &mut plant);
            let measured = sensors.measure(run_t, state.v_mps, state.omega_front, state.omega_rear);
            let frame = SensorFrame {
                time_s: t,
                v_mps: measured.v_mps,
                omega_front: measured.omega_front,
                omega_rear: measured.omega_rear,
                compute_budget_us,
                ..plant.measure(&state, control_dt, t_total)
            };
            let out = ecu.control(&frame, d.force_n, strategy);
            let cmd = out.command;
            // A demand without a speed target (a stop) has no tracking error to count.
            let speed_error = if demand.tracks_speed() {
                d.target_mps - state.v_mps
            } else {
                0.0
            };
            metrics.control_period(speed_error, out.motor_brake_nm);
            let braking = t_total > 0.0;
            if d.braking_onset {
                if let Some(st) = stop_tracker.as_mut() {
                    st.brake_onset(&state);
                }
            }

            let mut units = 0;
            while units < per_control {
                // The fixed step (taken below, in place) or the adaptive step's sub-steps.
                let count = match step_control.as_mut() {
                    None => 1,
                    Some(c) => {
                        // Steps end on the control and the recording instants.
                        let left_record = if settings.record {
                            per_record - step_count % per_record
                        } else {
                            usize::MAX
                        };
                        c.advance(
                            &plant,
                            &mut state,
                            &cmd,
                            dt,
                            (per_control - units).min(left_record),
                            &mut substeps,
                        );
                        substeps.len()
                    }
                };
                let mut taken = substeps.iter();
                for _ in 0..count {
                    let fixed;
                    // `substeps` stays empty with the fixed step.
                    let (sub_units, o, kin_before, v_before, x_before) = match taken.next() {
                        Some(sub) => {
                            state = sub.after;
                            let b = &sub.before;
                            (sub.units, &sub.out, plant.kinetic_energy(b), b.v_mps, b.position_m)
                        }
                        None => {
                            let (kin, v, x) = (plant.kinetic_energy(&state), state.v_mps, state.position_m);
                            fixed = plant.step(&mut state, &cmd, dt);
                            (1, &fixed, kin, v, x)
                        }
                    };
                    let h = sub_units as f64 * dt;
                    step_count += sub_units;
                    units += sub_units;
                    // Time from the step counter: no drift from summing dt.
                    state.time_s = t_start + step_count as f64 * dt;
                    let kin_after = plant.kinetic_energy(&state);
                    let slip_limit = plant.slip_limit();
                    metrics.plant_step(o, &state, kin_before, kin_after, braking, slip_limit, h);
                    braking_quality.plant_step(t_total, &state, o, h);
                    if braking {
                        fault_tracker.plant_step(t_total, state.time_s - t_start, state.v_mps, o, h);
                    }
                    if let Some(st) = stop_tracker.as_mut() {
                        st.plant_step(v_before, x_before, &state, o, slip_limit, h);
                    }
                    if settings.record && step_count.is_multiple_of(per_record) {
                        let sample = Sample::new(&state, o, &cmd, d.target_mps, t_total, &metrics);
                        if let Some(sink) = sink.as_mut() {
                            sink.push(&sample)?;
                            if series.len() >= KEPT_SAMPLES_WITH_SINK {
                                // Thin the kept copy to every other sample and keep half as often.
                                let mut i = 0;
                                series.retain(|_| {
                                    i += 1;
                                    i % 2 == 1
                                });
                                keep_stride *= 2;
                            }
                            if recorded.is_multiple_of(keep_stride) {
                                series.push(sample);
                            }
                        } else {
                            series.push(sample);
                        }
                        recorded += 1;
                    }
                    if let Some(sw) = road_switch {
                        if state.v_mps <= sw.below_speed_mps {
                            plant.set_road(sw.road);
                            road_switch = None;
                            if let Some(c) = step_control.as_mut() {
                                c.set_road(&plant);
                            }
                            // A second half step was taken on the old road: dropped, and
                            // taken again from here on the new one.
                            break;
                        }
                    }
                }
            }
            if stop_tracker.as_ref().is_some_and(|s| s.stopped()) {
                break;
            }
        }

        let ecu_car = ecu_model.config();
        let context = RunContext {
            strategy: strategy.name().to_string(),
            scenario,
            cycle: label.cycle,
            road: match settings.road_switch {
                Some(sw) => format!("{}->{}", settings.road.name(), sw.road.name()),
                None => settings.road.name().to_string(),
            },
            stop: match (label.stop, &stop_tracker) {
                (Some(spec), Some(st)) => {
                    let mut m = st.finish(&state, t_start, spec.from_kmh, spec.intensity, spec.demand_name());
                    m.adhesion_limited_distance_m = plant.adhesion_limited_stop_distance(settings.road, v0_mps);
                    Some(m)
                }
                _ => None,
            },
            faults: fault_tracker.finish(&ecu.supervisor().detections, t_start),
            braking_quality: braking_quality.finish(),
            controller: strategy.stats(),
            // Drive quality (SPEC §6, J2951) and the cycle's own braking demand.
            drive_quality: demand.drive_quality(),
            cycle_braking_demand_kj: demand.braking_demand_kj(),
            provenance: Provenance::new(
                plant.config(),
                ecu_car,
                ecu_model.road(),
                &settings,
                label.stop.as_ref(),
            ),
            timing: Timing {
                wall_time_s: wall.elapsed().as_secs_f64(),
                solve_time_us: strategy.solve_times(),
                plant_steps: step_control.as_ref().map_or(step_count, |c| c.plant_steps),
                plant_steps_rejected: step_control.as_ref().map_or(0, |c| c.rejected),
            },
        };
        let summary = metrics.finish(&plant, &state, context);
        if let Some(sink) = sink.as_mut() {
            sink.finish()?;
        }
        Ok((RunOutput { summary, series }, plant))
    }
}

/// How long a stop may take after brake onset before the run ends without standstill, s.
pub const STOP_TIME_LIMIT_S: f64 = 60.0;

/// What a run is called in its summary.
struct Label {
    cycle: String,
    stop: Option<StopSpec>,
}

/// Applies the actuator faults of `faults` in force at run time `run_t_s` to `plant`; returns
/// the compute time the ECU grants the strategy, µs (0 once `nmpc_budget_exhausted` is in
/// force, else unlimited). A fault stays for the rest of the run; of several motor caps the
/// tightest holds.
fn apply_faults(faults: &[Fault], run_t_s: f64, plant: &mut Plant) -> f64 {
    let mut compute_budget_us = f64::INFINITY;
    for f in faults.iter().filter(|f| run_t_s >= f.at_s) {
        match f.kind {
            FaultKind::MotorUnavailable => plant.faults.motor_available = false,
            FaultKind::MotorCapped { cap_nm } => plant.faults.motor_cap_nm = plant.faults.motor_cap_nm.min(cap_nm),
            FaultKind::ChargeRefused => plant.faults.charge_refused = true,
            FaultKind::NmpcBudgetExhausted => compute_budget_us = 0.0,
            _ => {}
        }
    }
    compute_budget_us
}

/// Runs `strategy` on `cycle` (SPEC §4 driver) with the car `cfg`; the brake ECU uses the
/// car's nominal model (see [`ClosedLoop`] for another).
pub fn run_cycle(
    cfg: &VehicleConfig,
    cycle: &Cycle,
    strategy: &mut dyn Strategy,
    settings: &SimSettings,
) -> Result<RunOutput> {
    ClosedLoop::new(cfg, settings)?.run_cycle(cycle, strategy)
}

/// Runs a hard stop with `strategy`; the brake ECU uses the car's nominal model.
pub fn run_stop(
    cfg: &VehicleConfig,
    stop: &StopSpec,
    strategy: &mut dyn Strategy,
    settings: &SimSettings,
) -> Result<RunOutput> {
    ClosedLoop::new(cfg, settings)?.run_stop(stop, strategy)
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
        let mut run = ClosedLoop::new(&cfg, &settings).unwrap();
        run.plant_mut().phantom.force_n = force_n;
        run.plant_mut().phantom.torque_nm = torque_nm;
        let mut strategy = StrategyKind::Series.build(run.ecu_model());
        run.run_cycle(&cycle, strategy.as_mut()).unwrap()
    }

    /// Counts what it is sent (and keeps each 1000th time stamp).
    struct Counter {
        n: std::sync::Arc<std::sync::atomic::AtomicUsize>,
        finished: std::sync::Arc<std::sync::atomic::AtomicBool>,
    }

    impl SampleSink for Counter {
        fn push(&mut self, _: &Sample) -> Result<()> {
            self.n.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
            Ok(())
        }
        fn finish(&mut self) -> Result<()> {
            self.finished.store(true, std::sync::atomic::Ordering::Relaxed);
            Ok(())
        }
    }

    /// Issue 10: with a sink a long run's memory does not grow with its duration: the sink gets
    /// every sample, the run keeps an evenly thinned copy of at most KEPT_SAMPLES_WITH_SINK.
    #[test]
    fn a_sink_gets_every_sample_and_the_run_keeps_a_bounded_even_copy() {
        let cfg = VehicleConfig::default();
        let cycle = Cycle::new("cruise", vec![0.0, 300.0], vec![20.0, 20.0]).unwrap();
        let settings = SimSettings {
            record_dt_s: 1e-3,
            ..SimSettings::default()
        };
        let n = std::sync::Arc::new(std::sync::atomic::AtomicUsize::new(0));
        let finished = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
        let run = ClosedLoop::new(&cfg, &settings).unwrap().with_sink(Box::new(Counter {
            n: n.clone(),
            finished: finished.clone(),
        }));
        let mut s = StrategyKind::Series.build(run.ecu_model());
        let out = run.run_cycle(&cycle, s.as_mut()).unwrap();
        // 300 s at 1 kHz: 300 000 samples, every one to the sink.
        assert_eq!(n.load(std::sync::atomic::Ordering::Relaxed), 300_000);
        assert!(finished.load(std::sync::atomic::Ordering::Relaxed));
        // Kept: thinned three times (at 50 000 kept samples, after 50 000, 100 000 and 200 000
        // recorded) to every 8th sample: 37 500, 8 ms apart.
        assert_eq!(out.series.len(), 37_500);
        for w in out.series.windows(2) {
            assert!(
                (w[1].time_s - w[0].time_s - 8e-3).abs() < 1e-9,
                "{} {}",
                w[0].time_s,
                w[1].time_s
            );
        }
        // Without a sink the same run keeps them all.
        let mut s = StrategyKind::Series.build(&VehicleModel::new(&cfg, settings.road).unwrap());
        let all = run_cycle(&cfg, &cycle, s.as_mut(), &settings).unwrap();
        assert_eq!(all.series.len(), 300_000);
        assert_eq!(all.summary.energy_kj, out.summary.energy_kj);
    }

    /// The streamed `timeseries.csv` is the file the in-memory series would give, byte for
    /// byte; a run that fails leaves no file.
    #[test]
    fn the_streamed_csv_equals_the_written_one() {
        let cfg = VehicleConfig::default();
        let cycle = Cycle::new("brake", vec![0.0, 5.0, 12.0], vec![15.0, 15.0, 0.0]).unwrap();
        let settings = SimSettings::default();
        let d = tempfile::tempdir().unwrap();
        let run = ClosedLoop::new(&cfg, &settings)
            .unwrap()
            .with_sink(Box::new(crate::report::TimeseriesCsv::create(d.path()).unwrap()));
        let mut s = StrategyKind::Series.build(run.ecu_model());
        let streamed = run.run_cycle(&cycle, s.as_mut()).unwrap();
        let file = std::fs::read(d.path().join("timeseries.csv")).unwrap();
        assert_eq!(file, crate::report::timeseries_csv(&streamed.series).unwrap());
        let names: Vec<_> = std::fs::read_dir(d.path())
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        assert_eq!(names.len(), 1, "{names:?}");
        // A run refused before it starts (too many samples) leaves nothing behind.
        let e = tempfile::tempdir().unwrap();
        let huge = SimSettings {
            record_dt_s: 1e-3,
            ..SimSettings::default()
        };
        let long = Cycle::new("long", vec![0.0, 20_000.0], vec![0.0, 0.0]).unwrap();
        let run = ClosedLoop::new(&cfg, &huge)
            .unwrap()
            .with_sink(Box::new(crate::report::TimeseriesCsv::create(e.path()).unwrap()));
        let mut s = StrategyKind::Series.build(run.ecu_model());
        assert!(run.run_cycle(&long, s.as_mut()).is_err());
        assert_eq!(std::fs::read_dir(e.path()).unwrap().count(), 0);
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
