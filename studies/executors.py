"""Running rollouts in parallel: a local process pool, a Dask cluster, or any executor.

``--executor`` (and ``executor=`` from Python) names where rollouts run:

* ``local`` (the default): a pool of ``--workers`` local processes, started with
  "spawn" (MuJoCo's GL context and BLAS's threads do not survive a fork), or this
  process when workers is 1;
* ``dask://HOST:PORT``: the workers of a running Dask scheduler (``dask scheduler``,
  then ``dask worker tcp://HOST:PORT`` on each machine, with tauhil and the GL
  libraries installed there);
* ``dask-local:N``: a ``distributed.LocalCluster`` of N worker processes on this machine,
  one thread each, started for the run and stopped after it.  Its nannies start the
  workers from multiprocessing's fork server, which this process starts before it
  imports ``distributed`` itself (start_forkserver).

From Python, ``executor=`` also takes any object with ``submit(fn, *args) -> Future``
(a ``concurrent.futures`` pool, Dask's ``Client.get_executor()``); it is used as it is.

Dask workers get what tauhil's own processes get (WorkerSetup, a worker plugin, and for
dask-local the workers' start-up environment): one BLAS thread (tauhil/__init__.py says
why), MUJOCO_GL (the client's for dask-local; on remote workers their own choice, by
their own GL libraries, as sim/__init__.py makes it), and TAUHIL_CACHE.  A Dask worker
keeps its models and renderers across the tasks it runs, as a local one does: tasks run
in one thread per worker, and sim.cache keeps them per thread.

The functions submitted are top-level and take plain data, so they pickle.
"""

from __future__ import annotations

import multiprocessing
import os
import re
import signal
import threading
from concurrent.futures import ProcessPoolExecutor
from contextlib import contextmanager, nullcontext
from dataclasses import dataclass

from studies.rollout import rollout

