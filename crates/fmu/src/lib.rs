//! An airloop system as an FMI 2.0 co-simulation FMU (issue 9).
//!
//! - [`description`]: the FMU's variables, generated from the system, and its
//!   `modelDescription.xml` (written by `airloop fmu`);
//! - [`instance`]: one FMU instance over the engine's stepping API ([`airloop_engine::Cosim`]);
//! - [`ffi`]: the FMI 2.0 C functions the importer calls (this crate's `cdylib`), with the C
//!   types of [`fmi2`].
//!
//! The shared library is generic: every FMU carries the same one, and its system in
//! `resources/system.toml` (with `resources/airloop-fmu.toml`, the export settings), read at
//! `fmi2Instantiate` and checked against the GUID of the model description.

pub mod description;
pub mod ffi;
pub mod fmi2;
pub mod instance;

pub use description::{Settings, model_description, model_identifier, variables};
