//! `airloop drive --port PATH --board SYSTEM`: the host runs the controller for a board that
//! cannot (issue 11, docs/hardware.md "Driving a board from the host").
//!
//! The other direction of `airloop hil --port`: the board paces the loop. It sends a
//! [`wire::Sample`] of its sensors at its own rate (board time `t_s`); the host answers each
//! with the [`wire::Commands`] of the system's `PhaseController` (built as `airloop run` builds
//! it, [`System::controller`](airloop_config::System::controller)) for that sample. The log is
//! the measured-log CSV (or Parquet) `airloop analyze` reads.
//!
//! `board-emulator SYSTEM --pty` (hidden) is such a board: the system's plant
//! (`Cosim::plant_only`) behind a pseudo-terminal, stepped in real time, which the tests drive.

use std::io::Write;
use std::path::PathBuf;
use std::time::{Duration, Instant};

use airloop_config::Program;
use airloop_control::{Commands, Controller, Mechanism};
use airloop_engine::{Cosim, Mode, Trace};
use airloop_wire::{self as wire, Message};
use clap::{Args, ValueEnum};
use serde::Serialize;

use super::hil::{Link, Periods, period_stats};
use super::{Result, RunSettings, checked_mechanisms, experiment_of, label, num, parse_mechanism, print_json};
use crate::trace_file;
use crate::units::{self, kpa};

const EXAMPLES: &str = "\
Examples:
  airloop drive --port /dev/ttyACM0 --board double_bellows --mechanism iear \\
      --duration 60s --log bench.csv
  airloop analyze bench.csv

The board streams its sensor samples (absolute Pa, board time) after the host's first
heartbeat and applies the valve and pump commands the host answers with; the protocol is
in docs/hardware.md.";

/// How often the host repeats its hello (a heartbeat) until the board streams: a board may
/// still be booting when the port opens (a USB board resets on open).
const HELLO_RETRY: Duration = Duration::from_millis(200);

#[derive(Args, Debug)]
#[command(after_help = EXAMPLES)]
pub struct DriveArgs {
    /// The board's serial port (or pseudo-terminal)
    #[arg(long, value_name = "PATH")]
    pub port: String,
    /// The system the board is wired as: an embedded name or a system file (its nodes are the
    /// board's sensors in order, its valves the board's valves, bit v of the command)
    #[arg(long, value_name = "SYSTEM")]
    pub board: String,
    /// Mechanism: dido, iear, eear, iear+eear [default: the system's controller]
    #[arg(long, value_parser = parse_mechanism)]
    pub mechanism: Option<Mechanism>,
    /// Inflation threshold p_high, gauge (Pa, kPa, bar), or absolute with `abs` [default: the system's]
    #[arg(long, value_name = "P", value_parser = units::pressure)]
    pub p_high: Option<units::Pressure>,
    /// IEAR recirculation stops when the chambers differ by Δp (Pa, kPa, bar) [default: the system's]
    #[arg(long, value_name = "P", value_parser = units::pressure_difference_pa)]
    pub dp: Option<f64>,
    #[command(flatten)]
    pub settings: RunSettings,
    /// Write the measured log (the `run --trace` pressure and command columns) to FILE.csv or FILE.parquet
    #[arg(long, value_name = "FILE.csv")]
    pub log: Option<PathBuf>,
    /// Longest wait for the board's answer or next sample, and longest run of out-of-range
    /// samples (valves held closed) before giving up (s, ms)
    #[arg(long, value_name = "T", value_parser = units::duration_s, default_value = "2s")]
    pub timeout: f64,
}

#[derive(Serialize)]
struct DriveRow {
    mechanism: String,
    cycles: u64,
    stalled: bool,
    samples: u64,
    /// Samples the board numbered but the host never got (sequence gaps).
    lost_samples: u64,
    /// Samples with a value out of range: the valves were held closed for them.
    bad_samples: u64,
    host_bad_frames: u32,
    wall_s: f64,
    /// Wall-clock period between samples arriving, ms.
    period_ms: Option<Periods>,
}

/// A port that is not there is named as such; one that does not open is most often busy.
fn open(port: &str, timeout_s: f64) -> Result<Link> {
    if !std::path::Path::new(port).exists() {
        return Err(format!("serial port '{port}': no such port").into());
    }
    Link::port(port, timeout_s).map_err(|e| format!("{e} (is another program using the port?)").into())
}

