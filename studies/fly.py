"""``tauhil fly``: one closed-loop flight, with the device in the loop.

Data flows one way: the MuJoCo scene renders each frame (sim), the frame goes over the
real protocol to the device (hil: the built-in emulator on a loopback port by default,
or any device URL), the reference estimates the same frame on the host (reference),
the chosen tau drives the flip, and every frame is logged as it happens.

Outputs, in the run folder (format in docs/RUNS.md):
  frames.csv    one row per frame, written and flushed as the flight goes
  summary.json  accuracy, the run, the landing outcome and provenance
  tau.png       estimates against truth with a ±0.05 s band, and optical flow
  frames.npy    the frames themselves, with save_frames
"""

from __future__ import annotations

import csv
import json
import math
import platform
import signal
import subprocess
import sys
import tempfile
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from contextlib import contextmanager
from dataclasses import asdict, dataclass, field
from importlib import metadata
from pathlib import Path

import numpy as np

from hil import Device, LinkClosed
from reference import ESTIMATORS, Ema, estimate
from sim import params as P
from studies.device import EMA_ALPHA, TAU_CLAMP_S, connect
from sim.flight import FlightConfig, fly
from sim.model import CeilingPattern

RUN_FORMAT_VERSION = 1
TRIGGERS = ("device", "reference", "truth")
TAU_WINDOW_S = 1.0
TAU_BAND_S = 0.05
DEFAULT_TAU_CR_S, DEFAULT_MY_N_MM = P.DEFAULT_TAU_CR_S, P.DEFAULT_MY_N_MM

CSV_COLUMNS = [
    "index", "t_s", "depth_m", "vx_m_s", "vy_m_s", "vz_m_s", "tau_true_s", "of_x_true_per_s", "of_y_true_per_s",
    "roll_rad", "pitch_rad", "yaw_rad", "p_rad_s", "q_rad_s", "r_rad_s", "t_ref_s", "tau_true_at_ref_s",
    "ref_tau_s", "ref_of_x_per_s", "ref_of_y_per_s", "ref_valid", "ref_tau_filtered_s",
    "dev_tau_s", "dev_of_x_per_s", "dev_of_y_per_s", "dev_valid", "dev_tau_filtered_s", "dev_compute_us",
    "latency_ms", "retries", "loss", "tau_trigger_s",
]


@dataclass
class FlyOptions:
    device: str | None = None  # None: the built-in emulator on an ephemeral loopback port
    fps: int = 100
    pattern: str = "sine"
    period_m: float = 0.25
    speed_m_s: float = 3.0
    angle_deg: float = 90.0
    tau_cr_s: float = DEFAULT_TAU_CR_S
    my_n_mm: float = DEFAULT_MY_N_MM
    estimator: str = "thesis"
    trigger: str = "device"
    start: str = "tau0"
    d0_m: float = 2.0
    noise_sigma: float = 0.005
    seed: int = 0
    out: Path = field(default_factory=lambda: Path("runs/fly"))
    save_frames: bool = False
    view: bool = False  # MuJoCo's passive viewer, when a display exists

    def check(self) -> None:
        if self.estimator not in ESTIMATORS:
            raise ValueError(f"unknown estimator {self.estimator!r}; expected one of {', '.join(ESTIMATORS)}")
        if self.trigger not in TRIGGERS:
            raise ValueError(f"unknown trigger {self.trigger!r}; expected one of {', '.join(TRIGGERS)}")
        if not self.period_m > 0:
            raise ValueError(f"--L must be > 0 m, got {self.period_m}")

    def flight_config(self) -> FlightConfig:
        return FlightConfig(pattern=CeilingPattern(self.pattern, self.period_m), fps=self.fps,
                            speed_m_s=self.speed_m_s, angle_deg=self.angle_deg, tau_cr_s=self.tau_cr_s,
                            my_n_mm=self.my_n_mm, start=self.start, d0_m=self.d0_m, noise_sigma=self.noise_sigma,
                            seed=self.seed)


