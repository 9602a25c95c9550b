"""A device in a child process on an ephemeral loopback port, owned by this one.

``EmulatorProcess`` starts the emulator (``python -m hil.emulator``) with its standard
input a pipe from this process: closing the pipe, or this process dying in any way,
stops it.  It starts at once and ``url()`` waits for its "listening on" line, so a
caller can overlap the device's start-up with its own.  Its stderr goes to a file, never
a pipe, so a chatty child cannot block on it.
"""

from __future__ import annotations

import json
import subprocess
import sys
import tempfile
from dataclasses import asdict

from hil.faults import Faults


def emulator_command(timing: str = "none", faults: Faults = Faults(), listen: str = "tcp://127.0.0.1:0") -> list[str]:
    """The command line of the Python emulator serving on ``listen`` until its stdin closes."""
    spec = {"listen": listen, "timing": timing, "faults": asdict(faults), "stop_with_stdin": True}
    # -P: the package this process runs, not a folder of the same name in the working directory
    return [sys.executable, "-P", "-m", "hil.emulator", json.dumps(spec)]


class EmulatorProcess:
    """A device process that prints "listening on tcp://HOST:PORT" and stops when its stdin closes."""

    def __init__(self, command: list[str] | None = None) -> None:
        self.errors = tempfile.TemporaryFile()
        self.process = subprocess.Popen(
            command or emulator_command(), stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=self.errors,
            text=True, start_new_session=True)  # a terminal's Ctrl-C is for the owner, which then stops it
        self.address: str | None = None

    def url(self) -> str:
        """tcp://HOST:PORT of the device, once it serves (waits for it)."""
        if self.address is None:
            line = self.process.stdout.readline().strip()
            if not line.startswith("listening on "):
                last = (self.stop().strip().splitlines() or ["no output"])[-1]
                raise RuntimeError(f"the built-in emulator did not start: {last}")
            self.address = line.removeprefix("listening on ")
        return self.address

    def release(self) -> None:
        """Close its stdin and go on: it stops by itself (how a finished run lets it go)."""
        if self.process.stdin and not self.process.stdin.closed:
            self.process.stdin.close()

    def stop(self) -> str:
        """Close its stdin and wait for it to stop; returns what it wrote to stderr."""
        try:
            self.process.communicate(timeout=10)
        except subprocess.TimeoutExpired:
            self.process.kill()
            self.process.communicate()
        if self.errors.closed:
            return ""
        self.errors.seek(0)
        text = self.errors.read().decode(errors="replace")
        self.errors.close()
        return text
