"""The mock AI-deck: the device side of the link, over TCP, a pty, or in-process.

It plays three parts of the real deck.  The ESP32 serves TCP (one client at a time) and
tells the GAP8 when a client comes or goes (WIFI_CTRL ``32 01`` / ``32 00``).  The GAP8
runs the application (hil.firmware) on APP packets from the host.  The STM32, when
CONFIG asks for it, forwards each RESULT to the host as a CRTP app-channel packet
(port 13, channel 2) carried in CPX function CRTP, as ``appchannelSendDataPacket`` does.

Over a pty it speaks the UART framing instead, with its flow control: ``FF 00`` every
100 ms until the host echoes it, then one ``FF 00`` for each packet taken, and it waits
for the host's ``FF 00`` before sending its next packet.

Faults (seeded, for tests and for hardening hosts): ``drop`` (each packet, either way,
with probability P), ``corrupt`` (flip one bit of an incoming packet's data with
probability P: an APP message then fails its decode or its frame's CRC-32),
``delay_ms`` (before every answer) and ``disconnect_after`` (close the link after N
frames computed on it).
"""

from __future__ import annotations

import os
import random
import select
import socket
import threading
import time
from collections import Counter, deque
from dataclasses import dataclass

from hil import cpx, protocol as p
from hil.firmware import Firmware
from hil.transports import LinkClosed

SYNC_INTERVAL_S = 0.1


