"""EPHE: EM-based policy hyper-parameter exploration (Habas et al., DOI 10.1007/s10015-015-0260-7).

A policy is two numbers, p = (10 tau_cr ∈ [0, 6], My ∈ [0, 10] N mm), drawn
from independent truncated normals.  Each episode draws ``rollouts`` policies, flies
each once, keeps the ``top_k`` by reward, and re-fits the distribution to them weighted
by reward (docs/MODEL.md, "Learning"):

    μ ← Σ R_h p_h / (Σ R_h + 1e-3)
    σ ← sqrt(Σ R_h (p_h − μ_old)² / (Σ R_h + 1e-3))          (no floor)

This module is the algorithm alone: numbers in, numbers out.  Rollouts are elsewhere.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

LOWER = np.array([0.0, 0.0])
UPPER = np.array([6.0, 10.0])
MU0 = np.array([2.5, 5.0])
SIGMA0 = np.array([0.5, 1.5])
ROLLOUTS, TOP_K = 8, 3
WEIGHT_EPSILON = 1e-3


@dataclass(frozen=True)
class PolicyDistribution:
    """Independent truncated normals over a policy p = (10 tau_cr, My)."""

    mu: np.ndarray
    sigma: np.ndarray

    def sample(self, n: int, rng: np.random.Generator) -> np.ndarray:
        """(n, 2) policies within the bounds."""
        sigma = np.maximum(self.sigma, 1e-12)  # a collapsed σ samples its μ
        a, b = (LOWER - self.mu) / sigma, (UPPER - self.mu) / sigma
        return np.column_stack([truncated_normal(a[i], b[i], self.mu[i], sigma[i], n, rng) for i in range(2)])

    def update(self, policies: np.ndarray, rewards: np.ndarray, top_k: int = TOP_K) -> "PolicyDistribution":
        """The next distribution from one episode's (policies (n, 2), rewards (n,))."""
        best = np.argsort(rewards)[::-1][:top_k]
        r, t = rewards[best][:, None], policies[best]
        total = r.sum() + WEIGHT_EPSILON
        mu = (r * t).sum(axis=0) / total
        sigma = np.sqrt((r * (t - self.mu) ** 2).sum(axis=0) / total)
        return PolicyDistribution(mu, sigma)


def truncated_normal(a: float, b: float, loc: float, scale: float, n: int, rng: np.random.Generator) -> np.ndarray:
    """n draws of the normal (loc, scale) truncated to [loc + a scale, loc + b scale].

    These are scipy.stats.truncnorm.rvs(a, b, loc, scale, size=n, random_state=rng), by
    the same steps (SciPy 1.17): the CDF inverted at n uniform draws, in log space from
    the nearer tail, with the functions of scipy.special alone.  Importing scipy.stats took
    0.8 s of CPU at every learning run's start (scipy.special 0.3 s), while the run's
    first rollouts waited for this sample.  tests/test_learning.py checks the draws
    against SciPy's, bit for bit.
    """
    from scipy import special

    q = rng.uniform(size=n)
    left_tail = float(a) < 0  # the nearer tail
    a, b = np.full(n, float(a)), np.full(n, float(b))
    if left_tail:  # Φ(x) = Φ(a) + q P(a, b)
        log_phi = special.logsumexp([special.log_ndtr(a), np.log(q) + log_gauss_mass(a, b)], axis=0)
        x = special.ndtri_exp(log_phi)
    else:  # mirrored: Φ(-x) = Φ(-b) + (1 - q) P(a, b)
        log_phi = special.logsumexp([special.log_ndtr(-b), np.log1p(-q) + log_gauss_mass(a, b)], axis=0)
        x = -special.ndtri_exp(log_phi)
    return x * scale + loc


def log_gauss_mass(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """log P(a < Z < b) for a standard normal Z, as SciPy's truncnorm computes it: a
    difference of log CDFs in the left tail (the right tail mirrored onto it), and
    log1p(-Φ(a) - Φ(-b)) across the middle."""
    from scipy import special

    def left(lo, hi):  # log(exp(log Φ(hi)) - exp(log Φ(lo))), as a complex log-sum
        return special.logsumexp([special.log_ndtr(hi), special.log_ndtr(lo) + np.pi * 1j], axis=0)

    out = np.full_like(a, np.nan, dtype=np.complex128)
    in_left, in_right = b <= 0, a > 0
    middle = ~(in_left | in_right)
    if in_left.any():
        out[in_left] = left(a[in_left], b[in_left])
    if in_right.any():
        out[in_right] = left(-b[in_right], -a[in_right])
    if middle.any():
        out[middle] = special.log1p(-special.ndtr(a[middle]) - special.ndtr(-b[middle]))
    return np.real(out)


def initial() -> PolicyDistribution:
    """The policy distribution EPHE starts from: MU0 and SIGMA0 over (10 tau_cr [s], My [N mm])."""
    return PolicyDistribution(MU0.copy(), SIGMA0.copy())


def to_flight(policy: np.ndarray) -> tuple[float, float]:
    """(tau_cr [s], My [N mm]) of a policy."""
    return float(policy[0]) / 10.0, float(policy[1])
