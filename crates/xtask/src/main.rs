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

/// What the FMPy suite installs: the API it uses (FMU2Slave, validate_fmu, FMICallException
/// in fmpy.fmi1) is that of the 0.3 series; tested with 0.3.32.
const FMPY_SUITE_DEPS: &[&str] = &["fmpy>=0.3.20,<0.4", "pytest>=7"];

/// Where cargo builds: CARGO_TARGET_DIR (relative to the workspace) or target/.
fn target_dir() -> PathBuf {
    std::env::var_os("CARGO_TARGET_DIR").map_or_else(|| root().join("target"), |d| root().join(d))
}

/// A suite's tool cannot be had: outside CI it is skipped with one line; under CI it fails.
fn skip_or_fail(suite: &str, why: String) -> Result<(), String> {
    if ci() {
        Err(format!("the {suite} cannot run under CI: {why}"))
    } else {
        println!("skipping the {suite}: {why}");
        Ok(())
    }
}

/// The Python of the venv at `venv` with `imports` importable, installing `deps` with pip
/// when they are not (idempotent: a venv that has them is used as it is).
fn python_env(venv: &Path, imports: &str, deps: &[&str]) -> Result<PathBuf, String> {
    let py = venv_python(venv)?;
    let importable = || {
        Command::new(&py)
            .args(["-c", &format!("import {imports}")])
            .output()
            .is_ok_and(|o| o.status.success())
    };
    if !importable() {
        pip(&py, deps)?;
        if !importable() {
            return Err(format!("pip installed {} but `import {imports}` fails", deps.join(" ")));
        }
    }
    Ok(py)
}

fn fmpy_suite() -> Result<(), String> {
    run("cargo test --workspace --release --no-run", &mut workspace_build())?;
    let target = target_dir();
    let py = match python_env(&target.join("fmpy-venv"), "fmpy, pytest", FMPY_SUITE_DEPS) {
        Ok(py) => py,
        Err(why) => return skip_or_fail("FMPy tests", why),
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
    let target = target_dir();
    let imports = "maturin, numpy, pandas, pyarrow, pytest, gymnasium, matplotlib, distributed, polars";
    let py = match python_env(&target.join("py-venv"), imports, PACKAGE_SUITE_DEPS) {
        Ok(py) => py,
        Err(why) => return skip_or_fail("Python package tests", why),
    };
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

mod firmware;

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
/// workspace under firmware/: one bin per board), the checks of each board's linked image,
/// the tests that run the MPS2 build under qemu (crates/cli/tests/hil.rs), and the Nucleo
/// build under qemu's STM32F405 machine.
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
        "cargo build --release (firmware/, every board)",
        cargo()
            .current_dir(&fw_dir)
            .args(["build", "--release", "--target-dir"])
            .arg(target_dir().join("firmware")),
    )?;
    let out = target_dir().join("firmware/thumbv7em-none-eabihf/release");
    firmware::check_boards(&out)?;
    let elf = out.join(firmware::QEMU_BIN);
    if let Err(why) = qemu() {
        return skip_or_fail("firmware tests under qemu", why);
    }
    run(
        "the firmware tests under qemu",
        cargo()
            // `--workspace`: the features of the main test run, so nothing is rebuilt.
            .args(["test", "--workspace", "--release", "--test", "hil"])
            .env("AIRLOOP_FIRMWARE", &elf),
    )?;
    firmware::nucleo_under_qemu(&out.join(firmware::NUCLEO_BIN))?;
    println!(
        "firmware suite: {:.0} s (builds and qemu runs)",
        started.elapsed().as_secs_f64()
    );
    Ok(())
}

// ---- The browser playground (issue 12): crates/web compiled to WebAssembly.

const WASM_TARGET: &str = "wasm32-unknown-unknown";

/// The version of the `wasm-bindgen` crate in Cargo.lock: wasm-bindgen-cli must be exactly it
/// (the generated JS and the crate's wasm imports change between versions).
fn wasm_bindgen_version() -> Result<String, String> {
    let lock_path = root().join("Cargo.lock");
    let lock = std::fs::read_to_string(&lock_path).map_err(|e| format!("{}: {e}", lock_path.display()))?;
    let mut lines = lock.lines();
    while let Some(l) = lines.next() {
        if l.trim() == r#"name = "wasm-bindgen""#
            && let Some(v) = lines.next().and_then(|v| v.trim().strip_prefix("version = "))
        {
            return Ok(v.trim_matches('"').to_string());
        }
    }
    Err("Cargo.lock has no wasm-bindgen package (is crates/web a member?)".into())
}

