"""The device kernel: exact integer sums, documented bounds, and agreement with the reference."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, strategies as st

from golden.cases import load_cases
from golden.commands import GOLDEN_DIR
from golden.compare import DEVICE_SINGLE_PASS_RTOL
from hil.firmware import Gap8Timing
from hil.kernel import MAX_SIDE_PX, Kernel, KernelConfig, gauss_solve_f32, lattice
from reference import Camera, estimate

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


def test_documented_sum_bounds_fit_int64():
    samples = 322 ** 2
    assert 1_317_840 ** 2 * samples < INT64_MAX  # Σ G2²
    assert 1_317_840 * 65_280 * samples < INT64_MAX  # Σ G2 dI in Q8 refine passes


@given(st.integers(3, 40), st.integers(3, 40), st.integers(1, 9), st.sampled_from(["thesis", "centered"]),
       st.integers(0, 2**32 - 1))
def test_sums_match_exact_integers_on_any_frame(height, width, stride, scheme, seed):
    rng = np.random.default_rng(seed)
    prev, curr = (rng.integers(0, 256, (height, width), dtype=np.uint8) for _ in range(2))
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
    kernel = Kernel(KernelConfig(f_px=Camera().f_px, stride=case.stride, scheme=case.scheme, refine=case.refine))
    for k in range(len(frames) - 1):
        result = kernel.estimate(frames[k], frames[k + 1], case.dt_s)
        assert np.array_equal(result.sums, sums[k]), f"pair {k}: sums differ"
        assert result.valid == valid[k]
        if valid[k] and not case.refine:
            assert np.max(np.abs(result.theta - theta[k])) <= DEVICE_SINGLE_PASS_RTOL * np.max(np.abs(theta[k]))


def test_float32_solve_agrees_with_float64_and_flags_singular():
    rng = np.random.default_rng(3)
    m = rng.normal(size=(3, 3))
    matrix = (m @ m.T + np.eye(3)).astype(np.float32)
    rhs = rng.normal(size=3).astype(np.float32)
    x, ok = gauss_solve_f32(matrix, rhs)
    assert ok and np.allclose(x, np.linalg.solve(matrix.astype(float), rhs.astype(float)), rtol=1e-5)
    assert gauss_solve_f32(np.zeros((3, 3), np.float32), rhs)[1] is False
    assert gauss_solve_f32(np.diag([1.0, 1.0, 1e-9]).astype(np.float32), rhs)[1] is False


def test_refined_kernel_stays_close_to_the_reference():
    from tests.hil_fixtures import thesis_frames

    frames = thesis_frames(2)
    ref = estimate(frames[0], frames[1], 0.01, refine=3)
    dev = Kernel(KernelConfig(refine=3)).estimate(frames[0], frames[1], 0.01)
    assert dev.valid and abs(dev.theta[2] - ref.inv_tau_per_s) <= 3e-3 * ref.inv_tau_per_s


def test_gap8_timing_model_scales_with_work():
    timing = Gap8Timing()
    full = timing.seconds(KernelConfig(), 158 * 158)
    strided = timing.seconds(KernelConfig(stride=4), 40 * 40)
    refined = timing.seconds(KernelConfig(refine=3), 158 * 158)
    assert strided < full < refined
    # 158² samples × 40 cycles / 8 cores + 25,600 + 6,000 cycles at 175 MHz
    assert full == pytest.approx((158 ** 2 * 40 / 8 + 25_600 + 6_000) / 175e6)
