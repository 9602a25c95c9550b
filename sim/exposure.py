"""When frames are taken, what the flight records for them, and frames made of sub-frames.

``FrameClock`` fixes the physics steps of a flight's frames.  Frame k is stamped at its
capture step c_k = c_0 + k × steps_per_frame (sim.sensor: the middle of the middle row's
exposure); it exists, and is handed to the tau source, at its assembly step a_k, the
first node (every ``subframe_s``) after its last row's exposure.  For an instantaneous
camera a_k = c_k and c_0 = 0, as in the first simulator.  A frame's sub-frames are nodes
back from a_k, spaced as the image's motion at the capture allows (sim.sensor's
``subframe_spacing_s``); renders are kept by node, so frames whose nodes coincide share
them.

``Recorder`` keeps, as the flight steps, each node's pose (the free joint's qpos) and
each capture's truth, camera rotation and state; sim.flight reads them back.  After a
restore (the flight stepping again from a saved state) it forgets what lay beyond.

``Exposure`` renders the sub-frames from the recorded poses (in its own MjData) and makes
each frame: the rows' weights over the sub-frames, the light's gain and flicker, then the
sensor's noise (sim.sensor).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

from reference.scene import Truth
from sim import params as P
from sim.camera import CAMERA_NAME, MJ_TO_OURS, CameraModel, camera_truth
from sim.sensor import LightDraws, Sensor, add_noise, flicker_rows, row_weights

KEEP_S = 0.2  # recorded poses older than this are dropped: no frame reaches that far back


@dataclass(frozen=True)
class Capture:
    """What the flight was at a frame's capture step."""

    step: int
    t_s: float
    truth: Truth | None  # None (and no camera rotation or climb) after the frames end: only the track's pose
    world_from_camera: np.ndarray | None
    climb_m_s: float
    pose: tuple[float, ...]  # (t, x, y, z, qw, qx, qy, qz)


