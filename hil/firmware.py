"""The emulated GAP8 application: what the AI-deck runs between its CPX link and the kernel.

``Firmware.handle(payload)`` takes one APP payload from the host and returns the APP
payloads to send back, in order.  It never raises on bad input: a malformed message is
counted and answered with ERROR.  Its memory is bounded by one configuration: one frame
being assembled, its byte map, the previous frame, and the last answer.

Frames: FRAME announces (seq, size, CRC-32); CHUNKs fill it at their offsets, in any
order, any number of times.  When every byte is in, the CRC decides: a match runs the
kernel on (previous frame, this frame) and answers RESULT (and SUMS when asked); a
mismatch answers ERROR CRC and forgets the frame.  Each seq is computed once: a FRAME or
QUERY for the last answered seq gets the same answer again, so that a host may retry
without moving the filter.  QUERY for the frame being assembled answers MISSING.

Timing (``timing="gap8"``): each frame costs the cycle model below, on 8 cluster cores at
175 MHz; the device is busy that long after a frame completes, and a FRAME that
arrives meanwhile is refused with ERROR BUSY.
"""

from __future__ import annotations

import math
import struct
import time
from collections import Counter
from dataclasses import dataclass

import numpy as np

from hil import protocol as p
from hil.kernel import MAX_SIDE_PX, Kernel, KernelConfig

MAX_FRAME_BYTES = MAX_SIDE_PX * MAX_SIDE_PX
DEVICE_NAME = b"tauhil-emulator"
CAPABILITIES = (p.Capability.THESIS | p.Capability.CENTERED | p.Capability.REFINE | p.Capability.SUMS
                | p.Capability.CRTP_RESULTS | p.Capability.TIMING_MODEL)
MAX_REFINE, MAX_STRIDE = 8, 64
CHUNK_PREFIX = bytes([p.Chunk.TYPE, p.PROTOCOL_VERSION])
CHUNK_FIELDS = struct.Struct("<" + p.Chunk.FORMAT)
CHUNK_HEADER_BYTES = 2 + CHUNK_FIELDS.size


@dataclass(frozen=True)
class Gap8Timing:
    """A cycle model of the kernel on GAP8 (documented estimates, not measurements).

    Per sample, a single pass costs the Sobel (12 integer adds and shifts), G2, and nine
    multiply-accumulates into int64 (two 32-bit MACs each): about 40 cycles.  A refine
    pass adds the bilinear warp over every pixel (4 loads, 4 multiplies, 2 shifts: about
    14 cycles) and another 40 per sample.  Work splits over 8 cores; the 3x3 solve in
    software float32 (about 6,000 cycles) and the per-frame set-up and DMA of the frame
    into L1 (about 1 cycle per byte, on the fabric controller) do not.
    """

    clock_hz: float = 175e6
    cores: int = 8
    cycles_per_sample: float = 40.0
    cycles_per_warped_pixel: float = 14.0
    solve_cycles: float = 6000.0
    cycles_per_frame_byte: float = 1.0

    def seconds(self, config: KernelConfig, n_samples: int) -> float:
        pixels = config.width * config.height
        parallel = n_samples * self.cycles_per_sample * (1 + config.refine)
        parallel += pixels * self.cycles_per_warped_pixel * config.refine
        serial = self.solve_cycles * (1 + config.refine) + pixels * self.cycles_per_frame_byte
        return (parallel / self.cores + serial) / self.clock_hz


class Assembly:
    """One frame being assembled: its buffer and which bytes have arrived."""

    def __init__(self, header: p.Frame) -> None:
        self.header = header
        self.data = bytearray(header.size)
        self.have = bytearray(header.size)  # 1 where a byte has arrived
        self.count = 0

    def add(self, offset: int, data: bytes) -> bool:
        end = offset + len(data)
        if end > self.header.size:
            return False
        self.data[offset:end] = data
        self.count += len(data) - self.have.count(1, offset, end)
        self.have[offset:end] = b"\x01" * len(data)
        return True

    @property
    def complete(self) -> bool:
        return self.count == self.header.size

    def missing(self) -> tuple[tuple[int, int], ...]:
        """Up to MAX_RANGES (offset, length) runs of bytes not yet received."""
        ranges, pos = [], 0
        while len(ranges) < p.MAX_RANGES:
            start = self.have.find(0, pos)
            if start < 0:
                break
            end = self.have.find(1, start)
            end = len(self.have) if end < 0 else end
            ranges.append((start, end - start))
            pos = end
        return tuple(ranges)


