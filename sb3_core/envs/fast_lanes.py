"""Fast lanes: partially observed classic-control tasks.

- ``PendulumNoVel``: gymnasium's Pendulum-v1 (200 steps) observing ``(cos theta, sin theta)`` only.
- ``CartPoleNoVel``: gymnasium's CartPole-v1 (500 steps) observing ``(x, theta)`` only.

Both need memory (or a history of observations) to estimate the velocities they do not observe.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.envs.classic_control import CartPoleEnv, PendulumEnv

from sb3_core.envs.shift import ShiftConfig, ShiftWrapper

__all__ = [
    "FAST_LANES",
    "RemoveVelocityWrapper",
    "fast_lane_max_episode_steps",
    "make_cartpole_novel",
    "make_fast_lane",
    "make_pendulum_novel",
]

#: Observation dimensions kept for each supported classic-control env (velocities removed).
_POSITION_DIMS: dict[type[gym.Env], tuple[int, ...]] = {
    PendulumEnv: (0, 1),  # cos(theta), sin(theta); drops theta_dot
    CartPoleEnv: (0, 2),  # x, theta; drops x_dot, theta_dot
}

#: Fast lanes: name -> (env class, default episode length).
_LANES: dict[str, tuple[type[PendulumEnv] | type[CartPoleEnv], int]] = {
    "PendulumNoVel": (PendulumEnv, 200),
    "CartPoleNoVel": (CartPoleEnv, 500),
}

#: Names of the fast lanes.
FAST_LANES: tuple[str, ...] = tuple(_LANES)


class RemoveVelocityWrapper(gym.ObservationWrapper):
    """Keep only some dimensions of a ``Box`` observation (by default: drop the velocities).

    Unlike a masking wrapper that zeroes the velocities, the velocity dimensions are removed from the
    observation and its space. Observations are clipped to the space's bounds.

    :param env: The environment.
    :param keep: Indices of the observation dimensions to keep. None infers the position dimensions for
        Pendulum (``cos theta, sin theta``) and CartPole (``x, theta``).
    """

    def __init__(self, env: gym.Env, keep: Sequence[int] | None = None) -> None:
        super().__init__(env)
        space = env.observation_space
        if not isinstance(space, spaces.Box) or len(space.shape) != 1:
            raise ValueError(f"observation_space: expected a 1D Box, got {space}")
        if keep is None:
            base_type = next((cls for cls in _POSITION_DIMS if isinstance(env.unwrapped, cls)), None)
            if base_type is None:
                env_name = type(env.unwrapped).__name__
                raise ValueError(f"keep: no default velocity-free dimensions for {env_name}, pass them explicitly")
            keep = _POSITION_DIMS[base_type]
        indices = np.asarray(keep, dtype=np.intp)
        if indices.ndim != 1 or indices.size == 0 or np.any(indices < 0) or np.any(indices >= space.shape[0]):
            raise ValueError(f"keep: expected indices in [0, {space.shape[0]}), got {list(keep)}")
        self.keep = indices
        self.observation_space = spaces.Box(low=space.low[indices], high=space.high[indices], dtype=space.dtype)

    def observation(self, observation: np.ndarray) -> np.ndarray:
        # Clipped to the declared bounds: with randomised physics (a short, light pole) the last step of a
        # CartPole episode can overshoot them; nominal dynamics never reach them
        space = self.observation_space
        assert isinstance(space, spaces.Box)
        return np.clip(observation[self.keep], space.low, space.high).astype(space.dtype, copy=False)


def make_fast_lane(
    lane: str,
    preset: ShiftConfig | str | Mapping[str, Any] | None = "nominal",
    max_episode_steps: int | None = None,
    render_mode: str | None = None,
) -> gym.Env:
    """Make a fast lane, optionally under a distribution shift.

    This is the entry point of the registered ``sb3_core/PendulumNoVel-*`` and ``sb3_core/CartPoleNoVel-*``
    ids, where ``gym.make`` adds the ``TimeLimit``.

    :param lane: ``"PendulumNoVel"`` or ``"CartPoleNoVel"``.
    :param preset: Shift config or preset name for :class:`~sb3_core.envs.shift.ShiftWrapper`; None for no
        ``ShiftWrapper`` at all.
    :param max_episode_steps: Adds a ``TimeLimit`` (outermost) when given.
    :param render_mode: Render mode of the classic-control env.
    :return: The environment.
    """
    if lane not in _LANES:
        raise ValueError(f"lane: unknown fast lane {lane!r}, known lanes: {', '.join(FAST_LANES)}")
    env_cls, _ = _LANES[lane]
    env: gym.Env = RemoveVelocityWrapper(env_cls(render_mode=render_mode))
    if preset is not None:
        env = ShiftWrapper(env, preset)
    if max_episode_steps is not None:
        env = gym.wrappers.TimeLimit(env, max_episode_steps)
    return env


def make_pendulum_novel(
    preset: ShiftConfig | str | Mapping[str, Any] | None = "nominal",
    max_episode_steps: int | None = 200,
    render_mode: str | None = None,
) -> gym.Env:
    """Pendulum without velocity, 200 steps by default (see :func:`make_fast_lane`)."""
    return make_fast_lane("PendulumNoVel", preset, max_episode_steps, render_mode)


def make_cartpole_novel(
    preset: ShiftConfig | str | Mapping[str, Any] | None = "nominal",
    max_episode_steps: int | None = 500,
    render_mode: str | None = None,
) -> gym.Env:
    """CartPole without velocities, 500 steps by default (see :func:`make_fast_lane`)."""
    return make_fast_lane("CartPoleNoVel", preset, max_episode_steps, render_mode)


def fast_lane_max_episode_steps(lane: str) -> int:
    """Default episode length of a fast lane."""
    return _LANES[lane][1]
