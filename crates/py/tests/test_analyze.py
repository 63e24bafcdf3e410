"""Measured logs from Python: a DataFrame or a path gives `airloop analyze`'s indicators."""

import json
import subprocess

import airloop
import pytest


def test_a_trace_as_a_dataframe_gives_the_runs_indicators(bellows, airloop_bin, tmp_path):
    pd = pytest.importorskip("pandas")
    csv = tmp_path / "iear.csv"
    subprocess.run(
        [str(airloop_bin), "run", "double_bellows", "--mechanism", "iear", "--trace", str(csv)],
        check=True,
        capture_output=True,
    )
    cli = json.loads(
        subprocess.run([str(airloop_bin), "analyze", str(csv), "--json"], check=True, capture_output=True, text=True).stdout
    )["results"][0]
    from_path = airloop.analyze(csv)
    df = pd.read_csv(csv, comment="#")
    from_df = airloop.analyze(df)
    for k in ("frequency_hz", "energy_mwh_per_cycle", "power_w", "tank_pressure_kpa", "cycles"):
        assert from_path[k] == cli[k], k
        # The DataFrame went through pandas' CSV reader: its numbers may differ in the last
        # digit from airloop's reader, nothing more.
        assert from_df[k] == pytest.approx(cli[k], rel=1e-9), k
    # And they are the simulated run's own indicators (the trace file keeps them).
    r = bellows.run("iear")
    assert from_path["frequency_hz"] == pytest.approx(r.frequency_hz, rel=1e-9)


def test_a_bad_log_is_a_config_error_naming_the_column():
    with pytest.raises(airloop.ConfigError) as e:
        airloop.analyze({"t_s": [0.0, 1.0, 0.5], "p_tank_kpa": [1.0, 2.0, 3.0]}, pump_power=1.0)
    assert "t_s" in str(e.value) or "time" in str(e.value)
    with pytest.raises(airloop.ConfigError):
        airloop.analyze("/nonexistent/log.csv")
