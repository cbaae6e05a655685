"""Trajectory segments of a rollout and their returns, the unit over which CVaR is taken (Eq. 1)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: What the CVaR tail of Eq. 1 ranks (``cvar_trajectory``): whole episodes or the rollout's segments of them
CVAR_TRAJECTORIES = ("episode", "segment")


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


@dataclass(frozen=True)
class EpisodePrefix:
    """The part of each env's running episode that earlier rollouts saw: its discounted reward sum from the
    episode's first step, ``sum_{t < T} gamma^t r_t``, and the discount ``gamma^T`` its next step gets."""

    returns: np.ndarray  # (n_envs,)
    discounts: np.ndarray  # (n_envs,)

    @classmethod
    def empty(cls, n_envs: int) -> EpisodePrefix:
        return cls(returns=np.zeros(n_envs), discounts=np.ones(n_envs))


def episode_returns(
    rewards: np.ndarray,
    episode_starts: np.ndarray,
    last_values: np.ndarray,
    last_dones: np.ndarray,
    gamma: float,
    prefix: EpisodePrefix,
) -> tuple[np.ndarray, np.ndarray, EpisodePrefix]:
    """The discounted return of the whole episode each segment of the rollout belongs to (Eq. 1's
    ``R(tau, xi) = sum_{t=0}^{T} gamma^t r_t``, counted from the episode's first step, not the segment's).

    A segment that continues an episode of an earlier rollout gets that episode's prefix,
    ``R = prefix.returns + prefix.discounts * R_segment``; an episode still running at the end of the rollout is
    bootstrapped with the critic as in :func:`segment_returns`. With rollouts shorter than the episodes, the tail
    of segment returns ranks 32-step pieces by their critic-bootstrapped luck; this ranks episodes.

    :param prefix: the running episodes before this rollout (ignored where the rollout's first step starts one)
    :return: ``segment_ids`` (n_steps, n_envs), the episode returns of the segments (n_segments,), and the prefix
        of the episodes still running after this rollout (for the next call)
    """
    segment_ids, seg_returns = segment_returns(rewards, episode_starts, last_values, last_dones, gamma)
    n_steps, n_envs = rewards.shape
    if prefix.returns.shape != (n_envs,) or prefix.discounts.shape != (n_envs,):
        raise ValueError(f"prefix must hold one entry per env ({n_envs}), got shape {prefix.returns.shape}")
    returns = seg_returns.copy()
    next_returns, next_discounts = np.zeros(n_envs), np.ones(n_envs)
    for env in range(n_envs):
        continues = episode_starts[0, env] <= 0.5
        if continues:
            first = segment_ids[0, env]
            returns[first] = prefix.returns[env] + prefix.discounts[env] * seg_returns[first]
        if bool(last_dones[env]):
            continue  # the next rollout starts a new episode
        starts = np.flatnonzero(episode_starts[1:, env] > 0.5)
        begin = int(starts[-1]) + 1 if starts.size else 0
        base_return, base_discount = (0.0, 1.0)
        if continues and begin == 0:  # the episode of the prefix runs through the whole rollout
            base_return, base_discount = prefix.returns[env], prefix.discounts[env]
        partial = float(np.dot(gamma ** np.arange(n_steps - begin), rewards[begin:, env]))
        next_returns[env] = base_return + base_discount * partial
        next_discounts[env] = base_discount * gamma ** (n_steps - begin)
    return segment_ids, returns, EpisodePrefix(returns=next_returns, discounts=next_discounts)
