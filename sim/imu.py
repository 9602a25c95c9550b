"""The IMU the device is given beside each frame: a BMI088's gyro, and the attitude.

For the frame at t1 after the frame at t0 (docs/PROTOCOL.md §2, FRAME's IMU fields):

* gyro [rad/s, camera frame]: the camera's angular rate averaged over [t0, t1], the
  rotation vector of R(t0)ᵀ R(t1) over t1 − t0 (R world_from_camera), as the Crazyflie
  would average its 1 kHz gyro samples over the interval, plus a bias fixed for the
  flight, N(0, σ_bias) per axis, and the noise of that average, N(0, ND² / (2 (t1 − t0)))
  per axis for the gyro's white-noise density ND.  The first frame has no interval and
  carries no gyro.
* normal [unit, camera frame]: the ceiling's normal, from the camera toward the ceiling,
  as the attitude estimate gives it: world z in the camera frame, turned by the
  estimator's tilt error, a bias fixed for the flight plus white noise per frame, each
  N(0, σ) about the camera's x and y axes.

Draws come from the flight's own stream (seed, IMU_STREAM).  ``Imu.ideal()`` reports the
truth.  sim/README.md gives every parameter's source.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from sim.checks import check_numbers

IMU_STREAM = 4
GYRO_FLAG, NORMAL_FLAG = 1, 2  # FRAME's imu_flags bits (docs/PROTOCOL.md §2; hil.protocol.ImuFlag)


@dataclass(frozen=True)
class Imu:
    """BMI088-like gyro and an attitude estimate.  Units: rad/s, rad/s/sqrt(Hz), rad."""

    gyro_noise_density: float = math.radians(0.014)
    gyro_bias_sigma: float = math.radians(0.1)
    tilt_bias_sigma: float = math.radians(0.5)
    tilt_noise_sigma: float = math.radians(0.1)
    rate_hz: float = 1000.0

    def __post_init__(self) -> None:
        names = ("gyro_noise_density", "gyro_bias_sigma", "tilt_bias_sigma", "tilt_noise_sigma")
        check_numbers(self, "imu", dict.fromkeys(names, 1.0), "in [0, 1]")

    @classmethod
    def ideal(cls) -> "Imu":
        """The truth, with no bias or noise."""
        return cls(0.0, 0.0, 0.0, 0.0)


@dataclass(frozen=True)
class ImuReading:
    """What goes in FRAME: flags (GYRO_FLAG, NORMAL_FLAG), gyro [rad/s] and normal, camera frame."""

    flags: int
    gyro_rad_s: tuple[float, float, float]
    normal: tuple[float, float, float]

    def as_frame_fields(self) -> tuple[int, tuple, tuple]:
        """(imu_flags, gyro_rad_s, normal), as hil's Device.begin(imu=...) takes them."""
        return self.flags, self.gyro_rad_s, self.normal

    def as_estimate_args(self) -> dict:
        """reference.estimate's ``gyro_rad_s`` and ``normal``: each None when its flag is clear."""
        return {"gyro_rad_s": self.gyro_rad_s if self.flags & GYRO_FLAG else None,
                "normal": self.normal if self.flags & NORMAL_FLAG else None}


def rotation_vector(rotation: np.ndarray) -> np.ndarray:
    """The rotation vector r [rad] of a rotation matrix, exp([r]×) = rotation (angles below π)."""
    cos_angle = min(1.0, max(-1.0, 0.5 * (float(np.trace(rotation)) - 1.0)))
    angle = math.acos(cos_angle)
    axis = np.array([rotation[2, 1] - rotation[1, 2], rotation[0, 2] - rotation[2, 0], rotation[1, 0] - rotation[0, 1]])
    if angle < 1e-8:
        return 0.5 * axis
    return axis * (angle / (2.0 * math.sin(angle)))


def tilted(vector: np.ndarray, about_x_rad: float, about_y_rad: float) -> np.ndarray:
    """``vector`` turned by small angles about x and y (first order, then normalised).

    The cross product a × v, a = (about_x, about_y, 0), is written out in floats with
    numpy.cross's own products and differences (its zero component included, so that
    signed zeros come out alike): numpy.cross took 25 µs a frame for three components."""
    ax, ay, az = about_x_rad, about_y_rad, 0.0
    vx, vy, vz = (float(v) for v in vector)
    turned = np.array([vx + (ay * vz - az * vy), vy + (az * vx - ax * vz), vz + (ax * vy - ay * vx)])
    return turned / np.linalg.norm(turned)


class ImuSimulator:
    """One flight's IMU: its biases, drawn at the start, and a reading per frame."""

    def __init__(self, imu: Imu, seed: int) -> None:
        self.imu = imu
        self.rng = np.random.default_rng([seed, IMU_STREAM])
        self.gyro_bias = imu.gyro_bias_sigma * self.rng.standard_normal(3)
        self.tilt_bias = imu.tilt_bias_sigma * self.rng.standard_normal(2)

    def reading(self, previous: tuple[float, np.ndarray] | None, current: tuple[float, np.ndarray]) -> ImuReading:
        """The reading for the frame at ``current`` = (t1 [s], R1) after ``previous`` (or None)."""
        t1, r1 = current
        noise = self.rng.standard_normal(5).tolist()
        (bx, by), s = self.tilt_bias.tolist(), self.imu.tilt_noise_sigma
        normal = tuple(tilted(np.asarray(r1)[2, :], bx + s * noise[3], by + s * noise[4]).tolist())
        if previous is None:
            return ImuReading(NORMAL_FLAG, (0.0, 0.0, 0.0), normal)
        t0, r0 = previous
        dt = t1 - t0
        rate = rotation_vector(np.asarray(r0).T @ np.asarray(r1)).tolist()
        sigma = self.imu.gyro_noise_density / math.sqrt(2.0 * dt)
        gyro = tuple(w / dt + b + sigma * n for w, b, n in zip(rate, self.gyro_bias.tolist(), noise[:3]))
        return ImuReading(GYRO_FLAG | NORMAL_FLAG, gyro, normal)
