"""Matched seeds for MetaWorld 3.x single-task environments.

MetaWorld 3.x ignores ``reset(seed=...)``: the initial object and goal positions come from a "rand vec"
that is either frozen by the task (``set_task``) or drawn from the global ``np.random`` state.
:class:`SeededMetaWorldEnv` fixes one task and makes ``reset(seed=s)`` give the identical episode (initial
state, goal, object positions) for the same ``s`` in any process, and a different one for another ``s``:

- the raw env gets a task once (so its ``assert_task_is_set`` checks pass), built directly from the task's
  env class without generating MetaWorld's 50 benchmark goals,
- ``_freeze_rand_vec = False`` and ``seeded_rand_vec = True``, so every reset draws the rand vec from the
  env's own ``np_random`` (never from the global ``np.random``),
- ``reset(seed=s)`` calls ``env.seed(s)`` first, ``reset(seed=None)`` continues the env's stream.

The rand vec is the only randomness of the ten tasks in :data:`METAWORLD_TASKS` (checked in the MetaWorld
3.1.1 sources: no other ``np.random`` or ``np_random`` use in their reset or step); the rest of a reset is a
deterministic MuJoCo simulation from ``mj_resetData``, so the episode does not depend on the previous ones.

Observations: MetaWorld declares a float64 ``Box`` with equal low and high on the three hidden goal
dimensions and clips only the step observations, not the reset one. This wrapper presents a float32
``Box`` with MetaWorld's finite bounds for the hand position and gripper opening (both frames) and
unbounded object and goal dimensions, and clips every observation into it (a no-op except for rare
reset observations slightly outside MetaWorld's hand bounds).

Infos: ``info["success"]`` is MetaWorld's success flag as a float (0.0 or 1.0, also when MetaWorld
returns a bool), mirrored in ``info["is_success"]`` for Stable-Baselines3's success-rate logging.

Episode length: MetaWorld raises if stepped past ``max_path_length`` (500). The raw env's
``max_path_length`` is set to the requested episode length, or to "unlimited" when the ``TimeLimit`` is
added outside (as ``gym.make`` does for the registered ids), so the ``TimeLimit`` always truncates first.
"""

from __future__ import annotations

import pickle
from collections.abc import Mapping
from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from sb3_core.envs.shift import ShiftConfig, ShiftWrapper

__all__ = ["METAWORLD_TASKS", "SeededMetaWorldEnv", "make_metaworld_env"]

#: The ten MetaWorld tasks of the paper.
METAWORLD_TASKS: tuple[str, ...] = (
    "reach-v3",
    "push-v3",
    "button-press-v3",
    "button-press-topdown-v3",
    "faucet-open-v3",
    "hammer-v3",
    "pick-place-v3",
    "soccer-v3",
    "peg-insert-side-v3",
    "push-wall-v3",
)

#: MetaWorld's horizon (``SawyerXYZEnv.max_path_length``).
METAWORLD_MAX_PATH_LENGTH = 500

# Path length that MetaWorld never reaches: truncation is left to an outer TimeLimit
_UNLIMITED_PATH_LENGTH = 2**62

# Indices of the bounded observation dimensions: hand xyz and gripper opening, current and previous frame
_BOUNDED_DIMS = np.r_[0:4, 18:22]


def _raw_metaworld_env(task: str, partially_observable: bool, **env_kwargs: Any) -> Any:
    """Build the raw MetaWorld env of ``task`` with a task set and seeded rand vecs."""
    from metaworld.env_dict import ALL_V3_ENVIRONMENTS
    from metaworld.types import Task

    if task not in ALL_V3_ENVIRONMENTS:
        known = ", ".join(sorted(ALL_V3_ENVIRONMENTS))
        raise ValueError(f"task: unknown MetaWorld task {task!r}, known tasks: {known}")
    env_cls = ALL_V3_ENVIRONMENTS[task]
    env = env_cls(**env_kwargs)
    reset_space = env._random_reset_space
    assert reset_space is not None, f"{task} defines no random reset space"
    # Any rand vec does: it is only used while frozen, and we unfreeze right after setting the task
    data = {
        "env_cls": env_cls,
        "rand_vec": (reset_space.low + reset_space.high) / 2.0,
        "partially_observable": bool(partially_observable),
    }
    env.set_task(Task(env_name=task, data=pickle.dumps(data)))
    env._freeze_rand_vec = False
    env.seeded_rand_vec = True
    return env