EXECUTOR_FORMS = "local, dask://HOST:PORT or dask-local:N"
BLAS_SETTINGS = {"OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
FORWARDED = ("TAUHIL_CACHE", "TAUHIL_KERNEL")  # tauhil's own switches, as the client has them
CONNECT_TIMEOUT_S = 10  # to reach a scheduler: a live one answers in milliseconds
# What a LocalCluster started for a run changes in Dask's configuration: its servers'
# periodic work.  Every wake-up of a worker's event loop takes the GIL from the rollout
# in its task thread, and the scheduler and the nannies share the client's process, and
# the machine's cores, with the workers.  An idle cluster of 2 took 8 % of a core with
# Dask's defaults (the client's process 3.9 %, each worker about 2 %), 1.2 % with these.
LOCAL_CLUSTER_CONFIG = {
    "distributed.worker.profile.enabled": False,  # samples every thread's stack each 10 ms; nobody reads it
    "distributed.admin.tick.interval": "1s",  # each server's event-loop watchdog, 20 ms by default
    "distributed.admin.system-monitor.interval": "5s",  # psutil's host metrics, 0.5 s by default
    "distributed.worker.memory.monitor-interval": "1s",  # the nannies' memory checks, 0.1 s by default
    "distributed.scheduler.work-stealing": False,  # equal rollouts, queued on the scheduler: nothing to balance
    "distributed.worker.multiprocessing-method": "forkserver",  # start_forkserver says why
}
FORKSERVER_PRELOAD = ("distributed", "studies.rollout")  # what every dask-local worker imports first
M_TRIM_THRESHOLD, M_MMAP_THRESHOLD = -1, -3  # glibc's mallopt parameters (malloc.h)
HEAP_THRESHOLD_BYTES = 32 << 20  # glibc's own ceiling for its adaptive mmap threshold on 64-bit


@dataclass(frozen=True)
class ExecutorSpec:
    """Where rollouts run: kind "local", "dask" (address) or "dask-local" (workers)."""

    kind: str
    address: str = ""
    workers: int = 0


def parse_executor(text: str) -> ExecutorSpec:
    """``local``, ``dask://HOST:PORT`` or ``dask-local:N``; ValueError (one line) otherwise."""
    text = text.strip()
    if text == "local":
        return ExecutorSpec("local")
    match = re.fullmatch(r"dask://([A-Za-z0-9_.\-]+|\[[0-9A-Fa-f:.]+\]):(\d{1,5})", text)
    if match and 0 < int(match.group(2)) < 65536:
        return ExecutorSpec("dask", address=f"tcp://{match.group(1)}:{match.group(2)}")
    match = re.fullmatch(r"dask-local:(\d+)", text)
    if match and int(match.group(1)) >= 1:
        return ExecutorSpec("dask-local", workers=int(match.group(1)))
    raise ValueError(f"executor must be {EXECUTOR_FORMS} (N >= 1, a port in 1-65535), got {text!r}")


def executor_argument(text: str) -> ExecutorSpec:
    """parse_executor for argparse's ``type=``: a bad spec is a usage error."""
    import argparse

    try:
        return parse_executor(text)
    except ValueError as error:
        raise argparse.ArgumentTypeError(str(error)) from None


def worker_environment(local: bool) -> dict:
    """The variables a Dask worker gets: one BLAS thread, tauhil's switches and, on this
    machine, the client's MUJOCO_GL."""
    environ = dict(BLAS_SETTINGS)
    environ.update({name: os.environ[name] for name in FORWARDED if name in os.environ})
    if local and os.environ.get("MUJOCO_GL"):
        environ["MUJOCO_GL"] = os.environ["MUJOCO_GL"]
    return environ


def apply_worker_settings(environ: dict) -> dict:
    """In a worker: set ``environ`` where the worker has not set it itself, hold BLAS to
    the threads it says (NumPy may be loaded already: Dask imports it), and let sim pick
    the GL backend before MuJoCo loads.  Returns what the worker then has."""
    for name, value in environ.items():
        if not os.environ.get(name):  # unset or empty: BLAS libraries treat both alike
            os.environ[name] = value
    from threadpoolctl import threadpool_limits

    threadpool_limits(int(os.environ["OPENBLAS_NUM_THREADS"]), user_api="blas")  # stays in force
    keep_frames_on_the_heap()
    import sim  # noqa: F401  (chooses MUJOCO_GL unless set)

    return {name: os.environ.get(name) for name in (*environ, "MUJOCO_GL")}


def keep_frames_on_the_heap() -> bool:
    """Let glibc keep freed frame-sized arrays for reuse, as it does by default.

    Dask's nanny starts workers with MALLOC_TRIM_THRESHOLD_=65536, and setting it stops
    glibc from raising its mmap threshold adaptively: every array over 128 kB (a float64
    frame is 200 kB) is then mapped and unmapped anew, and its pages faulted in again.
    That cost a rendered rollout 30 % of a core in system time (measured with a
    LocalCluster on 2 cores).  Returns False where there is no glibc mallopt."""
    import ctypes

    try:
        mallopt = ctypes.CDLL(None).mallopt
    except (AttributeError, OSError):
        return False
    kept = mallopt(M_MMAP_THRESHOLD, HEAP_THRESHOLD_BYTES)
    return bool(kept) and bool(mallopt(M_TRIM_THRESHOLD, 2 * HEAP_THRESHOLD_BYTES))


def worker_setup_plugin(environ: dict):
    """A Dask WorkerPlugin that applies ``environ`` on every worker, now and when it restarts."""
    from distributed import WorkerPlugin

    class WorkerSetup(WorkerPlugin):
        name = "tauhil-worker-setup"

        def __init__(self, settings: dict) -> None:
            self.settings = settings

        def setup(self, worker) -> None:
            apply_worker_settings(self.settings)

    return WorkerSetup(environ)


@contextmanager
def sigint_ignored():
    """Ignore SIGINT meanwhile, so that processes started meanwhile inherit that (across exec).

    Ctrl-C reaches every process in the terminal's group: a LocalCluster's workers would
    each print a KeyboardInterrupt traceback, while this process stops the cluster anyway."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


def start_forkserver(environ: dict) -> None:
    """Start multiprocessing's fork server for a LocalCluster's workers, now, in the
    workers' environment (``environ`` where this process has not set it) and with SIGINT
    ignored (sigint_ignored): it imports FORKSERVER_PRELOAD while this process imports
    ``distributed`` itself, on the other core, and each worker is then a fork of it.

    With Dask's default, "spawn", each nanny starts a fresh interpreter that imports
    ``distributed`` (0.5 s of CPU) after this process has; from a fork server started
    here the cluster of 2 was up 0.3-0.4 s sooner on 2 cores.  The server is a process
    of its own, single-threaded when it forks, so none of this process's threads (its
    event loop's among them) is copied into a worker, as "fork" would.  As the standard
    library's fork server always does, it lasts as long as this process and serves any
    later cluster; one already running is used as it is."""
    import multiprocessing.forkserver

    multiprocessing.get_context("forkserver").set_forkserver_preload(list(FORKSERVER_PRELOAD))
    unset = [name for name in environ if not os.environ.get(name)]
    os.environ.update({name: environ[name] for name in unset})
    try:
        with sigint_ignored():
            multiprocessing.forkserver.ensure_running()
    finally:
        for name in unset:
            del os.environ[name]


@contextmanager
def dask_executor(spec: ExecutorSpec):
    """A Dask client's executor for ``spec``, with the workers set up; closed after."""
    import logging

    local = spec.kind == "dask-local"
    environ = worker_environment(local)
    if local:
        start_forkserver(environ)  # before distributed's import here, which it then runs beside
    from distributed import Client, LocalCluster

    cluster = None
    try:
        if local:
            import dask

            with dask.config.set(LOCAL_CLUSTER_CONFIG), sigint_ignored():
                cluster = LocalCluster(n_workers=spec.workers, threads_per_worker=1, processes=True,
                                       dashboard_address=None, silence_logs=logging.ERROR, env=environ)
        try:
            client = Client(cluster if local else spec.address, timeout=CONNECT_TIMEOUT_S)
        except OSError as error:
            raise OSError(f"cannot reach the Dask scheduler at {spec.address}: {error}") from None
        with client:
            client.register_plugin(worker_setup_plugin(environ))
            # each worker imports what a rollout runs now, as a local pool's do (kept
            # referenced: Dask forgets the task of a future nobody holds)
            imports = [client.submit(import_rollouts, workers=[address], pure=False, allow_other_workers=False)
                       for address in client.scheduler_info()["workers"]]
            yield client.get_executor(pure=False)
            del imports
    finally:
        if cluster is not None:
            cluster.close()


def import_rollouts() -> None:
    """A worker's start-up task: import what a rollout runs (MuJoCo, the simulation, the
    reference: about 0.5 s of CPU)."""
    import studies.rollout  # noqa: F401


@contextmanager
def local_executor(workers: int):
    """A pool of ``workers`` spawned processes, or None (this process) for one worker.

    The workers start at once, each importing what a rollout needs, instead of at the
    first submit: meanwhile the caller readies its first tasks (learn's first sample
    imports scipy.special, about 0.3 s)."""
    if workers <= 1:
        yield None
        return
    with ProcessPoolExecutor(max_workers=workers, mp_context=multiprocessing.get_context("spawn")) as pool:
        for _ in range(workers):  # a spawning pool starts all its workers at its first submit
            pool.submit(import_rollouts)
        yield pool


def executor_or_local(executor, workers: int):
    """A context giving where to run: ``executor`` as it is if it has ``submit``; the one a
    spec names (a string or ExecutorSpec); else a local pool (None for 1 worker)."""
    if executor is None:
        return local_executor(workers)
    if hasattr(executor, "submit"):
        return nullcontext(executor)
    spec = parse_executor(executor) if isinstance(executor, str) else executor
    if spec.kind == "local":
        return local_executor(workers)
    return dask_executor(spec)


def map_in_order(fn, items, executor=None, progress=None) -> list:
    """[fn(item) for item in items], through ``executor`` when given, reporting each result."""
    results = []
    if executor is None:
        for item in items:
            results.append(fn(item))
            if progress is not None:
                progress(1)
        return results
    futures = [executor.submit(fn, item) for item in items]
    for future in futures:
        results.append(future.result())
        if progress is not None:
            progress(1)
    return results


def map_rollouts(specs, executor=None, progress=None) -> list[dict]:
    """Results of ``rollout`` for each spec, in the specs' order."""
    return map_in_order(rollout, specs, executor, progress)
