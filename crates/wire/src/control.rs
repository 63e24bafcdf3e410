//! [`Configure`] to and from the controller crate's types: the host turns a system's
//! controller into a message, the board turns it back into the same `PhaseController`.

use alloc::vec::Vec;

use airloop_control::{
    ChamberPorts, ControlError, Layout, Link, Mechanism, PhaseController, PumpHysteresis, StallConfig, Thresholds,
};

use crate::{Configure, MAX_CHAMBERS, MAX_LINKS, MAX_SENSORS, MAX_VALVES, NONE, WireChamber, WireLink, WireMechanism};

/// Why a controller cannot be carried by, or built from, a [`Configure`].
#[derive(Clone, Debug, PartialEq)]
pub enum ConfigureError {
    /// A count beyond what protocol version [`VERSION`](crate::VERSION) carries.
    TooMany {
        what: &'static str,
        count: usize,
        max: usize,
    },
    /// An index that does not fit a byte (or is the [`NONE`] marker).
    Index { what: &'static str, value: usize },
    /// The controller crate refused the configuration.
    Control(ControlError),
}

impl core::fmt::Display for ConfigureError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            ConfigureError::TooMany { what, count, max } => {
                write!(f, "{count} {what}; the wire protocol carries at most {max}")
            }
            ConfigureError::Index { what, value } => {
                write!(f, "{what} index {value}; the wire protocol allows 0 to {}", NONE - 1)
            }
            ConfigureError::Control(e) => write!(f, "{e}"),
        }
    }
}

impl From<ControlError> for ConfigureError {
    fn from(e: ControlError) -> Self {
        ConfigureError::Control(e)
    }
}

fn byte(what: &'static str, value: usize) -> Result<u8, ConfigureError> {
    u8::try_from(value)
        .ok()
        .filter(|&b| b != NONE)
        .ok_or(ConfigureError::Index { what, value })
}

fn count(what: &'static str, count: usize, max: usize) -> Result<u8, ConfigureError> {
    if count > max {
        return Err(ConfigureError::TooMany { what, count, max });
    }
    Ok(count as u8)
}

fn opt(v: u8) -> Option<usize> {
    (v != NONE).then_some(v as usize)
}

impl From<Mechanism> for WireMechanism {
    fn from(m: Mechanism) -> Self {
        match m {
            Mechanism::Dido => WireMechanism::Dido,
            Mechanism::Iear => WireMechanism::Iear,
            Mechanism::Eear => WireMechanism::Eear,
            Mechanism::IearEear => WireMechanism::IearEear,
        }
    }
}

impl From<WireMechanism> for Mechanism {
    fn from(m: WireMechanism) -> Self {
        match m {
            WireMechanism::Dido => Mechanism::Dido,
            WireMechanism::Iear => Mechanism::Iear,
            WireMechanism::Eear => Mechanism::Eear,
            WireMechanism::IearEear => Mechanism::IearEear,
        }
    }
}

/// What a [`Configure`] is made of, in the controller crate's types.
#[derive(Clone, Debug)]
pub struct Program<'a> {
    pub mechanism: Mechanism,
    pub layout: &'a Layout,
    pub thresholds: Thresholds,
    pub pump: Option<PumpHysteresis>,
    pub stall: StallConfig,
    /// Sizes of the plant: sensors per sample, valves per command.
    pub n_sensors: usize,
    pub n_valves: usize,
    pub sample_rate_hz: f64,
    pub heartbeat_timeout_ms: u32,
}

