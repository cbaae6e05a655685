"""Statistics of the evidence package: pure functions of arrays and run records (no I/O).

Paired tests on matched seeds (sign-flip permutation, Cohen's d_z, Holm, a bootstrap interval of Delta CVaR),
per-method summaries over seeds (mean, worst, CVaR_40, t-interval CI95), Table IV's Delta J_lambda, rliable's
aggregates (IQM / mean with stratified-bootstrap intervals, performance profiles), the budget-parity audit and the
ablation interaction.
"""

from __future__ import annotations

import contextlib
import inspect
import itertools
import math
from collections.abc import Iterable, Iterator, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from sb3_core.common.risk import cvar, tail_size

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
    """Paired effect size d_z = mean(d) / sd(d) (sample sd, ddof = 1); NaN with fewer than 2 pairs or sd = 0.

    An sd at rounding level (identical differences such as 0.3 - 0.0 and 0.4 - 0.1) counts as 0: dividing by it
    would print an effect size of 10^15."""
    d = _pairs(candidate, baseline)
    if d.size < 2:
        return math.nan
    sd = float(d.std(ddof=1))
    scale = max(float(np.abs(d).max()), 1e-300)
    return float(d.mean()) / sd if sd > 1e-9 * scale else math.nan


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


# --------------------------------------------------------------------------------------------------------------
# Per-method summaries over training seeds (Table III's columns)

#: The tail level of CVaR_40 (alpha = 0.4, the paper's reporting level).
CVAR_ALPHA = 0.4
#: The paper's risk weight lambda of Eq. 1 ("the seeded rerun profile instantiates lambda = 0.95", Sec. IV),
#: used by Delta J_lambda := Delta Mean + lambda Delta CVaR_40 (Table IV).
PAPER_LAMBDA = 0.95


def _scores(scores: ArrayLike, name: str = "scores") -> np.ndarray:
    arr = np.asarray(scores, dtype=np.float64).ravel()
    if arr.size == 0:
        raise ValueError(f"{name} must not be empty")
    if not np.isfinite(arr).all():
        raise ValueError(f"{name} must be finite")
    return arr


@dataclass(frozen=True)
class Summary:
    """Per-method statistics over per-seed scores ``s_1..s_n`` (one score per training seed).

    Attributes:
        n: number of seeds.
        mean: ``(1/n) sum_i s_i``.
        worst: ``min_i s_i`` (the worst seed).
        cvar: ``CVaR_alpha`` over seeds, the mean of the ``k = max(1, ceil(alpha n))`` lowest scores
            (:func:`sb3_core.common.risk.cvar`).
        sd: sample standard deviation (ddof = 1; NaN for n = 1).
        ci_low, ci_high: t-interval ``mean -/+ t_{(1+c)/2, n-1} sd / sqrt(n)`` (NaN for n = 1).
        alpha: the CVaR tail level used.
        confidence: the interval's coverage ``c``.
    """

    n: int
    mean: float
    worst: float
    cvar: float
    sd: float
    ci_low: float
    ci_high: float
    alpha: float = CVAR_ALPHA
    confidence: float = 0.95

    @property
    def ci_half_width(self) -> float:
        return (self.ci_high - self.ci_low) / 2.0


def _check_confidence(confidence: float) -> None:
    if not 0.0 < confidence < 1.0:
        raise ValueError(f"confidence must be in (0, 1), got {confidence!r}")


def t_half_width(sd: ArrayLike, n: int, confidence: float = 0.95) -> np.ndarray:
    """Half-width of the Student-t interval of a mean of ``n >= 2`` scores: ``t_{(1+c)/2, n-1} * sd / sqrt(n)``,
    with ``sd`` the sample standard deviation (ddof = 1); elementwise over an array of ``sd``.

    Raises:
        ValueError: ``n < 2``, ``confidence`` outside ``(0, 1)``.
    """
    from scipy import stats as scipy_stats

    if n < 2:
        raise ValueError(f"a t-interval needs n >= 2 scores, got {n}")
    _check_confidence(confidence)
    return float(scipy_stats.t.ppf(0.5 + confidence / 2.0, n - 1)) * np.asarray(sd, dtype=np.float64) / math.sqrt(n)


