"""tauhil's application protocol, carried in CPX function APP between HOST and GAP8.

Byte tables and the exchange are in docs/PROTOCOL.md.  Every message starts with
``<BB type, version>``; integers and float32 are little-endian.  No I/O here: encode a
message to bytes, decode bytes to a message or a DecodeError.
"""

from __future__ import annotations

import dataclasses
import functools
import struct
import zlib
from dataclasses import dataclass, field
from typing import ClassVar

PROTOCOL_VERSION = 1
CRTP_APP_PORT = 13
CRTP_APP_CHANNEL = 2
CRTP_MAX_PAYLOAD = 30
SCHEME_CODES = {"thesis": 0, "centered": 1}
SCHEME_NAMES = {v: k for k, v in SCHEME_CODES.items()}


class ErrorCode:
    MALFORMED = 1
    VERSION = 2
    BAD_CONFIG = 3
    TOO_LARGE = 4
    CRC = 5
    NOT_CONFIGURED = 6
    BUSY = 7
    UNKNOWN_TYPE = 8
    SHAPE = 9


class Capability:
    THESIS = 1 << 0
    CENTERED = 1 << 1
    REFINE = 1 << 2
    SUMS = 1 << 3
    CRTP_RESULTS = 1 << 4
    TIMING_MODEL = 1 << 5


class ResultFlag:
    VALID = 1 << 0
    NO_PREVIOUS = 1 << 1  # first frame, or the previous frame never arrived
    FILTERED_VALID = 1 << 2


class ConfigFlag:
    REPORT_SUMS = 1 << 0
    RESULTS_OVER_CRTP = 1 << 1


@dataclass(frozen=True)
class DecodeError:
    """Why a payload is not a valid message (decoders return it; they never raise)."""

    code: int
    text: str


@functools.lru_cache(maxsize=None)
def field_names(cls) -> tuple[str, ...]:
    """The fixed fields of a message class, in wire order (``tail`` is packed separately)."""
    return tuple(f.name for f in dataclasses.fields(cls) if f.name != "tail")


@dataclass(frozen=True)
class Message:
    TYPE: ClassVar[int]
    FORMAT: ClassVar[str]  # struct format of the fixed fields after <BB type, version>

    def fields(self) -> tuple:
        return tuple(getattr(self, name) for name in field_names(type(self)))

    def encode(self) -> bytes:
        return struct.pack("<BB" + self.FORMAT, self.TYPE, PROTOCOL_VERSION, *self.fields()) + self.tail_bytes()

    def tail_bytes(self) -> bytes:
        return b""

    @classmethod
    def from_fields(cls, values: tuple, tail: bytes):
        if tail:
            raise ValueError(f"{len(tail)} unexpected trailing bytes")
        return cls(*values)


@dataclass(frozen=True)
class Hello(Message):
    TYPE = 0x01
    FORMAT = ""


@dataclass(frozen=True)
class Info(Message):
    TYPE = 0x02
    FORMAT = "HHHIBB16s"
    capabilities: int
    max_width: int
    max_height: int
    max_frame_bytes: int
    max_refine: int
    max_stride: int
    name: bytes = b"tauhil-emulator"

    @classmethod
    def from_fields(cls, values: tuple, tail: bytes):
        if tail:
            raise ValueError(f"{len(tail)} unexpected trailing bytes")
        return cls(*values[:-1], name=values[-1].rstrip(b"\0"))


@dataclass(frozen=True)
class Config(Message):
    TYPE = 0x03
    FORMAT = "fHHBBBBff"
    f_px: float
    width: int
    height: int
    stride: int
    scheme: int
    refine: int
    flags: int
    ema_alpha: float
    tau_clamp_max_s: float  # 0 = no clamp


@dataclass(frozen=True)
class Configured(Config):
    """The device's answer to CONFIG: the configuration it now runs, echoed."""

    TYPE = 0x04


@dataclass(frozen=True)
class Frame(Message):
    TYPE = 0x10
    FORMAT = "IQHHII"
    seq: int
    t_us: int
    width: int
    height: int
    size: int
    crc32: int


def frame_crc(seq: int, t_us: int, width: int, height: int, data: bytes) -> int:
    """FRAME's crc32: CRC-32 (zlib) of its own fields <IQHHI (seq .. size), then the frame
    bytes, so that a damaged header fails the check as damaged pixels do."""
    fields = struct.pack("<IQHHI", seq, t_us, width, height, len(data))
    return zlib.crc32(data, zlib.crc32(fields))


