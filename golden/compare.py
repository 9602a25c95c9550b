"""Named tolerances per golden array, and the comparison that reports mismatches.

A value passes when |actual - expected| <= atol + rtol * scale, where scale is the
largest finite |expected| in that array: sums and solutions are compared relative to
their magnitude, so that an element that cancels to near zero is not held to a relative
bound it cannot meet.  Non-finite values (NaN, ±inf) must sit at the same positions with
the same value.  Integer and boolean arrays must match exactly.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Tolerance:
    """|actual - expected| <= atol * (max |expected[atol_times]| if atol_times else 1) + rtol * scale."""

    rtol: float
    atol: float
    why: str
    atol_times: str | None = None


EXACT = Tolerance(0.0, 0.0, "integers and flags match exactly")

REFERENCE_TOLERANCES: dict[str, Tolerance] = {
    # float64 sums over up to 25k samples: a different BLAS summation order moves them by ~1e-15 relative.
    "normal_matrix": Tolerance(1e-11, 0.0, "float64 sums, summation order"),
    # A refined case's last pass has a right-hand side near zero (the residual motion), so
    # its floor is the change that would move theta by 1e-9 1/s: 1e-9 * max |matrix|.
    "normal_rhs": Tolerance(1e-11, 1e-9, "float64 sums; floor of 1e-9 1/s in theta", atol_times="normal_matrix"),
    # The 3x3 solve amplifies sum differences by at most cond (<= 1e8 when valid, ~1e2 in practice).
    # Flow that is zero by symmetry comes out as ±1e-16 rounding residue: the 1e-9 1/s
    # floor (a tau of 30 years) keeps that from reading as a relative error.
    "theta": Tolerance(1e-9, 1e-9, "solve amplifies sum rounding by cond; floor in 1/s"),
    "of_x_per_s": Tolerance(1e-9, 1e-9, "as theta"),
    "of_y_per_s": Tolerance(1e-9, 1e-9, "as theta"),
    "tau_s": Tolerance(1e-9, 0.0, "1/theta_z"),
    "cond": Tolerance(1e-6, 0.0, "SVD of a 3x3 matrix, LAPACK-dependent"),
    "t_ref_s": Tolerance(1e-12, 0.0, "timestamps"),
    # The truth's rotations go through NumPy's @, whose last bits follow the BLAS kernel
    # the CPU selects: flow that is zero by symmetry then reads ±5e-17 1/s on one machine
    # and 0 on another, so the flows get a floor of 1e-12 1/s.
    "truth_tau_s": Tolerance(1e-12, 0.0, "analytic truth"),
    "truth_of_x_per_s": Tolerance(1e-12, 1e-12, "analytic truth; floor of 1e-12 1/s"),
    "truth_of_y_per_s": Tolerance(1e-12, 1e-12, "analytic truth; floor of 1e-12 1/s"),
}


DEVICE_SINGLE_PASS_RTOL = 1e-5
"""A device solves the 3x3 system in float32 (7 digits) from exact integer sums: its θ
agrees with the reference to about 2e-7 of the array's largest value; 1e-5 leaves room
for another elimination order."""
DEVICE_REFINE_RTOL = 1e-3
"""Refinement on the device warps in fixed point (Q16.16 coordinates, Q0.12 quintic
B-spline weights, a Q8.8 frame), where the reference warps in float64: θ agrees to 2e-5
on the golden cases and to 5.1e-4 at the slowest motions tried (0.2 px per frame at the
image edge), where the weights' rounding weighs most."""
DEVICE_IMU_RTOL = 1e-3
"""With the IMU the device also rounds the tilt weights (Q2.14), the rotational shift
(Q16.16) and, refining, the homography (float32, then fixed point) and its source
points (Q16.16): θ agrees with the reference to 8e-5 on tilted, turning frames at 25-100
FPS (5e-5 for the single pass)."""
WARP_WEIGHT_STEP_PX = 1.0 / 256.0  # the floor's unit, kept from the Q0.8 weights (Q0.12 weights step 1/4096 px)


TRUTH_TOLERANCES = {name: tolerance for name, tolerance in REFERENCE_TOLERANCES.items() if name.startswith("truth_")}
"""The analytic truth, which the check computes on its own host whatever the device."""


def device_tolerances(refine: int, fps: float, f_px: float, imu: bool = False) -> dict[str, Tolerance]:
    """Tolerances for a device's outputs: sums and flags exact, flow within float32 or
    fixed-point error, the truth as for the reference.  With refinement or the IMU, flow
    that is near zero gets a floor of two weight steps of image shift per frame:
    2 (1/256 px) fps / f_px [1/s]."""
    return {**TRUTH_TOLERANCES, **device_flow_tolerances(refine, fps, f_px, imu)}


