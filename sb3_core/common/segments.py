"""Trajectory segments of a rollout and their returns, the unit over which CVaR is taken (Eq. 1)."""

from __future__ import annotations

import numpy as np


def segment_returns(
    rewards: np.ndarray,
    episode_starts: np.ndarray,
    last_values: np.ndarray,
    last_dones: np.ndarray,
    gamma: float,
) -> tuple[np.ndarray, np.ndarray]:
    """Split a rollout into trajectory segments and compute each segment's discounted return.

    A segment is a maximal run of steps of one environment inside one episode. Its return is
    ``R = sum_{t=0}^{T-1} gamma^t r_t`` (Eq. 1's R(tau, xi)); a segment cut by the end of the rollout (its
    episode is unfinished) is bootstrapped with the critic, ``R += gamma^T V(s_T)``. Rewards are those stored in
    the buffer, where a time-limit truncation has already been bootstrapped by the collector, as in SB3.

    :param rewards: (n_steps, n_envs)
    :param episode_starts: (n_steps, n_envs), 1 where step t is the first step of an episode
    :param last_values: (n_envs,) critic value of the observation after the last step
    :param last_dones: (n_envs,) whether the last step ended its episode
    :param gamma: discount factor
    :return: ``segment_ids`` (n_steps, n_envs) indexing into ``returns`` (n_segments,)
    """
    n_steps, n_envs = rewards.shape
    segment_ids = np.zeros((n_steps, n_envs), dtype=np.int64)
    returns: list[float] = []
    for env in range(n_envs):
        starts = [0] + [t for t in range(1, n_steps) if episode_starts[t, env] > 0.5]
        bounds = [*starts, n_steps]
        for begin, end in zip(bounds[:-1], bounds[1:], strict=True):
            discounts = gamma ** np.arange(end - begin)
            ret = float(np.dot(discounts, rewards[begin:end, env]))
            if end == n_steps and not bool(last_dones[env]):
                ret += gamma ** (end - begin) * float(last_values[env])
            segment_ids[begin:end, env] = len(returns)
            returns.append(ret)
    return segment_ids, np.asarray(returns, dtype=np.float64)
