"""Eq. 3's clipped surrogate when other policies acted part of the rollout, kept finite.

CORE's paired gate has the incumbent (and a frozen candidate) act some of the rollout's steps. The update takes
its ratio to the proximal policy pi_prox, the actor the update starts from, and weights each step by its
truncated behaviour importance weight (decoupled clipping):

    r = pi_theta(a|h) / pi_prox(a|h),    w = min(w_max, pi_prox(a|h) / pi_b(a|h)),
    L = w min(A r, A clip(r, 1 - eps, 1 + eps)).

On a step another policy acted, pi_prox(a|h) can be astronomically small: gSDE's state-dependent scale shrinks as
the actor learns, and another policy's action may lie dozens of standard deviations from the working actor's
mean. Then r overflows float32 (log r > 88.7) while w is all but 0, and ``w * r`` is ``0 * inf`` (NaN) or inf. Such a
loss discards the whole update (the non-finite guard restores the actor): the gated learner lost late updates
that the no-gate learner, whose steps are all on-policy, never loses. :func:`capped_ratio` bounds log r below the
overflow. A step it caps keeps a finite term, smaller than the uncapped one by exp(log r - cap), and no gradient
(its w is then tiny: pi_prox found the action all but impossible). Where every step is on-policy (log r far below
the cap, w = 1) these functions compute PPO's terms with the same operations, bit for bit.
"""

from __future__ import annotations

import torch as th

__all__ = [
    "LOG_RATIO_CAP",
    "behaviour_weight",
    "capped_ratio",
    "clip_fraction",
    "decoupled_clipped_surrogate",
    "weighted_approx_kl",
]

#: The largest log r taken: exp(80) = 5.5e34, below float32's overflow at exp(88.7), with room for w_max <= e^8
LOG_RATIO_CAP = 80.0


def capped_ratio(log_ratio: th.Tensor) -> th.Tensor:
    """r = exp(min(log r, LOG_RATIO_CAP)), r = pi_theta(a|h) / pi_prox(a|h): finite on every step.

    :param log_ratio: log pi_theta(a|h) - log pi_prox(a|h), carrying the gradient
    """
    return th.exp(log_ratio.clamp(max=LOG_RATIO_CAP))


def behaviour_weight(proximal_log_prob: th.Tensor, behaviour_log_prob: th.Tensor, max_weight: float) -> th.Tensor:
    """w = min(w_max, pi_prox(a|h) / pi_b(a|h)), the truncated behaviour importance weight (decoupled PPO).

    :param proximal_log_prob: log pi_prox(a|h), the actor the update starts from
    :param behaviour_log_prob: log pi_b(a|h), the policy that acted the step
    :param max_weight: w_max > 0
    :return: w per step (exactly 1 where the two policies are one)
    """
    if not max_weight > 0:
        raise ValueError(f"max_weight must be > 0, got {max_weight}")
    return th.exp(proximal_log_prob - behaviour_log_prob).clamp(max=max_weight)


def decoupled_clipped_surrogate(
    advantages: th.Tensor, ratio: th.Tensor, weight: th.Tensor, clip_range: float
) -> th.Tensor:
    """Eq. 3's clipped surrogate per step, importance-weighted:

        L_t = w_t min(A_t r_t, A_t clip(r_t, 1 - eps, 1 + eps))

    :param advantages: A per step
    :param ratio: r per step (:func:`capped_ratio`), carrying the gradient
    :param weight: w per step (:func:`behaviour_weight`, times any per-step training weight)
    :param clip_range: eps > 0
    :return: L per step (the loss is minus its mean)
    """
    return weight * th.min(advantages * ratio, advantages * th.clamp(ratio, 1 - clip_range, 1 + clip_range))


def weighted_approx_kl(ratio: th.Tensor, log_ratio: th.Tensor, weight: th.Tensor) -> th.Tensor:
    """SB3's approximate KL(pi_prox || pi_theta), importance-weighted to the proximal policy:

        KL ~ mean_t(w_t ((r_t - 1) - log r_t)) / mean_t(w_t)

    On steps the proximal policy acted (w = 1) it is SB3's ``mean((r - 1) - log r)``, bit for bit; another policy's
    steps count by how much they tell about the proximal policy.

    :param ratio: r per step (:func:`capped_ratio`)
    :param log_ratio: log r per step
    :param weight: w per step
    """
    return (weight * ((ratio - 1) - log_ratio)).mean() / weight.mean().clamp(min=th.finfo(weight.dtype).tiny)


def clip_fraction(ratio: th.Tensor, clip_range: float) -> th.Tensor:
    """Share of steps whose ratio to the proximal policy lies outside [1 - eps, 1 + eps] (SB3's clip_fraction)."""
    return th.mean((th.abs(ratio - 1) > clip_range).float())
