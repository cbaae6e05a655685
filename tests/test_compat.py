"""Moving from sb3-contrib's RecurrentPPO: the policy names, the policy kwargs and the spaces it supports work for
CORE, PPO-CVaR and TRPO-U alike. Tiny networks, a few hundred env steps, fixed seeds."""

from __future__ import annotations

import pathlib
from collections.abc import Callable
from types import ModuleType
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from gymnasium import spaces
from sb3_contrib.common.recurrent.policies import RecurrentActorCriticPolicy
from stable_baselines3.common.distributions import StateDependentNoiseDistribution
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.torch_layers import CombinedExtractor, FlattenExtractor, NatureCNN
from stable_baselines3.common.vec_env import VecTransposeImage, is_vecenv_wrapped
from torch import nn

import sb3_core.core
import sb3_core.ppo_cvar
import sb3_core.trpo_u
from sb3_core import CORE, TRPOU, PPOCVaR
from sb3_core.common.base import RiskAwareOnPolicyAlgorithm
from sb3_core.common.policies import RecurrentEnsemblePolicy
from sb3_core.common.recurrent import RecurrentEncoder

ALGOS = [CORE, PPOCVaR, TRPOU]
PACKAGES: dict[type[RiskAwareOnPolicyAlgorithm], ModuleType] = {
    CORE: sb3_core.core,
    PPOCVaR: sb3_core.ppo_cvar,
    TRPOU: sb3_core.trpo_u,
}


class ImageEnv(gym.Env):
    """Random 36 x 36 RGB frames (channel-last, as most image envs); reward for matching the red channel's mean."""

    observation_space = spaces.Box(0, 255, (36, 36, 3), np.uint8)
    action_space = spaces.Discrete(2)

    def reset(self, *, seed: int | None = None, options: dict | None = None) -> tuple[np.ndarray, dict]:
        super().reset(seed=seed)
        self._t = 0
        self._frame = self.np_random.integers(0, 256, (36, 36, 3), dtype=np.uint8)
        return self._frame, {}

    def step(self, action: int) -> tuple[np.ndarray, float, bool, bool, dict]:
        reward = float(int(action) == int(self._frame[..., 0].mean() > 127))
        self._t += 1
        self._frame = self.np_random.integers(0, 256, (36, 36, 3), dtype=np.uint8)
        return self._frame, reward, False, self._t >= 16, {}


class DictObservation(gym.ObservationWrapper):
    """CartPole's observation split into a Dict: cart position and velocity, pole angle and angular velocity."""

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        box = env.observation_space
        assert isinstance(box, spaces.Box)
        self.observation_space = spaces.Dict(
            {
                "pos": spaces.Box(box.low[:2], box.high[:2], dtype=np.float32),
                "ang": spaces.Box(box.low[2:], box.high[2:], dtype=np.float32),
            }
        )

    def observation(self, observation: np.ndarray) -> dict[str, np.ndarray]:
        return {"pos": observation[:2], "ang": observation[2:]}


class MatrixActionEnv(gym.Env):
    """Actions of shape (2, 2), reward -||a - target||^2; not registered (no id)."""

    observation_space = spaces.Box(-1.0, 1.0, (3,), np.float32)
    action_space = spaces.Box(-1.0, 1.0, (2, 2), np.float32)

    def reset(self, *, seed: int | None = None, options: dict | None = None) -> tuple[np.ndarray, dict]:
        super().reset(seed=seed)
        self._t = 0
        return self.np_random.uniform(-1, 1, 3).astype(np.float32), {}

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict]:
        self._t += 1
        reward = -float(np.sum((np.asarray(action) - 0.5) ** 2))
        return self.np_random.uniform(-1, 1, 3).astype(np.float32), reward, False, self._t >= 16, {}


def dict_cartpole() -> gym.Env:
    return DictObservation(gym.make("CartPole-v1"))


