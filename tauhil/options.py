"""How a ``tauhil`` command is declared (Command, and the ``command`` decorator), the
options that several commands share, declared once, the value types that check them, and
what the commands share in checking input (UsageError, as_usage) and showing progress
(progress_bar).

Options with units carry the unit in their name (``--speed-m-s``, ``--tau-cr-s``), and
keep a short readable alias (``--speed``, ``--tau-cr``).
"""

from __future__ import annotations

import argparse
import inspect
import math
import sys
from collections.abc import Callable
from contextlib import contextmanager
from dataclasses import dataclass


class UsageError(ValueError):
    """Bad input from the user; its message is printed as one line, with exit status 2."""


@contextmanager
def as_usage():
    """Inside: a ValueError from checking the user's input is a UsageError (exit 2)."""
    try:
        yield
    except UsageError:
        raise
    except ValueError as error:
        raise UsageError(str(error)) from None


def progress_bar(total: int, desc: str, unit: str, quiet: bool):
    """A tqdm bar on stderr (disabled with --quiet)."""
    from tqdm import tqdm

    return tqdm(total=total, desc=desc, unit=unit, file=sys.stderr, disable=quiet)


@dataclass(frozen=True)
class Command:
    """A ``tauhil`` command: its name, the function that runs it (None for one that only
    holds actions, as golden does), and the function that declares its options, whose
    docstring is what ``--help`` says of the command: its one-line help, a blank line,
    then its description (argparse re-wraps both)."""

    name: str
    run: Callable[[argparse.Namespace], int] | None
    options: Callable[[argparse.ArgumentParser], None]

    def texts(self) -> tuple[str | None, str | None]:
        """The help and the description, each one line, from the options' docstring."""
        summary, _, description = inspect.cleandoc(self.options.__doc__ or "").partition("\n\n")
        return summary.replace("\n", " ") or None, description.replace("\n", " ") or None

    def add_to(self, commands) -> argparse.ArgumentParser:
        """Declare the command among ``commands`` (an argparse subparsers action)."""
        summary, description = self.texts()
        parser = commands.add_parser(self.name, help=summary, description=description)
        self.options(parser)
        if self.run is not None:
            parser.set_defaults(func=self.run)
        return parser


def command(name: str, run: Callable[[argparse.Namespace], int] | None):
    """Decorator: the function that declares a command's options (and, in its docstring,
    says what the command does) becomes that Command."""
    return lambda options: Command(name, run, options)


def bounded(kind: type, low: float, high: float, what: str):
    """An argparse type: ``kind(text)`` (int or float), finite and in [low, high]; ``what``
    names the values it accepts in the message that refuses one."""
    def parse(text: str):
        try:
            value = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected {what}, got {text!r}") from None
        # an int is finite however large (math.isfinite would overflow converting it)
        if not ((kind is int or math.isfinite(value)) and low <= value <= high):
            raise argparse.ArgumentTypeError(f"expected {what}, got {text!r}")
        return value
    return parse


def finite(low: float = -math.inf, high: float = math.inf, what: str = "a number"):
    """A float type accepting finite values in [low, high]."""
    return bounded(float, low, high, what)


positive_int = bounded(int, 1, math.inf, "a positive integer")
non_negative_int = bounded(int, 0, math.inf, "an integer >= 0")
seed = bounded(int, 0, 2**63 - 1, "an integer seed in [0, 2^63)")
probability = finite(0.0, 1.0, "a probability in [0, 1]")
non_negative = finite(0.0, math.inf, "a finite number >= 0")


def add_seed(parser: argparse.ArgumentParser, what: str = "seed") -> None:
    """--seed."""
    parser.add_argument("--seed", type=seed, default=0, help=f"{what} (default 0)")


def add_out(parser: argparse.ArgumentParser, default: str | None, what: str = "results folder") -> None:
    """--out DIR."""
    shown = f" (default {default})" if default else ""
    parser.add_argument("--out", default=default, metavar="DIR", help=f"{what}{shown}")


def add_run_dir(parser: argparse.ArgumentParser) -> None:
    """RUN_DIR: a saved flight, for the commands that read one back."""
    parser.add_argument("run_dir", metavar="RUN_DIR", help="a run folder written with tauhil fly --save-frames")


def add_quiet(parser: argparse.ArgumentParser) -> None:
    """--quiet."""
    parser.add_argument("--quiet", action="store_true", help="no progress bar")


def add_workers(parser: argparse.ArgumentParser) -> None:
    """--workers N."""
    parser.add_argument("--workers", type=positive_int, default=2, help="local processes (default 2)")


def add_fps(parser: argparse.ArgumentParser) -> None:
    """--fps."""
    parser.add_argument("--fps", type=positive_int, default=100,
                        help="camera frame rate [1/s], a whole number of 0.5 ms physics steps (default 100)")


