//! The FMU's variables, generated from the system, and its `modelDescription.xml`.
//!
//! One table ([`variables`]) is the single source of both: the XML that `airloop fmu` writes
//! and the value references the shared library answers to, so the two cannot disagree.

use std::fmt::Write as _;

use airloop_config::System;

/// File name of the system inside the FMU's `resources/` folder.
pub const SYSTEM_FILE: &str = "system.toml";
/// File name of the export settings inside `resources/`.
pub const SETTINGS_FILE: &str = "airloop-fmu.toml";
/// Stop time when the importer gives none, s (about 32 years: "no stop"), unless the run's
/// work limits allow less (a controller sampled at 1 kHz: 11.6 days).
pub const NO_STOP_S: f64 = 1e9;

/// FMI 2.0 base type of a variable.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Base {
    Real,
    Integer,
    Boolean,
    String,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Causality {
    Input,
    Output,
    Parameter,
}

/// What a variable reads or writes in the co-simulation.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Source {
    ValveCommand(usize),
    PumpCommand,
    Pressure(usize),
    Volume(usize),
    Angle(usize),
    OpenDegree(usize),
    PassageFlow(usize),
    PumpPower,
    ValvePower,
    Power,
    PumpEnergy,
    ValveEnergy,
    Energy,
    Cycles,
    CycleStart,
    PHigh,
    PLow,
    Dp,
    Mechanism,
}

/// One scalar variable.
#[derive(Clone, Debug, PartialEq)]
pub struct Var {
    pub name: String,
    pub value_reference: u32,
    pub base: Base,
    pub causality: Causality,
    pub unit: Option<&'static str>,
    pub description: String,
    /// Start value as written in the XML (inputs and parameters).
    pub start: Option<String>,
    pub source: Source,
}

/// Export settings, stored in `resources/` next to the system.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Settings {
    /// The system's phase controller runs inside (else the commands are inputs).
    pub with_controller: bool,
}

impl Settings {
    pub fn to_toml(&self) -> String {
        format!(
            "# Written by `airloop fmu`.\nwith_controller = {}\n",
            self.with_controller
        )
    }

    pub fn from_toml(text: &str) -> Result<Self, String> {
        let v: toml::Table = text.parse().map_err(|e| format!("{SETTINGS_FILE}: {e}"))?;
        match v.get("with_controller") {
            Some(toml::Value::Boolean(b)) => Ok(Settings { with_controller: *b }),
            Some(other) => Err(format!(
                "{SETTINGS_FILE}: with_controller = {other}: must be true or false"
            )),
            None => Err(format!("{SETTINGS_FILE}: with_controller is missing")),
        }
    }
}

