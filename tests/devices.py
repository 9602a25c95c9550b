"""The devices the device-facing tests run against, and ``pytest --device URL``.

By default every device-facing test runs against each device kind that can run here:
``python`` (the emulator, hil.emulator, in its own process on a loopback port), and the
kinds the firmware adds (the host build of the C firmware over TCP, ``c``, and over a
pty in CPX UART framing, ``c-pty``, as ``tauhil emulate --firmware c --listen pty``
serves it; and the RV32 build under QEMU).  Under CI every kind must be available: a missing one fails rather than skips.

With ``pytest --device URL`` they run against that device instead, like pyserial's
port-URL option: a real AI-deck (``tcp://192.168.4.1:5000``), or any device URL.  Tests
that need the emulator's fault injection or its internals are skipped there, with a
reason.
"""

from __future__ import annotations

import os
from contextlib import contextmanager

from hil.emulator_process import EmulatorProcess


@contextmanager
def running(process: EmulatorProcess):
    """Yields the URL of a device in its own process, and stops the process after."""
    try:
        yield process.url()
    finally:
        process.stop()


def python_emulator():
    """The Python emulator in its own process: yields its tcp:// URL."""
    return running(EmulatorProcess())


def c_firmware():
    """The C firmware's host build (firmware/host/) in its own process: yields its tcp:// URL."""
    from hil import native_device

    return running(native_device.NativeDevice())


def c_firmware_on_a_pty():
    """The C firmware's host build on a pty (firmware/host/pty_main.c): yields its serial:// URL."""
    from hil import native_device

    return running(native_device.NativePtyDevice())


@contextmanager
def rv32_firmware():
    """The C firmware's RV32 build, booted on QEMU by its URL: yields qemu://."""
    yield "qemu://"


def rv32_available() -> bool:
    """Whether QEMU and the RV32 build are here."""
    import shutil

    from hil import firmware_build

    return shutil.which("qemu-system-riscv32") is not None and firmware_build.built("rv32/tauhil-device.elf") is not None


def c_available() -> bool:
    """Whether the host build of the C firmware is here."""
    from hil import native_device

    return native_device.available()


def c_pty_available() -> bool:
    """Whether the host build of the C firmware for a pty is here."""
    from hil import native_device

    return native_device.pty_available()


# kind -> (available(), context manager yielding a device URL).
KINDS: dict[str, tuple] = {"python": (lambda: True, python_emulator), "c": (c_available, c_firmware),
                           "c-pty": (c_pty_available, c_firmware_on_a_pty), "qemu": (rv32_available, rv32_firmware)}


TCP_KINDS = ("python", "c")  # the kinds reached over TCP: the tests of the ESP32's side run on these


def register(kind: str, available, serve) -> None:
    """Add a device kind: ``available()`` says whether it can run here, ``serve()`` yields its URL."""
    KINDS[kind] = (available, serve)


def kinds_to_run(tcp_only: bool = False) -> list[str]:
    """The device kinds a device-facing test runs against (only TCP ones for the ESP32's side)."""
    return [k for k in KINDS if not tcp_only or k in TCP_KINDS]


def unavailable(kind: str) -> str | None:
    """Why ``kind`` cannot run here (None when it can)."""
    available, _ = KINDS[kind]
    if available():
        return None
    return f"the {kind} device is not built here (scripts/setup builds it)"


def required() -> bool:
    """Under CI every device kind must run."""
    return bool(os.environ.get("CI"))