class BuiltInEmulator:
    """``tauhil emulate`` in a child process on an ephemeral loopback port.

    The device is its own process, as a real deck is its own machine, so the host's
    estimate of a frame runs beside the device's (see tauhil/__init__.py).  It starts at
    once and ``url()`` waits for it, so its start-up overlaps the model's.  It stops when
    this process closes the pipe to its standard input, or dies in any way.
    """

    def __init__(self) -> None:
        self.errors = tempfile.TemporaryFile()  # a file, not a pipe: a chatty child can never block on it
        self.process = subprocess.Popen(
            [sys.executable, "-m", "tauhil", "emulate", "--listen", "tcp://127.0.0.1:0", "--stop-with-stdin"],
            stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=self.errors, text=True,
            start_new_session=True)  # a terminal's Ctrl-C is for the flight, which then stops the emulator
        self.address: str | None = None

    def url(self) -> str:
        if self.address is None:
            line = self.process.stdout.readline().strip()
            if not line.startswith("listening on "):
                last = (self.stop().strip().splitlines() or ["no output"])[-1]
                raise RuntimeError(f"the built-in emulator did not start: {last}")
            self.address = line.removeprefix("listening on ")
        return self.address

    def stop(self) -> str:
        """Close its stdin and wait for it to stop; returns what it wrote to stderr."""
        try:
            self.process.communicate(timeout=10)
        except subprocess.TimeoutExpired:
            self.process.kill()
            self.process.communicate()
        if self.errors.closed:
            return ""
        self.errors.seek(0)
        text = self.errors.read().decode(errors="replace")
        self.errors.close()
        return text


def number(value: float) -> str:
    return "" if value is None else (f"{value:.9g}" if isinstance(value, float) else str(value))


class FlightLog:
    """frames.csv, written row by row and flushed, so an interrupted run keeps a valid log."""

    def __init__(self, path: Path) -> None:
        self.handle = path.open("w", newline="")
        self.writer = csv.writer(self.handle)
        self.writer.writerow(CSV_COLUMNS)
        self.rows: list[dict] = []

    def add(self, row: dict) -> None:
        self.rows.append(row)
        self.writer.writerow([number(row.get(c)) for c in CSV_COLUMNS])
        self.handle.flush()

    def close(self) -> None:
        self.handle.close()


def error_stats(rows: list[dict], key: str) -> dict:
    """tau error statistics [s] of ``key`` against truth at t_ref, over frames with true tau < 1 s."""
    errors = np.array([r[key] - r["tau_true_at_ref_s"] for r in rows
                       if r.get(key) is not None and math.isfinite(r[key]) and 0 < r["tau_true_at_ref_s"] < TAU_WINDOW_S])
    considered = sum(1 for r in rows if 0 < r["tau_true_at_ref_s"] < TAU_WINDOW_S and r["index"] > 0)
    if errors.size == 0:
        return {"n": 0, "n_window": considered}
    return {"n": int(errors.size), "n_window": considered, "max_abs_err_s": float(np.max(np.abs(errors))),
            "rms_err_s": float(np.sqrt(np.mean(errors ** 2))), "mean_err_s": float(np.mean(errors)),
            "within_band_fraction": float(np.mean(np.abs(errors) <= TAU_BAND_S))}


def versions() -> dict:
    import mujoco

    def version(name):
        try:
            return metadata.version(name)
        except metadata.PackageNotFoundError:
            return "unknown"

    return {"tauhil": version("tauhil"), "numpy": np.__version__, "mujoco": mujoco.__version__,
            "cflib": version("cflib"), "python": platform.python_version()}


def run(options: FlyOptions | None = None, progress=None, **overrides) -> dict:
    """Fly once and write the run folder; returns the summary.  ``progress(n)`` is told of frames."""
    options = options or FlyOptions(**overrides)
    options.check()
    config = options.flight_config()  # validates the flight's numbers before anything starts
    out = Path(options.out)
    out.mkdir(parents=True, exist_ok=True)
    emulator = BuiltInEmulator() if options.device is None else None
    try:
        return fly_logged(options, config, out, progress, lambda: emulator.url() if emulator else options.device)
    finally:
        if emulator is not None:
            emulator.stop()


