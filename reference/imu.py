"""A camera that rotates: de-rotation and the known-attitude tilted plane (docs/MODEL.md,
"A camera that rotates").

The IMU gives two things for the pair (prev, curr): the body rate ω [rad/s] in the
camera frame, averaged over the interval, and the ceiling's unit normal n in the camera
frame at the time of curr, from the camera toward the ceiling.  For a point of the
ceiling, with x̄ = x/f_px, ȳ = y/f_px and θ = (-Vx, -Vy, Vz)/d as before, d now the
depth along the optical axis, the image moves as

    dx/dt = w (f_px θx + x θz) + u_rot,    dy/dt = w (f_px θy + y θz) + v_rot,
    w = 1 + (n_x x̄ + n_y ȳ)/n_z,
    u_rot = f_px (ωx x̄ȳ - ωy (1 + x̄²) + ωz ȳ),   v_rot = f_px (ωx (1 + ȳ²) - ωy x̄ȳ - ωz x̄),

so brightness constancy stays linear in θ: (Et + Ex u_rot + Ey v_rot) + w a·θ = 0.  The
single pass removes the rotational flow from Et (de-rotation) and weighs a by w (the
tilted plane), and is otherwise the thesis's solve.

Refinement warps prev by the exact motion of the plane between the frames, a
homography.  With v = (-θx, -θy, θz) at curr, the pixel x1 of curr reads prev along
the ray

    P0 ∝ exp([ω]× dt) (P1 + dt w(x1) v),      P1 = (x̄1, ȳ1, 1),

(at the first pass v = 0: the rotation alone).  The residual motion to curr is solved
with the same weighted features, giving δu = (-δθx, -δθy, δθz), and v moves by the
update that makes the homography's own first-order change match it,
v <- v + δu + (dt/n_z) v (n·δu).  Passes stop as in reference.refine.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from reference import direct
from reference.camera import Camera
from reference.refine import (SCALE_LIMITS, STOP_SHIFT_PX, TAP_REACH, TAPS, WEIGHT_SUM, bspline_lower, bspline_taps,
                              inside_range, smooth_at)
from reference.trajectory import rotation_from_vector


@dataclass(frozen=True)
class Attitude:
    """What the IMU says about a pair: gyro_rad_s (3,) [rad/s] averaged over the interval,
    and normal (3,), the ceiling's unit normal in the camera frame at curr's time."""

    gyro_rad_s: np.ndarray
    normal: np.ndarray

    @classmethod
    def of(cls, gyro_rad_s, normal) -> "Attitude":
        """From the arguments of reference.estimate (None: no rotation, a level ceiling)."""
        gyro = np.zeros(3) if gyro_rad_s is None else np.asarray(gyro_rad_s, dtype=np.float64).reshape(3)
        n = np.array([0.0, 0.0, 1.0]) if normal is None else np.asarray(normal, dtype=np.float64).reshape(3)
        return cls(gyro, n / np.linalg.norm(n))

    def normal_at(self, t_ref: float, dt_s: float) -> np.ndarray:
        """The normal at t_ref [fraction of dt after prev]: the camera has yet to turn by
        ω dt (1 - t_ref) before curr, so the fixed normal reads exp([ω]× dt (1 - t_ref)) n."""
        return rotation_from_vector(self.gyro_rad_s * dt_s * (1.0 - t_ref)) @ self.normal


def tilt_weights(x: np.ndarray, y: np.ndarray, f_px: float, normal: np.ndarray) -> np.ndarray:
    """w = 1 + (n_x x + n_y y)/(n_z f_px) at pixels (x, y) [px]: the depth at the image
    centre over the depth along each pixel's ray."""
    return 1.0 + (normal[0] * x + normal[1] * y) / (normal[2] * f_px)


def rotational_shift(x: np.ndarray, y: np.ndarray, f_px: float, gyro_rad_s: np.ndarray, dt_s: float):
    """(dx, dy) [px] that the rotation ω moves pixel (x, y) by over dt, to first order."""
    wx, wy, wz = gyro_rad_s * dt_s
    xn, yn = x / f_px, y / f_px
    return (f_px * (wx * xn * yn - wy * (1.0 + xn * xn) + wz * yn),
            f_px * (wx * (1.0 + yn * yn) - wy * xn * yn - wz * xn))


def corner_weights(camera: Camera, normal: np.ndarray) -> np.ndarray:
    """w at the frame's four corner pixels."""
    x, y = camera.pixel_x(np.array([0, camera.width - 1] * 2)), camera.pixel_y(np.array([0, 0, 1, 1]) * (camera.height - 1))
    return tilt_weights(x, y, camera.f_px, normal)


