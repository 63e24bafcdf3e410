#!/usr/bin/env python3
"""The 2-core scaling of `airloop sweep` from the command line (issue 13's measurement).

Runs the 104-run sweep `double_bellows --p-high 50kPa..100kPa:2kPa --dp 5kPa,10kPa,15kPa
--no-plots` with 1 and 2 jobs in turn, for full and for core rows, and prints each one's
fastest round and the 1 -> 2 job ratio. The rounds alternate between the two job counts so
that a neighbour on a shared machine slows both alike, and the fastest round is the cost
without it. The time is taken here around the process (no `date` process in between, which
adds a millisecond or two to each side), so it holds the process's own start and exit: the
serial part that caps the ratio below the runs' own scaling (docs/decisions/integrator.md).

    cargo build --release -p airloop
    python3 bench/cli_scaling.py [--rounds 15] [--bin target/release/airloop]

Exit status: 0 when every sweep ran; 1 when one failed (its error is printed).
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
GRID = ["sweep", "double_bellows", "--p-high", "50kPa..100kPa:2kPa", "--dp", "5kPa,10kPa,15kPa",
        "--no-plots"]


def timed(cmd: list[str]) -> float:
    """Wall time of one run of `cmd`, s; raises on a failed run."""
    start = time.perf_counter()
    done = subprocess.run(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    elapsed = time.perf_counter() - start
    if done.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} failed ({done.returncode}): {done.stderr.strip()}")
    return elapsed


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=15, help="rounds of each (fastest kept)")
    ap.add_argument("--bin", type=Path, default=REPO / "target" / "release" / "airloop")
    args = ap.parse_args()
    if args.rounds < 1:
        print(f"--rounds {args.rounds}: at least 1 round is needed", file=sys.stderr)
        return 1
    with tempfile.TemporaryDirectory() as out:
        base = [str(args.bin), *GRID, "--out", str(Path(out) / "sweep.csv")]
        try:
            for row in ("full", "core"):
                best = {1: float("inf"), 2: float("inf")}
                for _ in range(args.rounds):
                    for jobs in best:
                        best[jobs] = min(best[jobs], timed([*base, "--row", row, "-j", str(jobs)]))
                print(f"{row} rows: 1 job {best[1] * 1e3:.1f} ms, 2 jobs {best[2] * 1e3:.1f} ms, "
                      f"{best[1] / best[2]:.3f}x (fastest of {args.rounds})")
            start = min(timed([str(args.bin), "--version"]) for _ in range(args.rounds))
            print(f"airloop --version (a process's start and exit): {start * 1e3:.2f} ms")
        except (RuntimeError, OSError) as e:
            print(e, file=sys.stderr)
            return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
