#!/usr/bin/env python3
"""Compare the scipy baseline with the Rust engine on the case "§14 Double Bellows, IEAR, 1 kHz".

Runs bench/scipy_baseline.py in both modes and the Rust example
`cargo run --release -q -p airloop-engine --example bench_case -- --json`, then prints a table,
the speed-up factors (Python wall time / Rust wall time, per simulated second) and whether the
two implementations agree on cycle count and frequency within 2 %.

Exit status: 0 all ran and agree; 1 they disagree; 3 the Rust side could not be run or parsed.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

BENCH = Path(__file__).resolve().parent
REPO = BENCH.parent
RUST_CMD = ["cargo", "run", "--release", "-q", "-p", "airloop-engine", "--example", "bench_case",
            "--", "--json"]
TOLERANCE = 0.02  # relative, for cycles and frequency
FULL_S = 60.0
QUICK_S = 10.0


def last_json_object(text: str):
    """The last line of `text` that parses as a JSON object (cargo or the program may print more)."""
    for line in reversed(text.strip().splitlines()):
        line = line.strip()
        if line.startswith("{"):
            try:
                return json.loads(line)
            except json.JSONDecodeError:
                continue
    raise ValueError("no JSON object found on stdout")


def run_python(mode: str, duration: float, mechanism: str) -> dict:
    cmd = [sys.executable, str(BENCH / "scipy_baseline.py"), "--mode", mode,
           "--mechanism", mechanism, "--duration", str(duration)]
    if duration < FULL_S:
        cmd += ["--window", str(duration)]  # short run: no steady state, window = whole run
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True, check=False)
    elapsed = time.perf_counter() - t0
    if proc.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} failed (exit {proc.returncode}):\n{proc.stderr}")
    out = last_json_object(proc.stdout)
    out["process_s"] = elapsed
    return out


def run_rust(timeout_s: float):
    """Returns (result dict or None, message)."""
    t0 = time.perf_counter()
    try:
        proc = subprocess.run(RUST_CMD, cwd=REPO, capture_output=True, text=True,
                              timeout=timeout_s, check=False)
    except FileNotFoundError:
        return None, "cargo not found on PATH"
    except subprocess.TimeoutExpired:
        return None, f"timed out after {timeout_s:.0f} s"
    elapsed = time.perf_counter() - t0
    if proc.returncode != 0:
        tail = "\n".join(proc.stderr.strip().splitlines()[-15:])
        return None, f"exit status {proc.returncode}; stderr tail:\n{tail}"
    try:
        out = last_json_object(proc.stdout)
    except ValueError as e:
        return None, f"{e}; stdout was:\n{proc.stdout[-2000:]}"
    if not isinstance(out.get("wall_s"), (int, float)) or out["wall_s"] <= 0:
        return None, f"no positive 'wall_s' in the Rust JSON: {out}"
    out["process_s"] = elapsed
    return out, "ok"


def sim_seconds(res: dict) -> float:
    for key in ("sim_s", "duration_s", "t_end_s"):
        if isinstance(res.get(key), (int, float)):
            return float(res[key])
    return FULL_S  # the case's duration, if the program does not say


def fmt(x, spec):
    return format(x, spec) if isinstance(x, (int, float)) else "-"


def rel_diff(a, b):
    if not isinstance(a, (int, float)) or not isinstance(b, (int, float)) or b == 0:
        return None
    return abs(a - b) / abs(b)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true",
                    help=f"run the slow sampled mode for {QUICK_S:.0f} s of simulated time only "
                         f"(its {FULL_S:.0f} s wall time is then extrapolated linearly)")
    ap.add_argument("--mechanism", choices=["iear", "dido"], default="iear",
                    help="Python mechanism (the Rust bench_case is the IEAR case)")
    ap.add_argument("--rust-timeout", type=float, default=1800.0,
                    help="seconds to allow cargo (includes a first release build)")
    ap.add_argument("--skip-rust", action="store_true", help="only run the Python baseline")
    args = ap.parse_args(argv)

    rows = []
    sampled_s = QUICK_S if args.quick else FULL_S
    for mode, dur in (("sampled", sampled_s), ("events", FULL_S)):
        res = run_python(mode, dur, args.mechanism)
        rows.append((f"python {mode}", res))

    rust, rust_msg = (None, "skipped (--skip-rust)") if args.skip_rust else run_rust(args.rust_timeout)
    if rust is not None:
        rows.append(("rust bench_case", rust))

    print(f"case: §14 Double Bellows, {args.mechanism.upper()}, 1 kHz controller; "
          f"wall_s = simulation only (as each program reports it)")
    hdr = f"{'implementation':<18}{'sim s':>7}{'wall s':>10}{'wall/sim s':>12}{'cycles':>8}" \
          f"{'f Hz':>10}{'p_tank kPa':>12}  final tank/c1/c2 kPa"
    print(hdr)
    print("-" * len(hdr))
    for name, r in rows:
        sim = sim_seconds(r)
        fin = r.get("final_kpa") or {}
        final = "/".join(fmt(fin.get(k), ".2f") for k in ("tank", "c1", "c2"))
        print(f"{name:<18}{sim:>7.0f}{fmt(r.get('wall_s'), '.3f'):>10}"
              f"{fmt(r['wall_s'] / sim if isinstance(r.get('wall_s'), (int, float)) else None, '.4f'):>12}"
              f"{fmt(r.get('cycles'), 'd'):>8}{fmt(r.get('frequency_hz'), '.4f'):>10}"
              f"{fmt(r.get('tank_mean_kpa'), '.2f'):>12}  {final}")
    if args.quick:
        print(f"note: --quick: python sampled ran {QUICK_S:.0f} s, so its cycles/frequency/pressures "
              f"cover 0–{QUICK_S:.0f} s (start-up transient, window = whole run) and are not "
              f"comparable; its speed is compared per simulated second.")

    if rust is None:
        print(f"\nRUST SIDE NOT AVAILABLE: `{' '.join(RUST_CMD)}` -> {rust_msg}")
        print("Python numbers above are valid on their own; no speed-up or agreement computed.")
        return 3

    rust_rate = rust["wall_s"] / sim_seconds(rust)
    print("\nspeed-up (python wall / rust wall, per simulated second):")
    for name, r in rows[:-1]:
        rate = r["wall_s"] / sim_seconds(r)
        extra = " (extrapolated from a 10 s run)" if sim_seconds(r) < FULL_S else ""
        print(f"  {name:<16} {rate / rust_rate:10.1f}x{extra}")

    print(f"\nagreement with rust (cycles and frequency within {TOLERANCE:.0%}):")
    all_ok = True
    for name, r in rows[:-1]:
        if abs(sim_seconds(r) - sim_seconds(rust)) > 1e-9:
            print(f"  {name:<16} skipped: simulated {sim_seconds(r):.0f} s vs rust {sim_seconds(rust):.0f} s")
            continue
        dc = rel_diff(rust.get("cycles"), r.get("cycles"))
        df = rel_diff(rust.get("frequency_hz"), r.get("frequency_hz"))
        ok = dc is not None and df is not None and dc <= TOLERANCE and df <= TOLERANCE
        all_ok &= ok
        print(f"  {name:<16} {'AGREE' if ok else 'DISAGREE'}: cycles {r.get('cycles')} vs "
              f"{rust.get('cycles')} ({fmt(dc and dc * 100, '.2f')} %), frequency "
              f"{fmt(r.get('frequency_hz'), '.4f')} vs {fmt(rust.get('frequency_hz'), '.4f')} Hz "
              f"({fmt(df and df * 100, '.2f')} %)")
    return 0 if all_ok else 1


if __name__ == "__main__":
    sys.exit(main())
