"""``tauhil evaluate``: a policy over many seeded flights that differ, with 95 % intervals.

Each flight gets its own seed (seed, seed+1, ...), which draws its start (sim.spread),
its latency's jitter, its camera's noise and light: flights differ even with ground
truth as the trigger.  The rates of clean four-leg (>= 3 pads) and two-leg landings, of
crashes (a rotor or body strike before the pads hold) and of failures come with Wilson
score intervals at 95 % (z = 1.96), which stay inside [0, 1] and behave at rates near 0
or 1; so does the clean rate, four-leg and two-leg together.  The spread the flights drew
is summarised beside them (mean, standard deviation, range of each drawn quantity).
Writes evaluate.csv (every flight), evaluate.md (the rates and the spread) and
evaluate.png (the rates with their intervals).
"""

from __future__ import annotations

import csv
import json
import math
from dataclasses import replace
from pathlib import Path

from studies.executors import executor_or_local, map_rollouts
from studies.learn import provenance
from studies.output import figure, preload_pyplot
from studies.rollout import RolloutSpec

Z_95 = 1.959963984540054
VERDICTS = ("four-leg", "two-leg", "crash", "failed")  # sim.landing.VERDICTS (not imported: it loads MuJoCo)
CLEAN = ("four-leg", "two-leg")
SPREAD_COLUMNS = {"speed_factor": ("speed / V", 1.0), "direction_error_deg": ("direction error [deg]", 1.0),
                  "start_tilt_deg": ("start tilt [deg]", 1.0), "start_rate_rad_s": ("start body rate [rad/s]", 1.0),
                  "start_phase": ("frame phase [periods]", 1.0), "latency_s": ("latency [ms]", 1e3),
                  "trigger_tau_true_s": ("true tau at the trigger [ms]", 1e3),
                  "flip_tau_true_s": ("true tau at the flip [ms]", 1e3)}
THESIS = {"four-leg": 0.237, "two-leg": 0.218}  # camera estimator, 3 m/s, 90° (thesis §3.5)


def wilson(successes: int, n: int, z: float = Z_95) -> tuple[float, float]:
    """Wilson score interval for a binomial proportion."""
    if n == 0:
        return (0.0, 1.0)
    p = successes / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return (max(0.0, min(p, centre - half)), min(1.0, max(p, centre + half)))  # rounding can cross p at 0 or 1


def policy_from(path: Path) -> tuple[float, float]:
    """(tau_cr [s], My [N mm]) from a policy.json of tauhil learn; ValueError (one line) if it is not one."""
    try:
        policy = json.loads(Path(path).read_text())
        values = (policy["tau_cr_s"], policy["my_n_mm"])
    except (OSError, ValueError, KeyError, TypeError) as error:
        raise ValueError(f"cannot read policy {path}: {error}") from None
    for name, value in zip(("tau_cr_s", "my_n_mm"), values):
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not (math.isfinite(value) and value >= 0):
            raise ValueError(f"policy {path}: {name} must be a finite number >= 0, got {value!r}")
    return float(values[0]), float(values[1])


def rate(k: int, n: int) -> dict:
    """k of n, as a rate with its Wilson 95 % interval."""
    low, high = wilson(k, n)
    return {"count": k, "rate": k / n if n else math.nan, "ci95": [low, high]}


def rates(results: list[dict]) -> dict:
    """Each verdict's rate (and the clean rate, four-leg and two-leg), with 95 % intervals."""
    n = len(results)
    out = {verdict: rate(sum(r["verdict"] == verdict for r in results), n) for verdict in VERDICTS}
    out["clean"] = rate(sum(r["verdict"] in CLEAN for r in results), n)
    return out


def spread(results: list[dict]) -> dict:
    """What the flights drew: mean, standard deviation, min and max of each drawn quantity
    (in the units of SPREAD_COLUMNS' labels)."""
    out = {}
    for key, (label, scale) in SPREAD_COLUMNS.items():
        values = [scale * r[key] for r in results if isinstance(r.get(key), (int, float)) and math.isfinite(r[key])]
        if values:
            mean = sum(values) / len(values)
            sd = math.sqrt(sum((v - mean) ** 2 for v in values) / (len(values) - 1)) if len(values) > 1 else 0.0
            out[key] = {"label": label, "n": len(values), "mean": mean, "sd": sd, "min": min(values),
                        "max": max(values)}
    return out