def t_interval(scores: ArrayLike, confidence: float = 0.95) -> tuple[float, float]:
    """Student-t confidence interval of the mean: ``mean -/+ t_{(1+c)/2, n-1} * sd(ddof=1) / sqrt(n)``.

    Returns ``(nan, nan)`` for a single score (no spread to estimate).

    Raises:
        ValueError: empty or non-finite scores, ``confidence`` outside ``(0, 1)``.
    """
    x = _scores(scores)
    _check_confidence(confidence)
    if x.size < 2:
        return math.nan, math.nan
    half = float(t_half_width(x.std(ddof=1), x.size, confidence))
    m = float(x.mean())
    return m - half, m + half


def summary(scores: ArrayLike, alpha: float = CVAR_ALPHA, confidence: float = 0.95) -> Summary:
    """Mean, worst seed, ``CVaR_alpha`` over seeds (default CVaR_40) and the t-interval CI of the mean.

    ::

        mean  = (1/n) sum_i s_i
        worst = min_i s_i
        CVaR  = (1/k) sum_{j<=k} s_(j),  k = max(1, ceil(alpha n))       (lower tail: higher is better)
        CI    = mean -/+ t_{(1+c)/2, n-1} sd / sqrt(n)

    Raises:
        ValueError: empty or non-finite scores, bad ``alpha`` or ``confidence``.
    """
    x = _scores(scores)
    lo, hi = t_interval(x, confidence)
    return Summary(
        n=int(x.size),
        mean=float(x.mean()),
        worst=float(x.min()),
        cvar=cvar(x, alpha),
        sd=float(x.std(ddof=1)) if x.size >= 2 else math.nan,
        ci_low=lo,
        ci_high=hi,
        alpha=float(alpha),
        confidence=float(confidence),
    )


def delta_j_lambda(
    candidate: ArrayLike, baseline: ArrayLike, lam: float = PAPER_LAMBDA, alpha: float = CVAR_ALPHA
) -> float:
    """Table IV's ``Delta J_lambda := Delta Mean + lambda * Delta CVaR_alpha`` of paired per-seed scores.

    ``Delta Mean = mean(c) - mean(b)`` and ``Delta CVaR = CVaR_alpha(c) - CVaR_alpha(b)`` (each CVaR over the
    seeds of one method; it is NOT the CVaR of the paired differences). With Eq. 1's
    ``J = E[R] - lambda CVaR_alpha(-R) = E[R] + lambda cvar(R)`` this is ``J(c) - J(b)`` evaluated over seeds.
    ``lam`` defaults to the paper's ``lambda = 0.95`` (Sec. IV), ``alpha`` to 0.4 (CVaR_40).

    Raises:
        ValueError: unpaired, empty or non-finite samples; bad ``alpha``.
    """
    _pairs(candidate, baseline)
    c = _scores(candidate, "candidate")
    b = _scores(baseline, "baseline")
    return float(c.mean() - b.mean()) + float(lam) * (cvar(c, alpha) - cvar(b, alpha))


@dataclass(frozen=True)
class PairedComparison:
    """``candidate - baseline`` on paired seeds (Table IV's row, before the Holm adjustment).

    Attributes:
        n: number of pairs.
        delta_mean: ``mean(c - b)``.
        delta_worst: ``min(c) - min(b)``.
        delta_cvar: ``CVaR_alpha(c) - CVaR_alpha(b)``.
        delta_j: ``delta_mean + lam * delta_cvar`` (:func:`delta_j_lambda`).
        p_value: exact two-sided sign-flip test of ``mean(c - b) = 0`` (:func:`paired_permutation_test`).
        cohens_d: paired ``d_z = mean(d) / sd(d)`` (:func:`paired_cohens_d`).
        lam: the lambda used.
    """

    n: int
    delta_mean: float
    delta_worst: float
    delta_cvar: float
    delta_j: float
    p_value: float
    cohens_d: float
    lam: float


def compare_paired(
    candidate: ArrayLike, baseline: ArrayLike, lam: float = PAPER_LAMBDA, alpha: float = CVAR_ALPHA
) -> PairedComparison:
    """All of Table IV's paired quantities for one comparison (see :class:`PairedComparison`)."""
    d = _pairs(candidate, baseline)
    c = _scores(candidate, "candidate")
    b = _scores(baseline, "baseline")
    delta_cvar = cvar(c, alpha) - cvar(b, alpha)
    return PairedComparison(
        n=int(d.size),
        delta_mean=float(d.mean()),
        delta_worst=float(c.min() - b.min()),
        delta_cvar=float(delta_cvar),
        delta_j=float(d.mean()) + float(lam) * float(delta_cvar),
        p_value=paired_permutation_test(c, b),
        cohens_d=paired_cohens_d(c, b),
        lam=float(lam),
    )


