"""CORE subclasses that change one thing about the data a no-gate learner sees, to test what the paired gate's
rollouts do to the learner (``learner_factors.py`` runs them as factors).

In a gated run on the pendulum lanes the two members of a pair start from one seed: one initial state and one
shift condition. These learners run without the gate (the working actor acts everywhere, with its own noise) and
restart every env with a seed of the run's choosing whenever all envs end their episodes at the same step (the
pendulum's fixed 200-step episodes): in twos with one seed (``TwinEpisodesCORE``), or each with its own
(``SeededEpisodesCORE``, the control: seeded resets without twins).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from sb3_contrib.common.recurrent.type_aliases import RNNStates
from stable_baselines3.common.vec_env import VecEnv

from sb3_core import CORE
from sb3_core.core.core import _reset_with_seeds


class SeededEpisodesCORE(CORE):
    """Every env restarts with a seed of its own whenever all envs end an episode at one step."""

    #: envs that share a seed (2: pairs, as the gate's pair slots; 1: every env its own)
    group_size = 1

    def _on_env_step(
        self, env: VecEnv, pos: int, new_obs: Any, rewards: np.ndarray, dones: np.ndarray, new_states: RNNStates
    ) -> Any:
        if not np.all(dones):
            return new_obs
        if not hasattr(self, "_episode_seeds"):
            self._episode_seeds = np.random.default_rng(np.random.SeedSequence([int(self.seed or 0), 29]))
        groups = -(-env.num_envs // self.group_size)
        drawn = self._episode_seeds.integers(2**31, size=groups)
        seeds = [int(s) for s in np.repeat(drawn, self.group_size)[: env.num_envs]]
        return _reset_with_seeds(env, seeds)


class TwinEpisodesCORE(SeededEpisodesCORE):
    """Envs 2i and 2i + 1 restart with one seed: the same initial state and shift condition, their own noise."""

    group_size = 2
