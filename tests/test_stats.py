"""Paired statistics against hand-computed values and scipy."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats as scipy_stats

from sb3_core.evidence.stats import delta_cvar_interval, holm_adjust, paired_cohens_d, paired_permutation_test


def test_permutation_test_by_hand() -> None:
    # d = (1, 2, 3): |mean| = 2. Of the 8 sign vectors, |s.d|/3 >= 2 only for (+,+,+) and (-,-,-): p = 2/8
    assert paired_permutation_test([1, 2, 3], [0, 0, 0]) == pytest.approx(0.25)
    # d = (1, -1): every sign vector gives |mean| >= 0 -> p = 1
    assert paired_permutation_test([1, 0], [0, 1]) == 1.0


def test_permutation_test_matches_scipy() -> None:
    rng = np.random.default_rng(0)
    a, b = rng.normal(0.3, 1.0, 12), rng.normal(0.0, 1.0, 12)
    ours = paired_permutation_test(a, b)
    ref = scipy_stats.permutation_test(
        (a, b), lambda x, y: np.mean(x - y), permutation_type="samples", n_resamples=np.inf, alternative="two-sided"
    )
    assert ours == pytest.approx(ref.pvalue, abs=1e-12)


def test_permutation_test_monte_carlo_beyond_twenty_pairs() -> None:
    rng = np.random.default_rng(1)
    d = rng.normal(0.0, 1.0, 30)
    p = paired_permutation_test(d, np.zeros(30), n_resamples=20_000, seed=3)
    ref = scipy_stats.ttest_1samp(d, 0.0).pvalue  # close to the permutation p for normal data
    assert 0.0 < p <= 1.0 and abs(p - ref) < 0.05


def test_cohens_d_and_holm_by_hand() -> None:
    # d = (1, 2, 3): mean 2, sd 1
    assert paired_cohens_d([1, 2, 3], [0, 0, 0]) == pytest.approx(2.0)
    # identical differences up to rounding (0.3 - 0.0 vs 0.4 - 0.1): no effect size, not 10^15
    assert math.isnan(paired_cohens_d([0.0, 0.1], [0.3, 0.4]))
    # p = (0.01, 0.04, 0.03), m = 3: sorted 0.01*3 = 0.03, 0.03*2 = 0.06, 0.04*1 = 0.04 -> monotone 0.06
    np.testing.assert_allclose(holm_adjust([0.01, 0.04, 0.03]), [0.03, 0.06, 0.06])
    np.testing.assert_allclose(holm_adjust([0.5, 0.9]), [1.0, 1.0])


def test_delta_cvar_interval_by_hand() -> None:
    # c = (0, 0, 3), b = 0: CVaR_40 of 3 scores is the mean of the k = 2 lowest. A resample holding the 3 m times
    # gives Delta 0 (m = 0, 1; probability 20/27 = 0.741), 1.5 (m = 2; 6/27) or 3 (m = 3; 1/27): the 5% quantile
    # is 0 and the 95% quantile 1.5 (0.741 < 0.95 < 0.963)
    assert delta_cvar_interval([0, 0, 3], [0, 0, 0], confidence=0.9) == (0.0, 1.5)
    # a constant shift moves every resample's CVaR by it
    assert delta_cvar_interval([6, 7, 9, 13], [1, 2, 4, 8]) == pytest.approx((5.0, 5.0))
    # one seed: the resamples are that seed
    assert delta_cvar_interval([2.0], [3.5]) == (-1.5, -1.5)
    ours, theirs = [0, 4, 1, 7], [2, 2, 5, 1]
    assert delta_cvar_interval(ours, theirs, seed=3) == delta_cvar_interval(ours, theirs, seed=3)


@pytest.mark.parametrize("a, b", [([1, 2], [1]), ([], []), ([np.nan], [0.0])])
def test_bad_pairs_raise(a, b) -> None:
    with pytest.raises(ValueError):
        paired_permutation_test(a, b)
    with pytest.raises(ValueError):
        delta_cvar_interval(a, b)


@pytest.mark.parametrize("kwargs", [{"confidence": 1.0}, {"confidence": 0.0}, {"n_resamples": 0}])
def test_delta_cvar_interval_bad_arguments(kwargs) -> None:
    with pytest.raises(ValueError):
        delta_cvar_interval([1, 2], [0, 1], **kwargs)


# ------------------------------------------------------------------------------------------------------------
# summaries, Delta J_lambda, aggregates, budget parity, interaction residual

from sb3_core.evidence.stats import (  # noqa: E402
    PAPER_LAMBDA,
    aggregate_estimates,
    budget_parity,
    compare_paired,
    delta_j_lambda,
    interaction_residual,
    iqm,
    late_rise,
    late_window,
    minmax_normalize,
    performance_profile,
    rliable_compat,
    summary,
    t_half_width,
    t_interval,
)


def test_summary_by_hand_and_ci_against_scipy() -> None:
    s = summary([4.0, 1.0, 3.0, 2.0, 5.0])
    # k = ceil(0.4 * 5) = 2 lowest seeds: (1 + 2) / 2
    assert (s.n, s.mean, s.worst, s.cvar) == (5, 3.0, 1.0, 1.5)
    lo, hi = scipy_stats.t.interval(0.95, 4, loc=3.0, scale=scipy_stats.sem([4.0, 1.0, 3.0, 2.0, 5.0]))
    assert (s.ci_low, s.ci_high) == (pytest.approx(lo), pytest.approx(hi))
    assert s.ci_half_width == pytest.approx((hi - lo) / 2)
    assert np.isnan(t_interval([1.0])[0]) and np.isnan(summary([1.0]).sd)
    with pytest.raises(ValueError):
        summary([])


def test_t_half_width_by_hand() -> None:
    # n = 4, sd = 2: t_{0.975, 3} = 3.182446 -> 3.182446 * 2 / sqrt(4) = 3.182446; elementwise over an array of sd
    assert t_half_width(2.0, 4) == pytest.approx(3.182446, abs=1e-6)
    assert t_half_width([0.0, 2.0, 4.0], 4) == pytest.approx([0.0, 3.182446, 6.364892], abs=1e-6)
    with pytest.raises(ValueError, match="n >= 2"):
        t_half_width(1.0, 1)
    with pytest.raises(ValueError):
        t_half_width(1.0, 4, confidence=1.0)


def test_delta_j_lambda_by_hand() -> None:
    c, b = [1.0, 2.0, 3.0, 4.0], [0.0, 0.0, 2.0, 2.0]
    # Delta mean = 2.5 - 1 = 1.5; CVaR_40 (k = 2): 1.5 - 0 = 1.5 -> 1.5 + 0.95 * 1.5
    assert PAPER_LAMBDA == 0.95
    assert delta_j_lambda(c, b) == pytest.approx(1.5 + 0.95 * 1.5)
    assert delta_j_lambda(c, b, lam=0.0) == pytest.approx(1.5)
    cmp = compare_paired(c, b, lam=0.5)
    assert (cmp.n, cmp.delta_mean, cmp.delta_worst, cmp.delta_cvar) == (4, 1.5, 1.0, 1.5)
    assert cmp.delta_j == pytest.approx(1.5 + 0.5 * 1.5)
    assert cmp.p_value == paired_permutation_test(c, b) and cmp.cohens_d == paired_cohens_d(c, b)
    with pytest.raises(ValueError):
        delta_j_lambda([1.0, 2.0], [1.0])


def test_minmax_normalize_per_task() -> None:
    out = minmax_normalize({"a": {"x": [0.0, 10.0], "y": [5.0]}, "b": {"x": [3.0, 3.0], "y": [3.0]}})
    np.testing.assert_allclose(out["a"]["x"], [0.0, 1.0])
    np.testing.assert_allclose(out["a"]["y"], [0.5])
    np.testing.assert_allclose(out["b"]["x"], [0.5, 0.5])  # constant task -> 0.5


def test_iqm_by_hand() -> None:
    # 8 entries: cut floor(0.25 * 8) = 2 from each end -> mean(3, 4, 5, 6)
    assert iqm(np.arange(1.0, 9.0).reshape(4, 2)) == pytest.approx(4.5)
    # an outlier does not move the IQM
    assert iqm([1.0, 2.0, 3.0, 1000.0]) == pytest.approx(2.5)


def _rliable_direct(arr: np.ndarray, func, seed: int, reps: int):
    # rliable draws its resampling indices from numpy's global generator: seed it as aggregate_estimates does
    with rliable_compat() as library:
        state = np.random.get_state()  # noqa: NPY002
        np.random.seed(seed)  # noqa: NPY002
        try:
            return library.get_interval_estimates({"m": arr}, func, reps=reps, random_state=np.random.RandomState(seed))
        finally:
            np.random.set_state(state)  # noqa: NPY002


def test_aggregate_estimates_match_rliable_directly() -> None:
    from rliable import metrics

    rng = np.random.default_rng(5)
    scores = {"core": rng.uniform(size=(5, 3)), "ppo": rng.uniform(size=(4, 3))}
    ours = aggregate_estimates(scores, reps=300, seed=7)
    for method, arr in scores.items():
        points, cis = _rliable_direct(
            arr, lambda x: np.array([metrics.aggregate_iqm(x), metrics.aggregate_mean(x)]), seed=7, reps=300
        )
        assert ours[method]["iqm"].point == pytest.approx(iqm(arr))
        assert ours[method]["mean"].point == pytest.approx(arr.mean())
        np.testing.assert_allclose([ours[method]["iqm"].low, ours[method]["iqm"].high], cis["m"][:, 0])
        np.testing.assert_allclose([ours[method]["mean"].low, ours[method]["mean"].high], cis["m"][:, 1])
        assert ours[method]["iqm"].low <= ours[method]["iqm"].point <= ours[method]["iqm"].high
    # deterministic, independent of the other methods present, and the global generator is left alone
    np.random.seed(123)  # noqa: NPY002
    before = np.random.get_state()[1].copy()  # noqa: NPY002
    again = aggregate_estimates({"ppo": scores["ppo"]}, reps=300, seed=7)
    assert again["ppo"] == ours["ppo"]
    np.testing.assert_array_equal(np.random.get_state()[1], before)  # noqa: NPY002


def test_performance_profile_matches_rliable() -> None:
    arr = np.random.default_rng(2).uniform(size=(4, 2))
    taus = np.linspace(0, 1, 11)
    prof = performance_profile({"m": arr}, taus=taus, reps=200, seed=3)
    np.testing.assert_allclose(prof.profiles["m"], [(arr > t).mean() for t in taus])
    with rliable_compat() as library:
        state = np.random.get_state()  # noqa: NPY002
        np.random.seed(3)  # noqa: NPY002
        _, cis = library.create_performance_profile({"m": arr}, taus, reps=200)
        np.random.set_state(state)  # noqa: NPY002
    np.testing.assert_allclose(prof.lows["m"], cis["m"][0])
    np.testing.assert_allclose(prof.highs["m"], cis["m"][1])


def _run(task: str, method: str, total: int, gate: int = 0) -> dict:
    return {
        "task": task,
        "method": method,
        "budget": 1000,
        "env_steps": {"total": total, "train": total - gate, "gate": gate},
    }


def test_budget_parity_flags() -> None:
    runs = [_run("t", "core", 1000, 400), _run("t", "core", 1020, 500), _run("t", "ppo", 1000), _run("u", "ppo", 5)]
    audit = budget_parity(runs)
    core = audit.per_task["t"]["core"]
    assert (core["total"].mean, core["total"].min, core["total"].max) == (1010.0, 1000.0, 1020.0)
    assert core["gate"].mean == 450.0 and core["train"].mean == 560.0
    assert audit.rel_delta["t"] == pytest.approx(10 / 1010) and audit.rel_delta["u"] == 0.0
    assert audit.flag == "PASS" and audit.budget["t"]["core"] == [1000]
    assert budget_parity(runs + [_run("t", "trpo_u", 1200)]).flag == "WARN"


def test_interaction_residual_by_hand() -> None:
    full, ng, nh, both = [4.0, 5.0, 6.0], [3.0, 3.0, 3.0], [2.0, 2.0, 2.0], [1.0, 2.0, 3.0]
    res = interaction_residual(full, ng, nh, both)
    np.testing.assert_allclose(res.per_seed, [0.0, 2.0, 4.0])
    assert res.mean == pytest.approx(2.0) and res.n == 3
    assert res.p_value == paired_permutation_test([0.0, 2.0, 4.0], [0.0, 0.0, 0.0])
    with pytest.raises(ValueError):
        interaction_residual(full, ng, nh, [1.0])


def test_late_rise_is_the_fitted_slope_over_the_window_times_its_span() -> None:
    steps = [1, 2, 3, 4, 5, 6, 7, 8]
    # window t > (1 - 0.5) * 8 = 4: returns 10, 12, 14, 16 on t = 5..8, slope 2, span 4
    assert late_rise(steps, [9, 9, 9, 9, 10, 12, 14, 16], fraction=0.5) == pytest.approx(8.0)
    # window t > 5.6: (6, 1), (7, 3), (8, 2); slope cov / var = 1 / 2, span 0.3 * 8 = 2.4
    assert late_rise(steps, [0, 0, 0, 0, 0, 1, 3, 2], fraction=0.3) == pytest.approx(1.2)
    assert late_rise(steps, [5.0] * 8) == pytest.approx(0.0, abs=1e-12)
    with pytest.raises(ValueError, match="fraction"):
        late_rise(steps, [5.0] * 8, fraction=0.0)
    with pytest.raises(ValueError, match="differ in length"):
        late_rise(steps, [5.0] * 7)
    with pytest.raises(ValueError, match="fewer than two"):
        late_rise(steps, [5.0] * 8, fraction=0.1)


def test_late_window_keeps_the_episodes_after_one_minus_fraction_of_the_last_step() -> None:
    # T = 8: fraction 0.25 keeps t > 6, fraction 1 keeps every t > 0
    assert late_window([2, 4, 6, 7, 8], 0.25).tolist() == [False, False, False, True, True]
    assert late_window([2, 4, 6, 7, 8], 1.0).all()
    with pytest.raises(ValueError, match="fraction"):
        late_window([1, 2], 1.5)