def tiny(algo: type[RiskAwareOnPolicyAlgorithm], **policy_kwargs: Any) -> dict[str, Any]:
    """Rollouts of 32 steps, networks of 8 units (CORE keeps its default paired gate)."""
    sizes: dict[str, Any] = dict(net_arch=[8], ensemble_net_arch=[8], n_ensemble=2)
    if "lstm_hidden_size" not in policy_kwargs:
        sizes["rnn_hidden_size"] = 8
    kwargs: dict[str, Any] = dict(n_steps=32, batch_size=32, seed=0, policy_kwargs={**sizes, **policy_kwargs})
    if algo is TRPOU:
        kwargs.update(n_critic_updates=2)
    else:
        kwargs.update(n_epochs=2)
    return kwargs


def deterministic_rollout(
    model: RiskAwareOnPolicyAlgorithm, make_env: Callable[[], gym.Env], n_steps: int = 12
) -> tuple[np.ndarray, tuple[np.ndarray, ...] | None]:
    """A single-env episode with ``predict``, as RecurrentPPO users write it: its actions and the final state."""
    env = make_env()
    obs, _ = env.reset(seed=1)
    state, start, actions = None, True, []
    for _ in range(n_steps):
        action, state = model.predict(obs, state=state, episode_start=np.array([start]), deterministic=True)
        assert env.action_space.contains(np.asarray(action, dtype=env.action_space.dtype))
        actions.append(np.asarray(action))
        obs, _, terminated, truncated, _ = env.step(action)
        start = terminated or truncated
        if start:
            obs, _ = env.reset()
    return np.stack(actions), state


def assert_same_predictions(
    model: RiskAwareOnPolicyAlgorithm, make_env: Callable[[], gym.Env], tmp_path: pathlib.Path
) -> RiskAwareOnPolicyAlgorithm:
    """Save, load, and check that the loaded model acts (and carries its state) exactly as the original."""
    model.save(tmp_path / "model")
    loaded = type(model).load(tmp_path / "model", device="cpu")
    (actions, state), (actions_loaded, state_loaded) = (
        deterministic_rollout(model, make_env),
        deterministic_rollout(loaded, make_env),
    )
    np.testing.assert_array_equal(actions, actions_loaded)
    if state is None:
        assert state_loaded is None
    else:
        assert state_loaded is not None
        for s, s_loaded in zip(state, state_loaded, strict=True):
            np.testing.assert_array_equal(s, s_loaded)
    return loaded


def architecture(policy: nn.Module) -> tuple[list[tuple[str, str]], list[tuple[str, tuple[int, ...]]]]:
    """Module tree below the policy (names and types) and parameter shapes."""
    modules = [(name, type(module).__name__) for name, module in policy.named_modules() if name]
    shapes = [(name, tuple(p.shape)) for name, p in policy.named_parameters()]
    return modules, shapes


def recurrent_layers(policy: nn.Module) -> list[nn.RNNBase]:
    return [m for m in policy.modules() if isinstance(m, nn.RNNBase)]


# ---------------------------------------------------------------------------------------------- policy names
# name -> (observation env, features extractor, recurrent layer and its number of layers, or None)
POLICY_NAMES: dict[str, tuple[Callable[[], gym.Env], type, tuple[type, int] | None]] = {
    "MlpLstmPolicy": (lambda: gym.make("CartPole-v1"), FlattenExtractor, (nn.LSTM, 1)),
    "MlpGruPolicy": (lambda: gym.make("CartPole-v1"), FlattenExtractor, (nn.GRU, 2)),
    "MlpPolicy": (lambda: gym.make("CartPole-v1"), FlattenExtractor, None),
    "CnnLstmPolicy": (ImageEnv, NatureCNN, (nn.LSTM, 1)),
    "CnnGruPolicy": (ImageEnv, NatureCNN, (nn.GRU, 2)),
    "CnnPolicy": (ImageEnv, NatureCNN, None),
    "MultiInputLstmPolicy": (dict_cartpole, CombinedExtractor, (nn.LSTM, 1)),
    "MultiInputGruPolicy": (dict_cartpole, CombinedExtractor, (nn.GRU, 2)),
    "MultiInputPolicy": (dict_cartpole, CombinedExtractor, None),
}


