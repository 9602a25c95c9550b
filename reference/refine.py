"""Warp-and-refine: the single pass, iterated on the residual motion (docs/MODEL.md, "Refinement").

Between two frames of a camera translating under a fronto-parallel plane, the image
moves by an exact scale-and-shift.  With d0, d1 the depths at ``prev`` and ``curr``,

    x1 = s x0 + t,    s = d0/d1 = 1 + Vz dt/d1,    t = -f_px V dt/d1      [px]

so at the time of ``curr``: θz = (s-1)/dt and θxy = t/(f_px dt).  At the midpoint
(depth (d0+d1)/2) the same motion reads θz = 2(s-1)/((s+1) dt), θxy = 2t/((s+1) f_px dt).

The single pass linearises this motion, which biases it when the image moves by more
than about a pixel between frames.  Each refinement pass warps ``prev`` by the current
(s, t), estimates the small residual motion of the warped frame to ``curr`` with the
same scheme, and composes:

    s <- s' s,    t <- s' t + t'.

Passes stop when one moves no pixel of the frame by more than STOP_SHIFT_PX, or after
``passes`` of them.  Near half a pattern period of motion at the image edge the first
pass is far off and each pass gains less (82 %, 64 %, 31 %, 3.8 %, then 0.01 % of θ at
0.3 m with 1 m/s of diagonal sideways motion at 25 FPS), so three fixed passes were not
enough there; where the motion is small, two passes suffice.

Why the warp is a quintic B-spline.  The passes stop where the residual's projection on
the gradients vanishes, so the estimate is only as good as the warp's sub-pixel shift.
Interpolating samples of sin(ωx) with a kernel h at a fraction u past a pixel gives the
sine moved by u plus aliased copies, of relative size r± = ĥ(ω ± 2π)/ĥ(ω), which move
it by (r+ - r-) sin(2πu)/ω instead: a shortfall that is the same sign over the whole
frame.  A bilinear kernel's r± make it sin(ω)/ω of the shift, the Sobel kernel's own
loss, so slow approaches settled on the single pass's bias (9.8 % of θ at L = 0.15 m,
2 m, 0.5 m/s, 100 FPS).  A cubic B-spline (ĥ = sinc⁴) is 0.7 % short at a 6 px period,
which left 0.39 % of θ on unquantised frames at the slowest motions; the quintic
(ĥ = sinc⁶) is 0.03 % short there, and the envelope's unquantised worst case is 0.04 %.
A recursive prefilter (exact spline interpolation) would not help: it divides every
alias by the same periodic factor, so r± stay as they are.

The B-spline kernel smooths as it interpolates: at whole-pixel positions it is the
filter [1 26 66 26 1]/120 along each axis.  Rather than undo that on ``prev``, each pass
compares the warped ``prev`` with ``curr`` smoothed by the same filter on both axes, so
both frames carry the same blur.  The kernel's weights are non-negative, so the warped
frame stays within the frame's range.

A sample counts in a refinement pass when its -1, 0, +1 neighbours along both axes read
``prev`` at source coordinates within [2, size-3], and the sample itself lies there (so
that its smoothed ``curr`` is whole): all six of the kernel's taps are then inside the
frame.  Frames under 7 px on a side have no such samples, and refinement calls them
invalid.

The module is over 300 lines because the quintic kernel (weights, taps), the separable
warp built on it and the pass loop are one piece: the device's fixed-point warp
(hil.kernel_warp) and reference.imu's homography warp are checked against this kernel.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from reference import direct
from reference.camera import Camera
from reference.sampling import AxisSamples, PointSamples

SCALE_LIMITS = (0.25, 4.0)
"""Frame-to-frame scale outside which a pair is declared invalid: beyond it the depth
changes by more than 4x between frames, far outside what a first-order start can reach."""
STOP_SHIFT_PX = 1e-3
"""A pass whose update moves no pixel by more than this [px] is the last.  At the
envelope's slowest motion (0.4 px per frame at the image edge) it is 0.25 % of the
motion, and the update after it is smaller still: stopping at 1e-4 px instead changes
the envelope's worst unquantised error from 0.038 % to 0.028 %, for 20 % more passes."""
TAP_REACH = 2
"""The kernel's taps lie at floor - 2 .. floor + 3 of a source coordinate."""
TAPS = 2 * TAP_REACH + 2  # taps per axis
WEIGHT_SUM = 120.0  # bspline_weights120 sums to 120 on each axis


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

    def largest_move_px(self, camera: Camera) -> float:
        """The largest distance [px] this motion moves a pixel centre of the frame, along one axis."""
        spread = abs(self.scale - 1.0)
        return max(spread * 0.5 * (camera.width - 1) + abs(self.shift_x_px),
                   spread * 0.5 * (camera.height - 1) + abs(self.shift_y_px))

    def plausible(self) -> bool:
        """Finite, with a scale inside SCALE_LIMITS."""
        values = (self.scale, self.shift_x_px, self.shift_y_px)
        return all(math.isfinite(v) for v in values) and SCALE_LIMITS[0] < self.scale < SCALE_LIMITS[1]


