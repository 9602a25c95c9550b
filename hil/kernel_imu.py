"""The device kernel's de-rotation and tilted plane (reference.imu, in firmware's arithmetic).

With CONFIG flag 2 (de-rotate) and FRAME's gyro, or flag 3 (tilted plane) and FRAME's
normal, the kernel follows reference.imu (docs/MODEL.md, "A camera that rotates").  A
field whose flag is clear counts as no rotation, or the normal along the optical axis.

Per frame, on the fabric controller in float32: n is normalised; the tilt weight is
w = 1 + p X2 + q Y2 with p = n_x/(2 n_z f_px), q = n_y/(2 n_z f_px) (X2, Y2 the doubled
coordinates); R = exp([ω]× dt) by Rodrigues' formula.  The frame is invalid when w is
not inside (0, 2) at every corner (a tilt that leaves the ceiling, about 39° at
160 x 160 px; w <= 0 and w >= 2 happen together), when |ω| dt > MAX_TURN_RAD, or when the
bound below on the rotational shift exceeds MAX_ROTATION_SHIFT_PX.

Per sample, in integers:

* w in Q2.14: w_q = 16384 + ((P X2 + Q Y2 + 2^15) >> 16), P = round(p 2^30),
  Q = round(q 2^30), int64 products (|P X2| <= 2^30 · 323 / 2).  Weighted gradients
  gxw = (gx w_q + 2^13) >> 14 (|gxw| < 2 · 2,040 = 4,080, int16) and G2w = X2 gxw + Y2
  gyw (|G2w| < 2 · 323 · 4,080 = 2,635,680, int32).  (>> is an arithmetic shift: floor.)
* The single pass's de-rotation: the rotational shift over dt in Q16.16 px,

      du = -B - ((Dy X2² - Dx X2 Y2) >> 16) + C Y2,
      dv =  A + ((Dx Y2² - Dy X2 Y2) >> 16) - C X2,

  A = round(2^16 f ωx dt), B = round(2^16 f ωy dt), C = round(2^16 ωz dt / 2),
  Dx = round(2^32 ωx dt / (4 f)), Dy = round(2^32 ωy dt / (4 f)) (int64 products; with
  |ω| dt <= 0.5 rad and f_px <= 4,096, |A|, |B| <= 1.4e8 and |Dx X2²| <= 3.5e12), and
  dI in Q8 grey levels: dI_q8 = (dI << 8) + ((gx du + gy dv + 2^(k-1)) >> k), k = 11 for
  the thesis scheme (gx = 8 Ex: /8, then 2^8 / 2^16) and 12 for the centred one (whose
  gx is twice as large).  With |du|, |dv| <= 64 px (2^22 in Q16.16), |gx du| <= 2,040 ·
  2^22 (int64), |dI_q8| <= 65,280 + 2 · 1,020 · 2^22 / 2^11 = 4,243,200 (int32), and
  Σ G2w dI_q8 <= 2,635,680 · 4,243,200 · 103,684 = 1.16e18, inside int64.
* The nine sums of a'' = [gxw, gyw, G2w] with dI, in int64: Σ G2w² <= 2.64e6² · 103,684
  = 7.2e17.

Refinement: per pass, on the fabric controller, reference.imu's homography as one
matrix, P0 = G P1 with G = R (I + dt v mᵀ), m = n / n_z, in float32, and from it nine
fixed-point coefficients (homography_q): at doubled coordinates, P0z in Q40 and f P0x,
f P0y in Q32 px, each affine in (X2, Y2).  Per pixel, in integers: the three affine sums
(int64), a reciprocal of P0z (reciprocal_q: the top 32 bits m, a 16-bit seed from one
32-bit division, one Newton step, within 2^-28 of 2^63/m), and x0 = f P0x / P0z in
Q16.16 from a 96-bit product (offset_q16), within two Q16.16 steps of the float64
projection of the same G (no soft float on the cluster's cores, which have no FPU;
tests/test_kernel.py); then the six-by-six quintic taps of hil.kernel_warp at that point
(Q0.12 weights along each axis; the sum along a row of taps <= 1,044,480, int32; along
the column of rows <= 4,278,190,080, uint32; rounded to Q8.8).  The residual's nine sums are those of
the single pass with dI = smoothed curr - warped prev (Q8), and the update, the stopping
rule and θ at t_ref are float32, as reference.imu has them.  The centred scheme warps
the whole frame and takes its gradients from the warped frame rounded to grey levels,
plus curr.

The module is over 300 lines because it is the specification of firmware/core/imu.c,
imu_rows.c and imu_estimate.c, operation for operation (their float32 products
included: fma_f32, rotate_f32), and tests/test_firmware_kernel.py holds the C to it bit
for bit.
"""

