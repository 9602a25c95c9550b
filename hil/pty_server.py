"""The emulator's UART, on a pseudo-terminal: CPX UART framing with FF 00 flow control.

The device beacons ``FF 00`` every 100 ms until the host echoes it, then sends one
packet per ``FF 00`` the host returns.  Nothing here blocks: the pty is non-blocking, and
a UART with no reader loses what it cannot carry.  A host that stays silent for the idle
limit, or lets answers pile up, has the link reset (docs/PROTOCOL.md §5), so the next
host to open the port syncs afresh; the device's session survives for it to resume.
"""

from __future__ import annotations

import os
import select
import time
import tty

from hil.device_link import DeviceLink

IDLE_TIMEOUT_S = 3.0
UNSENT_LIMIT_BYTES = 4096  # what may wait for a pty nobody reads before the link resets
WAKE_S = 0.02


def open_pty() -> tuple[int, int, str]:
    """A raw pseudo-terminal pair: (our end, the other end kept open, the path a host opens)."""
    main_fd, other_fd = os.openpty()
    tty.setraw(main_fd)
    tty.setraw(other_fd)
    os.set_blocking(main_fd, False)
    return main_fd, other_fd, os.ttyname(other_fd)


class PtyServer:
    """Serves ``emulator`` (hil.emulator.Emulator) on a pty until ``emulator.stop()``."""

    def __init__(self, emulator, idle_timeout_s: float = IDLE_TIMEOUT_S) -> None:
        self.emulator, self.idle_timeout_s = emulator, idle_timeout_s
        self.main_fd, self.other_fd, self.path = open_pty()
        self.link: DeviceLink = emulator.link("uart")

    def serve(self) -> None:
        """The loop; closes the pty at the end."""
        try:
            while not self.emulator.stopping and not self.link.closed:
                self.step()
        finally:
            self.emulator.counters.update(self.link.counters)
            os.close(self.main_fd)
            os.close(self.other_fd)

    def step(self) -> None:
        """One pass of the loop: read, reset an idle link, beacon, write."""
        ready, _, _ = select.select([self.main_fd], [], [], self.link.wait_s(WAKE_S))
        if ready:
            try:
                data = os.read(self.main_fd, 65536)
            except BlockingIOError:
                data = b""
            except OSError:  # the host end went away: wait for the next one
                data = b""
            if data:
                self.link.on_bytes(data)
        now = time.monotonic()
        if self.link.idle_s(now) > self.idle_timeout_s and (self.link.in_sync or self.link.outbox):
            self.link.counters["uart_link_reset"] += 1
            self.link.reset_uart()
            self.link.last_packet_s = now
        self.link.tick(now)
        self.write_ready()

    def write_ready(self) -> None:
        """Write what the link has ready, as far as the pty takes it."""
        data = self.link.take()
        if not data:
            return
        try:
            written = os.write(self.main_fd, data)
        except (BlockingIOError, OSError):
            written = 0
        if written < len(data):
            self.link.untake(data[written:])
            if len(self.link.ready) > UNSENT_LIMIT_BYTES:
                self.link.counters["uart_link_reset"] += 1
                self.link.reset_uart()
