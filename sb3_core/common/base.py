"""The on-policy machinery shared by CORE, PPO-CVaR and TRPO-U.

Rollout collection with recurrent states, the risk-aware advantages of Eq. 1, the bootstrap ensemble critic of
Eq. 2 and the per-step uncertainty it yields. Subclasses implement the actor update (``_update_actor``) and
anything after it (CORE's gate).
"""

from __future__ import annotations

import io
import pathlib
import warnings
from collections.abc import Callable, Iterable
from copy import deepcopy
from dataclasses import dataclass
from typing import Any, ClassVar, TypeVar

import numpy as np
import torch as th
from gymnasium import spaces
from sb3_contrib.common.recurrent.type_aliases import RNNStates
from stable_baselines3.common.buffers import RolloutBuffer
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.on_policy_algorithm import OnPolicyAlgorithm
from stable_baselines3.common.policies import BasePolicy
from stable_baselines3.common.type_aliases import GymEnv, MaybeCallback, Schedule
from stable_baselines3.common.utils import explained_variance, obs_as_tensor, update_learning_rate
from stable_baselines3.common.vec_env import VecEnv

from sb3_core.common import ensemble_math, risk
from sb3_core.common import surrogate as surrogate_math
from sb3_core.common.buffers import ChunkedDictRolloutBuffer, ChunkedRolloutBuffer, ChunkSamples
from sb3_core.common.persistence import CheckpointError, atomic_save, checked_load
from sb3_core.common.policies import POLICY_ALIASES, RecurrentEnsemblePolicy
from sb3_core.common.segments import CVAR_TRAJECTORIES, EpisodePrefix, episode_returns, segment_returns
from sb3_core.common.update_logs import CriticLosses, RiskStats, SurrogateEpochs
from sb3_core.common.vec_env_guard import (
    NONFINITE_ENV_MODES,
    EnvironmentSubprocessError,
    NonFiniteEnvError,
    base_vec_env,
    nonfinite_problems,
    step_env,
)

# Re-exported: where users and the checkpoint tools import them from
__all__ = [
    "ActorState",
    "CheckpointError",
    "CriticFit",
    "EnvironmentSubprocessError",
    "NonFiniteEnvError",
    "NonFiniteError",
    "RiskAwareOnPolicyAlgorithm",
]
_base_vec_env = base_vec_env

SelfRiskAware = TypeVar("SelfRiskAware", bound="RiskAwareOnPolicyAlgorithm")
T = TypeVar("T")


@dataclass(frozen=True)
class ActorState:
    """A deep copy of the gated state theta: the actor's parameters and its optimiser's state."""

    params: list[th.Tensor]
    optimizer: dict[str, Any]


@dataclass(frozen=True)
class CriticFit:
    """Eqs. 1-2 on one rollout: what the next steps need, and what goes to the logger."""

    u_rollout: float  # U^wm: the mean clamped ensemble variance over the rollout
    risk: RiskStats
    losses: CriticLosses

    def record(self, logger: Any) -> None:
        self.risk.record(logger)
        self.losses.record(logger)


class NonFiniteError(FloatingPointError):
    """A loss, gradient or parameter became NaN or infinite during an update."""


def clone_optimizer_state(state: dict[str, Any]) -> dict[str, Any]:
    """A copy of an optimiser ``state_dict`` that shares no tensor with it (``state_dict`` returns references
    to the live state, which the next ``step`` changes in place)."""
    return {
        "state": {
            key: {name: v.clone() if isinstance(v, th.Tensor) else deepcopy(v) for name, v in entry.items()}
            for key, entry in state["state"].items()
        },
        "param_groups": deepcopy(state["param_groups"]),
    }


def _require(condition: bool, message: str) -> None:
    if not condition:
        raise ValueError(message)


def _require_int(name: str, value: Any, minimum: int) -> None:
    """An integer count (numpy integers included, bools not) of at least ``minimum``."""
    is_int = isinstance(value, (int, np.integer)) and not isinstance(value, (bool, np.bool_))
    _require(is_int and value >= minimum, f"{name} must be an integer >= {minimum}, got {value!r}")


