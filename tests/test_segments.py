"""The trajectories over which Eq. 1's CVaR is taken: rollout segments and whole episodes, by hand."""

from __future__ import annotations

import numpy as np
import pytest

from sb3_core.common.segments import EpisodePrefix, episode_returns, segment_returns

GAMMA = 0.5
# Two envs, three steps: env 0 continues an episode at step 0 and starts one at step 1; env 1 starts one at step 0
REWARDS = np.array([[1.0, 2.0], [1.0, 2.0], [1.0, 2.0]])
STARTS = np.array([[0.0, 1.0], [1.0, 0.0], [0.0, 0.0]])
LAST_VALUES = np.array([4.0, 8.0])
RUNNING = np.array([False, False])


def test_segment_returns_hand_values() -> None:
    ids, returns = segment_returns(REWARDS, STARTS, LAST_VALUES, RUNNING, GAMMA)
    assert ids.tolist() == [[0, 2], [1, 2], [1, 2]]
    # env 0: step 0 alone (1); steps 1-2 bootstrapped: 1 + 0.5 * 1 + 0.25 * 4. env 1: 2 + 1 + 0.5 + 0.125 * 8
    assert returns.tolist() == [1.0, 2.5, 4.5]


def test_episode_returns_hand_values() -> None:
    prefix = EpisodePrefix(returns=np.array([3.0, 7.0]), discounts=np.array([0.25, 0.5]))
    ids, returns, carried = episode_returns(REWARDS, STARTS, LAST_VALUES, RUNNING, GAMMA, prefix)
    assert ids.tolist() == [[0, 2], [1, 2], [1, 2]]
    # env 0's first segment finishes the episode of the prefix: 3 + 0.25 * 1; env 1 ignores its prefix (a start)
    assert returns.tolist() == [3.25, 2.5, 4.5]
    # Carried on: env 0's episode from step 1 (1 + 0.5, next discount 0.25); env 1's from step 0
    assert carried.returns.tolist() == [1.5, 3.5]
    assert carried.discounts.tolist() == [0.25, 0.125]


def test_episode_returns_finished_episode_carries_nothing() -> None:
    _, _, carried = episode_returns(
        REWARDS, STARTS, LAST_VALUES, np.array([True, False]), GAMMA, EpisodePrefix.empty(2)
    )
    assert carried.returns[0] == 0.0 and carried.discounts[0] == 1.0


def test_episode_returns_split_rollouts_equal_one_rollout() -> None:
    """An episode seen over two rollouts gets the return it gets in one rollout twice as long."""
    rng = np.random.default_rng(0)
    rewards = rng.normal(size=(8, 1))
    starts = np.zeros((8, 1))
    starts[0] = 1.0
    done = np.array([True])  # the episode ends with the last step: nothing to bootstrap
    _, whole, _ = episode_returns(rewards, starts, np.zeros(1), done, 0.9, EpisodePrefix.empty(1))
    running = np.array([False])
    _, first, carried = episode_returns(rewards[:5], starts[:5], np.zeros(1), running, 0.9, EpisodePrefix.empty(1))
    _, second, _ = episode_returns(rewards[5:], starts[5:], np.zeros(1), done, 0.9, carried)
    assert second[0] == pytest.approx(whole[0])
    assert first[0] == pytest.approx(float(np.dot(0.9 ** np.arange(5), rewards[:5, 0])))


def test_episode_returns_prefix_shape_error() -> None:
    with pytest.raises(ValueError, match="one entry per env"):
        episode_returns(REWARDS, STARTS, LAST_VALUES, RUNNING, GAMMA, EpisodePrefix.empty(3))


def test_core_carries_each_running_episode_into_the_next_rollout() -> None:
    from stable_baselines3.common.env_util import make_vec_env

    from sb3_core import CORE

    # 8-step rollouts on CartPole (reward 1 per step, episodes of a random policy outlast 8 steps at these seeds)
    gamma = 0.9
    env = make_vec_env("CartPole-v1", n_envs=2, seed=0)
    model = CORE(
        "MlpLstmPolicy", env, n_steps=8, chunk_len=8, batch_size=16, n_epochs=1, gamma=gamma, gate=False, seed=0
    )
    assert model.cvar_trajectory == "episode"
    model.learn(16)
    assert not model.rollout_buffer.episode_starts[1:].any()  # both episodes ran through the rollout
    prefix = model._episode_prefix
    assert prefix is not None
    np.testing.assert_allclose(prefix.returns, (1 - gamma**8) / (1 - gamma))
    np.testing.assert_allclose(prefix.discounts, gamma**8)


@pytest.mark.parametrize(("cvar_gamma", "expected"), [(None, (1 - 0.9**8) / (1 - 0.9)), (1.0, 8.0)])
def test_cvar_gamma_sets_the_discount_of_the_ranked_returns(cvar_gamma: float | None, expected: float) -> None:
    from stable_baselines3.common.env_util import make_vec_env

    from sb3_core import CORE

    # The same 8-step CartPole rollouts as above: cvar_gamma=1 ranks the undiscounted reward sum (8 steps of 1)
    env = make_vec_env("CartPole-v1", n_envs=2, seed=0)
    model = CORE(
        "MlpLstmPolicy",
        env,
        n_steps=8,
        chunk_len=8,
        batch_size=16,
        n_epochs=1,
        gamma=0.9,
        cvar_gamma=cvar_gamma,
        gate=False,
        seed=0,
    )
    model.learn(16)
    prefix = model._episode_prefix
    assert prefix is not None
    np.testing.assert_allclose(prefix.returns, expected)


@pytest.mark.parametrize("bad", [0, -0.5, 1.5, "1", True])
def test_cvar_gamma_is_checked(bad: object) -> None:
    from sb3_core import CORE

    with pytest.raises(ValueError, match="cvar_gamma must be None or a number in"):
        CORE("MlpLstmPolicy", "CartPole-v1", cvar_gamma=bad)
