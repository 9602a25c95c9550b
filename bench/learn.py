"""Benchmark: the wall time of one EPHE learning run (prints figures; asserts nothing).

20 episodes x 8 rollouts, ``--workers`` local processes, at the thesis's conditions
(3 m/s, 90 deg, 100 FPS), with the trigger's tau from ``--tau-source`` (truth: no
rendering; an estimator: rendered frames through it).  One run, timed end to end
(process start-up included), against the 5-minute target.

    .venv/bin/python bench/learn.py [--tau-source truth] [--workers 2]
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time

TARGET_S = 300.0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tau-source", default="truth")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--episodes", type=int, default=20)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as out:
        start = time.perf_counter()
        subprocess.run([sys.executable, "-m", "tauhil", "learn", "--episodes", str(args.episodes), "--workers",
                        str(args.workers), "--tau-source", args.tau_source, "--out", out, "--quiet"], check=True,
                       stdout=subprocess.DEVNULL)
        wall = time.perf_counter() - start
    rollouts = args.episodes * 8
    print(f"EPHE, {args.episodes} episodes x 8 rollouts, tau from {args.tau_source}, {args.workers} workers")
    print(f"wall time {wall:.1f} s ({wall / rollouts:.2f} s per rollout); target < {TARGET_S:.0f} s: "
          f"{'met' if wall < TARGET_S else 'NOT met'}")


if __name__ == "__main__":
    main()
