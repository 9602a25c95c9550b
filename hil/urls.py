"""``device_for_url``: one way to name any device, in the style of pyserial's serial_for_url.

URL grammar (options are query parameters; an unknown one is an error):

    emulator://[?timing=none|gap8][&drop=P][&corrupt=P][&delay_ms=MS][&disconnect_after=N][&seed=N]
                                  the emulator, in this process, behind the real CPX framing
    tcp://HOST:PORT[?results=app|crtp][&timeout=S]
                                  an AI-deck's ESP32 over WiFi, or `tauhil emulate`
    serial://PATH[?baud=576000][&results=app|crtp][&timeout=S]
                                  a UART through pyserial: /dev/ttyUSB0, or a pty path
    spy://URL                     any of the above, with every byte hex-logged to stderr

``results=crtp`` asks the device to return results as CRTP app-channel packets (port
13, channel 2), the path they take through the STM32 on real hardware.
"""

from __future__ import annotations

from urllib.parse import parse_qsl, urlsplit

from hil.client import Device
from hil.transports import SerialTransport, SocketTransport, SpyTransport

SCHEMES = ("emulator://", "tcp://HOST:PORT", "serial://PATH", "spy://URL")
OPTIONS = {
    "emulator": {"timing", "drop", "corrupt", "delay_ms", "disconnect_after", "seed"},
    "tcp": {"results", "timeout"},
    "serial": {"results", "timeout", "baud"},
}


def bad(url: str, why: str, scheme: str | None = None) -> ValueError:
    expected = f"expected {scheme}://...?{'&'.join(sorted(OPTIONS[scheme]))}" if scheme else \
        f"accepted: {', '.join(SCHEMES)}"
    return ValueError(f"device URL {url!r}: {why}; {expected}")


def options(url: str, scheme: str, query: str) -> dict[str, str]:
    found = dict(parse_qsl(query, keep_blank_values=True))
    unknown = sorted(set(found) - OPTIONS[scheme])
    if unknown:
        raise bad(url, f"unknown option {', '.join(unknown)}", scheme)
    return found


def number(url: str, scheme: str, opts: dict, key: str, kind=float, default=None):
    if key not in opts:
        return default
    try:
        return kind(opts[key])
    except ValueError:
        raise bad(url, f"option {key}={opts[key]!r} is not a number", scheme) from None


def link_options(url: str, scheme: str, opts: dict) -> dict:
    results = opts.get("results", "app")
    if results not in ("app", "crtp"):
        raise bad(url, f"results must be app or crtp, got {results!r}", scheme)
    return {"results_over_crtp": results == "crtp", "timeout_s": number(url, scheme, opts, "timeout", float, 0.5)}


def device_for_url(url: str) -> Device:
    """Open the device a URL names.  Raises ValueError (one line) for a bad URL, and
    hil.transports.LinkClosed when the device cannot be reached."""
    if url.startswith("spy://"):
        device = device_for_url(url[len("spy://"):])
        device.transport = SpyTransport(device.transport)
        return device
    parts = urlsplit(url)
    scheme = parts.scheme
    if scheme not in OPTIONS:
        raise bad(url, f"unknown scheme {scheme + '://' if scheme else '(none)'}")
    opts = options(url, scheme, parts.query)
    if scheme == "emulator":
        from hil.emulator import Emulator, Faults, InProcessTransport

        timing = opts.get("timing", "none")
        if timing not in ("none", "gap8"):
            raise bad(url, f"timing must be none or gap8, got {timing!r}", scheme)
        faults = Faults(drop=number(url, scheme, opts, "drop", float, 0.0),
                        corrupt=number(url, scheme, opts, "corrupt", float, 0.0),
                        delay_ms=number(url, scheme, opts, "delay_ms", float, 0.0),
                        disconnect_after=number(url, scheme, opts, "disconnect_after", int, 0),
                        seed=number(url, scheme, opts, "seed", int, 0))
        return Device(InProcessTransport(Emulator(timing, faults)))
    if scheme == "tcp":
        if not parts.hostname or parts.port is None:
            raise bad(url, "needs a host and a port", scheme)
        link = link_options(url, scheme, opts)  # all options checked before any connection
        return Device(SocketTransport(parts.hostname, parts.port), **link)
    path = (parts.netloc + parts.path) or ""
    if not path:
        raise bad(url, "needs a device path", scheme)
    baud = number(url, scheme, opts, "baud", int, 576000)
    link = link_options(url, scheme, opts)
    return Device(SerialTransport(path, baud), **link)
