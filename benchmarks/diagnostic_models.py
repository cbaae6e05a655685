"""CORE subclasses that change one thing about the data a no-gate learner sees, to test what the paired gate's
rollouts do to the learner (``learner_factors.py`` runs them as factors).

In a gated run on the pendulum lanes the two members of a pair start from one seed: one initial state and one
shift condition. These learners run without the gate (the working actor acts everywhere, with its own noise) and
restart every env with a seed of the run's choosing whenever all envs end their episodes at the same step (the
pendulum's fixed 200-step episodes): in twos with one seed (``TwinEpisodesCORE``), or each with its own
(``SeededEpisodesCORE``, the control: seeded resets without twins).

The paired gate also cuts episodes: when a window of pairs ends, every env restarts at once (the next window's
matched reset, or seeds of their own), and the episodes still running are cut, their last reward bootstrapped with
the critic. ``CutEpisodesCORE`` cuts a no-gate learner's episodes the same way at random steps
(``episode_cuts.py`` runs it).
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


class CutEpisodesCORE(CORE):
    """No gate; at each rollout step but a rollout's last, with probability ``1 / cut_every``, every env restarts
    at once with a seed of its own, and the episodes still running are cut and bootstrapped with the critic, as
    the paired gate's resets cut them (``CORE._on_env_step``). Inter-cut times are geometric with mean
    ``cut_every`` rollout steps.

    ``counts`` holds the episodes the env ended and the cut ones (lengths and how many); it is saved with the
    model, so a resumed run counts on. ``last_counts`` (class-wide) is the last run's, read by the script after
    the sweep's ``execute_run`` returns.
    """

    #: mean rollout steps between cuts (set by the script before the run; inf: never cut)
    cut_every: float = float("inf")
    last_counts: dict[str, Any] | None = None

    def _setup_model(self) -> None:
        if self.gate:
            # The gate's own _on_env_step (its pairs and their resets) would be replaced, not joined
            raise ValueError("CutEpisodesCORE cuts a no-gate learner's episodes: build it with gate=False")
        super()._setup_model()

    def _on_env_step(
        self, env: VecEnv, pos: int, new_obs: Any, rewards: np.ndarray, dones: np.ndarray, new_states: RNNStates
    ) -> Any:
        if not hasattr(self, "counts"):
            self.counts: dict[str, Any] = {"ended": 0, "ended_steps": 0, "cut": 0, "cut_steps": 0}
            self._cut_rng = np.random.default_rng(np.random.SeedSequence([int(self.seed or 0), 31]))
            self._lengths = np.zeros(env.num_envs, dtype=np.int64)
        ended = np.asarray(dones, dtype=bool)
        self._lengths += 1
        self.counts["ended"] += int(ended.sum())
        self.counts["ended_steps"] += int(self._lengths[ended].sum())
        self._lengths[ended] = 0
        # One draw per step whatever the outcome, so the cut times do not depend on the episodes
        draw = self._cut_rng.random()
        seeds = [int(s) for s in self._cut_rng.integers(2**31, size=env.num_envs)]
        if pos + 1 >= self.n_steps or draw >= 1.0 / self.cut_every:
            return new_obs
        running = ~ended
        self._bootstrap_cut_episodes(new_obs, rewards, running, new_states)
        dones[:] = True
        self.counts["cut"] += int(running.sum())
        self.counts["cut_steps"] += int(self._lengths[running].sum())
        self._lengths[:] = 0
        return _reset_with_seeds(env, seeds)

    def learn(self, *args: Any, **kwargs: Any) -> Any:
        model = super().learn(*args, **kwargs)
        type(self).last_counts = dict(getattr(self, "counts", {}))
        return model