class DeviceInTheLoop:
    """Every frame goes to the device and to the host's reference, and into the log.

    The device is connected once the model is built (``device_url()`` may wait for a
    device that is still starting).  The reference estimates each frame in a worker
    thread, beside the flight's stepping ahead and the next frame's render (NumPy and
    MuJoCo's renderer release the GIL); a frame's row is logged once its estimate is in:
    at the next frame, or at once when the reference drives the trigger.
    """

    def __init__(self, options: FlyOptions, out: Path, device_url, progress=None) -> None:
        self.options, self.out, self.device_url, self.progress = options, out, device_url, progress
        self.settings = ESTIMATORS[options.estimator]
        self.dt = 1.0 / options.fps
        self.ref_filter = Ema(EMA_ALPHA, clamp=TAU_CLAMP_S)
        self.reference = ThreadPoolExecutor(1, thread_name_prefix="reference")
        self.url: str | None = None
        self.device: Device | None = None
        self.log: FlightLog | None = None
        self.prev: tuple[np.ndarray, object] | None = None  # (frame, truth)
        self.n_frames = 0
        self.frames: list[np.ndarray] = []  # kept only with save_frames
        self.pending: tuple[dict, object] | None = None  # (row, future of its reference estimate)
        self.lost = 0
        self.first_frame_wall = self.last_frame_wall = None

    def connect(self) -> None:
        self.url = self.device_url()
        self.device = connect(self.url, self.options.estimator)
        self.log = FlightLog(self.out / "frames.csv")

    def tau_source(self, frame: np.ndarray, t_s: float, truth):
        """Send the frame, start its reference estimate, and return ``settle``: the flight
        steps ahead while the device computes, then calls it for the tau (sim.flight.TauSource)."""
        k = self.n_frames
        self.n_frames += 1
        self.first_frame_wall = self.first_frame_wall or time.perf_counter()
        self.last_frame_wall = time.perf_counter()
        if self.options.save_frames:
            self.frames.append(frame)
        row = truth_row(k, t_s, truth, self.prev[1] if self.prev else None, self.dt,
                        self.settings["scheme"] == "centered")
        try:
            finish = self.device.begin(frame, k, t_s)  # the device computes while the host estimates
        except LinkClosed as error:
            self.link_lost(row, error)
            raise
        future = None if self.prev is None else self.reference.submit(
            estimate, self.prev[0], frame, self.dt, **self.settings)
        self.prev = (frame, truth)

        def settle() -> float:  # called by the flight once it has stepped ahead to the next frame
            try:
                answer = finish()
            except LinkClosed as error:
                self.link_lost(row, error, future)
                raise
            row.update(latency_ms=answer.latency_s * 1e3, retries=answer.retries, loss=answer.loss or "")
            if answer.result is not None:
                r = answer.result
                row.update(dev_tau_s=r.tau_s, dev_of_x_per_s=r.of_x_per_s, dev_of_y_per_s=r.of_y_per_s,
                           dev_valid=int(r.valid), dev_tau_filtered_s=r.tau_filtered_s, dev_compute_us=r.compute_us)
            else:
                self.lost += 1
            self.complete_pending()
            self.pending = (row, future)
            if self.options.trigger == "reference":
                self.complete_pending()
            tau = {"truth": truth.tau_s, "reference": row.get("ref_tau_filtered_s"),
                   "device": row.get("dev_tau_filtered_s")}[self.options.trigger]
            tau = math.inf if tau is None or math.isnan(tau) else tau
            row["tau_trigger_s"] = tau  # the row is a dict: a pending row is logged with it
            return tau

        return settle

    def complete_pending(self) -> None:
        """Log the pending row with its reference estimate (filtered in frame order)."""
        if self.pending is None:
            return
        row, future = self.pending
        self.pending = None
        if future is not None:
            result = future.result()
            row.update(ref_tau_s=result.tau_s, ref_of_x_per_s=result.of_x_per_s,
                       ref_of_y_per_s=result.of_y_per_s, ref_valid=int(result.valid),
                       ref_tau_filtered_s=self.ref_filter.update(result.tau_s))
        self.log.add(row)
        if self.progress is not None:
            self.progress(1)

    def link_lost(self, row: dict, error: LinkClosed, future=None) -> None:
        """The frame in flight is logged as lost (after the one before it), and the run ends."""
        self.complete_pending()
        row.update(loss=f"link lost: {error}", tau_trigger_s=math.inf)
        self.lost += 1
        self.pending = (row, future)
        self.complete_pending()

    def close(self) -> None:
        if self.log is not None:
            self.complete_pending()
            self.log.close()
        if self.device is not None:
            self.device.close()
        self.reference.shutdown(wait=True)


