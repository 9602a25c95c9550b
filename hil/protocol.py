"""tauhil's application protocol, version 2, carried in CPX function APP between HOST and GAP8.

Byte tables, sessions and the exchange are in docs/PROTOCOL.md; the numbers are in
hil.limits.  Every message is ``<BB type, version>``, its fields, then a CRC-16 of
everything before it; integers and float32 are little-endian.  No I/O here: encode a
message to bytes, decode bytes to a message or a DecodeError.

This module is longer than most (about 370 lines) because it is the protocol's one
table: each message class is its wire layout, and splitting them would scatter it.
"""

from __future__ import annotations

import binascii
import dataclasses
import functools
import struct
import zlib
from dataclasses import dataclass
from typing import ClassVar

from hil import limits as L

PROTOCOL_VERSION = L.PROTOCOL_VERSION
CRC_BYTES = L.MESSAGE_CRC_BYTES
MAX_RANGES = L.MAX_RANGES
MAX_ERROR_TEXT = L.MAX_ERROR_TEXT_BYTES
CRTP_APP_PORT, CRTP_APP_CHANNEL, CRTP_MAX_PAYLOAD = L.CRTP_APP_PORT, L.CRTP_APP_CHANNEL, L.CRTP_MAX_PAYLOAD_BYTES
SCHEME_CODES = {"thesis": L.SCHEME_THESIS, "centered": L.SCHEME_CENTERED}
SCHEME_NAMES = {v: k for k, v in SCHEME_CODES.items()}


def named_constants(name: str, prefix: str, doc: str, **more: int) -> type:
    """A namespace class of hil.limits' constants whose names start with ``prefix``, each
    under its name without it (``ERR_BUSY`` is ``ErrorCode.BUSY``), and ``more``."""
    members = {key[len(prefix):]: value for key, value in L.constants().items() if key.startswith(prefix)}
    return type(name, (), {"__doc__": doc, "__module__": __name__, **members, **more})


ErrorCode = named_constants("ErrorCode", "ERR_", "ERROR's code field.")
# IMU is both bits: the IMU path of CONFIG flags 2 and 3
Capability = named_constants("Capability", "CAP_", "INFO's capability bits.", IMU=L.CAP_DEROTATE | L.CAP_TILTED_PLANE)
ResultFlag = named_constants("ResultFlag", "RESULT_", "RESULT's flag bits.")
ConfigFlag = named_constants("ConfigFlag", "CONFIG_", "CONFIG's flag bits.")
ImuFlag = named_constants("ImuFlag", "FRAME_HAS_", "FRAME's imu_flags bits.")


def crc16(data: bytes) -> int:
    """CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF): what ends every message."""
    return binascii.crc_hqx(data, 0xFFFF)


def seal(body: bytes) -> bytes:
    """A message body (type, version, fields) with its CRC-16 appended."""
    return body + struct.pack("<H", crc16(body))


@dataclass(frozen=True)
class DecodeError:
    """Why a payload is not a valid message (decoders return it; they never raise).
    ``version`` is the payload's version byte, when it had one."""

    code: int
    text: str
    version: int | None = None


@functools.lru_cache(maxsize=None)
def fixed_fields(cls) -> tuple[str, ...]:
    """The names of a message class's fixed fields, in wire order (the variable part,
    if any, is the last field and packed by the class itself)."""
    names = tuple(f.name for f in dataclasses.fields(cls))
    return names[:-1] if cls.VARIABLE else names


@functools.lru_cache(maxsize=None)
def fixed_struct(cls) -> struct.Struct:
    """The struct of a message class's type, version and fixed fields."""
    return struct.Struct("<BB" + cls.FORMAT)


@dataclass(frozen=True)
class Message:
    """A protocol message: TYPE, the struct FORMAT of its fixed fields, and optionally a
    variable part (VARIABLE) after them."""

    TYPE: ClassVar[int]
    FORMAT: ClassVar[str]
    VARIABLE: ClassVar[bool] = False

    def fields(self) -> tuple:
        """The fixed fields' values, in wire order."""
        return tuple(getattr(self, name) for name in fixed_fields(type(self)))

    def encode(self) -> bytes:
        """The message's bytes, CRC-16 included."""
        return seal(fixed_struct(type(self)).pack(self.TYPE, PROTOCOL_VERSION, *self.fields()) + self.variable_bytes())

    def variable_bytes(self) -> bytes:
        """The bytes after the fixed fields (none for most messages)."""
        return b""

    @classmethod
    def from_wire(cls, values: tuple, variable: bytes):
        """The message from its unpacked fixed fields and the bytes after them."""
        if variable:
            raise ValueError(f"{len(variable)} unexpected trailing bytes")
        return cls(*values)


