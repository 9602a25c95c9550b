"""The C firmware's host build as ``tauhil emulate --firmware c`` serves it.

tests/test_device.py runs the device suite against it (golden cases, sessions, cflib,
CRTP results, a flight), over TCP and over a pty; these add what only the host build
has: the command itself, on TCP and on a pty, faults through the proxy in front of it
(160x160, bit-identical to a clean run), a dripping and a non-reading holder, and signals
within 0.5 s during a flood.
"""

from __future__ import annotations

import dataclasses
import signal
import socket
import struct
import subprocess
import sys
import time

import numpy as np
import pytest

from hil import cpx, device_for_url, protocol as p
from hil.emulator_process import EmulatorProcess
from hil.faults import Faults
from tests.hil_fixtures import F_PX, c_device, thesis_frames

SIZE = 160
STOP_LIMIT_S = 0.5  # docs/PROTOCOL.md §5: signals stop the device within 0.5 s
IDLE_S = 0.5


def result_bytes(answer) -> bytes | str:
    """A RESULT without its compute field (it measures time), or the loss."""
    return dataclasses.replace(answer.result, compute=0).encode() if answer.result else answer.loss


def session(url: str, frames, size: int = SIZE, **config) -> tuple[list, object]:
    device = device_for_url(url)
    device.info()
    device.configure(F_PX, size, size, report_sums=True, **config)
    answers = [device.process(frame, seq, seq * 0.01) for seq, frame in enumerate(frames)]
    device.close()
    return answers, device


@pytest.fixture(scope="module")
def frames():
    return thesis_frames(30)


@pytest.fixture(scope="module")
def clean(frames):
    """The Python emulator's answers: what the C firmware must give."""
    answers, _ = session("emulator://", frames, refine=1)
    assert all(a.result is not None for a in answers)
    return [result_bytes(a) for a in answers], [a.sums for a in answers]


def test_golden_check_passes_through_tauhil_emulate_firmware_c():
    emulate = EmulatorProcess([sys.executable, "-m", "tauhil", "emulate", "--firmware", "c", "--listen",
                               "tcp://127.0.0.1:0", "--stop-with-stdin"])
    try:
        url = emulate.url()
        done = subprocess.run([sys.executable, "-m", "tauhil", "golden", "check", "--against", url],
                              capture_output=True, text=True, timeout=300)
    finally:
        emulate.stop()
    assert done.returncode == 0, done.stdout + done.stderr
    assert "all 22 cases passed" in done.stdout and "skipped" not in done.stdout


@pytest.mark.parametrize("faults", [Faults(drop=0.05, corrupt=0.01, seed=2), Faults(disconnect_after=12)],
                         ids=["drop-corrupt", "disconnect"])
def test_faulty_links_end_as_a_clean_run(frames, clean, faults):
    with c_device(faults) as (url, _, proxy):
        answers, device = session(url + "?timeout=0.05", frames, refine=1)
    assert [result_bytes(a) for a in answers] == clean[0]
    assert sum(proxy.counters.values()) > 0, "the proxy injected no fault"
    if faults.disconnect_after:
        assert [e.kind for e in device.events].count("reconnected") == 2


def raw_client(url: str) -> socket.socket:
    host, port = url.removeprefix("tcp://").rsplit(":", 1)
    return socket.create_connection((host, int(port)), timeout=2)


@pytest.mark.parametrize("behaviour", ["idle", "drip", "non_reading"])
def test_a_misbehaving_holder_leaves_others_served_within_the_idle_limit(behaviour):
    frames = thesis_frames(3, size=32)
    with c_device(idle_timeout_s=IDLE_S) as (url, device, _):
        bad = raw_client(url)
        if behaviour == "drip":
            bad.sendall(struct.pack("<H", 200))  # a packet that never completes, one byte at a time
        elif behaviour == "non_reading":
            bad.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
        started = time.monotonic()
        good = device_for_url(url)
        if behaviour == "drip":
            try:
                for _ in range(3):
                    time.sleep(IDLE_S / 3)
                    bad.sendall(b"\x00")
            except OSError:
                pass  # a loaded machine slept past the idle limit: dropped, as it should be
        elif behaviour == "non_reading":
            flood = cpx.frame_tcp(cpx.header_bytes(cpx.Target.GAP8, cpx.Target.HOST, cpx.Function.APP),
                                  p.Query(1).encode()) * 2000
            bad.settimeout(0.5)
            try:
                for _ in range(100):
                    bad.sendall(flood)
            except OSError:
                pass  # dropped by the device, as it should be
        good.info()  # hears BUSY while queued, then INFO once the holder is dropped
        waited = time.monotonic() - started
        good.configure(F_PX, 32, 32)
        answers = [good.process(frame, seq, seq * 0.01) for seq, frame in enumerate(frames)]
        good.close()
        bad.close()
    assert answers[2].result is not None and answers[2].result.valid
    assert waited < 3 * IDLE_S + 2.0, f"the good client waited {waited:.1f} s"


