"""Tests of the seeded MetaWorld envs (sb3_core.envs.seeding) and of the shift wrappers on them."""

from __future__ import annotations

import json
import subprocess
import sys
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env as gym_check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env

from sb3_core.envs import METAWORLD_TASKS, PRESET_NAMES, PhysicsRandomizationWrapper, make_env
from sb3_core.envs.seeding import SeededMetaWorldEnv, make_metaworld_env

pytestmark = pytest.mark.metaworld
pytest.importorskip("metaworld")

# Runs in a fresh interpreter: for every task, the first observation for seed 7, the observation after one
# zero-action step, the first observation for seed 8, and seed 7 again after other episodes (with the global
# numpy state disturbed in between).
_PROBE_SCRIPT = """
import json, sys
import numpy as np
from sb3_core.envs.seeding import METAWORLD_TASKS, make_metaworld_env

out = {}
for task in METAWORLD_TASKS:
    env = make_metaworld_env(task)
    obs_7, _ = env.reset(seed=7)
    obs_step = env.step(np.zeros(4, dtype=np.float32))[0]
    obs_8, _ = env.reset(seed=8)
    np.random.seed(int(sys.argv[1]))
    for _ in range(10):
        env.step(np.random.uniform(-1, 1, 4).astype(np.float32))
    obs_7_again, _ = env.reset(seed=7)
    out[task] = {k: v.tolist() for k, v in
                 dict(obs_7=obs_7, obs_step=obs_step, obs_8=obs_8, obs_7_again=obs_7_again).items()}
print(json.dumps(out))
"""


