"""Dask, for real: learn and evaluate through a distributed.LocalCluster of process workers give
the local pool's results exactly, and the workers get tauhil's settings."""

from __future__ import annotations

import os
import subprocess
import sys

import dask
import numpy as np
import pytest
from distributed import Client, LocalCluster

from studies import evaluate, learn
from studies.executors import ExecutorSpec, executor_or_local, parse_executor
from studies.rollout import RolloutSpec

# Small but rendered: the refined estimator on 25 FPS frames, so the workers' renderers do the work.
CONDITIONS = RolloutSpec(0.0, 0.0, fps=25, tau_source="refine3")
LEARN = learn.LearnConfig(episodes=2, rollouts=4, top_k=2, seed=5, conditions=CONDITIONS)
POLICY = RolloutSpec(0.27, 5.4, fps=25, tau_source="refine3")


@pytest.mark.parametrize("text, spec", [
    ("local", ExecutorSpec("local")),
    ("dask://127.0.0.1:8786", ExecutorSpec("dask", address="tcp://127.0.0.1:8786")),
    ("dask://scheduler.lab-3.example:1", ExecutorSpec("dask", address="tcp://scheduler.lab-3.example:1")),
    ("dask://[::1]:8786", ExecutorSpec("dask", address="tcp://[::1]:8786")),
    ("dask-local:3", ExecutorSpec("dask-local", workers=3)),
])
def test_executor_specs_parse(text, spec):
    assert parse_executor(text) == spec


@pytest.mark.parametrize("text", ["", "dask", "dask://host", "dask://host:0", "dask://host:65536", "dask-local:0",
                                  "dask-local:", "dask-local:two", "ray://host:1", "tcp://host:1", "dask://a b:1"])
def test_bad_executor_specs_are_refused_in_one_line(text):
    with pytest.raises(ValueError, match="executor must be local, dask://HOST:PORT or dask-local:N") as error:
        parse_executor(text)
    assert "\n" not in str(error.value)


@pytest.fixture(scope="module")
def local_results(tmp_path_factory) -> dict:
    out = tmp_path_factory.mktemp("local")
    learned = learn.run(LEARN, out=out / "learn", workers=2)
    evaluated = evaluate.run(POLICY, flights=4, seed=100, out=out / "evaluate", workers=2)
    return {"learned": learned, "evaluated": evaluated, "out": out}


def assert_same_runs(out, local_results) -> None:
    for name in ("learn/rollouts.csv", "learn/distribution.csv", "learn/learn.md", "evaluate/evaluate.csv",
                 "evaluate/evaluate.md"):
        assert (out / name).read_bytes() == (local_results["out"] / name).read_bytes(), name


def test_learn_and_evaluate_on_a_dask_local_cluster_equal_the_local_pool(tmp_path, local_results):
    learned = learn.run(LEARN, out=tmp_path / "learn", executor="dask-local:2")
    evaluated = evaluate.run(POLICY, flights=4, seed=100, out=tmp_path / "evaluate", executor="dask-local:2")
    assert learned == local_results["learned"]
    assert evaluated == local_results["evaluated"]
    assert_same_runs(tmp_path, local_results)