def run(spec: RolloutSpec, flights: int = 100, seed: int = 0, out: Path = Path("results/evaluate"), workers: int = 2,
        executor=None, progress=None, video_first: int = 0) -> dict:
    """Fly ``spec`` over ``flights`` seeds from ``seed``; write the outputs; return the summary.
    ``video_first``: also write videos of the first so many flights, out/flight-000.mp4 on."""
    if flights < 1:
        raise ValueError(f"--flights must be >= 1, got {flights}")
    specs = [replace(spec, seed=seed + k) for k in range(flights)]
    preload_pyplot()  # while the flights run, for evaluate.png at the end
    with executor_or_local(executor, workers) as pool:
        results = map_rollouts(specs, pool, progress)
        if video_first:
            from studies.video_flight import write_videos

            write_videos(specs[:video_first], Path(out), pool)
    summary = {"policy": {"tau_cr_s": spec.tau_cr_s, "my_n_mm": spec.my_n_mm}, "flights": flights,
               "conditions": {k: v for k, v in vars(spec).items()
                              if k not in ("tau_cr_s", "my_n_mm", "seed", "sensor_model")},
               "rates": rates(results), "spread": spread(results), "thesis_camera": THESIS,
               "provenance": provenance(spec)}
    write_outputs(Path(out), results, summary)
    return summary


def write_outputs(out: Path, results: list[dict], summary: dict) -> None:
    """evaluate.csv, .json, .md and .png."""
    out.mkdir(parents=True, exist_ok=True)
    outcome = ["seed", "verdict", "pads_attached", "body_contact", "rotor_contact", "strike_s", "hold_s",
               "releases", "impact_pitch_deg", "impact_speed_m_s", "trigger_tau_true_s", "latency_s", "flip_s",
               "flip_tau_true_s"]
    columns = [*outcome, *[k for k in SPREAD_COLUMNS if k not in outcome], "reward"]
    with (out / "evaluate.csv").open("w", newline="") as handle:
        writer = csv.DictWriter(handle, columns, extrasaction="ignore")
        writer.writeheader()
        writer.writerows(results)
    (out / "evaluate.json").write_text(json.dumps(summary, indent=2) + "\n")
    (out / "evaluate.md").write_text("\n".join(markdown(summary)) + "\n")
    plot(out, summary)


def markdown(summary: dict) -> list[str]:
    """evaluate.md's lines: the rates, then the spread the flights drew."""
    conditions = summary["conditions"]
    lines = [f"Policy tau_cr = {summary['policy']['tau_cr_s']:.3f} s, My = {summary['policy']['my_n_mm']:.2f} N mm, "
             f"{summary['flights']} flights, tau from {conditions['tau_source']}"
             f"{' via the device' if conditions['via_device'] else ''}, {conditions.get('realism', 'realistic')} "
             f"simulator, launch {conditions.get('launch', 'moving')}, latency {conditions.get('latency', 'none')}, "
             f"IMU {conditions.get('imu', 'ignored')}, flip timing {conditions.get('flip_timing', 'threshold')}.",
             "", "| landing | count | rate | 95 % interval | thesis (camera) |", "| --- | ---: | ---: | --- | ---: |"]
    for verdict, value in summary["rates"].items():
        thesis = f"{100 * THESIS[verdict]:.1f} %" if verdict in THESIS else ""
        name = "clean (four-leg + two-leg)" if verdict == "clean" else verdict
        lines.append(f"| {name} | {value['count']} | {100 * value['rate']:.1f} % | "
                     f"{100 * value['ci95'][0]:.1f}–{100 * value['ci95'][1]:.1f} % | {thesis} |")
    if summary.get("spread"):
        lines += ["", "What the flights drew:", "", "| quantity | mean | sd | min | max |",
                  "| --- | ---: | ---: | ---: | ---: |"]
        for value in summary["spread"].values():
            lines.append(f"| {value['label']} | {value['mean']:.4g} | {value['sd']:.3g} | {value['min']:.4g} | "
                         f"{value['max']:.4g} |")
    return lines


def plot(out: Path, summary: dict) -> None:
    """evaluate.png: each verdict's rate with its 95 % interval, the thesis's beside them."""
    margins = {"left": 0.13, "right": 0.97, "top": 0.91, "bottom": 0.09}
    with figure(out / "evaluate.png", margins=margins, figsize=(5.5, 3.8)) as (fig, ax):
        names = [k for k in summary["rates"] if k != "clean"]
        values = [summary["rates"][k]["rate"] for k in names]
        errors = [[v - summary["rates"][k]["ci95"][0] for k, v in zip(names, values)],
                  [summary["rates"][k]["ci95"][1] - v for k, v in zip(names, values)]]
        colours = ["tab:green", "tab:orange", "tab:purple", "tab:red"][:len(names)]
        ax.bar(names, values, yerr=errors, capsize=6, color=colours, alpha=0.8, label="this policy (95 % CI)")
        for k, name in enumerate(names):
            if name in THESIS:
                ax.plot([k - 0.4, k + 0.4], [THESIS[name]] * 2, "k--", label="thesis (camera)" if k == 0 else None)
        ax.set_ylim(0, 1)
        ax.set_ylabel("rate")
        ax.set_title(f"{summary['flights']} flights")
        ax.legend(fontsize=8)
