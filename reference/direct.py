"""The direct method's steps: Sobel gradients, normal equations, QR solve, one pass.

See reference.estimator for the equations these implement (docs/MODEL.md, "The estimator").

Units.  The steps work in the frame's own units (grey levels for uint8 frames) with the
Sobel kernel's integer weights, and the 3x3 system is brought to the model's units once,
at the end: with ``gx = 8 Ex / s`` (s = intensity per frame unit, 1/255 for uint8),
``dI = (I1 - I0) / s`` and ``a' = [gx, gy, x gx + y gy]``, the model's vector is
``a = D a'`` with ``D = diag(f_px, f_px, 1) s/8``, so

    Σ a aᵀ = D (Σ a' a'ᵀ) D,      -Σ a Et = -D (Σ a' dI) s/dt.

This is the same arithmetic as the device kernel (integer sums, scale applied once), and
it spends no work on scaling every pixel.  The 1/8 and f_px are applied consistently, so
they cancel in θ exactly, as they must.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from reference.camera import Camera
from reference.sampling import GridSamples, PointSamples

COND_MAX = 1e8
"""Largest 2-norm condition number of Σ a aᵀ accepted as valid.  Beyond it the solve
keeps fewer than about 8 of float64's 16 significant digits, and in practice the image
lacks texture in some direction (a constant frame, or stripes)."""

SOBEL_NORMALISATION = 1.0 / 8.0  # eq. 2.12's factor, applied to the sums


Samples = GridSamples | PointSamples  # reference.sampling: the pixels a pass sums over


def sobel(frame: np.ndarray, samples: Samples) -> tuple[np.ndarray, np.ndarray]:
    """Sobel responses (eq. 2.12 without its 1/8) at the sampled centres.

    frame: (height, width); uint8, int16 holding at most 0-510 (a sum of two uint8
    frames), or float64.  Returns (gx, gy), float64 arrays at the samples, in frame units
    per pixel times 8: gx = 8 ∂I/∂x (x to the right), gy = 8 ∂I/∂y (y down).  Applied as
    a correlation, so brightness growing to the right gives gx > 0.

    The kernel is separable, a difference [-1 0 1] across and a smoothing [1 2 1] along,
    and [1 2 1] is [1 1] applied twice: 3 array operations per direction.  Integer frames
    are worked in int16, exactly, as on the device: |gx|, |gy| <= 4 * 510 = 2040.
    """
    work = np.int16 if frame.dtype.kind in "iu" else np.float64
    if isinstance(samples, PointSamples):
        return point_sobel(frame, samples, work)
    rows, cols = samples.rows, samples.cols
    up, mid, down = rows.shifted(-1), rows.shifted(0), rows.shifted(1)
    left, centre, right = cols.shifted(-1), cols.shifted(0), cols.shifted(1)
    across = np.subtract(frame[:, right], frame[:, left], dtype=work)  # all rows, sampled columns
    pairs = across[:-1] + across[1:]  # pairs[k] = rows k and k+1
    gx = np.add(pairs[up], pairs[mid], dtype=np.float64)  # rows r-1, r, r, r+1
    along = np.subtract(frame[down, :], frame[up, :], dtype=work)  # sampled rows, all columns
    pairs = along[:, :-1] + along[:, 1:]
    gy = np.add(pairs[:, left], pairs[:, centre], dtype=np.float64)
    return gx, gy


def point_sobel(frame: np.ndarray, samples: PointSamples, work) -> tuple[np.ndarray, np.ndarray]:
    """:func:`sobel` at arbitrary samples, adding in the same order as the grid's."""
    r, c = samples.row_index, samples.col_index
    across = [np.subtract(frame[r + k, c + 1], frame[r + k, c - 1], dtype=work) for k in (-1, 0, 1)]
    along = [np.subtract(frame[r + 1, c + k], frame[r - 1, c + k], dtype=work) for k in (-1, 0, 1)]
    gx = np.add(across[0] + across[1], across[1] + across[2], dtype=np.float64)
    gy = np.add(along[0] + along[1], along[1] + along[2], dtype=np.float64)
    return gx, gy


def normal_sums(gx: np.ndarray, gy: np.ndarray, d_intensity: np.ndarray, samples: Samples):
    """Σ a' a'ᵀ (3, 3) and Σ a' dI (3,), with a' = [gx, gy, x gx + y gy], in frame units."""
    g = gx * samples.x
    g += gy * samples.y
    terms = (gx.reshape(-1), gy.reshape(-1), g.reshape(-1))
    d = d_intensity.reshape(-1)
    matrix = np.empty((3, 3))
    for i in range(3):
        for j in range(i, 3):  # symmetric: six sums
            matrix[i, j] = matrix[j, i] = np.dot(terms[i], terms[j])
    rhs = np.array([np.dot(u, d) for u in terms])
    return matrix, rhs


def to_spec_units(matrix: np.ndarray, rhs: np.ndarray, f_px: float, gradient_scale: float,
                  intensity_scale: float, dt_s: float):
    """Scale frame-unit sums to the model's Σ a aᵀ [intensity²] and -Σ a Et [intensity²/s].

    gradient_scale: intensity per unit of gx and gy (before the 1/8); intensity_scale:
    intensity per unit of dI.
    """
    d = np.array([f_px, f_px, 1.0]) * (gradient_scale * SOBEL_NORMALISATION)
    return matrix * np.outer(d, d), -(rhs * d) * (intensity_scale / dt_s)