pub fn run(args: &DriveArgs, json: bool) -> Result<()> {
    if let Some(p) = &args.log {
        trace_file::check_path(p)?;
    }
    let system = crate::systems::load(&args.board)?;
    let program = match args.mechanism {
        Some(m) => Program::Template(m),
        None => system.default_program(),
    };
    if let Program::Template(m) = program {
        checked_mechanisms(&system, &[m])?;
    }
    let exp = experiment_of(&system, program, args.p_high, args.dp, &args.settings)?;
    if args.settings.events {
        return Err("drive acts at the board's samples; --events does not apply"
            .to_string()
            .into());
    }
    let mut ctl = system
        .controller(program, &exp.thresholds(&system))
        .map_err(|e| e.to_string())?;
    let net = &system.network;
    let (n_sensors, n_valves) = (net.nodes.len(), net.valves.len());
    if n_valves > wire::MAX_VALVES {
        return Err(format!(
            "system '{}' has {n_valves} valves; the wire protocol drives at most {}",
            system.name,
            wire::MAX_VALVES
        )
        .into());
    }
    let duration_s = exp.options.duration_s;

    let started = Instant::now();
    let mut link = open(&args.port, args.timeout)?;
    let timeout = link.timeout;
    // Hello: heartbeats until the board answers (a status) or streams (a sample).
    let give_up = Instant::now() + timeout;
    let mut hb = 0u32;
    let first = 'hello: loop {
        link.send(&Message::Heartbeat { seq: hb })?;
        hb = hb.wrapping_add(1);
        let retry = Instant::now() + HELLO_RETRY;
        while let Some(m) = link.recv_within(retry.saturating_duration_since(Instant::now()))? {
            match m {
                Message::Sample(s) => break 'hello s,
                Message::Status(s) if s.flags & wire::flags::UNCONFIGURED != 0 => {
                    return Err(format!(
                        "the board at '{}' runs the airloop firmware (it waits for a configuration): \
                         use `airloop hil --port`",
                        args.port
                    )
                    .into());
                }
                _ => {}
            }
        }
        if Instant::now() >= give_up {
            return Err(format!(
                "no answer from the board at '{}' within {} s (is it a board that streams samples?)",
                args.port,
                timeout.as_secs_f64()
            )
            .into());
        }
    };

    let mut trace = Trace::new(net);
    // The board reports pressures only: the model's columns stay out of the log.
    trace.volume_m3.clear();
    trace.theta_rad.clear();
    trace.gamma.clear();
    trace.passage_flow_kg_s.clear();
    let mut cmd = Commands::new(n_valves);
    let closed = Commands::new(n_valves);
    let (t0, seq0) = (first.t_s, first.seq);
    let mut sample = first;
    let mut arrived = vec![Instant::now()];
    let mut cycle_starts = Vec::new();
    let mut last_cycles = None;
    let (mut bad_samples, mut lost) = (0u64, 0u64);
    let mut last_seq = seq0;
    let mut last_t = f64::NEG_INFINITY;
    // First out-of-range sample of the running bad stretch: (wall time, sensor, value, t).
    let mut bad_since: Option<(Instant, usize, f64, f64)> = None;
    let outcome: Result<()> = loop {
        let t = sample.t_s - t0;
        if sample.n as usize != n_sensors {
            break Err(format!(
                "the board sends {} sensor values; system '{}' has {n_sensors} nodes (the board's sensors in order)",
                sample.n, system.name
            )
            .into());
        }
        // A broken sensor or a clock going backwards: the controller must not act on it.
        let bad = sample
            .pressures()
            .iter()
            .position(|&p| !(p > 0.0 && p <= wire::P_MAX_PA))
            .map(|i| (i, sample.p_pa[i]))
            .or_else(|| (!(t.is_finite() && t > last_t)).then_some((usize::MAX, t)));
        let applied = match bad {
            None => {
                bad_since = None;
                last_t = t;
                ctl.update(t, sample.pressures(), &mut cmd);
                let c = ctl.status().cycles;
                if last_cycles.is_some_and(|l| c > l) {
                    cycle_starts.push(t);
                }
                last_cycles = Some(c);
                &cmd
            }
            Some((i, v)) => {
                bad_samples += 1;
                let since = *bad_since.get_or_insert((Instant::now(), i, v, t));
                if since.0.elapsed() > timeout {
                    let what = match since.1 {
                        usize::MAX => format!("the board's time went from {} s to {} s", last_t, since.3),
                        i => format!(
                            "sensor {i} (node '{}') read {} Pa absolute at t = {} s; a pressure is in (0, {}] Pa",
                            net.nodes[i].name,
                            since.2,
                            num(since.3, 3),
                            wire::P_MAX_PA
                        ),
                    };
                    // Leave the board closed, not on the last good command.
                    let _ = link.send(&Message::Commands(wire::Commands {
                        seq: sample.seq,
                        valves: 0,
                        pump: false,
                    }));
                    break Err(format!(
                        "{what}; the valves were held closed for {} s, giving up",
                        timeout.as_secs_f64()
                    )
                    .into());
                }
                &closed
            }
        };
        if let Err(e) = link.send(&Message::Commands(wire::Commands {
            seq: sample.seq,
            valves: wire::valve_mask(&applied.valves),
            pump: applied.pump,
        })) {
            break Err(e);
        }
        trace.t_s.push(t.max(last_t));
        for (col, p) in trace.p_abs_pa.iter_mut().zip(sample.pressures()) {
            col.push(*p);
        }
        for (col, c) in trace.command.iter_mut().zip(&applied.valves) {
            col.push(*c);
        }
        trace.pump_on.push(applied.pump);
        if t >= duration_s - 1e-9 {
            break Ok(());
        }
        sample = loop {
            match link.recv_within(timeout) {
                Ok(Some(Message::Sample(s))) => break Ok(s),
                Ok(Some(_)) => {}
                Ok(None) => {
                    break Err(format!(
                        "the board stopped sending samples: none within {} s after t = {} s",
                        timeout.as_secs_f64(),
                        num(t, 3)
                    ));
                }
                Err(e) => break Err(e.to_string()),
            }
        }?;
        arrived.push(Instant::now());
        lost += u64::from(sample.seq.wrapping_sub(last_seq).saturating_sub(1));
        last_seq = sample.seq;
    };
    // The end of a run leaves the board closed (its own heartbeat watchdog would too).
    let _ = link.send(&Message::Commands(wire::Commands {
        seq: last_seq,
        valves: 0,
        pump: false,
    }));
    // The log is written on an error too: it shows what led to it.
    if let Some(path) = &args.log
        && !trace.t_s.is_empty()
    {
        trace_file::write(path, &trace, net.air.p_atm_pa, &cycle_starts)?;
        eprintln!("wrote {}", path.display());
    }
    outcome?;
    let status = ctl.status();
    let mechanism = match program {
        Program::Template(m) => m.as_str().to_string(),
        Program::Custom => "custom".into(),
    };
    let row = DriveRow {
        mechanism,
        cycles: status.cycles,
        stalled: status.stall.is_some(),
        samples: trace.t_s.len() as u64,
        lost_samples: lost,
        bad_samples,
        host_bad_frames: link.host_bad_frames,
        wall_s: started.elapsed().as_secs_f64(),
        period_ms: period_stats(&arrived),
    };
    if json {
        return print_json(&system.name, std::slice::from_ref(&row));
    }
    println!(
        "{} driving the board at {} as {}: p_high = {} kPa, p_low = {} kPa, {} s, {} cycles",
        label(&row.mechanism),
        args.port,
        system.name,
        kpa(exp.p_high_pa),
        kpa(exp.p_low_pa),
        duration_s,
        row.cycles
    );
    if let Some(s) = &status.stall {
        println!("  STALLED in phase {} at {} s", s.phase, num(s.t_s, 3));
    }
    println!("  samples             {} ({} lost)", row.samples, row.lost_samples);
    println!("  out of range        {} (valves held closed)", row.bad_samples);
    println!("  bad frames          {} at the host", row.host_bad_frames);
    println!("  wall time           {} s", num(row.wall_s, 1));
    if let Some(p) = row.period_ms {
        println!(
            "  sample period       p50 {} ms, p99 {} ms, max {} ms",
            num(p.p50, 3),
            num(p.p99, 3),
            num(p.max, 3)
        );
    }
    Ok(())
}

