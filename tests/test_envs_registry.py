"""Tests of the gymnasium registration of sb3_core.envs."""

from __future__ import annotations

import importlib
import pickle
import subprocess
import sys
import warnings

import gymnasium as gym
import numpy as np
import pytest
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

import sb3_core.envs
from sb3_core.envs import ENV_IDS, FAST_LANES, METAWORLD_TASKS, PRESET_NAMES, make_env, register_envs

TASKS = [
    "reach-v3",
    "push-v3",
    "button-press-v3",
    "button-press-topdown-v3",
    "faucet-open-v3",
    "hammer-v3",
    "pick-place-v3",
    "soccer-v3",
    "peg-insert-side-v3",
    "push-wall-v3",
]
FAST_LANE_FAMILIES = {"PendulumNoVel": 200, "CartPoleNoVel": 500}
SHIFT_SUFFIXES = {"Shift": "moderate", "Shift-Mild": "mild", "Shift-Severe": "severe", "Shift-CoShift": "co-shift"}


def expected_ids() -> list[str]:
    ids = []
    for lane in FAST_LANE_FAMILIES:
        ids.append(f"sb3_core/{lane}-v0")
        ids += [f"sb3_core/{lane}-{suffix}-v0" for suffix in SHIFT_SUFFIXES]
    for task in TASKS:
        ids.append(f"sb3_core/MetaWorld-{task}-Nominal-v0")
        ids += [f"sb3_core/MetaWorld-{task}-{suffix}-v0" for suffix in SHIFT_SUFFIXES]
    return ids


def registered_ids() -> list[str]:
    return [env_id for env_id in gym.registry if env_id.startswith("sb3_core/")]


def test_constants():
    assert list(METAWORLD_TASKS) == TASKS
    assert list(FAST_LANES) == list(FAST_LANE_FAMILIES)
    assert list(PRESET_NAMES) == ["nominal", "mild", "moderate", "severe", "co-shift"]
    assert list(ENV_IDS) == expected_ids()


def test_all_ids_registered_in_order():
    ids = expected_ids()
    assert len(ids) == 60
    assert registered_ids() == ids
    for env_id in ids:
        spec = gym.spec(env_id)
        assert isinstance(spec.entry_point, str) and spec.entry_point.startswith("sb3_core.envs.")
        pickle.loads(pickle.dumps(spec))
        if "MetaWorld" in env_id:
            assert spec.max_episode_steps == 500
        else:
            assert spec.max_episode_steps == FAST_LANE_FAMILIES[env_id.split("/")[1].split("-")[0]]
        preset = spec.kwargs["preset"]
        suffix = next((s for s in sorted(SHIFT_SUFFIXES, key=len, reverse=True) if f"-{s}-v0" in env_id), None)
        assert preset == (SHIFT_SUFFIXES[suffix] if suffix else "nominal"), env_id


def test_registration_order_for_scripts():
    ids = registered_ids()
    for family in ("pendulum", "cartpole"):
        first = next(i for i in ids if family in i.lower() and "shift" in i.lower())
        assert first.lower() == f"sb3_core/{family}novel-shift-v0"
    last_fast_lane = max(i for i, env_id in enumerate(ids) if "NoVel" in env_id)
    first_metaworld = min(i for i, env_id in enumerate(ids) if "MetaWorld" in env_id)
    assert last_fast_lane < first_metaworld
    for task in TASKS:
        task_ids = [env_id for env_id in ids if f"-{task}-" in env_id]
        assert task_ids[1] == f"sb3_core/MetaWorld-{task}-Shift-v0"


def test_import_twice_is_harmless():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        importlib.reload(sb3_core.envs)
        assert register_envs() == []
    assert registered_ids() == expected_ids()