from __future__ import annotations

import math

import numpy as np

from hil import limits as L
from hil.kernel_warp import Q8, Q16, SCALE_LIMITS, STOP_SHIFT_PX, bspline_taps_q, inside_q16, smooth_q8

F32 = np.float32
MAX_TURN_RAD = L.MAX_TURN_RAD
"""The largest |ω| dt the kernel accepts: 29° between frames, 12 rad/s at 25 FPS."""
MAX_ROTATION_SHIFT_PX = L.MAX_ROTATION_SHIFT_PX
"""The largest rotational shift the single pass removes: its Q16.16 and Q8 budgets."""
W_ONE_Q14 = 1 << 14


def as_f32(values) -> np.ndarray:
    """Three values as a float32 vector."""
    return np.asarray(values, dtype=np.float32).reshape(3)


def fma_f32(a, b, c) -> np.float32:
    """a · b + c for float32 a, b, c with one rounding to float32, as C's fmaf (and
    firmware/core/exact_f32.c).  The product is exact in float64 and the sum's error is
    exact by Knuth's two-sum, so rounding the float64 sum to float32 is right except at a
    float32 midpoint, where the error's sign decides."""
    a, b, c = float(a), float(b), float(c)
    product = a * b
    total = product + c
    with np.errstate(over="ignore"):  # beyond float32's range: inf, as in C
        rounded = F32(total)
    if not math.isfinite(total):
        return rounded
    back = total - product
    error = (product - (total - back)) + (c - back)
    if error != 0.0 and float(rounded) != total:
        up, down = (np.nextafter(rounded, F32(math.inf)), rounded) if float(rounded) < total else \
            (rounded, np.nextafter(rounded, F32(-math.inf)))
        if total == (float(up) + float(down)) / 2.0:  # a midpoint: the exact value lies beyond it
            rounded = up if error > 0 else down
    return rounded


def rotate_f32(r: np.ndarray, v: np.ndarray) -> np.ndarray:
    """R v in float32, each row's products summed as the C does (firmware/core/imu.c,
    tauhil_rotate_f32), not through ``@``, whose bits depend on the BLAS kernel a CPU
    selects."""
    r, v = r.astype(np.float32, copy=False), np.asarray(v, dtype=np.float32)
    return np.array([F32(0) + ((r[0, 0] * v[0] + r[0, 1] * v[1]) + r[0, 2] * v[2]),
                     F32(0) + ((r[1, 0] * v[0] + r[1, 1] * v[1]) + r[1, 2] * v[2]),
                     F32(0) + fma_f32(r[2, 2], v[2], fma_f32(r[2, 0], v[0], r[2, 1] * v[1]))], dtype=np.float32)


def rotation_f32(gyro: np.ndarray, dt: np.float32) -> np.ndarray:
    """exp([ω]× dt) in float32 by Rodrigues' formula, I + sin θ K + (1 - cos θ) K², with
    K² by fused multiply-adds in the C's order (firmware/core/imu.c), not ``@``."""
    r = gyro * dt
    angle = F32(math.sqrt(float(r[0] * r[0] + r[1] * r[1] + r[2] * r[2])))
    if angle == 0:
        return np.eye(3, dtype=np.float32)
    k = r / angle
    cross = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]], dtype=np.float32)
    squared = np.array([[fma_f32(cross[i, 2], cross[2, j], fma_f32(cross[i, 1], cross[1, j],
                                                                    fma_f32(cross[i, 0], cross[0, j], 0.0)))
                         for j in range(3)] for i in range(3)], dtype=np.float32)
    return (np.eye(3, dtype=np.float32) + F32(math.sin(angle)) * cross
            + F32(1.0 - math.cos(angle)) * squared).astype(np.float32)