class Filter:
    """EMA of tau in float32, as firmware would keep it (reference.Ema's rule)."""

    def __init__(self, alpha: float, clamp_max_s: float) -> None:
        self.alpha = np.float32(alpha)
        self.clamp_max_s = clamp_max_s
        self.value = math.nan

    def update(self, tau_s: float) -> float:
        sample = float(tau_s)
        if self.clamp_max_s > 0 and not math.isnan(sample):
            sample = min(max(sample, 0.0), self.clamp_max_s)
        if math.isfinite(sample):
            self.value = sample if math.isnan(self.value) else float(
                np.float32(self.alpha * np.float32(sample) + (np.float32(1) - self.alpha) * np.float32(self.value)))
        return self.value


class Firmware:
    """The device application.  ``timing``: "none" (answer at once) or "gap8"."""

    def __init__(self, timing: str = "none", clock=time.monotonic) -> None:
        if timing not in ("none", "gap8"):
            raise ValueError(f"timing must be 'none' or 'gap8', got {timing!r}")
        self.timing = Gap8Timing() if timing == "gap8" else None
        self.clock = clock
        self.counters: Counter[str] = Counter()
        self.config: p.Config | None = None
        self.kernel: Kernel | None = None
        self.filter: Filter | None = None
        self.assembly: Assembly | None = None
        self.prev: tuple[int, np.ndarray] | None = None
        self.prev_t_us = 0
        self.last_answer: tuple[int, list[bytes]] | None = None
        self.busy_until = 0.0
        self.wifi_clients = 0

    # -- the ESP32's notices -------------------------------------------------------

    def on_wifi_ctrl(self, data: bytes) -> None:
        """WIFI_CTRL from the ESP32: ``32 01`` a client connected, ``32 00`` it left."""
        if data[:1] == b"\x32" and len(data) >= 2:
            self.wifi_clients = 1 if data[1] else 0
            self.counters["wifi_connect" if data[1] else "wifi_disconnect"] += 1

    # -- messages ------------------------------------------------------------------

    def error(self, code: int, text: str, seq: int = 0) -> list[bytes]:
        self.counters[f"error_{code}"] += 1
        return [p.Error(code, seq, text).encode()]

    def handle(self, payload: bytes) -> list[bytes]:
        if payload[:2] == CHUNK_PREFIX and len(payload) >= CHUNK_HEADER_BYTES and self.kernel is not None:
            # The hot path (a frame is ~26 chunks over TCP): no message object for CHUNK.
            seq, offset = CHUNK_FIELDS.unpack_from(payload, 2)
            self.counters["chunk"] += 1
            return self.add_chunk(seq, offset, payload[CHUNK_HEADER_BYTES:])
        message = p.decode(payload)
        if isinstance(message, p.DecodeError):
            self.counters["malformed"] += 1
            return self.error(message.code, message.text)
        self.counters[type(message).__name__.lower()] += 1
        if isinstance(message, p.Hello):
            return [p.Info(CAPABILITIES, MAX_SIDE_PX, MAX_SIDE_PX, MAX_FRAME_BYTES, MAX_REFINE, MAX_STRIDE,
                           DEVICE_NAME).encode()]
        if isinstance(message, p.Config):
            return self.configure(message)
        if self.kernel is None:
            return self.error(p.ErrorCode.NOT_CONFIGURED, "send CONFIG first", getattr(message, "seq", 0))
        if isinstance(message, p.Frame):
            return self.start_frame(message)
        if isinstance(message, p.Chunk):
            return self.add_chunk(message.seq, message.offset, message.tail)
        if isinstance(message, p.Query):
            return self.query(message.seq)
        return self.error(p.ErrorCode.UNKNOWN_TYPE, f"{type(message).__name__} is not for the device")

    def configure(self, config: p.Config) -> list[bytes]:
        if type(config) is not p.Config:
            return self.error(p.ErrorCode.UNKNOWN_TYPE, "CONFIGURED is not for the device")
        if config.scheme not in p.SCHEME_NAMES:
            return self.error(p.ErrorCode.BAD_CONFIG, f"unknown scheme code {config.scheme}")
        if not (0.0 <= config.ema_alpha <= 1.0) or not math.isfinite(config.tau_clamp_max_s):
            return self.error(p.ErrorCode.BAD_CONFIG, "ema_alpha must be in [0, 1] and the clamp finite")
        try:
            kernel_config = KernelConfig(float(config.f_px), config.width, config.height, config.stride,
                                         p.SCHEME_NAMES[config.scheme], config.refine)
        except ValueError as error:
            return self.error(p.ErrorCode.BAD_CONFIG, str(error))
        if config != self.config:  # an identical CONFIG (a host resuming) keeps the state
            self.config, self.kernel = config, Kernel(kernel_config)
            self.filter = Filter(config.ema_alpha, config.tau_clamp_max_s)
            self.assembly, self.prev, self.last_answer = None, None, None
        return [p.Configured(*config.fields()).encode()]

    def start_frame(self, header: p.Frame) -> list[bytes]:
        if self.last_answer is not None and header.seq == self.last_answer[0]:
            self.counters["repeat"] += 1
            return list(self.last_answer[1])
        if (header.width, header.height) != (self.config.width, self.config.height) \
                or header.size != header.width * header.height:
            return self.error(p.ErrorCode.SHAPE, f"frame {header.width}x{header.height} ({header.size} B) does not "
                                                 f"match the configured {self.config.width}x{self.config.height}",
                              header.seq)
        if self.timing is not None and self.clock() < self.busy_until:
            return self.error(p.ErrorCode.BUSY, "still computing the previous frame", header.seq)
        self.assembly = Assembly(header)
        return []

    def add_chunk(self, seq: int, offset: int, data: bytes) -> list[bytes]:
        assembly = self.assembly
        if assembly is None or seq != assembly.header.seq:
            self.counters["stray_chunk"] += 1
            return []  # a chunk of a frame we are not assembling (refused, or already done)
        if not assembly.add(offset, data):
            return self.error(p.ErrorCode.MALFORMED, f"chunk at {offset} overruns the frame", seq)
        if not assembly.complete:
            return []
        self.assembly = None
        h = assembly.header
        if p.frame_crc(h.seq, h.t_us, h.width, h.height, assembly.data) != h.crc32:
            return self.error(p.ErrorCode.CRC, "frame CRC-32 mismatch; resend the frame", assembly.header.seq)
        return self.compute(assembly.header, assembly.data)

    def query(self, seq: int) -> list[bytes]:
        if self.last_answer is not None and self.last_answer[0] == seq:
            return list(self.last_answer[1])
        if self.assembly is not None and self.assembly.header.seq == seq:
            return [p.Missing(seq, self.assembly.missing()).encode()]
        return self.error(p.ErrorCode.MALFORMED, f"no frame {seq} in progress; send it again", seq)

    def compute(self, header: p.Frame, data: bytearray) -> list[bytes]:
        config = self.config
        frame = np.frombuffer(bytes(data), dtype=np.uint8).reshape(config.height, config.width)
        started = time.perf_counter()
        flags, theta, sums = p.ResultFlag.NO_PREVIOUS, np.full(3, np.nan, dtype=np.float32), None
        if self.prev is not None and self.prev[0] == header.seq - 1:
            dt_s = (header.t_us - self.prev_t_us) * 1e-6
            if dt_s > 0:
                result = self.kernel.estimate(self.prev[1], frame, dt_s)
                theta, sums = result.theta, result.sums
                flags = p.ResultFlag.VALID if result.valid else 0
        tau_s = math.nan if not flags & p.ResultFlag.VALID else (
            math.inf if theta[2] == 0 else float(np.float32(1) / theta[2]))
        filtered = self.filter.update(tau_s)
        if math.isfinite(filtered):
            flags |= p.ResultFlag.FILTERED_VALID
        compute_s = time.perf_counter() - started
        if self.timing is not None:
            compute_s = self.timing.seconds(self.kernel.config, self.kernel.n_samples)
            self.busy_until = self.clock() + compute_s
        answer = [p.Result(header.seq, tau_s, float(theta[0]), float(theta[1]), filtered, flags,
                           min(int(compute_s * 1e6), 2**32 - 1)).encode()]
        if sums is not None and config.flags & p.ConfigFlag.REPORT_SUMS:
            answer.append(p.Sums(header.seq, *(int(v) for v in sums)).encode())
        self.prev, self.prev_t_us = (header.seq, frame), header.t_us
        self.last_answer = (header.seq, answer)
        self.counters["frames_computed"] += 1
        return list(answer)

    @property
    def compute_delay_s(self) -> float:
        """How long the host must wait for the last answer under the timing model."""
        return max(0.0, self.busy_until - self.clock()) if self.timing is not None else 0.0

