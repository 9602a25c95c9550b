"""Benchmark: EPHE learning runs, compared in one run; exits 1 when a target is missed.

Each run is one ``tauhil learn`` process (20 episodes x 8 rollouts at the thesis's
conditions: 3 m/s, 90 deg, 100 FPS, tau from ``--tau-source``), timed end to end with
its start-up, pool and plots.  Ratios come from runs made one after another in this
invocation, so that they share the machine's load; with ``--repeats`` above 1 each
comparison is made that many times, alternating, and the median ratio is printed.  The
targets are on wall time; each run's CPU time (user + system, of the command and of every
process it started, a LocalCluster's fork server and its workers among them: this
process adopts them, adopt_orphans) is printed beside it, and its ratio too, as the
figure that other processes on the machine disturb least.

  cache    2 workers with the worker-lifetime caches (sim.cache) against TAUHIL_CACHE=off,
           which rebuilds the model and renderer every rollout: target >= 1.8x
  workers  1 worker against 2, and the parallel efficiency t1 / (2 t2) (printed)
  dask     a Dask LocalCluster of 2 workers (--executor dask-local:2, its start-up
           included) against the local pool of 2: target overhead <= 10 %
  realism  a learning run on the realistic simulator (the default: launched from hover,
           the HM01B0's sub-frames) against one on the first simulator (--idealised):
           what the realism costs, printed
  study    tauhil study conditions over the full grid (V x phi x the four tau sources,
           10 episodes, 30 flights) on 2 workers, on the first simulator: target <= 600 s
           (it takes minutes: only with --parts study)

The cache, workers, dask and study comparisons fly the first simulator (--idealised),
where their targets were set: they measure the executors and caches, whose fixed costs
the realistic simulator's longer rollouts (150 frames from hover, several sub-frames a
frame) would hide.

The estimators fly without the IMU's corrections unless ``--imu corrected``: so did the
first version, whose runs set the targets, and on the first simulator the camera never
turns, so refine3's homography warp (reference.imu) would only cost time there (the
grid takes 1.8x as long with it).

    .venv/bin/python bench/learn.py [--tau-source refine3] [--imu corrected|ignored]
                                    [--parts cache workers dask realism study] [--repeats 3]
"""

from __future__ import annotations

import argparse
import ctypes
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time

CACHE_RATIO_TARGET = 1.8
DASK_OVERHEAD_TARGET = 0.10
STUDY_TARGET_S = 600.0
PR_SET_CHILD_SUBREAPER = 36  # prctl(2), linux/prctl.h
PARTS = ("cache", "workers", "dask", "realism", "study")


def children_cpu_s() -> float:
    """CPU time [s], user and system, of every finished child process so far."""
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def adopt_orphans() -> bool:
    """Become the subreaper of the commands run here (prctl PR_SET_CHILD_SUBREAPER): a
    process that outlives its command, as a Dask LocalCluster's fork server does by the
    moment it takes to exit after the command, then comes to this process, which reaps it
    (reap_orphans) with the workers it reaped, so that their CPU time counts.  False where
    Linux's prctl is not there."""
    try:
        prctl = ctypes.CDLL(None, use_errno=True).prctl
    except (AttributeError, OSError):
        return False
    return prctl(PR_SET_CHILD_SUBREAPER, 1, 0, 0, 0) == 0


def reap_orphans() -> None:
    """Wait for every child left (the commands' orphans, once they exit)."""
    while True:
        try:
            os.waitpid(-1, 0)
        except ChildProcessError:
            return


def timed(arguments: list[str], environ: dict | None = None) -> tuple[float, float]:
    """Wall and CPU time [s] of one tauhil command, writing to a scratch folder: the wall
    time until the command exits, the CPU time of it and of every process it started."""
    with tempfile.TemporaryDirectory() as out:
        cpu, start = children_cpu_s(), time.perf_counter()
        subprocess.run([sys.executable, "-m", "tauhil", *arguments, "--out", out, "--quiet"], check=True,
                       stdout=subprocess.DEVNULL, env={**os.environ, **(environ or {})})
        wall = time.perf_counter() - start
        reap_orphans()
        return wall, children_cpu_s() - cpu


