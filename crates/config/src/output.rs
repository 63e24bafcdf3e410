//! The resolved system written out: every parameter in SI, every default filled in.
//!
//! - [`resolved_json`]: the model types as they serialize (serde), plus mirrors of the
//!   controller types (which are `no_std` without serde). Not loadable; for inspection.
//! - [`resolved_toml`]: a **loadable** system file in the schema of this crate, with every
//!   quantity in SI units (`"176325.0 Pa abs"`, `"0.001 m3"`, `"1.0035e-5 kg/s"`), every
//!   default explicit and each passage's law and valve type spelled out. `parse` of it gives
//!   back the same network, layout, controller and options (tested).

use std::fmt::Write as _;

use airloop_control::{Condition, Phase};
use airloop_engine::{IntegratorKind, Mode};
use airloop_model::{Curve, FlowLaw, InletModel, NodeKind, Port, Reverse, ValveTiming, VolumeModel};
use serde::Serialize;

use crate::System;
use crate::units::{Dimension, write_si};

#[derive(Serialize)]
struct JsonSystem<'a> {
    name: &'a str,
    description: &'a str,
    network: &'a airloop_model::Network,
    layout: JsonLayout,
    controller: JsonController,
    simulation: &'a airloop_engine::Options,
    gait: Option<&'a crate::GaitSpec>,
}

#[derive(Serialize)]
struct JsonLayout {
    chambers: Vec<JsonChamber>,
    links: Vec<(usize, usize, usize)>,
    tank: usize,
    buffer: Option<usize>,
    groups: Vec<Vec<usize>>,
}

#[derive(Serialize)]
struct JsonChamber {
    sensor: usize,
    inlet: usize,
    outlet: usize,
    buffer_outlet: Option<usize>,
}

#[derive(Serialize)]
struct JsonController {
    mechanism: &'static str,
    p_high_pa: f64,
    p_low_pa: f64,
    dp_recirc_pa: f64,
    dp_buffer_stall_pa: f64,
    pump: Option<JsonPump>,
    /// `null` means infinity (rule off).
    stall_window_s: Option<f64>,
    stall_min_progress_pa: f64,
    stall_phase_timeout_s: Option<f64>,
    phases: Option<Vec<JsonPhase>>,
}

#[derive(Serialize)]
struct JsonPump {
    tank: usize,
    p_tank_low_pa: f64,
    p_tank_high_pa: f64,
}

#[derive(Serialize)]
struct JsonPhase {
    label: String,
    /// Each action a chain of steps: (valve, conditions).
    actions: Vec<Vec<(usize, Vec<JsonCondition>)>>,
}

#[derive(Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
enum JsonCondition {
    AtLeast { node: usize, p_pa: f64 },
    AtMost { node: usize, p_pa: f64 },
    DiffAtMost { a: usize, b: usize, dp_pa: f64 },
}

fn json_phases(phases: &[Phase]) -> Vec<JsonPhase> {
    phases
        .iter()
        .map(|p| JsonPhase {
            label: p.label.clone(),
            actions: p
                .actions
                .iter()
                .map(|a| {
                    a.steps
                        .iter()
                        .map(|s| {
                            let c = s
                                .until
                                .iter()
                                .map(|c| match *c {
                                    Condition::AtLeast { node, p_pa } => JsonCondition::AtLeast { node, p_pa },
                                    Condition::AtMost { node, p_pa } => JsonCondition::AtMost { node, p_pa },
                                    Condition::DiffAtMost { a, b, dp_pa } => JsonCondition::DiffAtMost { a, b, dp_pa },
                                })
                                .collect();
                            (s.valve, c)
                        })
                        .collect()
                })
                .collect(),
        })
        .collect()
}