class Imu:
    """One frame's IMU, checked and turned into the kernel's per-frame constants."""

    def __init__(self, kernel, gyro, normal, dt_s: float) -> None:
        config = kernel.config
        self.f = F32(config.f_px)
        self.dt = F32(dt_s)
        self.gyro = as_f32(gyro)
        n = as_f32(normal)
        length = F32(math.sqrt(float(n[0] * n[0] + n[1] * n[1] + n[2] * n[2])))
        self.normal = n / length if length > 0 else n
        self.ok = bool(np.isfinite(self.gyro).all() and np.isfinite(self.normal).all() and self.normal[2] > 0)
        if not self.ok:
            return
        x2_max, y2_max = config.width - 1, config.height - 1
        corners = [weight_q14(self.normal, self.f, np.int64(sx * x2_max), np.int64(sy * y2_max))
                   for sx in (-1, 1) for sy in (-1, 1)]
        turn = float(np.linalg.norm(self.gyro.astype(np.float64))) * float(self.dt)
        self.ok = all(0 < c < 2 * W_ONE_Q14 for c in corners) and turn <= MAX_TURN_RAD
        self.rotation = rotation_f32(self.gyro, self.dt)
        self.shift_constants(x2_max / 2, y2_max / 2)

    def shift_constants(self, x_max: float, y_max: float) -> None:
        """A, B, C, Dx, Dy of the module docstring, and the bound on the shift."""
        wx, wy, wz = (self.gyro * self.dt).tolist()
        f = float(self.f)
        self.a_q16, self.b_q16 = round(2 ** 16 * f * wx), round(2 ** 16 * f * wy)
        self.c_q16 = round(2 ** 16 * wz / 2)
        self.dx_q32, self.dy_q32 = round(2 ** 32 * wx / (4 * f)), round(2 ** 32 * wy / (4 * f))
        bound = (f * max(abs(wx), abs(wy)) + (abs(wx) + abs(wy)) * (x_max * x_max + y_max * y_max + x_max * y_max) / f
                 + abs(wz) * max(x_max, y_max))
        self.ok = self.ok and bound <= MAX_ROTATION_SHIFT_PX

    def rotational_shift_q16(self, x2: np.ndarray, y2: np.ndarray):
        """(du, dv) Q16.16 [px] at doubled coordinates (int64)."""
        du = -self.b_q16 - ((self.dy_q32 * x2 * x2 - self.dx_q32 * x2 * y2) >> 16) + self.c_q16 * y2
        dv = self.a_q16 + ((self.dx_q32 * y2 * y2 - self.dy_q32 * x2 * y2) >> 16) - self.c_q16 * x2
        return du, dv

    def normal_at(self, t_ref: float) -> np.ndarray:
        """The normal at t_ref, turned back by the rotation still to come before curr."""
        if t_ref == 1.0:
            return self.normal
        return rotate_f32(rotation_f32(self.gyro, self.dt * F32(1.0 - t_ref)), self.normal)


def weight_q14(normal: np.ndarray, f: np.float32, x2, y2):
    """w at doubled coordinates, Q2.14 (int64), from P and Q (module docstring)."""
    p = normal[0] / (F32(2) * normal[2] * f)
    q = normal[1] / (F32(2) * normal[2] * f)
    p_q30, q_q30 = int(np.round(p * F32(2 ** 30))), int(np.round(q * F32(2 ** 30)))
    return W_ONE_Q14 + ((p_q30 * x2 + q_q30 * y2 + (1 << 15)) >> 16)


def weighted_terms(kernel, gx: np.ndarray, gy: np.ndarray, imu: Imu, normal: np.ndarray):
    """(gxw, gyw, G2w) int64 at the samples, weighed for the plane of ``normal``."""
    x2, y2 = kernel.x2.astype(np.int64), kernel.y2.astype(np.int64)
    w = weight_q14(normal, imu.f, x2, y2)
    gxw = (gx.astype(np.int64) * w + (1 << 13)) >> 14
    gyw = (gy.astype(np.int64) * w + (1 << 13)) >> 14
    return gxw, gyw, x2 * gxw + y2 * gyw


def sums_int64(terms, d_q8: np.ndarray, mask=None) -> np.ndarray:
    """The nine int64 sums of a'' = (u, v, w) with dI (SUM_NAMES order); masked samples count zero."""
    u, v, w = (np.broadcast_to(t, d_q8.shape).astype(np.int64) for t in terms)
    if mask is not None:
        u, v, w = u * mask, v * mask, w * mask
    u, v, w, d = u.reshape(-1), v.reshape(-1), w.reshape(-1), d_q8.astype(np.int64).reshape(-1)
    return np.array([u @ u, u @ v, u @ w, v @ v, v @ w, w @ w, u @ d, v @ d, w @ d], dtype=np.int64)


