"""Small environments shared by the tests."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
import torch as th
from gymnasium import spaces


class TwoArmedBandit(gym.Env):
    """One-step bandit. Arm 0: reward 1. Arm 1: +4 with probability 0.6, -2 otherwise.

    Mean: arm 1 (1.6) beats arm 0 (1.0). CVaR_0.4: arm 0 (1.0) beats arm 1 (-2.0).
    """

    observation_space = spaces.Box(-1.0, 1.0, (1,), np.float32)
    action_space = spaces.Discrete(2)

    def reset(self, *, seed: int | None = None, options: dict | None = None) -> tuple[np.ndarray, dict]:
        super().reset(seed=seed)
        return np.zeros(1, np.float32), {}

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict]:
        reward = 1.0 if int(action) == 0 else (4.0 if self.np_random.random() < 0.6 else -2.0)
        return np.zeros(1, np.float32), reward, True, False, {}


def safe_arm_probability(model: Any) -> float:
    """Probability of arm 0 under a feed-forward sb3_core policy trained on :class:`TwoArmedBandit`."""
    with th.no_grad():
        distribution, _ = model.policy.actor_step(th.zeros((1, 1)), (), th.zeros(1))
    return float(distribution.distribution.probs[0, 0])
