"""The direct method's steps: Sobel gradients, normal equations, QR solve, one pass.

See reference.estimator for the equations these implement (SPEC §2).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from reference.camera import Camera
from reference.sampling import AxisSamples, axis_samples

COND_MAX = 1e8
"""Largest 2-norm condition number of Σ a aᵀ accepted as valid.  Beyond it the solve
keeps fewer than about 8 of float64's 16 significant digits, and in practice the image
lacks texture in some direction (a constant frame, or stripes)."""


# ---------------------------------------------------------------------------- steps


def sobel(frame: np.ndarray, rows: AxisSamples, cols: AxisSamples) -> tuple[np.ndarray, np.ndarray]:
    """1/8-normalised Sobel derivatives (eq. 2.12) at the sampled centres.

    Returns (Ex, Ey), each (rows.count, cols.count) [intensity/px]: Ex = ∂I/∂x (x to the
    right), Ey = ∂I/∂y (y down).  Applied as a correlation, so a brightness that grows to
    the right gives Ex > 0.
    """
    up, mid, down = rows.shifted(-1), rows.shifted(0), rows.shifted(1)
    left, centre, right = cols.shifted(-1), cols.shifted(0), cols.shifted(1)
    ex = (frame[up, right] + 2.0 * frame[mid, right] + frame[down, right]
          - frame[up, left] - 2.0 * frame[mid, left] - frame[down, left]) / 8.0
    ey = (frame[down, left] + 2.0 * frame[down, centre] + frame[down, right]
          - frame[up, left] - 2.0 * frame[up, centre] - frame[up, right]) / 8.0
    return ex, ey


def normal_equations(ex, ey, et, x, y, f_px: float, mask=None) -> tuple[np.ndarray, np.ndarray, int]:
    """Σ a aᵀ and -Σ a Et over the samples, with a = [f_px Ex, f_px Ey, x Ex + y Ey].

    ex, ey [intensity/px], et [intensity/s]: arrays of one shape; x (1, n) and y (m, 1)
    [px] broadcast to it.  mask: optional bool array of that shape, True where the
    sample counts.  Returns (matrix (3, 3), rhs (3,), number of samples).
    """
    a = np.empty((3,) + ex.shape)
    np.multiply(ex, f_px, out=a[0])
    np.multiply(ey, f_px, out=a[1])
    np.add(x * ex, y * ey, out=a[2])
    a = a.reshape(3, -1)
    et = et.reshape(-1)
    if mask is not None:
        keep = mask.reshape(-1)
        a, et = a[:, keep], et[keep]
    return a @ a.T, -(a @ et), int(et.size)


def solve_qr(matrix: np.ndarray, rhs: np.ndarray) -> tuple[np.ndarray, float, bool]:
    """Solve the 3x3 system by QR.  Returns (theta, cond, valid); theta is NaN if invalid."""
    singular = np.linalg.svd(matrix, compute_uv=False)
    cond = float(singular[0] / singular[-1]) if singular[-1] > 0 else math.inf
    if not (cond <= COND_MAX):
        return np.full(3, np.nan), cond, False
    q, r = np.linalg.qr(matrix)
    return back_substitute(r, q.T @ rhs), cond, True


def back_substitute(upper: np.ndarray, rhs: np.ndarray) -> np.ndarray:
    """Solve upper-triangular ``upper @ x = rhs``."""
    n = rhs.shape[0]
    x = np.zeros(n)
    for i in range(n - 1, -1, -1):
        x[i] = (rhs[i] - upper[i, i + 1:] @ x[i + 1:]) / upper[i, i]
    return x + 0.0  # +0.0 turns -0.0 into 0.0, so that zero expansion reads as +inf tau


# ---------------------------------------------------------------------------- passes


@dataclass(frozen=True)
class Samples:
    """The stride lattice with its centred coordinates: x (1, n) and y (m, 1) [px]."""

    rows: AxisSamples
    cols: AxisSamples
    x: np.ndarray
    y: np.ndarray

    @classmethod
    def of(cls, camera: Camera, stride: int) -> "Samples":
        rows, cols = axis_samples(camera.height, stride), axis_samples(camera.width, stride)
        x = camera.pixel_x(np.asarray(cols.indices))[None, :]
        y = camera.pixel_y(np.asarray(rows.indices))[:, None]
        return cls(rows, cols, x, y)

    def at(self, frame: np.ndarray) -> np.ndarray:
        """The frame's values at the sampled centres."""
        return frame[self.rows.shifted(0), self.cols.shifted(0)]


@dataclass(frozen=True)
class PassResult:
    """What one least-squares pass gives: theta (3,) [1/s], the condition number, validity,
    the normal matrix (3, 3) and right-hand side (3,), and the number of samples summed."""

    theta: np.ndarray
    cond: float
    valid: bool
    matrix: np.ndarray
    rhs: np.ndarray
    n_samples: int


def single_pass(prev, curr, dt_s, camera: Camera, samples: Samples, scheme: str,
                mask=None, curr_gradients=None) -> PassResult:
    """One least-squares pass over float64 frames.

    mask: optional bool array at the samples, True where ``prev`` is defined.
    curr_gradients: (Ex, Ey) of ``curr``, if already computed.
    """
    ex, ey = curr_gradients if curr_gradients is not None else sobel(curr, samples.rows, samples.cols)
    if scheme == "centered":
        ex_prev, ey_prev = sobel(prev, samples.rows, samples.cols)
        ex, ey = 0.5 * (ex + ex_prev), 0.5 * (ey + ey_prev)
    et = (samples.at(curr) - samples.at(prev)) / dt_s
    matrix, rhs, n = normal_equations(ex, ey, et, samples.x, samples.y, camera.f_px, mask)
    theta, cond, valid = solve_qr(matrix, rhs)
    return PassResult(theta, cond, valid, matrix, rhs, n)
