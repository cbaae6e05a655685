"""Pure tensor math of the bootstrap critic ensemble and its uncertainty (Eq. 2 of the paper).

Eq. 2 (and the matched-seed estimator ``U^ms`` of the gate)::

    U(theta) = (1 / |S|) * sum_{i in S} (1 / |tau_i|) * sum_{t in tau_i} Var_m Q^(m)(h_t, a_t)

where ``Var_m`` is the sample variance across the ``M`` ensemble heads at a fixed ``(h_t, a_t)``, clamped
to ``[0, 5]`` before it enters any score. Each head is fitted on its own bootstrap resample of the rollout,
expressed as per-transition weights (Poisson(1) counts or Bernoulli(p) masks) in a masked regression loss.

Heads are always batched in the leading dimension of one tensor (shape ``(M, ...)``); nothing here loops
over heads.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Literal

import numpy as np
import torch
from numpy.typing import ArrayLike

__all__ = [
    "DEFAULT_UNCERTAINTY_CLAMP",
    "bootstrap_masks",
    "ensemble_variance",
    "ensemble_variance_np",
    "masked_mse",
    "mean_per_trajectory_uncertainty",
    "per_trajectory_uncertainty",
    "trajectory_mean_uncertainty",
]

#: The paper clamps ensemble disagreement to [0, 5] before score construction.
DEFAULT_UNCERTAINTY_CLAMP = 5.0

MaskKind = Literal["poisson", "bernoulli"]


def _check_int(name: str, value: object, minimum: int) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < minimum:
        raise ValueError(f"{name} must be an integer >= {minimum}, got {value!r}")
    return int(value)


def _check_clamp(clamp_max: float) -> float:
    if isinstance(clamp_max, bool) or not isinstance(clamp_max, (int, float)) or not clamp_max >= 0.0:
        raise ValueError(f"clamp_max must be a number >= 0, got {clamp_max!r}")
    return float(clamp_max)


def bootstrap_masks(
    n_heads: int,
    n_samples: int,
    generator: torch.Generator | None = None,
    kind: MaskKind = "poisson",
    p: float = 0.5,
    device: torch.device | str | None = None,
) -> torch.Tensor:
    """Per-head bootstrap weights of the rollout's transitions (Eq. 2's bootstrap heads).

    ``masks[m, j]`` is the weight of transition ``j`` in head ``m``'s loss:

    * ``kind="poisson"``: ``masks[m, j] ~ Poisson(1)`` i.i.d. counts (the online bootstrap: in expectation
      every transition appears once, as in a resample with replacement of ``n_samples`` items);
    * ``kind="bernoulli"``: ``masks[m, j] ~ Bernoulli(p)`` i.i.d. in ``{0, 1}``.

    Randomness comes from a ``torch.Generator`` (callers are torch-based; a numpy ``Generator`` is
    rejected with ``TypeError``). ``None`` uses torch's global generator. Draws are made on the CPU and then
    moved to ``device``, so the same generator seed gives the same masks on every device.

    Returns:
        float32 tensor of shape ``(n_heads, n_samples)``.

    Raises:
        ValueError: ``n_heads < 2`` (a variance across heads needs two), ``n_samples < 0``, unknown ``kind``,
            ``p`` outside ``(0, 1]``.
        TypeError: ``generator`` is neither ``None`` nor a ``torch.Generator``.
    """
    n_heads = _check_int("n_heads", n_heads, 2)
    n_samples = _check_int("n_samples", n_samples, 0)
    if generator is not None and not isinstance(generator, torch.Generator):
        raise TypeError(f"generator must be a torch.Generator or None, got {type(generator).__name__}")
    if generator is not None and generator.device.type != "cpu":
        raise ValueError(f"generator must be a CPU torch.Generator, got device {generator.device}")
    shape = (n_heads, n_samples)
    if kind == "poisson":
        masks = torch.poisson(torch.ones(shape, dtype=torch.float32), generator=generator)
    elif kind == "bernoulli":
        if isinstance(p, bool) or not isinstance(p, (int, float)) or not (0.0 < float(p) <= 1.0):
            raise ValueError(f"p must be in (0, 1], got {p!r}")
        masks = torch.bernoulli(torch.full(shape, float(p), dtype=torch.float32), generator=generator)
    else:
        raise ValueError(f"kind must be 'poisson' or 'bernoulli', got {kind!r}")
    return masks if device is None else masks.to(device)


def ensemble_variance(q: torch.Tensor, clamp_max: float = DEFAULT_UNCERTAINTY_CLAMP) -> torch.Tensor:
    """Clamped sample variance across ensemble heads (Eq. 2's ``Var_m Q^(m)(h_t, a_t)``).

    ``u = clamp( (1 / (M - 1)) * sum_m (Q^(m) - mean_m Q)^2 , 0, clamp_max )`` (unbiased, ddof = 1: the
    paper's "sample variance across the M heads").

    Args:
        q: tensor of shape ``(M, ...)``, heads in dim 0, ``M >= 2``.
        clamp_max: upper clamp (5.0 in the paper).

    Returns:
        Tensor of shape ``q.shape[1:]`` (a gradient path to ``q`` is kept; detach at the call site when the
        uncertainty is used as a score).

    Raises:
        ValueError: ``q`` has fewer than 2 heads or ``clamp_max < 0``.
    """
    if not isinstance(q, torch.Tensor):
        raise TypeError(f"q must be a torch.Tensor, got {type(q).__name__}")
    if q.dim() < 1 or q.shape[0] < 2:
        raise ValueError(f"q must have shape (n_heads >= 2, ...), got {tuple(q.shape)}")
    clamp_max = _check_clamp(clamp_max)
    if not torch.is_floating_point(q):
        q = q.to(torch.float32)
    return torch.var(q, dim=0, correction=1).clamp(0.0, clamp_max)


def ensemble_variance_np(q: ArrayLike, clamp_max: float = DEFAULT_UNCERTAINTY_CLAMP) -> np.ndarray:
    """Numpy twin of :func:`ensemble_variance` (Eq. 2): ``clip(var(q, axis=0, ddof=1), 0, clamp_max)``."""
    arr = np.asarray(q, dtype=np.float64)
    if arr.ndim < 1 or arr.shape[0] < 2:
        raise ValueError(f"q must have shape (n_heads >= 2, ...), got {arr.shape}")
    clamp_max = _check_clamp(clamp_max)
    return np.clip(np.var(arr, axis=0, ddof=1), 0.0, clamp_max)


def masked_mse(
    pred: torch.Tensor,
    target: torch.Tensor,
    masks: torch.Tensor,
    reduction: Literal["sum", "mean", "none"] = "sum",
) -> torch.Tensor:
    """Bootstrap-weighted regression loss of the ensemble heads (Eq. 2's per-head training).

    Per head ``m``::

        L_m = sum_j masks[m, j] * (pred[m, j] - target[j])^2 / max(sum_j masks[m, j], 1)

    i.e. the mean squared error over head ``m``'s bootstrap resample (Poisson counts act as multiplicities;
    a head whose mask is all zero contributes 0). ``reduction="sum"`` (default) returns ``sum_m L_m``, so the
    gradient of head ``m``'s parameters is exactly ``grad L_m``, independent of ``M``; ``"mean"`` returns
    ``(1 / M) sum_m L_m``; ``"none"`` returns the ``(M,)`` vector of ``L_m``.

    Args:
        pred: ``(M, N)`` head predictions.
        target: ``(N,)`` shared return targets (treated as constants: detach them at the call site if they
            carry a graph you do not want to train through).
        masks: ``(M, N)`` non-negative weights, e.g. from :func:`bootstrap_masks`.

    Raises:
        ValueError: shape mismatch or unknown ``reduction``.
    """
    if pred.dim() != 2:
        raise ValueError(f"pred must have shape (M, N), got {tuple(pred.shape)}")
    if target.shape != pred.shape[1:]:
        raise ValueError(f"target must have shape ({pred.shape[1]},), got {tuple(target.shape)}")
    if masks.shape != pred.shape:
        raise ValueError(f"masks must have the shape of pred {tuple(pred.shape)}, got {tuple(masks.shape)}")
    if reduction not in ("sum", "mean", "none"):
        raise ValueError(f"reduction must be 'sum', 'mean' or 'none', got {reduction!r}")
    masks = masks.to(dtype=pred.dtype, device=pred.device)
    sq = (pred - target.to(dtype=pred.dtype, device=pred.device).unsqueeze(0)) ** 2
    per_head = (masks * sq).sum(dim=1) / masks.sum(dim=1).clamp_min(1.0)
    if reduction == "sum":
        return per_head.sum()
    if reduction == "mean":
        return per_head.mean()
    return per_head


def _trajectory_arrays(per_step_u: Sequence[ArrayLike]) -> list[np.ndarray]:
    if isinstance(per_step_u, np.ndarray) or len(per_step_u) == 0:
        raise ValueError("per_step_u must be a non-empty sequence of per-trajectory arrays")
    out: list[np.ndarray] = []
    for i, u in enumerate(per_step_u):
        if isinstance(u, torch.Tensor):
            u = u.detach().cpu().numpy()
        arr = np.asarray(u, dtype=np.float64).reshape(-1)
        if arr.size == 0:
            raise ValueError(f"trajectory {i} has no steps")
        out.append(arr)
    return out


def per_trajectory_uncertainty(per_step_u: Sequence[ArrayLike]) -> np.ndarray:
    """Per-trajectory mean uncertainty (the bracket of Eq. 2 / ``U^ms,(i)``): ``(1/|tau_i|) sum_t u_t``.

    Args:
        per_step_u: one array of per-step ``Var_m Q`` values per trajectory.

    Returns:
        float64 array of shape ``(len(per_step_u),)``.

    Raises:
        ValueError: empty sequence or a trajectory with no steps.
    """
    return np.array([float(np.mean(u)) for u in _trajectory_arrays(per_step_u)], dtype=np.float64)


def mean_per_trajectory_uncertainty(per_step_u: Sequence[ArrayLike]) -> float:
    """Eq. 2 / matched-seed ``U^ms``: ``(1/|S|) sum_{i in S} (1/|tau_i|) sum_t Var_m Q^(m)(h_t, a_t)``.

    Every trajectory counts equally, whatever its length (a mean of per-trajectory means, not a mean over
    all steps).

    Raises:
        ValueError: empty sequence or a trajectory with no steps.
    """
    return float(np.mean(per_trajectory_uncertainty(per_step_u)))


def trajectory_mean_uncertainty(
    per_step_u: ArrayLike,
    episode_ids: ArrayLike | None = None,
    lengths: Sequence[int] | None = None,
) -> float:
    """Eq. 2 / ``U^ms`` from a flat per-step array, trajectories given by ids or by lengths.

    ``U = (1/|S|) sum_i (1/|tau_i|) sum_{t in tau_i} u_t``. Pass exactly one of

    * ``episode_ids``: same length as ``per_step_u``; steps with equal id form one trajectory (ids need
      not be contiguous or sorted);
    * ``lengths``: consecutive segments of ``per_step_u``, each ``>= 1``, summing to ``len(per_step_u)``.

    Raises:
        ValueError: both or neither of ``episode_ids``/``lengths``; mismatched sizes; a zero length.
    """
    u = np.asarray(per_step_u, dtype=np.float64).reshape(-1)
    if (episode_ids is None) == (lengths is None):
        raise ValueError("pass exactly one of episode_ids and lengths")
    if u.size == 0:
        raise ValueError("per_step_u must not be empty")
    if episode_ids is not None:
        ids = np.asarray(episode_ids).reshape(-1)
        if ids.size != u.size:
            raise ValueError(f"episode_ids must have one id per step ({u.size}), got {ids.size}")
        _, inverse = np.unique(ids, return_inverse=True)
        sums = np.bincount(inverse, weights=u)
        counts = np.bincount(inverse)
        return float(np.mean(sums / counts))
    assert lengths is not None
    lens = [_check_int("lengths[i]", n, 1) for n in lengths]
    if not lens or sum(lens) != u.size:
        raise ValueError(f"lengths must sum to len(per_step_u) = {u.size}, got {sum(lens)}")
    bounds = np.cumsum([0, *lens])
    return mean_per_trajectory_uncertainty([u[a:b] for a, b in zip(bounds[:-1], bounds[1:], strict=True)])