/// `target/tools/bin/wasm-bindgen` at `version`, installed from crates.io by `cargo install
/// --locked` (built here, no prebuilt binary) unless the one there already is that version.
fn wasm_bindgen_cli(version: &str) -> Result<PathBuf, String> {
    let tools = target_dir().join("tools");
    let bin = tools.join("bin").join(if cfg!(windows) {
        "wasm-bindgen.exe"
    } else {
        "wasm-bindgen"
    });
    let installed = || {
        Command::new(&bin).arg("--version").output().is_ok_and(|o| {
            o.status.success() && String::from_utf8_lossy(&o.stdout).split_whitespace().nth(1) == Some(version)
        })
    };
    if installed() {
        return Ok(bin);
    }
    println!(
        "installing wasm-bindgen-cli {version} into {} (a few minutes, once)",
        tools.display()
    );
    let install = |locked: bool| {
        let mut c = cargo();
        c.args(["install", "--quiet", "wasm-bindgen-cli", "--version"])
            .arg(format!("={version}"))
            // Its default feature is TLS for the test runner's webdriver downloads; the
            // bindings generator needs none, and rustls + ring are most of the build.
            .arg("--no-default-features")
            .arg("--root")
            .arg(&tools);
        if locked {
            c.arg("--locked");
        }
        c.output().map_err(|e| format!("cargo install: cannot start: {e}"))
    };
    let out = install(true)?;
    if !out.status.success() {
        let err = String::from_utf8_lossy(&out.stderr);
        let first = err
            .lines()
            .find(|l| l.starts_with("error"))
            .unwrap_or("")
            .trim()
            .to_string();
        if !err.contains("failed to select a version") {
            return Err(format!(
                "cargo install --locked wasm-bindgen-cli --version ={version} failed ({first})"
            ));
        }
        // The registry lacks a version the crate's own lock file pins (a mirror behind
        // crates.io): the newest versions it has that the crate allows are the next best.
        println!(
            "`cargo install --locked` cannot use the crate's lock file here ({first}); installing without --locked"
        );
        let out = install(false)?;
        if !out.status.success() {
            let err = String::from_utf8_lossy(&out.stderr);
            let last = err.lines().rev().find(|l| !l.trim().is_empty()).unwrap_or("").trim();
            return Err(format!(
                "cargo install wasm-bindgen-cli --version ={version} failed ({last})"
            ));
        }
    }
    if installed() {
        Ok(bin)
    } else {
        Err(format!(
            "{} --version does not say {version} after the install",
            bin.display()
        ))
    }
}