def bspline_weights120(frac: np.ndarray) -> np.ndarray:
    """120 times the quintic B-spline's weights for taps at -2 .. +3 from ``floor``.

    frac: (n,) in [0, 1].  Returns (6, n).  The weights are non-negative, sum to 120 and
    have their centroid at ``frac`` (the kernel reproduces linear functions).  Kept 120
    times larger so that at frac = 0 they are the integers 1, 26, 66, 26, 1, 0.

    With t = frac and s = 1 - frac the six weights are, in tap order,

        edge(s), near(t), centre(t), centre(s), near(s), edge(t),
        edge(x) = x²x²x,
        near(x) = 26 - 50x + 20x² + 20x²x - 20x²x² + 5x²x²x,
        centre(x) = 66 - 60x² + 30x²x² - 10x²x²x,

    each evaluated term by term from the left, every product from the left (20x²x is
    (20x²)x), in place into the result: 0.33 ms for 24 964 positions, where building
    each term as a new array took 0.52 ms, with the same bits.
    """
    frac = np.asarray(frac, dtype=np.float64)
    weights = np.empty((TAPS, *frac.shape))
    term = np.empty(frac.shape)
    for x, edge, near, centre in ((1.0 - frac, 0, 4, 3), (frac, 5, 1, 2)):
        x2 = x * x
        np.multiply(x2, x2, out=weights[edge])
        weights[edge] *= x
        out = weights[near]
        np.subtract(26.0, np.multiply(50.0, x, out=out), out=out)
        twenty_x2 = 20.0 * x2
        out += twenty_x2
        out += np.multiply(twenty_x2, x, out=term)
        out -= np.multiply(twenty_x2, x2, out=term)
        np.multiply(5.0, x2, out=term)
        term *= x2
        term *= x
        out += term
        out = weights[centre]
        np.subtract(66.0, np.multiply(60.0, x2, out=out), out=out)
        np.multiply(30.0, x2, out=term)
        term *= x2
        out += term
        np.multiply(10.0, x2, out=term)
        term *= x2
        term *= x
        out -= term
    return weights


def inside_range(coord: np.ndarray, size: int) -> np.ndarray:
    """True for source coordinates [index units] whose six taps all lie in the frame."""
    return (coord >= TAP_REACH) & (coord <= size - 1 - TAP_REACH)


def bspline_lower(coord: np.ndarray, size: int) -> tuple[np.ndarray, np.ndarray]:
    """The tap at ``floor`` (n,) intp, and 120 times the six weights (6, n), for source
    coordinates along one axis [index units] (:func:`bspline_axis`); NaN reads as below the frame."""
    # fmax takes TAP_REACH over NaN, where clipping would keep the NaN
    clamped = np.minimum(np.fmax(coord, TAP_REACH), max(size - 1 - TAP_REACH, TAP_REACH))
    # lower stays float64 until the end: clamped minus an intp array took 0.31 ms for
    # 25 600 coordinates (a cast of each element), minus a float64 one 0.01 ms
    lower = np.minimum(np.floor(clamped), size - 2 - TAP_REACH)
    frac = clamped - lower  # exact, and >= 0
    if size < 2 * TAP_REACH + 1:  # under 5 px all is clamped to TAP_REACH, and lower capped below it
        np.minimum(frac, 1.0, out=frac)
    return lower.astype(np.intp), bspline_weights120(frac)


def bspline_taps(lower: np.ndarray, size: int) -> np.ndarray:
    """The six tap indices (6, n) at lower - 2 .. lower + 3 (lower from :func:`bspline_lower`),
    clipped into frames under 6 px; from 6 px on they all lie inside the frame."""
    taps = lower[None, :] + np.arange(-TAP_REACH, TAP_REACH + 2)[:, None]
    if size < TAPS:
        np.clip(taps, 0, size - 1, out=taps)
    return taps


