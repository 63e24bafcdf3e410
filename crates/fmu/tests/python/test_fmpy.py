"""The airloop FMU under a real FMI importer, FMPy (issue 9). Run by `cargo xtask test`.

The environment names the airloop executable (AIRLOOP_BIN) and a scratch folder
(AIRLOOP_FMU_TMP). The FMUs are exported from the embedded double_bellows system.
"""

import csv
import json
import os
import shutil
import subprocess
from pathlib import Path

import fmpy
import pytest
from fmpy.fmi2 import FMU2Slave
from fmpy.validation import validate_fmu

AIRLOOP = os.environ["AIRLOOP_BIN"]
TMP = Path(os.environ["AIRLOOP_FMU_TMP"])
SYSTEM = "double_bellows"
P_ATM = 101_325.0  # Pa, the system's atmosphere (its [air] section keeps the default)
STEP = 1e-3  # s: airloop's controller and trace rate


def airloop(*args):
    out = subprocess.run([AIRLOOP, *args], check=True, capture_output=True, text=True)
    return out.stdout


@pytest.fixture(scope="session")
def fmus():
    TMP.mkdir(parents=True, exist_ok=True)
    plant, ctl = TMP / "db_plant.fmu", TMP / "db_ctl.fmu"
    airloop("fmu", SYSTEM, "-o", str(plant))
    airloop("fmu", SYSTEM, "-o", str(ctl), "--with-controller")
    return {"plant": plant, "controller": ctl}


@pytest.fixture(scope="session")
def reference_run():
    """`airloop run` of the system: its JSON result and its 1 kHz trace."""
    trace = TMP / "run.csv"
    TMP.mkdir(parents=True, exist_ok=True)
    result = json.loads(airloop("--json", "run", SYSTEM, "--trace", str(trace)))["results"][0]
    with open(trace, newline="") as f:
        rows = list(csv.DictReader(f))
    return result, rows


class Slave:
    """One FMU instance driven step by step."""

    def __init__(self, path, name, stop=None, params=None):
        self.md = fmpy.read_model_description(str(path))
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.dir = fmpy.extract(str(path), unzipdir=str(TMP / f"unzipped_{name}"))
        self.fmu = FMU2Slave(
            guid=self.md.guid,
            unzipDirectory=self.dir,
            modelIdentifier=self.md.coSimulation.modelIdentifier,
            instanceName=name,
        )
        self.fmu.instantiate()
        self.fmu.setupExperiment(startTime=0.0, stopTime=stop)
        self.fmu.enterInitializationMode()
        for k, v in (params or {}).items():
            self.fmu.setReal([self.vr[k]], [v])
        self.fmu.exitInitializationMode()
        self.t = 0.0

    def real(self, name):
        return self.fmu.getReal([self.vr[name]])[0]

    def step(self, h=STEP):
        self.fmu.doStep(currentCommunicationPoint=self.t, communicationStepSize=h)
        self.t += h

    def close(self):
        self.fmu.terminate()
        self.fmu.freeInstance()
        shutil.rmtree(self.dir, ignore_errors=True)


def test_fmpy_validates_both_fmus(fmus):
    for path in fmus.values():
        assert validate_fmu(str(path)) == [], path
        md = fmpy.read_model_description(str(path), validate=True)
        assert md.fmiVersion == "2.0"
        units = {v.name: v.unit for v in md.modelVariables}
        assert units["p.tank"] == "Pa" and units["E"] == "J" and units["theta.double_bellows"] == "rad"


def log_row(s, valves, t):
    """One sample in the log format `airloop analyze` reads, as `airloop run --trace` writes it."""
    row = {"t_s": f"{t:.6f}"}
    for node in ("tank", "c1", "c2"):
        row[f"p_{node}_kpa"] = f"{(s.real('p.' + node) - P_ATM) / 1e3:.4f}"
    for v in valves:
        row[f"valve_{v}"] = int(s.fmu.getBoolean([s.vr["valve." + v]])[0])
    row["pump"] = int(s.fmu.getBoolean([s.vr["pump.on"]])[0])
    row["pump_power_w"] = f"{s.real('P.pump'):.4f}"
    return row


