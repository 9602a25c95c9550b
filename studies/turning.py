"""Analytic approaches of a tilted camera that turns: the frames, the IMU, the errors.

The approach is ``tauhil accuracy``'s (sine ceiling L = 0.25 m, a vertical climb at
3 m/s from d = 2.0 m to 0.1 m below the ceiling, noise σ = 0.005, 8-bit frames).  Every
pair of frames is taken while the camera turns at ``rate_rad_s`` about its y axis
(pitching, as a quadrotor does to accelerate) and passes through ``tilt_deg`` of tilt
toward world +X at the later frame's time: the conditions "at 20° of tilt and 2 rad/s"
hold at every estimate, which a single continuous turn could not keep over the flight.
Each pair is estimated without the IMU ("uncorrected") and with its gyro and normal
("corrected", reference.imu); errors count pairs whose true tau is below 1 s, truth at
the instant each estimate refers to.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from reference import ESTIMATORS, ConstantRates, Scene, SinePattern, estimate, imu_between, tilted, truth_of
from studies.errors import TAU_WINDOW_S  # the one scoring window (studies/errors.py)

CORRECTIONS = ("uncorrected", "corrected")


@dataclass(frozen=True)
class Approach:
    """``tauhil accuracy``'s analytic approach, which these turning cameras fly too: the sine
    ceiling's period, a vertical climb from ``depth_start_m`` to ``depth_end_m``, the
    sensor's noise (a fraction of full scale) and its seed."""

    period_m: float = 0.25
    vz_m_s: float = 3.0
    depth_start_m: float = 2.0
    depth_end_m: float = 0.1
    noise_sigma: float = 0.005
    seed: int = 0


@dataclass(frozen=True)
class Turning(Approach):
    """The approach and the camera's turn (module docstring)."""

    tilt_deg: float = 20.0
    rate_rad_s: float = 2.0
    fps: int = 25


def pairs(turning: Turning):
    """Yields (prev, curr, dt [s], motion of the pair, gyro [rad/s], normal) along the approach."""
    scene = Scene(pattern=SinePattern(turning.period_m), noise_sigma=turning.noise_sigma)
    rng = np.random.default_rng(turning.seed)
    dt = 1.0 / turning.fps
    attitude = tuple(map(tuple, tilted(math.radians(turning.tilt_deg))))
    start = (0.0, 0.0, scene.ceiling_m - turning.depth_start_m)
    k = 1
    while True:
        motion = ConstantRates(start, (0.0, 0.0, turning.vz_m_s), attitude, (0.0, turning.rate_rad_s, 0.0), k * dt)
        if truth_of(motion, k * dt, scene.ceiling_m).depth_m < turning.depth_end_m:
            return
        prev, curr = (scene.frame(motion.position(t), rng, motion.rotation(t)) for t in ((k - 1) * dt, k * dt))
        gyro, normal = imu_between(motion, (k - 1) * dt, k * dt)
        yield prev, curr, dt, motion, gyro, normal
        k += 1


def tau_errors(turning: Turning, estimators=tuple(ESTIMATORS)) -> dict[tuple[str, str], np.ndarray]:
    """{(estimator, correction): tau error [s] per pair with true tau < 1 s}, inf where invalid."""
    errors: dict[tuple[str, str], list[float]] = {(n, c): [] for n in estimators for c in CORRECTIONS}
    ceiling_m = Scene().ceiling_m
    for prev, curr, dt, motion, gyro, normal in pairs(turning):
        k_dt = motion.t0_s
        for name in estimators:
            for correction in CORRECTIONS:
                imu = {"gyro_rad_s": gyro, "normal": normal} if correction == "corrected" else {}
                result = estimate(prev, curr, dt, **ESTIMATORS[name], **imu)
                truth = truth_of(motion, k_dt - dt + result.t_ref * dt, ceiling_m)
                if truth.tau_s < TAU_WINDOW_S:
                    errors[(name, correction)].append(result.tau_s - truth.tau_s if result.valid else math.inf)
    return {key: np.array(values) for key, values in errors.items()}


def summary(errors: np.ndarray) -> dict:
    """Max and RMS |tau error| [s] over the finite errors, with the counts."""
    finite = errors[np.isfinite(errors)]
    return {"n": int(errors.size), "invalid": int(errors.size - finite.size),
            "max_abs_err_s": float(np.max(np.abs(errors))) if errors.size else math.nan,
            "rms_err_s": float(np.sqrt(np.mean(finite ** 2))) if finite.size else math.nan}
