"""Hand-computed checks of the Eq. 1 risk estimators (sb3_core.common.risk)."""

from __future__ import annotations

import numpy as np
import pytest

from sb3_core.common.risk import (
    cvar,
    cvar_advantages,
    risk_weighted_advantages,
    tail_size,
    tail_weighted_advantages,
    tamar_cvar_weights,
    validate_alpha,
    validate_nonneg,
    value_at_risk,
)

RETURNS = np.array([3.0, 1.0, 4.0, 1.0, 5.0, 9.0, 2.0, 6.0])


def test_var_cvar_hand_values() -> None:
    # n = 8, alpha = 0.4: k = ceil(3.2) = 4; sorted = [1, 1, 2, 3, 4, 5, 6, 9]
    # VaR = sorted[3] = 3;  CVaR = (1 + 1 + 2 + 3) / 4 = 1.75
    assert value_at_risk(RETURNS, 0.4) == 3.0
    assert cvar(RETURNS, 0.4) == pytest.approx(1.75)


def test_var_cvar_limits() -> None:
    # alpha = 1: k = n, VaR = max = 9, CVaR = mean = 31 / 8
    assert value_at_risk(RETURNS, 1.0) == 9.0
    assert cvar(RETURNS, 1.0) == pytest.approx(31 / 8)
    # tiny alpha: k = max(1, ceil(8e-6)) = 1 -> the minimum
    assert value_at_risk(RETURNS, 1e-6) == 1.0
    assert cvar(RETURNS, 1e-6) == 1.0
    # a single trajectory is its own tail
    assert value_at_risk([-2.5], 0.4) == -2.5
    assert cvar([-2.5], 0.4) == -2.5


def test_tail_size_float_rounding() -> None:
    assert tail_size(10, 0.7) == 7  # 0.7 * 10 = 7.000000000000001 in floats; ceil must give 7, not 8
    assert tail_size(5, 0.4) == 2  # ceil(2.0)
    assert tail_size(3, 0.1) == 1  # ceil(0.3)
    assert tail_size(8, 0.4) == 4  # ceil(3.2)
    with pytest.raises(ValueError, match="n must be"):
        tail_size(0, 0.5)


def test_objective_sign_convention() -> None:
    # CVaR_alpha(-R) (a loss) = -cvar(R, alpha): the lower-tail mean of -R's upper tail.
    losses = -RETURNS
    k = tail_size(RETURNS.size, 0.4)
    loss_cvar = float(np.mean(np.sort(losses)[::-1][:k]))  # mean of the k largest losses
    assert loss_cvar == pytest.approx(-cvar(RETURNS, 0.4))


def test_tamar_weights_hand_values() -> None:
    # VaR = 3; R_i <= 3 for R in {3, 1, 1, 2}: (R - 3) / 0.4 = 0, -5, -5, -2.5; others 0
    w = tamar_cvar_weights(RETURNS, 0.4)
    np.testing.assert_allclose(w, [0.0, -5.0, 0.0, -5.0, 0.0, 0.0, -2.5, 0.0])
    assert np.all(w <= 0.0)


def test_tamar_estimator_matches_true_gradient() -> None:
    # R ~ N(mu, 1): cvar(R, alpha) = mu + const, so d cvar / d mu = 1; the score function is (R - mu).
    rng = np.random.default_rng(0)
    mu = 0.3
    r = rng.normal(mu, 1.0, size=200_000)
    grad = float(np.mean(tamar_cvar_weights(r, 0.4) * (r - mu)))
    assert grad == pytest.approx(1.0, abs=0.03)


def test_risk_weighted_advantages_hand_values() -> None:
    # returns [10, 0, 2, 1], alpha 0.75: k = ceil(3) = 3, sorted [0, 1, 2, 10] -> VaR = 2
    # w = [0, (0 - 2)/0.75, 0, (1 - 2)/0.75] = [0, -8/3, 0, -4/3]; lam = 0.5 -> lam * w = [0, -4/3, 0, -2/3]
    adv = np.array([[1.0, 2.0, 3.0], [4.0, 5.0, 6.0]])
    ids = np.array([[0, 0, 1], [1, 3, 2]])
    out = risk_weighted_advantages(adv, ids, [10.0, 0.0, 2.0, 1.0], alpha=0.75, lam=0.5)
    np.testing.assert_allclose(out, [[1.0, 2.0, 5 / 3], [8 / 3, 13 / 3, 6.0]])
    assert out.shape == adv.shape
    np.testing.assert_array_equal(adv, [[1.0, 2.0, 3.0], [4.0, 5.0, 6.0]])  # input untouched


