"""Matched-seed evaluation: same episodes for every policy, common random numbers, batched stepping."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from sb3_contrib import RecurrentPPO
from stable_baselines3 import PPO

import sb3_core.envs  # noqa: F401
from sb3_core import CORE, matched_evaluate
from sb3_core.common.matched import run_matched_episodes

LANE = "sb3_core/PendulumNoVel-Shift-v0"
SEEDS = [3, 4, 5, 6]


@pytest.fixture(scope="module")
def models():
    small = dict(n_steps=64, batch_size=64, seed=0)
    return {
        "ppo": PPO("MlpPolicy", LANE, **small),
        "rppo": RecurrentPPO("MlpLstmPolicy", LANE, **small, policy_kwargs=dict(lstm_hidden_size=16)),
        "core": CORE("MlpLstmPolicy", LANE, **small, policy_kwargs=dict(rnn_hidden_size=16), gate=False),
    }


@pytest.mark.parametrize("name", ["ppo", "rppo", "core"])
def test_one_episode_per_seed_with_the_reported_shift(models, name) -> None:
    (result,) = matched_evaluate(models[name], LANE, SEEDS)
    assert result.seeds == SEEDS
    assert result.returns.shape == (4,) and np.all(result.lengths == 200)
    assert result.env_steps == 800
    # The shift condition is the one reset(seed) draws
    for seed, shift in zip(SEEDS, result.shifts, strict=True):
        _, info = gym.make(LANE).reset(seed=seed)
        assert shift == info["shift"]
    assert not result.successes.any()  # the pendulum reports no success


@pytest.mark.parametrize("name", ["ppo", "rppo", "core"])
def test_batched_run_equals_one_episode_at_a_time(models, name) -> None:
    (batched,) = matched_evaluate(models[name], LANE, SEEDS)
    singles = [matched_evaluate(models[name], LANE, [s])[0].returns[0] for s in SEEDS]
    np.testing.assert_allclose(batched.returns, singles, rtol=1e-6)


@pytest.mark.parametrize("name", ["ppo", "rppo", "core"])
def test_stochastic_mode_uses_common_random_numbers(models, name) -> None:
    a, b = matched_evaluate([models[name], models[name]], LANE, SEEDS, deterministic=False, noise_seed=11)
    np.testing.assert_array_equal(a.returns, b.returns)
    (c,) = matched_evaluate(models[name], LANE, SEEDS, deterministic=False, noise_seed=12)
    assert not np.array_equal(a.returns, c.returns)
    (d,) = matched_evaluate(models[name], LANE, SEEDS, deterministic=True)
    assert not np.array_equal(a.returns, d.returns)


def test_policies_meet_the_same_episodes(models) -> None:
    ppo, core = matched_evaluate([models["ppo"], models["core"]], LANE, SEEDS)
    assert ppo.shifts == core.shifts
    assert ppo.seeds == core.seeds


def test_horizon_and_bad_input(models) -> None:
    (short,) = matched_evaluate(models["core"], LANE, SEEDS, horizon=10)
    assert np.all(short.lengths == 10)
    envs = [gym.make(LANE)]
    with pytest.raises(ValueError, match="one environment per seed"):
        run_matched_episodes(models["core"], envs, [1, 2])
    with pytest.raises(ValueError, match="horizon"):
        run_matched_episodes(models["core"], envs, [1], horizon=0)
    with pytest.raises(ValueError, match="at least one seed"):
        run_matched_episodes(models["core"], envs, [])


@pytest.mark.metaworld
def test_metaworld_success_is_reported() -> None:
    model = PPO("MlpPolicy", "sb3_core/MetaWorld-reach-v3-Nominal-v0", n_steps=64, batch_size=64, seed=0)
    (result,) = matched_evaluate(model, "sb3_core/MetaWorld-reach-v3-Nominal-v0", [1, 2], horizon=20)
    assert result.successes.dtype == bool and result.lengths.tolist() == [20, 20]