def delta_cvar_interval(
    candidate: ArrayLike,
    baseline: ArrayLike,
    alpha: float = CVAR_ALPHA,
    confidence: float = 0.95,
    n_resamples: int = 20_000,
    seed: int = 0,
) -> tuple[float, float]:
    """Percentile bootstrap interval of ``Delta CVaR_alpha = CVaR_alpha(c) - CVaR_alpha(b)`` over paired seeds.

    Each resample draws n seed indices ``i*_1..i*_n`` with replacement, keeping a seed's two runs together, and
    computes ``CVaR_alpha(c[i*]) - CVaR_alpha(b[i*])``; the interval is the ``(1 - confidence) / 2`` and
    ``(1 + confidence) / 2`` quantiles of those ``n_resamples`` values. With few seeds the lower tail holds one or
    two scores, so the interval says how far a "not below" or "above" in CVaR_40 can be trusted.

    Raises:
        ValueError: unpaired, empty or non-finite samples; ``confidence`` outside ``(0, 1)``; ``n_resamples < 1``.
    """
    _pairs(candidate, baseline)
    c = _scores(candidate, "candidate")
    b = _scores(baseline, "baseline")
    _check_confidence(confidence)
    if n_resamples < 1:
        raise ValueError(f"n_resamples must be >= 1, got {n_resamples}")
    rng = np.random.default_rng(seed)
    k = tail_size(c.size, alpha)  # risk.cvar's tail, applied to every resample at once
    draws = rng.integers(0, c.size, size=(n_resamples, c.size))
    deltas = np.sort(c[draws], axis=1)[:, :k].mean(axis=1) - np.sort(b[draws], axis=1)[:, :k].mean(axis=1)
    low, high = np.quantile(deltas, [(1.0 - confidence) / 2.0, (1.0 + confidence) / 2.0])
    return float(low), float(high)


# --------------------------------------------------------------------------------------------------------------
# Aggregates over tasks (rliable)


def minmax_normalize(per_task: Mapping[str, Mapping[str, ArrayLike]]) -> dict[str, dict[str, np.ndarray]]:
    """Per-task min-max normalisation of returns across ALL runs of that task (every method, every seed).

    For task ``t`` with ``lo_t = min`` and ``hi_t = max`` over all of its scores::

        s' = (s - lo_t) / (hi_t - lo_t)            in [0, 1]; 0 = the worst run of the task, 1 = the best

    A task whose runs all have the same score maps to 0.5. The bounds are the observed runs, not an external
    random / expert reference, so the normalised values only compare the methods in this results folder.
    Success rates are already in [0, 1] and are not meant to go through this.

    Args:
        per_task: ``{task: {method: per-seed scores}}``.

    Returns:
        The same nesting with float64 arrays.
    """
    out: dict[str, dict[str, np.ndarray]] = {}
    for task, by_method in per_task.items():
        arrays = {m: _scores(v, f"{task}/{m}") for m, v in by_method.items()}
        if not arrays:
            out[task] = {}
            continue
        pooled = np.concatenate(list(arrays.values()))
        lo, hi = float(pooled.min()), float(pooled.max())
        if hi - lo <= 0.0:
            out[task] = {m: np.full_like(a, 0.5) for m, a in arrays.items()}
        else:
            out[task] = {m: (a - lo) / (hi - lo) for m, a in arrays.items()}
    return out


def iqm(scores: ArrayLike) -> float:
    """Interquartile mean: the 25%-trimmed mean of all entries (rliable's ``aggregate_iqm``).

    With ``N`` entries sorted, ``g = floor(0.25 N)`` are cut from each end and the remaining ``N - 2g`` averaged.
    """
    from scipy import stats as scipy_stats

    x = _scores(scores)
    return float(scipy_stats.trim_mean(x, proportiontocut=0.25, axis=None))


def _score_matrix(name: str, scores: ArrayLike) -> np.ndarray:
    arr = np.asarray(scores, dtype=np.float64)
    if arr.ndim != 2 or arr.size == 0:
        raise ValueError(f"{name}: scores must be a non-empty (n_seeds, n_tasks) matrix, got shape {arr.shape}")
    if not np.isfinite(arr).all():
        raise ValueError(f"{name}: scores must be finite")
    return arr


