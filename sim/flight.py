"""One flight at the ceiling: launch, approach under velocity control, flip, perch.

``fly(config, tau_source)`` steps MuJoCo at 0.5 ms (sim.vehicle).  Every
``steps_per_frame`` steps it makes a frame (sim.exposure: an instantaneous render, or
sub-frames over the rows' exposures), the IMU's reading for it (sim.imu), and asks
``tau_source(frame, t_s, truth, imu)`` for the tau that drives the trigger (ground truth,
the reference on the host, or a device).  When that tau is at or below tau_cr while
climbing faster than 0.5 m/s, the flip starts at the frame's capture time plus the
latency (sim.latency; sim.trigger has the other timing, which predicts the crossing):
until then the controller still tracks its set-point.  Frames
stop at the trigger: after it the camera turns away from the ceiling.

A tau source may answer later (a device computing over a link): the flight then steps
ahead to the next frame meanwhile, and, if the answer fires the trigger with a flip due
before where it got to, steps again from the saved state (see TauSource), so the flight
is the same as in strict lockstep.

Given a ``cache`` (sim.cache.SceneCache), the flight takes its model and renderer from
it instead of building them: the flight is the same, bit for bit.
"""

from __future__ import annotations

import math
from contextlib import nullcontext
from dataclasses import dataclass
from typing import Callable

import mujoco
import numpy as np

from reference.scene import Truth
from sim import params as P, trigger
from sim.camera import CameraModel
from sim.config import MAX_SPEED_M_S, FlightConfig  # noqa: F401  (re-exported: the flight's conditions)
from sim.exposure import Exposure, image_motion_px_s
from sim.imu import ImuReading, ImuSimulator
from sim.latency import LATENCY_STREAM, TauReading
from sim.vehicle import Flight, FlightResult, SavedState  # noqa: F401  (FlightResult re-exported)

TRIGGER_MIN_VZ_M_S = 0.5


@dataclass(frozen=True)
class FrameRecord:
    """A frame as on_frame sees it: its index, stamp, truth, the tau used, image and IMU."""

    index: int
    t_s: float
    truth: Truth
    tau_used_s: float  # what the trigger saw
    frame: np.ndarray
    imu: ImuReading | None = None


TauSource = Callable[[np.ndarray, float, Truth, ImuReading], "float | TauReading | Callable"]
"""``tau_source(frame, t_s, truth, imu)``: the tau [s] that drives the trigger (a float, or
a sim.latency.TauReading with the device's compute time or measured round trip), or a
callable that returns it.  Given a callable, the flight steps ahead to the next frame
while the tau is computed elsewhere (a device, say), then calls it; if that tau fires the
trigger with a flip due before where the flight got to, it steps again from the saved
state.  The flight is the same either way.  ``imu`` (sim.imu.ImuReading) is what the
device is given beside the frame (FRAME's IMU fields), or None in a flight flown with
``imu_readings=False``."""


def truth_tau(frame: np.ndarray, t_s: float, truth: Truth, imu: ImuReading | None = None) -> float:
    """Ground truth as the tau source: the camera's true tau."""
    return truth.tau_s


def as_reading(answer) -> TauReading:
    """A tau source's answer as a TauReading (a float is its tau)."""
    return answer if isinstance(answer, TauReading) else TauReading(float(answer))


def camera_for(config: FlightConfig, model: mujoco.MjModel, rng: np.random.Generator, scene, render: bool):
    """A context giving the flight's camera (None without rendering): the cached scene's,
    current in this thread until the flight ends, or a new one, closed at the end."""
    if not render:
        return nullcontext()
    if scene is not None:
        return scene.camera(config.noise_sigma, rng, config.sensor_model).current()
    return CameraModel(model, config.camera, config.noise_sigma, rng, config.sensor_model)


