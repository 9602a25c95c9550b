"""``tauhil fly``: one closed-loop flight, with the device in the loop.

Data flows one way: the MuJoCo scene renders each frame (sim), the frame goes over the
real protocol to the device (hil: the built-in emulator in its own process on a
loopback port by default, or any device URL), the reference estimates the same frame on
the host, the chosen tau drives the flip, and every frame is logged as it happens
(studies.device_loop).  Then the run folder's outputs (docs/RUNS.md):

  frames.csv    one row per frame, written and flushed as the flight goes
  summary.json  accuracy, the run, the landing outcome and provenance (studies.fly_summary)
  tau.png       estimates against truth with a ±0.05 s band, and optical flow (studies.fly_plot)
  track.csv     the vehicle's pose every frame period, through the flip and the perch
  frames.npy    the frames themselves, with save_frames
  --video FILE  the onboard frames beside a chase view, with an overlay (studies.video)
  --mcap FILE   an MCAP log for Foxglove (studies.mcap_log); both from the run folder (studies.export)

SIGINT or SIGTERM stops the flight at the next frame, so the log ends on a whole row; a
second one stops it at once (studies.interrupt).  Either way the outputs are written.
"""

from __future__ import annotations

import json
import math
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from hil.emulator_process import EmulatorProcess
from reference import ESTIMATORS
from sim import params as P
from sim.config import LAUNCHES
from sim.flight import FlightConfig, fly
from sim.latency import Latency
from sim.model import CeilingPattern
from sim.sensor import Sensor
from sim.trigger import FLIP_TIMINGS
from studies.device import IMU_CORRECTIONS
from studies.device_loop import DeviceInTheLoop
from studies.fly_plot import PlotProcess
from studies.fly_summary import build_summary
from studies.interrupt import Interrupted, StopRequest, stop_on_signals
from studies.output import write_csv
from studies.track import TRACK_COLUMNS

TRIGGERS = ("device", "reference", "truth")
LATENCY_MODES = ("budget", "measured", "none")
CAMERA_EFFECTS = ("blur", "rolling-shutter", "gain", "flicker", "shot-noise")
DEFAULT_TAU_CR_S, DEFAULT_MY_N_MM = P.DEFAULT_TAU_CR_S, P.DEFAULT_MY_N_MM
SPEED_RANGE_M_S = (0.0, 20.0)  # exclusive low: a Crazyflie flies well below 20 m/s
PERIOD_RANGE_M = (0.005, 10.0)  # a pattern period of 5 mm to 10 m: sub-texel to featureless


def finite_in(value, low: float, high: float) -> bool:
    """A finite number in [low, high]."""
    return isinstance(value, (int, float)) and math.isfinite(value) and low <= value <= high


