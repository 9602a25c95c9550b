"""Stopping a long run cleanly on SIGINT (Ctrl-C) or SIGTERM.

The first signal asks the run to stop at its next safe point (``stop`` is set), so that
its log ends on a whole record and its outputs are written; a second one while the run
is still going raises ``Interrupted`` at once.  Either way the run's owner writes its
outputs and exits with 128 + the signal's number.
"""

from __future__ import annotations

import signal
import threading
from contextlib import contextmanager

SIGNALS = (signal.SIGINT, signal.SIGTERM)


class Interrupted(KeyboardInterrupt):
    """The run was stopped by ``signum``."""

    def __init__(self, signum: int = signal.SIGINT) -> None:
        super().__init__(signal.Signals(signum).name)
        self.signum = signum

    @property
    def exit_status(self) -> int:
        """128 + the signal's number, the status a process stopped by it exits with."""
        return 128 + self.signum


def raise_interrupted(signum, frame) -> None:
    """A signal handler that raises Interrupted, as Python's own does KeyboardInterrupt for SIGINT."""
    raise Interrupted(signum)


class StopRequest:
    """Set by the first signal: ``is_set()`` for the run to poll, ``signum`` which one.

    It takes no lock, unlike a threading.Event: Python runs a signal handler in the main
    thread between two bytecodes, which may be inside an Event's own lock (a set() that
    a second signal interrupts), and Event.set would then wait for that lock forever.
    """

    def __init__(self) -> None:
        self.asked = False
        self.signum = signal.SIGINT

    def is_set(self) -> bool:
        """Whether a stop was asked for."""
        return self.asked

    def set(self, signum: int = signal.SIGINT) -> None:
        """Ask the run to stop, remembering the first signal's number."""
        if not self.asked:
            self.signum = signum
        self.asked = True


@contextmanager
def stop_on_signals(stop: StopRequest, running: threading.Event):
    """While inside: SIGINT or SIGTERM sets ``stop``; a second one while ``running`` raises Interrupted."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum, frame):
        if stop.is_set() and running.is_set():
            raise Interrupted(signum)
        stop.set(signum)

    previous = {sig: signal.signal(sig, handler) for sig in SIGNALS}
    try:
        yield
    finally:
        for sig, old in previous.items():
            signal.signal(sig, old)
