"""Property-based tests of the constructors (CORE, PPOCVaR, TRPOU, ShiftConfig) and of the shift wrappers.

Every invalid value raises a ValueError that names the parameter; every valid combination constructs; the
wrappers' observations, and the actions they pass on, stay inside their spaces for any valid config.
"""

from __future__ import annotations

import math
import re

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from stable_baselines3.common.env_util import make_vec_env

import sb3_core.envs  # noqa: F401  (registers the ids)
from sb3_core import CORE, TRPOU, PPOCVaR
from sb3_core.envs.fast_lanes import make_fast_lane
from sb3_core.envs.shift import PHYSICS_QUANTITIES, PRESETS, ShiftConfig, ShiftWrapper

ENV = make_vec_env("Pendulum-v1", n_envs=1)
ALGOS = [CORE, PPOCVaR, TRPOU]
FAST = settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])

nan, inf = float("nan"), float("inf")
not_a_count = st.one_of(st.integers(max_value=0), st.floats(0.5, 100).filter(lambda x: x != int(x)), st.just(nan))
negative = st.one_of(st.floats(max_value=-1e-9, allow_nan=False), st.just(nan), st.just(inf), st.just(-inf))
outside_unit = st.one_of(st.floats(max_value=0.0), st.floats(min_value=1.0, exclude_min=True), st.just(nan))

# Shared by the three algorithms (the base class)
COMMON_INVALID: dict[str, st.SearchStrategy] = {
    "learning_rate": st.one_of(st.floats(max_value=0.0), st.just(nan), st.just(inf)),
    "n_steps": not_a_count,
    "chunk_len": not_a_count,
    "batch_size": not_a_count,
    "gamma": st.one_of(st.floats(max_value=0.0), st.floats(min_value=1.0, exclude_min=True), st.just(nan)),
    "gae_lambda": st.one_of(st.floats(max_value=-1e-9), st.floats(min_value=1.0, exclude_min=True), st.just(nan)),
    "vf_coef": negative,
    "max_grad_norm": st.one_of(st.floats(max_value=0.0), st.just(nan)),
    "cvar_alpha": outside_unit,
    "cvar_lambda": negative,
    "ensemble_coef": negative,
    "uncertainty_clip": st.one_of(st.floats(max_value=0.0), st.just(nan)),
    "bootstrap": st.text(max_size=10).filter(lambda s: s not in ("poisson", "bernoulli")),
    "nonfinite_env": st.text(max_size=10).filter(lambda s: s not in ("raise", "skip_update")),
    "stats_window_size": not_a_count,
}
INVALID: dict[type, dict[str, st.SearchStrategy]] = {
    CORE: {
        **COMMON_INVALID,
        "n_epochs": not_a_count,
        "ent_coef": negative,
        "uncertainty_coef": negative,
        "clip_range": st.one_of(st.floats(max_value=0.0), st.just(nan)),
        "target_kl": st.one_of(st.floats(max_value=0.0), st.just(nan)),
        "max_backtracks": st.one_of(st.integers(max_value=-1), st.floats(0.5, 9.5).filter(lambda x: x != int(x))),
        "gate_horizon": not_a_count,
        "gate_every": not_a_count,
        "gate_seed_refresh": st.text(max_size=10).filter(lambda s: s not in ("always", "promote")),
        "monitor_mode": st.text(max_size=10).filter(lambda s: s not in ("keep", "blend")),
        "blend_coef": st.one_of(st.floats(max_value=0.0), st.floats(min_value=1.0), st.just(nan)),
        "pivot_factor": outside_unit,
        "pivot_min_scale": outside_unit,
        "pivot_relax": st.one_of(st.floats(max_value=1.0, exclude_max=True), st.just(nan)),
        "score_scale": st.one_of(st.floats(max_value=0.0), st.just(nan), st.just(inf), st.just("mean")),
    },
    PPOCVaR: {
        **COMMON_INVALID,
        "n_epochs": not_a_count,
        "ent_coef": negative,
        "clip_range": st.one_of(st.floats(max_value=0.0), st.just(nan)),
        "target_kl": st.one_of(st.floats(max_value=0.0), st.just(nan)),
    },
    TRPOU: {
        **COMMON_INVALID,
        "uncertainty_coef": negative,
        "target_kl": st.one_of(st.floats(max_value=0.0), st.just(nan), st.just(inf)),
        "cg_max_steps": not_a_count,
        "cg_damping": negative,
        "line_search_shrinking_factor": st.one_of(st.floats(max_value=0.0), st.floats(min_value=1.0), st.just(nan)),
        "line_search_max_iter": not_a_count,
        "n_critic_updates": not_a_count,
        "sub_sampling_factor": not_a_count,
    },
}
CASES = [(cls, name) for cls in ALGOS for name in INVALID[cls]]


