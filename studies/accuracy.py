"""``tauhil accuracy``: the estimators against analytic ground truth (docs/MODEL.md).

Conditions: sine ceiling L = 0.25 m, a vertical approach at Vz = 3 m/s from d = 2.0 m to
0.1 m, noise σ = 0.005 of full scale, 8-bit frames, 4x4 area-supersampled pixels.  A
second flight adds Vx = 1 m/s for the optical-flow error.  Each estimate is compared
with the truth at the instant it refers to (its t_ref).  Errors count estimates whose
true tau is below 1 s; an invalid estimate counts as an infinite error.

A third set of rows flies the same approach with the camera tilted 20° and turning at
2 rad/s at 25 FPS (studies.turning), each estimator without and with the IMU.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from reference import ESTIMATORS, Scene, SinePattern, approach, estimate, flight, ground_truth
from studies.errors import TAU_WINDOW_S  # the one scoring window (studies/errors.py)
from studies.output import pyplot, write_csv
from studies import turning

BARS = (
    # (estimator, fps, metric, limit, what it is)
    ("thesis", 100, "tau_max_abs_err_s", 0.05, "the thesis's own baseline goal"),
    ("refine3", 25, "tau_max_abs_err_s", 0.005, "thesis-grade accuracy at a quarter of the frame rate"),
    ("refine3", 25, "of_rel_rms_err", 0.02, "OF with Vx = 1 m/s"),
)
TURNING = turning.Turning(tilt_deg=20.0, rate_rad_s=2.0, fps=25)
TURNING_BAR = ("refine3", "corrected", 0.01)
"""refine3 with de-rotation and the tilted plane keeps max |tau error| <= 0.01 s for true
tau < 1 s at 25 FPS, 20° of camera tilt and 2 rad/s of body rate, with noise (issue 11)."""


@dataclass(frozen=True)
class Conditions(turning.Approach):
    """The analytic approach of ``tauhil accuracy``, the sideways speed of its second
    flight, and the pixels' supersampling."""
    vx_lateral_m_s: float = 1.0
    supersample: int = 4


@dataclass(frozen=True)
class Row:
    """One row of the accuracy table."""
    fps: int
    estimator: str
    tau_max_abs_err_s: float
    tau_rms_err_s: float
    of_rel_rms_err: float
    of_rel_max_err: float
    n_estimates: int
    n_invalid: int


def errors(frames, motion, fps: int, settings: dict, ceiling_m: float):
    """Per frame pair: (true tau at t_ref [s], t_ref [s], tau error [s], OFx relative error)."""
    out = []
    for (t0, f0, _), (_, f1, _) in zip(frames, frames[1:]):
        result = estimate(f0, f1, 1.0 / fps, **settings)
        t_ref = t0 + result.t_ref / fps
        truth = ground_truth(t_ref, motion.position(t_ref), motion.velocity_m_s, ceiling_m)
        tau_err = result.tau_s - truth.tau_s if result.valid else math.inf
        of_err = ((result.of_x_per_s - truth.of_x_per_s) / truth.of_x_per_s
                  if result.valid and truth.of_x_per_s != 0 else math.inf)
        out.append((truth.tau_s, t_ref, tau_err, of_err))
    return out


def run(fps_list=(25, 50, 100), estimators=tuple(ESTIMATORS), conditions: Conditions = Conditions(),
        progress=None, traces: dict | None = None) -> list[Row]:
    """Compute the accuracy table.  ``traces``, if given, receives per-estimate errors."""
    scene = Scene(pattern=SinePattern(conditions.period_m), noise_sigma=conditions.noise_sigma,
                  supersample=conditions.supersample)
    rows = []
    for fps in fps_list:
        flights = {}
        for label, vx in (("vertical", 0.0), ("lateral", conditions.vx_lateral_m_s)):
            velocity = (vx, 0.0, conditions.vz_m_s)
            motion = approach(conditions.depth_start_m, velocity, scene.ceiling_m)
            frames = list(flight(scene, motion, fps, conditions.seed, min_depth_m=conditions.depth_end_m))
            flights[label] = (frames, motion)
        for name in estimators:
            settings = ESTIMATORS[name]
            vertical = errors(*flights["vertical"], fps, settings, scene.ceiling_m)
            lateral = errors(*flights["lateral"], fps, settings, scene.ceiling_m)
            tau_err = np.array([e for tau, _, e, _ in vertical if tau < TAU_WINDOW_S])
            of_err = np.array([e for tau, _, _, e in lateral if tau < TAU_WINDOW_S])
            rows.append(Row(fps, name, float(np.max(np.abs(tau_err))), float(np.sqrt(np.mean(tau_err ** 2))),
                            float(np.sqrt(np.mean(of_err ** 2))), float(np.max(np.abs(of_err))),
                            len(vertical), int(np.sum(~np.isfinite(tau_err)))))
            if traces is not None:
                traces[(fps, name)] = vertical
            if progress is not None:
                progress(1)
    return rows


def bar_results(rows: list[Row]) -> list[tuple[str, float, float, bool]]:
    """Each bar as (description, measured value, limit, met)."""
    by_key = {(r.estimator, r.fps): r for r in rows}
    results = []
    for name, fps, metric, limit, why in BARS:
        row = by_key.get((name, fps))
        if row is None:
            continue
        value = getattr(row, metric)
        results.append((f"{name} at {fps} FPS, {metric} <= {limit:g} ({why})", value, limit, value <= limit))
    return results


