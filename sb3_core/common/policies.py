"""Recurrent actor-critic with a bootstrap ensemble critic, shared by CORE, PPO-CVaR and TRPO-U.

The actor (its feature extractor, history encoder, MLP and action head) and the critic (its own feature
extractor and encoder, the value head and the ensemble heads) have disjoint parameters and separate optimisers.
The gate of CORE commits or rolls back the actor alone; the critic keeps learning whatever the decision.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from copy import deepcopy
from typing import Any, ClassVar

import numpy as np
import torch as th
from gymnasium import spaces
from sb3_contrib.common.recurrent.type_aliases import RNNStates
from stable_baselines3.common.distributions import (
    CategoricalDistribution,
    DiagGaussianDistribution,
    Distribution,
    StateDependentNoiseDistribution,
)
from stable_baselines3.common.policies import ActorCriticPolicy, BasePolicy
from stable_baselines3.common.torch_layers import (
    BaseFeaturesExtractor,
    CombinedExtractor,
    FlattenExtractor,
    MlpExtractor,
    NatureCNN,
)
from stable_baselines3.common.type_aliases import Schedule
from torch import nn

from sb3_core.common.ensemble import EnsembleQ
from sb3_core.common.recurrent import RNN_TYPES, RecurrentEncoder, RNNState, check_rnn_kwargs


class RecurrentEnsemblePolicy(ActorCriticPolicy):
    """Actor-critic policy with optional recurrent history encoders and an ensemble of Q heads.

    Keyword arguments mirror sb3-contrib's ``RecurrentActorCriticPolicy``; ``lstm_hidden_size``, ``n_lstm_layers``
    and ``lstm_kwargs`` are accepted as aliases of ``rnn_hidden_size``, ``n_rnn_layers`` and ``rnn_kwargs``.
    The exported policy names (``MlpLstmPolicy``, ``MlpGruPolicy``, ``MlpPolicy``, ``CnnLstmPolicy``, ...) are this
    class and its subclasses below, which differ only in their defaults (:attr:`PresetEnsemblePolicy.preset`).

    :param observation_space: observation space
    :param action_space: action space (Box or Discrete)
    :param lr_schedule: learning rate schedule
    :param net_arch: MLP heads after the encoders (``dict(pi=[...], vf=[...])`` or a list for both)
    :param activation_fn: activation of the MLP heads
    :param ortho_init: orthogonal initialisation of the MLP heads
    :param use_sde: generalized state-dependent exploration (gSDE, Box actions) instead of independent Gaussian
        noise per step, as in SB3 and sb3-contrib
    :param log_std_init: initial log standard deviation (Box actions)
    :param features_extractor_class: features extractor (one for the actor, one for the critic);
        ``FlattenExtractor`` by default, SB3's ``NatureCNN`` for the ``Cnn*`` policies
    :param features_extractor_kwargs: keyword arguments of the features extractor
    :param share_features_extractor: must stay False when the extractor has parameters, so that actor and
        critic parameters are disjoint
    :param normalize_images: divide image observations by 255
    :param optimizer_class: optimiser of both the actor and the critic
    :param optimizer_kwargs: keyword arguments of the optimiser (excluding the learning rate)
    :param rnn_type: ``"lstm"``, ``"gru"`` or ``None`` (feed-forward: the no-history ablation)
    :param rnn_hidden_size: hidden units per recurrent layer
    :param n_rnn_layers: number of recurrent layers
    :param n_ensemble: number of bootstrap Q heads M
    :param ensemble_net_arch: hidden layers of each Q head
    :param lstm_hidden_size: sb3-contrib's name of ``rnn_hidden_size``
    :param n_lstm_layers: sb3-contrib's name of ``n_rnn_layers``
    :param shared_lstm: sb3-contrib's critic reading the actor's LSTM; only False is supported: the critic would
        then depend on actor parameters, while sb3_core keeps them disjoint (CORE's gate rolls the actor back
        alone, and the ensemble's uncertainty must not move with the actor)
    :param enable_critic_lstm: the critic has its own recurrent encoder (default). False, as in sb3-contrib: the
        critic is feed-forward, a linear map of its features to ``rnn_hidden_size`` units (no effect without
        a recurrent encoder, ``rnn_type=None``)
    :param rnn_kwargs: extra keyword arguments of ``nn.LSTM`` / ``nn.GRU``, for both encoders: ``dropout``
        (between stacked layers) and ``bias``
    :param lstm_kwargs: sb3-contrib's name of ``rnn_kwargs``
    """

    def __init__(
        self,
        observation_space: spaces.Space,
        action_space: spaces.Space,
        lr_schedule: Schedule,
        net_arch: list[int] | dict[str, list[int]] | None = None,
        activation_fn: type[nn.Module] = nn.Tanh,
        ortho_init: bool = True,
        use_sde: bool = False,
        log_std_init: float = 0.0,
        full_std: bool = True,
        use_expln: bool = False,
        squash_output: bool = False,
        features_extractor_class: type[BaseFeaturesExtractor] = FlattenExtractor,
        features_extractor_kwargs: dict[str, Any] | None = None,
        share_features_extractor: bool = False,
        normalize_images: bool = True,
        optimizer_class: type[th.optim.Optimizer] = th.optim.Adam,
        optimizer_kwargs: dict[str, Any] | None = None,
        rnn_type: str | None = "lstm",
        rnn_hidden_size: int | None = None,
        n_rnn_layers: int | None = None,
        n_ensemble: int = 5,
        ensemble_net_arch: list[int] | None = None,
        lstm_hidden_size: int | None = None,
        n_lstm_layers: int | None = None,
        shared_lstm: bool = False,
        enable_critic_lstm: bool = True,
        rnn_kwargs: dict[str, Any] | None = None,
        lstm_kwargs: dict[str, Any] | None = None,
    ) -> None:
        if use_sde and not isinstance(action_space, spaces.Box):
            raise ValueError("use_sde (gSDE) needs a Box action space")
        if squash_output:
            raise ValueError("squash_output is not supported by sb3_core policies")
        if not isinstance(action_space, (spaces.Box, spaces.Discrete)):
            raise ValueError(f"action space must be Box or Discrete, got {type(action_space).__name__}")
        if rnn_type is not None and rnn_type not in RNN_TYPES:
            raise ValueError(f"rnn_type must be one of {RNN_TYPES} or None, got {rnn_type!r}")
        if rnn_hidden_size is not None and lstm_hidden_size is not None:
            raise ValueError("pass either rnn_hidden_size or its alias lstm_hidden_size, not both")
        if n_rnn_layers is not None and n_lstm_layers is not None:
            raise ValueError("pass either n_rnn_layers or its alias n_lstm_layers, not both")
        if rnn_kwargs is not None and lstm_kwargs is not None:
            raise ValueError("pass either rnn_kwargs or its alias lstm_kwargs, not both")
        if shared_lstm:
            raise ValueError(
                "shared_lstm=True is not supported: the critic would read the actor's recurrent encoder, and "
                "sb3_core keeps actor and critic parameters disjoint (CORE's gate rolls back the actor alone; the "
                "ensemble's uncertainty must not move with the actor). Keep the separate encoders (the default) "
                "or pass enable_critic_lstm=False for a feed-forward critic"
            )
        self.rnn_type = rnn_type
        self.rnn_hidden_size = int(rnn_hidden_size or lstm_hidden_size or 128)
        self.n_rnn_layers = int(n_rnn_layers or n_lstm_layers or 1)
        self.enable_critic_lstm = enable_critic_lstm
        self.rnn_kwargs = dict(rnn_kwargs if rnn_kwargs is not None else lstm_kwargs or {})
        # Before any module is built: a bad keyword fails here, not half-way through the construction
        check_rnn_kwargs(self.rnn_kwargs)
        self.n_ensemble = n_ensemble
        self.ensemble_net_arch = list(ensemble_net_arch) if ensemble_net_arch is not None else [64, 64]
        # The MLP heads see the encoder output; set before ActorCriticPolicy builds them
        self._latent_input_dim: int | None = None
        super().__init__(
            observation_space,
            action_space,
            lr_schedule,
            net_arch=net_arch,
            activation_fn=activation_fn,
            ortho_init=ortho_init,
            use_sde=use_sde,
            log_std_init=log_std_init,
            full_std=full_std,
            use_expln=use_expln,
            squash_output=False,
            features_extractor_class=features_extractor_class,
            features_extractor_kwargs=features_extractor_kwargs,
            share_features_extractor=share_features_extractor,
            normalize_images=normalize_images,
            optimizer_class=optimizer_class,
            optimizer_kwargs=optimizer_kwargs,
        )
        if share_features_extractor and any(True for _ in self.features_extractor.parameters()):
            raise ValueError(
                "share_features_extractor=True with a trainable extractor would couple actor and critic; "
                "sb3_core keeps them disjoint so that a rollback restores the actor alone"
            )
        self.actor_encoder: RecurrentEncoder | None = None
        self.critic_encoder: RecurrentEncoder | None = None
        # sb3-contrib's critic without an LSTM (enable_critic_lstm=False): features -> rnn_hidden_size units
        self.critic_projection: nn.Linear | None = None
        if rnn_type is not None:
            self.actor_encoder = self._make_encoder(rnn_type)
            if enable_critic_lstm:
                self.critic_encoder = self._make_encoder(rnn_type)
            else:
                self.critic_projection = nn.Linear(self.features_dim, self.rnn_hidden_size)
        self.ensemble = EnsembleQ(self.latent_dim + self.action_input_dim, n_ensemble, self.ensemble_net_arch)
        # Disjoint parameter groups, each with its own optimiser
        kwargs = fused_adam_kwargs(self.optimizer_class, self.optimizer_kwargs)
        self.optimizer = self.optimizer_class(self.actor_parameters(), lr=lr_schedule(1), **kwargs)  # type: ignore[call-arg]
        self.critic_optimizer = self.optimizer_class(self.critic_parameters(), lr=lr_schedule(1), **kwargs)  # type: ignore[call-arg]

    # ------------------------------------------------------------------ construction
    def _make_encoder(self, rnn_type: str) -> RecurrentEncoder:
        return RecurrentEncoder(self.features_dim, self.rnn_hidden_size, self.n_rnn_layers, rnn_type, self.rnn_kwargs)

    @property
    def latent_dim(self) -> int:
        """Dimension of the encoder output (the history latent h_t)."""
        return self.features_dim if self.rnn_type is None else self.rnn_hidden_size

    @property
    def action_input_dim(self) -> int:
        if isinstance(self.action_space, spaces.Discrete):
            return int(self.action_space.n)
        return int(np.prod(self.action_space.shape or ()))

    @property
    def is_recurrent(self) -> bool:
        return self.rnn_type is not None

    def _build_mlp_extractor(self) -> None:
        latent = self.features_dim if self.rnn_type is None else self.rnn_hidden_size
        self.mlp_extractor = MlpExtractor(
            latent, net_arch=self.net_arch, activation_fn=self.activation_fn, device=self.device
        )

    def _get_constructor_parameters(self) -> dict[str, Any]:
        data = super()._get_constructor_parameters()
        data.update(
            rnn_type=self.rnn_type,
            rnn_hidden_size=self.rnn_hidden_size,
            n_rnn_layers=self.n_rnn_layers,
            n_ensemble=self.n_ensemble,
            ensemble_net_arch=self.ensemble_net_arch,
            share_features_extractor=self.share_features_extractor,
            enable_critic_lstm=self.enable_critic_lstm,
            rnn_kwargs=self.rnn_kwargs,
        )
        data.pop("squash_output", None)
        return data

    def actor_modules(self) -> list[nn.Module]:
        modules: list[nn.Module] = [self.pi_features_extractor, self.mlp_extractor.policy_net, self.action_net]
        if self.actor_encoder is not None:
            modules.append(self.actor_encoder)
        return modules

    def actor_parameters(self) -> list[nn.Parameter]:
        """The parameters the gate commits or rolls back (theta)."""
        params = [p for m in self.actor_modules() for p in m.parameters()]
        if isinstance(self.action_dist, (DiagGaussianDistribution, StateDependentNoiseDistribution)):
            params.append(self.log_std)
        return params

    def value_parameters(self) -> list[nn.Parameter]:
        """The value function's parameters: its extractor, encoder, MLP and head."""
        modules: list[nn.Module] = [self.mlp_extractor.value_net, self.value_net]
        if not self.share_features_extractor:
            modules.append(self.vf_features_extractor)
        if self.critic_encoder is not None:
            modules.append(self.critic_encoder)
        if self.critic_projection is not None:
            modules.append(self.critic_projection)
        return [p for m in modules for p in m.parameters()]

    def critic_parameters(self) -> list[nn.Parameter]:
        """Value function and ensemble parameters (phi): trained every iteration, never gated."""
        return [*self.value_parameters(), *self.ensemble.parameters()]

    def initial_state(self, batch_size: int) -> RNNStates:
        """Zero recurrent states for ``batch_size`` environments (empty tuples for a feed-forward policy).

        A feed-forward critic (``enable_critic_lstm=False``) beside a recurrent actor carries a zero state of the
        actor's shape that it never changes: the rollout buffer stores both states in one layout.
        """
        if self.actor_encoder is None:
            return RNNStates((), ())
        pi_state = self.actor_encoder.initial_state(batch_size, self.device)
        if self.critic_encoder is None:
            return RNNStates(pi_state, tuple(th.zeros_like(s) for s in pi_state))
        return RNNStates(pi_state, self.critic_encoder.initial_state(batch_size, self.device))

    # ------------------------------------------------------------------ helpers
    def _features(self, obs: th.Tensor | dict[str, th.Tensor], which: str) -> th.Tensor:
        extractor = self.pi_features_extractor if which == "pi" else self.vf_features_extractor
        # BasePolicy's version: one extractor at a time, whether shared or not
        return BasePolicy.extract_features(self, obs, extractor)  # type: ignore[arg-type]

    def encode_actions(self, actions: th.Tensor) -> th.Tensor:
        """Actions as ensemble inputs: one-hot for Discrete, flattened for Box."""
        if isinstance(self.action_space, spaces.Discrete):
            return nn.functional.one_hot(actions.long().flatten(), int(self.action_space.n)).float()
        return actions.reshape(actions.shape[0], -1).float()

    def ensemble_q(self, critic_latent: th.Tensor, actions: th.Tensor) -> th.Tensor:
        """Standardised Q^(m)(h_t, a_t) for every head: (M, N). The latent is detached: the heads do not
        shape the value function's encoder."""
        return self.ensemble(th.cat([critic_latent.detach(), self.encode_actions(actions)], dim=1))

    # ------------------------------------------------------------------ one step (rollouts, gate, predict)
    def actor_step(
        self, obs: th.Tensor | dict[str, th.Tensor], state: RNNState, episode_starts: th.Tensor
    ) -> tuple[Distribution, RNNState]:
        latent = self._features(obs, "pi")
        if self.actor_encoder is not None:
            latent, state = self.actor_encoder.step(latent, state, episode_starts)
        return self._get_action_dist_from_latent(self.mlp_extractor.forward_actor(latent)), state

    def _get_action_dist_from_latent(self, latent_pi: th.Tensor) -> Distribution:
        """SB3's action distribution without torch's argument checks (see :func:`unchecked_distributions`)."""
        with unchecked_distributions():
            distribution = super()._get_action_dist_from_latent(latent_pi)
        # What validate_args=False at construction sets: log_prob reads it per instance
        torch_distribution = distribution.distribution
        if isinstance(torch_distribution, th.distributions.Distribution):
            torch_distribution._validate_args = False
        return distribution

    def actor_actions_step(
        self,
        obs: th.Tensor | dict[str, th.Tensor],
        state: RNNState,
        episode_starts: th.Tensor,
        deterministic: bool,
        noise: th.Tensor | None = None,
    ) -> tuple[th.Tensor, RNNState]:
        """Actions straight from the action head, without building a torch Distribution (the gate's hot path).

        Deterministic: the mean (Box) or the arg-max (Discrete), as ``get_actions(deterministic=True)``.
        Otherwise the draw uses the given noise (common random numbers), see :func:`gaussian_with_noise` and
        :func:`categorical_with_noise`.
        """
        latent = self._features(obs, "pi")
        if self.actor_encoder is not None:
            latent, state = self.actor_encoder.step(latent, state, episode_starts)
        latent_pi = self.mlp_extractor.forward_actor(latent)
        if self.use_sde and not deterministic and noise is not None:
            # gSDE's per-step scale depends on the latent: take it from the distribution
            normal = self._get_action_dist_from_latent(latent_pi).distribution
            assert isinstance(normal, th.distributions.Normal)
            return gaussian_with_noise(normal.loc, normal.scale, noise), state
        head = self.action_net(latent_pi)
        if isinstance(self.action_space, spaces.Discrete):
            actions = th.argmax(head, dim=-1) if deterministic or noise is None else categorical_with_noise(head, noise)
        elif deterministic or noise is None:
            actions = head
        else:
            actions = gaussian_with_noise(head, th.exp(self.log_std), noise)
        return actions, state

    def critic_step(
        self, obs: th.Tensor | dict[str, th.Tensor], state: RNNState, episode_starts: th.Tensor
    ) -> tuple[th.Tensor, RNNState]:
        """:return: the critic's history latent and its new state"""
        latent = self._features(obs, "vf")
        if self.critic_encoder is not None:
            latent, state = self.critic_encoder.step(latent, state, episode_starts)
        elif self.critic_projection is not None:
            latent = self.critic_projection(latent)
        return latent, state

    def value_from_latent(self, critic_latent: th.Tensor) -> th.Tensor:
        return self.value_net(self.mlp_extractor.forward_critic(critic_latent))

    def forward(  # type: ignore[override]
        self,
        obs: th.Tensor,
        rnn_states: RNNStates,
        episode_starts: th.Tensor,
        deterministic: bool = False,
    ) -> tuple[th.Tensor, th.Tensor, th.Tensor, RNNStates]:
        """One rollout step: actions, values, log-probabilities and the new states."""
        distribution, pi_state = self.actor_step(obs, rnn_states.pi, episode_starts)
        critic_latent, vf_state = self.critic_step(obs, rnn_states.vf, episode_starts)
        actions = distribution.get_actions(deterministic=deterministic)
        log_prob = distribution.log_prob(actions)
        values = self.value_from_latent(critic_latent)
        actions = actions.reshape((-1, *self.action_space.shape))  # type: ignore[misc]
        return actions, values, log_prob, RNNStates(pi_state, vf_state)

    def predict_values(  # type: ignore[override]
        self, obs: th.Tensor, state: RNNState = (), episode_starts: th.Tensor | None = None
    ) -> th.Tensor:
        if episode_starts is None:
            episode_starts = th.zeros(self._batch_size(obs), device=self.device)
        latent, _ = self.critic_step(obs, state, episode_starts)
        return self.value_from_latent(latent)

    def _batch_size(self, obs: th.Tensor | dict[str, th.Tensor]) -> int:
        if isinstance(obs, dict):
            return int(next(iter(obs.values())).shape[0])
        return int(obs.shape[0])

    # ------------------------------------------------------------------ sequences (training)
    def _encode_sequences(
        self, features: th.Tensor, encoder: RecurrentEncoder | None, state: RNNState, sequence_mask: th.Tensor
    ) -> th.Tensor:
        if encoder is None:
            return features
        return encoder.forward_sequences(features, state, sequence_mask)

    def actor_distribution_sequences(
        self, obs: th.Tensor | dict[str, th.Tensor], state: RNNState, sequence_mask: th.Tensor
    ) -> Distribution:
        """The action distribution at every real step of a batch of sequences (see ``ChunkSamples``)."""
        latent = self._encode_sequences(self._features(obs, "pi"), self.actor_encoder, state, sequence_mask)
        return self._get_action_dist_from_latent(self.mlp_extractor.forward_actor(latent))

    def critic_latent_sequences(
        self, obs: th.Tensor | dict[str, th.Tensor], state: RNNState, sequence_mask: th.Tensor
    ) -> th.Tensor:
        features = self._features(obs, "vf")
        if self.critic_projection is not None:
            return self.critic_projection(features)
        return self._encode_sequences(features, self.critic_encoder, state, sequence_mask)

    # ------------------------------------------------------------------ SB3 prediction API
    def _predict(  # type: ignore[override]
        self,
        observation: th.Tensor,
        state: RNNState = (),
        episode_starts: th.Tensor | None = None,
        deterministic: bool = False,
    ) -> tuple[th.Tensor, RNNState]:
        if episode_starts is None:
            episode_starts = th.zeros(self._batch_size(observation), device=self.device)
        distribution, state = self.actor_step(observation, state, episode_starts)
        return distribution.get_actions(deterministic=deterministic), state

    def predict(  # type: ignore[override]
        self,
        observation: np.ndarray | dict[str, np.ndarray],
        state: tuple[np.ndarray, ...] | None = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = False,
    ) -> tuple[np.ndarray, tuple[np.ndarray, ...] | None]:
        """Same contract as ``RecurrentPPO``'s policy: pass back the returned state with ``episode_start``.

        A feed-forward policy returns ``None`` as its state.
        """
        self.set_training_mode(False)
        obs_tensor, vectorized_env = self.obs_to_tensor(observation)
        n_envs = self._batch_size(obs_tensor)
        if self.actor_encoder is None:
            state_t: RNNState = ()
        elif state is None:
            state_t = self.actor_encoder.initial_state(n_envs, self.device)
        else:
            state_t = tuple(th.as_tensor(np.asarray(s), dtype=th.float32, device=self.device) for s in state)
        if episode_start is None:
            episode_start = np.zeros(n_envs, dtype=bool)
        with th.no_grad():
            starts = th.as_tensor(np.asarray(episode_start), dtype=th.float32, device=self.device).reshape(n_envs)
            actions_t, new_state = self._predict(obs_tensor, state_t, starts, deterministic=deterministic)  # type: ignore[arg-type]
        actions = actions_t.cpu().numpy().reshape((-1, *(self.action_space.shape or ())))
        if isinstance(self.action_space, spaces.Box):
            actions = np.clip(actions, self.action_space.low, self.action_space.high)
        if not vectorized_env:
            actions = actions.squeeze(axis=0)
        out_state = None if self.actor_encoder is None else tuple(s.cpu().numpy() for s in new_state)
        return actions, out_state


@contextmanager
def unchecked_distributions() -> Iterator[None]:
    """Build torch distributions without their argument checks (``validate_args``), restoring the default after.

    The checks test the parameters at construction (and, unless the instance turns them off, every sample passed
    to ``log_prob``): in a rollout step they cost more than the action head itself, and they compute nothing the
    update reads (the same values come out).
    A non-finite mean then reaches the update's finite-loss guard as a NaN loss, which rolls the update back,
    instead of a ValueError that ends training.
    """
    previous = th.distributions.Distribution._validate_args
    th.distributions.Distribution.set_default_validate_args(False)
    try:
        yield
    finally:
        th.distributions.Distribution.set_default_validate_args(previous)


def fused_adam_kwargs(optimizer_class: type[th.optim.Optimizer], optimizer_kwargs: dict[str, Any]) -> dict[str, Any]:
    """The optimiser's keyword arguments, with ``fused=True`` for Adam and AdamW unless the user chose an
    implementation (``fused``, ``foreach``, ``capturable`` or ``differentiable``).

    The fused kernel updates all parameters in one call: on one CPU thread an Adam step over the actor's dozen
    tensors costs about a quarter of the default per-tensor loop. It computes the same update; the results agree
    to rounding (``tests/test_speed_paths.py``).
    """
    kwargs = dict(optimizer_kwargs)
    chosen = {"fused", "foreach", "capturable", "differentiable"} & kwargs.keys()
    if optimizer_class in (th.optim.Adam, th.optim.AdamW) and not chosen:
        kwargs["fused"] = True
    return kwargs


def gaussian_with_noise(mean: th.Tensor, std: th.Tensor, noise: th.Tensor) -> th.Tensor:
    """A diagonal-Gaussian draw with given standard-normal noise: ``mean + std * noise``."""
    return mean + std * noise


def categorical_with_noise(logits: th.Tensor, noise: th.Tensor) -> th.Tensor:
    """A categorical draw by Gumbel-max with given uniform noise u in (0, 1): ``argmax(logits - log(-log u))``."""
    gumbel = -th.log(-th.log(noise.clamp(1e-12, 1.0 - 1e-7)))
    return th.argmax(logits + gumbel, dim=-1)


def sample_with_noise(distribution: Distribution, noise: th.Tensor) -> th.Tensor:
    """Draw actions from ``distribution`` with externally supplied noise (common random numbers).

    Diagonal Gaussian (and gSDE's Gaussian): standard-normal noise of the action shape. Categorical: uniform noise
    of shape (batch, n).
    """
    if isinstance(distribution, (DiagGaussianDistribution, StateDependentNoiseDistribution)):
        # gSDE: its Gaussian's per-step scale, with independent noise per step instead of the exploration matrix
        normal = distribution.distribution
        return gaussian_with_noise(normal.loc, normal.scale, noise)
    if isinstance(distribution, CategoricalDistribution):
        return categorical_with_noise(distribution.distribution.logits, noise)
    raise ValueError(f"common-random-number sampling is not supported for {type(distribution).__name__}")


def gsde_with_noise(distribution: StateDependentNoiseDistribution, log_std: th.Tensor, noise: th.Tensor) -> th.Tensor:
    """A gSDE draw with given exploration noise: ``mean + latent_sde (std * Z)``, one matrix ``Z`` per row.

    SB3's gSDE draws one exploration matrix ``std * Z`` per env every ``sde_sample_freq`` steps; passing the same
    standard-normal ``Z`` (batch, latent_sde_dim, action_dim) to two policies gives them common random numbers.

    :param distribution: the distribution of this step (after ``proba_distribution``, which holds the latent)
    :param log_std: the policy's ``log_std`` (the scale of the exploration matrices)
    :param noise: standard-normal ``Z``
    """
    std = distribution.get_std(log_std)
    latent = distribution._latent_sde  # set by proba_distribution for this step's batch
    assert latent is not None
    return distribution.distribution.mean + th.bmm(latent.unsqueeze(1), std * noise).squeeze(1)


#: The paper's history encoder (``MlpGruPolicy``): a 2-layer GRU of 128 units, MLP heads of 2 x 256
GRU_ENCODER: dict[str, Any] = {"rnn_type": "gru", "rnn_hidden_size": 128, "n_rnn_layers": 2, "net_arch": [256, 256]}
#: No recurrent encoder (``MlpPolicy``): the no-history ablation
NO_HISTORY: dict[str, Any] = {"rnn_type": None}
# sb3-contrib's names of the preset arguments: a preset does not override what was passed under them
_ARGUMENT_ALIASES = {"rnn_hidden_size": "lstm_hidden_size", "n_rnn_layers": "n_lstm_layers"}


class PresetEnsemblePolicy(RecurrentEnsemblePolicy):
    """A :class:`RecurrentEnsemblePolicy` with other defaults (``preset``): the class behind an exported policy
    name, so that passing the class builds what the name builds. Arguments passed explicitly take precedence."""

    #: Constructor defaults of this policy (keyword -> value)
    preset: ClassVar[dict[str, Any]] = {}

    def __init__(
        self, observation_space: spaces.Space, action_space: spaces.Space, lr_schedule: Schedule, **kwargs: Any
    ) -> None:
        for name, value in self.preset.items():
            if name not in kwargs and kwargs.get(_ARGUMENT_ALIASES.get(name, ""), None) is None:
                kwargs[name] = deepcopy(value)
        super().__init__(observation_space, action_space, lr_schedule, **kwargs)


class GruEnsemblePolicy(PresetEnsemblePolicy):
    """``MlpGruPolicy``: the paper's GRU history encoder (:data:`GRU_ENCODER`)."""

    preset = GRU_ENCODER


class FeedForwardEnsemblePolicy(PresetEnsemblePolicy):
    """``MlpPolicy``: no recurrent encoder, the no-history ablation."""

    preset = NO_HISTORY


class CnnRecurrentEnsemblePolicy(PresetEnsemblePolicy):
    """``CnnLstmPolicy``: image observations through SB3's ``NatureCNN``, then an LSTM."""

    preset = {"features_extractor_class": NatureCNN}


class CnnGruEnsemblePolicy(PresetEnsemblePolicy):
    """``CnnGruPolicy``: ``NatureCNN``, then the paper's GRU encoder."""

    preset = {"features_extractor_class": NatureCNN, **GRU_ENCODER}


class CnnFeedForwardEnsemblePolicy(PresetEnsemblePolicy):
    """``CnnPolicy``: ``NatureCNN`` without a recurrent encoder."""

    preset = {"features_extractor_class": NatureCNN, **NO_HISTORY}


class MultiInputRecurrentEnsemblePolicy(PresetEnsemblePolicy):
    """``MultiInputLstmPolicy``: Dict observations through SB3's ``CombinedExtractor``, then an LSTM."""

    preset = {"features_extractor_class": CombinedExtractor}


class MultiInputGruEnsemblePolicy(PresetEnsemblePolicy):
    """``MultiInputGruPolicy``: ``CombinedExtractor``, then the paper's GRU encoder."""

    preset = {"features_extractor_class": CombinedExtractor, **GRU_ENCODER}


class MultiInputFeedForwardEnsemblePolicy(PresetEnsemblePolicy):
    """``MultiInputPolicy``: ``CombinedExtractor`` without a recurrent encoder."""

    preset = {"features_extractor_class": CombinedExtractor, **NO_HISTORY}


#: The exported policy names and their classes (``policy_aliases`` of the algorithms)
POLICY_ALIASES: dict[str, type[RecurrentEnsemblePolicy]] = {
    "MlpLstmPolicy": RecurrentEnsemblePolicy,
    "MlpGruPolicy": GruEnsemblePolicy,
    "MlpPolicy": FeedForwardEnsemblePolicy,
    "CnnLstmPolicy": CnnRecurrentEnsemblePolicy,
    "CnnGruPolicy": CnnGruEnsemblePolicy,
    "CnnPolicy": CnnFeedForwardEnsemblePolicy,
    "MultiInputLstmPolicy": MultiInputRecurrentEnsemblePolicy,
    "MultiInputGruPolicy": MultiInputGruEnsemblePolicy,
    "MultiInputPolicy": MultiInputFeedForwardEnsemblePolicy,
}