def learn(args, workers: int = 2, executor: str = "local", cache: bool = True,
          idealised: bool = True) -> tuple[float, float]:
    """One timed ``tauhil learn`` run with these workers, executor, cache and realism; prints and returns its wall and CPU time [s]."""
    wall, cpu = timed(["learn", "--episodes", str(args.episodes), "--tau-source", args.tau_source, "--workers",
                       str(workers), "--executor", executor, "--imu", args.imu, *(["--idealised"] if idealised else [])],
                      {"TAUHIL_CACHE": "on" if cache else "off"})
    label = f"{executor if executor != 'local' else f'{workers} local worker' + 's' * (workers > 1)}, " \
            f"cache {'on' if cache else 'off'}, {'idealised' if idealised else 'realistic'}"
    print(f"  learn, {label:<52} {wall:7.1f} s  ({wall / (args.episodes * 8):.3f} s per rollout), CPU {cpu:6.1f} s",
          flush=True)
    return wall, cpu


def compare(args, slow: dict, fast: dict) -> tuple[float, float]:
    """Medians over --repeats of slow / fast in wall and in CPU time, each pair of runs made
    one after the other."""
    walls, cpus = [], []
    for _ in range(args.repeats):
        slow_wall, slow_cpu = learn(args, **slow)
        fast_wall, fast_cpu = learn(args, **fast)
        walls.append(slow_wall / fast_wall)
        cpus.append(slow_cpu / fast_cpu)
    return statistics.median(walls), statistics.median(cpus)


def verdict(met: bool) -> str:
    """``met`` or ``NOT met``, as the figures print it."""
    return "met" if met else "NOT met"


def main() -> int:
    """Run the comparisons; exit 1 when a target is missed."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tau-source", default="refine3")
    parser.add_argument("--episodes", type=int, default=20)
    parser.add_argument("--imu", choices=("corrected", "ignored"), default="ignored",
                        help="what the estimators do with the IMU (tauhil learn --imu; default ignored, as the "
                             "first version, whose runs set the targets)")
    parser.add_argument("--parts", nargs="+", choices=PARTS, default=["cache", "workers", "dask", "realism"])
    parser.add_argument("--repeats", type=int, default=3, help="pairs per comparison (default 3)")
    args = parser.parse_args()
    adopt_orphans()
    print(f"EPHE, {args.episodes} episodes x 8 rollouts, tau from {args.tau_source}, IMU {args.imu}; "
          f"on {os.cpu_count()} cores", flush=True)
    met = []
    if "cache" in args.parts:
        ratio, cpu = compare(args, {"cache": False}, {})
        print(f"cache: {ratio:.2f}x faster with it (CPU time {cpu:.2f}x); target >= {CACHE_RATIO_TARGET}x: "
              f"{verdict(ratio >= CACHE_RATIO_TARGET)}")
        met.append(ratio >= CACHE_RATIO_TARGET)
    if "workers" in args.parts:
        speedup, cpu = compare(args, {"workers": 1}, {})
        print(f"workers: 2 are {speedup:.2f}x faster than 1; parallel efficiency {speedup / 2:.0%} "
              f"(CPU time of 1 against 2: {cpu:.2f}x)")
    if "dask" in args.parts:
        ratio, cpu = compare(args, {"executor": "dask-local:2"}, {})
        overhead = ratio - 1.0
        print(f"dask: LocalCluster overhead {overhead:+.1%} against the local pool (CPU time {cpu - 1:+.1%}); "
              f"target <= {DASK_OVERHEAD_TARGET:.0%}: {verdict(overhead <= DASK_OVERHEAD_TARGET)}")
        met.append(overhead <= DASK_OVERHEAD_TARGET)
    if "realism" in args.parts:
        ratio, cpu = compare(args, {"idealised": False}, {})
        print(f"realism: a learning run takes {ratio:.2f}x as long on the realistic simulator (CPU time {cpu:.2f}x)")
    if "study" in args.parts:
        wall, cpu = timed(["study", "conditions", "--tau-sources", "truth", "thesis", "centered", "refine3",
                      "--episodes", "10", "--flights", "30", "--workers", "2", "--idealised", "--imu", args.imu])
        print(f"study conditions, full grid: {wall:.0f} s (CPU {cpu:.0f} s); target <= {STUDY_TARGET_S:.0f} s: "
              f"{verdict(wall <= STUDY_TARGET_S)}")
        met.append(wall <= STUDY_TARGET_S)
    return 0 if all(met) else 1


if __name__ == "__main__":
    sys.exit(main())