def bspline_axis(coord: np.ndarray, size: int) -> tuple[np.ndarray, np.ndarray]:
    """Quintic B-spline taps for source coordinates along one axis [index units].

    Returns (tap indices (6, n), 120 times their weights (6, n)).  Coordinates outside
    :func:`inside_range`, NaN among them, are clamped into it (their samples are masked),
    and indices into the frame, so that frames under 6 px still index safely.
    """
    lower, weights = bspline_lower(coord, size)
    return bspline_taps(lower, size), weights


def bspline_axes(row_coord: np.ndarray, height: int, col_coord: np.ndarray, width: int):
    """:func:`bspline_axis` for the rows and the columns: ((row taps, row weights), (column
    taps, column weights)).  A square frame's two axes are worked as one array (the same
    elementwise arithmetic): 45 µs where two calls took 90 µs at 160 px."""
    if height != width:
        return bspline_axis(row_coord, height), bspline_axis(col_coord, width)
    taps, weights = bspline_axis(np.concatenate((row_coord, col_coord)), height)
    n = row_coord.size
    return (taps[:, :n], weights[:, :n]), (taps[:, n:], weights[:, n:])


def source_coordinates(motion: ScaleShift, camera: Camera) -> tuple[np.ndarray, np.ndarray]:
    """Where each output column and row reads ``prev``: (x - shift)/scale [index units]."""
    src_col = (camera.pixel_x(np.arange(camera.width)) - motion.shift_x_px) / motion.scale + 0.5 * (camera.width - 1)
    src_row = (camera.pixel_y(np.arange(camera.height)) - motion.shift_y_px) / motion.scale + 0.5 * (camera.height - 1)
    return src_row, src_col


def warp(frame: np.ndarray, motion: ScaleShift, camera: Camera, rows=slice(None), cols=slice(None)):
    """``frame`` moved by ``motion`` with the quintic B-spline kernel: out(x) = frame((x - shift)/scale).

    frame: (height, width) uint8 or float64.  rows, cols: the output rows and columns
    wanted (slices or index arrays; default all).  Returns (warped values, float64,
    rows inside (height,) bool, columns inside (width,) bool) with ``inside`` as in
    :func:`inside_range`.  The motion is separable, so the kernel runs as two 1-D passes.
    """
    src_row, src_col = source_coordinates(motion, camera)
    row_axis, col_axis = bspline_axes(np.atleast_1d(src_row[rows]), camera.height,
                                      np.atleast_1d(src_col[cols]), camera.width)
    return weigh_taps(frame, row_axis, col_axis), inside_range(src_row, camera.height), \
        inside_range(src_col, camera.width)


def weigh_taps(frame: np.ndarray, row_axis, col_axis) -> np.ndarray:
    """The separable kernel's two 1-D passes over ``frame``, with (taps, weights) per axis
    from :func:`bspline_axis`: the warped values, float64 (output rows, output columns)."""
    (row_taps, row_weights), (col_taps, col_weights) = row_axis, col_axis
    # Gather the six taps at once and weigh them with einsum, rows first (whole rows
    # gather contiguously): several times faster here than six gathers and sums.  The
    # columns are gathered as whole rows of the first pass transposed and made
    # contiguous: 55 µs at 160 px where gathering its columns took 95 µs.
    along_y = np.einsum("kmc,km->mc", frame[row_taps], row_weights)
    warped = np.einsum("knm,kn->mn", np.ascontiguousarray(along_y.T)[col_taps], col_weights)
    warped /= WEIGHT_SUM * WEIGHT_SUM
    return warped


IDENTITY = ScaleShift(1.0, 0.0, 0.0)


def warp_at(frame: np.ndarray, motion: ScaleShift, camera: Camera, samples: "direct.Samples") -> np.ndarray:
    """``frame`` moved by ``motion`` (as :func:`warp`), at the samples only."""
    if isinstance(samples, PointSamples):
        src_row, src_col = source_coordinates(motion, camera)
        row_taps, row_weights = bspline_axis(src_row[samples.row_index], camera.height)
        col_taps, col_weights = bspline_axis(src_col[samples.col_index], camera.width)
        gathered = frame[row_taps[:, None, :], col_taps[None, :, :]]  # (6, 6, n)
        return np.einsum("ijn,in,jn->n", gathered, row_weights, col_weights) / (WEIGHT_SUM * WEIGHT_SUM)
    return warp(frame, motion, camera, samples.rows_at(0), samples.cols_at(0))[0]