/// The variables of `sys` in the given mode, value references numbered from 1 in order.
pub fn variables(sys: &System, settings: Settings) -> Vec<Var> {
    let net = &sys.network;
    let mut out = Vec::new();
    let mut push = |name: String, base, causality, unit, description: String, start: Option<String>, source| {
        let value_reference = out.len() as u32 + 1;
        out.push(Var {
            name,
            value_reference,
            base,
            causality,
            unit,
            description,
            start,
            source,
        });
    };
    let (cmd_causality, cmd_start) = if settings.with_controller {
        (Causality::Output, None)
    } else {
        (Causality::Input, Some("false".to_string()))
    };
    let driven = if settings.with_controller {
        "commanded by the controller inside"
    } else {
        "input"
    };
    for (v, valve) in net.valves.iter().enumerate() {
        push(
            format!("valve.{}", valve.name),
            Base::Boolean,
            cmd_causality,
            None,
            format!("valve {} energized ({driven})", valve.name),
            cmd_start.clone(),
            Source::ValveCommand(v),
        );
    }
    push(
        "pump.on".into(),
        Base::Boolean,
        cmd_causality,
        None,
        format!("pump switched on ({driven})"),
        cmd_start.clone(),
        Source::PumpCommand,
    );
    for (i, node) in net.nodes.iter().enumerate() {
        push(
            format!("p.{}", node.name),
            Base::Real,
            Causality::Output,
            Some("Pa"),
            format!("absolute pressure of node {}", node.name),
            None,
            Source::Pressure(i),
        );
    }
    for (i, node) in net.nodes.iter().enumerate() {
        push(
            format!("V.{}", node.name),
            Base::Real,
            Causality::Output,
            Some("m3"),
            format!("volume of node {}", node.name),
            None,
            Source::Volume(i),
        );
    }
    for (a, act) in net.actuators.iter().enumerate() {
        push(
            format!("theta.{}", act.name),
            Base::Real,
            Causality::Output,
            Some("rad"),
            format!("bending angle of actuator {}", act.name),
            None,
            Source::Angle(a),
        );
    }
    for (v, valve) in net.valves.iter().enumerate() {
        push(
            format!("gamma.{}", valve.name),
            Base::Real,
            Causality::Output,
            None,
            format!(
                "open degree of valve {} (0 closed, 1 open; docs/model.md S40, S41)",
                valve.name
            ),
            None,
            Source::OpenDegree(v),
        );
    }
    for (k, pass) in net.passages.iter().enumerate() {
        push(
            format!("mdot.{}", pass.name),
            Base::Real,
            Causality::Output,
            Some("kg/s"),
            format!(
                "mass flow through passage {} (positive from its `from` to its `to`)",
                pass.name
            ),
            None,
            Source::PassageFlow(k),
        );
    }
    let reals = [
        ("P.pump", "W", "electric power of the pumps", Source::PumpPower),
        (
            "P.valves",
            "W",
            "electric power of the energized valves",
            Source::ValvePower,
        ),
        ("P", "W", "electric power, pumps and valves", Source::Power),
        (
            "E.pump",
            "J",
            "electric energy of the pumps since t = 0",
            Source::PumpEnergy,
        ),
        (
            "E.valves",
            "J",
            "electric energy of the valves since t = 0",
            Source::ValveEnergy,
        ),
        ("E", "J", "electric energy since t = 0", Source::Energy),
    ];
    for (name, unit, what, source) in reals {
        push(
            name.into(),
            Base::Real,
            Causality::Output,
            Some(unit),
            what.into(),
            None,
            source,
        );
    }
    if settings.with_controller {
        push(
            "cycles".into(),
            Base::Integer,
            Causality::Output,
            None,
            "cycles completed by the controller".into(),
            None,
            Source::Cycles,
        );
        push(
            "cycle_start".into(),
            Base::Real,
            Causality::Output,
            Some("s"),
            "time the running cycle began".into(),
            None,
            Source::CycleStart,
        );
        let th = &sys.controller.thresholds;
        let params = [
            (
                "p_high",
                th.p_high_pa,
                "inflation ends at p >= p_high (absolute)",
                Source::PHigh,
            ),
            (
                "p_low",
                th.p_low_pa,
                "venting ends at p <= p_low (absolute)",
                Source::PLow,
            ),
            (
                "dp_recirc",
                th.dp_recirc_pa,
                "IEAR recirculation ends at p(from) - p(to) <= dp_recirc",
                Source::Dp,
            ),
        ];
        for (name, value, what, source) in params {
            push(
                name.into(),
                Base::Real,
                Causality::Parameter,
                Some("Pa"),
                what.into(),
                Some(real(value)),
                source,
            );
        }
        push(
            "mechanism".into(),
            Base::String,
            Causality::Parameter,
            None,
            "dido, iear, eear or iear+eear".into(),
            Some(sys.controller.mechanism.as_str().into()),
            Source::Mechanism,
        );
    }
    out
}

/// A real as the XML writes it: the shortest text that reads back to the same `f64`.
fn real(x: f64) -> String {
    format!("{x:?}")
}

/// FNV-1a, 64 bits, from a given basis.
fn fnv1a(basis: u64, bytes: &[u8]) -> u64 {
    bytes
        .iter()
        .fold(basis, |h, b| (h ^ u64::from(*b)).wrapping_mul(0x0000_0100_0000_01b3))
}

/// The GUID of an FMU: a hash of the system text, the settings and this crate's version, so
/// that the shared library can check at instantiation that the resources it reads are the
/// ones the model description was generated from.
pub fn guid(system_text: &str, settings: Settings) -> String {
    let mut bytes = Vec::with_capacity(system_text.len() + 64);
    bytes.extend_from_slice(env!("CARGO_PKG_VERSION").as_bytes());
    bytes.push(0);
    bytes.extend_from_slice(settings.to_toml().as_bytes());
    bytes.push(0);
    bytes.extend_from_slice(system_text.as_bytes());
    let a = fnv1a(0xcbf2_9ce4_8422_2325, &bytes);
    let b = fnv1a(0x6c62_272e_07bb_0142, &bytes);
    format!(
        "{{{:08x}-{:04x}-{:04x}-{:04x}-{:012x}}}",
        a >> 32,
        (a >> 16) & 0xffff,
        a & 0xffff,
        b >> 48,
        b & 0xffff_ffff_ffff
    )
}

/// A model identifier from a name: letters, digits and `_` only, not starting with a digit
/// (it names the shared library and must be a C identifier, FMI 2.0 §2.2.1).
pub fn model_identifier(name: &str) -> String {
    let mut id: String = name
        .chars()
        .map(|c| if c.is_ascii_alphanumeric() { c } else { '_' })
        .collect();
    if id.is_empty() || id.starts_with(|c: char| c.is_ascii_digit()) {
        id.insert_str(0, "airloop_");
    }
    id
}

