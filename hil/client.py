"""The host's side of the link: configure a device and send it frames.

``Device`` speaks the application protocol (hil.protocol) in CPX packets (hil.cpx)
over any transport (hil.transports).  It offers:

* ``info()`` and ``configure(...)``;
* ``process(frame, seq, t_s)``: lockstep.  It sends the frame and waits for its answer,
  asking again (QUERY) on a timeout, resending the byte ranges the device reports
  missing, and the whole frame after a CRC error, up to ``retries`` rounds.  A lost
  link is reported in ``events`` and reconnected (HELLO and the same CONFIG, which
  keeps the device's state) up to ``reconnects`` times;
* ``stream(frames, rate_hz)``: sends at the given rate without waiting, and accounts
  for every frame as answered, dropped by a busy device, or lost on the link.

Every frame sent ends as an ``Answer``: a result, or an explicit loss with its reason.
"""

from __future__ import annotations

import math
import struct
import time
from dataclasses import dataclass, field

import numpy as np

from hil import cpx, protocol as p
from hil.transports import LinkClosed


CHUNK_FIELDS = struct.Struct("<" + p.Chunk.FORMAT)
RESENDABLE = (p.ErrorCode.CRC, p.ErrorCode.MALFORMED, p.ErrorCode.BUSY, p.ErrorCode.SHAPE)


class DeviceError(RuntimeError):
    """The device refused the session: a protocol mismatch or a rejected CONFIG."""


@dataclass
class Answer:
    """What became of one frame.  Exactly one of ``result`` and ``loss`` is set."""

    seq: int
    t_s: float
    result: p.Result | None = None
    sums: p.Sums | None = None
    loss: str | None = None
    latency_s: float = math.nan
    retries: int = 0


@dataclass
class LinkEvent:
    t_s: float
    kind: str  # "disconnected", "reconnected", "gave up"
    detail: str


