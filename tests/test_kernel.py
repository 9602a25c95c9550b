"""The device kernel: exact integer sums, documented bounds, and agreement with the reference."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import given, strategies as st

from golden.cases import load_cases
from golden.commands import GOLDEN_DIR
from golden.compare import DEVICE_IMU_RTOL, DEVICE_REFINE_RTOL, DEVICE_SINGLE_PASS_RTOL
from hil.kernel import MAX_SIDE_PX, Kernel, KernelConfig, gauss_solve_f32, lattice
from hil.kernel_warp import Q12, bspline_weights_q12
from reference import Camera, ConstantVelocity, Scene, SinePattern, estimate
from tests.strategies import frames as frame_pairs

INT16_MAX, INT32_MAX, INT64_MAX = 2**15 - 1, 2**31 - 1, 2**63 - 1


def exact_sums(kernel: Kernel, prev: np.ndarray, curr: np.ndarray) -> list[int]:
    """The nine sums in Python integers (no overflow possible), by the kernel's definitions."""
    both = prev.astype(object) + curr.astype(object) if kernel.config.scheme == "centered" else curr.astype(object)
    rows, cols = kernel.rows, kernel.cols

    def at(dr, dc):
        return both[rows.start + dr:rows.stop + dr:rows.step, cols.start + dc:cols.stop + dc:cols.step]

    gx = (at(-1, 1) + 2 * at(0, 1) + at(1, 1)) - (at(-1, -1) + 2 * at(0, -1) + at(1, -1))
    gy = (at(1, -1) + 2 * at(1, 0) + at(1, 1)) - (at(-1, -1) + 2 * at(-1, 0) + at(-1, 1))
    g2 = kernel.x2.astype(object) * gx + kernel.y2.astype(object) * gy
    d = curr.astype(object)[rows, cols] - prev.astype(object)[rows, cols]
    u, v, w = gx, gy, g2
    return [int((a * b).sum()) for a, b in ((u, u), (u, v), (u, w), (v, v), (v, w), (w, w), (u, d), (v, d), (w, d))], \
        max(abs(int(gx.max())), abs(int(gx.min())), abs(int(gy.max())), abs(int(gy.min()))), \
        max(abs(int(g2.max())), abs(int(g2.min())))