class FrameClock:
    """The steps of a flight's frames and sub-frames (see the module docstring)."""

    def __init__(self, sensor: Sensor, steps_per_frame: int, height: int) -> None:
        self.sensor, self.steps_per_frame = sensor, steps_per_frame
        self.over_time = sensor.renders_over_time
        before, after = sensor.span_s(height) if self.over_time else (0.0, 0.0)
        self.node_steps = max(1, int(round(sensor.subframe_s / P.TIMESTEP_S))) if self.over_time else 0
        self.before_steps = int(math.ceil(before / P.TIMESTEP_S - 1e-9))
        self.after_steps = int(math.ceil(after / P.TIMESTEP_S - 1e-9))
        self.first_capture = self.before_steps

    def capture_step(self, k: int) -> int:
        """The step frame k is stamped at."""
        return self.first_capture + k * self.steps_per_frame

    def is_capture(self, step: int) -> bool:
        """True at a frame's capture step."""
        return step >= self.first_capture and (step - self.first_capture) % self.steps_per_frame == 0

    def is_node(self, step: int) -> bool:
        """True at a sub-frame node (only for cameras that render over time)."""
        return self.over_time and step % self.node_steps == 0

    def frames_after(self, step: int) -> int:
        """The index of the first frame captured after ``step``."""
        return max(0, -(-(step + 1 - self.first_capture) // self.steps_per_frame))

    def next_event(self, step: int) -> int:
        """The first step after ``step`` that is a node or a capture."""
        capture = self.capture_step(self.frames_after(step))
        if not self.over_time:
            return capture
        return min(capture, -(-(step + 1) // self.node_steps) * self.node_steps)

    def end_node(self, capture: int) -> int:
        """The first node at or after the end of frame ``capture``'s last exposure."""
        g = self.node_steps
        return -(-(capture + self.after_steps) // g) * g

    def nodes(self, capture: int, spacing_steps: int | None = None) -> range:
        """Node steps whose sub-frames frame ``capture`` needs: back from its end node every
        ``spacing_steps`` (a multiple of the node spacing; the finest by default) to the
        first at or before its first exposure's start.  A spacing that would reach before
        the flight's start falls back to the finest."""
        g = self.node_steps if spacing_steps is None else spacing_steps
        end, start = self.end_node(capture), capture - self.before_steps
        first = end - -(-(end - start) // g) * g
        if first < 0:
            g = self.node_steps
            first = start // g * g
        return range(first, end + 1, g)

    def assembly_step(self, k: int) -> int:
        """The step at which frame k can be made and handed on."""
        capture = self.capture_step(k)
        return self.end_node(capture) if self.over_time else capture


class Recorder:
    """Poses at nodes and truth at captures, as the flight passes them."""

    def __init__(self, model: mujoco.MjModel, clock: FrameClock, ceiling_m: float) -> None:
        self.model, self.clock, self.ceiling_m = model, clock, ceiling_m
        self.camera = model.camera(CAMERA_NAME).id
        self.poses: dict[int, np.ndarray] = {}
        self.captures: dict[int, Capture] = {}
        self.next_step = 0  # the next step with something to record (sim.vehicle checks it)
        self.frames_on = True  # False once the frames end: no more nodes, and captures keep the pose alone

    def observe(self, step: int, data: mujoco.MjData) -> None:
        """After step ``step`` (or at the start, step 0): record what this step is for."""
        if not self.frames_on:  # the flip and the perch: captures alone, for the track's pose
            self.next_step = self.clock.capture_step(self.clock.frames_after(step))
        else:
            self.next_step = self.clock.next_event(step)
            if self.clock.is_node(step):
                self.poses[step] = data.qpos[:7].copy()
                if step % 64 == 0:
                    self.prune(step)
        if self.clock.is_capture(step):
            # mj_step leaves positions and velocities as they were before its integration:
            # bring them to data.time, or truth lags the clock by one step.  It changes no
            # state that MuJoCo integrates (tests/test_sim.py), but the rotor drag, set at
            # control steps, reads the positions it brings up to date: so it is done at every
            # capture, after the frames too.
            mujoco.mj_forward(self.model, data)
            if not self.frames_on:  # the track's pose alone
                t_s = float(data.time)
                self.captures[step] = Capture(step, t_s, None, None, math.nan, (t_s, *map(float, data.qpos[:7])))
                return
            world_from_camera = data.cam_xmat[self.camera].reshape(3, 3) @ MJ_TO_OURS
            self.captures[step] = Capture(step, float(data.time), camera_truth(self.model, data, self.ceiling_m),
                                          world_from_camera.copy(), float(data.qvel[2]),
                                          (float(data.time), *map(float, data.qpos[:7])))

    def truncate(self, step: int) -> None:
        """Forget what was recorded after ``step`` (the flight is back there)."""
        self.next_step = self.clock.next_event(step)
        for store in (self.poses, self.captures):
            for key in [k for k in store if k > step]:
                del store[key]

    def prune(self, step: int) -> None:
        """Drop records older than KEEP_S before ``step``."""
        oldest = step - int(KEEP_S / P.TIMESTEP_S)
        for store in (self.poses, self.captures):
            for key in [k for k in store if k < oldest]:
                del store[key]


def image_motion_px_s(truth: Truth, camera) -> float:
    """How fast the image moves at its corners [px/s], at most: expansion and sideways
    flow, (r |Vz| + f |Vxy|)/d, and rotation, f |ωxy| + r |ωz|, r the corner's radius."""
    vx, vy, vz = truth.velocity_m_s
    wx, wy, wz = truth.body_rate_rad_s
    radius = math.hypot(camera.width, camera.height) / 2.0
    depth = truth.depth_m if truth.depth_m > 1e-3 else 1e-3
    return ((radius * abs(vz) + camera.f_px * math.hypot(vx, vy)) / depth + camera.f_px * math.hypot(wx, wy)
            + radius * abs(wz))


class Exposure:
    """Frames of a rendering camera under the sensor model (see the module docstring)."""

    def __init__(self, camera: CameraModel, sensor: Sensor, clock: FrameClock, recorder: Recorder, seed: int) -> None:
        self.camera, self.sensor, self.clock, self.recorder = camera, sensor, clock, recorder
        self.light = LightDraws(sensor, seed)
        self.scratch = mujoco.MjData(camera.model)
        self.rendered: dict[int, np.ndarray] = {}

    def frame(self, capture: int, data: mujoco.MjData, motion_px_s: float = math.inf) -> np.ndarray:
        """Frame stamped at step ``capture``; ``data`` is the flight's state (at the capture
        step itself when frames are instantaneous); ``motion_px_s``: the image's fastest
        motion then (image_motion_px_s), which spaces the sub-frames."""
        height = self.camera.camera.height
        t_s = capture * P.TIMESTEP_S
        centres = self.sensor.row_centres_s(t_s, height)
        gain = self.light.frame_gain() * flicker_rows(self.sensor, centres, self.light.phase_rad)
        if not self.clock.over_time:
            return self.camera.frame(data, gain if np.any(gain != 1.0) else None, self.sensor)
        spacing_s = self.sensor.subframe_spacing_s(motion_px_s)
        nodes = list(self.clock.nodes(capture, self.clock.node_steps * int(round(spacing_s / self.sensor.subframe_s))))
        for key in [k for k in self.rendered if k < nodes[0]]:
            del self.rendered[key]
        step_s = (nodes[1] - nodes[0]) * P.TIMESTEP_S if len(nodes) > 1 else spacing_s
        weights = row_weights(self.sensor, centres, np.array(nodes) * P.TIMESTEP_S, step_s).astype(np.float32)
        stack = np.stack([self.subframe(n) for n in nodes])
        levels = np.einsum("rj,jrc->rc", weights, stack, optimize=False)
        levels *= gain.astype(np.float32)[:, None]
        return add_noise(self.sensor, levels, self.camera.noise_sigma, self.camera.normals())

    def subframe(self, step: int) -> np.ndarray:
        """The rendered grey image at node ``step``, float32 levels (rendered once)."""
        image = self.rendered.get(step)
        if image is None:
            self.scratch.qpos[:7] = self.recorder.poses[step]
            mujoco.mj_kinematics(self.camera.model, self.scratch)
            mujoco.mj_camlight(self.camera.model, self.scratch)
            image = self.rendered[step] = self.camera.render_levels(self.scratch)
        return image

    def forget_after(self, step: int) -> None:
        """Drop sub-frames rendered beyond ``step`` (the flight is back there)."""
        for key in [k for k in self.rendered if k > step]:
            del self.rendered[key]
