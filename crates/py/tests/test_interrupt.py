"""Ctrl-C stops run and compare (and sweep, test_runs.py) within a second: the engine's
cancel flag (Progress::cancellable) is raised by the thread that watches for signals."""

import os
import signal
import threading
import time

import pytest

import airloop

# 300,000 s of simulated time: about 10 s of CPU at 2 ms per 60 s, far longer than the 0.3 s
# before the signal however fast the engine gets (20,000 s became 0.7 s).
LONG = "300000 s"


def _interrupt_after(seconds):
    fired = {}

    def fire():
        fired["t"] = time.monotonic()
        os.kill(os.getpid(), signal.SIGINT)

    timer = threading.Timer(seconds, fire)
    timer.start()
    return timer, fired


@pytest.mark.parametrize("call", ["run", "compare"])
def test_sigint_during_a_long_run_is_a_keyboard_interrupt_within_a_second(bellows, call):
    timer, fired = _interrupt_after(0.3)
    with pytest.raises(KeyboardInterrupt):
        if call == "run":
            bellows.run("dido", duration=LONG)
        else:
            bellows.compare(duration=LONG)
    latency = time.monotonic() - fired["t"]
    timer.cancel()
    assert latency < 1.0, latency
    # The engine is left usable: the next run is the same as a fresh one.
    assert bellows.run("dido", duration="20 s").json_row() == airloop.load("double_bellows").run("dido", duration="20 s").json_row()