/// Builds the playground's WebAssembly package into `target/web/pkg/` (airloop_web.js and
/// airloop_web_bg.wasm, `wasm-bindgen --target web`): the wasm32 target by `rustup target add`,
/// wasm-bindgen-cli at Cargo.lock's version, crates/web for wasm32 (without rayon). `Ok(None)`
/// ("no wasm") when the machine refuses the target, with the reason printed: the page then
/// computes through `airloop serve`'s JSON API. A binary built after this embeds the package
/// (crates/cli/build.rs).
pub fn wasm_package() -> Result<Option<PathBuf>, String> {
    let out = Command::new("rustup")
        .args(["target", "add", WASM_TARGET])
        .output()
        .map_err(|e| format!("rustup not found ({e})"));
    let refused = match out {
        Ok(o) if o.status.success() => None,
        Ok(o) => {
            let err = String::from_utf8_lossy(&o.stderr);
            Some(format!(
                "`rustup target add {WASM_TARGET}` refused ({})",
                err.lines().rev().find(|l| !l.trim().is_empty()).unwrap_or("").trim()
            ))
        }
        Err(e) => Some(e),
    };
    if let Some(why) = refused {
        println!("no wasm: {why}; the playground will compute through `airloop serve`'s JSON API");
        return Ok(None);
    }
    let bindgen = wasm_bindgen_cli(&wasm_bindgen_version()?)?;
    run(
        &format!("cargo build --release --target {WASM_TARGET} -p airloop-web"),
        cargo().args([
            "build",
            "--release",
            "--quiet",
            "--target",
            WASM_TARGET,
            "-p",
            "airloop-web",
        ]),
    )?;
    let module = target_dir().join(WASM_TARGET).join("release/airloop_web.wasm");
    let pkg = target_dir().join("web/pkg");
    // Written beside the package, then copied into it file by file where the content
    // changed: crates/cli/build.rs watches pkg/, and a package rewritten on every run (with
    // the same bytes) would relink `airloop` on every build after it.
    let fresh = target_dir().join("web/pkg.new");
    if fresh.exists() {
        std::fs::remove_dir_all(&fresh).map_err(|e| format!("{}: {e}", fresh.display()))?;
    }
    run(
        "wasm-bindgen --target web",
        Command::new(&bindgen)
            .args(["--target", "web", "--no-typescript", "--out-dir"])
            .arg(&fresh)
            .arg(&module),
    )?;
    for f in ["airloop_web.js", "airloop_web_bg.wasm"] {
        if !fresh.join(f).is_file() {
            return Err(format!("wasm-bindgen wrote no {}", fresh.join(f).display()));
        }
    }
    update_tree(&fresh, &pkg)?;
    std::fs::remove_dir_all(&fresh).map_err(|e| format!("{}: {e}", fresh.display()))?;
    Ok(Some(pkg))
}

/// Makes the files under `from` those under `to` (made as needed), writing only the files
/// whose content differs, so that the others keep their modification time.
fn update_tree(from: &Path, to: &Path) -> Result<(), String> {
    std::fs::create_dir_all(to).map_err(|e| format!("{}: {e}", to.display()))?;
    for e in std::fs::read_dir(from).map_err(|e| format!("{}: {e}", from.display()))? {
        let e = e.map_err(|e| format!("{}: {e}", from.display()))?;
        let (src, dst) = (e.path(), to.join(e.file_name()));
        if src.is_dir() {
            update_tree(&src, &dst)?;
            continue;
        }
        let new = std::fs::read(&src).map_err(|e| format!("{}: {e}", src.display()))?;
        if std::fs::read(&dst).ok().as_deref() != Some(new.as_slice()) {
            std::fs::write(&dst, &new).map_err(|e| format!("{}: {e}", dst.display()))?;
        }
    }
    Ok(())
}

/// Copies the files under `from` into `to` (made as needed).
fn copy_tree(from: &Path, to: &Path) -> Result<(), String> {
    std::fs::create_dir_all(to).map_err(|e| format!("{}: {e}", to.display()))?;
    for e in std::fs::read_dir(from).map_err(|e| format!("{}: {e}", from.display()))? {
        let e = e.map_err(|e| format!("{}: {e}", from.display()))?;
        let (src, dst) = (e.path(), to.join(e.file_name()));
        if src.is_dir() {
            copy_tree(&src, &dst)?;
        } else {
            std::fs::copy(&src, &dst).map_err(|e| format!("{} → {}: {e}", src.display(), dst.display()))?;
        }
    }
    Ok(())
}

/// `cargo xtask web`: the playground as a static site in `target/web/site/` (the page from
/// crates/web/www/ and the wasm package in pkg/), for any static file server; it needs the
/// wasm package, since a static host has no JSON API to fall back to.
fn web_site() -> Result<(), String> {
    let Some(pkg) = wasm_package()? else {
        return Err("a static site needs the WebAssembly package (see above); `airloop serve` works without it".into());
    };
    // pkg's parent exists: its canonical form gives a readable path to print.
    let web = target_dir().join("web");
    let site = web.canonicalize().unwrap_or(web).join("site");
    if site.exists() {
        std::fs::remove_dir_all(&site).map_err(|e| format!("{}: {e}", site.display()))?;
    }
    copy_tree(&root().join("crates/web/www"), &site)?;
    copy_tree(&pkg, &site.join("pkg"))?;
    println!(
        "wrote {}: serve it with any static file server (e.g. `python3 -m http.server -d {}`); \
         rebuild airloop (`cargo build --release`) for `airloop serve` to embed the package",
        site.display(),
        site.display()
    );
    Ok(())
}