def test_tail_weighted_advantages_hand_values() -> None:
    # returns [10, 0, 2, 1], alpha 0.75: VaR = 2, tail = trajectories 1, 2, 3 (R <= 2); lam = 0.5
    # tail steps get 1 + 0.5 / 0.75 = 5/3, the others 1; every advantage keeps its sign
    adv = np.array([[1.0, 2.0, -3.0], [4.0, 5.0, 6.0]])
    ids = np.array([[0, 0, 1], [1, 3, 2]])
    out = tail_weighted_advantages(adv, ids, [10.0, 0.0, 2.0, 1.0], alpha=0.75, lam=0.5)
    np.testing.assert_allclose(out, [[1.0, 2.0, -5.0], [20 / 3, 25 / 3, 10.0]])
    np.testing.assert_array_equal(adv, [[1.0, 2.0, -3.0], [4.0, 5.0, 6.0]])  # input untouched
    assert np.all(np.sign(out) == np.sign(adv))
    np.testing.assert_array_equal(tail_weighted_advantages(adv, ids, [10.0, 0.0, 2.0, 1.0], 0.75, 0.0), adv)


def test_cvar_advantages_dispatches_by_name() -> None:
    adv, ids, rets = np.array([1.0, -1.0]), np.array([0, 1]), [3.0, 0.0]
    np.testing.assert_array_equal(
        cvar_advantages("tamar", adv, ids, rets, 0.5, 1.0), risk_weighted_advantages(adv, ids, rets, 0.5, 1.0)
    )
    np.testing.assert_array_equal(
        cvar_advantages("tail_advantage", adv, ids, rets, 0.5, 1.0), tail_weighted_advantages(adv, ids, rets, 0.5, 1.0)
    )
    with pytest.raises(ValueError, match="cvar_estimator"):
        cvar_advantages("quantile", adv, ids, rets, 0.5, 1.0)


def test_risk_weighted_advantages_lam_zero_and_dtype() -> None:
    adv = np.array([0.5, -1.0], dtype=np.float32)
    out = risk_weighted_advantages(adv, np.array([0, 1]), [1.0, -1.0], alpha=0.5, lam=0.0)
    np.testing.assert_array_equal(out, adv)
    assert out is not adv and out.dtype == np.float32
    out = risk_weighted_advantages(adv, np.array([0, 1]), [1.0, -1.0], alpha=0.5, lam=1.0)
    # k = 1, VaR = -1: both weights 0 (the tail trajectory sits exactly at VaR)
    np.testing.assert_array_equal(out, adv)
    assert out.dtype == np.float32


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"trajectory_ids": np.array([0, 1])}, "shape of advantages"),
        ({"trajectory_ids": np.array([0.0, 1.0, 0.0])}, "integers"),
        ({"trajectory_ids": np.array([0, 2, 0])}, "must index"),
        ({"trajectory_ids": np.array([0, -1, 0])}, "must index"),
        ({"lam": -0.1}, "lam must be"),
        ({"alpha": 0.0}, r"alpha must be in \(0, 1\]"),
        ({"trajectory_returns": [1.0, np.nan]}, "finite"),
        ({"trajectory_returns": []}, "empty"),
    ],
)
def test_risk_weighted_advantages_errors(kwargs: dict, match: str) -> None:
    args = {
        "advantages": np.zeros(3),
        "trajectory_ids": np.array([0, 1, 0]),
        "trajectory_returns": [1.0, 2.0],
        "alpha": 0.5,
        "lam": 1.0,
    }
    args.update(kwargs)
    with pytest.raises(ValueError, match=match):
        risk_weighted_advantages(**args)


@pytest.mark.parametrize("alpha", [0.0, -0.1, 1.5, float("nan"), True, "0.4"])
def test_validate_alpha_errors(alpha: object) -> None:
    with pytest.raises(ValueError, match=r"alpha must be in \(0, 1\], got"):
        validate_alpha(alpha)  # type: ignore[arg-type]


def test_validators_ok_and_names() -> None:
    assert validate_alpha(1) == 1.0
    assert validate_nonneg("lam", 0) == 0.0
    with pytest.raises(ValueError, match="risk_alpha must be in"):
        validate_alpha(2.0, name="risk_alpha")
    for bad in (-1.0, float("inf"), float("nan")):
        with pytest.raises(ValueError, match="lam must be a finite number >= 0"):
            validate_nonneg("lam", bad)


@pytest.mark.parametrize("bad", [[], [[1.0, 2.0]], [1.0, float("inf")]])
def test_returns_validation(bad: list) -> None:
    with pytest.raises(ValueError, match="returns"):
        cvar(bad, 0.4)
    with pytest.raises(ValueError, match="returns"):
        value_at_risk(bad, 0.4)