/// The resolved system as JSON (SI, absolute pressures, indices; infinities as `null`).
pub fn resolved_json(sys: &System) -> String {
    let c = &sys.controller;
    let finite = |x: f64| x.is_finite().then_some(x);
    let j = JsonSystem {
        name: &sys.name,
        description: &sys.description,
        network: &sys.network,
        layout: JsonLayout {
            chambers: sys
                .layout
                .chambers
                .iter()
                .map(|c| JsonChamber {
                    sensor: c.sensor,
                    inlet: c.inlet,
                    outlet: c.outlet,
                    buffer_outlet: c.buffer_outlet,
                })
                .collect(),
            links: sys.layout.links.iter().map(|l| (l.from, l.to, l.valve)).collect(),
            tank: sys.layout.tank,
            buffer: sys.layout.buffer,
            groups: sys.layout.groups.clone(),
        },
        controller: JsonController {
            mechanism: c.mechanism.as_str(),
            p_high_pa: c.thresholds.p_high_pa,
            p_low_pa: c.thresholds.p_low_pa,
            dp_recirc_pa: c.thresholds.dp_recirc_pa,
            dp_buffer_stall_pa: c.thresholds.dp_buffer_stall_pa,
            pump: c.pump.as_ref().map(|p| JsonPump {
                tank: p.tank(),
                p_tank_low_pa: p.p_tank_low_pa(),
                p_tank_high_pa: p.p_tank_high_pa(),
            }),
            stall_window_s: finite(c.stall.window_s),
            stall_min_progress_pa: c.stall.min_progress_pa,
            stall_phase_timeout_s: finite(c.stall.phase_timeout_s),
            phases: c.phases.as_deref().map(json_phases),
        },
        simulation: &sys.simulation,
        gait: sys.gait.as_ref(),
    };
    serde_json::to_string_pretty(&j).unwrap_or_else(|e| format!("{{\"error\": \"{e}\"}}"))
}

fn q(x: f64, d: Dimension) -> String {
    format!("\"{}\"", write_si(x, d))
}

fn qs(xs: &[f64], d: Dimension) -> String {
    let v: Vec<String> = xs.iter().map(|x| q(*x, d)).collect();
    format!("[{}]", v.join(", "))
}

fn gauge_list(xs: &[f64], atm: f64) -> String {
    // Gauge values written absolute keep them exact only via their gauge text: write gauge Pa.
    let _ = atm;
    let v: Vec<String> = xs.iter().map(|x| format!("\"{x:?} Pa\"")).collect();
    format!("[{}]", v.join(", "))
}

fn toml_str(s: &str) -> String {
    toml::Value::String(s.to_string()).to_string()
}

fn flow_law_table(out: &mut String, name: &str, law: &FlowLaw) {
    let _ = writeln!(out, "\n[flow_law.{name}]");
    match law {
        FlowLaw::Iso6358(l) => {
            let _ = writeln!(
                out,
                "kind = \"iso6358\"\nC = {}",
                q(l.c_m3_per_s_pa, Dimension::SonicConductance)
            );
            let _ = writeln!(out, "b = {:?}\nm = {:?}\nr_lam = {:?}", l.b, l.m, l.r_lam);
        }
        FlowLaw::Quartic(l) => {
            let c: Vec<String> = l.coefficients.iter().map(|c| format!("{c:?}")).collect();
            let _ = writeln!(
                out,
                "kind = \"quartic\"\nunit = \"kg/s\"\ncoefficients = [{}]",
                c.join(", ")
            );
            let _ = writeln!(
                out,
                "domain = {{ p_high = {}, p_low = {} }}",
                gauge_list(&l.p_high_range_pa, 0.0),
                gauge_list(&l.p_low_range_pa, 0.0)
            );
        }
        FlowLaw::Tabulated(l) => {
            let _ = writeln!(out, "kind = \"tabulated\"");
            let _ = writeln!(out, "p_high = {}", gauge_list(&l.p_high_pa, 0.0));
            let _ = writeln!(out, "p_low = {}", gauge_list(&l.p_low_pa, 0.0));
            let rows: Vec<String> = l
                .q_kg_s
                .chunks(l.p_low_pa.len().max(1))
                .map(|r| qs(r, Dimension::Flow))
                .collect();
            let _ = writeln!(out, "flow = [{}]", rows.join(", "));
        }
    }
}

fn curve_inline(c: &Curve, power: bool) -> String {
    match c {
        Curve::Linear { at_zero, zero_at_pa } if !power => format!(
            "{{ kind = \"linear\", free_flow = {}, zero_at = \"{zero_at_pa:?} Pa\" }}",
            q(*at_zero, Dimension::Flow)
        ),
        Curve::Polynomial { coefficients } if power && coefficients.len() == 2 => format!(
            "{{ kind = \"linear\", at_zero = {}, slope = {} }}",
            q(coefficients[0], Dimension::Power),
            q(coefficients[1], Dimension::PowerSlope)
        ),
        Curve::Polynomial { coefficients } => {
            // Per power of (gauge Pa / 1e5) in the schema: scale back.
            let mut s = 1.0;
            let c: Vec<String> = coefficients
                .iter()
                .map(|c| {
                    let v = c * s;
                    s *= 1e5;
                    format!("{v:?}")
                })
                .collect();
            let unit = if power { "W" } else { "kg/s" };
            format!(
                "{{ kind = \"polynomial\", unit = \"{unit}\", coefficients = [{}] }}",
                c.join(", ")
            )
        }
        Curve::Table { rise_pa, values } => {
            let (key, d) = if power {
                ("power", Dimension::Power)
            } else {
                ("flow", Dimension::Flow)
            };
            format!(
                "{{ kind = \"table\", pressure = {}, {key} = {} }}",
                gauge_list(rise_pa, 0.0),
                qs(values, d)
            )
        }
        Curve::Linear { at_zero, zero_at_pa } => {
            // A falling power curve: write it as a two-point table (exact at both ends).
            format!(
                "{{ kind = \"table\", pressure = [\"0.0 Pa\", \"{zero_at_pa:?} Pa\"], power = [{}, \"0.0 W\"] }}",
                q(*at_zero, Dimension::Power)
            )
        }
    }
}

