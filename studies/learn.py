"""``tauhil learn``: learn the inverted-landing policy (tau_cr, My) with EPHE.

Each episode draws 8 policies from the current distribution (studies.ephe), flies each
once (studies.rollout) with its own seed, and re-fits the distribution to the best 3.
Writes to the results folder:

  rollouts.csv       every rollout: episode, policy, outcome, reward
  distribution.csv   μ and σ of (10 tau_cr, My) before each episode and after the last
  learn.md           both as tables, and the learned policy
  convergence.png    μ ± 2σ of each parameter per episode (thesis Fig. 3.13)
  rewards.png        reward of every rollout with the episode mean (thesis Fig. 3.14)
  policy.json        the learned distribution, for ``tauhil evaluate --policy``

The tables and policy.json are rewritten after every episode; the plots are drawn once,
at the end or when the run is interrupted, so that the workers never wait on them.
"""

from __future__ import annotations

import csv
import json
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from studies import ephe
from studies.executors import executor_or_local, map_rollouts
from studies.output import figure, preload_pyplot
from studies.rollout import RolloutSpec

MARGINS = {"left": 0.1, "right": 0.97, "top": 0.92, "bottom": 0.12}  # the plots' (output.figure)

ROLLOUT_COLUMNS = ["episode", "rollout", "theta0", "theta1", "tau_cr_s", "my_n_mm", "seed", "reward", "verdict",
                   "pads_attached", "body_contact", "rotor_contact", "strike_s", "hold_s", "impact_pitch_deg",
                   "impact_speed_m_s", "min_clearance_m", "trigger_tau_true_s", "latency_s", "speed_factor",
                   "start_phase"]
VERDICTS = ("four-leg", "two-leg", "crash", "failed")  # sim.landing.VERDICTS
THESIS_ROLLOUT_FOUR_LEG = 0.237  # the thesis's four-leg rate, 3 m/s, 90 deg, camera estimator (§3.5)


@dataclass(frozen=True)
class LearnConfig:
    """A learning run: episodes, rollouts per episode, the best kept, the seed, the conditions."""

    episodes: int = 20
    rollouts: int = ephe.ROLLOUTS
    top_k: int = ephe.TOP_K
    seed: int = 0
    conditions: RolloutSpec = RolloutSpec(tau_cr_s=0.0, my_n_mm=0.0)  # speed, angle, fps, tau source

    def __post_init__(self) -> None:
        if self.episodes < 1 or self.rollouts < 1 or not 1 <= self.top_k <= self.rollouts:
            raise ValueError("need episodes >= 1, rollouts >= 1 and 1 <= top_k <= rollouts")


def run(config: LearnConfig = LearnConfig(), out: Path = Path("results/learn"), workers: int = 2, executor=None,
        progress=None) -> dict:
    """Learn; returns {"mu", "sigma", "history"}.  ``executor`` overrides the local pool."""
    rng = np.random.default_rng(config.seed)
    distribution = ephe.initial()
    history, rows = [(distribution.mu.copy(), distribution.sigma.copy())], []
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    try:
        with executor_or_local(executor, workers) as pool:
            for episode in range(config.episodes):
                thetas = distribution.sample(config.rollouts, rng)
                if episode == 0:  # after the first sample's import of scipy.special, which it would slow
                    preload_pyplot()  # while the rollouts run, for the plots at the end
                seeds = rng.integers(0, 2**31 - 1, size=config.rollouts)
                specs = [replace(config.conditions, tau_cr_s=ephe.to_flight(t)[0], my_n_mm=ephe.to_flight(t)[1],
                                 seed=int(s)) for t, s in zip(thetas, seeds)]
                results = map_rollouts(specs, pool, progress)
                rewards = np.array([r["reward"] for r in results])
                for k, (theta, result) in enumerate(zip(thetas, results)):
                    rows.append({"episode": episode, "rollout": k, "theta0": theta[0], "theta1": theta[1], **result})
                distribution = distribution.update(thetas, rewards, config.top_k)
                history.append((distribution.mu.copy(), distribution.sigma.copy()))
                write_outputs(out, rows, history, config)
    finally:
        if rows:  # also when interrupted: the plots of the episodes done
            plot(out, rows, history)
    tau_cr, my = ephe.to_flight(distribution.mu)
    shares = {v: sum(r["verdict"] == v for r in rows) / len(rows) for v in VERDICTS} if rows else {}
    return {"mu": distribution.mu.tolist(), "sigma": distribution.sigma.tolist(), "tau_cr_s": tau_cr, "my_n_mm": my,
            "history": [(m.tolist(), s.tolist()) for m, s in history], "rollouts": len(rows),
            "rollout_shares": shares}


