"""Paired statistics on matched seeds: pure functions of arrays (no I/O)."""

from __future__ import annotations

import itertools
import math

import numpy as np
from numpy.typing import ArrayLike

#: Up to this many pairs the sign-flip test enumerates all 2^n sign patterns.
EXACT_MAX_PAIRS = 20


def _pairs(candidate: ArrayLike, baseline: ArrayLike) -> np.ndarray:
    a = np.asarray(candidate, dtype=np.float64).ravel()
    b = np.asarray(baseline, dtype=np.float64).ravel()
    if a.shape != b.shape:
        raise ValueError(f"paired samples must have the same length, got {a.size} and {b.size}")
    if a.size == 0:
        raise ValueError("paired samples must not be empty")
    if not (np.isfinite(a).all() and np.isfinite(b).all()):
        raise ValueError("paired samples must be finite")
    return a - b


def paired_permutation_test(
    candidate: ArrayLike, baseline: ArrayLike, n_resamples: int = 100_000, seed: int = 0
) -> float:
    """Two-sided sign-flip permutation test of the mean paired difference d_i = candidate_i - baseline_i.

    Under H0 (exchangeable pairs) each d_i keeps its size and gets a random sign; the p-value is
    ``P(|mean(s * d)| >= |mean(d)|)`` over sign vectors s. Exact (all 2^n vectors) for n <= 20 pairs; beyond,
    Monte Carlo with ``n_resamples`` draws, counting the observed one (p = (1 + hits) / (1 + n_resamples)).
    """
    d = _pairs(candidate, baseline)
    observed = abs(d.mean())
    tolerance = 1e-12 * max(1.0, float(np.abs(d).max()))
    if d.size <= EXACT_MAX_PAIRS:
        signs = np.array(list(itertools.product((1.0, -1.0), repeat=d.size)))
        return float(np.mean(np.abs(signs @ d) / d.size >= observed - tolerance))
    rng = np.random.default_rng(seed)
    signs = rng.choice((1.0, -1.0), size=(n_resamples, d.size))
    hits = int(np.sum(np.abs(signs @ d) / d.size >= observed - tolerance))
    return (1 + hits) / (1 + n_resamples)


def paired_cohens_d(candidate: ArrayLike, baseline: ArrayLike) -> float:
    """Paired effect size d_z = mean(d) / sd(d) (sample sd, ddof = 1); NaN with fewer than 2 pairs or sd = 0."""
    d = _pairs(candidate, baseline)
    if d.size < 2:
        return math.nan
    sd = float(d.std(ddof=1))
    return float(d.mean()) / sd if sd > 0 else math.nan


def holm_adjust(p_values: ArrayLike) -> np.ndarray:
    """Holm-Bonferroni adjusted p-values (step-down, monotone, capped at 1), in the input order.

    With p sorted ascending, p_(i)^adj = max_{j <= i} min(1, (m - j + 1) p_(j)).
    """
    p = np.asarray(p_values, dtype=np.float64).ravel()
    if ((p < 0) | (p > 1) | ~np.isfinite(p)).any():
        raise ValueError("p-values must be in [0, 1]")
    m = p.size
    order = np.argsort(p, kind="stable")
    scaled = np.minimum(1.0, (m - np.arange(m)) * p[order])
    adjusted = np.maximum.accumulate(scaled)
    out = np.empty(m)
    out[order] = adjusted
    return out
