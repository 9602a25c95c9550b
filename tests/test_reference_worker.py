"""studies.reference_worker: the reference's estimates made in a process of their own."""

from __future__ import annotations

import math
import os
import signal

import numpy as np
import pytest

from reference import ESTIMATORS, Scene, SinePattern, imu_between
from studies.reference_worker import ReferenceWorker, estimates_of
from tests.test_estimator_rotating import CEILING_M, turning_motion

FPS = 100


def turning_pairs(n: int):
    """``n`` successive frames of a tilted, turning camera climbing at 1.5 m/s, and the IMU
    arguments of each pair."""
    scene = Scene(pattern=SinePattern(0.25), noise_sigma=0.0, quantise=False)
    motion = turning_motion(1.0, (0.1, 0.0, 1.5), FPS, (math.radians(15.0), 0.5, (0.5, 1.0, -0.3)))
    times = [k / FPS for k in range(n + 1)]
    frames = [scene.ideal(motion.position(t), motion.rotation(t)) for t in times]
    imu = []
    for t0, t1 in zip(times, times[1:]):
        gyro, normal = imu_between(motion, t0, t1)
        imu.append({"gyro_rad_s": tuple(gyro), "normal": tuple(normal)})
    return frames, imu


def same_estimate(a, b) -> bool:
    return all(np.array_equal(getattr(a, name), getattr(b, name)) for name in ("theta", "normal_matrix", "normal_rhs")) \
        and (a.valid, a.passes, a.cond) == (b.valid, b.passes, b.cond)


@pytest.mark.parametrize("estimator", ["centered", "refine3"])
def test_the_workers_estimates_are_this_processs_to_the_bit(estimator):
    settings = ESTIMATORS[estimator]
    frames, imu = turning_pairs(3)
    worker = ReferenceWorker(settings, 1.0 / FPS)
    try:
        for k, (prev, frame, args) in enumerate(zip(frames, frames[1:], imu)):  # all in flight before any is taken
            worker.submit(prev, frame, args if k != 1 else {}, k)
        for k, (prev, frame, args) in enumerate(zip(frames, frames[1:], imu)):
            args = args if k != 1 else {}
            corrected, uncorrected = worker.take(k)
            here = estimates_of(prev, frame, 1.0 / FPS, settings, args)
            assert same_estimate(corrected, here[0])
            assert (uncorrected is None) == (k == 1)  # without the IMU there is no uncorrected estimate
            if uncorrected is not None:
                assert same_estimate(uncorrected, here[1])
                assert not np.array_equal(corrected.theta, uncorrected.theta)  # the corrections did something
    finally:
        worker.close()
    assert worker.process.returncode == 0


def test_an_error_in_the_worker_is_reported_and_it_serves_on():
    frames, imu = turning_pairs(1)
    worker = ReferenceWorker(ESTIMATORS["centered"], 1.0 / FPS)
    try:
        worker.submit(frames[0], frames[1][:80], {}, 0)  # a frame of the wrong shape
        worker.submit(frames[0], frames[1], imu[0], 1)
        with pytest.raises(RuntimeError, match=r"reference worker, frame 0: ValueError: curr has shape \(80, 160\)"):
            worker.take(0)
        assert worker.take(1)[0].valid
    finally:
        worker.close()


def test_estimates_are_taken_in_the_order_they_were_submitted():
    frames, imu = turning_pairs(2)
    worker = ReferenceWorker(ESTIMATORS["centered"], 1.0 / FPS)
    try:
        worker.submit(frames[0], frames[1], imu[0], 7)
        worker.submit(frames[1], frames[2], imu[1], 8)
        with pytest.raises(RuntimeError, match="frame 8 taken out of order"):
            worker.take(8)
        assert worker.take(7)[0].valid and worker.take(8)[0].valid
    finally:
        worker.close()


def test_the_worker_outlives_a_ctrl_c_and_a_dead_worker_is_one_line():
    frames, imu = turning_pairs(1)
    worker = ReferenceWorker(ESTIMATORS["centered"], 1.0 / FPS)
    try:
        worker.submit(frames[0], frames[1], imu[0], 0)
        os.kill(worker.process.pid, signal.SIGINT)  # what a Ctrl-C sends the whole process group
        os.kill(worker.process.pid, signal.SIGTERM)
        assert worker.take(0)[0].valid  # a stopped flight still logs the frames it flew
        worker.process.kill()
        worker.process.wait()
        with pytest.raises(RuntimeError, match=r"reference worker stopped \(exit code -9\)"):
            worker.submit(frames[0], frames[1], imu[0], 1)
            worker.take(1)
    finally:
        worker.close()
