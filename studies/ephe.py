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
        from scipy.stats import truncnorm  # here: importing scipy.stats costs 1.3 s, which evaluate need not pay

        sigma = np.maximum(self.sigma, 1e-12)  # a collapsed σ samples its μ
        a, b = (LOWER - self.mu) / sigma, (UPPER - self.mu) / sigma
        return np.column_stack([truncnorm.rvs(a[i], b[i], loc=self.mu[i], scale=sigma[i], size=n, random_state=rng)
                                for i in range(2)])

    def update(self, policies: np.ndarray, rewards: np.ndarray, top_k: int = TOP_K) -> "PolicyDistribution":
        """The next distribution from one episode's (policies (n, 2), rewards (n,))."""
        best = np.argsort(rewards)[::-1][:top_k]
        r, t = rewards[best][:, None], policies[best]
        total = r.sum() + WEIGHT_EPSILON
        mu = (r * t).sum(axis=0) / total
        sigma = np.sqrt((r * (t - self.mu) ** 2).sum(axis=0) / total)
        return PolicyDistribution(mu, sigma)


def initial() -> PolicyDistribution:
    """The policy distribution EPHE starts from: MU0 and SIGMA0 over (10 tau_cr [s], My [N mm])."""
    return PolicyDistribution(MU0.copy(), SIGMA0.copy())


def to_flight(policy: np.ndarray) -> tuple[float, float]:
    """(tau_cr [s], My [N mm]) of a policy."""
    return float(policy[0]) / 10.0, float(policy[1])