impl Configure {
    /// The message for `p`, checked against the protocol's bounds (the controller itself is
    /// checked by the board, with the controller crate's own rules, when it builds it).
    pub fn new(p: &Program<'_>) -> Result<Self, ConfigureError> {
        let l = p.layout;
        let n_chambers = count("chambers", l.chambers.len(), MAX_CHAMBERS)?;
        let n_links = count("links", l.links.len(), MAX_LINKS)?;
        let n_sensors = count("sensors", p.n_sensors, MAX_SENSORS)?;
        let n_valves = count("valves", p.n_valves, MAX_VALVES)?;
        let mut group_of = [NONE; MAX_CHAMBERS];
        for (g, members) in l.groups.iter().enumerate() {
            for &c in members {
                // A chamber out of range or in two groups is the controller's error to name;
                // it cannot be represented here, so it is refused as an index.
                let slot = group_of
                    .get_mut(c)
                    .filter(|s| **s == NONE)
                    .ok_or(ConfigureError::Index {
                        what: "group chamber",
                        value: c,
                    })?;
                *slot = byte("group", g)?;
            }
        }
        let mut chambers = [WireChamber::default(); MAX_CHAMBERS];
        for (i, c) in l.chambers.iter().enumerate() {
            chambers[i] = WireChamber {
                sensor: byte("sensor", c.sensor)?,
                inlet: byte("valve", c.inlet)?,
                outlet: byte("valve", c.outlet)?,
                buffer_outlet: c.buffer_outlet.map_or(Ok(NONE), |v| byte("valve", v))?,
                group: group_of[i],
            };
        }
        let mut links = [WireLink::default(); MAX_LINKS];
        for (i, k) in l.links.iter().enumerate() {
            links[i] = WireLink {
                from: byte("chamber", k.from)?,
                to: byte("chamber", k.to)?,
                valve: byte("valve", k.valve)?,
            };
        }
        let th = &p.thresholds;
        Ok(Configure {
            mechanism: p.mechanism.into(),
            n_sensors,
            n_valves,
            n_chambers,
            chambers,
            n_links,
            links,
            tank: byte("sensor", l.tank)?,
            buffer: l.buffer.map_or(Ok(NONE), |b| byte("sensor", b))?,
            p_high_pa: th.p_high_pa,
            p_low_pa: th.p_low_pa,
            dp_recirc_pa: th.dp_recirc_pa,
            dp_buffer_stall_pa: th.dp_buffer_stall_pa,
            p_atm_pa: th.p_atm_pa,
            pump_pa: p.pump.as_ref().map(|h| (h.p_tank_low_pa(), h.p_tank_high_pa())),
            stall: (p.stall.window_s, p.stall.min_progress_pa, p.stall.phase_timeout_s),
            sample_rate_hz: p.sample_rate_hz,
            heartbeat_timeout_ms: p.heartbeat_timeout_ms,
        })
    }

    /// The layout this message describes (counts beyond the arrays are an error).
    pub fn layout(&self) -> Result<Layout, ConfigureError> {
        let n_chambers = count("chambers", self.n_chambers as usize, MAX_CHAMBERS)? as usize;
        let n_links = count("links", self.n_links as usize, MAX_LINKS)? as usize;
        let chambers = &self.chambers[..n_chambers];
        let mut groups: Vec<Vec<usize>> = Vec::new();
        for (c, ch) in chambers.iter().enumerate() {
            if let Some(g) = opt(ch.group) {
                if groups.len() <= g {
                    groups.resize(g + 1, Vec::new());
                }
                groups[g].push(c);
            }
        }
        Ok(Layout {
            chambers: chambers
                .iter()
                .map(|c| ChamberPorts {
                    sensor: c.sensor as usize,
                    inlet: c.inlet as usize,
                    outlet: c.outlet as usize,
                    buffer_outlet: opt(c.buffer_outlet),
                })
                .collect(),
            links: self.links[..n_links]
                .iter()
                .map(|k| Link {
                    from: k.from as usize,
                    to: k.to as usize,
                    valve: k.valve as usize,
                })
                .collect(),
            tank: self.tank as usize,
            buffer: opt(self.buffer),
            groups,
        })
    }

    /// The controller: the template on the layout, with the pump and stall rule, every
    /// threshold checked by the controller crate; and it must read no more sensors and drive
    /// no more valves than the sizes announced.
    pub fn controller(&self) -> Result<PhaseController, ConfigureError> {
        let layout = self.layout()?;
        let mechanism = Mechanism::from(self.mechanism);
        let th = Thresholds {
            p_high_pa: self.p_high_pa,
            p_low_pa: self.p_low_pa,
            dp_recirc_pa: self.dp_recirc_pa,
            dp_buffer_stall_pa: self.dp_buffer_stall_pa,
            p_atm_pa: self.p_atm_pa,
        };
        th.validate(mechanism)?;
        let pump = match self.pump_pa {
            Some((lo, hi)) => Some(PumpHysteresis::new(self.tank as usize, lo, hi)?),
            None => None,
        };
        let (window_s, min_progress_pa, phase_timeout_s) = self.stall;
        let ctl = PhaseController::from_template(mechanism, &layout, &th)?
            .with_pump(pump)?
            .with_stall(StallConfig {
                window_s,
                min_progress_pa,
                phase_timeout_s,
            })?;
        if ctl.n_nodes() > self.n_sensors as usize {
            return Err(ConfigureError::TooMany {
                what: "sensors read by the layout",
                count: ctl.n_nodes(),
                max: self.n_sensors as usize,
            });
        }
        if ctl.n_valves() > self.n_valves as usize {
            return Err(ConfigureError::TooMany {
                what: "valves driven by the layout",
                count: ctl.n_valves(),
                max: self.n_valves as usize,
            });
        }
        Ok(ctl)
    }
}