@dataclass(frozen=True)
class Hello(Message):
    """Host → device: start a session (0) or resume the one with this id."""

    TYPE = L.MSG_HELLO
    FORMAT = "I"
    session: int = 0


@dataclass(frozen=True)
class Info(Message):
    """Device → host: what the device can do, and the session HELLO started or resumed."""

    TYPE = L.MSG_INFO
    FORMAT = f"HHHIBBIB{L.DEVICE_NAME_BYTES}s"
    capabilities: int
    max_width: int
    max_height: int
    max_frame_bytes: int
    max_refine: int
    max_stride: int
    session: int
    resumed: int
    name: bytes = b"tauhil-emulator"

    @classmethod
    def from_wire(cls, values: tuple, variable: bytes):
        """INFO with its name's NUL padding removed."""
        if variable:
            raise ValueError(f"{len(variable)} unexpected trailing bytes")
        return cls(*values[:-1], name=values[-1].rstrip(b"\0"))


@dataclass(frozen=True)
class Config(Message):
    """Host → device: the estimator to run on frames of this shape."""

    TYPE = L.MSG_CONFIG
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

    TYPE = L.MSG_CONFIGURED


NO_VECTOR = (0.0, 0.0, 0.0)


@dataclass(frozen=True)
class Frame(Message):
    """Host → device: a frame's header, and the IMU at its time (docs/PROTOCOL.md §2)."""

    TYPE = L.MSG_FRAME
    FORMAT = "IQHHIIB3f3f"
    seq: int
    t_us: int
    width: int
    height: int
    size: int
    crc32: int
    imu_flags: int = 0
    gyro_rad_s: tuple[float, float, float] = NO_VECTOR
    normal: tuple[float, float, float] = NO_VECTOR

    def fields(self) -> tuple:
        """The fixed fields in wire order, the two vectors flattened."""
        return (self.seq, self.t_us, self.width, self.height, self.size, self.crc32, self.imu_flags,
                *self.gyro_rad_s, *self.normal)

    @classmethod
    def from_wire(cls, values: tuple, variable: bytes):
        """FRAME with its vectors as tuples."""
        if variable:
            raise ValueError(f"{len(variable)} unexpected trailing bytes")
        return cls(*values[:7], gyro_rad_s=tuple(values[7:10]), normal=tuple(values[10:13]))


def frame_crc(seq: int, t_us: int, width: int, height: int, data: bytes) -> int:
    """FRAME's crc32: CRC-32 (zlib) of its own fields <IQHHI (seq .. size), then the frame
    bytes, so that a frame whose header and pixels do not belong together fails."""
    fields = struct.pack("<IQHHI", seq, t_us, width, height, len(data))
    return zlib.crc32(data, zlib.crc32(fields))


@dataclass(frozen=True)
class Chunk(Message):
    """Host → device: frame bytes from ``offset``."""

    TYPE = L.MSG_CHUNK
    FORMAT = "II"
    VARIABLE = True
    seq: int
    offset: int
    data: bytes = b""

    def variable_bytes(self) -> bytes:
        """The frame bytes."""
        return self.data

    @classmethod
    def from_wire(cls, values: tuple, variable: bytes):
        """CHUNK with its frame bytes."""
        return cls(*values, data=bytes(variable))


CHUNK_OVERHEAD_BYTES = fixed_struct(Chunk).size + CRC_BYTES  # what a CHUNK adds to its frame bytes


@dataclass(frozen=True)
class Query(Message):
    """Host → device: what became of frame ``seq``?"""

    TYPE = L.MSG_QUERY
    FORMAT = "I"
    seq: int


@dataclass(frozen=True)
class Missing(Message):
    """Device → host: byte ranges of frame ``seq`` it still lacks."""

    TYPE = L.MSG_MISSING
    FORMAT = "I"
    VARIABLE = True
    seq: int
    ranges: tuple[tuple[int, int], ...] = ()  # (offset, length) pairs, at most MAX_RANGES

    def variable_bytes(self) -> bytes:
        """The range count, then each (offset, length)."""
        return bytes([len(self.ranges)]) + b"".join(struct.pack("<II", o, n) for o, n in self.ranges)

    @classmethod
    def from_wire(cls, values: tuple, variable: bytes):
        """MISSING with its ranges; ValueError if the list is malformed."""
        if not variable or variable[0] > MAX_RANGES or len(variable) != 1 + 8 * variable[0]:
            raise ValueError("bad range list")
        return cls(*values, ranges=tuple(struct.iter_unpack("<II", variable[1:])))


