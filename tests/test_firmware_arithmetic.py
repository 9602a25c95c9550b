"""The firmware core's arithmetic, one piece at a time, against NumPy's and Python's.

tests/test_firmware_kernel.py holds whole estimates to hil/kernel.py; these hold each
operation the C performs without a counterpart in C's own arithmetic: the float32
elimination, the warp's Q16.16 coordinates and quintic weights, the frame interval's
float64 products, the float64 operations of hil/kernel_imu.py (emulated in integers),
the square root, fused multiply-add, sine and 1 - cosine of float32 values, and the
rotation and its float32 matrix-vector product (hil/kernel_imu.py's, not NumPy's @, whose
roundings follow the BLAS kernel a CPU selects).
"""

from __future__ import annotations

import ctypes
import math
from fractions import Fraction

import numpy as np
from hypothesis import example, given, strategies as st
from hypothesis.extra import numpy as hnp

from hil import limits, kernel_imu
from hil.kernel import eliminate_f32
from hil.kernel_warp import Q12, bspline_taps_q, bspline_weights_q12, source_q16
from hil.native_kernel import library
from tests.hil_fixtures import F_PX

F32 = np.float32
F32_MAX = float(np.finfo(np.float32).max)
OVERFLOW_F32 = Fraction(2**128 - 2**103)  # float32's largest finite value plus half its ulp: rounds to inf
PIVOT_F32 = np.float32(limits.PIVOT_MIN)
finite_f32 = st.floats(-2.0**100, 2.0**100, width=32)
any_f32 = st.floats(width=32, allow_nan=True, allow_infinity=True)
angles_rad = st.floats(0.0, 1.0, width=32, exclude_max=True)  # the rotation's angles: |ω| dt <= 0.5 rad
normal_f64 = st.floats(1e-150, 1e150)  # float64 operands whose results stay normal


def c_function(name, restype, argtypes):
    function = getattr(library(), name)
    function.restype, function.argtypes = restype, argtypes
    return function


def bits(value) -> bytes:
    return np.float32(value).tobytes()


def rounded_f32(exact: Fraction) -> np.float32:
    """The float32 nearest an exact value, ties to even (normal and subnormal range)."""
    with np.errstate(over="ignore"):
        guess = np.float32(float(exact))  # within one float32 step: float() rounds once to float64
    if not np.isfinite(guess):
        guess = np.float32(math.copysign(F32_MAX, exact))
    neighbours = (np.nextafter(guess, F32(-np.inf)), guess, np.nextafter(guess, F32(np.inf)))
    return min(neighbours, key=lambda y: (abs(Fraction(float(y)) - exact), int(np.float32(y).view(np.uint32)) & 1))


# -- the solve and the warp ----------------------------------------------------------------


@given(hnp.arrays(np.float32, (3, 3), elements=st.one_of(finite_f32, any_f32, st.just(np.float32(0)))),
       hnp.arrays(np.float32, 3, elements=finite_f32))
@example(np.eye(3, dtype=np.float32), np.zeros(3, np.float32))  # -0 must come back as +0
@example(np.diag([1.0, 1.0, 1e-9]).astype(np.float32), np.ones(3, np.float32))  # below the pivot threshold
@example(np.array([[1, 2, 3], [1, 2, 3], [2, 1, 0]], np.float32), np.ones(3, np.float32))  # ties and singular
@example(np.diag([1.0, 1.0, PIVOT_F32]).astype(np.float32), np.ones(3, np.float32))  # at the threshold: singular
@example(np.diag([1.0, 1.0, np.nextafter(PIVOT_F32, np.float32(1))]).astype(np.float32), np.ones(3, np.float32))
def test_elimination_is_bit_identical(matrix, rhs):
    eliminate = c_function("tauhil_eliminate_f32", ctypes.c_int, [ctypes.c_void_p] * 3)
    a, b, x = matrix.copy(), rhs.copy(), np.zeros(3, np.float32)
    ok = eliminate(a.ctypes.data, b.ctypes.data, x.ctypes.data)
    with np.errstate(all="ignore"):  # overflow to inf is part of what is compared
        expected, expected_ok = eliminate_f32([list(row) for row in matrix], list(rhs))
    assert bool(ok) == expected_ok
    assert x.tobytes() == np.asarray(expected, np.float32).tobytes()


@given(st.integers(3, limits.MAX_SIDE_PX), st.floats(0.25, 4.0, width=32, exclude_min=True, exclude_max=True),
       st.one_of(st.floats(-400, 400, width=32), any_f32))