@dataclass
class FlyOptions:
    """A flight's options, as ``tauhil fly`` takes them.  Units in the names."""

    device: str | None = None  # None: the built-in emulator on an ephemeral loopback port
    fps: int = 100
    pattern: str = "sine"
    period_m: float = 0.25
    speed_m_s: float = 3.0
    angle_deg: float = 90.0
    tau_cr_s: float = DEFAULT_TAU_CR_S
    my_n_mm: float = DEFAULT_MY_N_MM
    estimator: str = "centered"
    trigger: str = "device"
    start: str = "tau0"
    d0_m: float = 2.0
    noise_sigma: float = 0.005
    seed: int = 0
    out: Path = field(default_factory=lambda: Path("runs/fly"))
    save_frames: bool = False
    view: bool = False  # MuJoCo's passive viewer, when a display exists
    launch: str = "moving"
    latency: str = "budget"  # or measured, none; latency_ms overrides it
    latency_ms: tuple[float, float] | None = None  # (mean, jitter) [ms]: a fixed latency
    idealised: bool = False  # the first simulator: no spread, latency or realism
    camera: str = "hm01b0"  # or ideal
    exposure_ms: float | None = None
    camera_off: tuple[str, ...] = ()  # CAMERA_EFFECTS turned off
    imu: str = "corrected"  # or "ignored" (studies.device.IMU_CORRECTIONS)
    flip_timing: str = "threshold"  # or "predicted" (sim.trigger)
    video: Path | None = None  # an MP4 of the flight (studies.video)
    mcap: Path | None = None  # an MCAP log of the flight (studies.mcap_log)
    mcap_profile: str = "foxglove"  # or "ros2": a ROS 2 bag (studies.ros2_log)

    def check(self) -> None:
        """Raise ValueError (one line) for an option outside what a flight accepts."""
        if self.estimator not in ESTIMATORS:
            raise ValueError(f"unknown estimator {self.estimator!r}; expected one of {', '.join(ESTIMATORS)}")
        if self.trigger not in TRIGGERS:
            raise ValueError(f"unknown trigger {self.trigger!r}; expected one of {', '.join(TRIGGERS)}")
        if not finite_in(self.period_m, *PERIOD_RANGE_M) or self.period_m == 0:
            raise ValueError(f"--L must be > 0 m and between {PERIOD_RANGE_M[0]} and {PERIOD_RANGE_M[1]} m, "
                             f"got {self.period_m}")
        if not finite_in(self.speed_m_s, *SPEED_RANGE_M_S) or self.speed_m_s <= 0:
            raise ValueError(f"--speed must be > 0 m/s and at most {SPEED_RANGE_M_S[1]:g}, got {self.speed_m_s}")
        if not finite_in(self.noise_sigma, 0.0, 1.0):
            raise ValueError(f"--noise must be a fraction of full scale in [0, 1], got {self.noise_sigma}")
        for name, value in (("--tau-cr", self.tau_cr_s), ("--my", self.my_n_mm), ("--d0", self.d0_m)):
            if not finite_in(value, 0.0, 1e3):
                raise ValueError(f"{name} must be a finite number >= 0, got {value}")
        if not (isinstance(self.seed, int) and 0 <= self.seed < 2**63):
            raise ValueError(f"--seed must be an integer in [0, 2^63), got {self.seed}")
        for name, path, suffix in (("--video", self.video, ".mp4"), ("--mcap", self.mcap, ".mcap")):
            if path is not None and Path(path).suffix.lower() != suffix:
                raise ValueError(f"{name} must name a {suffix} file, got {str(path)!r}")
            if path is not None and not Path(path).resolve().parent.is_dir():
                raise ValueError(f"{name} {str(path)!r}: no folder {str(Path(path).parent)!r} to write it in")
        self.check_realism()

    def check_realism(self) -> None:
        """The realism options: launch, latency, camera."""
        if self.launch not in LAUNCHES:
            raise ValueError(f"unknown launch {self.launch!r}; expected one of {', '.join(LAUNCHES)}")
        if self.imu not in IMU_CORRECTIONS:
            raise ValueError(f"unknown --imu {self.imu!r}; expected one of {', '.join(IMU_CORRECTIONS)}")
        if self.flip_timing not in FLIP_TIMINGS:
            raise ValueError(f"unknown --flip-timing {self.flip_timing!r}; expected one of {', '.join(FLIP_TIMINGS)}")
        if self.latency not in LATENCY_MODES:
            raise ValueError(f"unknown latency {self.latency!r}; expected one of {', '.join(LATENCY_MODES)}")
        if self.camera not in ("hm01b0", "ideal"):
            raise ValueError(f"unknown camera {self.camera!r}; expected hm01b0 or ideal")
        unknown = [e for e in self.camera_off if e not in CAMERA_EFFECTS]
        if unknown:
            raise ValueError(f"unknown camera effect {', '.join(unknown)}; expected {', '.join(CAMERA_EFFECTS)}")
        if self.exposure_ms is not None and not finite_in(self.exposure_ms, 0.0, 1e3 / self.fps):
            raise ValueError(f"--exposure-ms must be in [0, {1e3 / self.fps:g}] ms (one frame period), "
                             f"got {self.exposure_ms}")
        if self.latency_ms is not None:
            mean, jitter = self.latency_ms
            if not (finite_in(mean, 0.0, 1e3) and finite_in(jitter, 0.0, mean)):
                raise ValueError(f"--latency-ms needs 0 <= JITTER <= MEAN <= 1000 ms, got {mean:g},{jitter:g}")

    def sensor(self) -> Sensor:
        """The camera's sensor model from --camera, --exposure-ms and --camera-off."""
        if self.camera == "ideal":
            return Sensor.ideal()
        base = Sensor()
        off = set(self.camera_off)
        exposure = base.exposure_s if self.exposure_ms is None else self.exposure_ms * 1e-3
        return Sensor(exposure_s=exposure, row_time_s=base.row_time_s,
                      blur="blur" not in off and exposure > 0, rolling_shutter="rolling-shutter" not in off,
                      subframe_s=base.subframe_s, gain_sigma=0.0 if "gain" in off else base.gain_sigma,
                      flicker_hz=base.flicker_hz, flicker_depth=0.0 if "flicker" in off else base.flicker_depth,
                      electrons_full_scale=0.0 if "shot-noise" in off else base.electrons_full_scale)

    def latency_model(self) -> Latency:
        """The latency from --latency and --latency-ms."""
        if self.latency_ms is not None:
            return Latency.fixed(self.latency_ms[0] * 1e-3, self.latency_ms[1] * 1e-3)
        return Latency(self.latency)

    def flight_config(self) -> FlightConfig:
        """The flight these options ask for."""
        common = dict(pattern=CeilingPattern(self.pattern, self.period_m), fps=self.fps, speed_m_s=self.speed_m_s,
                      angle_deg=self.angle_deg, tau_cr_s=self.tau_cr_s, my_n_mm=self.my_n_mm, start=self.start,
                      d0_m=self.d0_m, noise_sigma=self.noise_sigma, seed=self.seed, flip_timing=self.flip_timing)
        if self.idealised:
            return FlightConfig.idealised(**common)
        return FlightConfig(**common, launch=self.launch, latency=self.latency_model(), sensor=self.sensor())


