"""The ``tauhil`` command: a thin dispatcher over the packages' ``run`` functions.

The top parser is built here; each subcommand (a tauhil.options.Command: its options and
its help) is declared in tauhil.parsers_sim (the commands that fly and learn) and
tauhil.parsers_device (the device and the golden vectors), shared options once in
tauhil.options; what each does is in tauhil.commands_sim and tauhil.commands_device.
Exit status: 0 done, 1 a check failed (a missed accuracy bar, a golden mismatch), 2 bad
input or an unreachable device (one line on stderr, no traceback), 128 + N when stopped
by signal N (130 for Ctrl-C).  Anything else is a bug in tauhil: its traceback is shown
and the status is 1.
"""

from __future__ import annotations

import argparse
import os
import signal
import sys

from tauhil import parsers_device as device
from tauhil import parsers_sim as sim
from tauhil.options import UsageError

EXIT_FAILED, EXIT_BAD_INPUT = 1, 2


class Parser(argparse.ArgumentParser):
    """argparse, but a usage error is one line (argparse prints the whole usage first)."""

    def error(self, message: str):
        """Print one line and exit 2."""
        self.exit(EXIT_BAD_INPUT, f"{self.prog}: error: {message} (see '{self.prog} --help')\n")


def build_parser() -> argparse.ArgumentParser:
    """The whole command line."""
    parser = Parser(
        prog="tauhil",
        description="On-board visual time to contact for nano-drones: reference estimator, golden vectors, "
                    "MuJoCo simulation, hardware-in-the-loop link and studies.  Run 'tauhil COMMAND --help' "
                    "for each command.")
    commands = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for command in (sim.accuracy, sim.fly, sim.study, sim.results, sim.learn, sim.evaluate, device.emulate,
                    device.golden, device.replay, sim.export):
        command.add_to(commands)
    return parser


def expected_failures() -> tuple[type[BaseException], ...]:
    """Failures that are the user's input or environment, not a bug: one line, exit 2."""
    from golden.store import GoldenError
    from hil import DeviceError, LinkClosed

    return (UsageError, GoldenError, DeviceError, LinkClosed, OSError)


def main(argv: list[str] | None = None) -> int:
    """Run ``tauhil`` with ``argv``; returns the exit status."""
    from studies.interrupt import Interrupted, raise_interrupted

    signal.signal(signal.SIGTERM, raise_interrupted)  # SIGTERM stops a command as Ctrl-C does
    try:
        args = build_parser().parse_args(argv)
        return args.func(args)
    except Interrupted as stopped:
        print(f"tauhil: interrupted ({stopped})", file=sys.stderr)
        return stopped.exit_status
    except KeyboardInterrupt:
        print("tauhil: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # the reader went away (| head): nothing more to say
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    except expected_failures() as error:
        if os.environ.get("TAUHIL_DEBUG"):
            raise
        command = " ".join(a for a in (argv or sys.argv[1:])[:1])
        print(f"tauhil {command}: error: {error}".replace("\n", " "), file=sys.stderr)
        return EXIT_BAD_INPUT


def entry() -> None:
    """The console command: ``main``, then exit without the interpreter's teardown.

    Every output is written and closed by the time a command returns, and a child device
    stops when its standard input closes, so tearing down NumPy, MuJoCo's GL context and
    matplotlib (0.2 s of a 1.5 s flight) would only delay the prompt."""
    finish(main())


def finish(status: int) -> None:
    """Flush standard output and error and end the process with ``status`` at once."""
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(status)


if __name__ == "__main__":
    entry()