def derotated_d_q8(kernel, gx, gy, d_grey: np.ndarray, imu: Imu) -> np.ndarray:
    """dI with the rotational shift removed, Q8 grey levels (module docstring)."""
    du, dv = imu.rotational_shift_q16(kernel.x2.astype(np.int64), kernel.y2.astype(np.int64))
    k = 12 if kernel.config.scheme == "centered" else 11
    shift = (gx.astype(np.int64) * du + gy.astype(np.int64) * dv + (1 << (k - 1))) >> k
    return (d_grey.astype(np.int64) << 8) + shift


HOMOGRAPHY_LINEAR_LIMIT = 1 << L.HOMOGRAPHY_LINEAR_BITS
"""|a coefficient of X2 or Y2| in a pass's fixed-point homography: with |X2|, |Y2| < 2^10
the per-pixel sums stay inside int64."""
HOMOGRAPHY_CONSTANT_LIMIT = 1 << L.HOMOGRAPHY_CONSTANT_BITS
"""|the constant term| of each of the homography's three rows."""
DEN_MIN_Q40 = 1 << L.DEN_MIN_Q40_BITS
"""The smallest P0z (Q40, 2^-8) whose source counts: below it the point lies behind the
camera or so far out that no frame holds its source."""


def homography_q(imu: Imu, v: np.ndarray):
    """The pass's homography in fixed point, or None when a coefficient leaves its limit.

    P0 = G P1 with G = R (I + dt v mᵀ), m = n / n_z (module docstring), G in float32.  At
    doubled coordinates (X2, Y2) of curr, with f P0 in pixels:

        den = G20 X2/(2f) + G21 Y2/(2f) + G22                  [Q40],
        col = G00 X2/2 + G01 Y2/2 + f G02,  row likewise       [Q32 px],

    each coefficient rounded (half to even) from its float64 value.  Returns
    ((den coefficients), (col coefficients), (row coefficients)), int."""
    n, r, f = imu.normal, imu.rotation, imu.f
    m = (n[0] / n[2], n[1] / n[2], F32(1))
    ru = rotate_f32(r, imu.dt * v)
    g = [[float(r[i, j] + ru[i] * m[j]) for j in range(3)] for i in range(3)]
    if not all(math.isfinite(x) for row in g for x in row):
        return None
    f = float(f)
    den = (round(2 ** 39 * g[2][0] / f), round(2 ** 39 * g[2][1] / f), round(2 ** 40 * g[2][2]))
    col = (round(2 ** 31 * g[0][0]), round(2 ** 31 * g[0][1]), round(2 ** 32 * f * g[0][2]))
    row = (round(2 ** 31 * g[1][0]), round(2 ** 31 * g[1][1]), round(2 ** 32 * f * g[1][2]))
    for c in (den, col, row):
        if max(abs(c[0]), abs(c[1])) >= HOMOGRAPHY_LINEAR_LIMIT or abs(c[2]) >= HOMOGRAPHY_CONSTANT_LIMIT:
            return None
    return den, col, row


def leading_zeros(x: np.ndarray) -> np.ndarray:
    """The leading zero bits of each uint64 of x in [2^32, 2^63): those of its high 32-bit
    word (C's __builtin_clz of it), from the binary exponent of that word as a float64,
    which holds it exactly."""
    high = (x.astype(np.uint64) >> np.uint64(32)).astype(np.float64)
    return 32 - np.frexp(high)[1].astype(np.int64)


def reciprocal_q(den: np.ndarray):
    """(y, k) with y ≈ 2^63 / m (uint64 < 2^32) and k = 71 - s, where s is den's leading
    zeros and m = (den << s) >> 32 in [2^31, 2^32) its top 32 bits, for den in
    [2^32, 2^63): a seed of 16 bits by one 32-bit division, r0 = (2^32 - 1) // (m >> 16),
    y0 = r0 << 15 within 2^-15 of 2^63/m, then one Newton step,
    y = y0 + ((y0 >> 8) · (e >> 17)) >> 38 with e = 2^63 - m y0 (|e| <= 2^48): within
    2^-28 of 2^63/m, and at or below it."""
    den = den.astype(np.uint64)
    s = leading_zeros(den)
    m = (den << s.astype(np.uint64)) >> np.uint64(32)
    # (2^32 - 1) // h for h = m >> 16 in [2^15, 2^16), by float64 division: the quotient is
    # at least 1/h from the next integer, far beyond float64's rounding, so its floor is exact.
    h = (m >> np.uint64(16)).astype(np.float64)
    y0 = np.floor(float(0xFFFFFFFF) / h).astype(np.uint64) << np.uint64(15)
    e = (np.uint64(1 << 63) - m * y0).view(np.int64)
    y = y0.view(np.int64) + (((y0 >> np.uint64(8)).view(np.int64) * (e >> 17)) >> 38)
    return np.minimum(y, (1 << 32) - 1).astype(np.uint64), 71 - s