def test_with_controller_gives_the_cycles_f_and_e_of_airloop_run(fmus, reference_run):
    result, rows = reference_run
    s = Slave(fmus["controller"], "ctl", stop=60.0)
    valves = [v.name[len("valve."):] for v in s.md.modelVariables if v.name.startswith("valve.")]
    log = [log_row(s, valves, 0.0)]
    n = 60_000
    for k in range(1, n + 1):
        s.step()
        log.append(log_row(s, valves, k * STEP))
    cycles = s.fmu.getInteger([s.vr["cycles"]])[0]
    s.close()
    assert cycles == result["cycles"]
    path = TMP / "fmu_log.csv"
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(log[0]))
        w.writeheader()
        w.writerows(log)
    # The same analysis as `airloop run` (cycles counted on the first inlet valve, Table 1
    # indicators over the trailing 20 s), on the FMU's samples; the valve power is the system's.
    ours = json.loads(airloop("--json", "analyze", str(path), "--valve-power", "2.5W"))["results"][0]
    for key in ("frequency_hz", "energy_mwh_per_cycle"):
        # 1e-6: the engine is the same; the log keeps 4 decimals of W and kPa (~2e-8 in e).
        assert ours[key] == pytest.approx(result[key], rel=1e-6), key
    assert ours["steady"] and result["steady"]


def test_plant_only_replays_the_command_schedule_of_airloop_run(fmus, reference_run):
    _, rows = reference_run
    s = Slave(fmus["plant"], "plant", stop=60.0)
    valves = [k[len("valve_"):] for k in rows[0] if k.startswith("valve_")]
    worst = 0.0
    for k, row in enumerate(rows[:-1]):
        # The trace's row at t_k holds the commands in force from t_k on.
        for v in valves:
            s.fmu.setBoolean([s.vr["valve." + v]], [row["valve_" + v] == "1"])
        s.fmu.setBoolean([s.vr["pump.on"]], [row["pump"] == "1"])
        s.step()
        nxt = rows[k + 1]
        assert abs(float(nxt["t_s"]) - s.t) < 1e-9
        for node in ("tank", "c1", "c2"):
            want = float(nxt[f"p_{node}_kpa"]) * 1e3 + P_ATM
            got = s.real("p." + node)
            rel = abs(got - want) / want
            worst = max(worst, rel)
            # 1e-6 of the absolute pressure; the trace's 4 decimals of kPa take up to 5e-7.
            assert rel < 1e-6, (s.t, node, got, want)
    s.close()
    assert worst < 1e-6


def test_two_instances_in_one_process_share_no_state(fmus):
    a = Slave(fmus["controller"], "a", stop=10.0)
    b = Slave(fmus["controller"], "b", stop=10.0, params={"p_high": P_ATM + 40e3})
    peak_a = peak_b = 0.0
    for k in range(10_000):
        a.step()
        b.step()
        if k > 5000:
            peak_a = max(peak_a, a.real("p.c1"))
            peak_b = max(peak_b, b.real("p.c1"))
    final_a = a.real("p.c1")
    b.close()
    a.close()
    lone = Slave(fmus["controller"], "lone", stop=10.0)
    for _ in range(10_000):
        lone.step()
    # Interleaving with another instance changed nothing, to the bit.
    assert lone.real("p.c1") == final_a
    lone.close()
    assert peak_b < peak_a - 10e3


