"""Environments that fail: the error reaches the user, the committed policy is unchanged, nothing hangs or stays
behind; NaN and infinite observations or rewards never feed an update silently."""

from __future__ import annotations

import multiprocessing
import os
import time

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

import sb3_core.envs  # noqa: F401  (registers the ids)
from sb3_core import CORE, TRPOU, PPOCVaR
from sb3_core.common.base import EnvironmentSubprocessError, NonFiniteEnvError

LANE = "sb3_core/PendulumNoVel-Shift-v0"
ALGOS = [CORE, PPOCVaR, TRPOU]


class SensorFailure(RuntimeError):
    """What a user's environment raises."""


class Flaky(gym.Wrapper):
    """The pendulum lane, failing at its ``at``-th step (counted from construction) in the way ``how`` says."""

    def __init__(self, how: str | None = None, at: int = 0, every: int | None = None) -> None:
        super().__init__(gym.make(LANE))
        self.how, self.at, self.every, self.steps = how, at, every, 0

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        self.steps += 1
        due = self.steps == self.at or (self.every is not None and self.steps % self.every == 0)
        if self.how is None or not due:
            return obs, reward, terminated, truncated, info
        if self.how == "raise":
            raise SensorFailure(f"sensor failed at step {self.steps}")
        if self.how == "exit":
            os._exit(3)
        if self.how == "nan_observation":
            obs = np.full_like(obs, np.nan)
        elif self.how == "inf_reward":
            reward = float("inf")
        elif self.how == "nan_reward":
            reward = float("nan")
        return obs, reward, terminated, truncated, info


def flaky(how: str | None = None, at: int = 0, every: int | None = None):
    return lambda: Flaky(how, at, every)


def small(cls, env, **kwargs):
    kwargs = dict(n_steps=64, batch_size=64, seed=0, policy_kwargs=dict(rnn_hidden_size=16, net_arch=[16]), **kwargs)
    if cls is CORE:
        kwargs.setdefault("gate_env", LANE)
        kwargs.update(gate_horizon=20, gate_kwargs=dict(n_seeds=2))
    return cls("MlpLstmPolicy", env, **kwargs)


def actor(model) -> list[th.Tensor]:
    return [p.detach().clone() for p in model.policy.actor_parameters()]


def assert_unchanged(before: list[th.Tensor], model) -> None:
    after = actor(model)
    assert all(th.equal(a, b) for a, b in zip(before, after, strict=True)), "the committed policy changed"


@pytest.mark.parametrize("cls", ALGOS)
def test_an_env_that_raises_reaches_the_user_and_the_policy_is_unchanged(cls) -> None:
    env = DummyVecEnv([flaky(), flaky("raise", at=64 + 30)])  # in the second rollout
    model = small(cls, env)
    model.learn(64 * 2)
    before = actor(model)
    with pytest.raises(SensorFailure, match="sensor failed at step 94"):
        model.learn(64 * 2)
    assert_unchanged(before, model)
    env.close()


def test_a_gate_env_that_raises_leaves_the_incumbent_in_place() -> None:
    # Each matched-seed env runs the incumbent's 20 steps, then the candidate's: step 30 fails with the candidate
    # loaded for evaluation
    model = small(CORE, DummyVecEnv([flaky()]), gate_env=flaky("raise", at=30), gate_mode="separate")
    before = actor(model)
    with pytest.raises(SensorFailure, match="sensor failed at step 30"):
        model.learn(64 * 3)
    assert model.gate_iteration == 1 and sum(model.gate_counts.values()) == 0  # it failed inside the decision
    assert_unchanged(before, model)


def _assert_no_worker_left(env: SubprocVecEnv) -> None:
    assert all(not process.is_alive() for process in env.processes)
    pids = {process.pid for process in env.processes}
    assert not pids & {child.pid for child in multiprocessing.active_children()}
    for pid in pids:
        with pytest.raises(ProcessLookupError):
            os.kill(pid, 0)


@pytest.mark.timeout(120)
@pytest.mark.parametrize("how, exit_code", [("raise", 1), ("exit", 3)])
# fork: the sibling workers hold copies of the dead worker's pipe, so no EOF ever arrives (SB3 alone would hang)
@pytest.mark.parametrize("start_method", ["fork", "forkserver"])
def test_a_subprocess_env_that_fails_gives_a_clear_error_and_leaves_nothing_behind(
    how, exit_code, start_method, capfd
) -> None:
    env = SubprocVecEnv([flaky(), flaky(how, at=30)], start_method=start_method)
    model = small(PPOCVaR, env)
    before = actor(model)
    started = time.monotonic()
    with pytest.raises(
        EnvironmentSubprocessError,
        match=rf"environment subprocess died during step at timestep \d+: env index 1 \(exit code {exit_code}\)",
    ):
        model.learn(64 * 2)
    assert time.monotonic() - started < 30
    assert_unchanged(before, model)
    env.close()  # a no-op now, and it does not block on the dead pipe
    _assert_no_worker_left(env)
    if how == "raise" and start_method == "fork":
        # The worker's traceback, with the original type and message, reached the user's stderr (a forkserver
        # started by an earlier test writes to the stderr it had then, which pytest does not capture here)
        assert "SensorFailure: sensor failed at step 30" in capfd.readouterr().err


@pytest.mark.parametrize("cls", ALGOS)
@pytest.mark.parametrize(
    "how, what",
    [("nan_observation", "non-finite observation"), ("inf_reward", r"non-finite reward \(inf\)")],
)
def test_nonfinite_env_output_raises_naming_the_step_and_the_env(cls, how, what) -> None:
    model = small(cls, DummyVecEnv([flaky(), flaky(how, at=10)]))
    before = actor(model)
    with pytest.raises(NonFiniteEnvError, match=rf"at timestep 20 \(step 9 of the rollout\): env index 1: {what}"):
        model.learn(64 * 2)
    assert_unchanged(before, model)


@pytest.mark.parametrize("cls", ALGOS)
def test_skip_update_never_learns_from_a_nonfinite_rollout(cls) -> None:
    # One NaN reward in every rollout of env 1: every update is rolled back, with a warning naming it
    model = small(cls, DummyVecEnv([flaky(), flaky("nan_reward", every=50)]), nonfinite_env="skip_update")
    before = actor(model)
    with pytest.warns(UserWarning, match=r"env index 1: non-finite reward \(nan\); the update of this rollout is"):
        model.learn(64 * 2 * 3)
    assert model.nonfinite_events == 3
    assert_unchanged(before, model)
    if cls is CORE:
        assert model.gate_counts["rollback"] == 3


@pytest.mark.parametrize("cls", ALGOS)
def test_nonfinite_env_is_validated(cls) -> None:
    with pytest.raises(ValueError, match=r"nonfinite_env must be one of \('raise', 'skip_update'\), got 'ignore'"):
        cls("MlpLstmPolicy", LANE, nonfinite_env="ignore", _init_setup_model=False)
