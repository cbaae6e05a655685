"""Risk estimators for the CORE objective (Eq. 1 of the paper).

Eq. 1::

    J(theta) = E[R] - lambda * CVaR_alpha(-R)

``CVaR_alpha(-R)`` is the expected *loss* in the worst alpha-fraction of outcomes. Working with returns
instead of losses, ``CVaR_alpha(-R) = -cvar(R, alpha)`` where :func:`cvar` is the lower-tail mean of the
returns, so::

    J = E[R] - lambda * CVaR_alpha(-R) = E[R] + lambda * cvar(R, alpha).

Everything in this module uses the *return* convention: :func:`value_at_risk` and :func:`cvar` are low
numbers for bad outcomes, and maximising ``cvar`` improves the tail.

Finite-sample definitions (empirical distribution of ``n`` returns, 1-based order statistics
``R_(1) <= ... <= R_(n)``), matching the paper's ``q_k = max(1, ceil(alpha n))``::

    k        = max(1, ceil(alpha * n))
    VaR_alpha = R_(k)
    CVaR_alpha = (1 / k) * sum_{j=1..k} R_(j)

The CVaR enters the policy gradient through the likelihood-ratio estimator of Tamar et al. (2015),
see :func:`tamar_cvar_weights` and :func:`risk_weighted_advantages`. All functions are pure: arrays in,
arrays or floats out.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike

__all__ = [
    "cvar",
    "risk_weighted_advantages",
    "tail_size",
    "tamar_cvar_weights",
    "validate_alpha",
    "validate_nonneg",
    "value_at_risk",
]

# ceil(alpha * n) is evaluated with this slack so that float products such as 0.7 * 10 = 7.000000000000001
# give the intended k = 7 rather than 8.
_CEIL_TOL = 1e-9


def is_real_number(value: object) -> bool:
    """A real number (numpy scalars included, bools not)."""
    return isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, (bool, np.bool_))


def validate_alpha(alpha: float, name: str = "alpha") -> float:
    """Check a CVaR tail level (Eq. 1): ``alpha`` must be a real number in ``(0, 1]``.

    ``alpha = 1`` makes the CVaR the plain mean; ``alpha -> 0`` the minimum.

    Returns:
        ``alpha`` as a Python float.

    Raises:
        ValueError: ``"alpha must be in (0, 1], got ..."`` (with ``name`` in place of ``alpha``).
    """
    if not is_real_number(alpha) or not (0.0 < float(alpha) <= 1.0):
        raise ValueError(f"{name} must be in (0, 1], got {alpha!r}")
    return float(alpha)


def validate_nonneg(name: str, value: float) -> float:
    """Check that ``value`` is a finite real number ``>= 0`` (e.g. the risk weight lambda of Eq. 1).

    Returns:
        ``value`` as a Python float.

    Raises:
        ValueError: ``"<name> must be a finite number >= 0, got ..."``.
    """
    if not is_real_number(value) or not math.isfinite(float(value)) or float(value) < 0.0:
        raise ValueError(f"{name} must be a finite number >= 0, got {value!r}")
    return float(value)


def _as_returns(returns: ArrayLike, name: str = "returns") -> np.ndarray:
    arr = np.asarray(returns, dtype=np.float64)
    if arr.ndim != 1:
        raise ValueError(f"{name} must be a 1-D array of per-trajectory returns, got shape {arr.shape}")
    if arr.size == 0:
        raise ValueError(f"{name} must not be empty")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite (found NaN or inf)")
    return arr


def tail_size(n: int, alpha: float) -> int:
    """Number of order statistics in the lower alpha-tail: ``k = max(1, ceil(alpha * n))`` (Eq. 1, paper's q_k).

    ``ceil`` is taken with a 1e-9 slack against float rounding (``0.7 * 10`` gives ``k = 7``).

    Raises:
        ValueError: if ``n < 1`` or ``alpha`` is not in ``(0, 1]``.
    """
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
        raise ValueError(f"n must be an integer >= 1, got {n!r}")
    alpha = validate_alpha(alpha)
    k = math.ceil(alpha * int(n) - _CEIL_TOL)
    return int(min(max(1, k), int(n)))


def value_at_risk(returns: ArrayLike, alpha: float) -> float:
    """Empirical lower-tail value at risk of the returns (Eq. 1).

    ``VaR_alpha = R_(k)``, the k-th smallest return, with ``k = max(1, ceil(alpha * n))`` (1-based), i.e.
    ``sorted(returns)[k - 1]``. It is the lower alpha-quantile of the empirical return distribution
    (the ``inverted_cdf`` quantile), so at least a fraction alpha of the returns is ``<= VaR_alpha``.

    Args:
        returns: 1-D array of ``n >= 1`` finite per-trajectory returns.
        alpha: tail level in ``(0, 1]``.

    Raises:
        ValueError: empty, non-1-D or non-finite ``returns``; ``alpha`` outside ``(0, 1]``.
    """
    arr = _as_returns(returns)
    k = tail_size(arr.size, alpha)
    return float(np.partition(arr, k - 1)[k - 1])


def cvar(returns: ArrayLike, alpha: float) -> float:
    """Empirical lower-tail CVaR of the returns (Eq. 1): mean of the k smallest returns.

    ``cvar(R, alpha) = (1 / k) * sum_{j=1..k} R_(j)`` with ``k = max(1, ceil(alpha * n))``, the paper's
    finite-sample ``q_k`` definition.

    Sign convention: Eq. 1's ``CVaR_alpha(-R)`` (a loss) equals ``-cvar(R, alpha)``, so
    ``J = E[R] - lambda * CVaR_alpha(-R) = E[R] + lambda * cvar(R, alpha)``.

    Raises:
        ValueError: empty, non-1-D or non-finite ``returns``; ``alpha`` outside ``(0, 1]``.
    """
    arr = _as_returns(returns)
    k = tail_size(arr.size, alpha)
    return float(np.mean(np.partition(arr, k - 1)[:k]))


def tamar_cvar_weights(returns: ArrayLike, alpha: float) -> np.ndarray:
    """Per-trajectory likelihood-ratio weights of the CVaR policy gradient (Eq. 1; Tamar et al. 2015).

    The estimator is::

        grad cvar(R, alpha) ~= (1 / (alpha * N)) * sum_i 1[R_i <= VaR_alpha] * (R_i - VaR_alpha) * grad log p(tau_i)

    and this function returns ``w_i = 1[R_i <= VaR_alpha] * (R_i - VaR_alpha) / alpha``, with
    ``VaR_alpha = value_at_risk(returns, alpha)``, so that the caller multiplies ``w_i`` by the
    trajectory's log-likelihood ``log p(tau_i) = sum_t log pi(a_t | h_t)`` and averages over the ``N``
    trajectories. All weights are ``<= 0``: lowering the likelihood of tail trajectories raises the
    tail mean. Trajectories tied with VaR get weight 0 whatever the indicator says, so ties are immaterial.

    Returns:
        float64 array of shape ``(N,)``.

    Raises:
        ValueError: empty, non-1-D or non-finite ``returns``; ``alpha`` outside ``(0, 1]``.
    """
    arr = _as_returns(returns)
    alpha = validate_alpha(alpha)
    var = value_at_risk(arr, alpha)
    diff = arr - var
    return np.where(arr <= var, diff, 0.0) / alpha


def _check_trajectory_arrays(
    advantages: ArrayLike, trajectory_ids: ArrayLike, trajectory_returns: ArrayLike
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Advantages (float), trajectory ids of the same shape indexing the returns, and the returns, checked."""
    adv = np.asarray(advantages)
    if not np.issubdtype(adv.dtype, np.floating):
        adv = adv.astype(np.float64)
    ids = np.asarray(trajectory_ids)
    if ids.shape != adv.shape:
        raise ValueError(f"trajectory_ids must have the shape of advantages, got {ids.shape} and {adv.shape}")
    if ids.size and not np.issubdtype(ids.dtype, np.integer):
        raise ValueError(f"trajectory_ids must be integers, got dtype {ids.dtype}")
    rets = _as_returns(trajectory_returns, "trajectory_returns")
    if ids.size and (ids.min() < 0 or ids.max() >= rets.size):
        raise ValueError(
            f"trajectory_ids must index trajectory_returns (0..{rets.size - 1}), got range [{ids.min()}, {ids.max()}]"
        )
    return adv, ids, rets


def risk_weighted_advantages(
    advantages: ArrayLike,
    trajectory_ids: ArrayLike,
    trajectory_returns: ArrayLike,
    alpha: float,
    lam: float,
) -> np.ndarray:
    """Per-step advantages for the risk-aware objective ``J = E[R] + lam * cvar(R, alpha)`` (Eq. 1).

    For step ``t`` of trajectory ``i = trajectory_ids[t]``::

        adv'_t = adv_t + lam * w_i,    w = tamar_cvar_weights(trajectory_returns, alpha)

    Since ``grad log p(tau_i) = sum_{t in tau_i} grad log pi(a_t | h_t)``, adding ``w_i`` to every step of
    trajectory ``i`` turns the ordinary policy-gradient sum ``sum_t adv_t grad log pi`` into
    ``grad E[R] + lam * grad cvar`` (both terms get the same normalisation, whatever the caller averages
    over). The caller decides what ``trajectory_returns`` are for unfinished trajectories (e.g. bootstrapped
    with the value function, or the trajectories excluded by not referencing them); this function only maps
    ids to weights. Advantage normalisation, if any, should be applied to the result.

    Args:
        advantages: per-step advantages, any shape.
        trajectory_ids: integer array of the same shape; each entry indexes ``trajectory_returns``.
        trajectory_returns: 1-D array of per-trajectory returns ``R_i``.
        alpha: CVaR tail level in ``(0, 1]``.
        lam: risk weight ``lambda >= 0``; ``lam = 0`` returns a copy of ``advantages``.

    Returns:
        Array of ``advantages``' shape (its float dtype, float64 for non-float input).

    Raises:
        ValueError: shape mismatch, non-integer or out-of-range ids, bad ``alpha``/``lam``/returns.
    """
    adv, ids, rets = _check_trajectory_arrays(advantages, trajectory_ids, trajectory_returns)
    alpha = validate_alpha(alpha)
    lam = validate_nonneg("lam", lam)
    weights = tamar_cvar_weights(rets, alpha)
    out = adv.astype(adv.dtype, copy=True)
    if lam == 0.0 or ids.size == 0:
        return out
    out += (lam * weights[ids.astype(np.intp)]).astype(adv.dtype)
    return out


#: The CVaR policy-gradient estimators of :func:`cvar_advantages`
CVAR_ESTIMATORS = ("tail_advantage", "tamar")


def tail_weighted_advantages(
    advantages: ArrayLike,
    trajectory_ids: ArrayLike,
    trajectory_returns: ArrayLike,
    alpha: float,
    lam: float,
) -> np.ndarray:
    """Per-step advantages for ``J = E[R] + lam * cvar(R, alpha)`` (Eq. 1) with per-step credit::

        adv'_t = adv_t * (1 + (lam / alpha) * 1[R_i <= VaR_alpha]),    i = trajectory_ids[t]

    The CVaR term's gradient is the policy gradient of the lower alpha-tail, each of its steps credited with
    its own advantage: ``(1 / alpha) E[1[R <= VaR_alpha] sum_t A_t grad log pi(a_t | h_t)]``. Tamar's
    estimator (:func:`risk_weighted_advantages`) credits every step of a tail trajectory with the same
    constant ``(R_i - VaR_alpha) / alpha``, whatever that step did; this one keeps which actions of a bad
    trajectory were good or bad. It treats tail membership as given (it drops the change of the tail set with
    theta), which is the approximation it makes. Outside the tail the advantages are unchanged; the expected
    weight is ``1 + lam``, and the sign of every advantage is kept.

    Arguments, result and errors as :func:`risk_weighted_advantages`.
    """
    adv, ids, rets = _check_trajectory_arrays(advantages, trajectory_ids, trajectory_returns)
    alpha = validate_alpha(alpha)
    lam = validate_nonneg("lam", lam)
    out = adv.astype(adv.dtype, copy=True)
    if lam == 0.0 or ids.size == 0:
        return out
    in_tail = rets <= value_at_risk(rets, alpha)
    out *= (1.0 + (lam / alpha) * in_tail[ids.astype(np.intp)]).astype(adv.dtype)
    return out


def cvar_advantages(
    estimator: str,
    advantages: ArrayLike,
    trajectory_ids: ArrayLike,
    trajectory_returns: ArrayLike,
    alpha: float,
    lam: float,
) -> np.ndarray:
    """Eq. 1's risk-aware advantages by the named estimator: ``"tail_advantage"``
    (:func:`tail_weighted_advantages`) or ``"tamar"`` (:func:`risk_weighted_advantages`)."""
    if estimator == "tail_advantage":
        return tail_weighted_advantages(advantages, trajectory_ids, trajectory_returns, alpha, lam)
    if estimator == "tamar":
        return risk_weighted_advantages(advantages, trajectory_ids, trajectory_returns, alpha, lam)
    raise ValueError(f"cvar_estimator must be one of {CVAR_ESTIMATORS}, got {estimator!r}")