// ---- The browser playground (issue 12): the page in headless Chromium against `airloop serve`.

/// Where the browser suite's npm packages go (playwright-core, and the uPlot the page vendors),
/// installed from crates/web/browser-tests/package-lock.json.
fn web_npm_dir() -> PathBuf {
    target_dir().join("web/npm")
}

/// The one line of a failed command's stderr worth printing: its last non-empty one.
fn last_line(bytes: &[u8]) -> String {
    let err = String::from_utf8_lossy(bytes);
    err.lines()
        .rev()
        .find(|l| !l.trim().is_empty())
        .unwrap_or("")
        .trim()
        .to_string()
}

/// `apt-get install -y PACKAGE` (after `apt-get update`) when running as root; or why not.
fn apt_get_install(package: &str) -> Result<(), String> {
    let root = Command::new("id")
        .arg("-u")
        .output()
        .is_ok_and(|o| o.stdout.trim_ascii() == b"0");
    if !root {
        return Err(format!(
            "{package} is not installed and this is not root (apt-get install {package})"
        ));
    }
    for args in [&["update", "-qq"][..], &["install", "-y", "-qq", package][..]] {
        let out = Command::new("apt-get")
            .args(args)
            .env("DEBIAN_FRONTEND", "noninteractive")
            .output()
            .map_err(|e| format!("apt-get not found ({e})"))?;
        if !out.status.success() {
            return Err(format!(
                "apt-get {} failed ({})",
                args.join(" "),
                last_line(&out.stderr)
            ));
        }
    }
    Ok(())
}

/// Debian's Chromium (CHROMIUM, or /usr/bin/chromium), installed with apt-get as root.
fn chromium() -> Result<PathBuf, String> {
    let path = std::env::var_os("CHROMIUM").map_or_else(|| PathBuf::from("/usr/bin/chromium"), PathBuf::from);
    let present = || {
        Command::new(&path)
            .arg("--version")
            .output()
            .is_ok_and(|o| o.status.success())
    };
    if !present() {
        apt_get_install("chromium")?;
        if !present() {
            return Err(format!(
                "apt-get installed chromium but {} does not run",
                path.display()
            ));
        }
    }
    Ok(path)
}

