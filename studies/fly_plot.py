"""tau.png: a flight's estimates against truth (thesis Fig. 3.8 style), and its optical flow.

``plot_tau`` draws it in this process.  ``PlotProcess`` draws it in a process of its own,
started first (tauhil fly starts it before its own imports): there it imports matplotlib
(about 0.4 s of CPU) at niceness 19 on the core that the flight leaves to the device,
instead of in a thread that would take turns with the flight for the interpreter, and it
draws while the flight simulates the flip and the perch.  It reads one JSON document on
its standard input, {"path", "title", "estimator", "tau_cr_s", "columns"}, where columns
maps each of COLUMNS to a list of numbers (NaN for none), writes the PNG, says ``drawn``
on its standard output and exits 0.  Should it fail, the flight draws the plot itself
(the same figure, and any error it raises), so tau.png is never lost; it ignores SIGINT,
so that a flight stopped by Ctrl-C still gets its plot.

    python -m studies.fly_plot < job.json
"""

from __future__ import annotations

import json
import os
import select
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np

from studies.errors import TAU_BAND_S
from studies.output import figure

COLUMNS = ("t_ref_s", "tau_true_at_ref_s", "ref_tau_s", "dev_tau_s", "of_x_true_per_s", "ref_of_x_per_s",
           "dev_of_x_per_s", "of_y_true_per_s", "ref_of_y_per_s", "dev_of_y_per_s")  # frames.csv's
DRAWN = b"drawn\n"  # the child's one line, once the PNG is written
PLOT_TIMEOUT_S = 60.0  # a plot takes about 0.2 s; beyond this the child is stopped and the flight draws it
NICENESS = 19  # the child's: it imports while the flight runs, and must not delay the device's answers


def column(rows: list[dict], key: str) -> np.ndarray:
    """One column of the rows as floats, NaN where a row has no value."""
    return np.array([r.get(key) if r.get(key) is not None else np.nan for r in rows], dtype=float)


def title(options) -> str:
    """The plot's title: the flight's conditions."""
    return (f"tau at {options.fps} FPS, L = {options.period_m} m, V = {options.speed_m_s} m/s, "
            f"{options.angle_deg}°")


def job(rows: list[dict], path: Path, options) -> dict:
    """What the plot needs from a flight, as the JSON document PlotProcess sends."""
    return {"path": str(path), "title": title(options), "estimator": options.estimator,
            "tau_cr_s": options.tau_cr_s, "columns": {key: column(rows, key).tolist() for key in COLUMNS}}


def plot_tau(rows: list[dict], path: Path, options) -> None:
    """tau.png from the flight's rows, drawn in this process (see draw)."""
    draw(job(rows, path, options))


def draw(spec: dict) -> None:
    """Top: true tau with a ±0.05 s band, the reference's and the device's estimates, and
    tau_cr.  Bottom: optical flow, truth and estimates.  Both against time [s]."""
    c = {key: np.asarray(values, dtype=float) for key, values in spec["columns"].items()}
    t, truth = c["t_ref_s"], c["tau_true_at_ref_s"]
    margins = {"left": 0.1, "right": 0.98, "top": 0.95, "bottom": 0.08, "hspace": 0.12}
    with figure(Path(spec["path"]), margins=margins, nrows=2, ncols=1, figsize=(7.5, 6.5),
                sharex=True) as (fig, (ax_tau, ax_of)):
        ax_tau.fill_between(t, truth - TAU_BAND_S, truth + TAU_BAND_S, color="tab:blue", alpha=0.15,
                            label=f"truth ±{TAU_BAND_S} s")
        ax_tau.plot(t, truth, color="tab:blue", label="truth")
        ax_tau.plot(t, c["ref_tau_s"], ".", color="tab:green", label=f"reference ({spec['estimator']})")
        ax_tau.plot(t, c["dev_tau_s"], "x", color="tab:red", markersize=4, label="device")
        ax_tau.axhline(spec["tau_cr_s"], color="grey", linestyle="--", linewidth=0.8, label="tau_cr")
        ax_tau.set_ylabel("time to contact tau [s]")
        ax_tau.set_ylim(0, max(1.0, float(np.nanmax(truth)) * 1.1) if np.isfinite(truth).any() else 1.0)
        ax_tau.legend(fontsize=8)
        ax_tau.set_title(spec["title"])
        for axis, colour in (("x", "tab:blue"), ("y", "tab:orange")):
            ax_of.plot(t, c[f"of_{axis}_true_per_s"], color=colour, label=f"OF{axis} truth")
            ax_of.plot(t, c[f"ref_of_{axis}_per_s"], ".", color=colour, label=f"OF{axis} reference")
            ax_of.plot(t, c[f"dev_of_{axis}_per_s"], "x", color=colour, markersize=4, label=f"OF{axis} device")
        ax_of.set_xlabel("time [s]")
        ax_of.set_ylabel("optical flow [1/s]")
        ax_of.legend(fontsize=7, ncol=3)


class PlotProcess:
    """``python -m studies.fly_plot``, started now so that it is ready when the flight ends."""

    def __init__(self) -> None:
        try:
            # -P: this process's own studies package, not a folder of that name in the working directory
            self.child = subprocess.Popen([sys.executable, "-P", "-m", "studies.fly_plot"], stdin=subprocess.PIPE,
                                          stdout=subprocess.PIPE, stderr=subprocess.DEVNULL)
        except OSError:
            self.child = None
        self.sent = False

    def send(self, rows: list[dict], path: Path, options) -> None:
        """Hand the child the flight's rows; it draws ``path`` meanwhile."""
        if self.child is None or self.sent:
            return
        self.sent = True
        try:
            self.child.stdin.write(json.dumps(job(rows, path, options)).encode())
            self.child.stdin.close()
        except OSError:  # the child is gone: finish() draws the plot here
            pass

    def finish(self, rows: list[dict], path: Path, options) -> None:
        """Wait for the child's plot (sending the rows now if not yet sent); draw it here
        when the child could not."""
        self.send(rows, path, options)
        if not self.wait():
            plot_tau(rows, path, options)

    def wait(self) -> bool:
        """True when the child drew its plot (it says so on its standard output: waiting for
        that line is exact, where Popen.wait's polling would add up to 50 ms)."""
        if self.child is None or not self.sent:
            return False
        ready, _, _ = select.select([self.child.stdout], [], [], PLOT_TIMEOUT_S)
        drawn = bool(ready) and self.child.stdout.readline() == DRAWN
        self.child.stdout.close()  # after its line the child only exits: close() reaps it
        self.close()
        return drawn

    def close(self) -> None:
        """Reap the child; stop it first if it never got a job or is still drawing one that
        wait() gave up on (a flight that ended without a plot)."""
        if self.child is None:
            return
        if self.child.poll() is None and not (self.sent and self.child.stdout.closed):
            self.child.kill()
        self.child.wait()
        for pipe in (self.child.stdin, self.child.stdout):
            pipe.close()


def main() -> int:
    """Draw the plot that the JSON document on standard input asks for."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the flight handles Ctrl-C, and still wants its plot
    os.nice(NICENESS)  # the device in the loop, on the same core, comes first
    from studies.output import pyplot

    pyplot()  # imported while the flight runs
    text = sys.stdin.read()
    if not text:  # the flight ended without asking for a plot
        return 0
    draw(json.loads(text))  # Python's JSON: NaN stands for a missing value
    sys.stdout.buffer.write(DRAWN)
    sys.stdout.flush()
    return 0


if __name__ == "__main__":
    os._exit(main())  # the PNG is written and closed: skip the teardown (0.13 s with matplotlib loaded)
