//! The firmware under qemu (issue 11): `airloop hil` against `airloop run`, and the board's
//! fail-safe and bad-frame handling over its UART.
//!
//! These need qemu-system-arm and the firmware ELF; `cargo xtask test` builds it, installs
//! qemu and sets `AIRLOOP_FIRMWARE` (and fails under `CI=true` when it cannot). A plain
//! `cargo test` without it prints why and passes.

use std::io::{Read, Write};
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::sync::mpsc::{Receiver, channel};
use std::sync::{Mutex, MutexGuard};
use std::time::{Duration, Instant};

use airloop_control::{ChamberPorts, Layout, Mechanism, PumpHysteresis, StallConfig, Thresholds};
use airloop_wire::{self as wire, Message, flags};
use serde_json::Value;

fn firmware() -> Option<PathBuf> {
    match std::env::var_os("AIRLOOP_FIRMWARE") {
        Some(p) => Some(PathBuf::from(p)),
        None => {
            println!("skipping: AIRLOOP_FIRMWARE not set (`cargo xtask test` builds the firmware and sets it)");
            None
        }
    }
}

/// Held by each test that boots qemu. `hil_under_qemu_matches_run` keeps both cores busy with
/// two emulated boards. Beside them, the real-time run over a pseudo-terminal waited more than
/// 10 s for one answer in 2 of 12 tries, and fell into the board's fail-safe in most (its 3 s
/// took 8-84 s); alone, it took 9-12 s with no fail-safe. The fail-safe test times the
/// board's heartbeat too.
static QEMU: Mutex<()> = Mutex::new(());

fn one_qemu_at_a_time() -> MutexGuard<'static, ()> {
    // A test that failed while holding it leaves nothing for the next to undo.
    QEMU.lock().unwrap_or_else(|e| e.into_inner())
}