@dataclass(frozen=True, eq=False)
class PixelRays:
    """What source_pixels needs of pixels (rows, cols) that does not change with v, so that
    the passes of a pair compute it once: x̄ and ȳ, dt w (broadcast shape), and exp([ω]× dt)."""

    xn: np.ndarray
    yn: np.ndarray
    dt_w: np.ndarray
    turn: np.ndarray
    camera: Camera

    @classmethod
    def of(cls, attitude: Attitude, dt_s: float, camera: Camera, rows, cols) -> "PixelRays":
        f = camera.f_px
        xn, yn = camera.pixel_x(cols) / f, camera.pixel_y(rows) / f
        w = tilt_weights(xn * f, yn * f, f, attitude.normal)
        return cls(xn, yn, dt_s * w, rotation_from_vector(attitude.gyro_rad_s * dt_s), camera)

    def source(self, v: np.ndarray):
        """source_pixels at these pixels for v."""
        camera, turn, f = self.camera, self.turn, self.camera.f_px
        ray = (self.xn + self.dt_w * v[0], self.yn + self.dt_w * v[1], 1.0 + self.dt_w * v[2])
        p0 = [turn[i, 0] * ray[0] + turn[i, 1] * ray[1] + turn[i, 2] * ray[2] for i in range(3)]
        ahead = p0[2] > 0
        with np.errstate(divide="ignore", invalid="ignore"):
            src_col = f * p0[0] / p0[2] + 0.5 * (camera.width - 1)
            src_row = f * p0[1] / p0[2] + 0.5 * (camera.height - 1)
        return np.where(ahead, src_row, np.nan), np.where(ahead, src_col, np.nan)


def source_pixels(v: np.ndarray, attitude: Attitude, dt_s: float, camera: Camera, rows, cols):
    """Where pixels (rows, cols) of curr read prev under the homography (module docstring):
    (source rows, source columns) [index units], float64, of the broadcast shape."""
    return PixelRays.of(attitude, dt_s, camera, rows, cols).source(v)


def warp_pixels(frame: np.ndarray, src_row: np.ndarray, src_col: np.ndarray, camera: Camera) -> np.ndarray:
    """The quintic B-spline of reference.refine at arbitrary source positions (any shape);
    positions outside the frame or NaN read clamped taps (their samples do not count).

    Each position sums its 6x6 taps one at a time, a gather over all positions per tap,
    in this order: Σ_i row weight i (Σ_j column weight j tap (i, j)).  From 6 px on a
    side the taps are consecutive (bspline_taps clips none), so tap (i, j) is the frame
    read i rows and j columns past the first tap: 36 gathers of the frame shifted by
    i width + j at one index array.  For 160x160 positions the sums take 1.4 ms, where
    building each tap's index took 2.3 ms.  mode="clip" changes no index (all are
    inside); it spares the copy that take makes into out= under the default mode (34 vs
    60 µs a gather).
    """
    shape, height, width = np.shape(src_row), camera.height, camera.width
    row_lower, row_weights = bspline_lower(src_row.reshape(-1), height)
    col_lower, col_weights = bspline_lower(src_col.reshape(-1), width)
    consecutive = min(camera.shape) >= TAPS
    if consecutive:
        first = (row_lower - TAP_REACH) * width + (col_lower - TAP_REACH)
    else:
        row_taps, col_taps = bspline_taps(row_lower, height), bspline_taps(col_lower, width)
    flat = frame.reshape(-1)
    tap, along, values = np.empty(row_lower.size), np.empty(row_lower.size), np.zeros(row_lower.size)
    for i in range(TAPS):
        along.fill(0.0)
        for j in range(TAPS):
            if consecutive:
                flat[i * width + j:].take(first, out=tap, mode="clip")
            else:
                flat.take(row_taps[i] * width + col_taps[j], out=tap, mode="clip")
            tap *= col_weights[j]
            along += tap
        along *= row_weights[i]
        values += along
    values /= WEIGHT_SUM * WEIGHT_SUM
    return values.reshape(shape)


def frame_rays(attitude: Attitude, dt_s: float, camera: Camera) -> PixelRays:
    """PixelRays of every pixel of the frame."""
    return PixelRays.of(attitude, dt_s, camera, np.arange(camera.height)[:, None], np.arange(camera.width)[None, :])


def source_frame(v: np.ndarray, attitude: Attitude, dt_s: float, camera: Camera, rays: PixelRays | None = None):
    """source_pixels for every pixel of the frame: (rows, cols), each (height, width);
    rays: frame_rays(attitude, dt_s, camera), if already computed."""
    return (frame_rays(attitude, dt_s, camera) if rays is None else rays).source(v)


@functools.lru_cache(maxsize=16)  # pure memo: depends only on the camera
def own_inside(camera: Camera) -> np.ndarray:
    """(height, width) bool, read-only: pixels that lie inside themselves (inside_range on both axes)."""
    rows, cols = np.indices(camera.shape, dtype=float)
    own = inside_range(rows, camera.height) & inside_range(cols, camera.width)
    own.setflags(write=False)
    return own


def counted(src_row: np.ndarray, src_col: np.ndarray, camera: Camera, samples: direct.Samples) -> np.ndarray:
    """Samples whose 3x3 neighbourhood reads prev with all six taps inside, and that lie inside themselves."""
    inside = inside_range(src_row, camera.height) & inside_range(src_col, camera.width)
    ok = samples.at(inside).copy()
    for dr in (-1, 0, 1):
        for dc in (-1, 0, 1):
            ok &= samples.around(inside, dr, dc)
    return ok & samples.at(own_inside(camera))


