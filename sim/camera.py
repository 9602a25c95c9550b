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
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass

import mujoco
import numpy as np

from reference import Camera

CAMERA_NAME = "up"
MJ_TO_OURS = np.diag([1.0, -1.0, -1.0])  # camera axes: ours = MuJoCo's with y and z negated


@dataclass(frozen=True)
class CameraTruth:
    """Ground truth at a frame, in the camera frame (units: m, m/s, s, 1/s, rad, rad/s)."""

    depth_m: float
    velocity_m_s: tuple[float, float, float]
    tau_s: float
    of_x_per_s: float
    of_y_per_s: float
    attitude_rpy_rad: tuple[float, float, float]
    body_rates_rad_s: tuple[float, float, float]


def rpy_from_matrix(r: np.ndarray) -> tuple[float, float, float]:
    """Roll, pitch, yaw [rad] (ZYX) of a body-to-world rotation matrix."""
    pitch = math.asin(max(-1.0, min(1.0, -r[2, 0])))
    return math.atan2(r[2, 1], r[2, 2]), pitch, math.atan2(r[1, 0], r[0, 0])


def camera_truth(model: mujoco.MjModel, data: mujoco.MjData, ceiling_m: float) -> CameraTruth:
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
    return CameraTruth(float(depth), tuple(float(v) for v in v_cam), float(tau), float(of[0]), float(of[1]),
                       rpy_from_matrix(body_rot), tuple(float(w) for w in rates))


class CameraModel:
    """Renders the ``up`` camera and applies the sensor model.

    noise_sigma: Gaussian noise σ [fraction of full scale], from ``rng``; frames are then
    quantised to uint8.  Close it (or use it as a context manager) to free the GL context.
    """

    def __init__(self, model: mujoco.MjModel, camera: Camera = Camera(), noise_sigma: float = 0.005,
                 rng: np.random.Generator | None = None) -> None:
        if camera.width != camera.height:
            raise ValueError("MuJoCo renders square pixels of one field of view: use a square camera")
        self.model, self.camera, self.noise_sigma = model, camera, noise_sigma
        self.rng = rng if rng is not None else np.random.default_rng(0)
        try:
            self.renderer = mujoco.Renderer(model, camera.height, camera.width)
        except Exception as error:  # GL context creation fails in many ways, all with one fix
            raise RuntimeError(f"cannot render offscreen (MUJOCO_GL={os.environ.get('MUJOCO_GL')}): {error}; "
                               f"install libegl1 libegl-mesa0 libgl1-mesa-dri, or set MUJOCO_GL=osmesa "
                               f"with libosmesa6 (scripts/setup does this)") from None

    def ideal(self, data: mujoco.MjData) -> np.ndarray:
        """The rendered grey image, (height, width) uint8, before the sensor model."""
        self.renderer.update_scene(data, camera=CAMERA_NAME)
        return self.renderer.render()[:, :, 0].copy()

    def frame(self, data: mujoco.MjData) -> np.ndarray:
        """A sensor frame: render, add noise, clip and quantise to uint8."""
        image = self.ideal(data).astype(np.float64) / 255.0
        if self.noise_sigma > 0:
            image += self.rng.normal(0.0, self.noise_sigma, size=image.shape)
        return np.rint(np.clip(image, 0.0, 1.0) * 255.0).astype(np.uint8)

    def close(self) -> None:
        self.renderer.close()

    def __enter__(self) -> "CameraModel":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