@pytest.mark.parametrize("name", list(POLICY_NAMES))
@pytest.mark.parametrize("algo", ALGOS)
def test_policy_class_builds_what_its_name_builds(algo: type[RiskAwareOnPolicyAlgorithm], name: str) -> None:
    make_env, extractor, recurrence = POLICY_NAMES[name]
    policy_class = getattr(PACKAGES[algo], name)
    assert algo.policy_aliases[name] is policy_class
    by_name = algo(name, make_env(), n_steps=32, batch_size=32, seed=0)
    by_class = algo(policy_class, make_env(), n_steps=32, batch_size=32, seed=0)
    assert type(by_name.policy) is type(by_class.policy) is policy_class
    assert architecture(by_name.policy) == architecture(by_class.policy)
    # ... and that network is the one the name stands for
    policy = by_class.policy
    assert type(policy.pi_features_extractor) is extractor and type(policy.vf_features_extractor) is extractor
    layers = recurrent_layers(policy)
    if recurrence is None:
        assert layers == [] and policy.actor_encoder is None and policy.critic_encoder is None
    else:
        rnn_class, n_layers = recurrence
        assert len(layers) == 2 and all(type(rnn) is rnn_class and rnn.num_layers == n_layers for rnn in layers)
    if "Gru" in name:
        assert policy.net_arch == [256, 256] and policy.rnn_hidden_size == 128


@pytest.mark.parametrize("algo", ALGOS)
@pytest.mark.parametrize("name", ["MlpGruPolicy", "MlpPolicy"])
def test_a_policy_class_passed_directly_trains_saves_and_loads(
    algo: type[RiskAwareOnPolicyAlgorithm], name: str, tmp_path: pathlib.Path
) -> None:
    policy_class = getattr(PACKAGES[algo], name)
    model = algo(policy_class, "CartPole-v1", **tiny(algo))
    model.learn(64)
    loaded = assert_same_predictions(model, lambda: gym.make("CartPole-v1"), tmp_path)
    assert type(loaded.policy) is policy_class


def test_policy_names_are_distinct_classes() -> None:
    classes = [getattr(sb3_core.core, name) for name in POLICY_NAMES]
    assert len(set(classes)) == len(POLICY_NAMES)
    assert all(issubclass(policy_class, RecurrentEnsemblePolicy) for policy_class in classes)


@pytest.mark.parametrize("algo", ALGOS)
def test_models_saved_with_the_shared_policy_class_still_load(
    algo: type[RiskAwareOnPolicyAlgorithm], tmp_path: pathlib.Path
) -> None:
    # Before the names were classes, a model saved from "MlpGruPolicy" held RecurrentEnsemblePolicy and the
    # alias settings in its policy_kwargs
    alias_settings = dict(rnn_type="gru", rnn_hidden_size=128, n_rnn_layers=2, net_arch=[256, 256])
    model = algo(
        RecurrentEnsemblePolicy, "CartPole-v1", n_steps=32, batch_size=32, seed=0, policy_kwargs=alias_settings
    )
    loaded = assert_same_predictions(model, lambda: gym.make("CartPole-v1"), tmp_path)
    assert type(loaded.policy) is RecurrentEnsemblePolicy
    gru = algo(sb3_core.core.MlpGruPolicy, "CartPole-v1", n_steps=32, batch_size=32, seed=0)
    assert architecture(loaded.policy) == architecture(gru.policy)


@pytest.mark.parametrize("algo", ALGOS)
def test_a_policy_class_from_elsewhere_is_refused(algo: type[RiskAwareOnPolicyAlgorithm]) -> None:
    with pytest.raises(ValueError, match="RecurrentEnsemblePolicy"):
        algo(RecurrentActorCriticPolicy, "CartPole-v1", n_steps=32, batch_size=32)


# ---------------------------------------------------------------------------------------------- image observations
@pytest.mark.parametrize("name", ["CnnLstmPolicy", "CnnGruPolicy", "CnnPolicy"])
@pytest.mark.parametrize("algo", ALGOS)
def test_cnn_policies_on_image_observations(
    algo: type[RiskAwareOnPolicyAlgorithm], name: str, tmp_path: pathlib.Path
) -> None:
    model = algo(name, ImageEnv(), **tiny(algo, features_extractor_kwargs=dict(features_dim=16)))
    # SB3's handling of channel-last images: transposed to channel-first, divided by 255 in the policy
    env = model.get_env()
    assert env is not None and is_vecenv_wrapped(env, VecTransposeImage)
    assert model.observation_space.shape == (3, 36, 36) and model.policy.normalize_images
    for extractor in (model.policy.pi_features_extractor, model.policy.vf_features_extractor):
        assert isinstance(extractor, NatureCNN) and extractor.features_dim == 16
    model.learn(96)
    # predict takes the env's own channel-last frames
    assert_same_predictions(model, ImageEnv, tmp_path)


