"""run / compare / sweep from Python: rows equal to the CLI's JSON, traces into numpy."""

import json
import subprocess
import threading
import time

import airloop
import numpy as np
import pytest


@pytest.mark.parametrize("mechanism", ["dido", "iear"])
def test_a_python_run_equals_the_cli_json_to_the_bit(bellows, airloop_bin, mechanism):
    out = subprocess.run(
        [str(airloop_bin), "run", "double_bellows", "--mechanism", mechanism, "--json"],
        check=True,
        capture_output=True,
        text=True,
    ).stdout
    cli = json.loads(out)["results"][0]
    # The Python tables' columns are the contract's fields, all of them, in its order.
    assert list(cli) == list(airloop.ROW_FIELDS)
    r = bellows.run(mechanism)
    assert r.json_row() == cli
    # Exact f and e: the same engine on the same system, no tolerance needed.
    assert r.frequency_hz == cli["frequency_hz"] and r.energy_mwh_per_cycle == cli["energy_mwh_per_cycle"]


def test_indicators_are_attributes_and_a_one_row_table(bellows):
    r = bellows.run("iear")
    for f in airloop.ROW_FIELDS:
        assert hasattr(r, f)
    assert r.steady and r.mechanism == "iear" and r.dp_kpa == 10
    t = r.table()
    assert len(t) == 1 and t["frequency_hz"][0] == r.frequency_hz
    df = r.to_pandas()
    assert list(df.columns) == list(airloop.ROW_FIELDS) and df.shape == (1, len(airloop.ROW_FIELDS))
    # e = P / f (docs/model.md §9): the row is self-consistent.
    assert r.energy_mwh_per_cycle == pytest.approx(r.power_w / r.frequency_hz / 3.6, rel=1e-9)


def test_compare_reproduces_the_paper_claim(bellows):
    c = bellows.compare()
    assert set(c.runs) == {"dido", "iear"}
    df = c.to_pandas()
    assert df.shape[0] == 2
    # IEAR recirculates: more cycles per second and less energy per cycle than DIDO.
    assert c["iear"].frequency_hz > 1.3 * c["dido"].frequency_hz
    assert c["iear"].energy_mwh_per_cycle < 0.8 * c["dido"].energy_mwh_per_cycle
    text = str(c)
    assert "DIDO" in text and "IEAR" in text and "Δ" in text


def test_a_parallel_sweep_equals_the_runs_one_by_one(bellows):
    t = bellows.sweep(p_high=["60 kPa", 75e3], dp=["5 kPa", "10 kPa"], duration="30 s", jobs=2)
    # DIDO once per p_high, IEAR per p_high × Δp, in the grid's order.
    assert list(t["mechanism"]) == ["dido", "dido", "iear", "iear", "iear", "iear"]
    assert list(t["p_high_kpa"]) == [60, 75, 60, 60, 75, 75]
    for row in t.rows():
        dp = 10.0 if np.isnan(row["dp_kpa"]) else row["dp_kpa"]
        one = bellows.run(row["mechanism"], p_high=row["p_high_kpa"] * 1e3, dp=dp * 1e3, duration=30)
        want = one.json_row()
        for k in airloop.ROW_FIELDS:
            got = row[k]
            if isinstance(got, float) and np.isnan(got):
                assert want[k] is None, k
            else:
                assert got == want[k], k
    assert t.to_pandas().shape == (6, len(airloop.ROW_FIELDS))


EXTENSION_FIELDS = {
    "exergy_supplied_mwh_per_cycle",
    "exergy_recirculated_mwh_per_cycle",
    "exergy_recirculation_delivered_mwh_per_cycle",
    "exergy_link_loss_mwh_per_cycle",
    "exergy_exhaust_lost_mwh_per_cycle",
    "actuator_volume_ml",
    "speed_indicator_ml_per_s",
}


def test_a_core_sweep_is_the_full_one_less_the_exergy_and_figure_s1_fields(bellows):
    grid = dict(p_high=["60 kPa", "75 kPa"], dp=["5 kPa", "10 kPa"], duration="30 s")
    full, core = bellows.sweep(**grid), bellows.sweep(row="core", **grid)
    assert EXTENSION_FIELDS <= set(airloop.ROW_FIELDS)
    for a, b in zip(full.rows(), core.rows()):
        for k in airloop.ROW_FIELDS:
            if k in EXTENSION_FIELDS:
                assert np.isnan(b[k]) and not np.isnan(a[k]), k
            elif isinstance(a[k], float) and np.isnan(a[k]):
                assert np.isnan(b[k]), k
            else:
                assert a[k] == b[k], k
    with pytest.raises(airloop.ConfigError) as e:
        bellows.sweep(p_high=["60 kPa"], row="lean")
    assert e.value.path == "row" and "'lean'" in str(e.value) and "core" in str(e.value)
    # Refused before any work is handed out, also on the way to a cluster.
    with pytest.raises(airloop.ConfigError) as e:
        bellows.sweep(p_high=["60 kPa"], row="lean", client=object())
    assert e.value.path == "row"


