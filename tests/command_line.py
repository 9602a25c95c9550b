"""The tauhil command run as a user runs it, in a process of its own, and what every bad
input must give: exit status 2 and one line on stderr, with no traceback."""

from __future__ import annotations

import subprocess
import sys

TIMEOUT_S = 300  # a hung command fails the test after this; a flight takes well under a minute


def tauhil(*args: str, timeout: float = TIMEOUT_S, cwd=None) -> subprocess.CompletedProcess:
    """``python -m tauhil ARGS``, its output captured as text."""
    return subprocess.run([sys.executable, "-m", "tauhil", *args], capture_output=True, text=True, timeout=timeout,
                          cwd=cwd)


def assert_one_line_error(result: subprocess.CompletedProcess, phrase: str) -> None:
    """The command refused its input: exit 2 and one line on stderr that says ``phrase``."""
    assert result.returncode == 2, result.stderr
    assert phrase in result.stderr and len(result.stderr.strip().splitlines()) == 1, result.stderr
    assert "Traceback" not in result.stderr
