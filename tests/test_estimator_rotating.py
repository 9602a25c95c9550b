"""reference.estimate for a tilted, rotating camera, against analytic ground truth."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import assume, example, given, target

from reference import ESTIMATORS, ConstantRates, Scene, SinePattern, estimate, imu_between, tilted, truth_of
from reference.refine import STOP_SHIFT_PX
from tests.strategies import EDGE_HALF_WIDTH_PX, camera_turns, ceiling_scenes, motions, translation_in_periods

CEILING_M = 2.1
IMU_REFINE_THETA_REL_TOL = 0.003
"""Refined θ error with de-rotation and the tilted plane, relative to |θ|, in the fixed
cases below (20-30° of tilt, 2-3.5 rad/s, a climb of 1.2-3 m/s): at most 0.12 % there."""
REFINE_REL_TOL = 0.002
STOP_FLOOR_FACTOR = 4.0
"""Over all of ``motions`` and ``camera_turns`` the refined θ error has a floor: passes
stop once one moves no pixel by more than STOP_SHIFT_PX, so θ can be off by about
STOP_SHIFT_PX / (EDGE_HALF_WIDTH_PX dt), 0.00125 1/s at 100 FPS, which is 0.5 % of a slow
climb's |θ| (0.5 m/s at 2 m).  The bound is REFINE_REL_TOL |θ| plus STOP_FLOOR_FACTOR
times that floor.  The worst that targeted searches found (600 examples on the relative
error, 600 on the absolute): 0.0025 1/s at 100 FPS (0.88 % of |θ| = 0.29 1/s), half the
bound there."""
SINGLE_PASS_CORRECTED_REL_TOL = 0.02
"""The corrected single pass at 100 FPS, 20° of tilt and 2 rad/s (0.5 px of rotational
motion at the image centre per frame): 0.8 % of tau measured, what is left being the
linearisation in time; the uncorrected single pass errs by 59 % there."""


def turning_motion(depth_m: float, velocity, fps: float, turn, offset=(0.0, 0.0)) -> ConstantRates:
    """A camera at ``depth_m`` from the ceiling's plane at t = 1/fps, tilted and turning as
    ``turn`` gives, with that attitude at 1/fps."""
    tilt, azimuth, rate = turn
    dt = 1.0 / fps
    start = (offset[0], offset[1], CEILING_M - depth_m - velocity[2] * dt)
    return ConstantRates(start, tuple(velocity), tuple(map(tuple, tilted(tilt, azimuth))), tuple(rate), dt)


def turning_pair(scene: Scene, depth_m: float, velocity, fps: float, turn, offset=(0.0, 0.0)):
    """Frames at 0 and dt of ``turning_motion``, with the IMU's readings and the truth at dt."""
    dt = 1.0 / fps
    motion = turning_motion(depth_m, velocity, fps, turn, offset)
    prev, curr = (scene.ideal(motion.position(t), motion.rotation(t)) for t in (0.0, dt))
    gyro, normal = imu_between(motion, 0.0, dt)
    return prev, curr, gyro, normal, truth_of(motion, dt, CEILING_M)


def refined_bound_per_s(truth, fps: float) -> float:
    """The refined θ error's bound [1/s] (REFINE_REL_TOL, STOP_FLOOR_FACTOR)."""
    floor = STOP_SHIFT_PX * fps / EDGE_HALF_WIDTH_PX
    return REFINE_REL_TOL * float(np.linalg.norm(truth.theta)) + STOP_FLOOR_FACTOR * floor


def relative_error(theta, truth) -> float:
    return float(np.max(np.abs(theta - truth.theta)) / np.linalg.norm(truth.theta))


@given(ceiling_scenes(), motions(), camera_turns())
@example(scene=(0.25, (0.0, 0.0)), motion=(1.0, (0.0, 0.0, 1.2), 25),
         turn=(math.radians(20.0), 0.0, (0.0, 2.0, 0.0)))  # the accuracy bar's tilt and rate, 0.35 periods
@example(scene=(0.25, (0.0, 0.0)), motion=(1.0, (0.0, 0.0, 1.2), 50),
         turn=(math.radians(30.0), 1.0, (2.0, -2.0, 2.0)))  # 30° of tilt, 3.5 rad/s about every axis
@example(scene=(0.25, (0.0, 0.0)), motion=(2.0, (0.0, 0.0, 1.0), 100),
         turn=(0.5, 0.0, (0.0, 0.0, 0.0)))  # a slow climb at 2 m, tilted 29°: 0.32 % of |θ|, the floor
@example(scene=(0.15, (0.32339192059754907, 0.9999999403953552)), motion=(1.7735950521131727, (0.0, 0.1, 0.5), 100),
         turn=(0.5, 1.6699491719746087, (0.47889976766108927, 1.0481735792586448, -0.319735246935049)))  # 0.88 %
def test_refined_estimate_of_a_turning_camera_matches_analytic_truth(scene, motion, turn):
    period_m, offset = scene
    depth_m, velocity, fps = motion
    # The envelope's bound, at most half a period of motion, where the tilted view makes it largest.
    assume(translation_in_periods(period_m, turning_motion(depth_m, velocity, fps, turn, offset), 1.0 / fps) <= 0.5)
    prev, curr, gyro, normal, truth = turning_pair(Scene(pattern=SinePattern(period_m), noise_sigma=0.0,
                                                         quantise=False, supersample=2),
                                                   depth_m, velocity, fps, turn, offset)
    result = estimate(prev, curr, 1.0 / fps, gyro_rad_s=gyro, normal=normal, **ESTIMATORS["refine3"])
    assert result.valid
    bound = refined_bound_per_s(truth, fps)
    error = float(np.max(np.abs(result.theta - truth.theta)))
    target(error / bound, label="refined theta error / its bound, turning camera")
    assert error <= bound
    assert abs(1.0 / result.tau_normal_s - 1.0 / truth.tau_normal_s) <= 2 * bound