fn esc(s: &str) -> String {
    let mut o = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => o.push_str("&amp;"),
            '<' => o.push_str("&lt;"),
            '>' => o.push_str("&gt;"),
            '"' => o.push_str("&quot;"),
            '\'' => o.push_str("&apos;"),
            c => o.push(c),
        }
    }
    o
}

/// A unit: name, SI base exponents (FMI 2.0 §2.2.2), and a display unit with its factor.
type UnitDef = (&'static str, &'static str, Option<(&'static str, f64)>);

/// The units the variables use, in the order they are declared.
const UNITS: [UnitDef; 7] = [
    ("Pa", r#"kg="1" m="-1" s="-2""#, Some(("kPa", 1e-3))),
    ("m3", r#"m="3""#, Some(("L", 1e3))),
    ("rad", r#"rad="1""#, Some(("deg", 57.295_779_513_082_32))),
    ("kg/s", r#"kg="1" s="-1""#, None),
    ("W", r#"kg="1" m="2" s="-3""#, None),
    ("J", r#"kg="1" m="2" s="-2""#, Some(("Wh", 1.0 / 3600.0))),
    ("s", r#"s="1""#, None),
];

/// `modelDescription.xml` of the FMU of `sys` (FMI 2.0 co-simulation).
pub fn model_description(sys: &System, system_text: &str, settings: Settings, identifier: &str) -> String {
    let vars = variables(sys, settings);
    let mut x = String::new();
    let mode = if settings.with_controller {
        format!("with its {} controller inside", sys.controller.mechanism.as_str())
    } else {
        "plant only: valve and pump commands are inputs".to_string()
    };
    let _ = writeln!(x, r#"<?xml version="1.0" encoding="UTF-8"?>"#);
    let _ = writeln!(
        x,
        r#"<fmiModelDescription fmiVersion="2.0" modelName="{}" guid="{}" description="{}" generationTool="airloop {}" variableNamingConvention="flat" numberOfEventIndicators="0">"#,
        esc(&sys.name),
        guid(system_text, settings),
        esc(&format!("airloop system {}, {mode}", sys.name)),
        env!("CARGO_PKG_VERSION"),
    );
    let _ = writeln!(
        x,
        r#"  <CoSimulation modelIdentifier="{}" canHandleVariableCommunicationStepSize="true" canInterpolateInputs="false" maxOutputDerivativeOrder="0" canRunAsynchronuously="false" canBeInstantiatedOnlyOncePerProcess="false" canNotUseMemoryManagementFunctions="true" canGetAndSetFMUstate="false" canSerializeFMUstate="false" providesDirectionalDerivative="false"/>"#,
        esc(identifier)
    );
    x.push_str("  <UnitDefinitions>\n");
    for (name, base, display) in UNITS {
        let _ = write!(x, r#"    <Unit name="{}"><BaseUnit {base}/>"#, esc(name));
        if let Some((d, factor)) = display {
            let _ = write!(x, r#"<DisplayUnit name="{d}" factor="{}"/>"#, real(factor));
        }
        x.push_str("</Unit>\n");
    }
    x.push_str("  </UnitDefinitions>\n");
    x.push_str("  <LogCategories>\n");
    for (c, d) in [
        ("logStatusError", "calls refused or failed"),
        (
            "logStatusDiscard",
            "a step that could not be completed (a controller stall)",
        ),
        ("logAll", "every call"),
    ] {
        let _ = writeln!(x, r#"    <Category name="{c}" description="{d}"/>"#);
    }
    x.push_str("  </LogCategories>\n");
    let _ = writeln!(
        x,
        r#"  <DefaultExperiment startTime="0.0" stopTime="{}" stepSize="0.001"/>"#,
        real(sys.simulation.duration_s)
    );
    x.push_str("  <ModelVariables>\n");
    for v in &vars {
        let (causality, variability, initial) = match (v.causality, v.base) {
            (Causality::Input, _) => ("input", "discrete", None),
            // Tunable: fmi2SetReal/String between steps changes the working point (FMI 2.0
            // §4.2.3), acting from the controller's next sample.
            (Causality::Parameter, _) => ("parameter", "tunable", Some("exact")),
            (Causality::Output, Base::Real) => ("output", "continuous", Some("calculated")),
            (Causality::Output, _) => ("output", "discrete", Some("calculated")),
        };
        let _ = write!(
            x,
            r#"    <ScalarVariable name="{}" valueReference="{}" description="{}" causality="{causality}" variability="{variability}""#,
            esc(&v.name),
            v.value_reference,
            esc(&v.description),
        );
        if let Some(i) = initial {
            let _ = write!(x, r#" initial="{i}""#);
        }
        x.push('>');
        let tag = match v.base {
            Base::Real => "Real",
            Base::Integer => "Integer",
            Base::Boolean => "Boolean",
            Base::String => "String",
        };
        let _ = write!(x, "<{tag}");
        if let Some(u) = v.unit {
            let _ = write!(x, r#" unit="{}""#, esc(u));
        }
        if let Some(s) = &v.start {
            let _ = write!(x, r#" start="{}""#, esc(s));
        }
        x.push_str("/></ScalarVariable>\n");
    }
    x.push_str("  </ModelVariables>\n  <ModelStructure>\n    <Outputs>\n");
    let outputs: Vec<usize> = vars
        .iter()
        .enumerate()
        .filter(|(_, v)| v.causality == Causality::Output)
        .map(|(i, _)| i + 1)
        .collect();
    for i in &outputs {
        let _ = writeln!(x, r#"      <Unknown index="{i}"/>"#);
    }
    x.push_str("    </Outputs>\n    <InitialUnknowns>\n");
    for i in &outputs {
        let _ = writeln!(x, r#"      <Unknown index="{i}"/>"#);
    }
    x.push_str("    </InitialUnknowns>\n  </ModelStructure>\n</fmiModelDescription>\n");
    x
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sys() -> (System, &'static str) {
        let text = airloop_config::embedded()[0].1;
        (airloop_config::parse(text, "double_bellows").unwrap(), text)
    }

    #[test]
    fn one_variable_per_element_with_unique_value_references() {
        let (s, _) = sys();
        let net = &s.network;
        for with_controller in [false, true] {
            let vars = variables(&s, Settings { with_controller });
            let n = |prefix: &str| vars.iter().filter(|v| v.name.starts_with(prefix)).count();
            assert_eq!(n("valve."), net.valves.len());
            assert_eq!(n("p."), net.nodes.len());
            assert_eq!(n("V."), net.nodes.len());
            assert_eq!(n("theta."), net.actuators.len());
            assert_eq!(n("gamma."), net.valves.len());
            assert_eq!(n("mdot."), net.passages.len());
            let mut vr: Vec<u32> = vars.iter().map(|v| v.value_reference).collect();
            vr.dedup();
            assert_eq!(vr.len(), vars.len());
            let mut names: Vec<&str> = vars.iter().map(|v| v.name.as_str()).collect();
            names.sort();
            names.dedup();
            assert_eq!(names.len(), vars.len(), "names must be unique");
            let inputs = vars.iter().filter(|v| v.causality == Causality::Input).count();
            let params = vars.iter().filter(|v| v.causality == Causality::Parameter).count();
            if with_controller {
                assert_eq!((inputs, params), (0, 4));
            } else {
                assert_eq!((inputs, params), (net.valves.len() + 1, 0));
            }
        }
    }

    #[test]
    fn guid_depends_on_text_and_mode() {
        let (_, text) = sys();
        let a = guid(text, Settings { with_controller: false });
        let b = guid(text, Settings { with_controller: true });
        let c = guid(&format!("{text}\n"), Settings { with_controller: false });
        assert_ne!(a, b);
        assert_ne!(a, c);
        assert_eq!(a.len(), 38);
        assert_eq!(a, guid(text, Settings { with_controller: false }));
    }

    #[test]
    fn model_description_declares_units_and_lists_every_output() {
        let (s, text) = sys();
        let xml = model_description(&s, text, Settings { with_controller: true }, "double_bellows");
        assert!(xml.contains(r#"name="p.tank""#));
        assert!(xml.contains(r#"<Real unit="Pa"/>"#));
        assert!(xml.contains(r#"<Unit name="Pa">"#));
        // The working point can be changed between steps.
        let p_high = xml.lines().find(|l| l.contains(r#"name="p_high""#)).unwrap();
        assert!(
            p_high.contains(r#"causality="parameter" variability="tunable""#),
            "{p_high}"
        );
        let outputs = variables(&s, Settings { with_controller: true })
            .iter()
            .filter(|v| v.causality == Causality::Output)
            .count();
        // Each output is listed twice: in Outputs and in InitialUnknowns.
        assert_eq!(xml.matches("<Unknown index=").count(), 2 * outputs);
        assert_eq!(model_identifier("double-bellows 2"), "double_bellows_2");
        assert_eq!(model_identifier("2x"), "airloop_2x");
        let st = Settings { with_controller: true };
        assert_eq!(Settings::from_toml(&st.to_toml()).unwrap(), st);
        assert!(Settings::from_toml("with_controller = 1").is_err());
    }
}
