"""Worker-lifetime caches: a flight from a cached model and renderer equals a fresh one, bit for bit."""

from __future__ import annotations

import threading

import mujoco
import numpy as np
import pytest

from sim.cache import SceneCache, enabled
from sim.camera import CameraModel
from sim.flight import FlightConfig, fly
from sim.model import CeilingPattern, build

# Two flights that perch (pads stick, so perching writes the anchors into the model) and a third
# on another ceiling; low frame rates keep the test short.
FLIGHTS = (FlightConfig(fps=50, tau_cr_s=0.27, my_n_mm=5.4, seed=3),
           FlightConfig(fps=50, tau_cr_s=0.27, my_n_mm=5.4, seed=4, speed_m_s=2.5),
           FlightConfig(fps=25, tau_cr_s=0.24, my_n_mm=8.0, seed=5, pattern=CeilingPattern("checker", 0.05)))


def flown(config: FlightConfig, cache: SceneCache | None = None) -> dict:
    """Everything a flight produces: frames, trajectory, outcome and the result's figures."""
    frames = []
    result = fly(config, on_frame=lambda record: frames.append(record.frame), cache=cache)
    return {"frames": np.array(frames), "trajectory": np.array(result.trajectory),
            "outcome": result.outcome.as_dict(), "figures": (result.trigger_s, result.trigger_tau_true_s,
                                                              result.sim_time_s, result.n_frames,
                                                              result.min_clearance_m)}


def assert_identical(a: dict, b: dict) -> None:
    assert a["frames"].shape == b["frames"].shape and np.array_equal(a["frames"], b["frames"])
    assert np.array_equal(a["trajectory"], b["trajectory"])  # exact: the same arithmetic in the same order
    assert a["outcome"] == b["outcome"] and a["figures"] == b["figures"]


@pytest.fixture(scope="module")
def fresh() -> list[dict]:
    return [flown(config) for config in FLIGHTS]


def test_cached_flights_equal_fresh_ones_bit_for_bit(fresh):
    cache = SceneCache()
    try:
        assert fresh[0]["outcome"]["pads_attached"] >= 2  # the anchors were written into the model
        for _ in range(2):  # the second round reuses every scene
            for config, expected in zip(FLIGHTS, fresh):
                assert_identical(flown(config, cache), expected)
        assert cache.builds == 2  # one per ceiling
    finally:
        cache.close()


def model_arrays(model: mujoco.MjModel) -> dict:
    return {name: np.array(getattr(model, name)) for name in dir(model)
            if not name.startswith("_") and isinstance(getattr(model, name), np.ndarray)}


def test_a_cached_model_is_handed_out_as_built(fresh):
    cache = SceneCache()
    try:
        flown(FLIGHTS[0], cache)  # pads stick: eq_data changes
        scene = cache.scene(FLIGHTS[0].pattern, FLIGHTS[0].ceiling_m, FLIGHTS[0].camera)
        assert not np.array_equal(scene.model.eq_data, build().eq_data)
        handed, built = model_arrays(scene.fresh_model()), model_arrays(build())
        assert handed.keys() == built.keys() and len(built) > 100
        different = [name for name in built if not np.array_equal(handed[name], built[name], equal_nan=True)]
        assert different == []
    finally:
        cache.close()


def test_cached_and_fresh_renderers_interleave_in_one_thread(fresh):
    cache = SceneCache()
    try:
        assert_identical(flown(FLIGHTS[0], cache), fresh[0])
        assert_identical(flown(FLIGHTS[1]), fresh[1])  # a fresh renderer comes and goes
        with CameraModel(build()) as other:  # and one is left open meanwhile
            other.ideal(mujoco.MjData(other.model))
            assert_identical(flown(FLIGHTS[1], cache), fresh[1])
        assert_identical(flown(FLIGHTS[0], cache), fresh[0])
    finally:
        cache.close()


