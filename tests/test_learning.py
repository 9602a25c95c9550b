"""EPHE, the reward, the intervals, and the learn/evaluate commands on tiny configurations."""

from __future__ import annotations

import csv
import json
import math
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest
from hypothesis import given, strategies as st

from studies import ephe, evaluate, learn
from studies.reward import reward
from studies.rollout import RolloutSpec


def test_update_is_the_reward_weighted_mean_of_the_best_k():
    before = ephe.PolicyDistribution(np.array([2.0, 5.0]), np.array([0.5, 1.0]))
    thetas = np.array([[1.0, 2.0], [2.0, 4.0], [3.0, 6.0], [4.0, 8.0], [5.0, 9.0]])
    rewards = np.array([10.0, 0.0, 30.0, 20.0, 5.0])
    after = before.update(thetas, rewards, top_k=3)
    # best three: rewards 30, 20, 10 at thetas 3, 4, 1 (first column)
    total = 60.0 + 1e-3
    assert after.mu[0] == pytest.approx((30 * 3 + 20 * 4 + 10 * 1) / total)
    assert after.mu[1] == pytest.approx((30 * 6 + 20 * 8 + 10 * 2) / total)
    # σ about the old μ, with no floor
    assert after.sigma[0] == pytest.approx(math.sqrt((30 * 1 + 20 * 4 + 10 * 1) / total))


@given(st.floats(-1.0, 7.0), st.floats(0.01, 3.0), st.integers(0, 2**32 - 1))
def test_samples_stay_within_the_bounds(mu0, sigma0, seed):
    dist = ephe.PolicyDistribution(np.array([mu0, 5.0]), np.array([sigma0, 2.0]))
    samples = dist.sample(50, np.random.default_rng(seed))
    assert ((samples >= ephe.LOWER) & (samples <= ephe.UPPER)).all()


@given(st.floats(-30.0, 8.0), st.sampled_from([1e-9, 1e-3, 0.5, 3.0, 40.0]), st.booleans(), st.floats(-10.0, 10.0),
       st.sampled_from([1e-12, 0.3, 2.0]), st.integers(0, 20), st.integers(0, 2**32 - 1))
def test_truncated_normal_draws_are_scipys_bit_for_bit(a, width, mirrored, loc, scale, n, seed):
    from scipy.stats import truncnorm

    a, b = (-(a + width), -a) if mirrored else (a, a + width)  # both tails, and intervals across the middle
    ours = ephe.truncated_normal(a, b, loc, scale, n, np.random.default_rng(seed))
    scipys = truncnorm.rvs(a, b, loc=loc, scale=scale, size=n, random_state=np.random.default_rng(seed))
    assert np.array_equal(ours, scipys, equal_nan=True)


def test_an_episode_samples_as_scipy_does():
    from scipy.stats import truncnorm

    dist, rng = ephe.initial(), np.random.default_rng(1)
    samples = dist.sample(8, np.random.default_rng(1))
    a, b = (ephe.LOWER - dist.mu) / dist.sigma, (ephe.UPPER - dist.mu) / dist.sigma
    for i in range(2):  # one column after the other from the same generator, as sample() draws them
        expected = truncnorm.rvs(a[i], b[i], loc=dist.mu[i], scale=dist.sigma[i], size=8, random_state=rng)
        assert np.array_equal(samples[:, i], expected)


def test_reward_terms():
    assert reward(0.1, 180.0, 4, False) == pytest.approx(10 * 10 + 10 * 1 + 150 + 0.001)
    assert reward(0.2, 45.0, 4, True) == pytest.approx(10 * 5 + 10 * 0.5 + 100 + 0.001)
    assert reward(0.5, 90.0, 2, False) - reward(0.5, 90.0, 2, True) == pytest.approx(25.0)
    assert reward(1.0, 0.0, 1, False) == pytest.approx(10 + 0 + 10 + 0.001)
    assert reward(1.0, math.nan, 0, False) == pytest.approx(10.001)


def test_wilson_interval_known_values():
    # Wilson (1927) score interval, z = 1.96: 10 of 10 -> [0.7225, 1]; 0 of 10 -> [0, 0.2775]; 50 of 100.
    assert evaluate.wilson(10, 10)[0] == pytest.approx(0.7225, abs=1e-4)
    assert evaluate.wilson(0, 10)[1] == pytest.approx(0.2775, abs=1e-4)
    low, high = evaluate.wilson(50, 100)
    assert low == pytest.approx(0.4038, abs=1e-4) and high == pytest.approx(0.5962, abs=1e-4)


BAD_START = ephe.PolicyDistribution(np.array([1.2, 5.0]), np.array([0.8, 1.5]))
"""tau_cr = 0.12 s: the flip starts too late to perch (reward about 100, every flight fails), while
its spread reaches the 0.25 s that perches (reward about 200)."""


