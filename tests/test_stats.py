"""Paired statistics against hand-computed values and scipy."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import stats as scipy_stats

from sb3_core.evidence.stats import holm_adjust, paired_cohens_d, paired_permutation_test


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
    # p = (0.01, 0.04, 0.03), m = 3: sorted 0.01*3 = 0.03, 0.03*2 = 0.06, 0.04*1 = 0.04 -> monotone 0.06
    np.testing.assert_allclose(holm_adjust([0.01, 0.04, 0.03]), [0.03, 0.06, 0.06])
    np.testing.assert_allclose(holm_adjust([0.5, 0.9]), [1.0, 1.0])


@pytest.mark.parametrize("a, b", [([1, 2], [1]), ([], []), ([np.nan], [0.0])])
def test_bad_pairs_raise(a, b) -> None:
    with pytest.raises(ValueError):
        paired_permutation_test(a, b)