def test_a_dido_written_in_python_over_the_plant_fmu_matches_airloops_dido(fmus):
    # double_bellows's [controller]: p_high 75 kPa, p_low 10 kPa, tank pump hysteresis
    # 120 / 125 kPa (gauge).
    p_high, p_low = P_ATM + 75e3, P_ATM + 10e3
    pump_on_below, pump_off_above = P_ATM + 120e3, P_ATM + 125e3
    # DIDO (docs/model.md §8): inflate one chamber from the tank while venting the other,
    # each valve held open until its chamber reaches its threshold.
    phases = [
        [("inlet1", "c1", lambda p: p >= p_high), ("outlet2", "c2", lambda p: p <= p_low)],
        [("inlet2", "c2", lambda p: p >= p_high), ("outlet1", "c1", lambda p: p <= p_low)],
    ]
    s = Slave(fmus["plant"], "dido", stop=60.0)
    valves = ["inlet1", "inlet2", "outlet1", "outlet2", "link21", "link12"]
    phase, done, pump = 0, [False, False], None
    log = []
    for k in range(60_001):
        p = {n: s.real("p." + n) for n in ("tank", "c1", "c2")}
        # At most one change of phase per sample, as airloop's controller.
        for _ in range(2):
            done = [d or cond(p[node]) for d, (_, node, cond) in zip(done, phases[phase])]
            if not all(done):
                break
            phase, done = (phase + 1) % 2, [False, False]
        pump = p["tank"] < pump_off_above if pump is None else (
            False if pump and p["tank"] >= pump_off_above else True if not pump and p["tank"] <= pump_on_below else pump
        )
        opened = {v for (v, _, _), d in zip(phases[phase], done) if not d}
        for v in valves:
            s.fmu.setBoolean([s.vr["valve." + v]], [v in opened])
        s.fmu.setBoolean([s.vr["pump.on"]], [pump])
        log.append(log_row(s, valves, k * STEP))
        if k < 60_000:
            s.step()
    s.close()
    path = TMP / "python_dido.csv"
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(log[0]))
        w.writeheader()
        w.writerows(log)
    ours = json.loads(airloop("--json", "analyze", str(path), "--valve-power", "2.5W"))["results"][0]
    theirs = json.loads(airloop("--json", "run", SYSTEM, "--mechanism", "dido"))["results"][0]
    # The issue asks for 1 %; both controllers act at the same 1 kHz samples with the same
    # rule, so they agree to round-off (measured: equal), and 1e-6 holds them to it.
    assert ours["frequency_hz"] == pytest.approx(theirs["frequency_hz"], rel=1e-6)
    assert ours["steady"]


def test_p_high_set_between_steps_moves_the_inlet_closing_pressure(fmus, capsys):
    # The inlet of chamber 1 closes at the first 1 kHz sample with p(c1) >= p_high: the
    # pressure where the command goes off is >= p_high and the one a sample before is below.
    from fmpy.fmi1 import FMICallException  # FMPy's one exception class for FMI 1 and 2

    s = Slave(fmus["controller"], "tune", stop=20.0)
    inlet = s.vr["valve.inlet1"]
    old, new = P_ATM + 75e3, P_ATM + 55e3
    closings = {old: [], new: []}
    p_high, was_on, p_prev = old, False, s.real("p.c1")
    for k in range(1, 20_001):
        if k == 8_000:
            s.fmu.setReal([s.vr["p_high"]], [new])
            p_high = new
            assert s.real("p_high") == new
        if k == 12_000:
            # Below p_low (10 kPa): refused with fmi2Error, the run goes on at 55 kPa.
            capsys.readouterr()
            with pytest.raises(FMICallException) as e:
                s.fmu.setReal([s.vr["p_high"]], [P_ATM + 5e3])
            assert e.value.status == 3  # fmi2Error
            # FMPy's default logger prints the FMU's message.
            logged = capsys.readouterr().out
            assert "[ERROR] fmi2SetReal" in logged and "p_low" in logged, logged
            assert s.real("p_high") == new
        s.step()
        on, p = bool(s.fmu.getBoolean([inlet])[0]), s.real("p.c1")
        if was_on and not on:
            assert p_prev < p_high <= p, (s.t, p_prev, p, p_high)
            closings[p_high].append(s.t)
        was_on, p_prev = on, p
    s.close()
    assert len(closings[old]) >= 3 and len(closings[new]) >= 6, closings
