"""The reference's estimates of a flight's frames, made in a process of their own.

A flight with the device in the loop compares every frame's answer with the reference's
estimate of the same pair of frames (studies.device_loop).  In NumPy that estimate costs
more than the rest of a frame but the render (two estimates with the IMU's corrections,
which also log the uncorrected one), and the flight does not wait for it unless the
reference drives the trigger: so it runs in a spawned process, on another core, while
the flight renders and steps on.  (A thread was slower: it shares the interpreter with
the flight.)

Pairs go to the worker in frame order and their estimates come back in the same order:
``submit`` one pair, ``take`` its estimates later, first in first out.  The worker
ignores SIGINT and SIGTERM, so that a stopped flight can still take the estimates of the
frames it logs; it ends when its pipe closes, with the flight or its process.  An error
in the worker comes back as a RuntimeError from ``take``.

The worker is ``python -m studies.reference_worker``, with pickles on its standard input
and output: unlike multiprocessing's spawn, it does not import the caller's main module,
so a script that flies needs no ``if __name__ == "__main__"`` guard.
"""

from __future__ import annotations

import pickle
import signal
import subprocess
import sys
from collections import deque

from reference import estimate


def estimates_of(prev, frame, dt_s: float, settings: dict, imu_args: dict) -> tuple:
    """The reference's estimate of the pair with the IMU arguments, and without them when
    there are any (else None): (corrected, uncorrected)."""
    corrected = estimate(prev, frame, dt_s, **settings, **imu_args)
    return corrected, (estimate(prev, frame, dt_s, **settings) if imu_args else None)


def serve(source, sink) -> None:
    """The worker: the settings and dt, then each pair the input brings, until it closes."""
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, signal.SIG_IGN)
    settings, dt_s = pickle.load(source)
    while True:
        try:
            prev, frame, imu_args = pickle.load(source)
        except EOFError:
            return
        try:
            answer = ("ok", estimates_of(prev, frame, dt_s, settings, imu_args))
        except Exception as error:  # noqa: BLE001  (the flight reports it, with its kind)
            answer = ("error", f"{type(error).__name__}: {error}")
        try:
            pickle.dump(answer, sink, protocol=pickle.HIGHEST_PROTOCOL)
            sink.flush()
        except (BrokenPipeError, OSError):
            return


class ReferenceWorker:
    """A process of its own that makes the reference's estimates of ``settings`` (an entry
    of reference.ESTIMATORS) for frames ``dt_s`` [s] apart."""

    def __init__(self, settings: dict, dt_s: float) -> None:
        self.process = subprocess.Popen([sys.executable, "-m", "studies.reference_worker"], stdin=subprocess.PIPE,
                                        stdout=subprocess.PIPE)
        self.waiting: deque[int] = deque()  # the frames submitted whose estimates are not taken yet
        self.send((dict(settings), dt_s))

    def send(self, message) -> None:
        """One message to the worker."""
        try:
            pickle.dump(message, self.process.stdin, protocol=pickle.HIGHEST_PROTOCOL)
            self.process.stdin.flush()
        except (BrokenPipeError, OSError):
            raise RuntimeError(f"reference worker stopped (exit code {self.process.poll()})") from None

    def submit(self, prev, frame, imu_args: dict, k: int) -> None:
        """Send frame ``k``'s pair for its estimates."""
        self.send((prev, frame, imu_args))
        self.waiting.append(k)

    def take(self, k: int) -> tuple:
        """Frame ``k``'s estimates, (corrected, uncorrected or None): the oldest submitted."""
        if not self.waiting or self.waiting[0] != k:
            raise RuntimeError(f"reference worker: frame {k} taken out of order (next is "
                               f"{self.waiting[0] if self.waiting else 'none'})")
        self.waiting.popleft()
        try:
            kind, value = pickle.load(self.process.stdout)
        except (EOFError, OSError, pickle.UnpicklingError):
            raise RuntimeError(f"reference worker stopped (exit code {self.process.poll()}) before "
                               f"frame {k}'s estimate") from None
        if kind == "error":
            raise RuntimeError(f"reference worker, frame {k}: {value}")
        return value

    def close(self) -> None:
        """Close its input; the worker ends."""
        for stream in (self.process.stdin, self.process.stdout):
            try:
                stream.close()
            except OSError:
                pass
        try:
            self.process.wait(timeout=2.0)
        except subprocess.TimeoutExpired:
            self.process.kill()
            self.process.wait()


if __name__ == "__main__":
    serve(sys.stdin.buffer, sys.stdout.buffer)