def test_sigterm_stops_the_device_within_half_a_second_during_a_non_reading_client():
    with c_device() as (url, device, _):
        bad = raw_client(url)
        bad.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
        bad.settimeout(0.2)
        try:
            bad.sendall(cpx.frame_tcp(cpx.header_bytes(cpx.Target.GAP8, cpx.Target.HOST, cpx.Function.APP),
                                      p.Query(1).encode()) * 20000)
        except OSError:
            pass
        started = time.monotonic()
        device.process.send_signal(signal.SIGTERM)
        device.process.wait(timeout=5)
        stopped_s = time.monotonic() - started
        bad.close()
    assert device.process.returncode == 0 and stopped_s <= STOP_LIMIT_S, f"stopped after {stopped_s:.2f} s"


@pytest.mark.parametrize("stop", ["stdin", signal.SIGTERM, signal.SIGINT], ids=["stdin", "sigterm", "sigint"])
def test_tauhil_emulate_firmware_c_stops_cleanly(stop):
    args = [sys.executable, "-m", "tauhil", "emulate", "--firmware", "c", "--listen", "tcp://127.0.0.1:0"]
    proc = subprocess.Popen(args + (["--stop-with-stdin"] if stop == "stdin" else []), stdin=subprocess.PIPE,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    url = proc.stdout.readline().strip().removeprefix("listening on ")
    device = device_for_url(url)
    assert device.info().name == b"tauhil-host"
    device.close()
    if stop != "stdin":
        proc.send_signal(stop)
    out, err = proc.communicate(timeout=10)
    assert proc.returncode == 0 and "Traceback" not in err, err
    assert "stopped:" in out and "sessions 1" in out


def test_golden_check_passes_over_a_pty_through_tauhil_emulate_firmware_c():
    # The CPX UART framing with FF 00 flow control, on a pseudo-terminal, from the C firmware.
    from hil.native_device import pty_path

    emulate = EmulatorProcess([sys.executable, "-m", "tauhil", "emulate", "--firmware", "c", "--listen", "pty",
                               "--stop-with-stdin"])
    try:
        url = "serial://" + pty_path(emulate)
        done = subprocess.run([sys.executable, "-m", "tauhil", "golden", "check", "--against", url],
                              capture_output=True, text=True, timeout=300)
        device = device_for_url(url)
        name = device.info().name
        device.close()
    finally:
        emulate.stop()
    assert done.returncode == 0, done.stdout + done.stderr
    assert "all 22 cases passed" in done.stdout and "skipped" not in done.stdout
    assert name == b"tauhil-host"  # the C firmware answered, not the Python emulator


@pytest.mark.parametrize("stop", [signal.SIGTERM, signal.SIGINT], ids=["sigterm", "sigint"])
def test_the_c_firmware_on_a_pty_stops_within_half_a_second(stop):
    from hil import native_device

    device = native_device.NativePtyDevice()
    url = device.url()
    link = device_for_url(url)
    link.info()
    link.close()
    started = time.monotonic()
    device.process.send_signal(stop)
    out, _ = device.process.communicate(timeout=5)
    stopped_s = time.monotonic() - started
    device.errors.close()
    assert device.process.returncode == 0 and stopped_s <= STOP_LIMIT_S, f"stopped after {stopped_s:.2f} s"
    assert "stopped: sessions 1" in out


def test_tauhil_emulate_firmware_c_refuses_what_only_the_emulator_does():
    for extra in (["--timing", "gap8"], ["--listen", "pty", "--drop", "0.1"], ["--listen", "pty", "--timing", "gap8"]):
        done = subprocess.run([sys.executable, "-m", "tauhil", "emulate", "--firmware", "c", *extra],
                              capture_output=True, text=True, timeout=30)
        assert done.returncode == 2 and len(done.stderr.strip().splitlines()) == 1, done.stderr
        assert "--firmware python" in done.stderr
