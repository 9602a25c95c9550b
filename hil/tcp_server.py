"""The emulator's ESP32 over TCP: one client holds the device, others wait in a queue.

docs/PROTOCOL.md §5 states the rules this serves by:

* one holder at a time; up to MAX_QUEUED more clients are accepted and wait, and a
  waiting client's HELLO is answered ERROR BUSY with the holder's idle time;
* a holder that completes no CPX packet for ``idle_timeout_s`` is dropped (a stalled
  partial packet, or a slow drip, counts as idle);
* sockets never block: a client whose unread output passes the link's bound is
  dropped, never waited on;
* the loop wakes at least every 0.1 s, so ``stop()`` (and SIGINT or SIGTERM) ends it
  within 0.5 s whatever the clients do.
"""

from __future__ import annotations

import select
import socket
import time
from collections import deque

from hil import cpx, protocol as p
from hil.device_link import WIFI_CONNECTED, WIFI_DISCONNECTED, DeviceLink

IDLE_TIMEOUT_S = 3.0
MAX_QUEUED = 8
WAKE_S = 0.1
SEND_BUFFER_BYTES = 64 * 1024
RECV_BYTES = 32768  # per read: a flood of small messages is handled in slices, so stop() stays prompt


class ListenError(OSError):
    """The emulator cannot listen where it was asked to (the message says why, in one line)."""


def bind(host: str = "127.0.0.1", port: int = 5000) -> socket.socket:
    """A listening socket; ListenError (one line) when the address cannot be bound."""
    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    server = socket.socket(family, socket.SOCK_STREAM)
    server.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    try:
        server.bind((host, port))
    except OSError as error:
        server.close()
        shown = f"[{host}]" if ":" in host else host
        raise ListenError(f"cannot listen on tcp://{shown}:{port}: {error.strerror or error}") from None
    server.listen(MAX_QUEUED + 1)
    server.setblocking(False)
    return server


class Client:
    """A connected socket and its device link."""

    def __init__(self, sock: socket.socket, link: DeviceLink) -> None:
        self.sock, self.link = sock, link
        self.sock.setblocking(False)
        self.sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        # A small kernel buffer, as an ESP32 has: a client that does not read fills it, and
        # then the link's bounded outbox, in a fraction of a second, and is dropped.
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, SEND_BUFFER_BYTES)
        self.waiting_decoder = cpx.TcpDecoder()  # while queued: only HELLOs are answered

    def send_ready(self) -> bool:
        """Write what the peer accepts now; False when the connection failed."""
        data = self.link.take()
        if not data:
            return True
        try:
            sent = self.sock.send(data)
        except BlockingIOError:
            sent = 0
        except OSError:
            return False
        if sent < len(data):
            self.link.untake(data[sent:])
        return True

    def close(self) -> None:
        """Shut down and close the socket."""
        try:
            self.sock.shutdown(socket.SHUT_RDWR)
        except OSError:
            pass
        self.sock.close()


class TcpServer:
    """Serves ``emulator`` (hil.emulator.Emulator) on ``server`` until ``emulator.stop()``."""

    def __init__(self, emulator, server: socket.socket, idle_timeout_s: float = IDLE_TIMEOUT_S) -> None:
        self.emulator, self.server, self.idle_timeout_s = emulator, server, idle_timeout_s
        self.clients: deque[Client] = deque()  # clients[0] holds the device
        self.counters = emulator.counters

    @property
    def holder(self) -> Client | None:
        """The client that holds the device, or None."""
        return self.clients[0] if self.clients else None

    def serve(self) -> None:
        """The loop; closes every socket at the end."""
        try:
            while not self.emulator.stopping:
                self.step()
        finally:
            for client in list(self.clients):
                self.drop(client, "stopping")
            self.server.close()

    def step(self) -> None:
        """One pass of the loop: accept, read, send, and drop what misbehaves."""
        holder = self.holder
        timeout = holder.link.wait_s(WAKE_S) if holder else WAKE_S
        readable = [self.server] + [c.sock for c in self.clients]
        writable = [c.sock for c in self.clients if c.link.ready]
        ready_in, ready_out, _ = select.select(readable, writable, [], timeout)
        if self.server in ready_in:
            self.accept()
        now = time.monotonic()
        for client in list(self.clients):
            if client.sock in ready_in and not self.receive(client):
                continue
            if client is self.holder:
                client.link.tick(now)
            if (client.link.ready or client.sock in ready_out) and not client.send_ready():
                self.drop(client, "send failed")
            elif client.link.overflowed:
                self.drop(client, "does not read its answers")
            elif client.link.closed and not client.link.ready and not client.link.outbox:
                self.drop(client, "closed by the device")
            elif client.link.idle_s(now) > self.idle_timeout_s:
                self.drop(client, "idle")

    def accept(self) -> None:
        """Take a new connection: the holder if none, else queued (or refused when the queue is full)."""
        try:
            sock, _ = self.server.accept()
        except (BlockingIOError, OSError):
            return
        self.counters["connections"] += 1
        if len(self.clients) > MAX_QUEUED:
            self.counters["refused_queue_full"] += 1
            sock.close()
            return
        client = Client(sock, self.emulator.link("tcp"))
        self.clients.append(client)
        if client is self.holder:
            self.emulator.firmware.on_wifi_ctrl(WIFI_CONNECTED)

    def receive(self, client: Client) -> bool:
        """Read from a client; False if it left (and was dropped)."""
        try:
            data = client.sock.recv(RECV_BYTES)
        except BlockingIOError:
            return True
        except OSError:
            data = b""
        if not data:
            self.drop(client, "left")
            return False
        if client is self.holder:
            client.link.on_bytes(data)
        else:
            self.answer_waiting(client, data)
        return True

    def answer_waiting(self, client: Client, data: bytes) -> None:
        """A queued client: its HELLO hears BUSY with the holder's idle time; the rest is dropped."""
        holder_idle = self.holder.link.idle_s(time.monotonic())
        for packet in client.waiting_decoder.feed(data):
            client.link.last_packet_s = time.monotonic()
            if packet.function == cpx.Function.APP and packet.data[:1] == bytes([p.Hello.TYPE]):
                client.link.queue(p.Error(p.ErrorCode.BUSY, 0, f"queued: the device is held by another client, "
                                                              f"idle {holder_idle:.1f} s (idle limit "
                                                              f"{self.idle_timeout_s:.1f} s)").encode())
                client.link.flush()
                self.counters["busy_answers"] += 1
        if client.waiting_decoder.broken:
            self.drop(client, "broken stream while queued")

    def drop(self, client: Client, why: str) -> None:
        """Close a client; when it held the device, the longest-waiting one takes it."""
        was_holder = client is self.holder
        if why not in ("left", "stopping"):
            self.counters[f"dropped ({why})"] += 1
        self.counters.update(client.link.counters)
        client.close()
        self.clients.remove(client)
        if was_holder:
            self.emulator.firmware.on_wifi_ctrl(WIFI_DISCONNECTED)
            holder = self.holder
            if holder is not None:  # the longest-waiting client takes the device, as a new connection
                holder.link = self.emulator.link("tcp")
                self.emulator.firmware.on_wifi_ctrl(WIFI_CONNECTED)
