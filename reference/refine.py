"""Warp-and-refine: the single pass, iterated on the residual motion (SPEC §2).

Between two frames of a camera translating under a fronto-parallel plane, the image
moves by an exact scale-and-shift.  With d0, d1 the depths at ``prev`` and ``curr``,

    x1 = s x0 + t,    s = d0/d1 = 1 + Vz dt/d1,    t = -f_px V dt/d1      [px]

so at the time of ``curr``: θz = (s-1)/dt and θxy = t/(f_px dt).  At the midpoint
(depth (d0+d1)/2) the same motion reads θz = 2(s-1)/((s+1) dt), θxy = 2t/((s+1) f_px dt).

The single pass linearises this motion, which biases it when the image moves by more
than about a pixel between frames.  Each refinement pass warps ``prev`` by the current
(s, t) with bilinear interpolation, estimates the small residual motion of the warped
frame to ``curr`` with the same scheme, and composes:

    s <- s' s,    t <- s' t + t'.

Samples whose 3x3 neighbourhood would read outside ``prev`` are left out of the sums.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from reference import direct
from reference.camera import Camera

SCALE_LIMITS = (0.25, 4.0)
"""Frame-to-frame scale outside which a pair is declared invalid: beyond it the depth
changes by more than 4x between frames, far outside what a first-order start can reach."""


@dataclass(frozen=True)
class ScaleShift:
    """Image motion from ``prev`` to ``curr``: x1 = scale x0 + shift [px], for x and y."""

    scale: float
    shift_x_px: float
    shift_y_px: float

    @classmethod
    def from_theta(cls, theta: np.ndarray, dt_s: float, f_px: float, scheme: str) -> "ScaleShift":
        """The motion that θ (at the scheme's t_ref) implies over dt."""
        expansion = theta[2] * dt_s
        if scheme == "thesis":
            scale = 1.0 + expansion
            to_shift = f_px * dt_s
        else:  # centered: θ refers to the midpoint depth
            scale = (1.0 + 0.5 * expansion) / (1.0 - 0.5 * expansion)
            to_shift = f_px * dt_s * 0.5 * (scale + 1.0)
        return cls(scale, theta[0] * to_shift, theta[1] * to_shift)

    def theta(self, dt_s: float, f_px: float, scheme: str) -> np.ndarray:
        """θ (at the scheme's t_ref) [1/s] that this motion over dt implies."""
        per = 1.0 if scheme == "thesis" else 2.0 / (self.scale + 1.0)
        return per * np.array([self.shift_x_px / (f_px * dt_s),
                               self.shift_y_px / (f_px * dt_s),
                               (self.scale - 1.0) / dt_s])

    def then(self, residual: "ScaleShift") -> "ScaleShift":
        """This motion followed by ``residual``."""
        return ScaleShift(residual.scale * self.scale,
                          residual.scale * self.shift_x_px + residual.shift_x_px,
                          residual.scale * self.shift_y_px + residual.shift_y_px)

    def plausible(self) -> bool:
        values = (self.scale, self.shift_x_px, self.shift_y_px)
        return all(math.isfinite(v) for v in values) and SCALE_LIMITS[0] < self.scale < SCALE_LIMITS[1]


def bilinear_axis(coord: np.ndarray, size: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Bilinear taps for source coordinates along one axis [index units].

    Returns (lower index, weight of the upper neighbour, inside) where ``inside`` is True
    for coordinates within [0, size-1]; outside ones are clamped to the edge.
    """
    inside = (coord >= 0.0) & (coord <= size - 1)
    clamped = np.clip(coord, 0.0, size - 1)
    lower = np.minimum(np.floor(clamped).astype(np.intp), size - 2)
    return lower, clamped - lower, inside


def warp(frame: np.ndarray, motion: ScaleShift, camera: Camera) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``frame`` moved by ``motion``: out(x) = frame((x - shift)/scale), bilinearly.

    frame: (height, width) float64.  Returns (warped frame, rows inside (height,) bool,
    columns inside (width,) bool).  The motion is separable, so the interpolation is two
    1-D passes.
    """
    height, width = frame.shape
    src_col = (camera.pixel_x(np.arange(width)) - motion.shift_x_px) / motion.scale + 0.5 * (width - 1)
    src_row = (camera.pixel_y(np.arange(height)) - motion.shift_y_px) / motion.scale + 0.5 * (height - 1)
    c0, fc, cols_inside = bilinear_axis(src_col, width)
    r0, fr, rows_inside = bilinear_axis(src_row, height)
    along_x = frame[:, c0] * (1.0 - fc) + frame[:, c0 + 1] * fc
    warped = along_x[r0, :] * (1.0 - fr)[:, None] + along_x[r0 + 1, :] * fr[:, None]
    return warped, rows_inside, cols_inside


def neighbourhood_inside(inside: np.ndarray, axis: "direct.AxisSamples") -> np.ndarray:
    """True at each sample whose -1, 0, +1 neighbours along this axis are all inside."""
    return inside[axis.shifted(-1)] & inside[axis.shifted(0)] & inside[axis.shifted(1)]


def refined_pass(prev: np.ndarray, curr: np.ndarray, dt_s: float, camera: Camera, samples: direct.Samples,
                 scheme: str, intensity_scale: float, passes: int) -> direct.PassResult:
    """The single pass followed by ``passes`` warp-and-refine passes.

    Returns the composed θ, with the condition number, matrix and right-hand side of the
    last residual pass.  Invalid as soon as any pass is, or if the motion is implausible.
    """
    curr_gradients = direct.sobel(curr, samples)
    result = direct.single_pass(prev, curr, dt_s, camera, samples, scheme, intensity_scale,
                                curr_gradients=curr_gradients)
    if not result.valid:
        return result
    motion = ScaleShift.from_theta(result.theta, dt_s, camera.f_px, scheme)
    for _ in range(passes):
        if not motion.plausible():
            break
        warped, rows_inside, cols_inside = warp(prev, motion, camera)
        mask = (neighbourhood_inside(rows_inside, samples.rows)[:, None]
                & neighbourhood_inside(cols_inside, samples.cols)[None, :])
        result = direct.single_pass(warped, curr, dt_s, camera, samples, scheme, intensity_scale, mask=mask,
                                    curr_gradients=curr_gradients)
        if not result.valid:
            return result
        motion = motion.then(ScaleShift.from_theta(result.theta, dt_s, camera.f_px, scheme))
    if not motion.plausible():
        return direct.PassResult(np.full(3, np.nan), result.cond, False, result.matrix, result.rhs,
                                 result.n_samples)
    theta = motion.theta(dt_s, camera.f_px, scheme) + 0.0
    return direct.PassResult(theta, result.cond, True, result.matrix, result.rhs, result.n_samples)
