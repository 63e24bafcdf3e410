//! `airloop drive` (issue 11) end to end in real time, against the hidden `airloop
//! board-emulator`: the Double Bellows plant behind the wire protocol on a pseudo-terminal.
//! Both are separate processes, so the test sees what a bench sees: a port, bytes, a clock.

use std::io::{BufRead, BufReader};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

use serde_json::Value;

const BIN: &str = env!("CARGO_BIN_EXE_airloop");

/// A running emulator and its pseudo-terminal; killed (by its own handle) when dropped.
struct Board {
    child: Child,
    pty: String,
}

impl Board {
    fn start(fault: Option<&str>) -> Self {
        let mut cmd = Command::new(BIN);
        cmd.args(["board-emulator", "double_bellows", "--pty"]);
        if let Some(f) = fault {
            cmd.args(["--fault", f]);
        }
        let mut child = cmd
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .spawn()
            .unwrap();
        let mut line = String::new();
        BufReader::new(child.stdout.take().unwrap())
            .read_line(&mut line)
            .unwrap();
        let pty = line.trim().to_string();
        assert!(pty.starts_with("/dev/"), "emulator printed {line:?}");
        Board { child, pty }
    }
}

impl Drop for Board {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

fn airloop(args: &[&str]) -> Output {
    Command::new(BIN).args(args).output().unwrap()
}

fn json(args: &[&str]) -> Value {
    let o = Command::new(BIN).arg("--json").args(args).output().unwrap();
    assert!(
        o.status.success(),
        "airloop {args:?}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    let v: Value = serde_json::from_slice(&o.stdout).unwrap();
    v["results"][0].clone()
}

/// 4 s of IEAR on the Double Bellows driven in real time: the log `drive` writes is a
/// measured log `analyze` reads, with cycles, and its f is that of `airloop run` within 10 %.
///
/// Why 10 %: the emulated board waits up to 50 ms for the answer to each sample before it
/// steps on with the commands it has, so only an answer later than that (a process descheduled
/// on a loaded machine) applies a command a sample late; that shifts one threshold crossing by
/// 1 ms in an ~830 ms cycle, and even tens of such samples move f by a few percent, while a
/// wrong controller (another mechanism, thresholds, valve order, a swapped sensor) moves it by
/// far more or stops the cycling. Measured: f equal to `run`'s to all digits, alone and beside
/// three busy loops on the 2-core development machine.
/// The port is also busy while `drive` holds it: a second `drive` is refused at once.
#[test]
fn drive_the_emulated_board_in_real_time() {
    let board = Board::start(None);
    let dir = std::env::temp_dir().join(format!("airloop-drive-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let log = dir.join("drive.csv");
    let log_s = log.to_str().unwrap().to_string();
    let pty = board.pty.clone();
    let t = Instant::now();
    let driver = std::thread::spawn(move || {
        json(&[
            "drive",
            "--port",
            &pty,
            "--board",
            "double_bellows",
            "--mechanism",
            "iear",
            "--duration",
            "4s",
            "--log",
            &log_s,
        ])
    });
    std::thread::sleep(Duration::from_millis(1000));
    let busy = airloop(&["drive", "--port", &board.pty, "--board", "double_bellows"]);
    assert!(!busy.status.success());
    let err = String::from_utf8_lossy(&busy.stderr);
    assert!(
        err.contains(&format!("serial port '{}'", board.pty)) && err.contains("another program"),
        "{err}"
    );
    let drive = driver.join().unwrap();
    // Paced by the board's clock: 4 s of samples cannot come in less than 4 s.
    assert!(t.elapsed() >= Duration::from_secs(4), "{drive}");
    assert_eq!(drive["samples"], 4001, "{drive}");
    assert_eq!(drive["bad_samples"], 0, "{drive}");
    assert!(drive["cycles"].as_u64().unwrap() > 0, "{drive}");

    // A bench log has no power columns: analyze is told the pump's power.
    let got = json(&["analyze", &log.to_string_lossy(), "--pump-power", "10W"]);
    let run = json(&["run", "double_bellows", "--mechanism", "iear", "--duration", "4s"]);
    assert!(got["cycles"].as_u64().unwrap() >= 2, "{got}");
    let (f, f_run) = (
        got["frequency_hz"].as_f64().unwrap(),
        run["frequency_hz"].as_f64().unwrap(),
    );
    assert!((f / f_run - 1.0).abs() <= 0.10, "drive f {f} Hz vs run {f_run} Hz");
    println!("drive f {f} Hz, run f {f_run} Hz; periods {}", drive["period_ms"]);
    let _ = std::fs::remove_dir_all(&dir);
}

/// Each bad condition ends `drive` with a message, within a bounded time, never a hang.
#[test]
fn bad_boards_are_errors_not_hangs() {
    let missing = airloop(&[
        "drive",
        "--port",
        "/dev/airloop-no-such-port",
        "--board",
        "double_bellows",
    ]);
    assert!(!missing.status.success());
    let err = String::from_utf8_lossy(&missing.stderr);
    assert!(
        err.contains("serial port '/dev/airloop-no-such-port': no such port"),
        "{err}"
    );

    let dir = std::env::temp_dir().join(format!("airloop-drive-bad-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let jobs: Vec<_> = [
        ("mute", "no answer from the board"),
        ("version", "protocol version 2, this host version 1"),
        ("out-of-range", "sensor 0 (node"),
    ]
    .into_iter()
    .map(|(fault, want)| {
        let log = dir.join(format!("{fault}.csv"));
        std::thread::spawn(move || {
            let board = Board::start(Some(fault));
            let t = Instant::now();
            let o = airloop(&[
                "drive",
                "--port",
                &board.pty,
                "--board",
                "double_bellows",
                "--duration",
                "60s",
                "--timeout",
                "1s",
                "--log",
                log.to_str().unwrap(),
            ]);
            let took = t.elapsed();
            let err = String::from_utf8_lossy(&o.stderr).to_string();
            assert!(!o.status.success(), "{fault}: {err}");
            assert!(err.contains(want), "{fault}: {err}");
            // 1 s timeout; the rest is slack for a loaded machine.
            assert!(took < Duration::from_secs(8), "{fault}: {took:?}");
            (fault, err, log)
        })
    })
    .collect();
    for j in jobs {
        let (fault, err, log) = j.join().unwrap();
        if fault != "out-of-range" {
            continue;
        }
        assert!(
            err.contains("read 0 Pa absolute") && err.contains("held closed"),
            "{err}"
        );
        // The log shows the valves closed from the first bad sample (t ≥ 0.5 s) on.
        let text = std::fs::read_to_string(&log).unwrap();
        let mut lines = text.lines();
        let head: Vec<&str> = lines.next().unwrap().split(',').collect();
        let valves: Vec<usize> = (0..head.len()).filter(|&i| head[i].starts_with("valve_")).collect();
        assert!(!valves.is_empty());
        let mut after = 0;
        let mut opened_before = false;
        for l in lines {
            let f: Vec<&str> = l.split(',').collect();
            let t: f64 = f[0].parse().unwrap();
            let any_open = valves.iter().any(|&i| f[i].trim() == "1");
            if t >= 0.5 + 1e-9 {
                after += 1;
                assert!(!any_open, "valve open at t = {t} s with a bad sensor: {l}");
            } else {
                opened_before |= any_open;
            }
        }
        assert!(opened_before, "the controller ran before the fault");
        assert!(after > 100, "{after} rows after the fault");
    }
    let _ = std::fs::remove_dir_all(&dir);
}