def test_import_is_cheap_and_silent():
    code = (
        "import sys, warnings\n"
        "warnings.simplefilter('error')\n"
        "import sb3_core.envs, importlib\n"
        "importlib.reload(sb3_core.envs)\n"
        "assert 'metaworld' not in sys.modules and 'mujoco' not in sys.modules, 'heavy import'\n"
        "import gymnasium as gym\n"
        "print(sum(i.startswith('sb3_core/') for i in gym.registry))\n"
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == "60"


def test_make_with_overrides():
    env = gym.make("sb3_core/PendulumNoVel-Shift-v0", preset="severe", max_episode_steps=10)
    obs, info = env.reset(seed=0)
    assert obs.shape == (2,) and info["shift"]["preset"] == "severe"
    truncated = [env.step(env.action_space.sample())[3] for _ in range(10)]
    assert truncated == [False] * 9 + [True]

    env = make_env("CartPoleNoVel-Shift-Mild-v0")  # the namespace may be omitted
    obs, info = env.reset(seed=0)
    assert obs.shape == (2,) and info["shift"]["preset"] == "mild"
    assert env.spec is not None and env.spec.max_episode_steps == 500

    env = make_env("sb3_core/CartPoleNoVel-v0", preset={"preset": "moderate", "action_delay": 2})
    assert env.reset(seed=0)[1]["shift"]["action_delay"] == 2
    with pytest.raises(ValueError, match="known presets"):
        gym.make("sb3_core/CartPoleNoVel-v0", preset="bogus")


def test_fast_lane_observations_drop_velocities():
    pendulum = gym.make("sb3_core/PendulumNoVel-v0")
    raw_pendulum = gym.make("Pendulum-v1")
    cartpole = gym.make("sb3_core/CartPoleNoVel-v0")
    raw_cartpole = gym.make("CartPole-v1")
    for env, raw, kept in ((pendulum, raw_pendulum, [0, 1]), (cartpole, raw_cartpole, [0, 2])):
        assert env.observation_space.shape == (2,) and env.observation_space.dtype == np.float32
        np.testing.assert_array_equal(env.observation_space.high, raw.observation_space.high[kept])
        obs, _ = env.reset(seed=4)
        raw_obs, _ = raw.reset(seed=4)
        np.testing.assert_array_equal(obs, raw_obs[kept])
        action = raw.action_space.sample()
        np.testing.assert_array_equal(env.step(action)[0], raw.step(action)[0][kept])


def test_make_vec_env_dummy_seeds():
    vec_env = make_vec_env("sb3_core/PendulumNoVel-Shift-v0", n_envs=4, seed=0, vec_env_cls=DummyVecEnv)
    vec_env.reset()
    xis = [vec_env.envs[i].unwrapped for i in range(4)]
    assert len({id(x) for x in xis}) == 4
    _, _, _, infos = vec_env.step(np.zeros((4, 1), dtype=np.float32))
    shifts = [info["shift"] for info in infos]
    assert all(shift["preset"] == "moderate" for shift in shifts)
    assert len({tuple(sorted(shift.items())) for shift in shifts}) == 4  # seeds 0..3: different conditions
    again = make_vec_env("sb3_core/PendulumNoVel-Shift-v0", n_envs=4, seed=0, vec_env_cls=DummyVecEnv)
    again.reset()
    assert [info["shift"] for info in again.step(np.zeros((4, 1), dtype=np.float32))[3]] == shifts


def test_make_vec_env_subproc():
    vec_env = make_vec_env("sb3_core/PendulumNoVel-Shift-v0", n_envs=2, seed=0, vec_env_cls=SubprocVecEnv)
    try:
        obs = vec_env.reset()
        assert obs.shape == (2, 2)
        for _ in range(5):
            obs, rewards, dones, infos = vec_env.step(np.zeros((2, 1), dtype=np.float32))
        assert obs.shape == (2, 2) and rewards.shape == (2,)
        assert all(info["shift"]["preset"] == "moderate" for info in infos)
    finally:
        vec_env.close()


@pytest.mark.metaworld
def test_metaworld_ids_make_and_step():
    pytest.importorskip("metaworld")
    for suffix, preset in {"Nominal": "nominal", **SHIFT_SUFFIXES}.items():
        env = gym.make(f"sb3_core/MetaWorld-reach-v3-{suffix}-v0")
        obs, info = env.reset(seed=0)
        assert obs.shape == (39,) and info["shift"]["preset"] == preset
        obs, _, _, _, info = env.step(np.zeros(4, dtype=np.float32))
        assert env.observation_space.contains(obs) and "success" in info
    env = gym.make("sb3_core/MetaWorld-faucet-open-v3-Shift-v0", preset="nominal", max_episode_steps=5)
    env.reset(seed=0)
    assert [env.step(np.zeros(4, dtype=np.float32))[3] for _ in range(5)][-1] is True


@pytest.mark.metaworld
def test_metaworld_make_vec_env_subproc():
    pytest.importorskip("metaworld")
    vec_env = make_vec_env("sb3_core/MetaWorld-reach-v3-Shift-v0", n_envs=2, seed=0, vec_env_cls=SubprocVecEnv)
    try:
        obs = vec_env.reset()
        assert obs.shape == (2, 39)
        _, _, _, infos = vec_env.step(np.zeros((2, 4), dtype=np.float32))
        assert infos[0]["shift"] != infos[1]["shift"]
    finally:
        vec_env.close()