/// What a [`board-emulator`](EmulatorArgs) does wrong on purpose, to test the host's errors.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum Fault {
    /// Never answers.
    Mute,
    /// Speaks protocol version VERSION + 1.
    Version,
    /// Sensor 0 reads 0 Pa absolute from t = 0.5 s on.
    OutOfRange,
}

/// `airloop board-emulator SYSTEM --pty` (hidden): a board for `drive`, the system's plant on a
/// pseudo-terminal in real time. Prints the terminal's path on the first line of stdout.
#[derive(Args, Debug)]
pub struct EmulatorArgs {
    pub system: String,
    /// Serve on a new pseudo-terminal (the only transport)
    #[arg(long, required = true)]
    pub pty: bool,
    /// Misbehave on purpose
    #[arg(long, value_enum)]
    pub fault: Option<Fault>,
    #[command(flatten)]
    pub settings: RunSettings,
}

/// Board time without a host frame after which the emulated board closes its valves (the
/// firmware's heartbeat rule), and after which it gives up on the host altogether.
const EMU_FAILSAFE: Duration = Duration::from_millis(500);
const EMU_GIVE_UP: Duration = Duration::from_secs(30);
/// Longest wait of the emulator for the answer to a sample before it steps on with the
/// commands it has.
const EMU_ANSWER_WAIT: Duration = Duration::from_millis(50);
/// Longest emulated run, s of board time.
const EMU_MAX_S: f64 = 600.0;

