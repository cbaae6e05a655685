"""Matched-seed evaluation: several policies on exactly the same episodes.

A seed fixes the environment's reset randomness and its shift condition (the ``reset(seed=...)`` contract of
``sb3_core.envs``) and, in stochastic mode, the action noise: each seed owns a noise stream that every compared
policy consumes in the same order (common random numbers), so two policies differ only by their parameters.
All seeds are stepped together, one batched forward pass of the policy per time step.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol

import gymnasium as gym
import numpy as np
import torch as th
from gymnasium import spaces

from sb3_core.common.ensemble_math import ensemble_variance
from sb3_core.common.policies import RecurrentEnsemblePolicy, sample_with_noise

EnvFactory = Callable[[], gym.Env]


@dataclass
class MatchedEpisodes:
    """Per-seed outcome of one policy on a matched seed set."""

    seeds: list[int]
    returns: np.ndarray  # undiscounted episode return (within the horizon)
    successes: np.ndarray  # bool: ``info["success"]`` was truthy at any step
    lengths: np.ndarray
    shifts: list[Any]  # ``info["shift"]`` at reset (None when the env reports none)
    uncertainty: np.ndarray  # mean per-step ensemble variance along the trajectory (NaN when not measured)
    env_steps: int = 0
    # Per seed, the observations the policy saw (after normalisation) and its actions, when recorded: enough to
    # re-measure the uncertainty of the same episodes under a newer critic without stepping the env again
    observations: list[np.ndarray] | None = None
    actions: list[np.ndarray] | None = None

    def to_dict(self) -> dict[str, Any]:
        return {
            "seeds": list(self.seeds),
            "returns": self.returns.tolist(),
            "successes": self.successes.astype(bool).tolist(),
            "lengths": self.lengths.tolist(),
            "shifts": self.shifts,
            "uncertainty": self.uncertainty.tolist(),
        }


class PolicyAdapter(Protocol):
    """What the evaluator needs of a policy: batched steps with optional external noise."""

    def initial_state(self, n: int) -> Any: ...

    def act(
        self, obs: np.ndarray | dict[str, np.ndarray], state: Any, starts: np.ndarray, noise: np.ndarray | None
    ) -> tuple[np.ndarray, Any, np.ndarray | None]: ...

    def noise_shape(self) -> tuple[int, ...]: ...


def _clip(actions: np.ndarray, space: spaces.Space) -> np.ndarray:
    if isinstance(space, spaces.Box):
        return np.clip(actions, space.low, space.high)
    return actions


def noise_shape(space: spaces.Space) -> tuple[int, ...]:
    """Common-random-number noise per env and step: uniforms (n,) for Discrete, normals of the action shape."""
    if isinstance(space, spaces.Discrete):
        return (int(space.n),)
    return tuple(space.shape or ())


class EnsemblePolicyAdapter:
    """Adapter for sb3_core policies; with ``online_uncertainty`` it also measures Var_m Q^(m)(h_t, a_t) at
    every step (otherwise the caller measures it afterwards on the recorded trajectory, in one batch)."""

    def __init__(
        self,
        policy: RecurrentEnsemblePolicy,
        deterministic: bool,
        uncertainty_clip: float = 5.0,
        online_uncertainty: bool = True,
    ) -> None:
        self.policy = policy
        self.deterministic = deterministic
        self.uncertainty_clip = uncertainty_clip
        self.online_uncertainty = online_uncertainty

    def initial_state(self, n: int) -> Any:
        return self.policy.initial_state(n)

    def noise_shape(self) -> tuple[int, ...]:
        return noise_shape(self.policy.action_space)

    def act(
        self, obs: Any, state: Any, starts: np.ndarray, noise: np.ndarray | None
    ) -> tuple[np.ndarray, Any, np.ndarray | None]:
        policy = self.policy
        with th.no_grad():
            obs_t, _ = policy.obs_to_tensor(obs)
            starts_t = th.as_tensor(starts, dtype=th.float32, device=policy.device)
            noise_t = None if noise is None else th.as_tensor(noise, dtype=th.float32, device=policy.device)
            actions, pi_state = policy.actor_actions_step(obs_t, state.pi, starts_t, self.deterministic, noise_t)
            u = None
            vf_state = state.vf
            if self.online_uncertainty:
                latent, vf_state = policy.critic_step(obs_t, state.vf, starts_t)
                u = ensemble_variance(policy.ensemble_q(latent, actions), self.uncertainty_clip).cpu().numpy()
        new_state = type(state)(pi_state, vf_state)
        return actions.cpu().numpy().reshape(len(starts), *(policy.action_space.shape or ())), new_state, u


class SB3ModelAdapter:
    """Adapter for any SB3 / sb3-contrib model (PPO, RecurrentPPO, TRPO, ...).

    Stochastic common-random-number sampling needs the action distribution; it is used for actor-critic
    policies (recurrent or not). Other policies fall back to ``model.predict``.
    """

    def __init__(self, model: Any, deterministic: bool) -> None:
        self.model = model
        self.policy = model.policy if hasattr(model, "policy") else model
        self.deterministic = deterministic
        self.recurrent = hasattr(self.policy, "lstm_hidden_state_shape")

    def initial_state(self, n: int) -> Any:
        if not self.recurrent:
            return None
        layers, _, hidden = self.policy.lstm_hidden_state_shape
        zeros = th.zeros((layers, n, hidden), device=self.policy.device)
        return (zeros, zeros.clone())

    def noise_shape(self) -> tuple[int, ...]:
        return noise_shape(self.policy.action_space)

    def act(self, obs: Any, state: Any, starts: np.ndarray, noise: np.ndarray | None) -> tuple[np.ndarray, Any, None]:
        policy = self.policy
        if not hasattr(policy, "get_distribution"):
            actions, _ = self.model.predict(obs, deterministic=self.deterministic)
            return actions, state, None
        with th.no_grad():
            obs_t, _ = policy.obs_to_tensor(obs)
            if self.recurrent:
                starts_t = th.as_tensor(starts, dtype=th.float32, device=policy.device)
                dist, state = policy.get_distribution(obs_t, state, starts_t)
            else:
                dist = policy.get_distribution(obs_t)
            if self.deterministic or noise is None:
                actions = dist.get_actions(deterministic=self.deterministic)
            else:
                actions = sample_with_noise(dist, th.as_tensor(noise, dtype=th.float32, device=policy.device))
        return actions.cpu().numpy().reshape(len(starts), *policy.action_space.shape), state, None


def as_adapter(
    policy_or_model: Any, deterministic: bool, uncertainty_clip: float = 5.0, online_uncertainty: bool = True
) -> PolicyAdapter:
    policy = getattr(policy_or_model, "policy", policy_or_model)
    if isinstance(policy, RecurrentEnsemblePolicy):
        return EnsemblePolicyAdapter(policy, deterministic, uncertainty_clip, online_uncertainty)
    return SB3ModelAdapter(policy_or_model, deterministic)


@dataclass
class MatchedEnvPool:
    """One environment per seed, built once from a factory and reused across evaluations."""

    factory: EnvFactory
    envs: list[gym.Env] = field(default_factory=list)

    def get(self, n: int) -> list[gym.Env]:
        while len(self.envs) < n:
            self.envs.append(self.factory())
        return self.envs[:n]

    def close(self) -> None:
        for env in self.envs:
            env.close()
        self.envs = []


def _stack(observations: list[Any]) -> np.ndarray | dict[str, np.ndarray]:
    if isinstance(observations[0], dict):
        return {k: np.stack([o[k] for o in observations]) for k in observations[0]}
    return np.stack(observations)


def run_matched_episodes(
    policy: Any,
    envs: Sequence[gym.Env],
    seeds: Sequence[int],
    deterministic: bool = True,
    horizon: int | None = None,
    noise_seed: int = 0,
    obs_normalizer: Callable[[Any], Any] | None = None,
    uncertainty_clip: float = 5.0,
    record_trajectories: bool = False,
    uncertainty: str = "online",
) -> MatchedEpisodes:
    """Run one episode per seed for ``policy``, all seeds stepped together.

    :param policy: an sb3_core policy or model, or any SB3 model
    :param envs: one environment per seed (``len(envs) >= len(seeds)``)
    :param seeds: the matched seed set; ``envs[i].reset(seed=seeds[i])``
    :param deterministic: deterministic actions; otherwise common-random-number sampling
    :param horizon: stop each episode after this many steps (None: until it ends)
    :param noise_seed: seeds the per-seed action-noise streams (together with each seed)
    :param obs_normalizer: applied to observations before the policy (e.g. ``VecNormalize.normalize_obs``)
    :param uncertainty_clip: clamp of the ensemble variance for sb3_core policies
    :param record_trajectories: keep each seed's (normalised) observations and actions (array observations only)
    :param uncertainty: for sb3_core policies, ``"online"`` measures the ensemble variance at every step;
        ``"offline"`` records the trajectories and measures it afterwards in one batched critic pass (the same
        numbers, fewer small forward passes; array observations only, else online)
    """
    if uncertainty not in ("online", "offline"):
        raise ValueError(f"uncertainty must be 'online' or 'offline', got {uncertainty!r}")
    n = len(seeds)
    if n < 1:
        raise ValueError("seeds must hold at least one seed")
    if len(envs) < n:
        raise ValueError(f"need one environment per seed: {len(envs)} envs for {n} seeds")
    if horizon is not None and horizon < 1:
        raise ValueError(f"horizon must be >= 1 or None, got {horizon}")
    offline = uncertainty == "offline" and not isinstance(envs[0].observation_space, spaces.Dict)
    record_trajectories = record_trajectories or offline
    adapter = as_adapter(policy, deterministic, uncertainty_clip, online_uncertainty=not offline)
    noise_rngs = [np.random.default_rng(np.random.SeedSequence([int(noise_seed), int(s)])) for s in seeds]
    noise_shape = adapter.noise_shape()
    discrete = isinstance(envs[0].action_space, spaces.Discrete)

    observations, shifts = [], []
    for env, seed in zip(envs, seeds, strict=False):
        obs, info = env.reset(seed=int(seed))
        observations.append(obs)
        shifts.append(info.get("shift"))
    returns = np.zeros(n)
    lengths = np.zeros(n, dtype=np.int64)
    successes = np.zeros(n, dtype=bool)
    u_sum = np.zeros(n)
    u_measured = False
    active = np.ones(n, dtype=bool)
    starts = np.ones(n, dtype=np.float32)
    state = adapter.initial_state(n)
    record = record_trajectories and not isinstance(observations[0], dict)
    seen_obs: list[list[np.ndarray]] = [[] for _ in range(n)]
    taken: list[list[np.ndarray]] = [[] for _ in range(n)]
    while active.any():
        batch = _stack(observations)
        if obs_normalizer is not None:
            batch = obs_normalizer(batch)
        noise = None
        if not deterministic:
            noise = np.zeros((n, *noise_shape), dtype=np.float32)
            for i in map(int, np.flatnonzero(active)):
                noise[i] = (
                    noise_rngs[i].uniform(size=noise_shape) if discrete else noise_rngs[i].standard_normal(noise_shape)
                )
        actions, state, u = adapter.act(batch, state, starts, noise)
        starts = np.zeros(n, dtype=np.float32)
        for i in map(int, np.flatnonzero(active)):
            action = actions[i]
            if record:
                seen_obs[i].append(np.array(batch[i], dtype=np.float32))  # type: ignore[index]
                taken[i].append(np.array(action))
            if discrete:
                action = int(np.asarray(action).reshape(()))
            else:
                action = _clip(action, envs[i].action_space)
            obs, reward, terminated, truncated, info = envs[i].step(action)
            returns[i] += float(reward)
            lengths[i] += 1
            successes[i] |= bool(info.get("success", False))
            if u is not None:
                u_sum[i] += float(u[i])
                u_measured = True
            observations[i] = obs
            if terminated or truncated or (horizon is not None and lengths[i] >= horizon):
                active[i] = False
    per_seed_u = u_sum / np.maximum(lengths, 1) if u_measured else np.full(n, np.nan)
    episodes = MatchedEpisodes(
        seeds=[int(s) for s in seeds],
        returns=returns,
        successes=successes,
        lengths=lengths,
        shifts=shifts,
        uncertainty=per_seed_u,
        env_steps=int(lengths.sum()),
        observations=[np.stack(o) for o in seen_obs] if record else None,
        actions=[np.stack(a) for a in taken] if record else None,
    )
    if offline and isinstance(adapter, EnsemblePolicyAdapter):
        episodes.uncertainty = trajectory_uncertainty(adapter.policy, episodes, uncertainty_clip)
    return episodes


def trajectory_uncertainty(policy: RecurrentEnsemblePolicy, episodes: MatchedEpisodes, clip: float = 5.0) -> np.ndarray:
    """Per-seed mean Var_m Q^(m)(h_t, a_t) of recorded episodes under the policy's current critic (Eq. 2's U^ms).

    All episodes go through the critic encoder in one padded batch: no environment step.
    """
    if episodes.observations is None or episodes.actions is None:
        raise ValueError("the episodes were run without record_trajectories=True")
    n = len(episodes.observations)
    lengths = np.array([len(o) for o in episodes.observations])
    horizon = int(lengths.max())
    obs = np.concatenate(episodes.observations).astype(np.float32)
    act = np.concatenate(episodes.actions)
    mask = np.arange(horizon)[None, :] < lengths[:, None]
    device = policy.device
    with th.no_grad():
        state = policy.initial_state(n).vf
        latent = policy.critic_latent_sequences(
            th.as_tensor(obs, device=device), state, th.as_tensor(mask, device=device)
        )
        u = ensemble_variance(policy.ensemble_q(latent, th.as_tensor(act, device=device)), clip).cpu().numpy()
    per_seed = np.zeros(mask.shape)
    per_seed[mask] = u
    return per_seed.sum(axis=1) / lengths


def matched_evaluate(
    policies: Sequence[Any] | Any,
    env: str | EnvFactory,
    seeds: Sequence[int],
    deterministic: bool = True,
    horizon: int | None = None,
    noise_seed: int = 0,
    obs_normalizer: Callable[[Any], Any] | None = None,
    env_kwargs: dict[str, Any] | None = None,
) -> list[MatchedEpisodes]:
    """Evaluate each policy on exactly the same episodes (one per seed).

    :param policies: one model / policy or a sequence of them (SB3 models, recurrent or not, sb3_core models)
    :param env: a registered env id or a factory returning a fresh ``gym.Env``
    :param seeds: the matched seeds
    :param deterministic: deterministic actions, or stochastic actions with common random numbers per seed
    :param horizon: optional cap on episode length
    :param noise_seed: seeds the common action-noise streams
    :param obs_normalizer: observation normaliser applied before every policy (e.g. from ``VecNormalize``)
    :param env_kwargs: keyword arguments of ``gym.make`` when ``env`` is an id
    :return: one :class:`MatchedEpisodes` per policy, in order
    """
    if not isinstance(policies, (list, tuple)):
        policies = [policies]
    factory: EnvFactory = (lambda: gym.make(env, **(env_kwargs or {}))) if isinstance(env, str) else env
    pool = MatchedEnvPool(factory)
    try:
        envs = pool.get(len(seeds))
        return [
            run_matched_episodes(p, envs, seeds, deterministic, horizon, noise_seed, obs_normalizer) for p in policies
        ]
    finally:
        pool.close()