@dataclass
class Device:
    transport: object
    results_over_crtp: bool = False
    timeout_s: float = 0.5
    retries: int = 12
    reconnects: int = 3
    events: list[LinkEvent] = field(default_factory=list)

    def __post_init__(self) -> None:
        self.framing = self.transport.framing
        self.frame_packet = cpx.frame_tcp if self.framing == "tcp" else cpx.frame_uart
        self.app_header = cpx.header_bytes(cpx.Target.GAP8, cpx.Target.HOST, cpx.Function.APP)
        self.max_data = cpx.TCP_MAX_DATA if self.framing == "tcp" else cpx.UART_MAX_DATA
        self.chunk_bytes = self.max_data - 10  # CHUNK's own header: type, version, seq, offset
        self.config: p.Config | None = None
        self.started = time.monotonic()
        self.reset_link_state()

    def reset_link_state(self) -> None:
        self.decoder = cpx.TcpDecoder() if self.framing == "tcp" else cpx.UartDecoder()
        self.inbox: list[p.Message] = []
        self.peer_ready = self.framing == "tcp"
        self.in_sync = self.framing == "tcp"

    # -- packets -------------------------------------------------------------------

    def send(self, payloads: list[bytes]) -> None:
        packets = [self.frame_packet(self.app_header, payload) for payload in payloads]
        if self.framing == "tcp":
            self.transport.write(b"".join(packets))
            return
        self.sync_uart()
        for packet in packets:  # UART: one packet in flight, then wait for the peer's FF 00
            deadline = time.monotonic() + self.timeout_s
            while not self.peer_ready:
                if not self.pump(deadline - time.monotonic()):
                    if time.monotonic() >= deadline:
                        self.peer_ready = True  # an FF 00 was lost; go on, the retries recover
            self.transport.write(packet)
            self.peer_ready = False

    def sync_uart(self) -> None:
        """UART start-up: wait for the device's FF 00 and echo it.  A device already in
        sync with an earlier host does not beacon, so offer FF 00 every 100 ms too."""
        deadline = time.monotonic() + max(1.0, 4 * self.timeout_s)
        while not self.in_sync:
            if time.monotonic() >= deadline:
                raise LinkClosed("no FF 00 from the device on the UART; is it running?")
            self.transport.write(cpx.UART_ACK)
            self.pump(min(0.1, deadline - time.monotonic()))

    def pump(self, timeout_s: float) -> bool:
        """Read what arrives within timeout_s into ``inbox``; True if anything came."""
        data = self.transport.read(max(0.0, timeout_s))
        if not data:
            return False
        for event in self.decoder.feed(data):
            if event is cpx.ACK:
                if not self.in_sync:
                    self.in_sync = True
                    self.transport.write(cpx.UART_ACK)
                self.peer_ready = True
                continue
            if event is cpx.CORRUPT:
                self.transport.write(cpx.UART_ACK)
                continue
            if self.framing == "uart":
                self.transport.write(cpx.UART_ACK)
            payload = None
            if event.function == cpx.Function.APP:
                payload = event.data
            elif event.function == cpx.Function.CRTP and event.data[:1] == bytes([p.crtp_header()]):
                payload = event.data[1:]  # a RESULT the STM32 forwarded on the app channel
            if payload is not None:
                message = p.decode(payload)
                if not isinstance(message, p.DecodeError):
                    self.inbox.append(message)
        if getattr(self.decoder, "broken", False):
            raise LinkClosed("the device's byte stream broke (bad CPX length)")
        return True

    def wait_for(self, accept, timeout_s: float):
        """The first inbox message for which ``accept`` is true, or None after timeout_s."""
        deadline = time.monotonic() + timeout_s
        while True:
            for i, message in enumerate(self.inbox):
                if accept(message):
                    return self.inbox.pop(i)
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                return None
            if not self.pump(remaining) and self.transport.idle():
                return None  # nothing can arrive until we send again

    # -- session -------------------------------------------------------------------

    def info(self) -> p.Info:
        for _ in range(max(1, self.retries // 3)):
            self.send([p.Hello().encode()])
            reply = self.wait_for(lambda m: isinstance(m, (p.Info, p.Error)), max(1.0, 4 * self.timeout_s))
            if isinstance(reply, p.Info):
                return reply
            if isinstance(reply, p.Error) and reply.code == p.ErrorCode.VERSION:
                raise DeviceError(f"device protocol mismatch: {reply.tail}")
        raise DeviceError("the device did not answer HELLO: not a tauhil device, or not running")

    def configure(self, f_px: float, width: int, height: int, stride: int = 1, scheme: str = "thesis",
                  refine: int = 0, ema_alpha: float = 0.99, tau_clamp_max_s: float = 10.0,
                  report_sums: bool = False) -> p.Configured:
        flags = (p.ConfigFlag.REPORT_SUMS if report_sums else 0) | \
                (p.ConfigFlag.RESULTS_OVER_CRTP if self.results_over_crtp else 0)
        if scheme not in p.SCHEME_CODES:
            raise ValueError(f"unknown scheme {scheme!r}; expected one of {', '.join(p.SCHEME_CODES)}")
        config = p.Config(float(np.float32(f_px)), width, height, stride, p.SCHEME_CODES[scheme], refine, flags,
                          float(np.float32(ema_alpha)), float(np.float32(tau_clamp_max_s)))
        return self.apply_config(config)

    def apply_config(self, config: p.Config) -> p.Configured:
        rejections = 0
        for _ in range(self.retries):
            self.send([config.encode()])
            reply = self.wait_for(lambda m: isinstance(m, (p.Configured, p.Error)), self.timeout_s)
            if isinstance(reply, p.Error) and reply.code == p.ErrorCode.BAD_CONFIG:
                rejections += 1  # twice, so that one damaged CONFIG is not taken for a refusal
                if rejections == 2:
                    raise DeviceError(f"the device rejected CONFIG: {reply.tail}")
            if isinstance(reply, p.Configured) and reply.fields() == config.fields():
                self.config = config
                return reply  # (a damaged CONFIG is echoed damaged, and sent again)
        raise DeviceError("the device did not answer CONFIG")

    def reconnect(self, why: str) -> None:
        self.events.append(LinkEvent(time.monotonic() - self.started, "disconnected", why))
        for attempt in range(self.reconnects):
            time.sleep(0.05 * (attempt + 1))
            try:
                self.transport.close()
                self.transport = self.transport.reopen()
                self.reset_link_state()
                self.info()
                if self.config is not None:
                    self.apply_config(self.config)
                self.events.append(LinkEvent(time.monotonic() - self.started, "reconnected", f"attempt {attempt + 1}"))
                return
            except (LinkClosed, DeviceError) as error:
                why = str(error)
        self.events.append(LinkEvent(time.monotonic() - self.started, "gave up", why))
        raise LinkClosed(f"link lost and not regained after {self.reconnects} attempts: {why}")

    # -- frames --------------------------------------------------------------------

    def frame_messages(self, frame: np.ndarray, seq: int, t_s: float, ranges=None) -> list[bytes]:
        data = np.ascontiguousarray(frame, dtype=np.uint8).tobytes()
        height, width = frame.shape
        t_us = int(round(t_s * 1e6))
        messages = [] if ranges is not None else [
            p.Frame(seq, t_us, width, height, len(data), p.frame_crc(seq, t_us, width, height, data)).encode()]
        prefix = bytes([p.Chunk.TYPE, p.PROTOCOL_VERSION])  # CHUNK, packed directly: the hot path
        for start, length in ranges if ranges is not None else [(0, len(data))]:
            for offset in range(start, start + length, self.chunk_bytes):
                end = min(offset + self.chunk_bytes, start + length)
                messages.append(prefix + CHUNK_FIELDS.pack(seq, offset) + data[offset:end])
        return messages

    def process(self, frame: np.ndarray, seq: int, t_s: float, overlap=None) -> Answer:
        """Lockstep: send one frame and wait for what becomes of it.

        overlap: optional callable run once after the frame is sent, while the device
        computes (the host's own work on the frame, say), before waiting for the answer.
        """
        finish = self.begin(frame, seq, t_s)
        if overlap is not None:
            overlap()
        return finish()

    def begin(self, frame: np.ndarray, seq: int, t_s: float):
        """``process`` in two halves: send the frame now; the callable returned waits for
        what becomes of it (with the same retries) and returns the Answer."""
        if self.config is None:
            raise DeviceError("configure() the device before sending frames")
        if frame.shape != (self.config.height, self.config.width) or frame.dtype != np.uint8:
            raise ValueError(f"frame must be uint8 {self.config.height}x{self.config.width}, got "
                             f"{frame.dtype} {frame.shape}")
        exchange = self.exchange(frame, seq, t_s)
        next(exchange)  # runs to the first successful send

        def finish() -> Answer:
            try:
                next(exchange)
            except StopIteration as done:
                return done.value
            raise RuntimeError("the frame exchange yielded twice")

        return finish

    def exchange(self, frame: np.ndarray, seq: int, t_s: float):
        """A generator: yields once, after the frame's first successful send; returns the Answer."""
        started = time.monotonic()
        self.last_error = ""
        want_sums = bool(self.config.flags & p.ConfigFlag.REPORT_SUMS)
        answer = Answer(seq, t_s)
        pending = self.frame_messages(frame, seq, t_s)
        sent = False
        for attempt in range(self.retries + 1):
            answer.retries = attempt
            try:
                self.send(pending)
                if not sent:
                    sent = True
                    yield
                outcome = self.await_answer(seq, want_sums, answer)
            except LinkClosed as error:
                self.reconnect(str(error))
                pending = self.frame_messages(frame, seq, t_s)
                continue
            if outcome == "done":
                answer.latency_s = time.monotonic() - started
                self.inbox = [m for m in self.inbox if getattr(m, "seq", seq + 1) > seq]  # stale repeats
                return answer
            if isinstance(outcome, tuple):  # ranges the device lacks
                pending = self.frame_messages(frame, seq, t_s, ranges=outcome)
            elif outcome == "resend":
                pending = self.frame_messages(frame, seq, t_s)
            elif outcome == "query":
                pending = [p.Query(seq).encode()]
            else:
                answer.loss = outcome
                return answer
        if not sent:
            yield  # every send failed: there is nothing to overlap, but keep the protocol
        answer.loss = f"no answer after {self.retries} retries" + (f" (last: {self.last_error})"
                                                                   if self.last_error else "")
        return answer

    def await_answer(self, seq: int, want_sums: bool, answer: Answer):
        """"done", "query", "resend", missing ranges, or a loss reason for frame ``seq``."""
        def about_seq(m):
            return isinstance(m, (p.Result, p.Sums, p.Missing, p.Error)) and getattr(m, "seq", None) == seq

        while True:
            message = self.wait_for(about_seq, self.timeout_s)
            if message is None:
                return "query"
            if isinstance(message, p.Result):
                answer.result = message
                sums_follow = want_sums and not message.flags & p.ResultFlag.NO_PREVIOUS
                if not sums_follow or answer.sums is not None:
                    return "done"
            elif isinstance(message, p.Sums):
                answer.sums = message
                if answer.result is not None:
                    return "done"
            elif isinstance(message, p.Missing):
                return message.tail if message.tail else "query"
            elif message.code in RESENDABLE:
                # A damaged FRAME header can read as a shape error, so that is retried too;
                # a real mismatch exhausts the retries and is reported with its reason.
                self.last_error = f"device error {message.code}: {message.tail}"
                if message.code == p.ErrorCode.BUSY:
                    time.sleep(0.001)
                return "resend"
            else:
                return f"device error {message.code}: {message.tail}"

    def stream(self, frames, rate_hz: float, grace_s: float = 0.5) -> list[Answer]:
        """Send (frame, seq, t_s) at ``rate_hz`` without waiting; account for every frame."""
        answers: dict[int, Answer] = {}
        sent_at: dict[int, float] = {}
        start = time.monotonic()
        for k, (frame, seq, t_s) in enumerate(frames):
            due = start + k / rate_hz
            while time.monotonic() < due:
                self.collect(answers, sent_at, due - time.monotonic())
            answers[seq] = Answer(seq, t_s)
            sent_at[seq] = time.monotonic()
            try:
                self.send(self.frame_messages(frame, seq, t_s))
            except LinkClosed as error:
                answers[seq].loss = f"link lost: {error}"
        deadline = time.monotonic() + grace_s
        while any(a.result is None and a.loss is None for a in answers.values()) and time.monotonic() < deadline:
            self.collect(answers, sent_at, deadline - time.monotonic())
        for answer in answers.values():
            if answer.result is None and answer.loss is None:
                answer.loss = "lost on the link (no answer)"
        return [answers[s] for s in sorted(answers)]

    def collect(self, answers: dict, sent_at: dict, timeout_s: float) -> None:
        try:
            self.pump(max(0.0, min(timeout_s, 0.01)))
        except LinkClosed:
            return
        for message in self.inbox:
            answer = answers.get(getattr(message, "seq", None))
            if answer is None:
                continue
            if isinstance(message, p.Result) and answer.result is None:
                answer.result, answer.latency_s = message, time.monotonic() - sent_at[message.seq]
            elif isinstance(message, p.Sums):
                answer.sums = message
            elif isinstance(message, p.Error) and answer.result is None:
                answer.loss = "dropped by a busy device" if message.code == p.ErrorCode.BUSY else \
                    f"device error {message.code}: {message.tail}"
        self.inbox.clear()

    def close(self) -> None:
        self.transport.close()