def offset_q16(coefficients, x2: np.ndarray, y2: np.ndarray, y: np.ndarray, k: np.ndarray) -> np.ndarray:
    """num / den in Q16.16 px, num = c0 X2 + c1 Y2 + c2 (Q32 px), from den's reciprocal
    (reciprocal_q): |num| y / 2^k rounded half away from zero, the 96-bit product taken as
    hi y + (lo y >> 32) over the 32-bit halves of |num|, clipped to 2^30 (2^14 px)."""
    num = coefficients[0] * x2 + coefficients[1] * y2 + coefficients[2]
    size = np.abs(num).astype(np.uint64)
    top = (size >> np.uint64(32)) * y + (((size & np.uint64(0xFFFFFFFF)) * y) >> np.uint64(32))
    k = k.astype(np.uint64)
    t = (top + (np.uint64(1) << (k - np.uint64(33)))) >> (k - np.uint64(32))
    t = np.minimum(t, np.uint64(1 << 30)).astype(np.int64)
    return np.where(num < 0, -t, t)


def source_q16(homography, rows: np.ndarray, cols: np.ndarray, width: int, height: int):
    """Q16.16 source coordinates in prev (rows, cols) of pixels (rows, cols) of curr, from
    a pass's homography (homography_q), in integers.  Returns (source rows, source cols,
    in front) where ``in front`` is False where den < DEN_MIN_Q40."""
    den_c, col_c, row_c = homography
    x2 = 2 * cols.astype(np.int64) - (width - 1)
    y2 = 2 * rows.astype(np.int64) - (height - 1)
    den = den_c[0] * x2 + den_c[1] * y2 + den_c[2]
    front = den >= DEN_MIN_Q40
    y, k = reciprocal_q(np.where(front, den, 1 << 40))
    src_col = ((width - 1) << 15) + offset_q16(col_c, x2, y2, y, k)
    src_row = ((height - 1) << 15) + offset_q16(row_c, x2, y2, y, k)
    return src_row, src_col, front


def warp_points_q8(frame: np.ndarray, src_row_q16: np.ndarray, src_col_q16: np.ndarray) -> np.ndarray:
    """The fixed-point quintic warp at arbitrary source points: Q8.8 (int64), the shape of the points."""
    height, width = frame.shape
    shape = src_row_q16.shape
    row_taps, row_w, _ = bspline_taps_q(src_row_q16.reshape(-1), height)
    col_taps, col_w, _ = bspline_taps_q(src_col_q16.reshape(-1), width)
    flat = frame.astype(np.int64).reshape(-1)
    acc = np.zeros(row_taps.shape[1], dtype=np.int64)
    for i in range(row_taps.shape[0]):
        base = row_taps[i] * width
        along = np.zeros_like(acc)
        for j in range(col_taps.shape[0]):
            along += col_w[j] * flat[base + col_taps[j]]  # Q12, <= 1,044,480
        acc += row_w[i] * along  # Q24, <= 4,278,190,080
    return ((acc + (1 << 15)) >> 16).reshape(shape)


def largest_move_px(kernel, delta_theta: np.ndarray, imu: Imu) -> np.float32:
    """How far the residual δθ moves the corner pixels along one axis [px], float32."""
    config, f, dt, n = kernel.config, imu.f, imu.dt, imu.normal
    moved = F32(0)
    for x in (F32(-(config.width - 1) / 2), F32((config.width - 1) / 2)):
        for y in (F32(-(config.height - 1) / 2), F32((config.height - 1) / 2)):
            w = F32(1) + (n[0] * x + n[1] * y) / (n[2] * f)
            dx = abs(dt * w * (f * delta_theta[0] + x * delta_theta[2]))
            dy = abs(dt * w * (f * delta_theta[1] + y * delta_theta[2]))
            moved = max(moved, F32(dx), F32(dy))
    return moved


def theta_at(v: np.ndarray, imu: Imu, t_ref: float) -> np.ndarray:
    """θ at t_ref from v at curr (reference.imu.theta_at), float32."""
    n = imu.normal
    if t_ref != 1.0:
        back = imu.dt * F32(1.0 - t_ref)
        n_ref = imu.normal_at(t_ref)
        turned = rotate_f32(rotation_f32(imu.gyro, back), v)
        v = (turned * (n_ref[2] / (n[2] + (n[0] * v[0] + n[1] * v[1] + n[2] * v[2]) * back))).astype(np.float32)
    return np.array([-v[0], -v[1], v[2]], dtype=np.float32) + F32(0)


