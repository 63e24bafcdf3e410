//! `cargo xtask test [--python-only | --firmware-only]`: the workspace's Rust tests, then the
//! controller built for microcontrollers and the firmware run under qemu against the plant
//! (issue 11: firmware/, crates/cli/tests/hil.rs; the targets by `rustup target add`, qemu by
//! `apt-get` as root), then the FMU tested under a real FMI importer, FMPy (issue 9:
//! crates/fmu/tests/python), then the Python package (issue 10: crates/py/tests, in its own
//! venv `target/py-venv`).
//!
//! FMPy and pytest go into a virtual environment under `target/fmpy-venv` (pip, from PyPI).
//! When they cannot be installed (no Python, no network) the FMPy suite is skipped with one
//! line, unless `CI=true`: then that is a failure, so CI never passes without it.

use std::path::{Path, PathBuf};
use std::process::{Command, ExitCode};

fn root() -> PathBuf {
    // crates/xtask → the workspace.
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn cargo() -> Command {
    let mut c = Command::new(std::env::var_os("CARGO").unwrap_or_else(|| "cargo".into()));
    c.current_dir(root());
    c
}

/// The binary and the FMU library as the workspace's test run builds them: the same feature
/// set, so after `cargo test --workspace --release` this rebuilds nothing (`-p airloop` alone
/// would unify other features and recompile the binary's dependencies).
fn workspace_build() -> Command {
    let mut c = cargo();
    c.args(["test", "--workspace", "--release", "--no-run", "--quiet"]);
    c
}

fn run(what: &str, c: &mut Command) -> Result<(), String> {
    let status = c.status().map_err(|e| format!("{what}: cannot start: {e}"))?;
    if status.success() {
        Ok(())
    } else {
        Err(format!("{what} failed ({status})"))
    }
}

/// The venv's Python with fmpy and pytest importable, or why there is none.
fn python_env(venv: &Path) -> Result<PathBuf, String> {
    let py = venv.join(if cfg!(windows) {
        "Scripts/python.exe"
    } else {
        "bin/python"
    });
    if !py.is_file() {
        let base = std::env::var("PYTHON").unwrap_or_else(|_| "python3".into());
        let ok = Command::new(&base)
            .args(["-m", "venv"])
            .arg(venv)
            .status()
            .map_err(|e| format!("{base} not found ({e})"))?;
        if !ok.success() {
            return Err(format!("`{base} -m venv` failed"));
        }
    }
    let importable = |py: &Path| {
        Command::new(py)
            .args(["-c", "import fmpy, pytest"])
            .output()
            .is_ok_and(|o| o.status.success())
    };
    if !importable(&py) {
        let out = Command::new(&py)
            .args([
                "-m",
                "pip",
                "install",
                "--quiet",
                "--disable-pip-version-check",
                // The API the suite uses (FMU2Slave, validate_fmu, FMICallException in
                // fmpy.fmi1) is that of the 0.3 series; tested with 0.3.32.
                "fmpy>=0.3.20,<0.4",
                "pytest>=7",
            ])
            .output()
            .map_err(|e| format!("pip: cannot start: {e}"))?;
        if !out.status.success() || !importable(&py) {
            let err = String::from_utf8_lossy(&out.stderr);
            let last = err.lines().rev().find(|l| !l.trim().is_empty()).unwrap_or("");
            return Err(format!("pip could not install fmpy and pytest ({})", last.trim()));
        }
    }
    Ok(py)
}

fn fmpy_suite() -> Result<(), String> {
    run("cargo test --workspace --release --no-run", &mut workspace_build())?;
    // Where cargo builds: CARGO_TARGET_DIR (relative to the workspace) or target/.
    let target = std::env::var_os("CARGO_TARGET_DIR").map_or_else(|| root().join("target"), |d| root().join(d));
    let py = match python_env(&target.join("fmpy-venv")) {
        Ok(py) => py,
        Err(why) if std::env::var("CI").as_deref() != Ok("true") => {
            println!("skipping the FMPy tests: {why}");
            return Ok(());
        }
        Err(why) => return Err(format!("the FMPy tests cannot run under CI: {why}")),
    };
    let scratch = target.join("fmu-test");
    std::fs::create_dir_all(&scratch).map_err(|e| format!("{}: {e}", scratch.display()))?;
    run(
        "the FMPy tests",
        Command::new(py)
            // No .pytest_cache in the source tree.
            .args([
                "-m",
                "pytest",
                "-q",
                "-p",
                "no:cacheprovider",
                "crates/fmu/tests/python",
            ])
            .current_dir(root())
            .env("AIRLOOP_BIN", target.join("release").join("airloop"))
            .env("AIRLOOP_FMU_TMP", &scratch),
    )
}

/// What the Python package's suite installs from PyPI besides the package itself: the build
/// backend (the package is built with `--no-build-isolation` against this one) and what the
/// tests and the example import.
const PACKAGE_SUITE_DEPS: &[&str] = &[
    "maturin>=1.7,<2",
    "numpy",
    "pandas",
    "pyarrow",
    "pytest",
    "gymnasium",
    "matplotlib",
    "dask[distributed]",
    "polars",
];

/// The Python package (issue 10: crates/py): `pip install ./crates/py` into a venv under
/// `target/py-venv`, then its pytest suite against the installed package. Skipped with one
/// line when pip cannot install (no Python, no network), unless `CI=true`.
fn package_suite() -> Result<(), String> {
    run("cargo test --workspace --release --no-run", &mut workspace_build())?;
    let target = root().join("target");
    let venv = target.join("py-venv");
    let skip_or_fail = |why: String| {
        if std::env::var("CI").as_deref() == Ok("true") {
            Err(format!("the Python package tests cannot run under CI: {why}"))
        } else {
            println!("skipping the Python package tests: {why}");
            Ok(())
        }
    };
    let py = match venv_python(&venv) {
        Ok(py) => py,
        Err(why) => return skip_or_fail(why),
    };
    let have = Command::new(&py)
        .args([
            "-c",
            "import maturin, numpy, pandas, pyarrow, pytest, gymnasium, matplotlib, distributed, polars",
        ])
        .output()
        .is_ok_and(|o| o.status.success());
    if !have && let Err(why) = pip(&py, PACKAGE_SUITE_DEPS) {
        return skip_or_fail(why);
    }
    let started = std::time::Instant::now();
    pip(&py, &["--no-build-isolation", "./crates/py"]).map_err(|e| format!("building the package: {e}"))?;
    println!(
        "built and installed ./crates/py in {:.1} s",
        started.elapsed().as_secs_f64()
    );
    run(
        "the Python package tests",
        Command::new(py)
            .args(["-m", "pytest", "-q", "-p", "no:cacheprovider", "crates/py/tests"])
            .current_dir(root())
            .env("AIRLOOP_BIN", target.join("release").join("airloop"))
            .env("AIRLOOP_EXAMPLE_OUT", target.join("py-example")),
    )
}

/// The Python of the venv at `venv`, creating the venv when there is none.
fn venv_python(venv: &Path) -> Result<PathBuf, String> {
    let py = venv.join(if cfg!(windows) {
        "Scripts/python.exe"
    } else {
        "bin/python"
    });
    if !py.is_file() {
        let base = std::env::var("PYTHON").unwrap_or_else(|_| "python3".into());
        let ok = Command::new(&base)
            .args(["-m", "venv"])
            .arg(venv)
            .status()
            .map_err(|e| format!("{base} not found ({e})"))?;
        if !ok.success() {
            return Err(format!("`{base} -m venv` failed"));
        }
    }
    Ok(py)
}

/// `pip install --quiet ARGS` in the venv of `py`; the last line of pip's error on failure.
/// The venv's scripts come first on PATH: maturin's build hooks run the `maturin` command.
fn pip(py: &Path, args: &[&str]) -> Result<(), String> {
    let bin = py.parent().map(Path::to_path_buf).unwrap_or_default();
    let path = std::env::var_os("PATH").unwrap_or_default();
    let path = std::env::join_paths(std::iter::once(bin).chain(std::env::split_paths(&path)))
        .map_err(|e| format!("PATH: {e}"))?;
    let out = Command::new(py)
        .args(["-m", "pip", "install", "--quiet", "--disable-pip-version-check"])
        .args(args)
        .env("PATH", path)
        .current_dir(root())
        .output()
        .map_err(|e| format!("pip: cannot start: {e}"))?;
    if out.status.success() {
        return Ok(());
    }
    let err = String::from_utf8_lossy(&out.stderr);
    let last = err.lines().rev().find(|l| !l.trim().is_empty()).unwrap_or("");
    Err(format!("pip install {} failed ({})", args.join(" "), last.trim()))
}

// ---- Firmware (issue 11): the controller on microcontroller targets, the firmware under qemu.

/// The microcontroller targets `airloop-control` must build for: a Cortex-M4F and a RISC-V
/// MCU (no FPU, no atomics CAS beyond `a`).
const MCU_TARGETS: [&str; 2] = ["thumbv7em-none-eabihf", "riscv32imac-unknown-none-elf"];

/// `rustup target add` for the MCU targets (idempotent), or why they cannot be had.
fn mcu_targets() -> Result<(), String> {
    let out = Command::new("rustup")
        .args(["target", "add"])
        .args(MCU_TARGETS)
        .output()
        .map_err(|e| format!("rustup not found ({e})"))?;
    if out.status.success() {
        return Ok(());
    }
    let err = String::from_utf8_lossy(&out.stderr);
    let last = err.lines().rev().find(|l| !l.trim().is_empty()).unwrap_or("");
    Err(format!("`rustup target add` refused ({})", last.trim()))
}

fn ci() -> bool {
    std::env::var("CI").as_deref() == Ok("true")
}

/// qemu-system-arm on the PATH, installed with apt-get when running as root; or why not.
fn qemu() -> Result<(), String> {
    let present = || {
        Command::new("qemu-system-arm")
            .arg("--version")
            .output()
            .is_ok_and(|o| o.status.success())
    };
    if present() {
        return Ok(());
    }
    let root = Command::new("id")
        .arg("-u")
        .output()
        .is_ok_and(|o| o.stdout.trim_ascii() == b"0");
    if !root {
        return Err("qemu-system-arm is not installed and this is not root (apt-get install qemu-system-arm)".into());
    }
    for args in [&["update", "-qq"][..], &["install", "-y", "-qq", "qemu-system-arm"][..]] {
        let out = Command::new("apt-get")
            .args(args)
            .env("DEBIAN_FRONTEND", "noninteractive")
            .output()
            .map_err(|e| format!("apt-get not found ({e})"))?;
        if !out.status.success() {
            let err = String::from_utf8_lossy(&out.stderr);
            let last = err.lines().rev().find(|l| !l.trim().is_empty()).unwrap_or("");
            return Err(format!("apt-get {} failed ({})", args.join(" "), last.trim()));
        }
    }
    if present() {
        Ok(())
    } else {
        Err("apt-get installed qemu-system-arm but it does not run".into())
    }
}

/// The microcontroller builds of `airloop-control` and `airloop-wire`, the firmware (its own
/// workspace under firmware/), and the tests that run it under qemu (crates/cli/tests/hil.rs).
fn firmware_suite() -> Result<(), String> {
    let started = std::time::Instant::now();
    if let Err(why) = mcu_targets() {
        // A refused target install may skip even under CI (the machine's toolchain is not
        // ours to change); it says why.
        println!("skipping the microcontroller builds and the firmware tests: {why}");
        return Ok(());
    }
    for target in MCU_TARGETS {
        run(
            &format!("cargo build --release -p airloop-control -p airloop-wire --target {target}"),
            cargo().args([
                "build",
                "--release",
                "-p",
                "airloop-control",
                "-p",
                "airloop-wire",
                "--target",
                target,
            ]),
        )?;
    }
    let fw_dir = root().join("firmware");
    run(
        "cargo build --release (firmware/)",
        cargo()
            .current_dir(&fw_dir)
            .args(["build", "--release", "--target-dir"])
            .arg(root().join("target/firmware")),
    )?;
    let elf = root().join("target/firmware/thumbv7em-none-eabihf/release/airloop-firmware");
    match qemu() {
        Ok(()) => {}
        Err(why) if !ci() => {
            println!("skipping the firmware tests under qemu: {why}");
            return Ok(());
        }
        Err(why) => return Err(format!("the firmware tests cannot run under CI: {why}")),
    }
    run(
        "the firmware tests under qemu",
        cargo()
            // `--workspace`: the features of the main test run, so nothing is rebuilt.
            .args(["test", "--workspace", "--release", "--test", "hil"])
            .env("AIRLOOP_FIRMWARE", &elf),
    )?;
    println!(
        "firmware suite: {:.0} s (builds and qemu runs)",
        started.elapsed().as_secs_f64()
    );
    Ok(())
}

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let result = match args.iter().map(String::as_str).collect::<Vec<_>>().as_slice() {
        ["test"] => run(
            "cargo test --workspace --release",
            cargo().args(["test", "--workspace", "--release"]),
        )
        .and_then(|()| firmware_suite())
        .and_then(|()| fmpy_suite())
        .and_then(|()| package_suite()),
        ["test", "--python-only"] => fmpy_suite().and_then(|()| package_suite()),
        ["test", "--firmware-only"] => firmware_suite(),
        _ => Err("usage: cargo xtask test [--python-only | --firmware-only]".into()),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("xtask: {e}");
            ExitCode::FAILURE
        }
    }
}
