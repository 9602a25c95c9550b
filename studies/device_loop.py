"""The device in the loop of a flight: every frame to the device and to the host's reference.

``DeviceInTheLoop.tau_source`` is the flight's tau source (sim.flight.TauSource).  It
sends each frame to the device with the IMU's reading in FRAME (sim.imu), makes the
reference's estimate of it while the device computes, and returns a callable that waits
for the device's answer.  (A worker thread for the reference was slower: it shares the
interpreter with the flight, and the hand-overs cost more than the overlap gained, 242
against 274 frames/s.  A process of its own, sent each frame once and answering four
figures, was slower too, 186 against 249 frames/s: on 2 cores the device has the
other.)  A frame's row goes into frames.csv once both are in: at the next frame, or at
once when the reference drives the trigger.

The answer is a sim.latency.TauReading: the tau, the compute time the device reported
(RESULT's compute in µs; the GAP8 cycle model's when it counts instructions instead, or
when the device runs on the host, ``HOST_BUILDS``), and
the round trip measured from sending the frame to taking its answer.  With ``lockstep``
(``--latency measured``) the loop waits for each answer before the flight steps on, and
makes the reference's estimate only after it, so that the round trip is the link's and
the device's alone, not the host's own stepping or estimating.
"""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np

from hil import Device, LinkClosed
from hil.protocol import ResultFlag
from reference import ESTIMATORS, Ema, estimate
from reference.estimator import T_REF
from sim.latency import TauReading
from studies.device import EMA_ALPHA, TAU_CLAMP_S, connect, gap8_compute_s, imu_estimate_args
from studies.flight_log import FlightLog, truth_row
from studies.track import FlightTrack


HOST_BUILDS = (b"tauhil-emulator", b"tauhil-host")
"""INFO names of the devices that run on the host (the Python emulator, the firmware's host
build): the compute time they report is the host's, so the latency counts the GAP8
model's instead (the same as theirs under ``--timing gap8``), and a flight does not
depend on how loaded the host is."""


def link_event_text(events) -> str:
    """Link events as one frames.csv cell."""
    return "; ".join(f"{e.kind}: {e.detail}" for e in events)