def mean_reward(tau_cr_s: float, my_n_mm: float, seeds, spec: RolloutSpec) -> float:
    from dataclasses import replace

    from studies.rollout import rollout

    return float(np.mean([rollout(replace(spec, tau_cr_s=tau_cr_s, my_n_mm=my_n_mm, seed=s))["reward"] for s in seeds]))


def test_learning_improves_a_bad_start(tmp_path, monkeypatch):
    spec = RolloutSpec(0.0, 0.0, fps=50, realism="idealised")  # truth tau, first simulator: the learning is under test
    monkeypatch.setattr(ephe, "initial", lambda: BAD_START)
    config = learn.LearnConfig(episodes=3, rollouts=6, top_k=3, seed=1, conditions=spec)
    with ThreadPoolExecutor(max_workers=2) as pool:  # any executor with submit() will do
        result = learn.run(config, out=tmp_path, executor=pool)
    assert len((tmp_path / "rollouts.csv").read_text().splitlines()) == 1 + 18
    policy = json.loads((tmp_path / "policy.json").read_text())
    assert policy["tau_cr_s"] == pytest.approx(result["tau_cr_s"]) and policy["episodes"] == 3
    seeds = range(100, 106)  # the same flights for both policies
    start = mean_reward(*ephe.to_flight(BAD_START.mu), seeds, spec)
    learned = mean_reward(result["tau_cr_s"], result["my_n_mm"], seeds, spec)
    assert learned > start  # measured: 101 against 210


def test_evaluate_reports_rates_that_add_up(tmp_path):
    ideal = evaluate.run(RolloutSpec(0.24, 8.0, fps=50, realism="idealised"), flights=4, out=tmp_path / "i", workers=1)
    assert ideal["rates"]["four-leg"]["count"] == 4  # the first simulator's default policy perches with the truth
    assert ideal["spread"]["trigger_tau_true_s"]["sd"] == 0.0  # and its flights are one flight, four times
    summary = evaluate.run(RolloutSpec(0.27, 6.0, fps=50), flights=6, out=tmp_path / "r", workers=1)
    counts = [summary["rates"][v]["count"] for v in evaluate.VERDICTS]
    assert sum(counts) == 6 and summary["rates"]["clean"]["count"] == counts[0] + counts[1]
    drawn = summary["spread"]
    assert drawn["speed_factor"]["n"] == 6 and drawn["speed_factor"]["sd"] > 0.005  # the flights differ
    assert drawn["trigger_tau_true_s"]["sd"] > 0.5 and drawn["latency_s"]["min"] > 5.0  # ms: truth varies too
    text = (tmp_path / "r" / "evaluate.md").read_text()
    assert "| crash |" in text and "What the flights drew" in text and "| latency [ms] |" in text
    with (tmp_path / "r" / "evaluate.csv").open() as handle:
        rows = list(csv.DictReader(handle))
    assert len({r["trigger_tau_true_s"] for r in rows}) == 6


def test_camera_rollout_through_the_device(tmp_path):
    from studies.rollout import rollout

    result = rollout(RolloutSpec(0.27, 6.0, fps=50, tau_source="refine3", via_device=True))
    assert result["verdict"] in evaluate.VERDICTS and result["reward"] > 0
    assert 0 < result["trigger_tau_true_s"] < 0.3
    # the budget counted the GAP8's compute time for refine3, as the emulator's timing model reported it
    from studies.device import gap8_compute_s

    host = rollout(RolloutSpec(0.27, 6.0, fps=50, tau_source="refine3"))
    assert host["trigger_s"] == result["trigger_s"]  # the device's estimate is the reference's
    assert host["latency_s"] == pytest.approx(result["latency_s"], abs=1e-6)  # the RESULT's compute is in µs
    assert gap8_compute_s("refine3") > 3e-3


def test_learn_and_evaluate_commands(tmp_path):
    run = [sys.executable, "-m", "tauhil"]
    learned = subprocess.run([*run, "learn", "--episodes", "1", "--rollouts", "3", "--top-k", "2", "--fps", "25",
                              "--workers", "2", "--out", str(tmp_path / "l"), "--quiet"],
                             capture_output=True, text=True, timeout=300)
    assert learned.returncode == 0, learned.stderr
    assert learned.stdout.startswith("learned policy: tau_cr = ")
    evaluated = subprocess.run([*run, "evaluate", "--policy", str(tmp_path / "l" / "policy.json"), "--flights", "3",
                                "--fps", "25", "--workers", "1", "--out", str(tmp_path / "e"), "--quiet"],
                               capture_output=True, text=True, timeout=300)
    assert evaluated.returncode == 0, evaluated.stderr
    assert "four-leg:" in evaluated.stdout and "95 % CI" in evaluated.stdout
    bad = subprocess.run([*run, "evaluate", "--flights", "3"], capture_output=True, text=True, timeout=60)
    assert bad.returncode == 2 and "--policy" in bad.stderr and len(bad.stderr.strip().splitlines()) == 1


