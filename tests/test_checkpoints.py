"""Atomic saves and clear errors for unreadable checkpoints (all three algorithms)."""

from __future__ import annotations

import zipfile

import gymnasium as gym
import numpy as np
import pytest

import sb3_core.envs  # noqa: F401  (registers the ids)
from sb3_core import CORE, TRPOU, PPOCVaR
from sb3_core.common.base import CheckpointError

PENDULUM = "Pendulum-v1"
ALGOS = [CORE, PPOCVaR, TRPOU]


def small(cls):
    kwargs = dict(n_steps=64, batch_size=64, seed=0, policy_kwargs=dict(rnn_hidden_size=16))
    if cls is CORE:
        kwargs.update(gate_horizon=20, gate_kwargs=dict(n_seeds=2))
    return cls("MlpLstmPolicy", PENDULUM, **kwargs)


def predict(model) -> np.ndarray:
    obs, _ = gym.make(PENDULUM).reset(seed=0)
    return model.predict(obs, episode_start=np.array([True]), deterministic=True)[0]


@pytest.mark.parametrize("cls", ALGOS)
def test_interrupted_save_leaves_the_previous_checkpoint_loadable(cls, tmp_path, monkeypatch) -> None:
    model = small(cls)
    path = tmp_path / "model.zip"
    model.save(path)
    expected = predict(model)
    model.learn(64)  # the model moves on; the next save will fail half-way
    calls = {"n": 0}
    original = zipfile.ZipFile.writestr

    def failing_writestr(self, *args, **kwargs):
        calls["n"] += 1
        if calls["n"] == 2:
            raise OSError("disk full (simulated)")
        return original(self, *args, **kwargs)

    monkeypatch.setattr(zipfile.ZipFile, "writestr", failing_writestr)
    with pytest.raises(OSError, match="disk full"):
        model.save(path)
    monkeypatch.undo()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["model.zip"]  # no temporary file left behind
    np.testing.assert_array_equal(predict(cls.load(path)), expected)


@pytest.mark.parametrize("cls", ALGOS)
def test_save_without_suffix_writes_a_zip(cls, tmp_path) -> None:
    small(cls).save(tmp_path / "model")
    assert (tmp_path / "model.zip").exists()
    cls.load(tmp_path / "model")


@pytest.mark.parametrize("damage", ["truncate", "garbage"])
def test_corrupted_checkpoint_gives_one_clear_error(tmp_path, damage) -> None:
    path = tmp_path / "model.zip"
    small(CORE).save(path)
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2] if damage == "truncate" else b"not a zip file at all" * 10)
    with pytest.raises(CheckpointError, match="model.zip.*truncated or corrupted"):
        CORE.load(path)


@pytest.mark.parametrize("cls", ALGOS)
def test_loading_against_an_env_with_other_spaces_says_what_to_fix(cls, tmp_path) -> None:
    path = tmp_path / "model.zip"
    small(cls).save(path)
    # Pendulum-v1 observes (cos, sin, theta_dot); the no-velocity lane (cos, sin) only
    with pytest.raises(
        ValueError,
        match=r"cannot load .*model.zip with this env: Observation spaces do not match: Box\(.*\(3,\).*\) != "
        r"Box\(.*\(2,\).*\).*Pass an env with the spaces the model was trained on",
    ):
        cls.load(path, env=gym.make("sb3_core/PendulumNoVel-v0"))
    with pytest.raises(ValueError, match=r"with this env: Action spaces do not match: Box\(.*\) != Discrete\(2\)"):
        cls.load(path, env=_pendulum_observations_with_discrete_actions())


def _pendulum_observations_with_discrete_actions() -> gym.Env:
    class DiscretePendulum(gym.Wrapper):
        def __init__(self) -> None:
            super().__init__(gym.make(PENDULUM))
            self.action_space = gym.spaces.Discrete(2)

    return DiscretePendulum()
