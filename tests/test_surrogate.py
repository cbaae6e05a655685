"""Hand-computed checks of Eq. 3's decoupled clipped surrogate (sb3_core.common.surrogate)."""

from __future__ import annotations

import math

import pytest
import torch as th

from sb3_core.common.surrogate import (
    LOG_RATIO_CAP,
    behaviour_weight,
    capped_ratio,
    clip_fraction,
    decoupled_clipped_surrogate,
    weighted_approx_kl,
)


def test_capped_ratio_is_finite_past_float32_overflow() -> None:
    log_ratio = th.tensor([0.0, math.log(2.0), 200.0])
    ratio = capped_ratio(log_ratio)
    assert ratio[0].item() == 1.0
    assert ratio[1].item() == pytest.approx(2.0)
    assert ratio[2].item() == pytest.approx(math.exp(LOG_RATIO_CAP), rel=1e-6)
    assert th.isinf(th.exp(log_ratio)).any()  # what the uncapped ratio would be


def test_behaviour_weight_hand_values() -> None:
    prox = th.log(th.tensor([0.2, 0.4, 0.4]))
    behaviour = th.log(th.tensor([0.4, 0.2, 0.2]))
    # pi_prox / pi_b = 0.5, 2, 2; truncated at 1, then at 2
    assert th.allclose(behaviour_weight(prox, behaviour, 1.0), th.tensor([0.5, 1.0, 1.0]))
    assert th.allclose(behaviour_weight(prox, behaviour, 2.0), th.tensor([0.5, 2.0, 2.0]))
    with pytest.raises(ValueError, match="max_weight"):
        behaviour_weight(prox, behaviour, 0.0)


def test_surrogate_hand_values() -> None:
    # r = 1.5, w = 0.5, eps = 0.2: A = 2 -> 0.5 min(3.0, 2.4) = 1.2; A = -2 -> 0.5 min(-3.0, -2.4) = -1.5
    ratio = th.tensor([1.5, 1.5])
    weight = th.tensor([0.5, 0.5])
    out = decoupled_clipped_surrogate(th.tensor([2.0, -2.0]), ratio, weight, 0.2)
    assert th.allclose(out, th.tensor([1.2, -1.5]))


def test_off_policy_step_with_a_vanishing_proximal_density_stays_finite() -> None:
    # The working actor finds the incumbent's action all but impossible: log pi_prox - log pi_b = -190 (w = 0 in
    # float32) and, after the update, log pi_theta - log pi_prox = 200 (r = inf uncapped)
    behaviour = th.tensor([-1.0, -1.0])
    prox = th.tensor([-191.0, -1.0])
    log_prob = th.tensor([9.0, -0.9], requires_grad=True)
    advantages = th.tensor([-1.0, 1.0])
    log_ratio = log_prob - prox
    uncapped = th.exp(log_ratio)
    w = behaviour_weight(prox, behaviour, 1.0)
    old_form = w * th.min(advantages * uncapped, advantages * th.clamp(uncapped, 0.8, 1.2))
    assert th.isnan(old_form[0])  # 0 * -inf: the loss that discarded whole updates

    loss = -decoupled_clipped_surrogate(advantages, capped_ratio(log_ratio), w, 0.2).mean()
    loss.backward()
    assert th.isfinite(loss)
    assert log_prob.grad is not None and th.isfinite(log_prob.grad).all()
    # The capped step adds nothing (w = 0); the on-policy step is PPO's: r = e^0.1 lies inside [0.8, 1.2], so A r
    assert loss.item() == pytest.approx(-(0.0 + math.exp(0.1)) / 2)
    assert log_prob.grad[0].item() == 0.0


def test_on_policy_steps_give_ppo_bit_for_bit() -> None:
    gen = th.Generator().manual_seed(0)
    log_prob = (0.3 * th.randn(256, generator=gen)).requires_grad_(True)
    old = th.randn(256, generator=gen)
    advantages = th.randn(256, generator=gen)
    log_ratio = log_prob + old - old  # the proximal policy is the behaviour policy
    ratio = capped_ratio(log_ratio)
    ours = -decoupled_clipped_surrogate(advantages, ratio, behaviour_weight(old, old, 1.0), 0.2).mean()
    (grad_ours,) = th.autograd.grad(ours, log_prob)

    r = th.exp(log_prob + old - old)
    ppo = -th.min(advantages * r, advantages * th.clamp(r, 0.8, 1.2)).mean()
    (grad_ppo,) = th.autograd.grad(ppo, log_prob)
    assert th.equal(ours, ppo)
    assert th.equal(grad_ours, grad_ppo)
    with th.no_grad():
        kl = weighted_approx_kl(ratio, log_ratio, th.ones(256))
        assert th.equal(kl, th.mean((r - 1) - (log_prob + old - old)))


def test_weighted_approx_kl_hand_values() -> None:
    ratio = th.tensor([2.0, 0.5])
    log_ratio = th.log(ratio)
    # (r - 1) - log r = 1 - ln 2 and -0.5 + ln 2
    assert weighted_approx_kl(ratio, log_ratio, th.ones(2)).item() == pytest.approx(0.25, abs=1e-6)
    # weight 0 on the second step: only the first counts
    assert weighted_approx_kl(ratio, log_ratio, th.tensor([1.0, 0.0])).item() == pytest.approx(1 - math.log(2))


def test_clip_fraction_hand_value() -> None:
    assert clip_fraction(th.tensor([1.0, 1.3, 0.7, 1.1]), 0.2).item() == 0.5
