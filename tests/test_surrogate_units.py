"""Eq. 4's predicted gain is in the gate's units: raw rewards (VecNormalize undone), the plain return's advantages."""

from __future__ import annotations

import numpy as np
import pytest
import torch as th
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import VecNormalize

from sb3_core import CORE


@pytest.fixture(scope="module")
def trained() -> CORE:
    env = VecNormalize(make_vec_env("Pendulum-v1", n_envs=2, seed=0))
    model = CORE(
        "MlpLstmPolicy",
        env,
        n_steps=64,
        batch_size=64,
        n_epochs=2,
        seed=0,
        gate=False,
        policy_kwargs=dict(rnn_hidden_size=16),
    )
    model.learn(128)
    return model


def _gain_after_a_nudge(model: CORE) -> float:
    reference = model._distribution_params(store_proximal=True)
    with th.no_grad():
        model.policy.log_std.add_(0.1)  # any move of the actor away from the proximal policy
    try:
        return model._rollout_kl(reference)[1]
    finally:
        with th.no_grad():
            model.policy.log_std.sub_(0.1)


def test_gain_is_in_raw_reward_units(trained: CORE) -> None:
    vec_normalize = trained.get_vec_normalize_env()
    assert vec_normalize is not None
    scale = np.sqrt(vec_normalize.ret_rms.var + vec_normalize.epsilon)
    assert trained._reward_scale() == pytest.approx(float(scale))
    gain = _gain_after_a_nudge(trained)
    saved = vec_normalize.ret_rms.var.copy()
    vec_normalize.ret_rms.var = 4.0 * saved + 3.0 * vec_normalize.epsilon  # twice the reward scale
    try:
        assert _gain_after_a_nudge(trained) == pytest.approx(2.0 * gain)
    finally:
        vec_normalize.ret_rms.var = saved


def test_gain_reads_the_plain_advantages_not_the_cvar_weighted_ones(trained: CORE) -> None:
    gain = _gain_after_a_nudge(trained)
    buf = trained.rollout_buffer
    saved = buf.risk_advantages.copy()
    buf.risk_advantages[:] = 1e6
    try:
        assert _gain_after_a_nudge(trained) == pytest.approx(gain)
    finally:
        buf.risk_advantages[:] = saved
    assert gain != 0.0
