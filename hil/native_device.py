"""The firmware's host build (firmware/build/host/tauhil-device) as a device on loopback.

``command()`` is its command line for hil.emulator_process.EmulatorProcess, which
starts it on an ephemeral port and stops it by closing its standard input: what
``tauhil fly`` uses when the build exists (``available()``).  ``run()`` is
``tauhil emulate --firmware c``: the device on the listen address, or, with faults, on
an ephemeral port behind hil.proxy's fault proxy, which listens there instead.  With
``--listen pty`` it is the pty build (tauhil-device-pty: the CPX UART framing of
docs/PROTOCOL.md §1, rv32/cpx_uart.c's, on a pseudo-terminal), which announces
"pty PATH"; ``NativePtyDevice`` serves it to tests as ``serial://PATH``.
"""

from __future__ import annotations

import signal
import subprocess
import threading
import time

from hil import firmware_build as fb
from hil.emulator import parse_listen
from hil.emulator_process import EmulatorProcess
from hil.faults import Faults

BINARY = "host/tauhil-device"
PTY_BINARY = "host/tauhil-device-pty"
SANITIZED = "asan/tauhil-device"
PTY_IDLE_TIMEOUT_S = 3.0  # the UART's idle limit, fixed in firmware/rv32/cpx_uart.c


def binary(sanitized: bool = False, pty: bool = False):
    """The built device (its pty build with ``pty``), or None."""
    return fb.built(PTY_BINARY if pty else SANITIZED if sanitized else BINARY)


def available() -> bool:
    """Whether the host firmware is built."""
    return binary() is not None


def pty_available() -> bool:
    """Whether the host firmware's pty build is there."""
    return binary(pty=True) is not None


def command(listen: str = "tcp://127.0.0.1:0", idle_timeout_s: float | None = None, sanitized: bool = False,
            allow_remote: bool = False, extra: tuple[str, ...] = ()) -> list[str]:
    """The device's command line, serving on ``listen`` (tcp://... or pty) until its standard input closes."""
    pty = listen == "pty"
    if pty:
        check_pty_options(Faults(), idle_timeout_s)
    path = binary(sanitized and not pty, pty)
    if path is None:
        raise fb.BuildError(f"the {'sanitized ' if sanitized else ''}host firmware is not built: run scripts/setup "
                            f"(or make -C firmware {'sanitized' if sanitized else 'host'})")
    if pty:
        return [str(path), "--listen", "pty", "--stop-with-stdin"] + list(extra)
    args = [str(path), "--listen", listen, "--stop-with-stdin"]
    if idle_timeout_s is not None:
        args += ["--idle-timeout", repr(float(idle_timeout_s))]
    if allow_remote:
        args.append("--allow-remote")
    return args + list(extra)


class NativeDevice(EmulatorProcess):
    """The host firmware in a child process: ``url()`` once it serves, ``stop()`` its stderr."""

    def __init__(self, idle_timeout_s: float | None = None, sanitized: bool = False, extra: tuple[str, ...] = ()):
        super().__init__(command(idle_timeout_s=idle_timeout_s, sanitized=sanitized, extra=extra))

    def port(self) -> int:
        """The loopback port it serves on (waits for it)."""
        return int(self.url().rsplit(":", 1)[1])

    def stop(self) -> str:
        """Close its stdin and wait for it; returns its stderr, and keeps its "stopped: ..."
        line's counts in ``counts`` (name: number)."""
        try:
            output, _ = self.process.communicate(timeout=10)
        except subprocess.TimeoutExpired:
            self.process.kill()
            output, _ = self.process.communicate()
        self.counts = stopped_counts(output or "")
        self.errors.seek(0)
        text = self.errors.read().decode(errors="replace")
        self.errors.close()
        return text


