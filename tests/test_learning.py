"""The defaults learn: tiny budgets, fixed seeds (learning quality is measured in benchmarks/, not here)."""

from __future__ import annotations

import numpy as np
import pytest
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import VecNormalize
from torch import nn

import sb3_core.envs  # noqa: F401  (registers the lanes)
from sb3_core import CORE

# RL-Zoo's tuned ppo_lstm settings of CartPoleNoVel-v1, as in hyperparams/core.yml
CARTPOLE = dict(
    n_steps=32,
    batch_size=256,
    gamma=0.98,
    gae_lambda=0.8,
    n_epochs=20,
    learning_rate=1e-3,
    policy_kwargs=dict(ortho_init=False, activation_fn=nn.ReLU, lstm_hidden_size=64, net_arch=dict(pi=[64], vf=[64])),
)


@pytest.mark.parametrize("gate", [False, True])
def test_core_learns_cartpole_without_velocities_in_16k_steps(gate: bool) -> None:
    # A random policy balances about 22 steps; measured with these seeds: 109 without the gate, 92 with it
    env = VecNormalize(make_vec_env("sb3_core/CartPoleNoVel-v0", n_envs=8, seed=0), gamma=0.98)
    model = CORE("MlpLstmPolicy", env, gate=gate, seed=0, **CARTPOLE)
    model.learn(16_384)
    assert np.mean([info["r"] for info in model.ep_info_buffer]) > 60
    if gate:
        # The gate's own steps are the final decision's, within its 10% of the budget
        assert model.total_gate_env_steps <= 0.1 * 16_384 and model.gate_counts["promote"] >= 1