/// playwright-core (and uplot) in target/web/npm by `npm ci` from the committed lock file;
/// idempotent: a directory installed from the same lock is used as it is.
fn browser_npm() -> Result<PathBuf, String> {
    let src = root().join("crates/web/browser-tests");
    let dir = web_npm_dir();
    let lock = std::fs::read(src.join("package-lock.json")).map_err(|e| format!("package-lock.json: {e}"))?;
    let installed = dir.join("node_modules/playwright-core/package.json").is_file()
        && std::fs::read(dir.join("package-lock.json")).is_ok_and(|l| l == lock);
    if installed {
        return Ok(dir);
    }
    std::fs::create_dir_all(&dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    for f in ["package.json", "package-lock.json"] {
        std::fs::copy(src.join(f), dir.join(f)).map_err(|e| format!("{f}: {e}"))?;
    }
    let out = Command::new("npm")
        .args(["ci", "--no-audit", "--no-fund", "--loglevel=error"])
        .current_dir(&dir)
        .output()
        .map_err(|e| format!("npm not found ({e})"))?;
    if !out.status.success() {
        // A half-done install must not pass for a finished one next time.
        let _ = std::fs::remove_file(dir.join("package-lock.json"));
        return Err(format!("npm ci failed ({})", last_line(&out.stderr)));
    }
    Ok(dir)
}

/// The playground's browser tests (crates/web/browser-tests): the wasm package, the binary
/// that embeds it and serves the page, Chromium and playwright-core, then `node --test`
/// against `airloop serve`, with each engine that could be built (a refused wasm target
/// leaves the JSON API, which is allowed under CI too; the page says which engine it uses).
fn browser_suite() -> Result<(), String> {
    let started = std::time::Instant::now();
    // A refused wasm target is not a failure, even under CI (the machine's toolchain is not
    // ours to change): wasm_package says why, and the page computes through the JSON API.
    let engines = match wasm_package() {
        Ok(Some(_)) => "wasm,api",
        Ok(None) => "api",
        // Outside CI a wasm-bindgen-cli that cannot be installed (no registry) leaves the API.
        Err(why) if !ci() => {
            println!("the browser tests use the JSON API only: no wasm package ({why})");
            "api"
        }
        Err(why) => return Err(why),
    };
    run("cargo test --workspace --release --no-run", &mut workspace_build())?;
    let node_ok = Command::new("node")
        .arg("--version")
        .output()
        .is_ok_and(|o| o.status.success());
    if !node_ok {
        return skip_or_fail(
            "browser tests",
            "node is not installed (apt-get install nodejs npm)".into(),
        );
    }
    let chromium = match chromium() {
        Ok(c) => c,
        Err(why) => return skip_or_fail("browser tests", why),
    };
    let npm = match browser_npm() {
        Ok(d) => d,
        Err(why) => return skip_or_fail("browser tests", why),
    };
    let target = target_dir();
    run(
        "the browser tests",
        Command::new("node")
            .args([
                "--test",
                "--test-reporter=spec",
                "crates/web/browser-tests/playground.test.mjs",
            ])
            .current_dir(root())
            .env("AIRLOOP_BIN", target.join("release").join("airloop"))
            .env("AIRLOOP_NPM_DIR", &npm)
            .env("AIRLOOP_ENGINES", engines)
            .env("AIRLOOP_SCREENSHOTS", target.join("web/screenshots"))
            .env("CHROMIUM", &chromium),
    )?;
    println!(
        "browser suite: {:.0} s; screenshots in {}",
        started.elapsed().as_secs_f64(),
        target.join("web/screenshots").display()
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
        .and_then(|()| package_suite())
        .and_then(|()| browser_suite()),
        ["test", "--browser-only"] => browser_suite(),
        ["test", "--python-only"] => fmpy_suite().and_then(|()| package_suite()),
        ["test", "--firmware-only"] => firmware_suite(),
        ["web"] => web_site(),
        _ => Err("usage: cargo xtask test [--python-only | --firmware-only | --browser-only] | cargo xtask web".into()),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("xtask: {e}");
            ExitCode::FAILURE
        }
    }
}

#[cfg(test)]
mod tests {
    use super::root;

    /// The lines of README.md's "Two commands" block, comments and blank lines left out.
    fn readme_commands() -> Vec<String> {
        let readme = std::fs::read_to_string(root().join("README.md")).expect("README.md");
        let section = readme
            .split("\n## Two commands")
            .nth(1)
            .expect("README.md has a \"Two commands\" section");
        let block = section
            .split("```sh\n")
            .nth(1)
            .and_then(|b| b.split("\n```").next())
            .expect("the section has a ```sh block");
        block
            .lines()
            .map(|l| l.split('#').next().unwrap_or("").trim().to_string())
            .filter(|l| !l.is_empty())
            .collect()
    }

    /// `.ci/run` ends by running README.md's test command (the block's second line) as
    /// written, after the formatting and lint checks, so that what CI runs is what the README
    /// tells a user to run.
    #[test]
    fn the_ci_script_runs_the_readme_s_test_command() {
        let commands = readme_commands();
        assert_eq!(commands.len(), 2, "README.md's Two commands block: {commands:?}");
        let test = &commands[1];
        assert_eq!(test, "cargo xtask test", "the test command cargo xtask implements");
        let ci = std::fs::read_to_string(root().join(".ci/run")).expect(".ci/run");
        let run: Vec<&str> = ci
            .lines()
            .map(str::trim)
            .filter(|l| !l.is_empty() && !l.starts_with('#'))
            .collect();
        assert_eq!(run.last(), Some(&test.as_str()), ".ci/run's last command: {run:?}");
        let at = |cmd: &str| run.iter().position(|l| l.starts_with(cmd));
        let (fmt, clippy) = (at("cargo fmt"), at("cargo clippy"));
        assert!(
            fmt.is_some() && clippy.is_some() && fmt < clippy && clippy < Some(run.len() - 1),
            "fmt, then clippy, then the tests: {run:?}"
        );
        assert!(
            run.iter().any(|l| l.contains("-D warnings")),
            "clippy denies warnings: {run:?}"
        );
    }
}