def test_workers_of_a_running_scheduler_get_one_blas_thread_and_equal_results(tmp_path, local_results):
    """As ``dask worker`` on another machine would start: no BLAS setting of ours, until the plugin."""
    bare = {name: "" for name in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS", "MUJOCO_GL")}
    cluster_options = {"n_workers": 2, "threads_per_worker": 1, "processes": True, "dashboard_address": None}

    def loaded_blas_threads() -> list[int]:
        # Nested, so pickled by value: the worker imports none of tauhil to run it.  It loads
        # SciPy's OpenBLAS, as a rollout's dependency could: NumPy's was loaded when the
        # worker started, before the cluster's environment reached it.
        import scipy.linalg  # noqa: F401
        import threadpoolctl

        return [pool["num_threads"] for pool in threadpoolctl.threadpool_info() if pool["user_api"] == "blas"]

    with dask.config.set({"distributed.nanny.pre-spawn-environ": {}}), \
            LocalCluster(**cluster_options, env=bare) as cluster, Client(cluster) as observer:
        before = observer.run(loaded_blas_threads)
        if (os.cpu_count() or 1) > 1:  # a bare worker's OpenBLAS takes every core
            assert all(max(threads) > 1 for threads in before.values()), before
        address = cluster.scheduler_address.removeprefix("tcp://")
        learned = learn.run(LEARN, out=tmp_path / "learn", executor=f"dask://{address}")
        evaluated = evaluate.run(POLICY, flights=4, seed=100, out=tmp_path / "evaluate", executor=f"dask://{address}")
        after = observer.run(loaded_blas_threads)
        assert all(threads and set(threads) == {1} for threads in after.values()), (before, after)
        assert set(observer.run(lambda: os.environ["MUJOCO_GL"]).values()) <= {"egl", "osmesa"}
    assert learned == local_results["learned"] and evaluated == local_results["evaluated"]
    assert_same_runs(tmp_path, local_results)


def test_dask_local_workers_get_the_clients_gl_backend_and_cache_switch(monkeypatch):
    monkeypatch.setenv("TAUHIL_CACHE", "off")
    with executor_or_local("dask-local:1", 1) as pool:
        got = pool._client.run(lambda: {name: os.environ.get(name) for name in
                                        ("MUJOCO_GL", "TAUHIL_CACHE", "OPENBLAS_NUM_THREADS")})
    assert list(got.values()) == [{"MUJOCO_GL": os.environ["MUJOCO_GL"], "TAUHIL_CACHE": "off",
                                   "OPENBLAS_NUM_THREADS": "1"}]


def test_dask_local_workers_are_forks_of_a_fork_server_started_with_sigint_ignored():
    """studies.executors.start_forkserver: each worker's parent is the fork server (with
    "spawn" it would be this process, where the nannies run), and Ctrl-C is left to the
    client."""
    import multiprocessing.forkserver
    import signal

    with executor_or_local("dask-local:2", 2) as pool:
        got = pool._client.run(lambda: (os.getppid(), signal.getsignal(signal.SIGINT) is signal.SIG_IGN))
        server = multiprocessing.forkserver._forkserver._forkserver_pid
    assert server is not None and list(got.values()) == [(server, True)] * 2


def test_the_study_command_runs_on_a_dask_local_cluster(tmp_path):
    done = subprocess.run([sys.executable, "-m", "tauhil", "study", "fps", "--executor", "dask-local:2", "--out",
                           str(tmp_path), "--quiet"], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert "| 25 FPS |" in done.stdout and (tmp_path / "study-fps" / "fps.png").stat().st_size > 0
    rows = (tmp_path / "study-fps" / "fps.csv").read_text().splitlines()
    assert len(rows) == 1 + 3 * 3 and np.isfinite(float(rows[1].split(",")[-2]))


def test_an_unreachable_scheduler_is_one_line_and_exit_2(tmp_path, monkeypatch, capsys):
    from studies import executors
    from tauhil import cli

    monkeypatch.setattr(executors, "CONNECT_TIMEOUT_S", 1)  # nothing listens on the discard port
    code = cli.main(["evaluate", "--tau-cr", "0.24", "--my", "8", "--flights", "1", "--executor",
                     "dask://127.0.0.1:9", "--out", str(tmp_path), "--quiet"])
    err = capsys.readouterr().err.strip()
    assert code == 2
    assert err.startswith("tauhil evaluate: error: cannot reach the Dask scheduler at tcp://127.0.0.1:9")
    assert len(err.splitlines()) == 1


@pytest.mark.parametrize("command", [["learn"], ["evaluate", "--tau-cr", "0.2", "--my", "5"], ["study", "fps"]])
def test_a_bad_executor_on_the_command_line_is_one_line_and_exit_2(command):
    done = subprocess.run([sys.executable, "-m", "tauhil", *command, "--executor", "ray://head:6379"],
                          capture_output=True, text=True, timeout=60)
    assert done.returncode == 2 and "executor must be local, dask://HOST:PORT or dask-local:N" in done.stderr
    assert len(done.stderr.strip().splitlines()) == 1


def test_ctrl_c_stops_a_dask_local_learn_with_its_plots_and_one_line(tmp_path):
    """Ctrl-C reaches the terminal's whole process group, the cluster's workers too."""
    import signal
    import time

    done = subprocess.Popen([sys.executable, "-m", "tauhil", "learn", "--episodes", "200", "--fps", "25",
                             "--tau-source", "refine3", "--executor", "dask-local:2", "--out", str(tmp_path),
                             "--quiet"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)
    try:
        deadline = time.monotonic() + 120
        while not (tmp_path / "rollouts.csv").exists() and time.monotonic() < deadline:
            time.sleep(0.1)
        os.killpg(done.pid, signal.SIGINT)
        _, err = done.communicate(timeout=60)
    finally:
        if done.poll() is None:
            os.killpg(done.pid, signal.SIGKILL)
    assert done.returncode == 130 and err.strip() == "tauhil: interrupted"
    assert (tmp_path / "convergence.png").stat().st_size > 0 and (tmp_path / "rewards.png").stat().st_size > 0