def _rliable() -> tuple[Any, Any]:
    try:
        from rliable import library, metrics
    except Exception as exc:  # arch 7 with pandas 3 fails at import with a TypeError
        raise ImportError(
            f"rliable could not be imported ({type(exc).__name__}: {exc}); rliable 1.2 needs arch < 8 with "
            "pandas < 3, or arch >= 8 (through rliable_compat)"
        ) from exc
    return library, metrics


@contextlib.contextmanager
def rliable_compat() -> Iterator[Any]:
    """Make rliable 1.2 work with arch >= 8 for the duration of the block; yields ``rliable.library``.

    rliable 1.2's ``StratifiedBootstrap`` passes ``random_state=`` to ``arch.bootstrap.IIDBootstrap``, which
    arch 8 removed (renamed ``seed``; arch 7 still takes it but fails to import under pandas 3). Where the
    installed arch lacks the keyword, ``library.StratifiedBootstrap`` is swapped for a subclass that sits an
    adapter between rliable's class and arch's in the MRO (``random_state`` -> ``seed``) and restored on exit;
    rliable's own code, including its index draws, runs unchanged. A no-op on an arch that takes the keyword.
    """
    library, _ = _rliable()
    import arch.bootstrap as arch_bs

    original = library.StratifiedBootstrap
    if "random_state" in inspect.signature(arch_bs.IIDBootstrap.__init__).parameters:
        yield library
        return

    class _SeedKeyword(arch_bs.IIDBootstrap):  # type: ignore[misc]
        def __init__(self, *args: Any, random_state: Any = None, **kwargs: Any) -> None:
            super().__init__(*args, seed=random_state, **kwargs)

    class _Stratified(original, _SeedKeyword):  # type: ignore[misc,valid-type]
        pass

    library.StratifiedBootstrap = _Stratified
    try:
        yield library
    finally:
        library.StratifiedBootstrap = original


class _seeded_global_numpy:
    """rliable's StratifiedBootstrap draws its indices from numpy's GLOBAL generator (np.random.choice), not
    from ``random_state``: seed it for the call and restore the caller's state afterwards."""

    def __init__(self, seed: int) -> None:
        self.seed = seed
        self.saved: Any = None

    def __enter__(self) -> None:
        self.saved = np.random.get_state()  # noqa: NPY002 (rliable draws from the global generator)
        np.random.seed(self.seed)  # noqa: NPY002

    def __exit__(self, *exc: object) -> None:
        np.random.set_state(self.saved)  # noqa: NPY002


@dataclass(frozen=True)
class Interval:
    """A point estimate with its bootstrap confidence interval."""

    point: float
    low: float
    high: float


def aggregate_estimates(
    score_dict: Mapping[str, ArrayLike], reps: int = 2000, confidence: float = 0.95, seed: int = 0
) -> dict[str, dict[str, Interval]]:
    """IQM and mean over (seed, task) with stratified-bootstrap percentile intervals (rliable).

    ``score_dict`` maps a method to its normalised scores, shape ``(n_seeds, n_tasks)``. For each method,
    ``rliable.library.get_interval_estimates`` resamples seeds with replacement within each task (stratified
    bootstrap, ``reps`` replicates) and takes percentile intervals of

    * IQM = ``rliable.metrics.aggregate_iqm`` (25% trimmed mean of all n_seeds x n_tasks entries);
    * mean = ``rliable.metrics.aggregate_mean`` (mean over tasks of the per-task means).

    Each method's bootstrap is seeded by ``seed`` on its own (numpy's global generator, which rliable uses, is
    seeded and then restored), so a method's interval does not depend on which other methods are present.

    Returns:
        ``{method: {"iqm": Interval, "mean": Interval}}``.
    """
    _, metrics = _rliable()

    def both(x: np.ndarray) -> np.ndarray:
        return np.array([metrics.aggregate_iqm(x), metrics.aggregate_mean(x)])

    out: dict[str, dict[str, Interval]] = {}
    for method, scores in score_dict.items():
        arr = _score_matrix(method, scores)
        with rliable_compat() as library, _seeded_global_numpy(seed):
            points, cis = library.get_interval_estimates(
                {method: arr},
                both,
                reps=reps,
                confidence_interval_size=confidence,
                random_state=np.random.RandomState(seed),
            )
        p, ci = np.asarray(points[method]), np.asarray(cis[method])
        out[method] = {
            "iqm": Interval(float(p[0]), float(ci[0, 0]), float(ci[1, 0])),
            "mean": Interval(float(p[1]), float(ci[0, 1]), float(ci[1, 1])),
        }
    return out