def updated(v: np.ndarray, residual: np.ndarray, imu: Imu) -> np.ndarray:
    """v + δu + (dt/n_z) v (n·δu), float32 (reference.imu)."""
    du = np.array([-residual[0], -residual[1], residual[2]], dtype=np.float32)
    n = imu.normal
    along = n[0] * du[0] + n[1] * du[1] + n[2] * du[2]
    return (v + du + (imu.dt / n[2]) * v * along).astype(np.float32)


def estimate(kernel, prev, curr, dt_s: float, imu: Imu) -> tuple[np.ndarray, bool, int]:
    """The de-rotated, tilted-plane estimate: the single pass, or a pass on prev warped by
    the rotation alone and then the refinement passes.  Returns (θ, valid, passes)."""
    nothing = np.full(3, np.nan, dtype=np.float32)
    if not imu.ok:
        return nothing, False, 0
    centered = kernel.config.scheme == "centered"
    t_ref = 0.5 if centered else 1.0
    gradients = kernel.sobel(prev.astype(np.int16) + curr if centered else curr)
    at = (kernel.rows, kernel.cols)
    if not kernel.config.refine:
        d_q8 = derotated_d_q8(kernel, *gradients, curr[at].astype(np.int16) - prev[at], imu)
        terms = weighted_terms(kernel, *gradients, imu, imu.normal_at(t_ref))
        theta, valid = kernel.solve(sums_int64(terms, d_q8), dt_s, float(Q8))
        return theta, bool(valid), 0
    smooth, rows_own, cols_own = smooth_q8(curr)
    curr_smooth_q8 = smooth[at].astype(np.int64)
    own = rows_own[kernel.rows][:, None] & cols_own[kernel.cols][None, :]
    v, passes = np.zeros(3, dtype=np.float32), 0
    while True:
        residual, valid = homography_pass(kernel, prev, curr, imu, v, gradients, curr_smooth_q8, own)
        if not valid:
            return nothing, False, passes
        v = updated(v, residual, imu)
        if not (np.isfinite(v).all() and SCALE_LIMITS[0] < F32(1) + v[2] * imu.dt < SCALE_LIMITS[1]):
            return nothing, False, passes
        if passes == kernel.config.refine or (passes and largest_move_px(kernel, residual, imu) <= STOP_SHIFT_PX):
            return theta_at(v, imu, t_ref), True, passes
        passes += 1


def homography_pass(kernel, prev, curr, imu: Imu, v, gradients, curr_smooth_q8, own):
    """One pass on prev warped by the homography of v: (residual θ, valid).  A sample counts
    when it and the sources of its 3x3 neighbourhood lie in [2, size-3] on both axes."""
    config = kernel.config
    homography = homography_q(imu, v)
    if homography is None:
        return np.full(3, np.nan, dtype=np.float32), False
    rows_all, cols_all = np.indices((config.height, config.width))
    src_rows, src_cols, front = source_q16(homography, rows_all, cols_all, config.width, config.height)
    inside = front & inside_q16(src_rows, config.height) & inside_q16(src_cols, config.width)
    ok = own.copy()
    for dr in (-1, 0, 1):
        for dc in (-1, 0, 1):
            ok &= inside[moved(kernel.rows, dr), moved(kernel.cols, dc)]
    if config.scheme == "centered":  # gradients from the warped frame rounded to grey levels, plus curr
        warped_q8 = warp_points_q8(prev, src_rows, src_cols)
        gradients = kernel.sobel(((warped_q8 + Q8 // 2) >> 8).astype(np.int16) + curr)
        at_samples = warped_q8[kernel.rows, kernel.cols]
    else:
        at_samples = warp_points_q8(prev, src_rows[kernel.rows, kernel.cols], src_cols[kernel.rows, kernel.cols])
    terms = weighted_terms(kernel, *gradients, imu, imu.normal)
    return kernel.solve(sums_int64(terms, curr_smooth_q8 - at_samples, ok), float(imu.dt), float(Q8))


def moved(axis: slice, offset: int) -> slice:
    """A lattice slice moved by ``offset`` pixels."""
    return slice(axis.start + offset, axis.stop + offset, axis.step)