def add_flight(parser: argparse.ArgumentParser) -> None:
    """Speed and angle of the approach."""
    parser.add_argument("--speed-m-s", "--speed", dest="speed", type=finite(what="a speed in m/s"), default=3.0,
                        metavar="V", help="approach speed V [m/s] (default 3)")
    parser.add_argument("--angle-deg", "--angle", dest="angle", type=finite(what="an angle in degrees"),
                        default=90.0, metavar="PHI", help="flight angle above the horizontal [deg] (default 90)")


def add_policy(parser: argparse.ArgumentParser, tau_cr_s: float | None, my_n_mm: float | None) -> None:
    """The landing policy (tau_cr, My)."""
    shown = lambda value: f" (default {value:g})" if value is not None else ""  # noqa: E731
    parser.add_argument("--tau-cr-s", "--tau-cr", dest="tau_cr", type=non_negative, default=tau_cr_s,
                        metavar="S", help=f"flip threshold tau_cr [s]{shown(tau_cr_s)}")
    parser.add_argument("--my-n-mm", "--my", dest="my", type=non_negative, default=my_n_mm, metavar="NMM",
                        help=f"flip moment My [N mm]{shown(my_n_mm)}")


def add_executor(parser: argparse.ArgumentParser) -> None:
    """--executor WHERE: where rollouts and study flights run."""
    from studies.executors import executor_argument

    parser.add_argument("--executor", type=executor_argument, default="local", metavar="WHERE",
                        help="where rollouts run: local (--workers processes, default), dask://HOST:PORT (a Dask "
                             "scheduler's workers) or dask-local:N (a Dask LocalCluster of N processes)")


def latency_ms(text: str) -> tuple[float, float]:
    """MEAN[,JITTER] in ms: a fixed latency and the half-width of its uniform jitter."""
    parts = text.split(",")
    try:
        values = [float(p) for p in parts]
    except ValueError:
        values = []
    if len(values) not in (1, 2) or not all(math.isfinite(v) and v >= 0 for v in values):
        raise argparse.ArgumentTypeError(f"expected MEAN[,JITTER] in ms (numbers >= 0), got {text!r}")
    mean, jitter = values[0], values[1] if len(values) == 2 else 0.0
    if jitter > mean or mean > 1000:
        raise argparse.ArgumentTypeError(f"expected 0 <= JITTER <= MEAN <= 1000 ms, got {text!r}")
    return mean, jitter


def add_realism(parser: argparse.ArgumentParser, launch: str, measured: bool = False) -> None:
    """The simulator's realism: --idealised, --launch, --latency, --latency-ms, --imu, --camera;
    and --flip-timing, which acts with the latency."""
    modes = ["budget", "measured", "none"] if measured else ["budget", "none"]
    parser.add_argument("--idealised", action="store_true",
                        help="fly the first simulator: every flight alike, no latency, rigid legs with pads that "
                             "stick on any touch, no drag, an instantaneous camera (its old numbers)")
    parser.add_argument("--launch", choices=["hover", "moving"], default=launch,
                        help="start in hover and accelerate to (V, angle), or already moving at it "
                             f"(default {launch})")
    parser.add_argument("--latency", choices=modes, default="budget",
                        help="from capture to flip: the AI-deck's budget (sensor, hand-off, compute, UART, 500 Hz "
                             "tick)" + (", each frame's measured round trip through the device" if measured else "")
                        + ", or none (default budget)")
    parser.add_argument("--latency-ms", type=latency_ms, default=None, metavar="MEAN[,JITTER]",
                        help="instead, a fixed latency [ms] with a uniform jitter of +-JITTER")
    parser.add_argument("--flip-timing", choices=["threshold", "predicted"], default="threshold",
                        help="threshold (default, the thesis's trigger): flip a latency after the first frame whose "
                             "tau <= tau_cr; predicted: the flight controller extrapolates each result's tau (its "
                             "age known, tau falling 1 s per s) and starts the flip when it reaches tau_cr, no "
                             "sooner than the result arrives (sim/README.md, \"Trigger\")")
    parser.add_argument("--imu", choices=["corrected", "ignored"], default="corrected",
                        help="corrected (default): an estimator de-rotates with FRAME's gyro and takes the "
                             "tilted plane from its normal (docs/MODEL.md, \"A camera that rotates\"); ignored: "
                             "the thesis's estimator, which assumes a camera square to the ceiling that does not "
                             "turn")
    parser.add_argument("--camera", choices=["hm01b0", "ideal"], default="hm01b0",
                        help="the HM01B0 (exposure blur, rolling shutter, gain, flicker, shot noise) or an "
                             "instantaneous camera with Gaussian noise (default hm01b0)")


def add_mcap_profile(parser: argparse.ArgumentParser) -> None:
    """--mcap-profile: the message encoding of an MCAP log."""
    parser.add_argument("--mcap-profile", choices=["foxglove", "ros2"], default="foxglove",
                        help="foxglove: JSON messages with Foxglove's schemas (default); ros2: a ROS 2 bag, CDR with "
                             "sensor_msgs, geometry_msgs, tf2_msgs and tauhil_msgs types")