@pytest.mark.parametrize("cls, name", CASES, ids=[f"{cls.__name__}-{name}" for cls, name in CASES])
@settings(max_examples=8, deadline=None)
@given(data=st.data())
def test_every_invalid_value_raises_a_value_error_naming_the_parameter(cls, name, data) -> None:
    value = data.draw(INVALID[cls][name], label=name)
    with pytest.raises(ValueError, match=re.escape(name)):
        cls("MlpLstmPolicy", ENV, **{name: value}, _init_setup_model=False)


@st.composite
def valid_common(draw) -> dict:
    chunk_len = draw(st.sampled_from([1, 2, 4, 8, 16]))
    return dict(
        learning_rate=draw(st.floats(1e-6, 1.0)),
        chunk_len=chunk_len,
        n_steps=chunk_len * draw(st.integers(1, 32)),
        batch_size=chunk_len * draw(st.integers(1, 32)),
        gamma=draw(st.floats(0.0, 1.0, exclude_min=True)),
        gae_lambda=draw(st.floats(0.0, 1.0)),
        vf_coef=draw(st.floats(0.0, 10.0)),
        max_grad_norm=draw(st.floats(1e-3, 100.0)),
        cvar_alpha=draw(st.floats(0.0, 1.0, exclude_min=True)),
        cvar_lambda=draw(st.floats(0.0, 10.0)),
        robust=draw(st.booleans()),
        ensemble_coef=draw(st.floats(0.0, 10.0)),
        bootstrap=draw(st.sampled_from(["poisson", "bernoulli"])),
        uncertainty_clip=draw(st.floats(1e-3, 100.0)),
        normalize_advantage=draw(st.booleans()),
        nonfinite_env=draw(st.sampled_from(["raise", "skip_update"])),
        stats_window_size=draw(st.integers(1, 1000)),
        seed=draw(st.one_of(st.none(), st.integers(0, 2**31 - 1))),
    )


@st.composite
def valid_kwargs(draw, cls) -> dict:
    kwargs = draw(valid_common())
    if cls in (CORE, PPOCVaR):
        kwargs.update(
            n_epochs=draw(st.integers(1, 20)),
            ent_coef=draw(st.floats(0.0, 1.0)),
            clip_range=draw(st.floats(1e-3, 1.0)),
        )
    if cls is CORE:
        kwargs.update(
            uncertainty_coef=draw(st.floats(0.0, 1.0)),
            target_kl=draw(st.floats(1e-4, 1.0)),
            max_backtracks=draw(st.integers(0, 20)),
            gate=draw(st.booleans()),
            gate_profile=draw(st.sampled_from(["default", "paper"])),
            gate_horizon=draw(st.one_of(st.none(), st.integers(1, 500))),
            gate_every=draw(st.integers(1, 5)),
            gate_deterministic=draw(st.booleans()),
            gate_seed_refresh=draw(st.sampled_from(["always", "promote"])),
            score_scale=draw(st.one_of(st.just("auto"), st.floats(1e-3, 1e3))),
            monitor_mode=draw(st.sampled_from(["keep", "blend"])),
            blend_coef=draw(st.floats(0.0, 1.0, exclude_min=True, exclude_max=True)),
            pivot_factor=draw(st.floats(0.0, 1.0, exclude_min=True)),
            pivot_min_scale=draw(st.floats(0.0, 1.0, exclude_min=True)),
            pivot_relax=draw(st.floats(1.0, 4.0)),
        )
    elif cls is PPOCVaR:
        kwargs["target_kl"] = draw(st.one_of(st.none(), st.floats(1e-4, 1.0)))
    else:
        kwargs.update(
            uncertainty_coef=draw(st.floats(0.0, 1.0)),
            target_kl=draw(st.floats(1e-4, 1.0)),
            cg_max_steps=draw(st.integers(1, 30)),
            cg_damping=draw(st.floats(0.0, 1.0)),
            line_search_shrinking_factor=draw(st.floats(0.0, 1.0, exclude_min=True, exclude_max=True)),
            line_search_max_iter=draw(st.integers(1, 20)),
            n_critic_updates=draw(st.integers(1, 20)),
            sub_sampling_factor=draw(st.integers(1, 8)),
        )
    return kwargs


@pytest.mark.parametrize("cls", ALGOS)
@FAST
@given(data=st.data())
def test_every_valid_combination_constructs(cls, data) -> None:
    kwargs = data.draw(valid_kwargs(cls))
    model = cls("MlpLstmPolicy", ENV, **kwargs, _init_setup_model=False)
    assert model.n_steps == kwargs["n_steps"] and model.chunk_len == kwargs["chunk_len"]