def test_matched_seeds_across_processes():
    procs = [
        subprocess.Popen(
            [sys.executable, "-c", _PROBE_SCRIPT, str(global_seed)],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        for global_seed in (1, 2)
    ]
    results = []
    for proc in procs:
        stdout, stderr = proc.communicate(timeout=120)
        assert proc.returncode == 0, stderr
        results.append(json.loads(stdout.strip().splitlines()[-1]))
    first, second = results
    assert sorted(first) == sorted(METAWORLD_TASKS)
    for task in METAWORLD_TASKS:
        a, b = first[task], second[task]
        assert a["obs_7"] == b["obs_7"], task
        assert a["obs_step"] == b["obs_step"], task
        assert a["obs_8"] == b["obs_8"], task
        assert a["obs_7"] != a["obs_8"], task
        assert a["obs_7_again"] == a["obs_7"], task  # independent of the previous episodes
        assert len(a["obs_7"]) == 39


def test_unseeded_resets_continue_the_stream():
    def first_obs() -> list[np.ndarray]:
        env = make_metaworld_env("reach-v3")
        out = [env.reset(seed=3)[0]]
        out += [env.reset()[0] for _ in range(3)]
        return out

    a, b = first_obs(), first_obs()
    for obs_a, obs_b in zip(a, b, strict=True):
        np.testing.assert_array_equal(obs_a, obs_b)
    assert len({obs.tobytes() for obs in a}) == 4


def test_observations_and_infos():
    env = make_metaworld_env("push-v3", max_episode_steps=120)
    space = env.observation_space
    assert space.dtype == np.float32 and space.shape == (39,)
    assert not np.any(space.low == space.high)
    env.action_space.seed(0)
    obs, _ = env.reset(seed=0)
    for _ in range(120):
        assert obs.dtype == np.float32 and space.contains(obs)
        obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
        assert isinstance(reward, float) and terminated is False
        assert isinstance(info["success"], float) and info["success"] in (0.0, 1.0)
        assert info["is_success"] == info["success"]
    assert truncated
    # the goal is hidden by default and shown with partially_observable=False
    np.testing.assert_array_equal(obs[-3:], np.zeros(3, dtype=np.float32))
    visible = make_metaworld_env("push-v3", partially_observable=False)
    assert np.any(visible.reset(seed=0)[0][-3:] != 0.0)


def test_time_limit_truncates_before_metaworld_raises():
    env = make_metaworld_env("reach-v3", max_episode_steps=30)
    env.reset(seed=0)
    truncations = [env.step(np.zeros(4, dtype=np.float32))[3] for _ in range(30)]
    assert truncations == [False] * 29 + [True]
    with pytest.raises(ValueError, match="reset"):  # MetaWorld refuses to go past its horizon
        env.step(np.zeros(4, dtype=np.float32))

    # registered ids: the TimeLimit of gym.make governs, also beyond MetaWorld's 500 steps
    env = gym.make("sb3_core/MetaWorld-reach-v3-Nominal-v0", max_episode_steps=600)
    assert env.spec is not None and env.spec.max_episode_steps == 600
    env.reset(seed=0)
    steps = 0
    truncated = False
    while not truncated:
        truncated = env.step(np.zeros(4, dtype=np.float32))[3]
        steps += 1
    assert steps == 600
    assert gym.spec("sb3_core/MetaWorld-reach-v3-Nominal-v0").max_episode_steps == 500


def test_nominal_preset_is_bit_exact():
    raw = make_metaworld_env("hammer-v3", max_episode_steps=100)
    shifted = make_metaworld_env("hammer-v3", max_episode_steps=100, preset="nominal")
    rng = np.random.default_rng(0)
    actions = rng.uniform(-1, 1, size=(150, 4)).astype(np.float32)
    for env_seed in (0, 1):
        obs_raw, _ = raw.reset(seed=env_seed)
        obs_shift, info = shifted.reset(seed=env_seed)
        assert info["shift"]["preset"] == "nominal"
        np.testing.assert_array_equal(obs_raw, obs_shift)
        for action in actions:
            out_raw = raw.step(action)
            out_shift = shifted.step(action)
            np.testing.assert_array_equal(out_raw[0], out_shift[0])
            assert out_raw[1:4] == out_shift[1:4]
            if out_raw[3]:
                break


def test_metaworld_physics_scaled_and_restored_bit_exactly():
    base = SeededMetaWorldEnv("pick-place-v3")
    model = base.unwrapped.model
    fields = ("body_mass", "body_inertia", "geom_friction", "dof_damping")
    nominal = {k: getattr(model, k).copy() for k in fields}
    env = PhysicsRandomizationWrapper(base, mass_range=(0.5, 2.0), friction_range=(0.5, 2.0), damping_range=(0.5, 2.0))
    for seed in range(25):
        xi = env.reset(seed=seed)[1]["shift"]
        for key, quantity in zip(fields, ("mass", "mass", "friction", "damping"), strict=True):
            factor = xi[f"{quantity}_scale"]
            assert factor != 1.0
            np.testing.assert_allclose(getattr(model, key), nominal[key] * factor, rtol=1e-15)
        env.step(np.zeros(4, dtype=np.float32))
    env.set_ranges()
    env.reset(seed=0)
    for key, value in nominal.items():
        assert np.array_equal(getattr(model, key), value), key
    # the scaled physics is used from the reset on
    heavy = PhysicsRandomizationWrapper(SeededMetaWorldEnv("pick-place-v3"), mass_range=(3.0, 3.0))
    assert not np.array_equal(heavy.reset(seed=0)[0], env.reset(seed=0)[0])


def test_same_seed_same_shift_on_metaworld():
    def episode(seed: int) -> tuple[dict, np.ndarray]:
        env = make_env("sb3_core/MetaWorld-soccer-v3-Shift-v0", preset="co-shift")
        obs, info = env.reset(seed=seed)
        for _ in range(20):
            obs, _, _, _, step_info = env.step(np.full(4, 0.3, dtype=np.float32))
            assert step_info["shift"] == info["shift"]
        return info["shift"], obs

    (xi_a, obs_a), (xi_b, obs_b), (xi_c, _) = episode(5), episode(5), episode(6)
    assert xi_a == xi_b and xi_a["preset"] == "co-shift"
    np.testing.assert_array_equal(obs_a, obs_b)
    assert xi_a != xi_c


@pytest.mark.parametrize("preset", PRESET_NAMES)
def test_check_env_every_preset(preset: str):
    env = make_env("sb3_core/MetaWorld-reach-v3-Nominal-v0", preset=preset)
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=".*infinity.*")
        warnings.filterwarnings("ignore", message=".*different from the unwrapped version.*")
        warnings.filterwarnings("error", message=".*not within the observation space.*")
        gym_check_env(env, skip_render_check=True)
        sb3_check_env(env)


def test_unknown_task():
    with pytest.raises(ValueError, match="reach-v3"):
        SeededMetaWorldEnv("reach-v4")


@pytest.mark.parametrize("task", METAWORLD_TASKS)
def test_episode_independent_of_history_under_shift(task: str):
    actions = np.random.default_rng(1).uniform(-1, 1, size=(40, 4)).astype(np.float32)

    def rollout(env: gym.Env) -> np.ndarray:
        out = [env.reset(seed=7)[0]]
        out += [env.step(action)[0] for action in actions]
        return np.array(out)

    fresh = rollout(make_metaworld_env(task, preset="severe"))
    used = make_metaworld_env(task, preset="severe")
    used.reset(seed=3)
    for action in np.random.default_rng(5).uniform(-1, 1, size=(200, 4)).astype(np.float32):
        used.step(action)
    np.testing.assert_array_equal(rollout(used), fresh)