def qr_3x3(matrix: list[list[float]]) -> tuple[list[list[float]], list[list[float]]]:
    """QR decomposition by modified Gram-Schmidt: matrix = q r, r upper triangular.

    matrix, q, r: 3x3 as lists of rows.  Written out in Python floats because
    numpy.linalg.qr's call overhead is larger than the work itself; only called on
    matrices whose condition number is below COND_MAX.
    """
    columns = [[matrix[i][j] for i in range(3)] for j in range(3)]
    r = [[0.0] * 3 for _ in range(3)]
    for j in range(3):
        v = columns[j]
        for i in range(j):
            r[i][j] = sum(columns[i][k] * v[k] for k in range(3))
            v = [v[k] - r[i][j] * columns[i][k] for k in range(3)]
        r[j][j] = math.sqrt(sum(vk * vk for vk in v))
        columns[j] = [vk / r[j][j] for vk in v]
    q = [[columns[j][i] for j in range(3)] for i in range(3)]
    return q, r


def back_substitute(upper: list[list[float]], rhs: list[float]) -> list[float]:
    """Solve the upper-triangular system ``upper x = rhs``."""
    x = [0.0] * 3
    for i in (2, 1, 0):
        x[i] = (rhs[i] - sum(upper[i][k] * x[k] for k in range(i + 1, 3))) / upper[i][i]
    return [xi + 0.0 for xi in x]  # +0.0 turns -0.0 into 0.0, so zero expansion reads as +inf tau


def solve_qr(matrix: np.ndarray, rhs: np.ndarray) -> tuple[np.ndarray, float, bool]:
    """Solve the 3x3 system by QR.  Returns (theta, cond, valid); theta is NaN if invalid."""
    singular = np.linalg.svd(matrix, compute_uv=False)
    cond = float(singular[0] / singular[-1]) if singular[-1] > 0 else math.inf
    if not (cond <= COND_MAX):
        return np.full(3, np.nan), cond, False
    size = float(np.max(np.abs(matrix)))  # solve the scaled system: squares of tiny entries would underflow
    q, r = qr_3x3((matrix / size).tolist())
    qt_rhs = [sum(q[k][i] * rhs[k] / size for k in range(3)) for i in range(3)]
    return np.array(back_substitute(r, qt_rhs)), cond, True


@dataclass(frozen=True)
class PassResult:
    """What one least-squares pass gives: theta (3,) [1/s], the condition number, validity,
    the normal matrix (3, 3) [intensity²] and right-hand side (3,) [intensity²/s], and the
    number of samples summed."""

    theta: np.ndarray
    cond: float
    valid: bool
    matrix: np.ndarray
    rhs: np.ndarray
    n_samples: int


def single_pass(prev: np.ndarray, curr: np.ndarray, dt_s: float, camera: Camera, samples: Samples, scheme: str,
                intensity_scale: float, mask: np.ndarray | None = None, curr_gradients=None,
                curr_values: np.ndarray | None = None, weights: np.ndarray | None = None,
                shift_px: tuple[np.ndarray, np.ndarray] | None = None,
                prev_values: np.ndarray | None = None) -> PassResult:
    """One least-squares pass over two frames (uint8 or float64) in frame units.

    intensity_scale: intensity [0-1] per frame unit (1/255 for frames that were uint8).
    mask: optional bool array at the samples, False where a sample must not count.
    curr_gradients: sobel(curr, samples), if already computed.
    curr_values: what prev is differenced against at the samples (default: curr there);
    refinement passes give curr smoothed as the warp smooths prev (reference.refine).
    weights: optional per-sample factor w on a (the tilted plane, reference.imu).
    shift_px: optional per-sample image displacement (dx, dy) [px] over dt that is known
    and removed from dI before the solve, dI + Ex dx + Ey dy (de-rotation, reference.imu).
    prev_values: prev at the samples, if already there (reference.refine warps only the
    samples); prev itself may then be None, except for the centred scheme's gradients.
    """
    if scheme == "centered":  # Sobel is linear: the mean of two responses is the response to the sum, halved
        both = np.add(prev, curr, dtype=np.int16 if prev.dtype == curr.dtype == np.uint8 else np.float64)
        gx, gy = sobel(both, samples)
        gradient_scale = 0.5 * intensity_scale
    else:
        gx, gy = curr_gradients if curr_gradients is not None else sobel(curr, samples)
        gradient_scale = intensity_scale
    target = samples.at(curr) if curr_values is None else curr_values
    d_intensity = np.subtract(target, samples.at(prev) if prev_values is None else prev_values, dtype=np.float64)
    if shift_px is not None:  # Ex dx in frame units: gx is 8 Ex in gradient units
        d_intensity += (gx * shift_px[0] + gy * shift_px[1]) * (SOBEL_NORMALISATION * gradient_scale / intensity_scale)
    if weights is not None:
        gx, gy = gx * weights, gy * weights
    n_samples = d_intensity.size
    if mask is not None:  # a zero a' contributes nothing to either sum
        gx, gy, n_samples = gx * mask, gy * mask, int(np.count_nonzero(mask))  # count: 1.6 µs, sum() 9.6 µs
    matrix, rhs = to_spec_units(*normal_sums(gx, gy, d_intensity, samples), camera.f_px, gradient_scale,
                                intensity_scale, dt_s)
    theta, cond, valid = solve_qr(matrix, rhs)
    return PassResult(theta, cond, valid, matrix, rhs, n_samples)
