"""examples/python/compare.py runs and reproduces the compare table and its plot."""

import os
import subprocess
import sys

import pytest


def test_the_compare_example_prints_the_table_and_writes_the_plot(root, tmp_path, bellows):
    pytest.importorskip("matplotlib")
    out = os.environ.get("AIRLOOP_EXAMPLE_OUT", str(tmp_path))
    p = subprocess.run(
        [sys.executable, str(root / "examples" / "python" / "compare.py"), "--out", out],
        check=True,
        capture_output=True,
        text=True,
    )
    c = bellows.compare()
    for m, r in c.runs.items():
        line = next(line for line in p.stdout.splitlines() if line.startswith(m.upper()))
        assert f"{r.frequency_hz:.3f}" in line and f"{r.energy_mwh_per_cycle:.2f}" in line
    png = os.path.join(out, "pressures.png")
    with open(png, "rb") as f:
        assert f.read(8) == b"\x89PNG\r\n\x1a\n"
