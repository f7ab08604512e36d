//! brakeblend: closed-loop simulation and control of cooperative regenerative braking
//! in a front-wheel-drive electric car (SPEC.md; Chu et al., World Electr. Veh. J. 2021, 12, 173).

pub mod config;
pub mod cycle;
pub mod error;
pub mod units;

pub use error::{Error, Result};
pub mod drive_quality;
pub mod driver;
pub mod ecu;
pub mod fault;
pub mod figures;
pub mod html;
pub mod metrics;
pub mod optimizer;
pub mod output;
pub mod plant;
pub mod provenance;
pub mod report;
pub mod scenario;
pub mod sensor_frame;
pub mod sim;
pub mod strategy;
pub mod supervisor;
pub mod table;
pub mod vehicle_model;