class NativePtyDevice(NativeDevice):
    """The host firmware's pty build in a child process: ``url()`` is serial://PATH once it serves."""

    def __init__(self, extra: tuple[str, ...] = ()):
        EmulatorProcess.__init__(self, command("pty", extra=extra))

    def url(self) -> str:
        """serial://PATH of its pty (waits for it)."""
        if self.address is None:
            self.address = "serial://" + pty_path(self)
        return self.address


def pty_path(device: EmulatorProcess) -> str:
    """The path of the pty the device announced ("pty PATH"); raises RuntimeError if it did not start."""
    line = device.process.stdout.readline().strip()
    if not line.startswith("pty "):
        last = (device.stop().strip().splitlines() or ["no output"])[-1]
        raise RuntimeError(f"the host firmware did not open a pty: {last}")
    return line.removeprefix("pty ")


def stopped_counts(output: str) -> dict[str, int]:
    """The counts of the device's "stopped: name N, name N, ..." line."""
    for line in reversed(output.splitlines()):
        if line.startswith("stopped:"):
            counts = {}
            for item in line.removeprefix("stopped:").split(","):
                name, _, value = item.strip().rpartition(" ")
                if value.isdigit():
                    counts[name] = int(value)
            return counts
    return {}


def check_pty_options(faults: Faults, idle_timeout_s: float | None) -> None:
    """Raise ValueError for what the pty build does not do: faults, another idle limit."""
    if faults.any:
        raise ValueError("--firmware c over a pty injects no faults; use --firmware python for faults on a pty")
    if idle_timeout_s not in (None, PTY_IDLE_TIMEOUT_S):
        raise ValueError(f"--firmware c over a pty has a fixed idle limit of {PTY_IDLE_TIMEOUT_S:g} s; "
                         f"use --firmware python for another")


def run(listen: str = "tcp://127.0.0.1:5000", faults: Faults = Faults(), allow_remote: bool = False,
        announce=print, stop_stream=None, idle_timeout_s: float = 3.0) -> str:
    """``tauhil emulate --firmware c`` until SIGINT, SIGTERM or the end of ``stop_stream``;
    returns the device's "stopped: ..." line."""
    kind, host, port = parse_listen(listen, allow_remote)
    if kind == "pty":
        check_pty_options(faults, idle_timeout_s)
    direct = not faults.any
    device = EmulatorProcess(command("pty" if kind == "pty" else listen if direct else "tcp://127.0.0.1:0",
                                     idle_timeout_s, allow_remote=allow_remote))
    stop: list[int] = []  # what asked for the stop; a list, not an Event: see hil.emulator.Emulator.stopping
    previous = {sig: signal.signal(sig, lambda signum, _: stop.append(signum))
                for sig in (signal.SIGINT, signal.SIGTERM)}
    proxy = None
    try:
        upstream = f"pty {pty_path(device)}" if kind == "pty" else device.url()
        if kind == "pty":
            announce(upstream)
        elif direct:
            announce(f"listening on {upstream}")
        else:
            from hil.proxy import FaultProxy

            up_port = int(upstream.rsplit(":", 1)[1])
            proxy = FaultProxy(("127.0.0.1", up_port), faults, (host, port))
            announce(f"listening on {proxy.url} (faults in front of the C firmware at {upstream})")
            threading.Thread(target=proxy.serve, daemon=True, name="fault-proxy").start()
        if stop_stream is not None:
            threading.Thread(target=lambda: (stop_stream.read(), stop.append(0)), daemon=True).start()
        while not stop and device.process.poll() is None:
            time.sleep(0.1)
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
        if proxy is not None:
            proxy.stop()
        try:
            output, _ = device.process.communicate(timeout=5)  # closes its stdin: it stops
        except subprocess.TimeoutExpired:
            device.process.kill()
            output, _ = device.process.communicate()
        device.errors.close()
    lines = [line for line in output.splitlines() if line.startswith("stopped:")]
    line = lines[-1] if lines else "stopped"
    if proxy is not None:
        line += "; fault proxy: " + (", ".join(f"{k} {v}" for k, v in sorted(proxy.counters.items())) or "no faults")
    return line
