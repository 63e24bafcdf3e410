"""The co-simulation handle from Python: a controller written in Python drives the plant."""

import airloop
import numpy as np
import pytest


def python_dido(system, duration_s=60.0, rate_hz=1000.0):
    """DIDO (docs/model.md §8) in Python over the plant-only handle, sampled at the
    controller's rate: phase k fills chamber k to p_high from the tank while it vents the
    other to p_low; a phase ends when both actions have; the pump keeps the tank between
    p_tank_low and p_tank_high. Returns the times at which cycles completed."""
    cs = system.cosim(duration=duration_s)
    p_high, p_low, _ = system._s.thresholds_abs_pa
    low, high = system._s.pump_hysteresis_abs_pa
    v = system.valves.index
    n = system.nodes.index
    chambers = [(n("c1"), v("inlet1"), v("outlet1")), (n("c2"), v("inlet2"), v("outlet2"))]
    tank = n(system.tank)
    phase, pump, started = 0, False, False
    fill_done = vent_done = False
    cycle_ends = []
    for k in range(int(duration_s * rate_hz) + 1):
        t = k / rate_hz
        p = cs.pressures()
        # Pump hysteresis (control::pump).
        if not started:
            pump, started = p[tank] < high, True
        elif pump and p[tank] >= high:
            pump = False
        elif not pump and p[tank] <= low:
            pump = True
        fill, vent = chambers[phase], chambers[1 - phase]
        fill_done = fill_done or p[fill[0]] >= p_high
        vent_done = vent_done or p[vent[0]] <= p_low
        if fill_done and vent_done:
            if phase == 1:
                cycle_ends.append(t)
            phase, fill_done, vent_done = 1 - phase, False, False
            fill, vent = chambers[phase], chambers[1 - phase]
            fill_done = p[fill[0]] >= p_high
            vent_done = p[vent[0]] <= p_low
        cmd = [False] * len(system.valves)
        cmd[fill[1]] = not fill_done
        cmd[vent[2]] = not vent_done
        cs.set_commands(cmd, pump)
        if k < int(duration_s * rate_hz):
            cs.step_to((k + 1) / rate_hz)
    return np.array(cycle_ends), cs


def test_a_dido_written_in_python_gives_airloops_frequency(bellows):
    ends, cs = python_dido(bellows)
    window = ends[ends >= 60.0 - 20.0]
    f_py = (len(window) - 1) / (window[-1] - window[0])
    f_rust = bellows.run("dido").frequency_hz
    # Same plant, same thresholds, same 1 kHz sampling: only how a cycle is delimited and
    # the window's edges differ, which is well inside 1 % over ~10 cycles.
    assert f_py == pytest.approx(f_rust, rel=0.01)
    mass = cs.mass_account()
    assert abs(mass["relative_imbalance"]) < 2e-5


def test_the_controller_inside_runs_like_run(bellows):
    cs = bellows.cosim(controller=True, mechanism="iear", duration="60 s")
    for i in range(1, 601):
        cs.step_to(i * 0.1)
    r = bellows.run("iear")
    assert cs.cycles == r.cycles
    with pytest.raises(ValueError, match="controller inside"):
        cs.set_valve(0, True)


def test_refused_calls_are_exceptions_and_leave_the_handle_usable(bellows):
    cs = bellows.cosim(duration="1 s")
    with pytest.raises(ValueError, match="does not exist"):
        cs.set_valve(99, True)
    with pytest.raises(ValueError, match="beyond the stop time"):
        cs.step_to(2.0)
    cs.step_to(0.5)
    with pytest.raises(ValueError, match="before the current time"):
        cs.step_to(0.1)
    with pytest.raises(ValueError, match="finite"):
        cs.step_to(float("nan"))
    cs.set_pump(True)
    cs.step_to(1.0)
    assert cs.time == 1.0 and cs.pump_on
    cs.reset()
    assert cs.time == 0.0