def truth_row(k: int, t_s: float, truth, prev_truth, dt: float, centered: bool) -> dict:
    """A frame's row of frames.csv, as far as the truth goes (docs/RUNS.md)."""
    row = {"index": k, "t_s": t_s, "depth_m": truth.depth_m, "vx_m_s": truth.velocity_m_s[0],
           "vy_m_s": truth.velocity_m_s[1], "vz_m_s": truth.velocity_m_s[2], "tau_true_s": truth.tau_s,
           "of_x_true_per_s": truth.of_x_per_s, "of_y_true_per_s": truth.of_y_per_s,
           "roll_rad": truth.attitude_rpy_rad[0], "pitch_rad": truth.attitude_rpy_rad[1],
           "yaw_rad": truth.attitude_rpy_rad[2], "p_rad_s": truth.body_rates_rad_s[0],
           "q_rad_s": truth.body_rates_rad_s[1], "r_rad_s": truth.body_rates_rad_s[2]}
    # Truth at the instant the estimates refer to (the midpoint for the centred scheme).
    midpoint = centered and prev_truth is not None
    row["t_ref_s"] = t_s - 0.5 * dt if midpoint else t_s
    row["tau_true_at_ref_s"] = 0.5 * (truth.tau_s + prev_truth.tau_s) if midpoint else truth.tau_s
    return row


def fly_logged(options: FlyOptions, config: FlightConfig, out: Path, progress, device_url) -> dict:
    """The flight with the device in the loop, whatever drives the trigger, so that every
    run compares it with the reference; then the run folder's outputs.

    Ctrl-C (SIGINT, in the main thread) stops the flight at the next frame, so that the
    log ends on a whole row; a second Ctrl-C interrupts at once.  Either way the outputs
    are written and KeyboardInterrupt is raised.
    """
    loop = DeviceInTheLoop(options, out, device_url, progress)
    started = time.perf_counter()
    stop, flying = threading.Event(), threading.Event()
    result = None
    with stop_on_sigint(stop, flying):  # through the outputs too: Ctrl-C then cannot cut them short
        try:
            flying.set()
            on_ready = loop.connect  # the built-in emulator starts meanwhile: connect once the model is built
            if options.device is not None:  # a given device: a bad URL or an unreachable device fails first
                loop.connect()
                on_ready = None
            result = fly(config, loop.tau_source, view=options.view, on_ready=on_ready, should_stop=stop.is_set)
        except KeyboardInterrupt:
            stop.set()
        finally:
            flying.clear()
            summary = None
            loop.close()
            if loop.log is not None:  # None: the device never answered, so nothing was flown
                summary = write_outputs(options, config, loop, None if stop.is_set() else result,
                                        time.perf_counter() - started, stop.is_set(), out)
    if stop.is_set():
        raise KeyboardInterrupt
    return summary