class RiskAwareOnPolicyAlgorithm(OnPolicyAlgorithm):
    """Base class: recurrent rollouts, CVaR-weighted advantages, bootstrap ensemble critic.

    :param policy: the policy model to use: a name of ``policy_aliases`` (``MlpLstmPolicy``, ``MlpGruPolicy``,
        ``MlpPolicy``, their ``Cnn`` and ``MultiInput`` twins) or its class (:mod:`sb3_core.core.policies`)
    :param env: the environment to learn from (if registered in Gym, can be str)
    :param learning_rate: learning rate of actor and critic, a float or a schedule of the remaining progress
    :param n_steps: steps per environment per rollout (a multiple of ``chunk_len``)
    :param batch_size: minibatch size in steps; a minibatch holds whole sequences, so its size is within one
        sequence (at most ``chunk_len`` steps) of ``batch_size``
    :param n_epochs: epochs over the rollout for the critic (and the actor, for PPO-style updates)
    :param gamma: discount factor
    :param gae_lambda: GAE lambda
    :param ent_coef: entropy coefficient
    :param vf_coef: value-loss coefficient
    :param max_grad_norm: gradient clipping norm
    :param use_sde: generalized state-dependent exploration (gSDE) instead of action noise (Box actions)
    :param sde_sample_freq: draw a new gSDE noise matrix every n steps (-1: only at the start of each rollout)
    :param chunk_len: truncated-BPTT length: training sequences of at most this many steps (a divisor of
        ``n_steps``). 32 by default: the paper's 8-step history learned much slower on the fast lanes (see
        ``benchmarks/learner_factors.py``); the recurrent state carries the history beyond it either way
    :param cvar_alpha: tail level alpha of CVaR_alpha (Eq. 1), in (0, 1]
    :param cvar_lambda: weight lambda >= 0 of the CVaR term (Eq. 1)
    :param cvar_estimator: the CVaR policy gradient: ``"tail_advantage"`` (the lower tail's own per-step
        advantages, weighted 1 + lambda / alpha) or ``"tamar"`` (Tamar et al.'s constant (R_i - VaR) / alpha on
        every step of a tail trajectory); see :mod:`sb3_core.common.risk`
    :param cvar_trajectory: what the CVaR tail ranks: ``"episode"`` (each step's whole episode, its discounted
        return counted from the episode's first step across rollouts, Eq. 1's R) or ``"segment"`` (the rollout's
        piece of it, critic-bootstrapped at the rollout's end); see :mod:`sb3_core.common.segments`
    :param cvar_gamma: the discount of the returns the CVaR tail ranks (None: ``gamma``). ``1.0`` ranks the
        undiscounted episode return, the return a user scores; with a short horizon (gamma 0.9) the discounted
        return from an episode's first step is mostly its first few steps' reward, its initial state's luck
    :param uncertainty_coef: beta >= 0, the weight of the ensemble uncertainty penalty (Eq. 3)
    :param robust: False switches off both CVaR and the uncertainty penalty (the no-robust ablation)
    :param ensemble_coef: weight of the ensemble regression loss in the critic loss
    :param bootstrap: ``"poisson"`` or ``"bernoulli"`` masks per transition per head
    :param uncertainty_clip: clamp of the ensemble variance, [0, uncertainty_clip] (the paper uses 5)
    :param normalize_advantage: normalise advantages per minibatch
    :param nonfinite_env: a NaN or infinite observation or reward from the environment: ``"raise"`` a
        :class:`NonFiniteEnvError` naming the step and the env index (default), or ``"skip_update"``: warn,
        finish the rollout and roll its update back (nothing is committed; counted in ``train/nonfinite_events``)
    :param stats_window_size: window of the rollout logging statistics
    :param tensorboard_log: tensorboard log folder
    :param policy_kwargs: keyword arguments of the policy
    :param verbose: 0 none, 1 info, 2 debug
    :param seed: seed of the random generators
    :param device: torch device
    :param _init_setup_model: build the networks at construction
    """

    # One class per name, carrying its settings: passing the class builds what the name builds
    policy_aliases: ClassVar[dict[str, type[BasePolicy]]] = dict(POLICY_ALIASES)
    rollout_buffer: ChunkedRolloutBuffer | ChunkedDictRolloutBuffer  # type: ignore[assignment]
    policy: RecurrentEnsemblePolicy

    def __init__(
        self,
        policy: str | type[RecurrentEnsemblePolicy],
        env: GymEnv | str,
        learning_rate: float | Schedule = 3e-4,
        n_steps: int = 256,
        batch_size: int = 256,
        n_epochs: int = 10,
        gamma: float = 0.99,
        gae_lambda: float = 0.95,
        ent_coef: float = 0.0,
        vf_coef: float = 0.5,
        max_grad_norm: float = 0.5,
        use_sde: bool = False,
        sde_sample_freq: int = -1,
        chunk_len: int = 32,
        cvar_alpha: float = 0.4,
        cvar_lambda: float = 0.95,
        cvar_estimator: str = "tail_advantage",
        cvar_trajectory: str = "episode",
        cvar_gamma: float | None = None,
        uncertainty_coef: float = 0.05,
        robust: bool = True,
        ensemble_coef: float = 1.0,
        bootstrap: str = "poisson",
        uncertainty_clip: float = 5.0,
        normalize_advantage: bool = True,
        nonfinite_env: str = "raise",
        stats_window_size: int = 100,
        tensorboard_log: str | None = None,
        policy_kwargs: dict[str, Any] | None = None,
        verbose: int = 0,
        seed: int | None = None,
        device: th.device | str = "auto",
        _init_setup_model: bool = True,
    ) -> None:
        # Validate before any environment is built or stepped
        if not callable(learning_rate):
            _require(
                isinstance(learning_rate, (int, float)) and np.isfinite(learning_rate) and learning_rate > 0,
                f"learning_rate must be a finite number > 0 or a schedule, got {learning_rate!r}",
            )
        _require_int("n_steps", n_steps, 1)
        _require_int("chunk_len", chunk_len, 1)
        _require_int("batch_size", batch_size, 1)
        _require_int("n_epochs", n_epochs, 1)
        _require_int("stats_window_size", stats_window_size, 1)
        _require(n_steps % chunk_len == 0, f"n_steps ({n_steps}) must be a multiple of chunk_len ({chunk_len})")
        _require(n_epochs >= 1, f"n_epochs must be >= 1, got {n_epochs}")
        _require(0.0 < gamma <= 1.0, f"gamma must be in (0, 1], got {gamma}")
        _require(0.0 <= gae_lambda <= 1.0, f"gae_lambda must be in [0, 1], got {gae_lambda}")
        risk.validate_alpha(cvar_alpha, name="cvar_alpha")
        risk.validate_nonneg("cvar_lambda", cvar_lambda)
        _require(
            cvar_estimator in risk.CVAR_ESTIMATORS,
            f"cvar_estimator must be one of {risk.CVAR_ESTIMATORS}, got {cvar_estimator!r}",
        )
        _require(
            cvar_trajectory in CVAR_TRAJECTORIES,
            f"cvar_trajectory must be one of {CVAR_TRAJECTORIES}, got {cvar_trajectory!r}",
        )
        _require(
            cvar_gamma is None or (risk.is_real_number(cvar_gamma) and 0.0 < cvar_gamma <= 1.0),
            f"cvar_gamma must be None or a number in (0, 1], got {cvar_gamma!r}",
        )
        risk.validate_nonneg("uncertainty_coef", uncertainty_coef)
        risk.validate_nonneg("ent_coef", ent_coef)
        risk.validate_nonneg("vf_coef", vf_coef)
        risk.validate_nonneg("ensemble_coef", ensemble_coef)
        _require(max_grad_norm > 0, f"max_grad_norm must be > 0, got {max_grad_norm}")
        _require(
            bootstrap in ("poisson", "bernoulli"), f"bootstrap must be 'poisson' or 'bernoulli', got {bootstrap!r}"
        )
        _require(uncertainty_clip > 0, f"uncertainty_clip must be > 0, got {uncertainty_clip}")
        _require(
            nonfinite_env in NONFINITE_ENV_MODES,
            f"nonfinite_env must be one of {NONFINITE_ENV_MODES}, got {nonfinite_env!r}",
        )
        action_space = getattr(env, "action_space", None)
        if action_space is not None and not isinstance(action_space, (spaces.Box, spaces.Discrete)):
            raise ValueError(f"action space must be Box or Discrete, got {action_space}")
        policy_kwargs = dict(policy_kwargs or {})
        if isinstance(policy, str):
            self._get_policy_from_name(policy)  # an unknown name fails before the env is built
        elif not (isinstance(policy, type) and issubclass(policy, RecurrentEnsemblePolicy)):
            raise ValueError(
                f"policy must be one of {sorted(self.policy_aliases)} or a subclass of sb3_core's "
                f"RecurrentEnsemblePolicy, got {policy!r}"
            )
        try:
            super().__init__(
                policy,
                env,
                learning_rate=learning_rate,
                n_steps=n_steps,
                gamma=gamma,
                gae_lambda=gae_lambda,
                ent_coef=ent_coef,
                vf_coef=vf_coef,
                max_grad_norm=max_grad_norm,
                use_sde=use_sde,
                sde_sample_freq=sde_sample_freq,
                stats_window_size=stats_window_size,
                tensorboard_log=tensorboard_log,
                policy_kwargs=policy_kwargs,
                verbose=verbose,
                seed=seed,
                device=device,
                _init_setup_model=False,
                supported_action_spaces=(spaces.Box, spaces.Discrete),
            )
        except AssertionError as error:
            # SB3 checks the spaces of an env built from an id with an assert; users get a ValueError
            raise ValueError(str(error)) from error
        self.batch_size = batch_size
        self.n_epochs = n_epochs
        self.chunk_len = chunk_len
        self.cvar_alpha = cvar_alpha
        self.cvar_lambda = cvar_lambda
        self.cvar_estimator = cvar_estimator
        self.cvar_trajectory = cvar_trajectory
        self.cvar_gamma = cvar_gamma
        # The running episodes' returns so far (cvar_trajectory="episode"), carried from rollout to rollout
        self._episode_prefix: EpisodePrefix | None = None
        self.uncertainty_coef = uncertainty_coef
        self.robust = robust
        self.ensemble_coef = ensemble_coef
        self.bootstrap = bootstrap
        self.uncertainty_clip = uncertainty_clip
        self.normalize_advantage = normalize_advantage
        self.nonfinite_env = nonfinite_env
        # Truncation of the behaviour-to-proximal importance weight (only CORE's paired gate makes it differ from 1)
        self.max_behaviour_weight = 1.0
        self._last_rnn_states: RNNStates | None = None
        self._rollout_nonfinite: str | None = None
        self._last_values_np: np.ndarray | None = None
        self._last_dones_np: np.ndarray | None = None
        if _init_setup_model:
            self._setup_model()

    @classmethod
    def _get_policy_from_name(cls, policy_name: str) -> type[BasePolicy]:  # type: ignore[override]
        if policy_name not in cls.policy_aliases:
            raise ValueError(f"unknown policy {policy_name!r}; known: {sorted(cls.policy_aliases)}")
        return cls.policy_aliases[policy_name]

    # ------------------------------------------------------------------ setup
    def _setup_model(self) -> None:
        self._setup_lr_schedule()
        self.set_random_seed(self.seed)
        self.policy = self.policy_class(  # type: ignore[assignment]
            self.observation_space, self.action_space, self.lr_schedule, use_sde=self.use_sde, **self.policy_kwargs
        )
        self.policy = self.policy.to(self.device)
        if not isinstance(self.policy, RecurrentEnsemblePolicy):
            raise ValueError("the policy must subclass sb3_core's RecurrentEnsemblePolicy")
        encoder = self.policy.actor_encoder
        n_state_tensors = 0 if encoder is None else encoder.n_state_tensors
        state_shape = (0, self.n_envs, 0) if encoder is None else (encoder.n_layers, self.n_envs, encoder.hidden_size)
        buffer_cls = (
            ChunkedDictRolloutBuffer if isinstance(self.observation_space, spaces.Dict) else ChunkedRolloutBuffer
        )
        self.rollout_buffer = buffer_cls(
            self.n_steps,
            self.observation_space,  # type: ignore[arg-type]
            self.action_space,
            state_shape=state_shape,
            n_state_tensors=n_state_tensors,
            n_heads=self.policy.n_ensemble,
            chunk_len=self.chunk_len,
            device=self.device,
            gamma=self.gamma,
            gae_lambda=self.gae_lambda,
            n_envs=self.n_envs,
        )
        self._last_rnn_states = self.policy.initial_state(self.n_envs)
        # Saved with the model; SB3's load() restores it before calling _setup_model
        if getattr(self, "nonfinite_events", None) is None:
            self.nonfinite_events = 0

    def _excluded_save_params(self) -> list[str]:
        return [*super()._excluded_save_params(), "_last_rnn_states"]

    def save(
        self,
        path: str | pathlib.Path | io.BufferedIOBase,
        exclude: Iterable[str] | None = None,
        include: Iterable[str] | None = None,
    ) -> None:
        """SB3's ``save``, made atomic (:func:`~sb3_core.common.persistence.atomic_save`): a save interrupted
        half-way leaves the previous file intact."""
        if isinstance(path, io.BufferedIOBase):
            super().save(path, exclude=exclude, include=include)
            return
        atomic_save(lambda tmp: super(RiskAwareOnPolicyAlgorithm, self).save(tmp, exclude, include), path)

    @classmethod
    def load(  # type: ignore[override]
        cls: type[SelfRiskAware],
        path: str | pathlib.Path | io.BufferedIOBase,
        env: GymEnv | None = None,
        device: th.device | str = "auto",
        custom_objects: dict[str, Any] | None = None,
        print_system_info: bool = False,
        force_reset: bool = True,
        **kwargs: Any,
    ) -> SelfRiskAware:
        """SB3's ``load``; a truncated or corrupted file raises one :class:`CheckpointError` naming it, an env
        whose spaces differ from the model's a ValueError that says so before anything is built."""
        load = super().load
        return checked_load(
            lambda: load(path, env, device, custom_objects, print_system_info, force_reset, **kwargs), path
        )

    def _get_torch_save_params(self) -> tuple[list[str], list[str]]:
        return ["policy", "policy.optimizer", "policy.critic_optimizer"], []

    def set_env(self, env: GymEnv, force_reset: bool = True) -> None:
        super().set_env(env, force_reset=force_reset)
        if force_reset:
            # New episodes start: so does the history of the recurrent states
            self._last_rnn_states = self.policy.initial_state(self.n_envs)

    # ------------------------------------------------------------------ rollouts
    def collect_rollouts(
        self,
        env: VecEnv,
        callback: BaseCallback,
        rollout_buffer: RolloutBuffer,
        n_rollout_steps: int,
    ) -> bool:
        """Collect ``n_rollout_steps`` per environment with the committed policy, storing recurrent states."""
        assert isinstance(rollout_buffer, (ChunkedRolloutBuffer, ChunkedDictRolloutBuffer))
        assert self._last_obs is not None, "No previous observation was provided"
        if self._last_rnn_states is None or (
            self.policy.is_recurrent and self._last_rnn_states.pi[0].shape[1] != env.num_envs
        ):
            self._last_rnn_states = self.policy.initial_state(env.num_envs)
        self.policy.set_training_mode(False)
        n_steps = 0
        rollout_buffer.reset()
        self._rollout_nonfinite = None
        callback.on_rollout_start()
        self._on_rollout_start(env)
        rnn_states = self._last_rnn_states
        dones = self._last_episode_starts
        if self.use_sde:
            self.policy.reset_noise(env.num_envs)
        while n_steps < n_rollout_steps:
            if self.use_sde and self.sde_sample_freq > 0 and n_steps % self.sde_sample_freq == 0:
                self.policy.reset_noise(env.num_envs)
            with th.no_grad():
                obs_tensor = obs_as_tensor(self._last_obs, self.device)  # type: ignore[arg-type]
                episode_starts = th.as_tensor(self._last_episode_starts, dtype=th.float32, device=self.device)
                actions, values, log_probs, new_states = self._act(obs_tensor, rnn_states, episode_starts)
            actions_np = actions.cpu().numpy()
            clipped = self._clip_to_action_space(actions_np)
            new_obs, rewards, dones, infos = self._step_env(env, clipped)
            self.num_timesteps += env.num_envs
            if self._check_env_output(new_obs, rewards, infos, n_steps):
                # skip_update: a NaN hidden state would outlive the episode (resets multiply by 0)
                new_states = type(new_states)(*(tuple(s.nan_to_num(0.0, 0.0, 0.0) for s in p) for p in new_states))
            new_obs = self._on_env_step(env, rollout_buffer.pos, new_obs, rewards, dones, new_states)
            callback.update_locals(locals())
            if not callback.on_step():
                return False
            self._update_info_buffer(infos, dones)
            n_steps += 1
            if isinstance(self.action_space, spaces.Discrete):
                actions_np = actions_np.reshape(-1, 1)
            self._bootstrap_truncations(rewards, dones, infos, new_states)
            pos = rollout_buffer.pos
            rollout_buffer.add(
                self._last_obs,  # type: ignore[arg-type]
                actions_np,
                rewards,
                self._last_episode_starts,  # type: ignore[arg-type]
                values,
                log_probs,
            )
            rollout_buffer.add_states(pos, rnn_states)
            self._last_obs = new_obs  # type: ignore[assignment]
            self._last_episode_starts = dones
            rnn_states = new_states
        self._last_rnn_states = rnn_states
        with th.no_grad():
            starts = th.as_tensor(dones, dtype=th.float32, device=self.device)
            latent, _ = self.policy.critic_step(obs_as_tensor(new_obs, self.device), rnn_states.vf, starts)  # type: ignore[arg-type]
            values = self.policy.value_from_latent(latent)
        rollout_buffer.compute_returns_and_advantage(last_values=values, dones=dones)  # type: ignore[arg-type]
        self._last_values_np = values.flatten().cpu().numpy()
        self._last_dones_np = np.asarray(dones, dtype=bool)
        callback.update_locals(locals())
        callback.on_rollout_end()
        return True

    def _on_rollout_start(self, env: VecEnv) -> None:
        """Hook before the first step of a rollout (CORE's paired gate resets the envs here)."""

    def _act(
        self, obs: th.Tensor | dict[str, th.Tensor], rnn_states: RNNStates, episode_starts: th.Tensor
    ) -> tuple[th.Tensor, th.Tensor, th.Tensor, RNNStates]:
        """The rollout's forward pass: actions, values, behaviour log-probabilities and the new states."""
        return self.policy(obs, rnn_states, episode_starts)

    def _on_env_step(
        self, env: VecEnv, pos: int, new_obs: Any, rewards: np.ndarray, dones: np.ndarray, new_states: RNNStates
    ) -> Any:
        """Hook after each env step, before any reward bootstrapping; returns the observation to continue from
        (it may reset envs: then it sets their ``dones`` and bootstraps their ``rewards`` in place)."""
        return new_obs

    def _bootstrap_cut_episodes(
        self, new_obs: Any, rewards: np.ndarray, cut: np.ndarray, new_states: RNNStates
    ) -> None:
        """Episodes cut by a reset at this step (not ended by the env): add gamma * V(s_{t+1}) to their reward."""
        if not cut.any():
            return
        with th.no_grad():
            starts = th.zeros(len(cut), device=self.device)
            latent, _ = self.policy.critic_step(obs_as_tensor(new_obs, self.device), new_states.vf, starts)  # type: ignore[arg-type]
            values = self.policy.value_from_latent(latent).flatten().cpu().numpy()
        rewards[cut] += self.gamma * values[cut]

    def _clip_to_action_space(self, actions: np.ndarray) -> np.ndarray:
        """The actions the env is stepped with: Box actions clipped to the space's bounds (the buffer keeps the
        unclipped ones, whose log-probabilities were taken)."""
        if isinstance(self.action_space, spaces.Box):
            return np.clip(actions, self.action_space.low, self.action_space.high)
        return actions

    def _step_env(self, env: VecEnv, actions: np.ndarray) -> Any:
        """``env.step``; a ``SubprocVecEnv`` worker that died becomes one clear error naming it."""
        return step_env(env, actions, self.num_timesteps)

    def _check_env_output(self, new_obs: Any, rewards: np.ndarray, infos: list[dict[str, Any]], step: int) -> bool:
        """Find NaN or infinite observations and rewards of this step; raise or flag the rollout
        (``nonfinite_env``).

        :return: whether something was non-finite (only with ``"skip_update"``; ``"raise"`` raises)
        """
        problems = nonfinite_problems(new_obs, rewards, infos)
        if not problems:
            return False
        message = (
            f"the environment returned non-finite values at timestep {self.num_timesteps} (step {step} of the "
            f"rollout): {'; '.join(problems)}"
        )
        if self.nonfinite_env == "raise":
            raise NonFiniteEnvError(
                f"{message}. Fix the environment, or pass nonfinite_env='skip_update' to skip such updates"
            )
        warnings.warn(f"{message}; the update of this rollout is skipped (nonfinite_env='skip_update')")
        if self._rollout_nonfinite is None:
            self._rollout_nonfinite = message
        return True

    def _bootstrap_truncations(
        self, rewards: np.ndarray, dones: np.ndarray, infos: list[dict[str, Any]], new_states: RNNStates
    ) -> None:
        """Time-limit truncation: add gamma * V(terminal observation) to the reward (SB3 issue #633)."""
        for idx, done in enumerate(dones):
            if not (
                done
                and infos[idx].get("terminal_observation") is not None
                and infos[idx].get("TimeLimit.truncated", False)
            ):
                continue
            terminal_obs = self.policy.obs_to_tensor(infos[idx]["terminal_observation"])[0]
            state = tuple(s[:, idx : idx + 1].contiguous() for s in new_states.vf)
            with th.no_grad():
                latent, _ = self.policy.critic_step(terminal_obs, state, th.zeros(1, device=self.device))
                rewards[idx] += self.gamma * self.policy.value_from_latent(latent).item()

    # ------------------------------------------------------------------ Eq. 1: risk-aware advantages
    def _compute_risk_advantages(self) -> RiskStats:
        """Eq. 1's risk-aware advantages of the rollout: the CVaR estimator's weights over the returns of the
        trajectories (episodes or segments, ``cvar_trajectory``) its steps belong to."""
        buf = self.rollout_buffer
        assert self._last_values_np is not None and self._last_dones_np is not None
        if not (np.isfinite(buf.rewards).all() and np.isfinite(buf.advantages).all()):
            raise NonFiniteError("non-finite rewards or advantages in the rollout")
        rank_gamma = self.gamma if self.cvar_gamma is None else float(self.cvar_gamma)
        if self.cvar_trajectory == "episode":
            n_envs = buf.rewards.shape[1]
            if self._episode_prefix is None or self._episode_prefix.returns.shape != (n_envs,):
                self._episode_prefix = EpisodePrefix.empty(n_envs)
            seg_ids, seg_returns, self._episode_prefix = episode_returns(
                buf.rewards,
                buf.episode_starts,
                self._last_values_np,
                self._last_dones_np,
                rank_gamma,
                self._episode_prefix,
            )
        else:
            seg_ids, seg_returns = segment_returns(
                buf.rewards, buf.episode_starts, self._last_values_np, self._last_dones_np, rank_gamma
            )
        lam = self.cvar_lambda if self.robust else 0.0
        adjusted = risk.cvar_advantages(
            self.cvar_estimator,
            buf.advantages.reshape(-1),
            seg_ids.reshape(-1),
            seg_returns,
            self.cvar_alpha,
            lam,
        )
        buf.risk_advantages[:] = adjusted.reshape(buf.advantages.shape).astype(np.float32)
        # How large the CVaR term is next to the GAE advantage (mean magnitudes over the rollout)
        cvar_term = float(np.mean(np.abs(adjusted - buf.advantages.reshape(-1))))
        gae_scale = float(np.mean(np.abs(buf.advantages)))
        return RiskStats(
            segments=len(seg_returns),
            var_alpha=risk.value_at_risk(seg_returns, self.cvar_alpha),
            cvar_alpha=risk.cvar(seg_returns, self.cvar_alpha),
            mean_return=float(np.mean(seg_returns)),
            cvar_term_ratio=cvar_term / gae_scale if gae_scale > 0 else 0.0,
        )

    # ------------------------------------------------------------------ Eq. 2: ensemble critic
    def _fit_critic(self) -> CriticLosses:
        """Fit the value function and the M bootstrap Q heads on this rollout (heads batched, own resamples)."""
        buf = self.rollout_buffer
        policy = self.policy
        n = buf.buffer_size * buf.n_envs
        # Fresh bootstrap resample of this rollout per head, drawn from the torch generator SB3 seeds
        masks = ensemble_math.bootstrap_masks(
            policy.n_ensemble,
            n,
            th.default_generator,
            kind=self.bootstrap,  # type: ignore[arg-type]
        )
        buf.bootstrap_weights[:] = masks.numpy().reshape(policy.n_ensemble, buf.buffer_size, buf.n_envs)
        policy.ensemble.update_target_statistics(th.as_tensor(buf.returns, device=self.device).flatten())
        value_losses, ensemble_losses = [], []
        for _ in range(self.n_epochs):
            for batch in buf.get_sequences(self.batch_size):
                latent = policy.critic_latent_sequences(batch.observations, batch.rnn_states.vf, batch.sequence_mask)
                values = policy.value_from_latent(latent).flatten()
                value_loss = th.mean((batch.returns - values) ** 2)
                q = policy.ensemble_q(latent, batch.actions)
                target = policy.ensemble.standardise(batch.returns)
                ensemble_loss = ensemble_math.masked_mse(q, target, batch.bootstrap_weights)
                loss = self.vf_coef * value_loss + self.ensemble_coef * ensemble_loss
                self._check_finite(loss, "critic loss")
                policy.critic_optimizer.zero_grad()
                loss.backward()
                # Clipped apart: the ensemble's gradients must not shrink the value function's step
                th.nn.utils.clip_grad_norm_(policy.value_parameters(), self.max_grad_norm)
                th.nn.utils.clip_grad_norm_(policy.ensemble.parameters(), self.max_grad_norm)
                policy.critic_optimizer.step()
                value_losses.append(value_loss.item())
                ensemble_losses.append(ensemble_loss.item())
        explained = explained_variance(buf.values.flatten(), buf.returns.flatten())
        return CriticLosses(
            value_loss=float(np.mean(value_losses)),
            ensemble_loss=float(np.mean(ensemble_losses)),
            explained_variance=float(explained),
        )

    def _score_uncertainty(self) -> float:
        """Per-step uncertainty Var_m Q^(m)(h_t, a_t), clamped; stored in the buffer. Returns its mean (U^wm)."""
        buf = self.rollout_buffer
        flat = buf.uncertainty.reshape(-1)
        with th.no_grad():
            for batch in buf.get_sequences(None, shuffle=False):
                latent = self.policy.critic_latent_sequences(
                    batch.observations, batch.rnn_states.vf, batch.sequence_mask
                )
                u = ensemble_math.ensemble_variance(
                    self.policy.ensemble_q(latent, batch.actions), self.uncertainty_clip
                )
                flat[batch.flat_index.cpu().numpy()] = u.cpu().numpy()
        return float(flat.mean())

    # ------------------------------------------------------------------ Eqs. 1 and 3: PPO-style actor update
    def _clipped_surrogate_update(self, clip_range: float, beta: float, early_stop_kl: float | None) -> SurrogateEpochs:
        """PPO epochs on the clipped surrogate of the risk-aware objective (Eq. 1) minus beta times the ensemble
        uncertainty (Eq. 3). Stops early once the minibatch approx. KL to the proximal policy exceeds
        1.5 ``early_stop_kl``."""
        policy = self.policy
        pg_losses, penalties, entropies, clip_fractions, approx_kls = [], [], [], [], []
        stop = False
        for _ in range(self.n_epochs):
            for batch in self.rollout_buffer.get_sequences(self.batch_size):
                dist = policy.actor_distribution_sequences(batch.observations, batch.rnn_states.pi, batch.sequence_mask)
                log_prob = dist.log_prob(self._policy_actions(batch))
                advantages = self._normalised_advantages(batch)
                # Decoupled clipping: the ratio is taken to the proximal policy (the actor this update started
                # from) and the behaviour policy's samples are importance-weighted into it, the weight truncated at
                # max_behaviour_weight (1 by default). Where the two are one policy (every rollout step acted with
                # the actor being updated) the weight is exactly 1 and this is PPO's clipped surrogate. The ratio is
                # capped below float32's overflow: on another policy's step it can overflow where the weight is 0
                log_ratio, ratio, weight = self._importance_terms(log_prob, batch)
                policy_loss = -surrogate_math.decoupled_clipped_surrogate(advantages, ratio, weight, clip_range).mean()
                # U(theta) = E_{a ~ pi_theta}[Var_m Q(h, a)], estimated with the likelihood ratio on rollout actions
                uncertainty_penalty = (weight * ratio * batch.uncertainty).mean()
                entropy = dist.entropy()
                entropy_loss = -entropy.mean() if entropy is not None else log_prob.mean()
                loss = policy_loss + beta * uncertainty_penalty + self.ent_coef * entropy_loss
                self._check_finite(loss, "actor loss")
                with th.no_grad():
                    approx_kl = float(surrogate_math.weighted_approx_kl(ratio, log_ratio, weight).item())
                if early_stop_kl is not None and approx_kl > 1.5 * early_stop_kl:
                    # Further steps would leave the trust region (SB3's target_kl rule)
                    stop = True
                    break
                policy.optimizer.zero_grad()
                loss.backward()
                th.nn.utils.clip_grad_norm_(policy.actor_parameters(), self.max_grad_norm)
                policy.optimizer.step()
                pg_losses.append(policy_loss.item())
                penalties.append(uncertainty_penalty.item())
                entropies.append(-entropy_loss.item())
                clip_fractions.append(float(surrogate_math.clip_fraction(ratio.detach(), clip_range).item()))
                approx_kls.append(approx_kl)
            if stop:
                break
        for p in policy.actor_parameters():
            self._check_finite(p, "actor parameter")

        def mean(values: list[float]) -> float:
            return float(np.mean(values)) if values else 0.0  # no minibatch stepped (an early stop at the first)

        return SurrogateEpochs(
            policy_gradient_loss=mean(pg_losses),
            uncertainty_penalty=mean(penalties),
            entropy_loss=-mean(entropies),
            clip_fraction=mean(clip_fractions),
            approx_kl=mean(approx_kls),
            std=float(th.exp(policy.log_std).mean().item()) if hasattr(policy, "log_std") else None,
        )

    def _importance_terms(self, log_prob: th.Tensor, batch: ChunkSamples) -> tuple[th.Tensor, th.Tensor, th.Tensor]:
        """A batch's log r, r (capped, :func:`~sb3_core.common.surrogate.capped_ratio`) and w against the update's
        proximal policy: w is the truncated behaviour weight times the step's actor weight (decoupled clipping)."""
        log_ratio = log_prob - batch.proximal_log_prob
        weight = surrogate_math.behaviour_weight(batch.proximal_log_prob, batch.old_log_prob, self.max_behaviour_weight)
        return log_ratio, surrogate_math.capped_ratio(log_ratio), weight * batch.actor_weight

    def _policy_actions(self, batch: ChunkSamples) -> th.Tensor:
        """The batch's actions as the action distribution takes them (indices for Discrete)."""
        if isinstance(self.action_space, spaces.Discrete):
            return batch.actions.long().flatten()
        return batch.actions

    def _normalised_advantages(self, batch: ChunkSamples) -> th.Tensor:
        """The batch's risk-adjusted advantages, standardised when ``normalize_advantage``."""
        advantages = batch.advantages
        if self.normalize_advantage and len(advantages) > 1:
            advantages = (advantages - advantages.mean()) / (advantages.std() + 1e-8)
        return advantages

    # ------------------------------------------------------------------ the update, guarded
    def _critic_phase(self) -> CriticFit:
        """Eq. 1's risk-aware advantages, Eq. 2's critic fit and the per-step uncertainty of the rollout."""
        if self._rollout_nonfinite is not None:
            # nonfinite_env="skip_update": nothing learned from this rollout
            raise NonFiniteError(self._rollout_nonfinite)
        risk_stats = self._compute_risk_advantages()
        losses = self._fit_critic()
        return CriticFit(u_rollout=self._score_uncertainty(), risk=risk_stats, losses=losses)

    def _guarded_update(self, update: Callable[[ActorState], T]) -> T | None:
        """Run one update; ``update`` gets the actor's state before it (theta_k).

        A NaN or infinity anywhere in it (``NonFiniteError``) restores actor and critic, parameters and optimiser
        states, to where they were: nothing non-finite is ever committed. The event is counted and logged.

        :return: what ``update`` returned, or None when it was rolled back as non-finite
        """
        actor_before, critic_before = self.actor_state(), self.critic_state()
        try:
            result = update(actor_before)
        except NonFiniteError as error:
            self.nonfinite_events += 1
            self.load_actor_state(actor_before)
            self.load_critic_state(critic_before)
            if self.verbose >= 1:
                print(f"{type(self).__name__}: {error}; the update is rolled back")
            result = None
        except BaseException:
            # Any other error (or Ctrl-C) half-way through an update: leave the policy as it was, then raise
            self.load_actor_state(actor_before)
            self.load_critic_state(critic_before)
            raise
        self.logger.record("train/nonfinite_events", float(self.nonfinite_events))
        return result

    # ------------------------------------------------------------------ helpers for subclasses
    def _update_learning_rates(self, scale: float = 1.0) -> float:
        lr = self.lr_schedule(self._current_progress_remaining) * scale
        update_learning_rate(self.policy.optimizer, lr)
        update_learning_rate(self.policy.critic_optimizer, lr)
        self.logger.record("train/learning_rate", lr)
        return lr

    @staticmethod
    def _check_finite(tensor: th.Tensor, what: str) -> None:
        if not bool(th.isfinite(tensor).all()):
            raise NonFiniteError(f"non-finite {what}")

    def actor_state(self) -> ActorState:
        """A deep copy of the gated state: actor parameters and the actor optimiser state."""
        return ActorState(
            params=[p.detach().clone() for p in self.policy.actor_parameters()],
            optimizer=clone_optimizer_state(self.policy.optimizer.state_dict()),
        )

    def load_actor_state(self, state: ActorState) -> None:
        with th.no_grad():
            for p, saved in zip(self.policy.actor_parameters(), state.params, strict=True):
                p.copy_(saved)
        self.policy.optimizer.load_state_dict(clone_optimizer_state(state.optimizer))

    def critic_state(self) -> dict[str, Any]:
        """A deep copy of the critic (value function and ensemble) and its optimiser state."""
        return {
            "params": [p.detach().clone() for p in self.policy.critic_parameters()],
            "buffers": {k: v.clone() for k, v in self.policy.ensemble.named_buffers()},
            "optimizer": clone_optimizer_state(self.policy.critic_optimizer.state_dict()),
        }

    def load_critic_state(self, state: dict[str, Any]) -> None:
        with th.no_grad():
            for p, saved in zip(self.policy.critic_parameters(), state["params"], strict=True):
                p.copy_(saved)
            for name, buffer in self.policy.ensemble.named_buffers():
                buffer.copy_(state["buffers"][name])
        self.policy.critic_optimizer.load_state_dict(clone_optimizer_state(state["optimizer"]))

    def _rollout_kl(self, reference: list[th.Tensor]) -> tuple[float, float]:
        """One pass of the current actor over the whole rollout.

        :param reference: pi_ref's distribution parameters per chunk batch (:meth:`_distribution_params`)
        :return: the mean KL(pi_theta || pi_ref), and the predicted gain in return per step over the update's
            proximal policy (Eq. 4's Delta^sur, per step): the mean of ``w (pi_theta(a|h) / pi_prox(a|h) - 1) A``
            with the plain GAE advantages (the return component the gate scores, not the CVaR-weighted ones),
            importance-weighted as in the update, in raw reward units (VecNormalize's reward scaling undone).
            Times an episode's length it is in the units of the gate's ``base_score`` (up to the discount of
            the advantages)
        """
        kls, gains = [], []
        gae = self.rollout_buffer.advantages.reshape(-1)
        with th.no_grad():
            for batch, ref in zip(self.rollout_buffer.get_sequences(None, shuffle=False), reference, strict=True):
                dist = self.policy.actor_distribution_sequences(
                    batch.observations, batch.rnn_states.pi, batch.sequence_mask
                )
                kls.append(self._kl_to(dist, ref))
                _, ratio, weight = self._importance_terms(dist.log_prob(self._policy_actions(batch)), batch)
                advantages = th.as_tensor(gae[batch.flat_index.cpu().numpy()], device=self.device)
                gains.append(weight * (ratio - 1.0) * advantages)
        gain = float(th.cat(gains).mean().item()) * self._reward_scale()
        return float(th.cat(kls).mean().item()), gain

    def _reward_scale(self) -> float:
        """Raw reward units per unit of the buffer's rewards: VecNormalize divides rewards by sqrt(var + eps)."""
        vec_normalize = self.get_vec_normalize_env()
        if vec_normalize is None or not vec_normalize.norm_reward:
            return 1.0
        return float(np.sqrt(vec_normalize.ret_rms.var + vec_normalize.epsilon))

    def _distribution_params(self, store_proximal: bool = False) -> list[th.Tensor]:
        """The current actor's distribution parameters on the whole rollout (for exact KL later).

        :param store_proximal: also store the actor's log-probabilities of the rollout's actions in the buffer,
            as the proximal policy of the update that follows (needed when other policies acted in the rollout)
        """
        out = []
        proximal = self.rollout_buffer.proximal_log_probs.reshape(-1)
        with th.no_grad():
            for batch in self.rollout_buffer.get_sequences(None, shuffle=False):
                dist = self.policy.actor_distribution_sequences(
                    batch.observations, batch.rnn_states.pi, batch.sequence_mask
                )
                out.append(self._dist_tensor(dist))
                if store_proximal:
                    log_prob = dist.log_prob(self._policy_actions(batch))
                    proximal[batch.flat_index.cpu().numpy()] = log_prob.cpu().numpy()
        return out

    @staticmethod
    def _dist_tensor(dist: Any) -> th.Tensor:
        inner = dist.distribution
        if isinstance(inner, th.distributions.Normal):
            return th.stack([inner.loc, inner.scale])
        return inner.logits

    @staticmethod
    def _kl_to(dist: Any, ref: th.Tensor) -> th.Tensor:
        """Exact KL(dist || ref) per step (summed over action dimensions for a diagonal Gaussian)."""
        inner = dist.distribution
        if isinstance(inner, th.distributions.Normal):
            ref_dist = th.distributions.Normal(ref[0], ref[1])
            return th.distributions.kl_divergence(inner, ref_dist).sum(dim=-1)
        return th.distributions.kl_divergence(inner, th.distributions.Categorical(logits=ref))

    def learn(
        self: SelfRiskAware,
        total_timesteps: int,
        callback: MaybeCallback = None,
        log_interval: int = 1,
        tb_log_name: str = "RiskAware",
        reset_num_timesteps: bool = True,
        progress_bar: bool = False,
    ) -> SelfRiskAware:
        try:
            return super().learn(
                total_timesteps=total_timesteps,
                callback=callback,
                log_interval=log_interval,
                tb_log_name=tb_log_name,
                reset_num_timesteps=reset_num_timesteps,
                progress_bar=progress_bar,
            )
        except BaseException:
            # An env (training or gate) that raised, a dead worker, Ctrl-C: the model keeps its committed policy
            self._restore_committed_policy()
            raise

    def _restore_committed_policy(self) -> None:
        """Put the committed policy back after an error interrupted ``learn`` (CORE: its incumbent; here every
        completed update is committed, and an interrupted one restores itself in ``_guarded_update``)."""
