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

impl System {
    /// The controller of this system under `mechanism` at `thresholds`: the custom phase
    /// list if the file gives one (its thresholds were resolved at load time, so `mechanism`
    /// and `thresholds` do not apply to it), else the mechanism's template on
    /// [`layout`](System::layout); with the system's pump hysteresis and stall rule.
    pub fn controller_for(
        &self,
        mechanism: Mechanism,
        thresholds: &Thresholds,
    ) -> Result<airloop_control::PhaseController, crate::ConfigError> {
        use airloop_control::PhaseController;
        let err = |e: airloop_control::ControlError| crate::ConfigError {
            kind: crate::ErrorKind::Controller,
            file: self.name.clone(),
            line: None,
            column: None,
            path: Some(if self.controller.phases.is_some() {
                "controller.phase".into()
            } else {
                format!("controller (mechanism {mechanism})")
            }),
            message: format!("cannot build the controller: {e}"),
        };
        let ctl = match &self.controller.phases {
            Some(p) => PhaseController::new(p.clone(), self.network.nodes.len(), self.network.valves.len()),
            None => PhaseController::from_template(mechanism, &self.layout, thresholds),
        }
        .map_err(err)?;
        ctl.with_pump(self.controller.pump.clone())
            .map_err(err)?
            .with_stall(self.controller.stall)
            .map_err(err)
    }

    /// The mechanisms this system's layout can run: DIDO always, IEAR and IEAR+EEAR with
    /// links, EEAR with a buffer and buffer outlets on every chamber (checked by building).
    pub fn mechanisms(&self) -> Vec<Mechanism> {
        if self.controller.phases.is_some() {
            return vec![self.controller.mechanism];
        }
        Mechanism::ALL
            .into_iter()
            .filter(|m| self.controller_for(*m, &self.controller.thresholds).is_ok())
            .collect()
    }
}