@example(160, np.float32(1.0), np.float32(0.5))  # ties of the rounding: coordinates x.5 / 65536
@example(160, np.float32(1.0), np.float32(1e30))  # beyond int64: NumPy's cast gives INT64_MIN
@example(160, np.float32(1.0), np.float32(40000.0))  # beyond int32: the low 32 bits wrap
def test_source_coordinates_are_bit_identical(size, scale, shift):
    source = c_function("tauhil_source_q16", ctypes.c_int32, [ctypes.c_int, ctypes.c_int, ctypes.c_float,
                                                               ctypes.c_float])
    with np.errstate(invalid="ignore", over="ignore"):
        expected = source_q16(size, np.float32(scale), np.float32(shift))
    assert [source(i, size, scale, shift) for i in range(size)] == expected.tolist()


def test_quintic_weights_equal_the_specification_at_every_fraction():
    weights = c_function("tauhil_bspline_weights_q12", None, [ctypes.c_uint32, ctypes.c_void_p])
    expected = bspline_weights_q12(np.arange(Q12 + 1)).T
    out = np.zeros(limits.WARP_TAP_REACH * 2 + 2, np.uint16)
    for u in range(Q12 + 1):
        weights(u, out.ctypes.data)
        assert out.tolist() == expected[u].tolist(), f"u = {u}"


@given(st.integers(limits.MIN_SIDE_PX, limits.MAX_SIDE_PX),
       st.one_of(st.integers(-2**30, 2**30), st.integers(-2**16, 400 * 2**16), st.just(-2**31)))
@example(3, 2 * 2**16)  # an axis too short for any sample: every tap clamped
@example(160, 157 * 2**16)  # the last inside coordinate: u = 4096 at the clamped floor
def test_coordinate_taps_equal_the_specification(size, coord_q16):
    taps = c_function("tauhil_coordinate_taps", ctypes.c_int, [ctypes.c_int32, ctypes.c_int, ctypes.c_void_p])
    inside = c_function("tauhil_py_inside_q16", ctypes.c_int, [ctypes.c_int32, ctypes.c_int])
    # The C's INT32_MIN stands for NumPy's INT64_MIN: the coordinate of a NaN source.
    spec_coord = np.array([-2**63 if coord_q16 == -2**31 else coord_q16], dtype=np.int64)
    expected_taps, expected_weights, expected_inside = bspline_taps_q(spec_coord, size)
    weights = np.zeros(6, np.uint16)
    first = taps(coord_q16, size, weights.ctypes.data)
    assert np.clip(first + np.arange(6), 0, size - 1).tolist() == expected_taps[:, 0].tolist()
    assert weights.tolist() == expected_weights[:, 0].tolist()
    assert bool(inside(coord_q16, size)) == bool(expected_inside[0])


class Interval(ctypes.Structure):
    _fields_ = [(name, ctypes.c_float) for name in ("dt_s", "f_dt_px", "half_f_dt_px", "grey_scale", "q8_scale",
                                                    "q8_scale_f32")]


@given(st.one_of(st.integers(1, 200_000), st.integers(1, 2**64 - 1)),
       st.floats(min_value=float(np.finfo(np.float32).smallest_subnormal), max_value=F32_MAX, width=32))
@example(10_000, np.float32(F_PX))
@example(2**53 + 1, np.float32(1.0))  # the µs count itself rounds to float64
@example(1, np.float32(1e-45))  # a float32 subnormal product
@example(2**64 - 1, F32_MAX)  # float32 overflow to +inf
def test_interval_constants_round_as_float64_does(dt_us, f_px):
    interval = c_function("tauhil_interval_from_us", Interval, [ctypes.c_uint64, ctypes.c_float])(dt_us, f_px)
    dt_s, f_px = dt_us * 1e-6, float(f_px)
    with np.errstate(over="ignore"):
        expected = [np.float32(dt_s), np.float32(f_px * dt_s), np.float32(f_px * dt_s * 0.5),
                    np.float32(255.0 * dt_s), np.float32(255.0 * dt_s * 256.0),
                    np.float32(255.0 * float(np.float32(dt_s)) * 256.0)]  # hil.kernel_imu's homography solve
    got = [np.float32(getattr(interval, name)) for name, _ in Interval._fields_]
    assert [g.tobytes() for g in got] == [e.tobytes() for e in expected], f"C {got} vs {expected}"


# -- float64 in integers ---------------------------------------------------------------------


class F64(ctypes.Structure):
    _fields_ = [("m", ctypes.c_uint64), ("e", ctypes.c_int)]


