"""The HM01B0 camera model: MuJoCo's offscreen render, then the sensor's noise and 8 bits.

The renderer is a wrapper around the task, not part of it (as in dm_control): it reads
the model's ``up`` camera and returns frames; ground truth comes from the same pose.

Camera frame, defined here once: x along the image rows (to the right), y down the
image, z along the optical axis toward the ceiling (reference.camera's convention).
MuJoCo's camera looks along its local -z with image-up along its local +y, so our frame
is MuJoCo's with y and z negated.  Mounted as in sim/model.py (``quat="0 1 0 0"`` on
the body), the camera frame coincides with the body frame: OFx = -Vx_body/d and
OFy = -Vy_body/d.  (The original code's camera was turned, giving OFx = -Vy/d and
OFy = -Vx/d in body terms.)

The sensor model is reference.scene's, version 2 by default (float32 noise in grey
levels, in place: the same distribution as version 1, for less work: bench/sim.py); version 1
makes the frames of earlier releases.  A run records the version it used.
"""

from __future__ import annotations

import math
import os
from contextlib import contextmanager, nullcontext

import mujoco
import numpy as np

from reference import Camera
from reference.scene import (CURRENT_SENSOR_MODEL, FULL_SCALE_LEVELS, Truth, check_sensor_model, noise_v1, noise_v2,
                             rpy_from_matrix)
from sim.model import CEILING_GROUP

CAMERA_NAME = "up"
MJ_TO_OURS = np.diag([1.0, -1.0, -1.0])  # camera axes: ours = MuJoCo's with y and z negated
SENSOR_MODEL = CURRENT_SENSOR_MODEL  # reference.scene's sensor-model version that frames use unless told otherwise


@contextmanager
def offscreen_size(model: mujoco.MjModel, width: int, height: int):
    """The model's offscreen framebuffer at ``width`` x ``height`` meanwhile (a renderer made
    now keeps it), its own size after.  A framebuffer the camera's size renders the same
    pixels (tests/test_sim.py) in less time: 0.61 against 0.71 ms a render 1.5 m from the
    ceiling with MuJoCo's default 640 x 480, medians of 400."""
    visual = model.vis.global_
    size = visual.offwidth, visual.offheight
    visual.offwidth, visual.offheight = width, height
    try:
        yield
    finally:
        visual.offwidth, visual.offheight = size


def ceiling_only() -> mujoco.MjvOption:
    """The onboard camera's visual options: the ceiling's geom group alone (sim.model.CEILING_GROUP)."""
    option = mujoco.MjvOption()
    option.geomgroup[:] = 0
    option.geomgroup[CEILING_GROUP] = 1
    return option


def camera_truth(model: mujoco.MjModel, data: mujoco.MjData, ceiling_m: float) -> Truth:
    """Truth at ``data``'s state and time (positions and velocities current: after mj_forward),
    as reference.scene.Truth; the attitude is the body's, and the body rates are the free
    joint's (body frame, which the camera frame coincides with)."""
    cam = model.camera(CAMERA_NAME).id
    world_from_cam = data.cam_xmat[cam].reshape(3, 3) @ MJ_TO_OURS
    position = data.cam_xpos[cam]
    body = model.camera(CAMERA_NAME).bodyid[0]
    velocity_world = np.zeros(6)
    mujoco.mj_objectVelocity(model, data, mujoco.mjtObj.mjOBJ_CAMERA, cam, velocity_world, 0)
    v_cam = world_from_cam.T @ velocity_world[3:]
    axis_z = world_from_cam[2, 2]  # world z of the optical axis
    depth = (ceiling_m - position[2]) / axis_z if axis_z > 1e-9 else math.inf
    tau = depth / v_cam[2] if v_cam[2] != 0 else math.inf
    of = (-v_cam[0] / depth, -v_cam[1] / depth) if math.isfinite(depth) and depth > 0 else (math.nan, math.nan)
    body_rot = data.xmat[body].reshape(3, 3)
    rates = data.qvel[3:6] if model.nq >= 7 else np.zeros(3)
    return Truth(t_s=float(data.time), depth_m=float(depth), velocity_m_s=tuple(float(v) for v in v_cam),
                 tau_s=float(tau), of_x_per_s=float(of[0]), of_y_per_s=float(of[1]),
                 normal=tuple(float(v) for v in world_from_cam[2, :]),  # world z in the camera frame
                 body_rate_rad_s=tuple(float(w) for w in rates), attitude_rpy_rad=rpy_from_matrix(body_rot))


class NoiseAhead:
    """A flight's standard normals for sensor model 2, drawn one frame ahead in a thread.

    numpy draws without the GIL, so the next frame's noise is drawn while this one
    renders and the flight steps on.  ``take()`` returns the draw for this frame, the same
    numbers in the same order as ``rng.standard_normal(dtype=float32, out=...)`` in line
    (the frames stay the same, bit for bit); two buffers alternate, so the one returned is
    the caller's until its next take()."""

    def __init__(self, rng: np.random.Generator, shape: tuple[int, int]) -> None:
        from concurrent.futures import ThreadPoolExecutor

        self.rng = rng
        self.buffers = [np.empty(shape, np.float32), np.empty(shape, np.float32)]
        self.pool = ThreadPoolExecutor(1, thread_name_prefix="noise")
        self.pending = self.pool.submit(self.draw, 0)

    def draw(self, k: int) -> np.ndarray:
        """Fill buffer k with the next draw (in the thread)."""
        return self.rng.standard_normal(dtype=np.float32, out=self.buffers[k])

    def take(self) -> np.ndarray:
        """This frame's normals; the next frame's start drawing."""
        ready = self.pending.result()
        self.pending = self.pool.submit(self.draw, 1 if ready is self.buffers[0] else 0)
        return ready

    def close(self) -> None:
        """Stop the thread (after any draw under way)."""
        self.pending.cancel()
        self.pool.shutdown(wait=True)