@dataclass(frozen=True)
class Result(Message):
    """Device → host: the estimate from frame ``seq`` (and the one before it)."""

    TYPE = L.MSG_RESULT
    FORMAT = "IffffBI"
    seq: int
    tau_s: float
    of_x_per_s: float
    of_y_per_s: float
    tau_filtered_s: float
    flags: int
    compute: int  # µs, or instructions with ResultFlag.COMPUTE_INSTRUCTIONS

    @property
    def valid(self) -> bool:
        """Whether tau and OF hold an estimate."""
        return bool(self.flags & ResultFlag.VALID)


@dataclass(frozen=True)
class Sums(Message):
    """The kernel's nine int64 sums of the first pass (hil.kernel.SUM_NAMES order)."""

    TYPE = L.MSG_SUMS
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

    def values(self) -> list[int]:
        """The nine sums, in hil.kernel.SUM_NAMES order."""
        return list(self.fields()[1:])


@dataclass(frozen=True)
class Error(Message):
    """Device → host: what went wrong, about frame ``seq`` (0 if none)."""

    TYPE = L.MSG_ERROR
    FORMAT = "BI"
    VARIABLE = True
    code: int
    seq: int
    text: str = ""

    def variable_bytes(self) -> bytes:
        """The text, UTF-8, cut at MAX_ERROR_TEXT bytes."""
        return self.text.encode("utf-8", "replace")[:MAX_ERROR_TEXT]

    @classmethod
    def from_wire(cls, values: tuple, variable: bytes):
        """ERROR with its text; ValueError if the text is too long."""
        if len(variable) > MAX_ERROR_TEXT:
            raise ValueError(f"text of {len(variable)} bytes is longer than {MAX_ERROR_TEXT}")
        return cls(*values, text=bytes(variable).decode("utf-8", "replace"))


MESSAGES = {cls.TYPE: cls for cls in (Hello, Info, Config, Configured, Frame, Chunk, Query, Missing, Result,
                                      Sums, Error)}


def decode(payload: bytes) -> Message | DecodeError:
    """The message in an APP payload, or why it is not one (docs/PROTOCOL.md §2's order)."""
    if len(payload) < 2 + CRC_BYTES:
        return DecodeError(ErrorCode.MALFORMED, f"payload of {len(payload)} bytes is shorter than a message (4)")
    body = payload[:-CRC_BYTES]
    version = payload[1]
    if crc16(body) != int.from_bytes(payload[-CRC_BYTES:], "little"):
        return DecodeError(ErrorCode.CORRUPT, "message CRC-16 mismatch (damaged, or another protocol version)",
                           version)
    if version != PROTOCOL_VERSION:
        return DecodeError(ErrorCode.VERSION, f"protocol version {version} unsupported; this side speaks "
                                              f"{PROTOCOL_VERSION}", version)
    cls = MESSAGES.get(payload[0])
    if cls is None:
        return DecodeError(ErrorCode.UNKNOWN_TYPE, f"unknown message type 0x{payload[0]:02x}", version)
    fixed = fixed_struct(cls)
    if len(body) < fixed.size:
        return DecodeError(ErrorCode.MALFORMED, f"{cls.__name__} needs {fixed.size + CRC_BYTES} bytes, got "
                                                f"{len(payload)}", version)
    try:
        return cls.from_wire(fixed.unpack_from(body)[2:], body[fixed.size:])
    except (ValueError, struct.error) as error:
        return DecodeError(ErrorCode.MALFORMED, f"{cls.__name__}: {error}", version)


def crtp_header(port: int = CRTP_APP_PORT, channel: int = CRTP_APP_CHANNEL) -> int:
    """CRTP header byte: port << 4 | 3 << 2 | channel (the 3 marks a version-1 link header)."""
    return (port << 4) | (3 << 2) | channel


def crtp_app_packet(result: Result) -> bytes:
    """A RESULT as one CRTP app-channel packet: header byte, then the message (<= 30 bytes)."""
    payload = result.encode()
    if len(payload) > CRTP_MAX_PAYLOAD:
        raise ValueError(f"RESULT is {len(payload)} bytes; CRTP carries {CRTP_MAX_PAYLOAD}")
    return bytes([crtp_header()]) + payload