def test_study_conditions_follow_the_thesis():
    from studies import sweeps

    pattern = sweeps.conditions("pattern")
    sweep = [c for c in pattern if c.label.startswith("L = ")]
    assert len(sweep) == 15 and {1.0, 0.5, 0.1, 0.25} <= {c.period_m for c in sweep}
    assert {(c.pattern, c.smooth) for c in pattern[:4]} == {("checker", False), ("checker", True), ("sine", False),
                                                             ("sine", True)}
    assert [c.fps for c in sweeps.conditions("fps")] == [25, 50, 100]
    assert [c.stride for c in sweeps.conditions("stride")] == [1, 2, 4, 8, 16, 32]
    with pytest.raises(ValueError, match="unknown study"):
        sweeps.conditions("colour")


def test_one_study_condition_scores_every_estimator():
    from studies import sweeps

    rows = sweeps.condition_errors(sweeps.Condition("25 FPS", fps=25))
    by_name = {r["estimator"]: r for r in rows}
    assert set(by_name) == {"thesis", "centered", "refine3"}
    assert all(r["n"] > 5 and r["invalid"] == 0 for r in rows)
    # On MuJoCo frames at 25 FPS, as on analytic ones, refinement removes the single pass's bias.
    assert by_name["refine3"]["rms_err_s"] < 0.1 * by_name["thesis"]["rms_err_s"]


def test_results_report_says_what_is_missing(tmp_path):
    from studies import report

    path = report.run(results=tmp_path / "none", out=tmp_path / "docs" / "RESULTS.md")
    text = path.read_text()
    assert "*Not run yet: `tauhil study pattern` writes it.*" in text
    assert "23.7 % four-leg" in text and "L = 0.25 m" in text


def test_study_conditions_tabulates_each_condition_and_tau_source(tmp_path):
    from studies import conditions

    rows = conditions.run(tau_sources=("truth",), speeds=(1.0, 3.0), angles=(30.0, 90.0), episodes=1, flights=2,
                          fps=50, out=tmp_path, workers=1)
    assert [(r["speed_m_s"], r["angle_deg"]) for r in rows] == [(1.0, 30.0), (1.0, 90.0), (3.0, 30.0), (3.0, 90.0)]
    # At V sin(phi) = 0.5 m/s the trigger (which needs a climb above 0.5 m/s) cannot fire.
    assert rows[0]["four_leg_rate"] == 0.0
    table = (tmp_path / "conditions.md").read_text()
    assert "| 1 | 30 | 0 % |" in table and table.count("| truth |") == 4
    with (tmp_path / "conditions.csv").open() as handle:
        assert len(list(csv.DictReader(handle))) == 4
    assert (tmp_path / "conditions.png").stat().st_size > 5_000


def test_learn_plots_once_at_the_end_and_when_interrupted(tmp_path, monkeypatch):
    """Tables after every episode, plots only at the end: an interrupted run has both for the
    episodes it finished."""
    drawn = []
    original = learn.plot
    monkeypatch.setattr(learn, "plot", lambda out, rows, history: (drawn.append(len(history) - 1),
                                                                   original(out, rows, history)))
    config = learn.LearnConfig(episodes=3, rollouts=3, top_k=2, seed=2, conditions=RolloutSpec(0.0, 0.0, fps=50))
    learn.run(config, out=tmp_path / "whole", workers=1)
    assert drawn == [3]
    done = []

    def interrupt_in_the_third_episode(n):
        done.append(n)
        if len(done) == 7:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        learn.run(config, out=tmp_path / "cut", workers=1, progress=interrupt_in_the_third_episode)
    assert drawn == [3, 2]
    assert len((tmp_path / "cut" / "rollouts.csv").read_text().splitlines()) == 1 + 2 * 3
    assert json.loads((tmp_path / "cut" / "policy.json").read_text())["episodes"] == 2
    for name in ("convergence.png", "rewards.png"):
        assert (tmp_path / "cut" / name).stat().st_size > 0


def test_runs_record_the_sensor_model(tmp_path):
    config = learn.LearnConfig(episodes=1, rollouts=2, top_k=1, conditions=RolloutSpec(0.0, 0.0, fps=50))
    learn.run(config, out=tmp_path / "l", workers=1)
    policy = json.loads((tmp_path / "l" / "policy.json").read_text())
    summary = evaluate.run(RolloutSpec(0.24, 8.0, fps=50, sensor_model=1, sensor="ideal"), flights=1,
                           out=tmp_path / "e", workers=1)
    assert policy["provenance"]["sensor_model"] == 2 and summary["provenance"]["sensor_model"] == 1
    assert json.loads((tmp_path / "e" / "evaluate.json").read_text())["provenance"]["versions"]["mujoco"]