def warped_prev(prev, src_row, src_col, camera, samples, centered: bool):
    """prev warped by the homography where the scheme reads it."""
    if centered:  # its gradients need the warped frame around every sample
        return warp_pixels(prev, src_row, src_col, camera)
    return samples.place(warp_pixels(prev, samples.at(src_row), samples.at(src_col), camera), prev.shape)


def largest_move_px(delta_theta: np.ndarray, dt_s: float, camera: Camera, normal: np.ndarray) -> float:
    """How far the residual motion δθ moves the frame's corner pixels along one axis [px]."""
    x = camera.pixel_x(np.array([0, camera.width - 1] * 2))
    y = camera.pixel_y(np.array([0, 0, 1, 1]) * (camera.height - 1))
    w = tilt_weights(x, y, camera.f_px, normal)
    dx = dt_s * w * (camera.f_px * delta_theta[0] + x * delta_theta[2])
    dy = dt_s * w * (camera.f_px * delta_theta[1] + y * delta_theta[2])
    return float(max(np.max(np.abs(dx)), np.max(np.abs(dy))))


def theta_at(v: np.ndarray, attitude: Attitude, dt_s: float, t_ref: float) -> np.ndarray:
    """θ at t_ref from v (at curr): the velocity turned into the camera frame at t_ref,
    over the depth along the optical axis then (docs/MODEL.md, "A camera that rotates")."""
    n1 = attitude.normal
    back = (1.0 - t_ref) * dt_s
    n_ref = attitude.normal_at(t_ref, dt_s)
    v_ref = rotation_from_vector(attitude.gyro_rad_s * back) @ v * (n_ref[2] / (n1[2] + float(n1 @ v) * back))
    return np.array([-v_ref[0], -v_ref[1], v_ref[2]]) + 0.0


def plausible(v: np.ndarray, dt_s: float) -> bool:
    """Finite, and a frame-to-frame scale 1 + v_z dt inside reference.refine's limits."""
    return bool(np.all(np.isfinite(v))) and SCALE_LIMITS[0] < 1.0 + v[2] * dt_s < SCALE_LIMITS[1]


def imu_single_pass(prev, curr, dt_s, camera, samples, scheme, intensity_scale, attitude: Attitude,
                    t_ref: float) -> direct.PassResult:
    """The single pass, de-rotated and weighed for the tilted plane (module docstring)."""
    normal = attitude.normal_at(t_ref, dt_s)
    shift = rotational_shift(samples.x, samples.y, camera.f_px, attitude.gyro_rad_s, dt_s)
    return direct.single_pass(prev, curr, dt_s, camera, samples, scheme, intensity_scale,
                              weights=tilt_weights(samples.x, samples.y, camera.f_px, normal), shift_px=shift)


def invalid(result: direct.PassResult | None) -> direct.PassResult:
    """An invalid PassResult, keeping the last pass's system when there was one."""
    if result is None:
        return direct.PassResult(np.full(3, np.nan), math.inf, False, np.zeros((3, 3)), np.zeros(3), 0)
    return direct.PassResult(np.full(3, np.nan), result.cond, False, result.matrix, result.rhs, result.n_samples)


def imu_refined_pass(prev, curr, dt_s, camera, samples, scheme, intensity_scale, passes: int, attitude: Attitude,
                     t_ref: float) -> tuple[direct.PassResult, int]:
    """A pass on prev warped by the rotation alone, then at most ``passes`` refinement
    passes on the full homography.  Returns (θ at t_ref with the last pass's system,
    refinement passes run)."""
    if not (corner_weights(camera, attitude.normal) > 0).all():
        return invalid(None), 0  # part of the view misses the ceiling: the model does not hold
    centered = scheme == "centered"
    curr_gradients = None if centered else direct.sobel(curr, samples)
    curr_smooth = smooth_at(curr, samples, camera)
    weights = tilt_weights(samples.x, samples.y, camera.f_px, attitude.normal)
    prev = prev.astype(np.float64, copy=False)
    n1, v, done, result = attitude.normal, np.zeros(3), 0, None
    rays = frame_rays(attitude, dt_s, camera)
    while True:
        src_row, src_col = source_frame(v, attitude, dt_s, camera, rays)
        warped = warped_prev(prev, src_row, src_col, camera, samples, centered)
        mask = counted(src_row, src_col, camera, samples)
        result = direct.single_pass(warped, curr, dt_s, camera, samples, scheme, intensity_scale, mask=mask,
                                    curr_gradients=curr_gradients, curr_values=curr_smooth, weights=weights)
        if not result.valid:
            return result, done
        step = np.array([-result.theta[0], -result.theta[1], result.theta[2]])
        v = v + step + (dt_s / n1[2]) * v * float(n1 @ step)
        if not plausible(v, dt_s):
            return invalid(result), done
        if done == passes or (done > 0 and largest_move_px(result.theta, dt_s, camera, n1) <= STOP_SHIFT_PX):
            break
        done += 1
    return direct.PassResult(theta_at(v, attitude, dt_s, t_ref), result.cond, True, result.matrix, result.rhs,
                             result.n_samples), done