fn airloop(args: &[&str]) -> Value {
    let o = Command::new(env!("CARGO_BIN_EXE_airloop"))
        .arg("--json")
        .args(args)
        .output()
        .unwrap();
    assert!(
        o.status.success(),
        "airloop {args:?}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    let v: Value = serde_json::from_slice(&o.stdout).unwrap();
    v["results"][0].clone()
}

fn within(a: &Value, b: &Value, key: &str, rel: f64) {
    let (x, y) = (a[key].as_f64().unwrap(), b[key].as_f64().unwrap());
    assert!((x / y - 1.0).abs() <= rel, "{key}: hil {x} vs run {y}");
}

/// IEAR and DIDO on the Double Bellows for 60 s: the firmware gives the cycles of the
/// simulated controller, and the log it leaves gives f, P and e within 0.5 % of `run`.
/// (They should agree to round-off: the same controller code sees the same f64 pressures at
/// the same sample times; 0.5 % is the bound, which a wrong sample, a lost frame or a
/// command applied one sample late would exceed over ~45 cycles.)
#[test]
fn hil_under_qemu_matches_run() {
    let Some(fw) = firmware() else { return };
    let _qemu = one_qemu_at_a_time();
    let dir = std::env::temp_dir().join(format!("airloop-hil-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let jobs: Vec<_> = ["iear", "dido"]
        .into_iter()
        .map(|m| {
            let fw = fw.clone();
            let log = dir.join(format!("{m}.csv"));
            std::thread::spawn(move || {
                let fw = fw.to_str().unwrap();
                let log_s = log.to_str().unwrap();
                let t = Instant::now();
                let hil = airloop(&[
                    "hil",
                    "double_bellows",
                    "--mechanism",
                    m,
                    "--duration",
                    "60s",
                    "--qemu",
                    fw,
                    "--log",
                    log_s,
                ]);
                println!("{m}: hil 60 s in {:.1} s wall", t.elapsed().as_secs_f64());
                let run = airloop(&["run", "double_bellows", "--mechanism", m, "--duration", "60s"]);
                let measured = airloop(&["analyze", log_s]);
                (m, hil, run, measured)
            })
        })
        .collect();
    for j in jobs {
        let (m, hil, run, measured) = j.join().unwrap();
        assert_eq!(hil["cycles"], run["cycles"], "{m}: cycles");
        assert_eq!(hil["stalled"], Value::Bool(false), "{m}");
        assert_eq!(hil["board_bad_frames"], 0, "{m}");
        assert_eq!(hil["host_bad_frames"], 0, "{m}");
        for key in ["frequency_hz", "power_w", "energy_mwh_per_cycle"] {
            within(&measured, &run, key, 5e-3);
        }
        println!("{m}: worst update {} instructions", hil["update_max_instructions"]);
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// qemu with the firmware, its UART on a pipe.
struct Board {
    child: Child,
    rx: Receiver<Result<Message, wire::FrameError>>,
}

impl Board {
    fn boot(fw: &std::path::Path) -> Self {
        let mut child = Command::new("qemu-system-arm")
            .args(["-M", "mps2-an386", "-nographic", "-monitor", "none", "-serial", "stdio"])
            .args(["-icount", "shift=0", "-kernel"])
            .arg(fw)
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::null())
            .spawn()
            .expect("qemu-system-arm");
        let mut out = child.stdout.take().unwrap();
        let (tx, rx) = channel();
        std::thread::spawn(move || {
            let mut d = wire::Decoder::new();
            let mut b = [0u8; 256];
            while let Ok(n @ 1..) = out.read(&mut b) {
                for &x in &b[..n] {
                    if let Some(r) = d.push(x)
                        && tx.send(r).is_err()
                    {
                        return;
                    }
                }
            }
        });
        Board { child, rx }
    }

    fn write(&mut self, bytes: &[u8]) {
        let stdin = self.child.stdin.as_mut().unwrap();
        stdin.write_all(bytes).unwrap();
        stdin.flush().unwrap();
    }

    fn send(&mut self, msg: &Message) {
        let mut out = [0u8; wire::MAX_FRAME];
        let n = wire::encode(msg, &mut out).unwrap();
        self.write(&out[..n]);
    }

    /// The next Status (Commands before it are returned too).
    fn until_status(&self, wait: Duration) -> (Vec<wire::Commands>, wire::Status) {
        let deadline = Instant::now() + wait;
        let mut cmds = Vec::new();
        loop {
            let left = deadline.saturating_duration_since(Instant::now());
            match self.rx.recv_timeout(left).expect("the board answers") {
                Ok(Message::Status(s)) => return (cmds, s),
                Ok(Message::Commands(c)) => cmds.push(c),
                other => panic!("unexpected {other:?}"),
            }
        }
    }
}

impl Drop for Board {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

fn two_chambers(timeout_ms: u32) -> wire::Configure {
    // Sensors 0, 1 chambers, 2 tank; valves 0, 1 inlets, 2, 3 outlets.
    let layout = Layout {
        chambers: vec![
            ChamberPorts {
                sensor: 0,
                inlet: 0,
                outlet: 2,
                buffer_outlet: None,
            },
            ChamberPorts {
                sensor: 1,
                inlet: 1,
                outlet: 3,
                buffer_outlet: None,
            },
        ],
        tank: 2,
        ..Layout::default()
    };
    wire::Configure::new(&wire::Program {
        mechanism: Mechanism::Dido,
        layout: &layout,
        thresholds: Thresholds::from_gauge_kpa(75.0, 10.0, 10.0),
        pump: Some(PumpHysteresis::from_gauge_kpa(2, 120.0, 125.0).unwrap()),
        stall: StallConfig::default(),
        n_sensors: 3,
        n_valves: 4,
        sample_rate_hz: 1000.0,
        heartbeat_timeout_ms: timeout_ms,
    })
    .unwrap()
}

/// A missing heartbeat closes every valve and stops the pump; bad frames are dropped and
/// counted; a sample out of range holds the valves closed; the host coming back resumes.
#[test]
fn the_board_fails_safe_and_counts_bad_frames() {
    let Some(fw) = firmware() else { return };
    let _qemu = one_qemu_at_a_time();
    let mut b = Board::boot(&fw);
    let wait = Duration::from_secs(10);
    b.send(&Message::Configure(two_chambers(50)));
    let (_, s) = b.until_status(wait);
    assert_eq!(s.flags, 0, "configured: {s:?}");

    // Chambers at the atmosphere, tank below 120 kPa gauge: inlet 0 opens, the pump runs.
    let atm = 101_325.0;
    let p = [atm, atm, atm + 110e3];
    let sample = |seq: u32, p: &[f64]| Message::Sample(wire::Sample::new(seq, seq as f64 * 1e-3, p).unwrap());
    b.send(&sample(0, &p));
    let (c, s) = b.until_status(wait);
    assert_eq!(
        c,
        vec![wire::Commands {
            seq: 0,
            valves: 0b0001,
            pump: true
        }]
    );
    assert_eq!((s.phase, s.bad_frames, s.failsafes), (0, 0, 0));

    // Garbage, a frame with a flipped bit, then a good sample: two bad frames, still running.
    b.write(&[0x55, 0x13, 0xFF, 0x00]);
    let mut bent = [0u8; wire::MAX_FRAME];
    let n = wire::encode(&sample(1, &p), &mut bent).unwrap();
    bent[3] ^= 0x04;
    b.write(&bent[..n]);
    b.send(&sample(2, &p));
    let (c, s) = b.until_status(wait);
    assert_eq!(
        c,
        vec![wire::Commands {
            seq: 2,
            valves: 0b0001,
            pump: true
        }]
    );
    assert_eq!(s.bad_frames, 2);

    // A sensor reading NaN: valves held closed, pump off, flagged.
    b.send(&sample(3, &[atm, f64::NAN, atm + 110e3]));
    let (c, s) = b.until_status(wait);
    assert_eq!(
        c,
        vec![wire::Commands {
            seq: 3,
            valves: 0,
            pump: false
        }]
    );
    assert_eq!(s.flags, flags::BAD_SAMPLE);

    // The host goes quiet with inlet 0 open: after 50 ms of board time, all closed.
    b.send(&sample(4, &p));
    let (c, _) = b.until_status(wait);
    assert_eq!(c[0].valves, 0b0001);
    let quiet = Instant::now();
    let (c, s) = b.until_status(wait);
    assert!(quiet.elapsed() >= Duration::from_millis(50), "{:?}", quiet.elapsed());
    assert_eq!(
        c,
        vec![wire::Commands {
            seq: 4,
            valves: 0,
            pump: false
        }]
    );
    assert_eq!(s.flags & flags::FAILSAFE, flags::FAILSAFE);
    assert_eq!(s.failsafes, 1);

    // Back: the next sample runs the controller again.
    b.send(&sample(5, &p));
    let (c, s) = b.until_status(wait);
    assert_eq!(
        c,
        vec![wire::Commands {
            seq: 5,
            valves: 0b0001,
            pump: true
        }]
    );
    assert_eq!(s.flags & flags::FAILSAFE, 0);
}

/// The controller as an M4F would run it in single precision: sensor values, time and
/// thresholds rounded to f32 before the f64 arithmetic (the comparisons are then those of
/// f32 values).
#[derive(Clone)]
struct F32Controller(airloop_control::PhaseController, Vec<f64>);

impl airloop_control::Controller for F32Controller {
    fn update(&mut self, t_s: f64, p_abs_pa: &[f64], cmd: &mut airloop_control::Commands) {
        for (q, p) in self.1.iter_mut().zip(p_abs_pa) {
            *q = *p as f32 as f64;
        }
        self.0.update(t_s as f32 as f64, &self.1, cmd);
    }
    fn watch(&self, out: &mut Vec<airloop_control::Condition>) {
        self.0.watch(out)
    }
    fn status(&self) -> airloop_control::Status {
        self.0.status()
    }
    fn next_deadline(&self, t_s: f64) -> Option<f64> {
        self.0.next_deadline(t_s)
    }
    fn sizes(&self) -> Option<(usize, usize)> {
        self.0.sizes()
    }
}

/// Would f32 change a result? On the Double Bellows for 60 s under IEAR and DIDO: the same
/// cycles, each ending at the same sample. (The paper's thresholds, 176 325 Pa, 111 325 Pa,
/// 10 000 Pa, are integers below 2^24, exact in f32; a pressure rounded to f32 moves by at most
/// 0.008 Pa at 176 kPa, while a chamber moves ~100 Pa per 1 ms sample near a threshold, so a
/// crossing moves by a sample only if a sample lands within 0.008 Pa of the threshold.)
#[test]
fn f32_sensor_values_and_thresholds_change_no_cycle() {
    use airloop_engine::reference::{double_bellows_layout, double_bellows_s14};
    use airloop_engine::{Cosim, Options};
    let net = double_bellows_s14();
    let opts = Options {
        duration_s: 60.0,
        keep_cycle_times: true,
        ..Options::default()
    };
    for m in [Mechanism::Iear, Mechanism::Dido] {
        let th = Thresholds::from_gauge_kpa(75.0, 10.0, 10.0);
        let f32th = Thresholds {
            p_high_pa: th.p_high_pa as f32 as f64,
            p_low_pa: th.p_low_pa as f32 as f64,
            dp_recirc_pa: th.dp_recirc_pa as f32 as f64,
            dp_buffer_stall_pa: th.dp_buffer_stall_pa as f32 as f64,
            p_atm_pa: th.p_atm_pa as f32 as f64,
        };
        let layout = double_bellows_layout();
        let build = |th: &Thresholds| airloop_control::PhaseController::from_template(m, &layout, th).unwrap();
        let mut c64 = build(&th);
        let mut c32 = F32Controller(build(&f32th), vec![0.0; net.nodes.len()]);
        let mut cs = Cosim::with_controller(&net, &mut c64, &opts).unwrap();
        cs.step_to(60.0).unwrap();
        let e64 = cs.cycle_ends().to_vec();
        let mut cs = Cosim::with_controller(&net, &mut c32, &opts).unwrap();
        cs.step_to(60.0).unwrap();
        let e32 = cs.cycle_ends().to_vec();
        assert!(e64.len() >= 30, "{m}: {} cycles", e64.len());
        assert_eq!(e32.len(), e64.len(), "{m}: cycles");
        for (a, b) in e32.iter().zip(&e64) {
            assert!(
                (a - b).abs() < 0.5e-3,
                "{m}: a cycle ends at {a} s in f32, {b} s in f64"
            );
        }
    }
}

/// `--port` in real time against the firmware under qemu on a pseudo-terminal (what a USB
/// serial board looks like to the host): the same cycles as `run`, and the sample period
/// measured.
#[test]
fn hil_on_a_port_in_real_time() {
    let Some(fw) = firmware() else { return };
    let _qemu = one_qemu_at_a_time();
    let mut child = Command::new("qemu-system-arm")
        .args(["-M", "mps2-an386", "-nographic", "-monitor", "none", "-serial", "pty"])
        .args(["-icount", "shift=0", "-kernel"])
        .arg(&fw)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("qemu-system-arm");
    let (tx, rx) = channel();
    for out in [
        Box::new(child.stdout.take().unwrap()) as Box<dyn Read + Send>,
        Box::new(child.stderr.take().unwrap()),
    ] {
        let tx = tx.clone();
        std::thread::spawn(move || {
            use std::io::BufRead;
            for line in std::io::BufReader::new(out).lines().map_while(|l| l.ok()) {
                // "char device redirected to /dev/pts/3 (label serial0)"
                if let Some(p) = line.split_whitespace().find(|w| w.starts_with("/dev/")) {
                    let _ = tx.send(p.to_string());
                }
            }
        });
    }
    let pty = rx.recv_timeout(Duration::from_secs(10)).expect("qemu names its pty");
    let hil = airloop(&[
        "hil",
        "double_bellows",
        "--mechanism",
        "iear",
        "--duration",
        "3s",
        "--port",
        &pty,
        // The machine's neighbours can still hold a frame in qemu for seconds; what this
        // test checks (the cycles, the pacing) does not depend on how long a wait lasts.
        "--timeout",
        "120s",
    ]);
    let _ = child.kill();
    let _ = child.wait();
    let run = airloop(&["run", "double_bellows", "--mechanism", "iear", "--duration", "3s"]);
    assert_eq!(hil["cycles"], run["cycles"]);
    assert_eq!(hil["samples"], 3001);
    assert_eq!(hil["board_bad_frames"], 0);
    // Paced in real time: 3 s of samples cannot take less than 3 s. (The periods themselves
    // depend on the machine's load, so they are reported, not bounded: on the loaded 2-core
    // development machine p50 was 0.99 ms alone, 1.9 ms beside two other qemu runs.)
    assert!(hil["wall_s"].as_f64().unwrap() >= 3.0, "{hil}");
    let q = |k: &str| hil["period_ms"][k].as_f64().unwrap();
    assert!(0.0 < q("p50") && q("p50") <= q("p99") && q("p99") <= q("max"), "{hil}");
    println!("--port over a pty: sample period {}", hil["period_ms"]);
}

/// A port that is not there is an error naming it, at once.
#[test]
fn a_missing_port_is_named() {
    let o = Command::new(env!("CARGO_BIN_EXE_airloop"))
        .args(["hil", "double_bellows", "--port", "/dev/airloop-no-such-port"])
        .output()
        .unwrap();
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("serial port '/dev/airloop-no-such-port'"), "{err}");
}
