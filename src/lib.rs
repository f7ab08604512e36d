//! brakeblend: closed-loop simulation and control of cooperative regenerative braking
//! in a front-wheel-drive electric car (SPEC.md; Chu et al., World Electr. Veh. J. 2021, 12, 173).
//!
//! A drive cycle or a hard stop gives the driver's braking demand; a blending
//! [`strategy`] splits it between the traction motor (energy back into the battery) and the
//! friction brakes; the [`plant`] — body with load transfer, Pacejka tyres, wheels, motor loss
//! map, battery, hydraulic brakes and ABS — answers; [`metrics`] say how much braking energy
//! came back (η_reg), whether the wheels stayed safe and how smooth it was. The data flow of one
//! control period and where each part lives: `docs/architecture.md`.
//!
//! # A drive cycle
//!
//! ```
//! use brakeblend::config::VehicleConfig;
//! use brakeblend::cycle::Cycle;
//! use brakeblend::sim::{run_cycle, SimSettings};
//! use brakeblend::strategy::StrategyKind;
//! use brakeblend::vehicle_model::VehicleModel;
//!
//! let car = VehicleConfig::default();
//! let settings = SimSettings::default(); // 1 ms plant, 10 ms control, SOC 0.8, dry
//! // Embedded cycles: Cycle::embedded("wltc3b"); here 50 km/h for 10 s, then to rest in 8 s.
//! let cycle = Cycle::new("city stop", vec![0.0, 10.0, 18.0], vec![13.9, 13.9, 0.0])?;
//! let mut series = StrategyKind::Series.build(&VehicleModel::new(&car, settings.road)?);
//! let out = run_cycle(&car, &cycle, series.as_mut(), &settings)?;
//! let s = &out.summary;
//! println!("η_reg {:.1} %, E_reg {:.1} kJ", 100.0 * s.recovery_rate, s.energy_kj.regen_battery);
//! assert!(s.recovery_rate > 0.5 && s.energy_balance_rel_error < 1e-3);
//! assert!(!out.series.is_empty()); // the time series, one Sample per 10 ms
//! # Ok::<(), brakeblend::Error>(())
//! ```
//!
//! # A hard stop (SPEC §7)
//!
//! ```
//! use brakeblend::config::{Road, VehicleConfig};
//! use brakeblend::sim::{run_stop, SimSettings, StopSpec};
//! use brakeblend::strategy::StrategyKind;
//! use brakeblend::vehicle_model::VehicleModel;
//!
//! let car = VehicleConfig::default();
//! let settings = SimSettings { road: Road::Wet, record: false, ..SimSettings::default() };
//! let stop = StopSpec { from_kmh: 60.0, intensity: 0.5, ..StopSpec::default() };
//! let mut nmpc = StrategyKind::Nmpc.build(&VehicleModel::new(&car, settings.road)?);
//! let out = run_stop(&car, &stop, nmpc.as_mut(), &settings)?;
//! let figures = out.summary.stop.as_ref().unwrap();
//! assert!(figures.stopped && figures.stopping_distance_m > 25.0);
//! # Ok::<(), brakeblend::Error>(())
//! ```
//!
//! # A strategy of your own
//!
//! It sees what a brake ECU sees — a [`strategy::SensorFrame`] — and the parameters it is
//! calibrated with — a [`vehicle_model::VehicleModel`] — never the simulated car:
//!
//! ```
//! use brakeblend::strategy::{BrakeCommand, SensorFrame, Strategy};
//! use brakeblend::vehicle_model::VehicleModel;
//!
//! /// Half of the demand to the motor, within its limits; friction for the rest.
//! struct Half(VehicleModel);
//!
//! impl Strategy for Half {
//!     fn name(&self) -> &'static str { "half" }
//!     fn command(&mut self, f: &SensorFrame) -> BrakeCommand {
//!         let m = &self.0;
//!         let motor = m.motor_for_wheel(0.5 * f.demand_nm).min(m.max_regen_motor_torque(f));
//!         BrakeCommand {
//!             motor_torque_nm: -motor,
//!             friction_front_nm: m.friction_front(f.demand_nm, m.wheel_for_motor(motor)),
//!             friction_rear_nm: None,
//!         }
//!     }
//! }
//!
//! let car = brakeblend::config::VehicleConfig::default();
//! let model = VehicleModel::new(&car, brakeblend::config::Road::Dry)?;
//! let mut half = Half(model.clone());
//! // Drive it by hand from a frame ...
//! let c = half.command(&model.rolling_frame(20.0, 0.8, 1500.0));
//! assert!(c.motor_torque_nm < 0.0 && c.friction_front_nm > 0.0);
//! // ... or in the closed loop, as any built-in strategy.
//! let settings = brakeblend::sim::SimSettings { record: false, ..Default::default() };
//! let stop = brakeblend::sim::StopSpec { from_kmh: 40.0, ..Default::default() };
//! let out = brakeblend::sim::run_stop(&car, &stop, &mut half, &settings)?;
//! assert_eq!(out.summary.strategy, "half");
//! # Ok::<(), brakeblend::Error>(())
//! ```
//!
//! The `cli` feature (on by default) builds the `brakeblend` program; the library needs
//! neither clap nor indicatif (`cargo build --lib --no-default-features`).

#![warn(missing_docs)]

#[cfg(feature = "cli")]
pub mod cli;
pub mod config;
pub mod cycle;
pub mod error;
pub mod units;

pub use error::{Error, Result};
pub mod braking_distribution;
pub mod braking_quality;
pub mod drive_quality;
pub mod driver;
pub mod ecu;
pub mod fault;
pub mod fault_sweep;
pub mod figures;
pub mod html;
pub mod input;
pub mod job;
pub mod metrics;
pub mod optimizer;
pub mod output;
pub mod plant;
pub mod provenance;
pub mod report;
pub mod scenario;
pub mod sensor_frame;
pub mod settings;
pub mod sim;
pub mod strategy;
pub mod supervisor;
pub mod table;
pub mod timeseries;
pub mod vehicle_model;