@dataclass(frozen=True)
class Chunk(Message):
    TYPE = 0x11
    FORMAT = "II"
    seq: int
    offset: int
    tail: bytes = b""

    def tail_bytes(self) -> bytes:
        return self.tail

    @classmethod
    def from_fields(cls, values: tuple, tail: bytes):
        return cls(*values, tail=bytes(tail))


@dataclass(frozen=True)
class Query(Message):
    TYPE = 0x12
    FORMAT = "I"
    seq: int


MAX_RANGES = 8


@dataclass(frozen=True)
class Missing(Message):
    """The device's answer to QUERY while a frame is incomplete: byte ranges it lacks."""

    TYPE = 0x13
    FORMAT = "I"
    seq: int
    tail: tuple[tuple[int, int], ...] = field(default=())  # (offset, length) pairs, at most MAX_RANGES

    def tail_bytes(self) -> bytes:
        return bytes([len(self.tail)]) + b"".join(struct.pack("<II", o, n) for o, n in self.tail)

    @classmethod
    def from_fields(cls, values: tuple, tail: bytes):
        if not tail or tail[0] > MAX_RANGES or len(tail) != 1 + 8 * tail[0]:
            raise ValueError("bad range list")
        return cls(*values, tail=tuple(struct.iter_unpack("<II", tail[1:])))


@dataclass(frozen=True)
class Result(Message):
    TYPE = 0x20
    FORMAT = "IffffBI"
    seq: int
    tau_s: float
    of_x_per_s: float
    of_y_per_s: float
    tau_filtered_s: float
    flags: int
    compute_us: int

    @property
    def valid(self) -> bool:
        return bool(self.flags & ResultFlag.VALID)


@dataclass(frozen=True)
class Sums(Message):
    """The kernel's nine int64 sums of the first pass (hil.kernel.SUM_NAMES order)."""

    TYPE = 0x21
    FORMAT = "I9q"
    seq: int
    xx: int
    xy: int
    xg: int
    yy: int
    yg: int
    gg: int
    xt: int
    yt: int
    gt: int


MAX_ERROR_TEXT = 80


@dataclass(frozen=True)
class Error(Message):
    TYPE = 0x7F
    FORMAT = "BI"
    code: int
    seq: int
    tail: str = ""

    def tail_bytes(self) -> bytes:
        return self.tail.encode("utf-8", "replace")[:MAX_ERROR_TEXT]

    @classmethod
    def from_fields(cls, values: tuple, tail: bytes):
        return cls(*values, tail=bytes(tail).decode("utf-8", "replace"))


MESSAGES = {cls.TYPE: cls for cls in (Hello, Info, Config, Configured, Frame, Chunk, Query, Missing, Result,
                                      Sums, Error)}


def decode(payload: bytes) -> Message | DecodeError:
    """The message in an APP payload, or why it is not one."""
    if len(payload) < 2:
        return DecodeError(ErrorCode.MALFORMED, f"payload of {len(payload)} bytes is shorter than its 2-byte header")
    kind, version = payload[0], payload[1]
    if version != PROTOCOL_VERSION:
        return DecodeError(ErrorCode.VERSION, f"protocol version {version} unsupported; this side speaks {PROTOCOL_VERSION}")
    cls = MESSAGES.get(kind)
    if cls is None:
        return DecodeError(ErrorCode.UNKNOWN_TYPE, f"unknown message type 0x{kind:02x}")
    size = struct.calcsize("<" + cls.FORMAT)
    if len(payload) < 2 + size:
        return DecodeError(ErrorCode.MALFORMED, f"{cls.__name__} needs {2 + size} bytes, got {len(payload)}")
    try:
        values = struct.unpack_from("<" + cls.FORMAT, payload, 2)
        return cls.from_fields(values, payload[2 + size:])
    except (ValueError, struct.error) as error:
        return DecodeError(ErrorCode.MALFORMED, f"{cls.__name__}: {error}")


def crtp_header(port: int = CRTP_APP_PORT, channel: int = CRTP_APP_CHANNEL) -> int:
    """CRTP header byte: port << 4 | 3 << 2 | channel (the 3 marks a version-1 link header)."""
    return (port << 4) | (3 << 2) | channel


def crtp_app_packet(result: Result) -> bytes:
    """A RESULT as one CRTP app-channel packet: header byte, then the message (<= 30 bytes)."""
    payload = result.encode()
    if len(payload) > CRTP_MAX_PAYLOAD:
        raise ValueError(f"RESULT is {len(payload)} bytes; CRTP carries {CRTP_MAX_PAYLOAD}")
    return bytes([crtp_header()]) + payload