# ---------------------------------------------------------------------------------------------- RecurrentPPO kwargs
SUPPORTED_POLICY_KWARGS = {
    "separate_lstms": dict(shared_lstm=False, enable_critic_lstm=True),
    "feed_forward_critic": dict(enable_critic_lstm=False),
    "lstm_names": dict(lstm_hidden_size=8, n_lstm_layers=2, lstm_kwargs=dict(dropout=0.2)),
    "no_bias": dict(lstm_kwargs=dict(bias=False)),
    "shared_parameterless_extractor": dict(share_features_extractor=True),
}


@pytest.mark.parametrize("case", list(SUPPORTED_POLICY_KWARGS))
@pytest.mark.parametrize("algo", ALGOS)
def test_recurrent_ppo_policy_kwargs(algo: type[RiskAwareOnPolicyAlgorithm], case: str, tmp_path: pathlib.Path) -> None:
    policy_kwargs = SUPPORTED_POLICY_KWARGS[case]
    model = algo("MlpLstmPolicy", make_vec_env("CartPole-v1", n_envs=2, seed=0), **tiny(algo, **policy_kwargs))
    policy = model.policy
    assert isinstance(policy.actor_encoder, RecurrentEncoder)
    if case == "feed_forward_critic":
        # sb3-contrib's critic without an LSTM: a linear map of its features
        assert policy.critic_encoder is None and len(recurrent_layers(policy)) == 1
        assert isinstance(policy.critic_projection, nn.Linear) and policy.critic_projection.out_features == 8
        critic_ids = {id(p) for p in policy.critic_parameters()}
        assert all(id(p) in critic_ids for p in policy.critic_projection.parameters())
    else:
        assert isinstance(policy.critic_encoder, RecurrentEncoder) and policy.critic_projection is None
    if case == "lstm_names":
        assert all(
            rnn.num_layers == 2 and rnn.hidden_size == 8 and rnn.dropout == 0.2 for rnn in recurrent_layers(policy)
        )
    if case == "no_bias":
        assert all(not rnn.bias for rnn in recurrent_layers(policy))
    if case == "shared_parameterless_extractor":
        assert policy.share_features_extractor
    # actor and critic stay disjoint whatever the options
    assert not {id(p) for p in policy.actor_parameters()} & {id(p) for p in policy.critic_parameters()}
    model.learn(128)
    assert_same_predictions(model, lambda: gym.make("CartPole-v1"), tmp_path)


UNSUPPORTED_POLICY_KWARGS = {
    "shared_lstm": ("MlpLstmPolicy", dict(shared_lstm=True, enable_critic_lstm=False), "shared_lstm"),
    "bidirectional": ("MlpLstmPolicy", dict(lstm_kwargs=dict(bidirectional=True)), "bidirectional"),
    "proj_size": ("MlpLstmPolicy", dict(lstm_kwargs=dict(proj_size=4)), "proj_size"),
    "hidden_size": ("MlpLstmPolicy", dict(lstm_kwargs=dict(hidden_size=4)), "lstm_hidden_size"),
    "unknown": ("MlpLstmPolicy", dict(lstm_kwargs=dict(nonlinearity="relu")), "nonlinearity"),
    "both_names": ("MlpGruPolicy", dict(lstm_kwargs=dict(dropout=0.1), rnn_kwargs=dict(dropout=0.1)), "lstm_kwargs"),
    "shared_cnn": ("CnnLstmPolicy", dict(share_features_extractor=True), "share_features_extractor"),
}


@pytest.mark.parametrize("case", list(UNSUPPORTED_POLICY_KWARGS))
@pytest.mark.parametrize("algo", ALGOS)
def test_unsupported_recurrent_ppo_policy_kwargs_raise(algo: type[RiskAwareOnPolicyAlgorithm], case: str) -> None:
    name, policy_kwargs, keyword = UNSUPPORTED_POLICY_KWARGS[case]
    env = ImageEnv() if name.startswith("Cnn") else gym.make("CartPole-v1")
    with pytest.raises(ValueError, match=keyword):
        algo(name, env, n_steps=32, batch_size=32, policy_kwargs=policy_kwargs)