def to_wide(x: float) -> F64:
    mantissa, exponent = math.frexp(x)
    return F64(int(mantissa * 2**53), exponent - 53) if x else F64(0, 0)


def from_wide(w: F64) -> float:
    return math.ldexp(w.m, w.e) if w.m else 0.0


@given(normal_f64, normal_f64)
@example(1.0, 2.0**-60)  # far below the rounding position: a sticky bit only
@example(1.0, 2.0**-53)  # exactly half an ulp: ties to even
@example(2.0, 3.0)  # a quotient that is not exact
def test_float64_operations_round_as_ieee_does(a, b):
    operations = {"add": (a + b), "mul": (a * b), "div": (a / b)}
    for name, expected in operations.items():
        got = c_function(f"tauhil_f64_{name}", F64, [F64, F64])(to_wide(a), to_wide(b))
        assert from_wide(got) == expected, f"{name}({a!r}, {b!r})"
    assert from_wide(c_function("tauhil_f64_sqrt", F64, [F64])(to_wide(a))) == math.sqrt(a)
    to_f32 = c_function("tauhil_f64_to_f32", ctypes.c_float, [F64])
    with np.errstate(over="ignore"):
        assert bits(to_f32(to_wide(a))) == bits(np.float32(a))
    fits = ctypes.c_int()
    rounded = c_function("tauhil_f64_round", ctypes.c_int64, [F64, ctypes.c_int, ctypes.c_void_p])
    if a < 2.0**62:
        assert rounded(to_wide(a), 1, ctypes.byref(fits)) == -round(a) and fits.value


# -- float32 in integers ---------------------------------------------------------------------


@given(any_f32)
@example(np.float32(1e-45))  # the smallest subnormal
@example(np.float32(2.0))  # an inexact root
def test_square_root_is_correctly_rounded(x):
    got = c_function("tauhil_sqrt_f32", ctypes.c_float, [ctypes.c_float])(x)
    with np.errstate(invalid="ignore"):
        expected = np.float32(math.sqrt(float(x))) if x >= 0 and math.isfinite(x) else np.sqrt(np.float32(x))
    if np.isnan(expected):
        assert np.isnan(got)
    else:
        assert bits(got) == bits(expected)


@given(finite_f32, finite_f32, st.one_of(finite_f32, st.just(np.float32(-0.0))))
@example(np.float32(0.2684171), np.float32(358.67194), np.float32(13.224575))  # exponent fields OR to 0xFF
@example(np.float32(1.0), np.float32(-1.0), np.float32(1.0))  # exact cancellation: +0
@example(np.float32(1e-30), np.float32(1e-20), np.float32(0.0))  # a subnormal product
def test_fused_multiply_add_rounds_once(a, b, c):
    got = c_function("tauhil_fma_f32", ctypes.c_float, [ctypes.c_float] * 3)(a, b, c)
    exact = Fraction(float(a)) * Fraction(float(b)) + Fraction(float(c))
    if exact == 0:
        product_negative = math.copysign(1.0, float(a)) * math.copysign(1.0, float(b)) < 0
        expected = np.float32(-0.0) if product_negative and math.copysign(1.0, float(c)) < 0 else np.float32(0.0)
    elif abs(exact) >= OVERFLOW_F32:
        expected = np.float32(math.copysign(math.inf, exact))
    else:
        expected = rounded_f32(exact)
    assert bits(got) == bits(expected), f"fma({a!r}, {b!r}, {c!r})"


@given(finite_f32, finite_f32, st.one_of(finite_f32, st.just(np.float32(-0.0))))
@example(np.float32(1.0), np.float32(2.0**-25), np.float32(1.0))  # a float64 sum at a float32 midpoint, error 0
@example(np.float32(1.0 + 2.0**-23), np.float32(2.0**-24), np.float32(1.0))  # above the midpoint: rounds up
@example(np.float32(1.0), np.float32(-1.0), np.float32(1.0))  # exact cancellation: +0
def test_the_specifications_fused_multiply_add_is_the_firmwares(a, b, c):
    # hil.kernel_imu computes the 3x3 products with it, as firmware/core/imu.c does, so
    # that its bits do not depend on the BLAS kernel the CPU selects for NumPy's @.
    from hil.kernel_imu import fma_f32

    got = fma_f32(a, b, c)
    firmware = c_function("tauhil_fma_f32", ctypes.c_float, [ctypes.c_float] * 3)(a, b, c)
    assert bits(got) == bits(np.float32(firmware)), f"fma({a!r}, {b!r}, {c!r})"