def test_caches_in_two_threads_interleave_with_fresh_renderers(fresh):
    """Each thread keeps its own renderers; they come and go while the others wait."""
    caches, failures = [SceneCache(), SceneCache()], []
    turns = [threading.Event() for _ in range(4)]

    def worker(k: int) -> None:
        try:
            for turn in range(k, 4, 2):
                turns[turn].wait(timeout=120)
                assert_identical(flown(FLIGHTS[turn % 2], caches[k]), fresh[turn % 2])
                assert_identical(flown(FLIGHTS[1 - turn % 2]), fresh[1 - turn % 2])
                if turn + 1 < 4:
                    turns[turn + 1].set()
        except Exception as error:  # noqa: BLE001 - reported by the main thread
            failures.append(error)
            for event in turns:
                event.set()
        finally:
            caches[k].close()

    threads = [threading.Thread(target=worker, args=(k,)) for k in range(2)]
    for thread in threads:
        thread.start()
    turns[0].set()
    for thread in threads:
        thread.join(timeout=300)
    assert failures == []
    assert all(cache.builds == 1 for cache in caches)


def test_the_least_recently_used_scene_is_dropped():
    cache = SceneCache(max_scenes=1)
    flown(FLIGHTS[0], cache)
    first = cache.scene(FLIGHTS[0].pattern, FLIGHTS[0].ceiling_m, FLIGHTS[0].camera).renderer
    flown(FLIGHTS[2], cache)
    assert first.renderer._mjr_context is None  # closed when dropped
    assert len(cache.scenes) == 1 and cache.builds == 2
    cache.close()
    assert cache.scenes == {}


def test_a_rollout_is_the_same_with_the_cache_on_or_off(monkeypatch):
    from studies.rollout import RolloutSpec, rollout

    spec = RolloutSpec(0.27, 5.4, fps=50, tau_source="refine3", seed=11)
    monkeypatch.setenv("TAUHIL_CACHE", "off")
    assert not enabled()
    uncached = [rollout(spec), rollout(spec)]
    monkeypatch.setenv("TAUHIL_CACHE", "on")
    assert enabled()
    cached = [rollout(spec), rollout(spec)]
    assert uncached[0] == uncached[1] == cached[0] == cached[1]


@pytest.mark.parametrize("tau_source", ["truth", "refine3"])
def test_a_rollout_that_does_not_read_the_imu_flies_as_one_that_does(monkeypatch, tau_source):
    """studies.rollout.uses_imu: a host estimator that ignores the IMU, or ground truth,
    flies without readings, and the flight is the same (the IMU has its own random stream)."""
    import math

    import sim.flight
    from studies import rollout as rollouts

    spec = rollouts.RolloutSpec(0.25, 5.4, fps=50, tau_source=tau_source, seed=12, imu="ignored")
    assert not rollouts.uses_imu(spec) and rollouts.uses_imu(rollouts.RolloutSpec(0.25, 5.4, tau_source="refine3"))
    readings = []
    fly = sim.flight.fly
    monkeypatch.setattr(sim.flight, "fly", lambda *a, **k: readings.append(k["imu_readings"]) or fly(*a, **k))
    without = rollouts.rollout(spec)
    monkeypatch.setattr(rollouts, "uses_imu", lambda _: True)
    with_imu = rollouts.rollout(spec)
    assert readings == [False, True]
    same = lambda a, b: a == b or (isinstance(a, float) and math.isnan(a) and math.isnan(b))  # noqa: E731
    assert without.keys() == with_imu.keys() and all(same(without[k], with_imu[k]) for k in without)


def test_a_study_opens_one_pool_whose_workers_keep_their_scenes(tmp_path, monkeypatch):
    from concurrent.futures import ThreadPoolExecutor

    from sim.cache import thread_cache
    from studies import conditions, executors

    opened = []

    class CountingPool(ThreadPoolExecutor):  # threads stand in for processes: the caches are per thread
        def __init__(self, max_workers, mp_context=None):
            opened.append(max_workers)
            super().__init__(max_workers=1)

    monkeypatch.setattr(executors, "ProcessPoolExecutor", CountingPool)
    monkeypatch.setattr(conditions, "plot", lambda out, rows: None)
    seen = []
    original = conditions.run_condition

    def run_condition(base, episodes, flights, seed, out, pool):
        row = original(base, episodes, flights, seed, out, pool)
        seen.append(pool.submit(lambda: thread_cache().builds).result())
        return row

    monkeypatch.setattr(conditions, "run_condition", run_condition)
    rows = conditions.run(tau_sources=("thesis",), speeds=(3.0,), angles=(60.0, 90.0), episodes=1, flights=2,
                          fps=25, out=tmp_path, workers=2, realism="idealised")  # short flights: the pool is tested
    assert len(rows) == 2 and opened == [2]
    assert seen == [1, 1]  # the second condition's rollouts used the scene the first one built