class DeviceInTheLoop:
    """Frames of one flight to the device at ``device_url()`` and to the reference, logged."""

    def __init__(self, estimator: str, fps: int, trigger: str, out: Path, device_url, save_frames: bool = False,
                 progress=None, lockstep: bool = False, imu: str = "ignored") -> None:
        self.estimator, self.trigger, self.out, self.device_url = estimator, trigger, Path(out), device_url
        self.imu = imu  # "corrected": the device and the reference use the IMU, and the
        # reference also estimates without it (the uncorrected columns), for comparison
        self.save_frames, self.progress, self.lockstep = save_frames, progress, lockstep
        self.host_timed = False  # set by connect(): the device's compute time is its host's
        self.track = FlightTrack()  # the flight's on_sample: each frame's pose, and the whole flight's
        self.settings = ESTIMATORS[estimator]
        self.dt_s = 1.0 / fps
        self.ref_filter = Ema(EMA_ALPHA, clamp=TAU_CLAMP_S)
        self.url: str | None = None
        self.device: Device | None = None
        self.log: FlightLog | None = None
        self.prev: tuple[np.ndarray, object] | None = None  # (frame, truth)
        self.n_frames = self.lost = 0
        self.frames: list[np.ndarray] = []  # kept only with save_frames
        self.pending: tuple[dict, tuple | None] | None = None  # (row, its reference_estimates)
        self.first_frame_wall = self.last_frame_wall = None

    def connect(self) -> None:
        """Open the device (HELLO, CONFIG) and frames.csv."""
        self.url = self.device_url()
        self.device = connect(self.url, self.estimator, self.imu)
        self.host_timed = self.device.session.info.name.rstrip(b"\0") in HOST_BUILDS
        self.log = FlightLog(self.out / "frames.csv")

    def tau_source(self, frame: np.ndarray, t_s: float, truth, imu=None):
        """Send the frame and its IMU reading, make its reference estimate, and return
        ``settle``: the flight steps ahead while the device computes, then calls it for the
        tau (with ``lockstep``, the reading itself, once the answer is in)."""
        k = self.n_frames
        self.n_frames += 1
        self.first_frame_wall = self.first_frame_wall or time.perf_counter()
        self.last_frame_wall = time.perf_counter()
        if self.save_frames:
            self.frames.append(frame)
        row = truth_row(k, t_s, truth, self.prev[1] if self.prev else None, self.dt_s, T_REF[self.settings["scheme"]])
        fields = imu.as_frame_fields() if imu is not None else None
        if fields is not None:
            row.update(imu_flags=fields[0], **{f"imu_gyro_{a}_rad_s": v for a, v in zip("xyz", fields[1])},
                       **{f"imu_normal_{a}": v for a, v in zip("xyz", fields[2])})
        row.update(self.track.pose_columns(t_s))
        try:
            finish = self.device.begin(frame, k, t_s, fields)  # the device computes while the host estimates
        except LinkClosed as error:
            self.link_lost(row, error)
            raise
        prev, self.prev = self.prev, (frame, truth)
        estimates = None
        if prev is not None and not self.lockstep:
            estimates = self.reference_estimates(prev[0], frame, imu)

        def settle() -> TauReading:  # called by the flight once it has stepped ahead to the next frame
            nonlocal estimates
            try:
                answer = finish()
            except LinkClosed as error:
                self.link_lost(row, error, estimates)
                raise
            if prev is not None and estimates is None:  # lockstep: after the answer
                estimates = self.reference_estimates(prev[0], frame, imu)
            self.record_answer(row, answer)
            self.complete_pending()
            self.pending = (row, estimates)
            if self.trigger == "reference":
                self.complete_pending()
            tau = {"truth": truth.tau_s, "reference": row.get("ref_tau_filtered_s"),
                   "device": row.get("dev_tau_filtered_s")}[self.trigger]
            tau = math.inf if tau is None or math.isnan(tau) else tau
            row["tau_trigger_s"] = tau  # the row is a dict: a pending row is logged with it
            return TauReading(tau, self.compute_s(answer, estimates), answer.latency_s)

        return settle() if self.lockstep else settle

    def reference_estimates(self, prev: np.ndarray, frame: np.ndarray, imu):
        """The reference's estimate of the frame (with the IMU when corrected) and, when
        corrected, its estimate without the IMU (else None)."""
        corrected = estimate(prev, frame, self.dt_s, **self.settings, **imu_estimate_args(imu, self.imu))
        if self.imu != "corrected" or imu is None:
            return corrected, None
        return corrected, estimate(prev, frame, self.dt_s, **self.settings)

    def compute_s(self, answer, estimates) -> float:
        """The device's reported compute time [s]; the GAP8 model's when it reports
        instructions or its time is its host's, charged the refinement passes the reference
        ran on the same frames (``estimates``; the most passes on the first frame)."""
        result = answer.result
        if self.host_timed or result is None or result.flags & ResultFlag.COMPUTE_INSTRUCTIONS:
            passes = estimates[0].passes if estimates is not None else None
            return gap8_compute_s(self.estimator, passes=passes, imu=self.imu == "corrected")
        return result.compute * 1e-6

    def record_answer(self, row: dict, answer) -> None:
        """The device's answer into the frame's row."""
        row.update(latency_ms=answer.latency_s * 1e3, retries=answer.retries, loss=answer.loss or "",
                   link_events=link_event_text(answer.events))
        if answer.result is None:
            self.lost += 1
            return
        r = answer.result
        row.update(dev_tau_s=r.tau_s, dev_of_x_per_s=r.of_x_per_s, dev_of_y_per_s=r.of_y_per_s,
                   dev_valid=int(r.valid), dev_tau_filtered_s=r.tau_filtered_s, dev_compute=r.compute,
                   dev_fresh=int(bool(r.flags & ResultFlag.FRESH)))

    def complete_pending(self) -> None:
        """Log the pending row with its reference estimate (filtered in frame order)."""
        if self.pending is None:
            return
        row, estimates = self.pending
        self.pending = None
        if estimates is not None:
            result, uncorrected = estimates
            row.update(ref_tau_s=result.tau_s, ref_of_x_per_s=result.of_x_per_s,
                       ref_of_y_per_s=result.of_y_per_s, ref_valid=int(result.valid),
                       ref_tau_filtered_s=self.ref_filter.update(result.tau_s))
            if uncorrected is not None:
                row.update(uncorrected_tau_s=uncorrected.tau_s, uncorrected_of_x_per_s=uncorrected.of_x_per_s,
                           uncorrected_of_y_per_s=uncorrected.of_y_per_s)
        self.log.add(row)
        if self.progress is not None:
            self.progress(1)

    def link_lost(self, row: dict, error: LinkClosed, estimates=None) -> None:
        """The frame in flight is logged as lost (after the one before it), and the run ends."""
        self.complete_pending()
        row.update(loss=f"link lost: {error}", tau_trigger_s=math.inf,
                   link_events=link_event_text(self.device.events[-1:]))
        self.lost += 1
        self.pending = (row, estimates)
        self.complete_pending()

    def close(self) -> None:
        """Log the last row, close frames.csv and the device."""
        if self.log is not None:
            self.complete_pending()
            self.log.close()
        if self.device is not None:
            self.device.close()
