"""The ``tauhil`` commands of the device and the golden vectors: emulate, golden and
replay, each a function that declares its options and whose docstring is its ``--help``
text (tauhil.options.Command); what they do is in tauhil.commands_device."""

from __future__ import annotations

from tauhil import commands_device as c
from tauhil import options as o


@o.command("emulate", c.cmd_emulate)
def emulate(emu) -> None:
    """run the mock AI-deck: the device protocol over TCP (as the ESP32) or a pty (UART)

    Serve an emulated AI-deck until Ctrl-C or SIGTERM.  Over TCP it acts as the deck's ESP32 (one client holds
    the device, others queue and hear BUSY; an idle holder is dropped), CPX with a 2-byte length; over a pty it
    speaks the UART framing with FF 00 flow control.  The GAP8 application runs the integer device kernel.
    Faults are seeded; see docs/PROTOCOL.md.
    """
    emu.add_argument("--listen", default="tcp://127.0.0.1:5000", metavar="URL",
                     help="tcp://HOST:PORT (default tcp://127.0.0.1:5000; port 0 picks one; IPv6 as "
                          "tcp://[::1]:PORT) or pty")
    emu.add_argument("--allow-remote", action="store_true", help="allow a non-loopback --listen address")
    emu.add_argument("--firmware", choices=["c", "python"], default=None,
                     help="c: the firmware's host build (firmware/, the default over TCP when it is built; over a "
                          "pty without faults too); python: the emulator in hil/firmware.py (the default over a "
                          "pty; needed for --timing gap8)")
    emu.add_argument("--timing", choices=["none", "gap8"], default="none",
                     help="none: answer at once; gap8: take as long as the GAP8 cycle model says")
    emu.add_argument("--drop", type=o.probability, default=0.0, metavar="P", help="drop each packet with probability P")
    emu.add_argument("--corrupt", type=o.probability, default=0.0, metavar="P",
                     help="flip a bit in each incoming packet with probability P")
    emu.add_argument("--delay-ms", type=o.non_negative, default=0.0, metavar="MS", help="delay every answer [ms]")
    emu.add_argument("--disconnect-after", type=o.non_negative_int, default=0, metavar="N",
                     help="close each connection after N frames (0: never)")
    emu.add_argument("--idle-timeout-s", "--idle-timeout", dest="idle_timeout",
                     type=o.finite(0.05, 3600.0, "seconds in [0.05, 3600]"), default=3.0, metavar="S",
                     help="drop a client that completes no packet for S seconds (default 3)")
    o.add_seed(emu, "seed of the fault injection")
    emu.add_argument("--stop-with-stdin", action="store_true",
                     help="also stop when standard input closes: a parent that owns the emulator (as tauhil fly "
                          "does) then stops it by closing the pipe, or by exiting in any way")


def add_cases(parser) -> None:
    """The options both golden actions take: which cases, and where they are."""
    parser.add_argument("--case", action="append", metavar="NAME", help="only this case (repeatable)")
    parser.add_argument("--golden-dir", metavar="DIR", help="golden directory with cases.toml and data/ "
                                                            "(default: the project's golden/)")


@o.command("generate", c.cmd_golden_generate)
def golden_generate(gen) -> None:
    """render new cases' frames and compute expected outputs

    Render the frames of cases that have none (inputs then stay frozen) and compute the expected outputs with
    the reference.  Refuses to overwrite existing outputs without --force.
    """
    add_cases(gen)
    gen.add_argument("--force", action="store_true", help="overwrite existing expected outputs")


@o.command("check", c.cmd_golden_check)
def golden_check(chk) -> None:
    """recompute every case and compare with the committed outputs

    Recompute each case with the reference (or a device) and compare with the committed outputs using a named
    tolerance per array.  Prints PASS or FAIL per case; exits 1 on any mismatch, missing or corrupt file.
    """
    add_cases(chk)
    chk.add_argument("--against", default="reference", metavar="URL",
                     help="'reference' (default), or a device URL such as emulator:// or tcp://HOST:PORT")


@o.command("golden", None)
def golden(parser) -> None:
    """golden vectors: generate them, or check an implementation

    Golden vectors in golden/: frozen frames and the reference's expected outputs (format: golden/README.md).
    """
    actions = parser.add_subparsers(dest="golden_command", metavar="ACTION", required=True)
    for action in (golden_generate, golden_check):
        action.add_to(actions)


@o.command("replay", c.cmd_replay)
def replay(rep) -> None:
    """play a saved flight's frames through a device and compare its answers with the log

    Send the frames of a run folder (tauhil fly --save-frames) through a device, in lockstep, with their logged
    times, configured as the run was, and compare every answer with the one frames.csv logged (tau, optical
    flow, filtered tau, validity).  Exits 1 if any differs, so a new firmware build can be checked against a
    logged flight without the simulator.
    """
    o.add_run_dir(rep)
    rep.add_argument("--device", metavar="URL", help="device URL (default: the built-in emulator over TCP)")
    o.add_quiet(rep)