def smooth_at(frame: np.ndarray, samples: "direct.Samples", camera: Camera) -> np.ndarray:
    """``frame`` through the B-spline kernel at whole-pixel positions, at the sampled
    centres: [1 26 66 26 1]/120 on each axis, float64 in frame units.  Computed as the
    warp by the identity, so that two equal frames give a residual of exactly zero."""
    if isinstance(samples, PointSamples):
        return warp_at(frame, IDENTITY, camera, samples)
    return weigh_taps(frame, *identity_taps(camera, samples.rows, samples.cols))


@functools.lru_cache(maxsize=16)  # pure memo: every pair of frames smooths with the same taps (0.1 ms each)
def identity_taps(camera: Camera, rows: AxisSamples, cols: AxisSamples):
    """The identity warp's (taps, weights) per axis at a grid's samples (as :func:`warp`), read-only."""
    src_row, src_col = source_coordinates(IDENTITY, camera)
    axes = bspline_axes(src_row[rows.shifted(0)], camera.height, src_col[cols.shifted(0)], camera.width)
    for array in (a for axis in axes for a in axis):
        array.flags.writeable = False
    return axes


def counted(motion: ScaleShift, samples: "direct.Samples", camera: Camera) -> np.ndarray:
    """The samples a refinement pass counts (module docstring), bool at the samples."""
    src_row, src_col = source_coordinates(motion, camera)
    conditions = []
    for coords, size, at in ((src_row, camera.height, samples.rows_at), (src_col, camera.width, samples.cols_at)):
        inside, own = inside_range(coords, size), inside_range(np.arange(size, dtype=float), size)
        conditions.append(inside[at(-1)] & inside[at(0)] & inside[at(1)] & own[at(0)])
    return samples.combine(*conditions)


def warped_prev(prev: np.ndarray, motion: ScaleShift, camera: Camera, samples: direct.Samples, centered: bool):
    """prev warped by ``motion`` where the scheme reads it: (the whole warped frame, or
    None where the scheme reads only the samples; its values at the samples; the samples
    that count)."""
    if centered:  # its gradients need the warped frame around every sample
        warped = warp(prev, motion, camera)[0]
        return warped, samples.at(warped), counted(motion, samples, camera)
    return None, warp_at(prev, motion, camera, samples), counted(motion, samples, camera)


def refined_pass(prev: np.ndarray, curr: np.ndarray, dt_s: float, camera: Camera, samples: direct.Samples,
                 scheme: str, intensity_scale: float, passes: int) -> tuple[direct.PassResult, int]:
    """The single pass followed by at most ``passes`` warp-and-refine passes.

    Returns (the composed θ, with the condition number, matrix and right-hand side of the
    last residual pass; the number of refinement passes run).  Invalid as soon as any
    pass is, or if the motion is implausible.
    """
    curr_gradients = direct.sobel(curr, samples)
    result = direct.single_pass(prev, curr, dt_s, camera, samples, scheme, intensity_scale,
                                curr_gradients=curr_gradients)
    if not result.valid:
        return result, 0
    motion = ScaleShift.from_theta(result.theta, dt_s, camera.f_px, scheme)
    prev = prev.astype(np.float64, copy=False)  # once: every pass gathers from it
    curr_smooth = smooth_at(curr, samples, camera)
    done = 0
    while done < passes and motion.plausible():
        warped, warped_values, mask = warped_prev(prev, motion, camera, samples, scheme == "centered")
        result = direct.single_pass(warped, curr, dt_s, camera, samples, scheme, intensity_scale, mask=mask,
                                    curr_gradients=curr_gradients, curr_values=curr_smooth,
                                    prev_values=warped_values)
        done += 1
        if not result.valid:
            return result, done
        step = ScaleShift.from_theta(result.theta, dt_s, camera.f_px, scheme)
        motion = motion.then(step)
        if step.largest_move_px(camera) <= STOP_SHIFT_PX:
            break
    if not motion.plausible():
        return direct.PassResult(np.full(3, np.nan), result.cond, False, result.matrix, result.rhs,
                                 result.n_samples), done
    theta = motion.theta(dt_s, camera.f_px, scheme) + 0.0
    return direct.PassResult(theta, result.cond, True, result.matrix, result.rhs, result.n_samples), done