@dataclass(frozen=True)
class Faults:
    drop: float = 0.0
    corrupt: float = 0.0
    delay_ms: float = 0.0
    disconnect_after: int = 0  # frames computed on one connection; 0 = never
    seed: int = 0

    def __post_init__(self) -> None:
        for name in ("drop", "corrupt"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ValueError(f"--{name} must be a probability in [0, 1], got {getattr(self, name)}")
        if self.delay_ms < 0 or self.disconnect_after < 0:
            raise ValueError("--delay-ms and --disconnect-after must be >= 0")


class Session:
    """One connection's device side: bytes in, bytes out, through the chosen framing.

    ``send`` is called with bytes for the host.  ``closed`` turns True when the session
    must end (a broken TCP stream, or disconnect_after reached).
    """

    def __init__(self, firmware: Firmware, framing: str, faults: Faults, send, rng: random.Random) -> None:
        self.firmware, self.framing, self.faults, self.send_bytes, self.rng = firmware, framing, faults, send, rng
        self.decoder = cpx.TcpDecoder() if framing == "tcp" else cpx.UartDecoder()
        self.encode = cpx.encode_tcp if framing == "tcp" else cpx.encode_uart
        self.counters: Counter[str] = Counter()
        self.closed = False
        self.frames_at_open = firmware.counters["frames_computed"]
        # UART flow control: not in sync until the host echoes FF 00; one packet in flight.
        self.in_sync = framing == "tcp"
        self.host_ready = True
        self.outbox: deque[tuple[float, bytes]] = deque()  # (not before [monotonic s], encoded packet)
        self.last_sync = 0.0

    # -- inbound -------------------------------------------------------------------

    def on_bytes(self, data: bytes) -> None:
        for event in self.decoder.feed(data):
            if event is cpx.ACK:
                if self.framing == "uart" and self.in_sync and self.host_ready and not self.outbox:
                    self.send_bytes(cpx.UART_ACK)  # an FF 00 we did not wait for: a host (re)starting sync
                self.in_sync, self.host_ready = True, True
                continue
            if event is cpx.CORRUPT:
                self.counters["uart_checksum"] += 1
                self.send_bytes(cpx.UART_ACK)  # as Bitcraze's receivers do, so the sender goes on
                continue
            if self.framing == "uart":
                self.send_bytes(cpx.UART_ACK)  # we have taken the packet
            self.on_packet(event)
        if getattr(self.decoder, "broken", False):
            self.counters["broken_stream"] += 1
            self.queue(p.Error(p.ErrorCode.MALFORMED, 0, "bad CPX length; closing the connection").encode())
            self.closed = True
        self.flush()

    def on_packet(self, packet: cpx.Packet) -> None:
        if self.faults.drop and self.rng.random() < self.faults.drop:
            self.counters["dropped_in"] += 1
            return
        if packet.function == cpx.Function.APP and packet.destination == cpx.Target.GAP8:
            data = packet.data
            if data and self.faults.corrupt and self.rng.random() < self.faults.corrupt:
                flipped = bytearray(data)
                flipped[self.rng.randrange(len(flipped))] ^= 1 << self.rng.randrange(8)
                data = bytes(flipped)
                self.counters["corrupted_in"] += 1
            for payload in self.firmware.handle(data):
                self.answer(payload)
            done = self.firmware.counters["frames_computed"] - self.frames_at_open
            if self.faults.disconnect_after and done >= self.faults.disconnect_after:
                self.counters["fault_disconnect"] += 1
                self.closed = True
        elif packet.function == cpx.Function.WIFI_CTRL:
            self.firmware.on_wifi_ctrl(packet.data)
        else:
            # SYSTEM to the STM32 (cflib's tcp:// driver asks it to route CRTP), CRTP to
            # the STM32: the emulator has no flight controller, so these are taken quietly.
            self.counters[f"ignored_{packet.function.name.lower()}"] += 1

    # -- outbound ------------------------------------------------------------------

    def answer(self, payload: bytes) -> None:
        """Queue an answer, due once the device has finished computing (timing model)
        and any injected delay has passed; the link stays open to input meanwhile."""
        config = self.firmware.config
        due = time.monotonic() + self.faults.delay_ms / 1000.0 + self.firmware.compute_delay_s
        if payload[0] == p.Result.TYPE and config is not None and config.flags & p.ConfigFlag.RESULTS_OVER_CRTP:
            crtp = cpx.Packet(cpx.Target.HOST, cpx.Target.STM32, cpx.Function.CRTP, bytes([p.crtp_header()]) + payload)
            self.queue_packet(crtp, due)
        else:
            self.queue(payload, due)

    def queue(self, payload: bytes, due: float = 0.0) -> None:
        self.queue_packet(cpx.Packet(cpx.Target.HOST, cpx.Target.GAP8, cpx.Function.APP, payload), due)

    def queue_packet(self, packet: cpx.Packet, due: float = 0.0) -> None:
        if self.faults.drop and self.rng.random() < self.faults.drop:
            self.counters["dropped_out"] += 1
            return
        self.outbox.append((due, self.encode(packet)))

    def next_due(self) -> float | None:
        return self.outbox[0][0] if self.outbox else None

    def flush(self, now: float | None = None) -> None:
        """Send what is due, in order (UART: one packet per FF 00 from the host)."""
        now = time.monotonic() if now is None else now
        if self.framing == "tcp":
            ready = []
            while self.outbox and self.outbox[0][0] <= now:
                ready.append(self.outbox.popleft()[1])
            if ready:
                self.send_bytes(b"".join(ready))
            return
        while self.outbox and self.outbox[0][0] <= now and self.in_sync and self.host_ready:
            self.send_bytes(self.outbox.popleft()[1])
            self.host_ready = False

    def tick(self, now: float) -> None:
        """UART start-up: offer FF 00 every 100 ms until the host echoes it."""
        if not self.in_sync and now - self.last_sync >= SYNC_INTERVAL_S:
            self.send_bytes(cpx.UART_ACK)
            self.last_sync = now
        self.flush(now)

    def wait_s(self, longest: float) -> float:
        """How long the serving loop may block before something is due."""
        due = self.next_due()
        return longest if due is None else max(0.0, min(longest, due - time.monotonic()))


class Emulator:
    """One emulated AI-deck: firmware state that outlives connections, and its faults."""

    def __init__(self, timing: str = "none", faults: Faults = Faults()) -> None:
        self.firmware = Firmware(timing)
        self.faults = faults
        self.rng = random.Random(faults.seed)
        self.counters: Counter[str] = Counter()
        self.stop_event = threading.Event()

    def session(self, framing: str, send) -> Session:
        return Session(self.firmware, framing, self.faults, send, self.rng)

    def stop(self) -> None:
        self.stop_event.set()

    def summary(self) -> dict:
        return {**self.counters, **{f"firmware_{k}": v for k, v in self.firmware.counters.items()}}

    # -- TCP, as the ESP32 ---------------------------------------------------------

    def bind_tcp(self, host: str = "127.0.0.1", port: int = 5000) -> socket.socket:
        server = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        server.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            server.bind((host, port))
        except OSError as error:
            server.close()
            raise ValueError(f"cannot listen on tcp://{host}:{port}: {error.strerror or error}") from None
        server.listen(4)
        return server

    def serve_tcp(self, server: socket.socket) -> None:
        """Serve clients one at a time until stop(); closes ``server`` at the end."""
        try:
            while not self.stop_event.is_set():
                ready, _, _ = select.select([server], [], [], 0.1)
                if ready:
                    client, _ = server.accept()
                    self.serve_client(client)
        finally:
            server.close()

    def serve_client(self, client: socket.socket) -> None:
        self.counters["connections"] += 1
        client.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        session = self.session("tcp", client.sendall)
        self.firmware.on_wifi_ctrl(b"\x32\x01")
        try:
            while not self.stop_event.is_set() and not (session.closed and not session.outbox):
                # One client at a time, as the ESP32: others wait in the listen backlog
                # until this one leaves.
                ready, _, _ = select.select([client], [], [], session.wait_s(0.1))
                session.tick(time.monotonic())
                if ready:
                    data = client.recv(65536)
                    if not data:
                        break
                    session.on_bytes(data)
        except OSError:
            self.counters["connection_errors"] += 1
        finally:
            self.firmware.on_wifi_ctrl(b"\x32\x00")
            self.counters.update(session.counters)
            try:
                client.shutdown(socket.SHUT_RDWR)
            except OSError:
                pass
            client.close()

    # -- UART, on a pseudo-terminal ------------------------------------------------------

    def open_pty(self) -> tuple[int, str]:
        """A pseudo-terminal pair in raw mode: (our end's fd, the path a host opens)."""
        import tty

        main_fd, other_fd = os.openpty()
        tty.setraw(main_fd)
        tty.setraw(other_fd)
        path = os.ttyname(other_fd)
        self.pty_keep_open = other_fd  # keeps the pty alive while no host has it open
        return main_fd, path

    def serve_pty(self, main_fd: int) -> None:
        session = self.session("uart", lambda data: os.write(main_fd, data))
        try:
            while not self.stop_event.is_set() and not session.closed:
                ready, _, _ = select.select([main_fd], [], [], session.wait_s(0.02))
                if ready:
                    try:
                        data = os.read(main_fd, 65536)
                    except OSError:
                        break
                    session.on_bytes(data)
                session.tick(time.monotonic())
        finally:
            self.counters.update(session.counters)
            os.close(main_fd)
            os.close(self.pty_keep_open)


class InProcessTransport:
    """``emulator://``: the emulator in this process, behind the real CPX TCP framing."""

    framing = "tcp"

    def __init__(self, emulator: Emulator) -> None:
        self.emulator = emulator
        self.inbox = bytearray()
        self.session = emulator.session("tcp", self.inbox.extend)
        emulator.firmware.on_wifi_ctrl(b"\x32\x01")
        self.open = True

    def write(self, data: bytes) -> None:
        if not self.open:
            raise LinkClosed("emulator:// link is closed")
        self.session.on_bytes(data)

    def read(self, timeout_s: float) -> bytes:
        due = self.session.next_due()
        if not self.inbox and due is not None and due - time.monotonic() <= timeout_s:
            time.sleep(max(0.0, due - time.monotonic()))  # the device is still computing
        self.session.flush()
        if self.inbox:
            data = bytes(self.inbox)
            self.inbox.clear()
            return data
        if self.session.closed and self.open:
            self.close()
            raise LinkClosed("emulator:// closed the link")
        if not self.open:
            raise LinkClosed("emulator:// link is closed")
        return b""

    def close(self) -> None:
        if self.open:
            self.open = False
            self.emulator.firmware.on_wifi_ctrl(b"\x32\x00")

    def reopen(self) -> "InProcessTransport":
        return InProcessTransport(self.emulator)

    def idle(self) -> bool:
        return not self.inbox and self.session.next_due() is None


def parse_listen(listen: str, allow_remote: bool = False) -> tuple[str, str, int]:
    """``tcp://HOST:PORT`` or ``pty`` -> (kind, host, port).  Loopback only, unless allowed."""
    if listen == "pty":
        return "pty", "", 0
    from urllib.parse import urlsplit

    parts = urlsplit(listen)
    if parts.scheme != "tcp" or not parts.hostname or parts.port is None:
        raise ValueError(f"--listen {listen!r}: expected tcp://HOST:PORT (port 0 picks a free one) or pty")
    if not allow_remote and parts.hostname not in ("127.0.0.1", "localhost", "::1"):
        raise ValueError(f"--listen {listen!r}: the emulator binds to loopback only; pass --allow-remote to "
                         f"listen on {parts.hostname}")
    return "tcp", parts.hostname, parts.port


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
        allow_remote: bool = False, announce=print, stop_stream=None) -> dict:
    """Serve one emulated AI-deck until SIGINT or SIGTERM, or until ``stop_stream`` (a
    binary file, standard input say) reaches end of file; returns its counters."""
    import signal

    kind, host, port = parse_listen(listen, allow_remote)
    emulator = Emulator(timing, faults)
    previous = {sig: signal.signal(sig, lambda *_: emulator.stop()) for sig in (signal.SIGINT, signal.SIGTERM)}
    if stop_stream is not None:
        stop_at_end_of(stop_stream, emulator)
    try:
        if kind == "tcp":
            server = emulator.bind_tcp(host, port)
            announce(f"listening on tcp://{host}:{server.getsockname()[1]}")
            emulator.serve_tcp(server)
        else:
            main_fd, path = emulator.open_pty()
            announce(f"pty {path}")
            while not emulator.stop_event.is_set():  # a host that closes the pty can open it again
                emulator.serve_pty(main_fd)
                if not emulator.stop_event.is_set():
                    main_fd, path = emulator.open_pty()
                    announce(f"pty {path}")
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    return emulator.summary()