def test_corrected_single_pass_follows_a_turning_camera_where_the_plain_one_cannot():
    scene = Scene(pattern=SinePattern(0.25), noise_sigma=0.0, quantise=False, supersample=2)
    turn = (math.radians(20.0), 0.0, (0.0, 2.0, 0.0))
    prev, curr, gyro, normal, truth = turning_pair(scene, 1.0, (0.0, 0.0, 3.0), 100, turn)
    plain = estimate(prev, curr, 0.01)
    corrected = estimate(prev, curr, 0.01, gyro_rad_s=gyro, normal=normal)
    assert abs(corrected.tau_s - truth.tau_s) <= SINGLE_PASS_CORRECTED_REL_TOL * truth.tau_s
    assert abs(plain.tau_s - truth.tau_s) > 10 * SINGLE_PASS_CORRECTED_REL_TOL * truth.tau_s


@pytest.mark.parametrize("which", ["gyro", "normal"])
def test_each_correction_is_needed(which):
    # A rotation that is not removed, or a tilt that is not modelled, each leave a large
    # error that the pair of corrections removes.
    scene = Scene(pattern=SinePattern(0.25), noise_sigma=0.0, quantise=False, supersample=2)
    turn = (math.radians(20.0), 0.0, (0.0, 2.0, 0.0))
    prev, curr, gyro, normal, truth = turning_pair(scene, 1.0, (0.0, 0.0, 3.0), 25, turn)
    both = estimate(prev, curr, 0.04, gyro_rad_s=gyro, normal=normal, **ESTIMATORS["refine3"])
    one = estimate(prev, curr, 0.04, **{("normal" if which == "gyro" else "gyro_rad_s"):
                                        (normal if which == "gyro" else gyro)}, **ESTIMATORS["refine3"])
    assert relative_error(both.theta, truth) <= IMU_REFINE_THETA_REL_TOL
    assert not one.valid or relative_error(one.theta, truth) > 10 * IMU_REFINE_THETA_REL_TOL


def test_centred_scheme_refers_to_the_midpoint_of_a_turning_camera():
    scene = Scene(pattern=SinePattern(0.25), noise_sigma=0.0, quantise=False, supersample=2)
    tilt, azimuth, rate = (math.radians(20.0), 0.5, (1.0, 2.0, 0.5))
    dt = 0.04
    motion = ConstantRates((0.1, 0.0, CEILING_M - 1.2), (0.5, 0.0, 3.0), tuple(map(tuple, tilted(tilt, azimuth))),
                           rate, dt)
    prev, curr = (scene.ideal(motion.position(t), motion.rotation(t)) for t in (0.0, dt))
    gyro, normal = imu_between(motion, 0.0, dt)
    result = estimate(prev, curr, dt, scheme="centered", refine=8, gyro_rad_s=gyro, normal=normal)
    errors = {t: relative_error(result.theta, truth_of(motion, t, CEILING_M)) for t in (0.0, 0.5 * dt, dt)}
    assert min(errors, key=errors.get) == 0.5 * dt
    assert errors[0.5 * dt] <= IMU_REFINE_THETA_REL_TOL


def test_a_level_camera_at_rest_in_rotation_gives_what_the_plain_single_pass_gives():
    # Zero rates and the normal along the axis are the thesis's case: the same sums.
    scene = Scene(pattern=SinePattern(0.25), noise_sigma=0.005)
    rng = np.random.default_rng(0)
    prev, curr = (scene.frame((0.0, 0.0, CEILING_M - d), rng) for d in (1.0, 0.97))
    plain = estimate(prev, curr, 0.01)
    level = estimate(prev, curr, 0.01, gyro_rad_s=(0.0, 0.0, 0.0), normal=(0.0, 0.0, 1.0))
    assert np.array_equal(plain.theta, level.theta)


def test_a_view_that_misses_the_ceiling_is_invalid():
    # At 50° of tilt the far corner's ray no longer meets the ceiling's plane (w <= 0).
    frame = np.zeros((160, 160), np.uint8)
    normal = (-math.sin(math.radians(50.0)), 0.0, math.cos(math.radians(50.0)))
    assert not estimate(frame, frame, 0.01, refine=3, normal=normal).valid


def test_the_turning_bar_is_met_and_the_correction_is_what_meets_it():
    from studies import accuracy

    rows = {r.correction: r for r in accuracy.run_turning(("refine3",))}
    text, value, limit, met = accuracy.turning_bar_result(list(rows.values()))
    assert met and value == rows["corrected"].tau_max_abs_err_s <= limit
    assert rows["corrected"].n_invalid == 0 and rows["corrected"].n_estimates >= 10
    assert rows["uncorrected"].tau_max_abs_err_s > 10 * limit  # the uncorrected estimator cannot follow


def test_tilt_study_scores_every_estimator_with_and_without_the_imu():
    from studies import tilt

    rows = tilt.condition_errors(tilt.Condition(fps=25, tilt_deg=30.0, rate_rad_s=4.0))
    by_key = {(r["estimator"], r["correction"]): r for r in rows}
    assert set(by_key) == {(n, c) for n in ESTIMATORS for c in ("uncorrected", "corrected")}
    assert by_key[("refine3", "corrected")]["max_abs_err_s"] <= 0.01  # the study's extreme corner
    assert by_key[("refine3", "uncorrected")]["max_abs_err_s"] > 1.0
    assert "| 30 | 4 |" in tilt.table(rows)
