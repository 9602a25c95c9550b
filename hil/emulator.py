"""The mock AI-deck: the device side of the link, over TCP, a pty, or in this process.

It plays three parts of the real deck.  The ESP32 serves TCP (hil.tcp_server: one
holder, a queue, an idle timeout) and tells the GAP8 when a client comes or goes
(WIFI_CTRL ``32 01`` / ``32 00``).  The GAP8 runs the application (hil.firmware) on
APP packets from the host.  The STM32, when CONFIG asks for it, forwards each RESULT to
the host as a CRTP app-channel packet (hil.device_link).  Over a pty (hil.pty_server)
it speaks the UART framing instead, with its flow control.  Faults are injected per
packet (hil.faults).

``python -m hil.emulator JSON`` serves one from a JSON object of ``run``'s keyword
arguments: how ``hil.emulator_process`` starts the built-in emulator of a flight.
"""

from __future__ import annotations

import json
import signal
import sys
import threading
from collections import Counter
from urllib.parse import urlsplit

from hil.device_link import DeviceLink
from hil.faults import Faults, Injector
from hil.firmware import Firmware
from hil import pty_server, tcp_server

LOOPBACK = ("127.0.0.1", "localhost", "::1")


class Emulator:
    """One emulated AI-deck: firmware state that outlives connections, and its faults."""

    def __init__(self, timing: str = "none", faults: Faults = Faults(), session_seed: int | None = None) -> None:
        self.firmware = Firmware(timing, seed=session_seed)
        self.faults = faults
        self.injector = Injector(faults)
        self.counters: Counter[str] = Counter()
        # Set by stop(), read by the servers' loops.  A plain attribute, not a
        # threading.Event: signal handlers call stop(), and Python runs a handler in the
        # main thread between two bytecodes, which may be inside an Event's own lock
        # (its wait, or a set() a second signal interrupts); Event.set would then wait
        # for that lock forever.
        self.stopping = False

    def link(self, framing: str) -> DeviceLink:
        """A new connection's device end ("tcp" or "uart" framing)."""
        return DeviceLink(self.firmware, framing, self.injector)

    def stop(self) -> None:
        """Ask every server of this emulator to stop (any thread; signal handlers call it: it takes no lock)."""
        self.stopping = True

    def summary(self) -> dict:
        """Counters of the links and the firmware, for the stop line."""
        return {**self.counters, **{f"firmware_{k}": v for k, v in self.firmware.counters.items()}}

    def bind_tcp(self, host: str = "127.0.0.1", port: int = 5000):
        """A listening socket for serve_tcp (hil.tcp_server.bind)."""
        return tcp_server.bind(host, port)

    def serve_tcp(self, server, idle_timeout_s: float = tcp_server.IDLE_TIMEOUT_S) -> None:
        """Serve TCP clients until stop(); closes ``server`` at the end."""
        tcp_server.TcpServer(self, server, idle_timeout_s).serve()


def parse_listen(listen: str, allow_remote: bool = False) -> tuple[str, str, int]:
    """``tcp://HOST:PORT`` or ``pty`` -> (kind, host, port).  Loopback only, unless allowed."""
    if listen == "pty":
        return "pty", "", 0
    try:
        parts = urlsplit(listen)
        host, port = parts.hostname, parts.port
    except ValueError:
        host = port = None
    if not listen.startswith("tcp://") or not host or port is None:
        raise ValueError(f"--listen {listen!r}: expected tcp://HOST:PORT (port 0 picks a free one; IPv6 as "
                         f"tcp://[::1]:PORT) or pty")
    if not allow_remote and host not in LOOPBACK:
        raise ValueError(f"--listen {listen!r}: the emulator binds to loopback only; pass --allow-remote to "
                         f"listen on {host}")
    return "tcp", host, port


def stop_at_end_of(stream, emulator: Emulator) -> None:
    """Stop ``emulator`` once ``stream`` reaches end of file (in a daemon thread)."""
    def watch() -> None:
        try:
            while stream.read(4096):
                pass
        except (OSError, ValueError):
            pass
        emulator.stop()

    threading.Thread(target=watch, daemon=True, name="stdin-watch").start()


def run(listen: str = "tcp://127.0.0.1:5000", timing: str = "none", faults: Faults = Faults(),
        allow_remote: bool = False, announce=print, stop_stream=None,
        idle_timeout_s: float = tcp_server.IDLE_TIMEOUT_S) -> dict:
    """Serve one emulated AI-deck until SIGINT or SIGTERM, or until ``stop_stream`` (a
    binary file, standard input say) reaches end of file; returns its counters.
    ``announce`` is told "listening on tcp://HOST:PORT" or "pty PATH" once it serves."""
    kind, host, port = parse_listen(listen, allow_remote)
    emulator = Emulator(timing, faults)
    previous = {sig: signal.signal(sig, lambda *_: emulator.stop()) for sig in (signal.SIGINT, signal.SIGTERM)}
    if stop_stream is not None:
        stop_at_end_of(stop_stream, emulator)
    try:
        if kind == "tcp":
            server = tcp_server.bind(host, port)
            bound = server.getsockname()
            shown = f"[{bound[0]}]" if ":" in bound[0] else bound[0]
            announce(f"listening on tcp://{shown}:{bound[1]}")
            tcp_server.TcpServer(emulator, server, idle_timeout_s).serve()
        else:
            server = pty_server.PtyServer(emulator, idle_timeout_s)
            announce(f"pty {server.path}")
            server.serve()
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    return emulator.summary()


def main(argv: list[str]) -> int:
    """``python -m hil.emulator '{"listen": ..., "faults": {...}, ...}'`` (see module docstring)."""
    spec = json.loads(argv[0]) if argv else {}
    faults = Faults(**spec.pop("faults", {}))
    stop_stream = sys.stdin.buffer if spec.pop("stop_with_stdin", False) else None
    summary = run(faults=faults, stop_stream=stop_stream, announce=lambda text: print(text, flush=True), **spec)
    print("stopped: " + (", ".join(f"{k} {v}" for k, v in sorted(summary.items())) or "no traffic"), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