@given(angles_rad)
@example(np.float32(2.0**-30))  # the smallest angle the series is summed for
@example(np.float32(2.0**-27))  # the smallest angle whose 1 - cos is not 0
@example(np.float32(0.5))
def test_sine_and_versine_are_float64_then_float32(x):
    assert bits(c_function("tauhil_sin_f32", ctypes.c_float, [ctypes.c_float])(x)) == bits(math.sin(float(x)))
    versine = c_function("tauhil_one_minus_cos_f32", ctypes.c_float, [ctypes.c_float])(x)
    assert bits(versine) == bits(1.0 - math.cos(float(x)))


@given(finite_f32, st.booleans())
def test_rounding_to_an_integer_is_numpys(x, scaled):
    x = np.float32(x * np.float32(2**30)) if scaled and abs(x) < 2**30 else np.float32(x)
    fits = ctypes.c_int()
    got = c_function("tauhil_round_f32", ctypes.c_int64, [ctypes.c_float, ctypes.c_void_p])(x, ctypes.byref(fits))
    if abs(float(x)) < 2.0**63:
        assert fits.value and got == int(np.round(x))
    else:
        assert not fits.value


# -- the rotation and NumPy's 3x3 products ------------------------------------------------------


gyro_rad_s = hnp.arrays(np.float32, 3, elements=st.floats(-9.0, 9.0, width=32))
frame_intervals_s = st.floats(2.0**-10, 2.0**-5, width=32)  # about 1,000 to 32 FPS: |ω| dt up to 0.5 rad


@given(gyro_rad_s, frame_intervals_s)
@example(np.float32([1.0, 0.0, 0.0]), np.float32(0.01))  # an axis: zeros and negative zeros in [k]x
@example(np.float32([0.0, 0.0, 0.0]), np.float32(0.01))  # no rotation: the identity
def test_rotation_equals_the_specifications(gyro, dt_s):
    rotation = c_function("tauhil_rotation_f32", None, [ctypes.c_void_p, ctypes.c_float, ctypes.c_void_p])
    out = np.zeros((3, 3), np.float32)
    rotation(gyro.ctypes.data, dt_s, out.ctypes.data)
    assert out.tobytes() == kernel_imu.rotation_f32(gyro, np.float32(dt_s)).tobytes()


moderate_f32 = st.one_of(st.floats(-2.0**40, 2.0**40, width=32), st.sampled_from([F32(0), F32(-0.0)]))
"""Entries whose products and sums stay finite (the bound below allows for their underflow)."""
ROTATE_ROUNDINGS = 3  # a row is a length-3 inner product: a term meets at most its multiply and two adds


@given(hnp.arrays(np.float32, (3, 3), elements=moderate_f32), hnp.arrays(np.float32, 3, elements=moderate_f32))
@example(np.full((3, 3), 409139.0, np.float32), np.full(3, 2.2751564e7, np.float32))  # NumPy's @ rounds row 2 otherwise
def test_matrix_vector_products_are_the_python_devices_and_near_exact(matrix, vector):
    """The firmware's R v has the Python device's bits (hil.kernel_imu.rotate_f32, in the
    order firmware/core/imu.c documents; NumPy's @ rounds as its BLAS kernel does), and each
    entry lies within the rounding bound of the exact product: |error| <= γ Σ_j |r_ij v_j|,
    γ = n u / (1 - n u), u = 2^-24, n = 3 roundings a row (Higham, Accuracy and Stability of
    Numerical Algorithms, 2nd ed., SIAM 2002, §3.1), plus half the smallest subnormal a rounding."""
    rotate = c_function("tauhil_rotate_f32", None, [ctypes.c_void_p] * 3)
    out = np.zeros(3, np.float32)
    rotate(np.ascontiguousarray(matrix).ctypes.data, vector.ctypes.data, out.ctypes.data)
    assert out.tobytes() == kernel_imu.rotate_f32(matrix, vector).tobytes()
    u = Fraction(1, 2**24)
    gamma = ROTATE_ROUNDINGS * u / (1 - ROTATE_ROUNDINGS * u)
    tiny = ROTATE_ROUNDINGS * Fraction(float(np.finfo(np.float32).smallest_subnormal)) / 2
    for i in range(3):
        terms = [Fraction(float(matrix[i, j])) * Fraction(float(vector[j])) for j in range(3)]
        assert abs(Fraction(float(out[i])) - sum(terms)) <= gamma * sum(abs(t) for t in terms) + tiny