@pytest.mark.parametrize("cls", ALGOS)
@settings(max_examples=5, deadline=None)
@given(data=st.data())
def test_valid_combinations_build_their_networks(cls, data) -> None:
    kwargs = data.draw(valid_kwargs(cls))
    kwargs.update(gate=False) if cls is CORE else None
    model = cls("MlpLstmPolicy", ENV, **kwargs, policy_kwargs=dict(rnn_hidden_size=8, net_arch=[8]))
    assert model.rollout_buffer.buffer_size == kwargs["n_steps"]


# ---------------------------------------------------------------------------------------------------------------------
# ShiftConfig and the wrappers
# ---------------------------------------------------------------------------------------------------------------------

delay = st.integers(0, 4)
probability = st.floats(0.0, 1.0)
scale = st.floats(0.25, 4.0)


def ordered(values: st.SearchStrategy) -> st.SearchStrategy:
    return st.tuples(values, values).map(lambda pair: tuple(sorted(pair)))


@st.composite
def valid_shift_configs(draw) -> ShiftConfig:
    if draw(st.booleans()):
        return draw(st.sampled_from(list(PRESETS.values())))
    return ShiftConfig(
        action_delay=draw(ordered(delay)),
        obs_delay=draw(ordered(delay)),
        dropout_p=draw(ordered(probability)),
        dropout_mode=draw(st.sampled_from(["zero", "hold"])),
        dropout_per_dim=draw(st.booleans()),
        noise_std=draw(ordered(st.floats(0.0, 2.0))),
        p_random=draw(ordered(probability)),
        p_stuck=draw(ordered(probability)),
        **{f"{q}_range": draw(ordered(scale)) for q in PHYSICS_QUANTITIES},
    )


def _reversed(values: st.SearchStrategy) -> st.SearchStrategy:
    return st.tuples(values, values).filter(lambda p: p[0] != p[1]).map(lambda p: (max(p), min(p)))


SHIFT_INVALID: dict[str, st.SearchStrategy] = {
    "action_delay": st.one_of(st.integers(max_value=-1), st.floats(0.5, 3.5).filter(lambda x: x != int(x))),
    "obs_delay": st.one_of(st.integers(max_value=-1), _reversed(delay), st.just(inf)),
    "dropout_p": st.one_of(st.floats(min_value=1.0, exclude_min=True), st.floats(max_value=0.0, exclude_max=True)),
    "dropout_mode": st.text(max_size=6).filter(lambda s: s not in ("zero", "hold")),
    "noise_std": st.one_of(st.floats(max_value=0.0, exclude_max=True), st.just(nan), st.just(inf)),
    "p_random": st.one_of(_reversed(probability), st.just(nan), st.just("0.1")),
    "p_stuck": st.floats(min_value=1.0, exclude_min=True),
    **{f"{q}_range": st.one_of(st.floats(max_value=0.0), st.just(nan), st.just(inf)) for q in PHYSICS_QUANTITIES},
}


@pytest.mark.parametrize("name", sorted(SHIFT_INVALID))
@settings(max_examples=10, deadline=None)
@given(data=st.data())
def test_every_invalid_shift_value_raises_a_value_error_naming_the_field(name, data) -> None:
    value = data.draw(SHIFT_INVALID[name], label=name)
    with pytest.raises(ValueError, match=rf"^{name}: "):
        ShiftConfig(**{name: value})


class CheckActions(gym.Wrapper):
    """Innermost: checks every action the shift wrappers pass on (after delay and corruption)."""

    def step(self, action):
        space = self.action_space
        if isinstance(space, gym.spaces.Discrete):
            assert space.contains(int(action)), action
        else:  # any float dtype: Pendulum takes float64 as well
            action = np.asarray(action)
            assert action.shape == space.shape and np.all((action >= space.low) & (action <= space.high)), action
        return self.env.step(action)


@pytest.mark.parametrize("lane", ["PendulumNoVel", "CartPoleNoVel"])
@FAST
@given(config=valid_shift_configs(), seed=st.integers(0, 2**31 - 1))
def test_shift_wrapper_outputs_stay_inside_their_spaces(lane, config, seed) -> None:
    env = ShiftWrapper(CheckActions(make_fast_lane(lane, preset=None)), config)
    assert env.observation_space == env.env.observation_space and env.action_space == env.env.action_space
    env.action_space.seed(seed)
    obs, info = env.reset(seed=seed)
    assert env.observation_space.contains(obs), obs
    for _ in range(40):
        obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
        assert env.observation_space.contains(obs), (obs, info["shift"])
        assert math.isfinite(float(reward))
        if terminated or truncated:
            obs, info = env.reset()
            assert env.observation_space.contains(obs), obs
    assert set(info["shift"]) >= {"action_delay", "obs_delay", "dropout_p", "noise_std", "mass_scale"}
    env.close()