pub fn emulate(args: &EmulatorArgs) -> Result<()> {
    let system = crate::systems::load(&args.system)?;
    let exp = experiment_of(&system, system.default_program(), None, None, &args.settings)?;
    let Mode::Sampled { rate_hz } = exp.options.mode else {
        return Err("the board samples at the system's rate; --events does not apply"
            .to_string()
            .into());
    };
    let net = &system.network;
    let mut opts = exp.options.clone();
    opts.record_hz = None;
    // The plant runs until the host leaves, for at most this long.
    opts.duration_s = EMU_MAX_S;
    let mut cs = Cosim::plant_only(net, &opts).map_err(|e| e.to_string())?;
    let (mut master, slave) = serialport::TTYPort::pair().map_err(|e| format!("cannot open a pseudo-terminal: {e}"))?;
    let name = serialport::SerialPort::name(&slave).ok_or_else(|| "the pseudo-terminal has no name".to_string())?;
    let rx = master.try_clone_native().map_err(|e| e.to_string())?;
    let mut link = Link::over(None, Box::new(std::io::sink()), Box::new(rx), EMU_GIVE_UP.as_secs_f64());
    println!("{name}");
    std::io::stdout().flush().map_err(|e| e.to_string())?;
    let version = match args.fault {
        Some(Fault::Version) => wire::VERSION.wrapping_add(1),
        _ => wire::VERSION,
    };
    let mut send = |msg: &Message| -> Result<()> {
        let mut out = [0u8; wire::MAX_FRAME];
        let n = wire::encode_as(version, msg, &mut out).ok_or_else(|| "a message does not fit a frame".to_string())?;
        master
            .write_all(&out[..n])
            .map_err(|e| format!("pseudo-terminal: {e}").into())
    };
    let status = |seq| {
        Message::Status(wire::Status {
            seq,
            phase: 0,
            cycles: 0,
            cycle_start_s: 0.0,
            stall: None,
            bad_frames: 0,
            failsafes: 0,
            flags: 0,
            update_max_ticks: 0,
        })
    };
    // Wait for the host's hello.
    loop {
        match link.recv_within(EMU_GIVE_UP) {
            Ok(Some(Message::Heartbeat { seq })) => {
                if args.fault != Some(Fault::Mute) {
                    send(&status(seq))?;
                    break;
                }
            }
            Ok(Some(_)) => {}
            Ok(None) | Err(_) => return Ok(()),
        }
    }
    let mut cmd = Commands::new(net.valves.len());
    let mut heard = Instant::now();
    let clock0 = Instant::now();
    let mut p = vec![0.0; net.nodes.len()];
    let n = (EMU_MAX_S * rate_hz) as u64;
    for k in 0..n {
        let t = k as f64 / rate_hz;
        let due = clock0 + Duration::from_secs_f64(t);
        if let Some(wait) = due.checked_duration_since(Instant::now()) {
            std::thread::sleep(wait);
        }
        p.copy_from_slice(cs.pressures());
        if args.fault == Some(Fault::OutOfRange) && t >= 0.5 {
            p[0] = 0.0;
        }
        let sample = wire::Sample::new(k as u32, t, &p).ok_or_else(|| "too many sensors".to_string())?;
        send(&Message::Sample(sample))?;
        // The answer to this sample holds from t. A real board applies the latest commands it
        // has at its next sample; the emulator waits for this one (up to EMU_ANSWER_WAIT), so
        // that load on a test machine delays the run instead of changing it.
        let until = Instant::now() + EMU_ANSWER_WAIT;
        loop {
            match link.recv_within(until.saturating_duration_since(Instant::now())) {
                Ok(Some(m)) => {
                    heard = Instant::now();
                    match m {
                        Message::Commands(c) => {
                            wire::set_valves(c.valves, &mut cmd.valves);
                            cmd.pump = c.pump;
                            if c.seq == k as u32 {
                                break;
                            }
                        }
                        Message::Heartbeat { seq } => send(&status(seq))?,
                        _ => {}
                    }
                }
                Ok(None) => break,
                Err(_) => return Ok(()),
            }
        }
        if heard.elapsed() > EMU_FAILSAFE {
            cmd = Commands::new(net.valves.len());
        }
        if heard.elapsed() > EMU_GIVE_UP {
            return Ok(());
        }
        cs.set_commands(&cmd).map_err(|e| e.to_string())?;
        cs.step_to((k + 1) as f64 / rate_hz).map_err(|e| e.to_string())?;
    }
    Ok(())
}