def test_dropout_between_layers_only_in_training_mode() -> None:
    encoder = RecurrentEncoder(3, 5, n_layers=2, rnn_type="lstm", rnn_kwargs=dict(dropout=0.5))
    features, starts = th.randn(4, 3), th.zeros(4)
    state = encoder.initial_state(4)
    encoder.eval()
    out_eval, _ = encoder.step(features, state, starts)
    # one step of the fused cell functions is one step of nn.LSTM without dropout
    th.testing.assert_close(out_eval, encoder.forward_sequences(features, state, th.ones(4, 1, dtype=th.bool)))
    encoder.train()
    th.manual_seed(0)
    out_train, _ = encoder.step(features, state, starts)
    assert not th.allclose(out_train, out_eval)


# ---------------------------------------------------------------------------------------------- spaces and gSDE
@pytest.mark.parametrize("algo", ALGOS)
def test_gsde_on_pendulum(algo: type[RiskAwareOnPolicyAlgorithm], tmp_path: pathlib.Path) -> None:
    model = algo("MlpLstmPolicy", "Pendulum-v1", use_sde=True, sde_sample_freq=4, **tiny(algo))
    assert isinstance(model.policy.action_dist, StateDependentNoiseDistribution)
    model.learn(96)
    assert_same_predictions(model, lambda: gym.make("Pendulum-v1"), tmp_path)


@pytest.mark.parametrize("use_sde", [False, True], ids=["gaussian", "gsde"])
@pytest.mark.parametrize("algo", ALGOS)
def test_log_std_init_sets_the_initial_exploration(algo: type[RiskAwareOnPolicyAlgorithm], use_sde: bool) -> None:
    # RL-Zoo's tuned entries pass log_std_init (e.g. -2 for the pendulum): it must reach the action distribution
    model = algo("MlpLstmPolicy", "Pendulum-v1", use_sde=use_sde, **tiny(algo, log_std_init=-1.5))
    log_std = model.policy.log_std.detach()
    # gSDE: one log std per (latent unit, action), the exploration matrix's scale; else one per action
    assert log_std.shape == ((8, 1) if use_sde else (1,))
    assert th.equal(log_std, th.full_like(log_std, -1.5))
    if not use_sde:
        state = model.policy.initial_state(1).pi
        dist, _ = model.policy.actor_step(th.zeros(1, 3), state, th.ones(1))
        assert dist.distribution.stddev.item() == pytest.approx(np.exp(-1.5))


@pytest.mark.parametrize("algo", ALGOS)
def test_multi_input_lstm_policy_on_dict_observations(
    algo: type[RiskAwareOnPolicyAlgorithm], tmp_path: pathlib.Path
) -> None:
    env = make_vec_env("CartPole-v1", n_envs=2, seed=0, wrapper_class=DictObservation)
    model = algo("MultiInputLstmPolicy", env, **tiny(algo))
    if isinstance(model, CORE):
        assert model.gate and model.gate_mode == "paired"
    model.learn(128)
    # a batch of Dict observations from the vectorized env ...
    actions, state = model.predict(env.reset(), state=None, episode_start=np.ones(2, dtype=bool))
    assert actions.shape == (2,) and state is not None and state[0].shape == (1, 2, 8)
    # ... and a single one
    assert_same_predictions(model, dict_cartpole, tmp_path)


@pytest.mark.parametrize("algo", ALGOS)
def test_matrix_box_actions_on_an_unregistered_env(
    algo: type[RiskAwareOnPolicyAlgorithm], tmp_path: pathlib.Path
) -> None:
    env = MatrixActionEnv()
    assert env.spec is None
    model = algo("MlpLstmPolicy", env, **tiny(algo))
    if isinstance(model, CORE):
        assert model.gate and model.gate_mode == "paired"
    model.learn(96)
    actions, _ = deterministic_rollout(model, MatrixActionEnv)
    assert actions.shape == (12, 2, 2)
    assert_same_predictions(model, MatrixActionEnv, tmp_path)