def adversarial(kind: str, size: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    r, c = np.indices((size, size))
    if kind == "checker2":  # 2-px squares of 0/255: |gx| at its maximum on every edge
        a = (((r // 2) + (c // 2)) % 2 * 255).astype(np.uint8)
        return a, 255 - a
    if kind == "ramp_corners":  # the largest gradients at the largest coordinates
        a = ((c % 4 < 2) * 255).astype(np.uint8)
        return a, np.roll(a, 1, axis=1)
    return rng.integers(0, 256, (size, size), dtype=np.uint8), rng.integers(0, 256, (size, size), dtype=np.uint8)


@pytest.mark.parametrize("kind", ["checker2", "ramp_corners", "noise"])
@pytest.mark.parametrize("scheme", ["thesis", "centered"])
def test_sums_are_exact_at_the_largest_frame(kind, scheme):
    prev, curr = adversarial(kind, MAX_SIDE_PX, seed=1)
    kernel = Kernel(KernelConfig(width=MAX_SIDE_PX, height=MAX_SIDE_PX, scheme=scheme))
    expected, max_gradient, max_g2 = exact_sums(kernel, prev, curr)
    assert kernel.sums(*kernel.sobel(prev.astype(np.int16) + curr if scheme == "centered" else curr),
                       curr[kernel.rows, kernel.cols].astype(np.int16) - prev[kernel.rows, kernel.cols]).tolist() \
        == expected
    # The documented bounds hold, and the types hold the values with room to spare.
    assert max_gradient <= (2040 if scheme == "centered" else 1020) <= INT16_MAX
    assert max_g2 <= 2 * 323 * 2040 <= INT32_MAX
    assert max(abs(v) for v in expected) <= 1_317_840 ** 2 * 322 ** 2 < INT64_MAX


@given(frame_pairs(min_side=3, max_side=40, dtype=np.uint8), st.integers(1, 9), st.sampled_from(["thesis", "centered"]))
def test_sums_match_exact_integers_on_any_frame(pair, stride, scheme):
    prev, curr = pair
    height, width = prev.shape
    kernel = Kernel(KernelConfig(width=width, height=height, stride=stride, scheme=scheme))
    result = kernel.estimate(prev, curr, 0.01)
    assert result.sums.tolist() == exact_sums(kernel, prev, curr)[0]


def test_lattice_is_the_references():
    for size in (3, 4, 160, 161, 324):
        for stride in (1, 2, 3, 4, 8, 16, 32):
            from reference.sampling import axis_samples

            axis = axis_samples(size, stride)
            assert list(range(size)[lattice(size, stride)]) == list(axis.indices)


@pytest.mark.parametrize("case", [c for c in load_cases(GOLDEN_DIR / "cases.toml")], ids=lambda c: c.name)
def test_kernel_reproduces_golden_sums_and_theta(case):
    data = GOLDEN_DIR / "data" / case.name
    frames = np.load(data / "frames.npy", allow_pickle=False)
    sums = np.load(data / "kernel_sums.npy", allow_pickle=False)
    theta = np.load(data / "theta.npy", allow_pickle=False)
    valid = np.load(data / "valid.npy", allow_pickle=False)
    kernel = Kernel(KernelConfig(f_px=Camera().f_px, stride=case.stride, scheme=case.scheme, refine=case.refine,
                                 derotate=case.imu, tilted_plane=case.imu))
    imu = [np.load(data / f"{name}.npy", allow_pickle=False) for name in ("gyro_rad_s", "normal")] if case.imu else None
    for k in range(len(frames) - 1):
        fields = (3, imu[0][k + 1], imu[1][k + 1]) if case.imu else (0, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
        result = kernel.estimate(frames[k], frames[k + 1], case.dt_s, *fields)
        assert np.array_equal(result.sums, sums[k]), f"pair {k}: sums differ"
        assert result.valid == valid[k]
        if not valid[k]:
            continue
        rtol = DEVICE_IMU_RTOL if case.imu else DEVICE_REFINE_RTOL if case.refine else DEVICE_SINGLE_PASS_RTOL
        assert np.max(np.abs(result.theta - theta[k])) <= rtol * np.max(np.abs(theta[k]))


def test_float32_solve_agrees_with_float64_and_flags_singular():
    rng = np.random.default_rng(3)
    m = rng.normal(size=(3, 3))
    matrix = (m @ m.T + np.eye(3)).astype(np.float32)
    rhs = rng.normal(size=3).astype(np.float32)
    x, ok = gauss_solve_f32(matrix, rhs)
    assert ok and np.allclose(x, np.linalg.solve(matrix.astype(float), rhs.astype(float)), rtol=1e-5)
    assert gauss_solve_f32(np.zeros((3, 3), np.float32), rhs)[1] is False
    assert gauss_solve_f32(np.diag([1.0, 1.0, 1e-9]).astype(np.float32), rhs)[1] is False


SLOW_APPROACHES = [  # (L [m], depth [m], velocity [m/s], fps): 0.2-0.8 px per frame at the image edge
    (0.15, 2.0, (0.0, 0.0, 0.5), 100), (0.15, 2.0, (0.0, 0.0, 0.5), 25), (0.3, 0.5, (0.5, 0.0, 1.0), 100),
    (0.25, 1.0, (1.0, -0.5, 3.0), 50)]


@pytest.mark.parametrize("scheme", ["thesis", "centered"])
@pytest.mark.parametrize("period_m, depth_m, velocity, fps", SLOW_APPROACHES)
def test_refined_kernel_stays_close_to_the_reference(scheme, period_m, depth_m, velocity, fps):
    # Noiseless 8-bit frames of slow approaches, where the fixed-point warp's rounding
    # weighs most: the device's refined θ must stay within the golden device tolerance.
    scene = Scene(pattern=SinePattern(period_m), noise_sigma=0.0)
    path = ConstantVelocity((0.0, 0.0, scene.ceiling_m - depth_m), velocity)
    rng = np.random.default_rng(0)  # unused: noiseless
    prev, curr = (scene.frame(path.position(t), rng) for t in (0.0, 1.0 / fps))
    ref = estimate(prev, curr, 1.0 / fps, scheme=scheme, refine=8)
    dev = Kernel(KernelConfig(scheme=scheme, refine=8)).estimate(prev, curr, 1.0 / fps)
    assert dev.valid and ref.valid
    assert dev.passes == ref.passes  # the same stopping rule, in float32
    assert np.max(np.abs(dev.theta - ref.theta)) <= DEVICE_REFINE_RTOL * np.max(np.abs(ref.theta))


def test_refined_kernel_on_identical_frames_sees_no_motion():
    # curr is smoothed by the same fixed-point warp as prev, at the identity: equal frames
    # must give a residual of exactly zero, so θ stays exactly the first pass's zero.
    from tests.hil_fixtures import thesis_frames

    frame = thesis_frames(1)[0]
    result = Kernel(KernelConfig(refine=3)).estimate(frame, frame, 0.01)
    assert result.valid and np.array_equal(result.theta, np.zeros(3, np.float32))


TURNING = [  # (fps, tilt [deg], azimuth [rad], body rate [rad/s], velocity [m/s]) of tilted, turning cameras
    (25, 20.0, 0.0, (0.0, 2.0, 0.0), (0.0, 0.0, 3.0)),  # the accuracy bar's tilt and rate
    (100, 20.0, 0.0, (0.0, 2.0, 0.0), (0.0, 0.0, 3.0)),
    (50, 30.0, 1.0, (2.0, -2.0, 2.0), (0.0, 0.0, 1.2)),
    (25, 10.0, 2.5, (-1.0, 0.5, 3.0), (0.5, -0.3, 1.0)),
]


def turning_frames(fps, tilt_deg, azimuth, rate, velocity, depth_m=1.0):
    """8-bit frames with noise of a tilted camera turning at ``rate``, and its IMU at curr."""
    from reference import ConstantRates, imu_between, tilted

    scene = Scene(pattern=SinePattern(0.25))
    dt = 1.0 / fps
    motion = ConstantRates((0.0, 0.0, scene.ceiling_m - depth_m), velocity,
                           tuple(map(tuple, tilted(np.radians(tilt_deg), azimuth))), rate, dt)
    rng = np.random.default_rng(4)
    prev, curr = (scene.frame(motion.position(t), rng, motion.rotation(t)) for t in (0.0, dt))
    gyro, normal = imu_between(motion, 0.0, dt)
    return prev, curr, dt, gyro.astype(np.float32), normal.astype(np.float32)


@pytest.mark.parametrize("scheme", ["thesis", "centered"])
@pytest.mark.parametrize("refine", [0, 8])
@pytest.mark.parametrize("fps, tilt_deg, azimuth, rate, velocity", TURNING)
def test_kernel_with_the_imu_stays_close_to_the_reference(scheme, refine, fps, tilt_deg, azimuth, rate, velocity):
    prev, curr, dt, gyro, normal = turning_frames(fps, tilt_deg, azimuth, rate, velocity)
    ref = estimate(prev, curr, dt, scheme=scheme, refine=refine, gyro_rad_s=gyro.astype(float),
                   normal=normal.astype(float))
    config = KernelConfig(scheme=scheme, refine=refine, derotate=True, tilted_plane=True)
    dev = Kernel(config).estimate(prev, curr, dt, 3, gyro, normal)
    assert dev.valid and ref.valid and dev.passes == ref.passes
    assert np.max(np.abs(dev.theta - ref.theta)) <= DEVICE_IMU_RTOL * np.max(np.abs(ref.theta))


def test_kernel_uses_the_imu_only_when_configured_and_sent():
    prev, curr, dt, gyro, normal = turning_frames(*TURNING[1])
    plain = Kernel(KernelConfig(refine=3)).estimate(prev, curr, dt)
    asked = Kernel(KernelConfig(refine=3, derotate=True, tilted_plane=True))
    assert np.array_equal(Kernel(KernelConfig(refine=3)).estimate(prev, curr, dt, 3, gyro, normal).theta, plain.theta)
    assert np.array_equal(asked.estimate(prev, curr, dt, 0, gyro, normal).theta, plain.theta)
    both = asked.estimate(prev, curr, dt, 3, gyro, normal).theta
    gyro_only = asked.estimate(prev, curr, dt, 1, gyro, normal).theta
    normal_only = asked.estimate(prev, curr, dt, 2, gyro, normal).theta
    assert len({both.tobytes(), gyro_only.tobytes(), normal_only.tobytes(), plain.theta.tobytes()}) == 4
    assert np.array_equal(asked.estimate(prev, curr, dt, 3, gyro, normal).sums, plain.sums)  # SUMS: the plain pass


@pytest.mark.parametrize("gyro, normal", [
    ((0.0, 0.0, 0.0), (-np.sin(np.radians(50.0)), 0.0, np.cos(np.radians(50.0)))),  # the far corner misses the ceiling
    ((0.0, 0.0, 0.0), (0.0, 0.0, -1.0)),  # pointing away from the ceiling
    ((20.0, 0.0, 0.0), (0.0, 0.0, 1.0)),  # 0.8 rad between frames at 25 FPS: beyond MAX_TURN_RAD
    ((float("nan"), 0.0, 0.0), (0.0, 0.0, 1.0)),
])
def test_kernel_calls_impossible_imu_readings_invalid(gyro, normal):
    prev, curr, _, _, _ = turning_frames(*TURNING[0])
    for refine in (0, 3):
        result = Kernel(KernelConfig(refine=refine, derotate=True, tilted_plane=True)).estimate(prev, curr, 0.04, 3,
                                                                                               gyro, normal)
        assert not result.valid and np.isnan(result.theta).all()


def test_imu_integer_arithmetic_is_exact_at_the_largest_frame():
    # The weighted features and the de-rotated dI of hil.kernel_imu against exact Python
    # integers, at the largest frame, with w near 2 at a corner and the largest shift.
    from hil import kernel_imu

    prev, curr = adversarial("checker2", MAX_SIDE_PX, seed=3)
    for scheme in ("thesis", "centered"):
        kernel = Kernel(KernelConfig(width=MAX_SIDE_PX, height=MAX_SIDE_PX, scheme=scheme, derotate=True,
                                     tilted_plane=True))
        tilt = np.radians(20.5)  # w = 1.93 at the near corner of a 324 px frame, 2.5 f_px from the centre
        imu = kernel_imu.Imu(kernel, (0.0, 0.0, 9.0), (np.sin(tilt) / np.sqrt(2), np.sin(tilt) / np.sqrt(2),
                                                         np.cos(tilt)), 0.04)
        assert imu.ok
        gx, gy = kernel.sobel(prev.astype(np.int16) + curr if scheme == "centered" else curr)
        at = (kernel.rows, kernel.cols)
        d = kernel_imu.derotated_d_q8(kernel, gx, gy, curr[at].astype(np.int16) - prev[at], imu)
        terms = kernel_imu.weighted_terms(kernel, gx, gy, imu, imu.normal)
        exact_terms = [t.astype(object) for t in np.broadcast_arrays(*terms)]
        exact = [int((a * b).sum()) for a, b in itertools.product(exact_terms, exact_terms + [d.astype(object)])]
        computed = kernel_imu.sums_int64(terms, d)
        names = {(0, 0): 0, (0, 1): 1, (0, 2): 2, (1, 1): 3, (1, 2): 4, (2, 2): 5, (0, 3): 6, (1, 3): 7, (2, 3): 8}
        assert [int(computed[k]) for k in names.values()] == [exact[4 * i + j] for i, j in names]
        assert np.abs(terms[0]).max() < 4080 and np.abs(terms[2]).max() < 2_635_680
        assert np.abs(d).max() <= 4_243_200


@given(st.integers(2**31, 2**32 - 1), st.integers(0, 31))
def test_the_homography_reciprocal_is_within_2_to_the_minus_28_and_never_above(m, s):
    # reciprocal_q's 16-bit seed and Newton step, against the exact 2^63 / m, for every
    # normalisation a P0z in [2^32, 2^63) can need (s: its leading zeros).
    from hil import kernel_imu

    den = (m << 32) >> s if s else m << 31
    y, k = kernel_imu.reciprocal_q(np.array([den], dtype=np.uint64))
    top = (den << (64 - den.bit_length())) >> 32  # den's top 32 bits, by Python's own count
    exact = 2**63 / top
    assert int(y[0]) <= exact and (exact - int(y[0])) / exact < 2.0**-28
    assert int(k[0]) == 71 - (64 - den.bit_length())


@given(st.sampled_from([(48, 48), (160, 160), (324, 244), (MAX_SIDE_PX, MAX_SIDE_PX)]), st.floats(60.0, 600.0),
       st.tuples(*[st.floats(-8.0, 8.0)] * 3), st.floats(0.0, 0.6), st.floats(0.0, 2 * np.pi),
       st.tuples(*[st.floats(-20.0, 20.0)] * 3), st.sampled_from([0.01, 0.02, 0.04]))
def test_the_homography_source_in_integers_is_the_projection_to_two_q16_steps(size, f_px, gyro, tilt, azimuth,
                                                                             velocity, dt_s):
    # Every pixel's Q16.16 source from the pass's fixed-point homography, against the
    # same float32 G projected in float64: f P0x / P0z + cx.
    from hil import kernel_imu

    width, height = size
    f_px = float(np.float32(f_px))
    kernel = Kernel(KernelConfig(f_px, width, height, 1, "thesis", 3, derotate=True, tilted_plane=True), native=False)
    imu = kernel_imu.Imu(kernel, gyro, (np.sin(tilt) * np.cos(azimuth), np.sin(tilt) * np.sin(azimuth),
                                        np.cos(tilt)), dt_s)
    if not imu.ok:
        return
    v = np.float32(velocity)
    homography = kernel_imu.homography_q(imu, v)
    assert homography is not None
    rows, cols = np.indices((height, width))
    src_rows, src_cols, front = kernel_imu.source_q16(homography, rows, cols, width, height)
    n, r = imu.normal.astype(np.float64), imu.rotation.astype(np.float64)
    m = np.array([n[0] / n[2], n[1] / n[2], 1.0], dtype=np.float32)
    u = (imu.dt * v).astype(np.float32)
    g = (r + np.outer(kernel_imu.rotate_f32(imu.rotation, u), m)).astype(np.float32).astype(np.float64)
    ray = np.stack([(cols - (width - 1) / 2) / f_px, (rows - (height - 1) / 2) / f_px, np.ones(rows.shape)])
    p0 = np.einsum("ij,jab->iab", g, ray)
    assert np.array_equal(front, p0[2] >= 2.0**-8)
    near = front & (np.abs(p0[0] / p0[2]) * f_px < 2**13) & (np.abs(p0[1] / p0[2]) * f_px < 2**13)
    exact_col = (f_px * p0[0] / p0[2] + (width - 1) / 2) * 2**16
    exact_row = (f_px * p0[1] / p0[2] + (height - 1) / 2) * 2**16
    assert np.abs(src_cols - exact_col)[near].max(initial=0) <= 2.0
    assert np.abs(src_rows - exact_row)[near].max(initial=0) <= 2.0