/// The valve bit mask of `valves` (at most [`MAX_VALVES`]; the rest are ignored).
pub fn valve_mask(valves: &[bool]) -> u16 {
    valves
        .iter()
        .take(MAX_VALVES)
        .enumerate()
        .fold(0, |m, (i, &on)| if on { m | 1 << i } else { m })
}

/// Writes the bits of `mask` into `valves`.
pub fn set_valves(mask: u16, valves: &mut [bool]) {
    for (i, v) in valves.iter_mut().take(MAX_VALVES).enumerate() {
        *v = mask & (1 << i) != 0;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{MAX_FRAME, Message, decode_frame, encode};

    fn double_bellows() -> Layout {
        // The Double Bellows of the paper: chambers 0, 1 (sensors 0, 1), tank 2, buffer 3;
        // inlets 0, 1, outlets 2, 3, link 4, buffer outlets 5, 6.
        Layout {
            chambers: alloc::vec![
                ChamberPorts {
                    sensor: 0,
                    inlet: 0,
                    outlet: 2,
                    buffer_outlet: Some(5)
                },
                ChamberPorts {
                    sensor: 1,
                    inlet: 1,
                    outlet: 3,
                    buffer_outlet: Some(6)
                },
            ],
            links: alloc::vec![Link {
                from: 0,
                to: 1,
                valve: 4
            }],
            tank: 2,
            buffer: Some(3),
            groups: alloc::vec![alloc::vec![1], alloc::vec![0]],
        }
    }

    #[test]
    fn the_board_builds_the_controller_the_host_has() {
        let layout = double_bellows();
        for m in Mechanism::ALL {
            let th = Thresholds::from_gauge_kpa(75.0, 10.0, 10.0);
            let pump = Some(PumpHysteresis::from_gauge_kpa(2, 120.0, 125.0).unwrap());
            let stall = StallConfig {
                window_s: 2.0,
                min_progress_pa: 150.0,
                phase_timeout_s: f64::INFINITY,
            };
            let host = PhaseController::from_template(m, &layout, &th)
                .unwrap()
                .with_pump(pump.clone())
                .unwrap()
                .with_stall(stall)
                .unwrap();
            let prog = Program {
                mechanism: m,
                layout: &layout,
                thresholds: th,
                pump,
                stall,
                n_sensors: 4,
                n_valves: 7,
                sample_rate_hz: 1000.0,
                heartbeat_timeout_ms: 100,
            };
            let msg = Message::Configure(Configure::new(&prog).unwrap());
            let mut out = [0u8; MAX_FRAME];
            let n = encode(&msg, &mut out).unwrap();
            let Ok(Message::Configure(back)) = decode_frame(&out[..n - 1]) else {
                panic!()
            };
            let board = back.controller().unwrap();
            assert_eq!(board.phases(), host.phases(), "{m}");
            assert_eq!(board.pump(), host.pump());
            assert_eq!(board.stall_config(), host.stall_config());
            assert_eq!(back.layout().unwrap(), layout);
        }
    }

    #[test]
    fn a_layout_beyond_the_announced_sizes_is_refused() {
        let layout = double_bellows();
        let prog = Program {
            mechanism: Mechanism::Dido,
            layout: &layout,
            thresholds: Thresholds::from_gauge_kpa(75.0, 10.0, 10.0),
            pump: None,
            stall: StallConfig::default(),
            n_sensors: 2,
            n_valves: 7,
            sample_rate_hz: 1000.0,
            heartbeat_timeout_ms: 100,
        };
        let err = Configure::new(&prog).unwrap().controller().unwrap_err();
        assert!(
            matches!(err, ConfigureError::TooMany { count: 4, max: 2, .. }),
            "{err:?}"
        );
    }

    #[test]
    fn valve_masks_round_trip() {
        let v = [true, false, false, true, true];
        let mut back = [false; 5];
        set_valves(valve_mask(&v), &mut back);
        assert_eq!(back, v);
        assert_eq!(valve_mask(&v), 0b11001);
    }
}