def builtin_device_command() -> list[str] | None:
    """The built-in device: the firmware's host build when it is built, else the Python
    emulator (EmulatorProcess's default)."""
    from hil import native_device

    return native_device.command() if native_device.available() else None


def run(options: FlyOptions | None = None, progress=None, plotter: PlotProcess | None = None, **overrides) -> dict:
    """Fly once and write the run folder; returns the summary.  ``progress(n)`` is told of frames.
    ``plotter`` draws tau.png (studies.fly_plot; tauhil fly starts it before its imports);
    one is started here if none is given.  Either way it is closed here.

    Raises Interrupted (after writing the outputs) when a signal stopped the flight."""
    plotter = plotter if plotter is not None else PlotProcess()
    try:
        return fly_run(options or FlyOptions(**overrides), progress, plotter)
    finally:
        plotter.close()


def fly_run(options: FlyOptions, progress, plotter: PlotProcess) -> dict:
    """:func:`run`'s flight."""
    options.check()
    config = options.flight_config()  # validates the flight's numbers before anything starts
    out = Path(options.out)
    out.mkdir(parents=True, exist_ok=True)
    emulator = EmulatorProcess(builtin_device_command()) if options.device is None else None
    finished = False
    try:
        # A device on the host (the built-in one, or any tauhil emulate) reports its host's compute
        # time: the latency budget counts the GAP8 model's instead (studies.device_loop.HOST_BUILDS).
        keep_frames = options.save_frames or options.video is not None or options.mcap is not None
        loop = DeviceInTheLoop(options.estimator, options.fps, options.trigger, out,
                               emulator.url if emulator else (lambda: options.device), keep_frames, progress,
                               lockstep=config.latency.mode == "measured", imu=options.imu)
        summary = fly_logged(options, config, loop, plotter)
        finished = True
        return summary
    finally:
        if emulator is not None:
            emulator.release() if finished else emulator.stop()


def fly_logged(options: FlyOptions, config: FlightConfig, loop: DeviceInTheLoop, plotter: PlotProcess) -> dict:
    """The flight with the device in the loop, whatever drives the trigger, so that every
    run compares it with the reference; then the outputs.  Once the frames end, their rows
    go to ``plotter``, which draws tau.png while the flip and the perch are simulated."""
    started = time.perf_counter()
    stop, flying = StopRequest(), threading.Event()
    result = None
    with stop_on_signals(stop, flying):  # through the outputs too: a signal then cannot cut them short
        try:
            flying.set()
            on_ready = loop.connect  # the built-in emulator starts meanwhile: connect once the model is built
            if options.device is not None:  # a given device: a bad URL or an unreachable device fails first
                loop.connect()
                on_ready = None

            def frames_end() -> None:  # the last row is whole once the frames end
                loop.complete_pending()
                plotter.send(loop.log.rows, Path(options.out) / "tau.png", options)

            result = fly(config, loop.tau_source, view=options.view, on_ready=on_ready, should_stop=stop.is_set,
                         on_sample=loop.track.on_sample, on_frames_end=frames_end)
        except Interrupted as interrupted:
            stop.set(interrupted.signum)
        finally:
            flying.clear()
            loop.close()
            summary = None
            if loop.log is not None:  # None: the device never answered, so nothing was flown
                summary = write_outputs(options, config, loop, None if stop.is_set() else result,
                                        time.perf_counter() - started, stop.is_set(), plotter)
    if stop.is_set():
        raise Interrupted(stop.signum)
    return summary


def write_outputs(options, config, loop: DeviceInTheLoop, result, wall_s: float, interrupted: bool,
                  plotter: PlotProcess) -> dict:
    """summary.json, frames.npy (with save_frames), track.csv, tau.png (from ``plotter``),
    and the video and the MCAP log when asked for; returns the summary."""
    out = Path(options.out)
    summary = build_summary(options, config, loop, result, wall_s, interrupted)
    (out / "summary.json").write_text(json.dumps(summary, indent=2, default=str) + "\n")
    if options.save_frames and loop.frames:
        np.save(out / "frames.npy", np.stack(loop.frames), allow_pickle=False)
    write_csv(out / "track.csv", TRACK_COLUMNS, [dict(zip(TRACK_COLUMNS, (t, *map(float, pose))))
                                                 for t, pose in zip(loop.track.times_s, loop.track.poses)])
    if loop.log.rows:
        plotter.finish(loop.log.rows, out / "tau.png", options)
    if loop.log.rows and (options.video is not None or options.mcap is not None):
        from studies import export  # the run folder read back: a later export gives the same files

        frames = np.stack(loop.frames)
        if options.video is not None:
            export.export_video(out, options.video, frames)
        if options.mcap is not None:
            export.export_mcap(out, options.mcap, frames, options.mcap_profile)
    return summary
