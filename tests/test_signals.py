"""A burst of SIGTERMs stops a run once and never hangs it.

Python runs a signal handler in the main thread between two bytecodes, which may be
inside a lock the main thread holds; a handler that takes that lock waits for itself
forever.  threading.Event.set takes one, and a second signal that lands inside the first
handler's set() (or a first one inside the main thread's own Event.wait) hung
``tauhil emulate`` so.  Each run here is a child process that another process floods
with SIGTERM: with handlers that took a lock, each of them hung within seconds; with
the lock-free stops of studies.interrupt.StopRequest, hil.emulator.Emulator and
hil.native_device.run, every run stops at a signal and the child ends.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time

import pytest

BURST_S = 1.0  # how long a StopRequest takes signals after the first
RUNS = 20  # runs of a device, one after another, in one burst

# Each child prints "ready" once the burst may start, and "done" at its end, then exits
# at once.  Outside a run its SIGTERM handler does nothing (a Python handler: were it
# SIG_IGN, a signal taken just as a run restores it would be reported as ignored), so
# that the rest of the burst cannot end it early.
PRELUDE = """
import os, signal, sys, time
signal.signal(signal.SIGTERM, lambda *_: None)
def ready(*_):
    print("ready", flush=True)
def done(*words):
    print("done", *words, flush=True)
    os._exit(0)  # before the interpreter's shutdown puts SIGTERM's default action back
"""

STOP_REQUEST = """
import threading
from studies.interrupt import StopRequest, stop_on_signals
stop = StopRequest()
with stop_on_signals(stop, threading.Event()):  # the run is not "running": every signal just asks again
    ready()
    while not stop.is_set():
        time.sleep(0.001)
    until = time.monotonic() + {burst}
    while time.monotonic() < until:  # the rest of the burst, inside the handlers
        stop.is_set()
done(stop.signum)
"""

PYTHON_EMULATOR = """
from hil import emulator
ready()
for _ in range({runs}):  # each run stops at the burst's next signal
    summary = emulator.run("tcp://127.0.0.1:0", announce=lambda line: None)
done()
"""

C_FIRMWARE = """
from hil import native_device
ready()
for _ in range({runs}):
    line = native_device.run("tcp://127.0.0.1:0", announce=lambda line: None)
done(line.split(",")[0])
"""


def burst(code: str) -> str:
    """Run ``code`` in a child, flood it with SIGTERM from this process once it is ready
    until it ends, and return its stdout; fails if it has not ended within 30 s."""
    child = subprocess.Popen([sys.executable, "-c", textwrap.dedent(PRELUDE) + textwrap.dedent(code)],
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        assert child.stdout.readline().strip() == "ready", child.stderr.read()
        sent, until = 0, time.monotonic() + 30
        while time.monotonic() < until and child.poll() is None:
            for _ in range(100):
                try:
                    os.kill(child.pid, signal.SIGTERM)
                except ProcessLookupError:
                    break
                sent += 1
        out, err = child.communicate(timeout=1)
    except subprocess.TimeoutExpired:
        child.kill()
        child.communicate()
        pytest.fail("the run hung in a burst of SIGTERM")
    assert child.returncode == 0 and "Traceback" not in err, err
    assert sent > 100  # a burst, not one signal
    return out


def test_a_stop_request_takes_a_burst_of_signals():
    assert burst(STOP_REQUEST.format(burst=BURST_S)).split() == ["done", str(int(signal.SIGTERM))]


def test_the_python_emulator_stops_once_in_a_burst_of_signals():
    assert burst(PYTHON_EMULATOR.format(runs=RUNS)).split() == ["done"]


def test_the_c_firmware_stops_once_in_a_burst_of_signals():
    from hil import firmware_build

    firmware_build.build("host")
    assert burst(C_FIRMWARE.format(runs=RUNS)).split() == ["done", "stopped:", "connections", "0"]