def write_outputs(out: Path, rows: list[dict], history: list, config: LearnConfig) -> None:
    """The tables and the policy, rewritten after every episode, so an interrupted run keeps
    what it learned."""
    with (out / "rollouts.csv").open("w", newline="") as handle:
        writer = csv.DictWriter(handle, ROLLOUT_COLUMNS, extrasaction="ignore")
        writer.writeheader()
        writer.writerows(rows)
    with (out / "distribution.csv").open("w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(["episode", "mu_theta0", "mu_theta1", "sigma_theta0", "sigma_theta1"])
        for k, (mu, sigma) in enumerate(history):
            writer.writerow([k, *mu, *sigma])
    mu, sigma = history[-1]
    policy = {"format_version": 1, "mu": list(map(float, mu)), "sigma": list(map(float, sigma)),
              "tau_cr_s": float(mu[0]) / 10.0, "my_n_mm": float(mu[1]), "episodes": len(history) - 1,
              "conditions": {k: v for k, v in vars(config.conditions).items()
                             if k not in ("tau_cr_s", "my_n_mm", "sensor_model")},
              "provenance": provenance(config.conditions)}
    (out / "policy.json").write_text(json.dumps(policy, indent=2) + "\n")
    lines = ["| episode | μ(10 tau_cr) | μ(My) [N mm] | σ(10 tau_cr) | σ(My) | mean reward | four-leg | two-leg "
             "| crash |", "| ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |"]
    for k in range(len(history) - 1):
        episode_rows = [r for r in rows if r["episode"] == k]
        m, s = history[k]
        counts = " | ".join(f"{sum(r['verdict'] == v for r in episode_rows)}/{len(episode_rows)}" for v in VERDICTS[:3])
        lines.append(f"| {k} | {m[0]:.3f} | {m[1]:.3f} | {s[0]:.3f} | {s[1]:.3f} | "
                     f"{np.mean([r['reward'] for r in episode_rows]):.1f} | {counts} |")
    c = config.conditions
    (out / "learn.md").write_text(
        f"# EPHE learning ({c.tau_source} tau, V = {c.speed_m_s} m/s, {c.angle_deg}°, {c.fps} FPS, "
        f"{c.realism} simulator, launch {c.launch}, latency {c.latency}, IMU {c.imu}, "
        f"flip timing {c.flip_timing})\n\n" + "\n".join(lines) +
        f"\n\nLearned policy: tau_cr = {mu[0] / 10:.3f} s, My = {mu[1]:.2f} N mm "
        f"(σ = {sigma[0] / 10:.3f} s, {sigma[1]:.2f} N mm).\n\n" + rollout_shares(rows) + "\n")


def rollout_shares(rows: list[dict]) -> str:
    """Each verdict's share of every rollout of the run, counted as the thesis may have
    counted its 23.7 % four-leg (over its learning's rollouts, not over evaluation flights)."""
    n = len(rows)
    shares = ", ".join(f"{v} {100 * sum(r['verdict'] == v for r in rows) / n:.1f} %" for v in VERDICTS)
    return (f"Over all {n} rollouts: {shares} (the thesis: {100 * THESIS_ROLLOUT_FOUR_LEG:.1f} % four-leg, "
            f"21.8 % two-leg, with its camera estimator).")


def provenance(conditions: RolloutSpec) -> dict:
    """What made the rollouts, beyond their conditions: the sensor model's version
    (reference.scene) and the package versions."""
    from importlib import metadata

    versions = {}
    for name in ("tauhil", "mujoco", "numpy"):
        try:
            versions[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            versions[name] = None
    return {"sensor_model": conditions.sensor_model, "versions": versions}


def plot(out: Path, rows: list[dict], history: list) -> None:
    """convergence.png and rewards.png."""
    episodes = np.arange(len(history))
    mu = np.array([m for m, _ in history])
    sigma = np.array([s for _, s in history])
    with figure(out / "convergence.png", margins=MARGINS, figsize=(7, 4)) as (fig, ax):
        for i, (label, colour) in enumerate((("10 tau_cr [s]", "tab:blue"), ("My [N mm]", "tab:orange"))):
            ax.plot(episodes, mu[:, i], "--", color=colour, label=label)
            ax.fill_between(episodes, mu[:, i] - 2 * sigma[:, i], mu[:, i] + 2 * sigma[:, i], color=colour,
                            alpha=0.2)
        ax.set_xlabel("episode")
        ax.set_ylabel("policy parameter (mean ± 2σ)")
        ax.set_title("Policy convergence (thesis Fig. 3.13)")
        ax.legend()
    with figure(out / "rewards.png", margins=MARGINS, figsize=(7, 4)) as (fig, ax):
        ax.plot([r["episode"] for r in rows], [r["reward"] for r in rows], ".", alpha=0.6, label="rollout")
        means = [np.mean([r["reward"] for r in rows if r["episode"] == k]) for k in range(len(history) - 1)]
        ax.plot(range(len(means)), means, "-", color="black", label="episode mean")
        ax.set_xlabel("episode")
        ax.set_ylabel("reward")
        ax.set_title("Reward per rollout (thesis Fig. 3.14)")
        ax.legend()