def test_a_sweep_too_large_is_refused_before_it_starts(bellows):
    with pytest.raises(airloop.ConfigError) as e:
        bellows.sweep(p_high=[50e3 + i for i in range(200)], dp=[5e3 + i for i in range(100)], max_runs=1000)
    assert e.value.path == "max_runs"


def test_a_60000_sample_trace_is_numpy_without_python_objects(bellows):
    r = bellows.run("iear", trace=True)
    tr = r.trace
    assert len(tr) == 60_001
    assert tr.t_s.dtype == np.float64 and tr.t_s[1] - tr.t_s[0] == pytest.approx(1e-3, abs=1e-12)
    assert tr.p_abs_pa.shape == (60_001, 3) and tr.command.dtype == np.bool_
    assert tr.gamma.shape == (60_001, 6) and tr.flow_kg_s.shape[0] == 60_001
    assert tr.theta_rad.shape == (60_001, 1) and tr.volume_m3.shape == (60_001, 3)
    # Indicators and trace agree: the run's mean tank pressure over its window.
    w = tr.t_s >= tr.t_s[-1] - r.window_s
    assert tr.p_gauge_kpa[w, 0].mean() == pytest.approx(r.tank_pressure_kpa, rel=2e-3)
    # P = P_pump + P_valves on every sample; the window mean is the row's P.
    assert tr.power_w[w].mean() == pytest.approx(r.power_w, rel=2e-3)
    # Getting the pressures into numpy is one copy of the engine's buffers: well under 1 ms
    # (the best of 20 tries, so that a busy machine's hiccup does not fail it).
    best = float("inf")
    for _ in range(20):
        t0 = time.perf_counter()
        np.frombuffer(r._native.trace_column("p_abs_pa"), dtype=np.float64).reshape(3, -1).T
        best = min(best, time.perf_counter() - t0)
    assert best < 1e-3, f"{best * 1e3:.3f} ms"
    df = tr.to_pandas()
    assert df.shape[0] == 60_001 and "p_c1_kpa" in df and "valve_inlet1" in df


def test_the_interpreter_lock_is_released_while_simulating(bellows):
    ticks = 0
    done = threading.Event()

    def work():
        # 3000 s: about 90 ms at 2 ms per 60 s, many turns of the loop below however fast the
        # engine gets (120 s became 4 ms, 29 turns).
        bellows.run("iear", duration="3000 s")
        done.set()

    th = threading.Thread(target=work)
    th.start()
    while not done.is_set():
        ticks += 1
        time.sleep(0)
    th.join()
    # With the lock held for the whole run, this loop could not have turned during it.
    assert ticks > 100


def test_tables_go_to_arrow_through_the_pycapsule_stream(bellows):
    pa = pytest.importorskip("pyarrow")
    t = bellows.sweep(p_high=["60 kPa", "75 kPa"], duration="25 s")
    # pyarrow reads any object with __arrow_c_stream__ (the Arrow PyCapsule interface).
    got = pa.table(t)
    assert got.num_rows == len(t) == 4
    assert got.column("frequency_hz").to_pylist() == list(t["frequency_hz"])
    assert got.column("mechanism").to_pylist() == ["dido", "dido", "iear", "iear"]
    # A trace too, column for column.
    tr = bellows.run("dido", duration="5 s", trace=True).trace
    at = pa.table(tr)
    assert at.num_rows == len(tr) and at.column("p_c1_kpa").to_pylist() == list(tr.p_gauge_kpa[:, 1])


def test_to_polars_where_installed(bellows):
    pl = pytest.importorskip("polars")
    df = bellows.sweep(p_high=["60 kPa"], duration="25 s").to_polars()
    assert df.shape == (2, len(airloop.ROW_FIELDS))


def test_ctrl_c_interrupts_a_long_sweep(bellows):
    import _thread

    # 200 runs of 2000 s: about 30 s of CPU at 5 ms per 60 s, so the sweep cannot end before
    # the simulated Ctrl-C at 0.5 s however fast the engine gets; it must end within the runs
    # already started.
    timer = threading.Timer(0.5, _thread.interrupt_main)
    timer.start()
    t0 = time.monotonic()
    try:
        with pytest.raises(KeyboardInterrupt):
            bellows.sweep(p_high=[f"{50 + i * 0.25} kPa" for i in range(200)], mechanisms=["dido"], duration="2000 s")
        assert time.monotonic() - t0 < 5.0
    finally:
        timer.cancel()