def device_flow_tolerances(refine: int, fps: float, f_px: float, imu: bool) -> dict[str, Tolerance]:
    """device_tolerances' for the flow and tau."""
    if imu:
        floor = 2.0 * WARP_WEIGHT_STEP_PX * fps / f_px
        return {"tau_s": Tolerance(DEVICE_IMU_RTOL, 0.0, "fixed-point IMU arithmetic"),
                "of_x_per_s": Tolerance(DEVICE_IMU_RTOL, floor, "fixed-point IMU arithmetic; floor of 2/256 px"),
                "of_y_per_s": Tolerance(DEVICE_IMU_RTOL, floor, "fixed-point IMU arithmetic; floor of 2/256 px")}
    if not refine:
        return {name: Tolerance(DEVICE_SINGLE_PASS_RTOL, 1e-9, "float32 solve")
                for name in ("tau_s", "of_x_per_s", "of_y_per_s")}
    floor = 2.0 * WARP_WEIGHT_STEP_PX * fps / f_px
    return {"tau_s": Tolerance(DEVICE_REFINE_RTOL, 0.0, "fixed-point warp"),
            "of_x_per_s": Tolerance(DEVICE_REFINE_RTOL, floor, "fixed-point warp; floor of 2/256 px per frame"),
            "of_y_per_s": Tolerance(DEVICE_REFINE_RTOL, floor, "fixed-point warp; floor of 2/256 px per frame")}


@dataclass(frozen=True)
class Mismatch:
    """How one array differs: ``n_bad`` of ``n_total`` elements, errors over the finite ones."""

    array: str
    n_bad: int
    n_total: int
    max_abs_err: float
    mean_abs_err: float
    first_index: tuple[int, ...]
    detail: str = ""

    def __str__(self) -> str:
        where = ",".join(str(i) for i in self.first_index)
        text = (f"{self.array}: {self.n_bad} of {self.n_total} elements differ "
                f"(max abs err {self.max_abs_err:.3g}, mean abs err {self.mean_abs_err:.3g}, first at [{where}])")
        return f"{text}; {self.detail}" if self.detail else text


def compare_array(name: str, actual: np.ndarray, expected: np.ndarray, tolerance: Tolerance,
                  atol: float | None = None) -> Mismatch | None:
    """None when ``actual`` matches ``expected`` within ``tolerance`` (``atol`` overrides its atol)."""
    atol = tolerance.atol if atol is None else atol
    actual, expected = np.asarray(actual), np.asarray(expected)
    if actual.shape != expected.shape:
        return Mismatch(name, expected.size, expected.size, float("nan"), float("nan"), (),
                        f"shape {actual.shape} instead of {expected.shape}")
    if expected.dtype.kind in "biu":
        bad = actual != expected
        err = np.abs(actual.astype(np.float64) - expected.astype(np.float64))
    else:
        finite = np.isfinite(expected)
        scale = float(np.max(np.abs(expected[finite]), initial=0.0))
        same_special = (np.isnan(actual) & np.isnan(expected)) | (~finite & (actual == expected))
        with np.errstate(invalid="ignore", over="ignore"):
            err = np.where(finite & np.isfinite(actual), np.abs(actual - expected), np.inf)
        bad = np.where(finite, ~(err <= atol + tolerance.rtol * scale), ~same_special)
    if not bad.any():
        return None
    finite_err = err[bad & np.isfinite(err)]
    return Mismatch(name, int(bad.sum()), int(bad.size),
                    float(finite_err.max()) if finite_err.size else float("inf"),
                    float(finite_err.mean()) if finite_err.size else float("inf"),
                    tuple(int(i) for i in np.argwhere(bad)[0]))


def compare_outputs(actual: dict[str, np.ndarray], expected: dict[str, np.ndarray],
                    tolerances: dict[str, Tolerance]) -> list[Mismatch]:
    """Compare every array that both sides have and that has a tolerance, or is integer."""
    mismatches = []
    for name in sorted(set(actual) & set(expected)):
        tolerance = tolerances.get(name, EXACT)
        atol = tolerance.atol
        if tolerance.atol_times is not None:
            reference = np.abs(np.asarray(expected[tolerance.atol_times], dtype=np.float64))
            atol *= float(np.max(reference[np.isfinite(reference)], initial=0.0))
        found = compare_array(name, actual[name], expected[name], tolerance, atol)
        if found is not None:
            mismatches.append(found)
    return mismatches