def format_table(rows: list[Row]) -> str:
    """The accuracy table in Markdown."""
    header = ("| FPS | estimator | max abs tau err [s] | RMS tau err [s] | OFx rel. RMS err | OFx rel. max err "
              "| invalid |\n| ---: | --- | ---: | ---: | ---: | ---: | ---: |")
    lines = [header]
    for r in rows:
        lines.append(f"| {r.fps} | {r.estimator} | {r.tau_max_abs_err_s:.4f} | {r.tau_rms_err_s:.4f} | "
                     f"{100 * r.of_rel_rms_err:.2f} % | {100 * r.of_rel_max_err:.2f} % | {r.n_invalid} |")
    return "\n".join(lines)


def write_outputs(rows: list[Row], traces: dict, out_dir: Path) -> list[Path]:
    """accuracy.csv, accuracy.md and accuracy.png (tau error against time to contact)."""
    plt = pyplot()

    out_dir.mkdir(parents=True, exist_ok=True)
    csv_path, md_path, png_path = out_dir / "accuracy.csv", out_dir / "accuracy.md", out_dir / "accuracy.png"
    write_csv(csv_path, list(Row.__dataclass_fields__), [asdict(r) for r in rows])
    md_path.write_text(format_table(rows) + "\n")
    fps_values = sorted({fps for fps, _ in traces})
    fig, axes = plt.subplots(1, len(fps_values), figsize=(4.2 * len(fps_values), 3.6), sharey=True, squeeze=False)
    for ax, fps in zip(axes[0], fps_values):
        for (f, name), trace in traces.items():
            if f == fps:
                tau = np.array([t for t, _, _, _ in trace])
                err = np.array([e for _, _, e, _ in trace])
                ax.plot(tau, np.abs(err), marker=".", label=name)
        ax.axhline(0.05, color="grey", linestyle="--", linewidth=0.8, label="0.05 s")
        ax.set_yscale("log")
        ax.invert_xaxis()
        ax.set_title(f"{fps} FPS")
        ax.set_xlabel("true time to contact tau [s]")
    axes[0][0].set_ylabel("|tau error| [s]")
    axes[0][-1].legend(fontsize=8)
    fig.suptitle("Estimator error against analytic truth (L = 0.25 m, Vz = 3 m/s, noise 0.005, 8 bit)")
    fig.tight_layout()
    fig.savefig(png_path, dpi=110)
    plt.close(fig)
    return [csv_path, md_path, png_path]


@dataclass(frozen=True)
class TurningRow:
    """One row of the turning camera's table."""
    estimator: str
    correction: str
    tau_max_abs_err_s: float
    tau_rms_err_s: float
    n_estimates: int
    n_invalid: int


def run_turning(estimators=tuple(ESTIMATORS), seed: int = 0, conditions: turning.Turning = TURNING) -> list[TurningRow]:
    """The tilted, turning approach: a row per estimator and correction."""
    errors = turning.tau_errors(turning.Turning(**{**conditions.__dict__, "seed": seed}), estimators)
    rows = []
    for name in estimators:
        for correction in turning.CORRECTIONS:
            stats = turning.summary(errors[(name, correction)])
            rows.append(TurningRow(name, correction, stats["max_abs_err_s"], stats["rms_err_s"], stats["n"],
                                   stats["invalid"]))
    return rows


def turning_bar_result(rows: list[TurningRow]) -> tuple[str, float, float, bool] | None:
    """The turning bar as (description, measured value, limit, met), with the uncorrected
    estimator's figure in the description; None if refine3 was not run."""
    by_key = {(r.estimator, r.correction): r for r in rows}
    name, correction, limit = TURNING_BAR
    if (name, correction) not in by_key:
        return None
    value = by_key[(name, correction)].tau_max_abs_err_s
    plain = by_key[(name, "uncorrected")].tau_max_abs_err_s
    text = (f"{name} with de-rotation and the tilted plane at {TURNING.fps} FPS, {TURNING.tilt_deg:g}° of tilt and "
            f"{TURNING.rate_rad_s:g} rad/s, tau_max_abs_err_s <= {limit:g} (uncorrected: {plain:.4g} s)")
    return text, value, limit, value <= limit


def format_turning_table(rows: list[TurningRow]) -> str:
    """The turning camera's table in Markdown."""
    header = (f"| {TURNING.fps} FPS, {TURNING.tilt_deg:g}° tilt, {TURNING.rate_rad_s:g} rad/s | IMU | "
              "max abs tau err [s] | RMS tau err [s] | invalid |\n| --- | --- | ---: | ---: | ---: |")
    lines = [header] + [f"| {r.estimator} | {r.correction} | {r.tau_max_abs_err_s:.4f} | {r.tau_rms_err_s:.4f} | "
                        f"{r.n_invalid} |" for r in rows]
    return "\n".join(lines)


def write_turning(rows: list[TurningRow], out_dir: Path) -> list[Path]:
    """accuracy-turning.csv and .md."""
    out_dir.mkdir(parents=True, exist_ok=True)
    csv_path, md_path = out_dir / "accuracy-turning.csv", out_dir / "accuracy-turning.md"
    write_csv(csv_path, list(TurningRow.__dataclass_fields__), [asdict(r) for r in rows])
    md_path.write_text(format_turning_table(rows) + "\n")
    return [csv_path, md_path]
