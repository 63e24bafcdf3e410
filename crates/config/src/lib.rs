//! System files: an actuator, its air supply and its controller described in TOML with units
//! (`"75 kPa"`, `"1 L"`, `"3 L/min"`), resolved into the plain data of the physics model
//! (`airloop-model`), the controller (`airloop-control`) and the run options (`airloop-engine`).

mod system;

pub use system::{ControllerSpec, System};