class FrameLoop:
    """The frames of one flight and the trigger they drive (fly's loop, one frame a call)."""

    def __init__(self, config: FlightConfig, flight: Flight, camera, tau_source, on_frame, viewer,
                 on_sample=None, imu_readings: bool = True) -> None:
        self.config, self.flight, self.tau_source, self.on_frame, self.viewer = config, flight, tau_source, on_frame, \
            viewer
        self.on_sample = on_sample
        self.exposure = Exposure(camera, config.sensor, flight.clock, flight.recorder, config.seed) \
            if camera is not None else None
        self.imu = ImuSimulator(config.imu, config.seed) if imu_readings else None
        self.latency_rng = np.random.default_rng([config.seed, LATENCY_STREAM])
        self.sensor_lag_s = config.sensor.lag_s(config.camera.height)
        self.previous = None  # (t, R) of the last frame, for the gyro
        self.last_capture_step = 0
        self.k = 0

    def frame(self, should_stop) -> bool:
        """Make frame k, ask its tau, act on it; False once the frames stop (trigger, contact, stop)."""
        flight, config, result = self.flight, self.config, self.flight.result
        capture = flight.recorder.captures[flight.clock.capture_step(self.k)]
        self.last_capture_step = capture.step
        truth, t_s = capture.truth, capture.t_s
        frame = self.exposure.frame(capture.step, flight.data, image_motion_px_s(truth, config.camera)) \
            if self.exposure is not None else None
        imu = self.imu.reading(self.previous, (t_s, capture.world_from_camera)) if self.imu is not None else None
        self.previous = (t_s, capture.world_from_camera)
        result.trajectory.append(capture.pose)
        if self.on_sample is not None:
            self.on_sample(capture.pose[0], capture.pose[1:])
        if self.viewer is not None:
            self.viewer.sync()
        answer = self.tau_source(frame, t_s, truth, imu)
        saved = None
        if callable(answer):  # step ahead as if the trigger will not fire, while tau is computed
            saved = flight.save()
            flight.advance(config.steps_per_frame)
            answer = answer()
        reading = as_reading(answer)
        record = FrameRecord(result.n_frames, t_s, truth, float(reading.tau_s), frame, imu)
        result.n_frames += 1
        if self.on_frame is not None:
            self.on_frame(record)
        age_s = config.latency.known_s(reading, self.sensor_lag_s)
        fires = capture.climb_m_s > TRIGGER_MIN_VZ_M_S and trigger.fires(
            config.flip_timing, reading.tau_s, config.tau_cr_s, 1.0 / config.fps, age_s)
        stopped = should_stop is not None and should_stop()
        flip_step = None
        if fires:
            result.latency_s = config.latency.seconds(reading, self.sensor_lag_s, self.latency_rng)
            delay_s = trigger.flip_delay_s(config.flip_timing, reading.tau_s, config.tau_cr_s, result.latency_s, age_s)
            flip_step = capture.step + int(math.ceil(delay_s / P.TIMESTEP_S - 1e-9))
            result.trigger_s, result.trigger_tau_true_s = t_s, truth.tau_s
        if saved is not None and (stopped or truth.depth_m <= 0.0 or (fires and flight.step_count > flip_step)):
            self.restore(saved)  # the steps ahead assumed the flight goes on untouched
            saved = None
        if fires:
            flight.schedule_flip(flip_step)
            result.flip_s = flight.flip_step * P.TIMESTEP_S
        if fires or truth.depth_m <= 0.0:
            flight.decided = True  # into the ceiling without a trigger: the outcome says so
        if stopped:
            return False
        self.k += 1
        return not flight.decided

    def restore(self, saved: SavedState) -> None:
        """Back to the saved state, with the sub-frames rendered beyond it forgotten."""
        self.flight.restore(saved)
        if self.exposure is not None:
            self.exposure.forget_after(self.flight.step_count)


def sample_captures(flight: Flight, sampled: int, on_sample) -> int:
    """Hand ``on_sample`` the pose at each capture step after ``sampled`` that the flight
    has passed (the recorder keeps them: steps taken ahead of a late flip included);
    returns the last step handed on."""
    period = flight.config.steps_per_frame
    while sampled + period <= flight.step_count:
        sampled += period
        capture = flight.recorder.captures.get(sampled)
        if capture is not None:
            on_sample(capture.pose[0], capture.pose[1:])
    return sampled


def fly(config: FlightConfig, tau_source: TauSource = truth_tau,
        on_frame: Callable[[FrameRecord], None] | None = None,
        should_stop: Callable[[], bool] | None = None, view: bool = False, render: bool = True,
        on_ready: Callable[[], None] | None = None, cache=None,
        on_sample: Callable[[float, tuple], None] | None = None,
        on_frames_end: Callable[[], None] | None = None, imu_readings: bool = True) -> FlightResult:
    """Fly once; ``on_frame`` sees every frame as it is taken; ``view`` opens MuJoCo's
    passive viewer (it needs a display) and shows each frame's state.  With
    ``render=False`` no image is made (tau_source gets None): for a ground-truth trigger.
    ``on_ready`` is called once the model and renderer exist, before the first step
    (a device that started meanwhile can be connected then).  ``cache``: a
    sim.cache.SceneCache to take the model and renderer from.  ``on_sample(t_s, pose)`` sees
    the vehicle's time [s] and pose (x, y, z [m], qw, qx, qy, qz) once per frame period
    through the whole flight: at each frame's capture, before ``tau_source`` is asked, and
    after the last frame (the flip and the perch) every ``steps_per_frame`` steps.
    ``on_frames_end()`` is called once the frames end (the trigger, contact or a stop),
    before the flip and the perch are simulated.  ``imu_readings=False`` makes no IMU
    readings (``tau_source`` and the records get None), for a tau that does not use them:
    the IMU draws from a random stream of its own (sim.imu), so the flight is the same."""
    scene = cache.scene(config.pattern, config.ceiling_m, config.camera, config.physics.gear) \
        if cache is not None else None
    flight = Flight(config, scene.fresh_model() if scene is not None else None)
    model, data, result = flight.model, flight.data, flight.result
    rng = np.random.default_rng(config.seed)
    viewer = None
    if view:
        from mujoco import viewer as mujoco_viewer

        viewer = mujoco_viewer.launch_passive(model, data)
    with camera_for(config, model, rng, scene, render) as camera:
        if on_ready is not None:
            on_ready()
        loop = FrameLoop(config, flight, camera, tau_source, on_frame, viewer, on_sample, imu_readings)
        flight.advance_to(flight.clock.assembly_step(0))
        stopped = False
        while not flight.ended and not flight.decided:
            if not loop.frame(should_stop):
                stopped = not flight.decided
                break
            flight.advance_to(flight.clock.assembly_step(loop.k))
        flight.recorder.frames_on = False  # the flip and the perch need no more truth
        if on_frames_end is not None:
            on_frames_end()
        sampled = loop.last_capture_step  # later captures are sampled
        while flight.decided and not stopped and not flight.ended:
            if on_sample is not None:
                sampled = sample_captures(flight, sampled, on_sample)
            flight.step()
        if on_sample is not None and not stopped:
            sample_captures(flight, sampled, on_sample)
    if viewer is not None:
        viewer.close()
    result.sim_time_s = float(data.time)
    return result