@dataclass(frozen=True)
class PerformanceProfile:
    """Score distributions ``P(score > tau)`` over a grid of thresholds, with bootstrap bands per method."""

    taus: np.ndarray
    profiles: dict[str, np.ndarray]
    lows: dict[str, np.ndarray]
    highs: dict[str, np.ndarray]


def performance_profile(
    score_dict: Mapping[str, ArrayLike],
    taus: ArrayLike | None = None,
    reps: int = 2000,
    confidence: float = 0.95,
    seed: int = 0,
) -> PerformanceProfile:
    """Run-score distributions (rliable's ``create_performance_profile``) of normalised scores.

    For each threshold ``tau``: ``F(tau) = (1 / (n_seeds n_tasks)) sum 1[s > tau]``, with stratified-bootstrap
    percentile bands. ``taus`` defaults to 51 points spanning [0, 1] (the range of min-max normalised scores).
    Seeded per method as in :func:`aggregate_estimates`.
    """
    grid = np.linspace(0.0, 1.0, 51) if taus is None else np.asarray(taus, dtype=np.float64).ravel()
    profiles: dict[str, np.ndarray] = {}
    lows: dict[str, np.ndarray] = {}
    highs: dict[str, np.ndarray] = {}
    for method, scores in score_dict.items():
        arr = _score_matrix(method, scores)
        with rliable_compat() as library, _seeded_global_numpy(seed):
            prof, cis = library.create_performance_profile(
                {method: arr}, grid, reps=reps, confidence_interval_size=confidence
            )
        profiles[method] = np.asarray(prof[method], dtype=np.float64)
        lows[method] = np.asarray(cis[method][0], dtype=np.float64)
        highs[method] = np.asarray(cis[method][1], dtype=np.float64)
    return PerformanceProfile(taus=grid, profiles=profiles, lows=lows, highs=highs)


# --------------------------------------------------------------------------------------------------------------
# Budget parity and the ablation interaction

#: Relative spread of mean environment steps between methods (of one task) that still passes the audit.
BUDGET_TOLERANCE = 0.05
_STEP_KINDS = ("total", "train", "gate")


@dataclass(frozen=True)
class StepStats:
    n_runs: int
    mean: float
    min: float
    max: float


@dataclass(frozen=True)
class BudgetParity:
    """Budget-parity audit of environment steps.

    Attributes:
        per_task: ``{task: {method: {"total" | "train" | "gate": StepStats}}}``.
        budget: ``{task: {method: sorted distinct requested budgets}}``.
        rel_delta: ``{task: (max_m mean_total_m - min_m mean_total_m) / max_m mean_total_m}`` over methods.
        max_rel_delta: the largest ``rel_delta`` over tasks (0 with fewer than two methods).
        tolerance: the PASS threshold.
        flag: ``"PASS"`` if ``max_rel_delta <= tolerance`` else ``"WARN"``.
    """

    per_task: dict[str, dict[str, dict[str, StepStats]]]
    budget: dict[str, dict[str, list[int]]]
    rel_delta: dict[str, float]
    max_rel_delta: float
    tolerance: float
    flag: str


def budget_parity(runs: Iterable[Mapping[str, Any]], tolerance: float = BUDGET_TOLERANCE) -> BudgetParity:
    """Environment steps per method and task (``env_steps``: total, train, gate: mean / min / max over runs).

    The audited quantity is the total (train + gate) steps, compared between methods within a task::

        rel_delta_task = (max_m mean_total - min_m mean_total) / max_m mean_total

    ``flag`` is PASS when the largest ``rel_delta`` over tasks is ``<= tolerance`` (default 5%), WARN otherwise.
    Runs are grouped by their ``task`` field, then ``method``; runs without ``env_steps`` are ignored.
    """
    steps: dict[str, dict[str, dict[str, list[float]]]] = {}
    budgets: dict[str, dict[str, set[int]]] = {}
    for run in runs:
        env_steps = run.get("env_steps")
        if not isinstance(env_steps, Mapping):
            continue
        task, method = str(run.get("task")), str(run.get("method"))
        by_kind = steps.setdefault(task, {}).setdefault(method, {k: [] for k in _STEP_KINDS})
        for kind in _STEP_KINDS:
            value = env_steps.get(kind)
            by_kind[kind].append(float(value) if value is not None else (0.0 if kind == "gate" else math.nan))
        if run.get("budget") is not None:
            budgets.setdefault(task, {}).setdefault(method, set()).add(int(run["budget"]))
    per_task: dict[str, dict[str, dict[str, StepStats]]] = {}
    rel_delta: dict[str, float] = {}
    for task, by_method in steps.items():
        per_task[task] = {}
        for method, by_kind in by_method.items():
            per_task[task][method] = {}
            for kind, values in by_kind.items():
                v = np.asarray(values, dtype=np.float64)
                v = v[np.isfinite(v)]
                per_task[task][method][kind] = (
                    StepStats(int(v.size), float(v.mean()), float(v.min()), float(v.max()))
                    if v.size
                    else StepStats(0, math.nan, math.nan, math.nan)
                )
        means = [s["total"].mean for s in per_task[task].values() if math.isfinite(s["total"].mean)]
        rel_delta[task] = (max(means) - min(means)) / max(means) if len(means) >= 2 and max(means) > 0 else 0.0
    worst = max(rel_delta.values(), default=0.0)
    return BudgetParity(
        per_task=per_task,
        budget={t: {m: sorted(b) for m, b in bm.items()} for t, bm in budgets.items()},
        rel_delta=rel_delta,
        max_rel_delta=float(worst),
        tolerance=float(tolerance),
        flag="PASS" if worst <= tolerance else "WARN",
    )


