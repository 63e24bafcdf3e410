use airloop_control::{Layout, Mechanism, Phase, PumpHysteresis, StallConfig, Thresholds};
use airloop_engine::Options;
use airloop_model::Network;

/// How the system is controlled by default.
#[derive(Clone, Debug)]
pub struct ControllerSpec {
    /// The mechanism `airloop run` uses when none is given.
    pub mechanism: Mechanism,
    /// Working point: p_high, p_low, Δp (absolute Pa / Pa).
    pub thresholds: Thresholds,
    /// Pump hysteresis on the tank (120 / 125 kPa by default); `None` leaves the pump off.
    pub pump: Option<PumpHysteresis>,
    pub stall: StallConfig,
    /// A custom phase list; when set it replaces the templates.
    pub phases: Option<Vec<Phase>>,
}

/// A fully resolved system: everything in SI, every default filled in.
#[derive(Clone, Debug)]
pub struct System {
    pub name: String,
    pub description: String,
    pub network: Network,
    /// Which valve and sensor serve which chamber, for the mechanism templates.
    pub layout: Layout,
    pub controller: ControllerSpec,
    /// Default run options (duration, control mode, recording).
    pub simulation: Options,
}
