//! What a run is asked to do: step sizes, recording, initial state, road, driver, faults
//! ([`SimSettings`]) and the hard stop's definition ([`StopSpec`], SPEC §7). Plain data with
//! range checks; the closed loop ([`crate::sim`]) runs them.

use crate::config::Road;
use crate::driver::DriverGains;
use crate::error::{Error, Result};
use crate::fault::Fault;
use crate::plant::{MAX_PLANT_STEP_S, MIN_PLANT_STEP_S};
use serde::Serialize;

/// Step sizes, recording rate and initial conditions of a run.
#[derive(Debug, Clone, PartialEq)]
pub struct SimSettings {
    /// Plant integration step, s (default 1 ms; 0.01 ms to 10 ms accepted); with the adaptive
    /// step the finest one.
    pub plant_dt_s: f64,
    /// Local error tolerance of the adaptive plant step, m/s (`sim::step_control`); `None`
    /// (the default): the fixed step `plant_dt_s`.
    pub plant_step_tolerance_mps: Option<f64>,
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
    /// The file the CLI streams the time series into.
    pub timeseries_format: TimeseriesFormat,
    /// Optional change of road during the run (a μ-jump).
    pub road_switch: Option<RoadSwitch>,
    /// Injected faults (issue 5), by onset time since the start of the run.
    pub faults: Vec<Fault>,
    /// Files and command line to record in the summary's provenance (the CLI fills them).
    pub inputs: RunInputs,
}

/// The file the CLI streams a run's time series into ([`crate::timeseries`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize)]
#[serde(rename_all = "snake_case")]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
pub enum TimeseriesFormat {
    /// `timeseries.csv`: every value to 7 significant digits (the default).
    #[default]
    Csv,
    /// `timeseries.parquet`: every value as the exact double, one column per field, plain
    /// encoding, uncompressed (pandas, polars and Arrow read it directly).
    Parquet,
}

impl TimeseriesFormat {
    /// The file's name.
    pub fn file_name(self) -> &'static str {
        match self {
            TimeseriesFormat::Csv => "timeseries.csv",
            TimeseriesFormat::Parquet => "timeseries.parquet",
        }
    }
}

/// A road change once the car slows below a speed (e.g. dry → ice halfway through a stop).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RoadSwitch {
    /// Switch when v falls to or below this, m/s.
    pub below_speed_mps: f64,
    /// The new road.
    pub road: Road,
}

/// Most samples a recorded run may hold (about 2.3 GB; 28 h at 100 Hz).
pub const MAX_RECORDED_SAMPLES: usize = 10_000_000;

impl Default for SimSettings {
    fn default() -> Self {
        Self {
            plant_dt_s: 1e-3,
            plant_step_tolerance_mps: None,
            control_dt_s: 1e-2,
            record_dt_s: 1e-2,
            soc0: 0.8,
            road: Road::Dry,
            driver: DriverGains::default(),
            record: true,
            timeseries_format: TimeseriesFormat::Csv,
            road_switch: None,
            faults: Vec::new(),
            inputs: RunInputs::default(),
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
        if let Some(tol) = self.plant_step_tolerance_mps {
            if !(tol.is_finite() && tol > 0.0 && tol <= 1.0) {
                return Err(Error::Usage(format!(
                    "adaptive plant step tolerance {tol} m/s outside (0, 1] m/s"
                )));
            }
        }
        let per_control = multiple(self.control_dt_s, dt, "control period")?;
        let per_record = multiple(self.record_dt_s, dt, "recording period")?;
        Ok((per_control, per_record))
    }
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
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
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
    /// Checks the ranges: v₀ in (0, 300] km/h, z in (0, 1.5], ramp in [0, 5] s, onset ≥ 0 s.
    pub fn validate(&self) -> Result<()> {
        if !(self.from_kmh.is_finite() && self.from_kmh > 0.0 && self.from_kmh <= 300.0) {
            return Err(Error::Usage(format!(
                "start speed {} km/h outside (0, 300]",
                self.from_kmh
            )));
        }
        if !(self.intensity.is_finite() && self.intensity > 0.0 && self.intensity <= 1.5) {
            return Err(Error::Usage(format!("intensity {} outside (0, 1.5]", self.intensity)));
        }
        let ramp_ok = self.ramp_s.is_finite() && (0.0..=5.0).contains(&self.ramp_s);
        if !(ramp_ok && self.onset_s.is_finite() && self.onset_s >= 0.0) {
            return Err(Error::Usage("ramp time must be in [0, 5] s and onset time >= 0".into()));
        }
        Ok(())
    }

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

/// Files and command line the caller ran with, recorded as given (the library cannot know
/// them; the CLI fills them in).
#[derive(Debug, Clone, PartialEq, Default, Serialize)]
pub struct RunInputs {
    /// The vehicle TOML file, if one was given (else the embedded defaults).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub vehicle_file: Option<String>,
    /// The fault schedule file, if one was given.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub fault_file: Option<String>,
    /// The command line, program name first (empty when called as a library).
    pub command_line: Vec<String>,
}