@contextmanager
def stop_on_sigint(stop: threading.Event, flying: threading.Event):
    """While inside: SIGINT sets ``stop``; a second one while ``flying`` raises KeyboardInterrupt."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum, frame):
        if stop.is_set() and flying.is_set():
            raise KeyboardInterrupt
        stop.set()

    previous = signal.signal(signal.SIGINT, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


def write_outputs(options, config, loop: DeviceInTheLoop, result, wall_s: float, interrupted: bool,
                  out: Path) -> dict:
    """summary.json, frames.npy (with save_frames) and tau.png; returns the summary."""
    rows = loop.log.rows
    summary = build_summary(options, config, loop.url, rows, result, wall_s, loop.lost, interrupted, loop.device)
    if len(rows) > 1:  # steady state: render, estimate, device, control and physics per frame
        span = loop.last_frame_wall - loop.first_frame_wall
        summary["run"]["frames_per_s"] = (len(rows) - 1) / span if span > 0 else None
    (out / "summary.json").write_text(json.dumps(summary, indent=2, default=str) + "\n")
    if loop.frames:
        np.save(out / "frames.npy", np.stack(loop.frames), allow_pickle=False)
    if rows:
        plot_tau(rows, out / "tau.png", options)
    return summary


def build_summary(options, config, url, rows, result, wall_s, lost, interrupted, device) -> dict:
    differences = [abs(r["dev_tau_s"] - r["ref_tau_s"]) for r in rows
                   if r.get("dev_tau_s") is not None and r.get("ref_tau_s") is not None
                   and math.isfinite(r["dev_tau_s"]) and math.isfinite(r["ref_tau_s"])]
    sim_s = result.sim_time_s if result else (rows[-1]["t_s"] if rows else 0.0)
    return {
        "format_version": RUN_FORMAT_VERSION,
        "interrupted": interrupted,
        "accuracy": {"window": f"true tau < {TAU_WINDOW_S} s", "reference": error_stats(rows, "ref_tau_s"),
                     "device": error_stats(rows, "dev_tau_s"),
                     "max_abs_device_minus_reference_s": max(differences) if differences else None},
        "run": {"frames": len(rows), "frames_lost": lost, "device": url,
                "link_events": [asdict(e) for e in device.events],
                "wall_time_s": wall_s, "sim_time_s": sim_s,
                "real_time_factor": sim_s / wall_s if wall_s > 0 else None,
                "trigger_s": result.trigger_s if result else None,
                "trigger_tau_true_s": result.trigger_tau_true_s if result else None,
                "outcome": result.outcome.as_dict() if result else None},
        "provenance": {"versions": versions(), "seed": options.seed,
                       "options": {k: str(v) if isinstance(v, Path) else v for k, v in asdict(options).items()},
                       "flight": {"fps": config.fps, "steps_per_frame": config.steps_per_frame,
                                  "start_depth_m": config.start_depth_m,
                                  "velocity_m_s": [float(v) for v in config.velocity_m_s],
                                  "pattern": asdict(config.pattern), "ceiling_m": config.ceiling_m,
                                  "ema_alpha": EMA_ALPHA, "tau_clamp_s": list(TAU_CLAMP_S)}},
    }


def plot_tau(rows: list[dict], path: Path, options: FlyOptions) -> None:
    """Estimates against truth (thesis Fig. 3.8 style) with a ±0.05 s band, and optical flow."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    def column(key):
        return np.array([r.get(key) if r.get(key) is not None else np.nan for r in rows], dtype=float)

    t, truth = column("t_ref_s"), column("tau_true_at_ref_s")
    fig, (ax_tau, ax_of) = plt.subplots(2, 1, figsize=(7.5, 6.5), sharex=True)
    ax_tau.fill_between(t, truth - TAU_BAND_S, truth + TAU_BAND_S, color="tab:blue", alpha=0.15, label="truth ±0.05 s")
    ax_tau.plot(t, truth, color="tab:blue", label="truth")
    ax_tau.plot(t, column("ref_tau_s"), ".", color="tab:green", label=f"reference ({options.estimator})")
    ax_tau.plot(t, column("dev_tau_s"), "x", color="tab:red", markersize=4, label="device")
    ax_tau.axhline(options.tau_cr_s, color="grey", linestyle="--", linewidth=0.8, label="tau_cr")
    ax_tau.set_ylabel("time to contact tau [s]")
    ax_tau.set_ylim(0, max(1.0, float(np.nanmax(truth)) * 1.1))
    ax_tau.legend(fontsize=8)
    ax_tau.set_title(f"tau at {options.fps} FPS, L = {options.period_m} m, V = {options.speed_m_s} m/s, "
                     f"{options.angle_deg}°")
    for axis, colour in (("x", "tab:blue"), ("y", "tab:orange")):
        ax_of.plot(t, column(f"of_{axis}_true_per_s"), color=colour, label=f"OF{axis} truth")
        ax_of.plot(t, column(f"ref_of_{axis}_per_s"), ".", color=colour, label=f"OF{axis} reference")
        ax_of.plot(t, column(f"dev_of_{axis}_per_s"), "x", color=colour, markersize=4, label=f"OF{axis} device")
    ax_of.set_xlabel("time [s]")
    ax_of.set_ylabel("optical flow [1/s]")
    ax_of.legend(fontsize=7, ncol=3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