@dataclass(frozen=True)
class InteractionResidual:
    """Gate x history interaction of the 2x2 ablation, per paired seed ``i``::

        r_i = J_i(full) - J_i(no_gate) - J_i(no_history) + J_i(no_history_no_gate)

    ``r < 0``: removing both costs more than the sum of removing each (worse than additive).
    ``p_value``: exact sign-flip test of ``mean(r) = 0``.
    """

    per_seed: np.ndarray
    mean: float
    p_value: float
    n: int


def interaction_residual(
    full: ArrayLike, no_gate: ArrayLike, no_history: ArrayLike, no_history_no_gate: ArrayLike
) -> InteractionResidual:
    """The 2x2 interaction residual ``J(full) - J(no_gate) - J(no_history) + J(no_history_no_gate)``.

    All four arrays hold per-seed scores ``J_i`` paired by training seed (same order). Returns the per-seed
    residuals, their mean and the exact two-sided sign-flip p-value of the mean against 0.

    Raises:
        ValueError: arrays of different lengths, empty or non-finite.
    """
    f = _scores(full, "full")
    arrays = [_scores(a, n) for a, n in ((no_gate, "no_gate"), (no_history, "no_history"))]
    both = _scores(no_history_no_gate, "no_history_no_gate")
    if any(a.shape != f.shape for a in (*arrays, both)):
        raise ValueError("interaction_residual needs four paired arrays of the same length")
    r = f - arrays[0] - arrays[1] + both
    return InteractionResidual(
        per_seed=r, mean=float(r.mean()), p_value=paired_permutation_test(r, np.zeros_like(r)), n=int(r.size)
    )


def late_window(timesteps: ArrayLike, fraction: float) -> np.ndarray:
    """Mask of a training curve's episodes in its last ``fraction`` of env steps: ``t_k > (1 - fraction) * T``,
    ``T`` the last episode's env step.

    Raises:
        ValueError: ``fraction`` outside ``(0, 1]``.
    """
    if not 0.0 < fraction <= 1.0:
        raise ValueError(f"fraction must be in (0, 1], got {fraction!r}")
    t = np.asarray(timesteps, dtype=np.float64).ravel()
    end = float(t.max()) if t.size else 0.0
    return t > (1.0 - fraction) * end


def late_rise(timesteps: ArrayLike, returns: ArrayLike, fraction: float = 0.25) -> float:
    """How much a training curve still rises over its last ``fraction`` of env steps: the least-squares slope ``b``
    of ``R_k ~ a + b * t_k``, fitted to the episodes of :func:`late_window`, times the span ``fraction * T``
    (``T``: the last episode's env step). Near 0 where the curve has flattened.

    Raises:
        ValueError: ``fraction`` outside ``(0, 1]``, arrays of different lengths, or fewer than two distinct env
            steps in the window.
    """
    t = np.asarray(timesteps, dtype=np.float64).ravel()
    r = np.asarray(returns, dtype=np.float64).ravel()
    window = late_window(t, fraction)
    if t.shape != r.shape:
        raise ValueError(f"timesteps and returns differ in length: {t.size} and {r.size}")
    if np.unique(t[window]).size < 2:
        raise ValueError(f"the last {fraction:.0%} of the curve has fewer than two distinct env steps")
    slope = np.polyfit(t[window], r[window], 1)[0]
    return float(slope * fraction * t.max())