/// A loadable system file with every quantity in SI and every default explicit.
///
/// Flow laws and valve types are written one per passage (`law_NAME`, `valve_NAME`), so the
/// file is longer than a hand-written one but says everything.
pub fn resolved_toml(sys: &System) -> String {
    let net = &sys.network;
    let mut o = String::new();
    let _ = writeln!(o, "# Resolved by airloop-config: SI units, every default filled in.");
    let _ = writeln!(
        o,
        "name = {}\ndescription = {}",
        toml_str(&sys.name),
        toml_str(&sys.description)
    );
    let chamber_name = |c: usize| toml_str(&net.nodes[sys.layout.chambers[c].sensor].name);
    if !sys.layout.groups.is_empty() {
        let g: Vec<String> = sys
            .layout
            .groups
            .iter()
            .map(|g| {
                format!(
                    "[{}]",
                    g.iter().map(|c| chamber_name(*c)).collect::<Vec<_>>().join(", ")
                )
            })
            .collect();
        let _ = writeln!(o, "groups = [{}]", g.join(", "));
    }
    let _ = writeln!(
        o,
        "\n[air]\np_atm = {}\ntemperature = {}\nr_s = {:?}",
        q(net.air.p_atm_pa, Dimension::Pressure),
        q(net.air.t_k, Dimension::Temperature),
        net.air.r_s
    );
    for (i, n) in net.nodes.iter().enumerate() {
        let _ = writeln!(o, "\n[[node]]\nname = {}", toml_str(&n.name));
        match n.kind {
            NodeKind::Rigid { volume_m3 } => {
                // The controller's tank and buffer keep their kind: `controller.tank` must
                // name a node of kind "tank" when the file is read back.
                let kind = if i == sys.layout.tank {
                    "tank"
                } else if sys.layout.buffer == Some(i) {
                    "buffer"
                } else {
                    "rigid"
                };
                let _ = writeln!(o, "kind = \"{kind}\"\nvolume = {}", q(volume_m3, Dimension::Volume));
            }
            NodeKind::Chamber => {
                let _ = writeln!(o, "kind = \"chamber\"");
            }
        }
        let _ = writeln!(o, "initial_pressure = {}", q(n.p0_abs_pa, Dimension::Pressure));
    }
    for a in &net.actuators {
        let ch: Vec<String> = a.chambers.iter().map(|c| toml_str(&net.nodes[*c].name)).collect();
        let _ = writeln!(
            o,
            "\n[[actuator]]\nname = {}\nchambers = [{}]",
            toml_str(&a.name),
            ch.join(", ")
        );
        let tubes = |o: &mut String, r: f64, s: f64, l: f64, k: f64| {
            let _ = writeln!(
                o,
                "r = {}\ns = {}\nL = {}\nk = {}",
                q(r, Dimension::Length),
                q(s, Dimension::Length),
                q(l, Dimension::Length),
                q(k, Dimension::Stiffness)
            );
        };
        match &a.model {
            VolumeModel::DoubleBellows(m) => {
                let _ = writeln!(o, "model = \"double_bellows\"");
                tubes(&mut o, m.r_m, m.s_m, m.l_m, m.k_n_per_m);
            }
            VolumeModel::Bundle(m) => {
                let _ = writeln!(o, "model = \"bundle\"\nn = {}", m.n);
                tubes(&mut o, m.r_m, m.s_m, m.l_m, m.k_n_per_m);
            }
            VolumeModel::Linear(m) => {
                let k = m.v0_m3.len();
                let rows: Vec<String> = m
                    .compliance_m3_per_pa
                    .chunks(k.max(1))
                    .map(|r| qs(r, Dimension::Compliance))
                    .collect();
                let _ = writeln!(
                    o,
                    "model = \"linear\"\nv0 = {}\ncompliance = [{}]",
                    qs(&m.v0_m3, Dimension::Volume),
                    rows.join(", ")
                );
            }
            VolumeModel::Tabulated(m) => {
                let _ = writeln!(
                    o,
                    "model = \"tabulated\"\npressure = {}\nvolume = {}",
                    qs(&m.p_abs_pa, Dimension::Pressure),
                    qs(&m.v_m3, Dimension::Volume)
                );
            }
        }
    }
    for p in &net.passages {
        flow_law_table(&mut o, &format!("law_{}", p.name), &p.forward);
        if let Reverse::Law(l) = &p.reverse {
            flow_law_table(&mut o, &format!("law_{}_reverse", p.name), l);
        }
    }
    for v in &net.valves {
        let _ = writeln!(o, "\n[valve_type.valve_{}]", v.name);
        match v.timing {
            ValveTiming::Ideal => {
                let _ = writeln!(o, "ideal = true");
            }
            ValveTiming::Linear { tau_on_s, tau_off_s } => {
                let _ = writeln!(
                    o,
                    "tau_on = {}\ntau_off = {}",
                    q(tau_on_s, Dimension::Time),
                    q(tau_off_s, Dimension::Time)
                );
            }
        }
        let _ = writeln!(o, "power = {}", q(v.power_w, Dimension::Power));
    }
    let port = |p: &Port| match p {
        Port::Atmosphere => "\"atmosphere\"".to_string(),
        Port::Node(i) => toml_str(&net.nodes[*i].name),
    };
    for p in &net.passages {
        let _ = writeln!(
            o,
            "\n[[passage]]\nname = {}\nfrom = {}\nto = {}",
            toml_str(&p.name),
            port(&p.from),
            port(&p.to)
        );
        match p.valve {
            Some(v) => {
                let _ = writeln!(o, "valve = \"valve_{}\"", net.valves[v].name);
            }
            None => {
                let _ = writeln!(o, "valve = \"none\"");
            }
        }
        let _ = writeln!(o, "law = \"law_{}\"", p.name);
        let rev = match &p.reverse {
            Reverse::Same => "same".to_string(),
            Reverse::Blocked => "blocked".to_string(),
            Reverse::Law(_) => format!("law_{}_reverse", p.name),
        };
        let _ = writeln!(o, "reverse = \"{rev}\"");
    }
    for p in &net.pumps {
        let _ = writeln!(
            o,
            "\n[[pump]]\nname = {}\ninlet = {}\noutlet = {}",
            toml_str(&p.name),
            port(&p.inlet),
            toml_str(&net.nodes[p.outlet].name)
        );
        let _ = writeln!(o, "flow = {}", curve_inline(&p.flow, false));
        let _ = writeln!(o, "power = {}", curve_inline(&p.power, true));
        let im = match p.inlet_model {
            InletModel::DensityAndRise => "density_and_rise",
            InletModel::DensityOnly => "density_only",
        };
        let _ = writeln!(o, "inlet_model = \"{im}\"");
    }
    // Passage names of valves, for the layout.
    let passage_of_valve = |v: usize| {
        net.passages
            .iter()
            .find(|p| p.valve == Some(v))
            .map_or_else(|| format!("\"?{v}\""), |p| toml_str(&p.name))
    };
    for c in &sys.layout.chambers {
        let _ = writeln!(
            o,
            "\n[[chamber]]\nsensor = {}\ninlet = {}\noutlet = {}",
            toml_str(&net.nodes[c.sensor].name),
            passage_of_valve(c.inlet),
            passage_of_valve(c.outlet)
        );
        if let Some(b) = c.buffer_outlet {
            let _ = writeln!(o, "buffer_outlet = {}", passage_of_valve(b));
        }
    }
    for l in &sys.layout.links {
        let _ = writeln!(
            o,
            "\n[[link]]\nfrom = {}\nto = {}\npassage = {}",
            chamber_name(l.from),
            chamber_name(l.to),
            passage_of_valve(l.valve)
        );
    }
    let c = &sys.controller;
    let th = &c.thresholds;
    let _ = writeln!(
        o,
        "\n[controller]\nmechanism = \"{}\"\np_high = {}\np_low = {}\ndp = {}\ndp_buffer_stall = {}",
        c.mechanism.as_str(),
        q(th.p_high_pa, Dimension::Pressure),
        q(th.p_low_pa, Dimension::Pressure),
        q(th.dp_recirc_pa, Dimension::PressureDifference),
        q(th.dp_buffer_stall_pa, Dimension::PressureDifference)
    );
    let _ = writeln!(o, "tank = {}", toml_str(&net.nodes[sys.layout.tank].name));
    if let Some(b) = sys.layout.buffer {
        let _ = writeln!(o, "buffer = {}", toml_str(&net.nodes[b].name));
    }
    match &c.pump {
        Some(p) => {
            let _ = writeln!(
                o,
                "pump = true\np_tank_low = {}\np_tank_high = {}",
                q(p.p_tank_low_pa(), Dimension::Pressure),
                q(p.p_tank_high_pa(), Dimension::Pressure)
            );
        }
        None => {
            let _ = writeln!(o, "pump = false");
        }
    }
    let time_or_off = |x: f64| {
        if x.is_finite() {
            q(x, Dimension::Time)
        } else {
            "\"off\"".into()
        }
    };
    let _ = writeln!(
        o,
        "\n[controller.stall]\nwindow = {}\nmin_progress = {}\nphase_timeout = {}",
        time_or_off(c.stall.window_s),
        q(c.stall.min_progress_pa, Dimension::PressureDifference),
        time_or_off(c.stall.phase_timeout_s)
    );
    for ph in c.phases.iter().flatten() {
        let _ = writeln!(
            o,
            "\n[[controller.phase]]\nlabel = {}\nactions = [",
            toml_str(&ph.label)
        );
        for a in &ph.actions {
            let steps: Vec<String> = a
                .steps
                .iter()
                .map(|s| {
                    let conds: Vec<String> = s
                        .until
                        .iter()
                        .map(|c| match *c {
                            Condition::AtLeast { node, p_pa } => format!(
                                "{{ node = {}, at_least = {} }}",
                                toml_str(&net.nodes[node].name),
                                q(p_pa, Dimension::Pressure)
                            ),
                            Condition::AtMost { node, p_pa } => format!(
                                "{{ node = {}, at_most = {} }}",
                                toml_str(&net.nodes[node].name),
                                q(p_pa, Dimension::Pressure)
                            ),
                            Condition::DiffAtMost { a, b, dp_pa } => format!(
                                "{{ node = {}, minus = {}, at_most = {} }}",
                                toml_str(&net.nodes[a].name),
                                toml_str(&net.nodes[b].name),
                                q(dp_pa, Dimension::PressureDifference)
                            ),
                        })
                        .collect();
                    format!(
                        "{{ open = {}, until = [{}] }}",
                        passage_of_valve(s.valve),
                        conds.join(", ")
                    )
                })
                .collect();
            let _ = writeln!(o, "  {{ steps = [{}] }},", steps.join(", "));
        }
        let _ = writeln!(o, "]");
    }
    let s = &sys.simulation;
    let _ = writeln!(o, "\n[simulation]\nduration = {}", q(s.duration_s, Dimension::Time));
    match s.mode {
        Mode::Sampled { rate_hz } => {
            let _ = writeln!(
                o,
                "mode = \"sampled\"\nsample_rate = {}",
                q(rate_hz, Dimension::Frequency)
            );
        }
        Mode::EventLocated => {
            let _ = writeln!(o, "mode = \"events\"");
        }
    }
    match s.record_hz {
        Some(r) => {
            let _ = writeln!(o, "record_rate = {}", q(r, Dimension::Frequency));
        }
        None => {
            let _ = writeln!(o, "record_rate = \"none\"");
        }
    }
    let _ = writeln!(o, "record_from = {}", q(s.record_from_s, Dimension::Time));
    match s.integrator {
        IntegratorKind::Dopri5 => {
            let _ = writeln!(o, "integrator = \"dopri5\"");
        }
        IntegratorKind::Bs23 => {
            let _ = writeln!(o, "integrator = \"bs23\"");
        }
        IntegratorKind::Rk4Fixed { h_s } => {
            let _ = writeln!(o, "integrator = \"rk4\"\nstep = {}", q(h_s, Dimension::Time));
        }
    }
    let _ = writeln!(
        o,
        "rtol = {:?}\natol = {}\nh_max = {}\nh_min = {}\nkeep_cycle_times = {}",
        s.tolerances.rtol,
        q(s.atol_pa, Dimension::PressureDifference),
        q(s.tolerances.h_max_s, Dimension::Time),
        q(s.tolerances.h_min_s, Dimension::Time),
        s.keep_cycle_times
    );
    let l = &s.limits;
    let _ = writeln!(
        o,
        "max_steps_per_s = {:?}\nmax_control_samples = {}\nmax_trace_samples = {}",
        l.max_steps_per_s, l.max_control_samples, l.max_record_samples
    );
    if let Some(g) = &sys.gait {
        let _ = writeln!(
            o,
            "\n[gait]\nstride = {}\ndistance = {}",
            q(g.stride_m, Dimension::Length),
            q(g.distance_m, Dimension::Length)
        );
    }
    o
}