def add_gaussian(levels: np.ndarray, normals: np.ndarray, noise_sigma: float) -> np.ndarray:
    """Sensor model 2 with its normals drawn already: the same arithmetic as
    reference.scene.noise_v2 (scale, add, clip, round, 8 bits); ``normals`` is overwritten."""
    normals *= np.float32(noise_sigma * FULL_SCALE_LEVELS)
    levels += normals
    np.clip(levels, 0.0, FULL_SCALE_LEVELS, out=levels)
    return np.rint(levels, out=levels).astype(np.uint8)


class CameraModel:
    """Renders the ``up`` camera and applies the sensor model.

    noise_sigma: Gaussian noise σ [fraction of full scale], from ``rng``; frames are then
    quantised to uint8.  sensor_model: reference.scene's version (1 or 2).  Close it (or
    use it as a context manager) to free the GL context.  ``reset`` readies it for
    another flight, as if new (sim.cache keeps one per thread).
    """

    def __init__(self, model: mujoco.MjModel, camera: Camera = Camera(), noise_sigma: float = 0.005,
                 rng: np.random.Generator | None = None, sensor_model: int = SENSOR_MODEL) -> None:
        if camera.width != camera.height:
            raise ValueError("MuJoCo renders square pixels of one field of view: use a square camera")
        self.model, self.camera = model, camera
        self.option = ceiling_only()
        self.ahead: NoiseAhead | None = None
        self.reset(noise_sigma, rng, sensor_model)
        shape = (camera.height, camera.width)
        self.levels, self.scratch = np.empty(shape, np.float32), np.empty(shape, np.float32)
        try:
            with offscreen_size(model, camera.width, camera.height):
                self.renderer = mujoco.Renderer(model, camera.height, camera.width)
        except Exception as error:  # GL context creation fails in many ways, all with one fix
            raise RuntimeError(f"cannot render offscreen (MUJOCO_GL={os.environ.get('MUJOCO_GL')}): {error}; "
                               f"install libegl1 libegl-mesa0 libgl1-mesa-dri, or set MUJOCO_GL=osmesa "
                               f"with libosmesa6 (scripts/setup does this)") from None

    def reset(self, noise_sigma: float = 0.005, rng: np.random.Generator | None = None,
              sensor_model: int = SENSOR_MODEL) -> None:
        """The noise of a new flight: σ, its random generator, the sensor model."""
        check_sensor_model(sensor_model)
        self.noise_sigma, self.sensor_model = noise_sigma, sensor_model
        self.rng = rng if rng is not None else np.random.default_rng(0)
        if self.ahead is not None:
            self.ahead.close()
        self.ahead = NoiseAhead(self.rng, (self.camera.height, self.camera.width)) \
            if sensor_model == 2 and noise_sigma > 0 else None

    def normals(self) -> np.ndarray:
        """This frame's standard normals (sensor model 2): drawn ahead, or now."""
        if self.ahead is not None:
            return self.ahead.take()
        return self.rng.standard_normal(dtype=np.float32, out=self.scratch)

    def render_grey(self) -> np.ndarray:
        """The last updated scene's first channel, (height, width) uint8 (a view)."""
        return self.renderer.render()[:, :, 0]

    def ideal(self, data: mujoco.MjData) -> np.ndarray:
        """The rendered grey image, (height, width) uint8, before the sensor model."""
        self.renderer.update_scene(data, camera=CAMERA_NAME, scene_option=self.option)
        return self.render_grey().copy()

    def frame(self, data: mujoco.MjData, gain_rows: np.ndarray | None = None, sensor=None) -> np.ndarray:
        """A sensor frame: render, scale each row by ``gain_rows`` (the light's gain and
        flicker, sim.sensor), add noise, clip and quantise to uint8.  ``sensor``
        (sim.sensor.Sensor) adds its shot noise; without it, or without either, this is
        sensor model 2 (or 1) as it always was."""
        self.renderer.update_scene(data, camera=CAMERA_NAME, scene_option=self.option)
        if self.sensor_model == 1:
            return noise_v1(self.render_grey() / 255.0, self.noise_sigma, self.rng)
        np.copyto(self.levels, self.render_grey())
        if gain_rows is not None:
            self.levels *= np.asarray(gain_rows, dtype=np.float32)[:, None]
        if sensor is not None and sensor.electrons_full_scale > 0:
            from sim.sensor import add_noise

            return add_noise(sensor, self.levels, self.noise_sigma, self.normals())
        if self.noise_sigma <= 0:
            return noise_v2(self.levels, 0.0, self.rng)
        return add_gaussian(self.levels, self.normals(), self.noise_sigma)

    def render_levels(self, data: mujoco.MjData) -> np.ndarray:
        """The rendered grey image as float32 levels (0-255), a new array: a sub-frame."""
        self.renderer.update_scene(data, camera=CAMERA_NAME, scene_option=self.option)
        return self.render_grey().astype(np.float32)

    @contextmanager
    def current(self):
        """Keep this renderer's GL context current in this thread meanwhile, and release it
        after, so that no thread holds it while it waits in a cache (EGL refuses to make a
        context current in one thread while another holds it: EGL_BAD_ACCESS)."""
        context = getattr(self.renderer, "_gl_context", None)  # mujoco.Renderer's own; None without GL
        with context.as_current() if context is not None and hasattr(context, "as_current") else nullcontext():
            yield self

    def close(self) -> None:
        """Free the GL context and stop the noise thread."""
        if self.ahead is not None:
            self.ahead.close()
            self.ahead = None
        self.renderer.close()

    def __enter__(self) -> "CameraModel":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