class SeededMetaWorldEnv(gym.Env):
    """One MetaWorld 3.x task where ``reset(seed=s)`` fully determines the episode.

    See the module docstring for what is changed with respect to the raw MetaWorld env. The raw env is
    held as :attr:`raw_env` rather than wrapped, so ``env.unwrapped`` is this env: MetaWorld's
    ``compute_reward(action, obs)`` would otherwise make Stable-Baselines3 take it for a ``GoalEnv``.
    ``model`` and ``data`` (MuJoCo) and ``np_random`` are the raw env's.

    :param task: MetaWorld task name, e.g. ``"reach-v3"``.
    :param partially_observable: Hide the goal position (zeros in the last three observation dimensions),
        as in MetaWorld's ML benchmarks; False shows it, as in the MT benchmarks.
    :param max_path_length: Episode length after which MetaWorld truncates (and past which it raises);
        None means unlimited, for use under an outer ``TimeLimit``.
    :param render_mode: MetaWorld render mode.
    :param env_kwargs: Passed to the MetaWorld env class (``camera_name``, ``width``, ...).
    """

    def __init__(
        self,
        task: str,
        partially_observable: bool = True,
        max_path_length: int | None = METAWORLD_MAX_PATH_LENGTH,
        render_mode: str | None = None,
        **env_kwargs: Any,
    ) -> None:
        if max_path_length is not None and (int(max_path_length) != max_path_length or max_path_length < 1):
            raise ValueError(f"max_episode_steps: expected a positive integer or None, got {max_path_length!r}")
        raw = _raw_metaworld_env(task, partially_observable, render_mode=render_mode, **env_kwargs)
        raw.max_path_length = _UNLIMITED_PATH_LENGTH if max_path_length is None else int(max_path_length)
        self.raw_env = raw
        self.task = task
        self.partially_observable = bool(partially_observable)
        self.render_mode = render_mode
        self.metadata = dict(raw.metadata)
        self.action_space = raw.action_space
        raw_space = raw.sawyer_observation_space
        low = np.full(raw_space.shape, -np.inf, dtype=np.float32)
        high = np.full(raw_space.shape, np.inf, dtype=np.float32)
        low[_BOUNDED_DIMS] = raw_space.low[_BOUNDED_DIMS]
        high[_BOUNDED_DIMS] = raw_space.high[_BOUNDED_DIMS]
        self.observation_space = spaces.Box(low=low, high=high, dtype=np.float32)
        self._low, self._high = low, high

    @property
    def model(self) -> Any:
        """The MuJoCo model (``mujoco.MjModel``) of the raw env."""
        return self.raw_env.model

    @property
    def data(self) -> Any:
        """The MuJoCo data (``mujoco.MjData``) of the raw env."""
        return self.raw_env.data

    @property
    def np_random(self) -> np.random.Generator:
        """The raw env's generator, from which MetaWorld draws the object and goal positions."""
        return self.raw_env.np_random

    @np_random.setter
    def np_random(self, value: np.random.Generator) -> None:
        self.raw_env.np_random = value

    def _observation(self, obs: np.ndarray) -> np.ndarray:
        out = obs.astype(np.float32)
        # Same as np.clip, faster on small arrays
        np.maximum(out, self._low, out=out)
        return np.minimum(out, self._high, out=out)

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        if seed is not None:
            self.raw_env.seed(int(seed))
        obs, info = self.raw_env.reset(options=options)
        # The same generator object, for code (e.g. gymnasium's env checker) that reads ``env.unwrapped._np_random``
        self._np_random = self.raw_env.np_random
        return self._observation(obs), info

    def step(self, action: np.ndarray) -> tuple[np.ndarray, SupportsFloat, bool, bool, dict[str, Any]]:
        obs, reward, terminated, truncated, info = self.raw_env.step(action)
        success = float(info.get("success", 0.0))
        info["success"] = success
        info["is_success"] = success
        return self._observation(obs), float(reward), bool(terminated), bool(truncated), info

    def render(self) -> Any:
        return self.raw_env.render()

    def close(self) -> None:
        self.raw_env.close()


def make_metaworld_env(
    task: str,
    max_episode_steps: int | None = METAWORLD_MAX_PATH_LENGTH,
    partially_observable: bool = True,
    preset: ShiftConfig | str | Mapping[str, Any] | None = None,
    render_mode: str | None = None,
    **env_kwargs: Any,
) -> gym.Env:
    """Make a seeded MetaWorld env, optionally under a distribution shift.

    :param task: MetaWorld task name, e.g. ``"reach-v3"``.
    :param max_episode_steps: Episode length (a ``TimeLimit`` is added outermost); None adds no time limit
        and lets MetaWorld run unlimited (for an outer ``TimeLimit``, e.g. from ``gym.make``).
    :param partially_observable: Hide the goal position in the observation.
    :param preset: Shift config or preset name for :class:`~sb3_core.envs.shift.ShiftWrapper`; None for no
        ``ShiftWrapper`` at all.
    :param render_mode: MetaWorld render mode.
    :param env_kwargs: Other MetaWorld env class arguments.
    :return: The environment.
    """
    env: gym.Env = SeededMetaWorldEnv(
        task,
        partially_observable=partially_observable,
        max_path_length=max_episode_steps,
        render_mode=render_mode,
        **env_kwargs,
    )
    if preset is not None:
        env = ShiftWrapper(env, preset)
    if max_episode_steps is not None:
        env = gym.wrappers.TimeLimit(env, max_episode_steps)
    return env
