"""Running rollouts in parallel through any ``concurrent.futures``-style executor.

``map_rollouts(specs, workers, executor)`` runs ``studies.rollout.rollout`` over specs, in
order, reporting progress.  Without an executor it uses a local process pool of
``workers`` processes (started with "spawn": MuJoCo's GL context and BLAS's threads do
not survive a fork), or runs in this process when workers is 1.

Any object with ``submit(fn, *args) -> Future`` works as ``executor``, for example:

* Dask: ``distributed.Client(...).get_executor()``;
* Ray: a thin adapter whose ``submit(fn, *args)`` returns
  ``ray.remote(fn).remote(*args).future()``;
* ``concurrent.futures.ThreadPoolExecutor`` / ``ProcessPoolExecutor`` of your own.

The functions submitted are top-level and take plain data, so they pickle.
"""

from __future__ import annotations

import multiprocessing
from concurrent.futures import ProcessPoolExecutor
from contextlib import contextmanager, nullcontext

from studies.rollout import rollout


@contextmanager
def local_executor(workers: int):
    if workers <= 1:
        yield None
        return
    with ProcessPoolExecutor(max_workers=workers, mp_context=multiprocessing.get_context("spawn")) as pool:
        yield pool


def executor_or_local(executor, workers: int):
    """A context giving ``executor`` if one was passed, else a local pool (or None for 1 worker)."""
    return nullcontext(executor) if executor is not None else local_executor(workers)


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
