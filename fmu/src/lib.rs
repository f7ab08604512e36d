//! FMI 2.0 co-simulation FMUs of brakeblend: the brake controller (`brakeblend_controller`,
//! [`controller`]) and the car (`brakeblend_plant`, [`plant`]), both in this one library.
//!
//! The FMI C interface is written here by hand ([`fmi2`] the types, [`abi`] the exported
//! functions); an instance is matched to its model by the GUID in `fmi2Instantiate`, so the
//! same binary serves both `.fmu` files (`scripts/build_fmus.sh`). Each model is one table of
//! variables ([`variables::Var`]) from which the getters and setters ([`instance`]) and
//! `modelDescription.xml` ([`xml`]) are made. Instances share nothing: each is a `Box` the
//! host holds. The guide, the variable tables and what is tested: `docs/fmu.md`.

#![warn(missing_docs)]

pub mod abi;
pub mod controller;
pub mod fmi2;
pub mod instance;
pub mod model;
pub mod plant;
pub mod variables;
pub mod xml;
