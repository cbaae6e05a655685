"""Tests of the distribution-shift wrappers (sb3_core.envs.shift) on probe and classic-control envs."""

from __future__ import annotations

import json
import warnings
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from gymnasium import spaces
from gymnasium.envs.classic_control import CartPoleEnv, PendulumEnv
from gymnasium.utils.env_checker import check_env as gym_check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env

from sb3_core.envs import (
    PRESET_NAMES,
    PRESETS,
    ActionCorruptionWrapper,
    LatencyWrapper,
    ObservationDropoutWrapper,
    PhysicsRandomizationWrapper,
    ShiftConfig,
    ShiftWrapper,
    make_shift_config,
)
from sb3_core.envs.fast_lanes import FAST_LANES, RemoveVelocityWrapper, make_fast_lane


class ProbeEnv(gym.Env):
    """Records the applied actions; observes ``1 + 0.1 * t`` in every dimension at step ``t``."""

    def __init__(self, action_space: spaces.Space | None = None, obs_low: float = -10.0, horizon: int = 50) -> None:
        self.action_space = action_space if action_space is not None else spaces.Box(-1.0, 1.0, (2,), np.float32)
        self.observation_space = spaces.Box(obs_low, 10.0, (3,), np.float32)
        self.horizon = horizon
        self.applied: list[Any] = []
        self.t = 0

    def _obs(self) -> np.ndarray:
        return np.full(3, 1.0 + 0.1 * self.t, dtype=np.float32)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict]:
        super().reset(seed=seed)
        self.t = 0
        self.applied = []
        return self._obs(), {}

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict]:
        self.applied.append(np.array(action, copy=True))
        self.t += 1
        return self._obs(), float(self.t), False, self.t >= self.horizon, {}


def box_actions(n: int, dim: int = 2) -> list[np.ndarray]:
    return [np.full(dim, 0.1 * (i + 1), dtype=np.float32) for i in range(n)]


def rollout(env: gym.Env, seed: int, actions: list[Any]) -> list[tuple]:
    obs, _ = env.reset(seed=seed)
    out = [(obs.copy(),)]
    for action in actions:
        obs, reward, terminated, truncated, _ = env.step(action)
        out.append((obs.copy(), reward, terminated, truncated))
        if terminated or truncated:
            obs, _ = env.reset()
            out.append((obs.copy(),))
    return out


def assert_rollouts_equal(a: list[tuple], b: list[tuple]) -> None:
    assert len(a) == len(b)
    for step_a, step_b in zip(a, b, strict=True):
        assert len(step_a) == len(step_b)
        assert step_a[0].dtype == step_b[0].dtype
        np.testing.assert_array_equal(step_a[0], step_b[0])
        assert step_a[1:] == step_b[1:]


# ------------------------------------------------------------------------------------------------------------------
# Latency
# ------------------------------------------------------------------------------------------------------------------


def test_action_delay_applies_neutral_then_agent_actions():
    probe = ProbeEnv()
    env = LatencyWrapper(probe, action_delay=2)
    env.reset(seed=0)
    actions = box_actions(5)
    for action in actions:
        env.step(action)
    np.testing.assert_array_equal(probe.applied[0], np.zeros(2, dtype=np.float32))
    np.testing.assert_array_equal(probe.applied[1], np.zeros(2, dtype=np.float32))
    # the third applied action is the first agent action
    for applied, action in zip(probe.applied[2:], actions, strict=False):
        np.testing.assert_array_equal(applied, action)
    # a reset drops the pending actions and refills the queue with neutral actions
    env.reset()
    env.step(actions[4])
    np.testing.assert_array_equal(probe.applied[0], np.zeros(2, dtype=np.float32))


def test_neutral_action_clipped_and_discrete():
    probe = ProbeEnv(action_space=spaces.Box(0.5, 1.0, (2,), np.float32))
    env = LatencyWrapper(probe, action_delay=1)
    env.reset(seed=0)
    env.step(np.array([0.9, 0.9], dtype=np.float32))
    np.testing.assert_array_equal(probe.applied[0], np.array([0.5, 0.5], dtype=np.float32))

    probe = ProbeEnv(action_space=spaces.Discrete(3))
    env = LatencyWrapper(probe, action_delay=1)
    env.reset(seed=0)
    env.step(2)
    env.step(1)
    assert [int(a) for a in probe.applied] == [0, 2]


def test_obs_delay():
    env = LatencyWrapper(ProbeEnv(), obs_delay=2)
    obs, info = env.reset(seed=0)
    assert obs[0] == pytest.approx(1.0)
    assert info["shift"] == {"action_delay": 0, "obs_delay": 2}
    delivered = [env.step(np.zeros(2, dtype=np.float32))[0][0] for _ in range(4)]
    # steps 1 and 2 still see the reset observation, then the observations of steps 1 and 2
    np.testing.assert_allclose(delivered, [1.0, 1.0, 1.1, 1.2], rtol=1e-6)


def test_zero_delay_is_identity():
    actions = box_actions(60)
    assert_rollouts_equal(rollout(LatencyWrapper(ProbeEnv()), 3, actions), rollout(ProbeEnv(), 3, actions))


# ------------------------------------------------------------------------------------------------------------------
# Observation dropout
# ------------------------------------------------------------------------------------------------------------------


def test_dropout_zero_p1():
    env = ObservationDropoutWrapper(ProbeEnv(), p=1.0, mode="zero")
    obs, _ = env.reset(seed=0)
    np.testing.assert_array_equal(obs, np.ones(3, dtype=np.float32))  # the reset observation is delivered
    for _ in range(5):
        obs = env.step(np.zeros(2, dtype=np.float32))[0]
        np.testing.assert_array_equal(obs, np.zeros(3, dtype=np.float32))
        assert obs.dtype == np.float32


def test_dropout_zero_clipped_into_space():
    env = ObservationDropoutWrapper(ProbeEnv(obs_low=1.0), p=1.0, mode="zero", per_dim=True)
    env.reset(seed=0)
    obs = env.step(np.zeros(2, dtype=np.float32))[0]
    np.testing.assert_array_equal(obs, np.ones(3, dtype=np.float32))
    assert env.observation_space.contains(obs)


def test_dropout_p0_is_identity():
    actions = box_actions(60)
    for mode in ("zero", "hold"):
        for per_dim in (False, True):
            env = ObservationDropoutWrapper(ProbeEnv(), p=0.0, mode=mode, per_dim=per_dim)
            assert_rollouts_equal(rollout(env, 1, actions), rollout(ProbeEnv(), 1, actions))


def test_dropout_hold():
    env = ObservationDropoutWrapper(ProbeEnv(), p=1.0, mode="hold")
    env.reset(seed=0)
    for _ in range(4):
        np.testing.assert_array_equal(env.step(np.zeros(2, dtype=np.float32))[0], np.ones(3, dtype=np.float32))

    # per dimension: each dimension is either the new value or the last delivered one
    env = ObservationDropoutWrapper(ProbeEnv(), p=0.5, mode="hold", per_dim=True)
    last, _ = env.reset(seed=0)
    n_held = n_new = 0
    for t in range(1, 40):
        obs = env.step(np.zeros(2, dtype=np.float32))[0]
        new = np.float32(1.0 + 0.1 * t)
        held = obs == last
        fresh = obs == new
        assert np.all(held | fresh)
        n_held += int(np.sum(held & ~fresh))
        n_new += int(np.sum(fresh))
        last = obs
    assert n_held > 10 and n_new > 10


def test_dropout_rate():
    env = ObservationDropoutWrapper(ProbeEnv(horizon=10_000), p=0.3, mode="zero")
    env.reset(seed=0)
    dropped = [env.step(np.zeros(2, dtype=np.float32))[0][0] == 0.0 for _ in range(2000)]
    assert np.mean(dropped) == pytest.approx(0.3, abs=0.04)


# ------------------------------------------------------------------------------------------------------------------
# Action corruption
# ------------------------------------------------------------------------------------------------------------------


def test_stuck_repeats_previous_action():
    probe = ProbeEnv()
    env = ActionCorruptionWrapper(probe, p_stuck=1.0)
    env.reset(seed=0)
    actions = box_actions(6)
    for action in actions:
        env.step(action)
    # the first command goes through, then the actuator is stuck on it
    for applied in probe.applied:
        np.testing.assert_array_equal(applied, actions[0])

    probe = ProbeEnv(action_space=spaces.Discrete(4))
    env = ActionCorruptionWrapper(probe, p_stuck=1.0)
    env.reset(seed=0)
    for action in (3, 1, 2, 0):
        env.step(action)
    assert [int(a) for a in probe.applied] == [3, 3, 3, 3]


def test_noise_is_clipped_inside_space():
    space = spaces.Box(np.array([-1.0, 0.0], dtype=np.float32), np.array([1.0, 2.0], dtype=np.float32))
    probe = ProbeEnv(action_space=space, horizon=1000)
    env = ActionCorruptionWrapper(probe, noise_std=5.0)
    env.reset(seed=0)
    action = np.array([0.9, 1.9], dtype=np.float32)
    for _ in range(200):
        env.step(action)
    applied = np.array(probe.applied)
    assert applied.dtype == np.float32
    assert np.all(applied >= space.low) and np.all(applied <= space.high)
    assert np.any(applied[:, 0] == 1.0) and np.any(applied[:, 0] == -1.0)  # clipped at both ends
    assert not np.any(np.all(applied == action, axis=1))


def test_noise_scale_and_random_actions():
    probe = ProbeEnv(horizon=10_000)
    env = ActionCorruptionWrapper(probe, noise_std=0.01)
    env.reset(seed=0)
    for _ in range(2000):
        env.step(np.zeros(2, dtype=np.float32))
    # std relative to the half-width (1.0) of the space
    assert np.std(np.array(probe.applied)) == pytest.approx(0.01, rel=0.1)

    probe = ProbeEnv(action_space=spaces.Discrete(3), horizon=10_000)
    env = ActionCorruptionWrapper(probe, noise_std=1.0)  # noise is ignored for Discrete actions
    env.reset(seed=0)
    for _ in range(50):
        env.step(2)
    assert all(int(a) == 2 for a in probe.applied)

    env = ActionCorruptionWrapper(probe, p_random=1.0)
    env.reset(seed=0)
    for _ in range(300):
        env.step(2)
    counts = np.bincount([int(a) for a in probe.applied], minlength=3)
    assert np.all(counts > 60)


def test_corruption_zero_is_identity():
    actions = box_actions(60)
    probe = ProbeEnv()
    assert_rollouts_equal(rollout(ActionCorruptionWrapper(probe), 2, actions), rollout(ProbeEnv(), 2, actions))
    assert all(applied is not action for applied, action in zip(probe.applied, actions, strict=False))


# ------------------------------------------------------------------------------------------------------------------
# Physics
# ------------------------------------------------------------------------------------------------------------------


def test_pendulum_physics_scaled_and_restored():
    base = PendulumEnv()
    env = PhysicsRandomizationWrapper(base, mass_range=(0.5, 2.0), length_range=(0.5, 2.0))
    masses = set()
    for seed in range(20):
        _, info = env.reset(seed=seed)
        xi = info["shift"]
        assert set(xi) == {"mass_scale", "length_scale"}
        assert 0.5 <= xi["mass_scale"] <= 2.0
        assert base.m == 1.0 * xi["mass_scale"] and base.l == 1.0 * xi["length_scale"]
        masses.add(base.m)
        env.step(np.array([0.5], dtype=np.float32))
    assert len(masses) == 20
    env.set_ranges()
    _, info = env.reset(seed=0)
    assert (base.m, base.l, base.g) == (1.0, 1.0, 10.0)
    assert info["shift"] == {"mass_scale": 1.0, "length_scale": 1.0}


def test_cartpole_physics_scaled_derived_and_restored():
    base = CartPoleEnv()
    nominal = {k: getattr(base, k) for k in ("masscart", "masspole", "length", "total_mass", "polemass_length")}
    env = PhysicsRandomizationWrapper(base, mass_range=(0.5, 2.0), length_range=(0.5, 2.0))
    for seed in range(10):
        _, info = env.reset(seed=seed)
        f_mass, f_length = info["shift"]["mass_scale"], info["shift"]["length_scale"]
        assert f_mass != 1.0 and f_length != 1.0
        assert base.masscart == nominal["masscart"] * f_mass
        assert base.masspole == nominal["masspole"] * f_mass
        assert base.length == nominal["length"] * f_length
        assert base.total_mass == base.masspole + base.masscart
        assert base.polemass_length == base.masspole * base.length
    env.set_ranges((1.0, 1.0), length_range=(1.0, 1.0))
    env.reset(seed=3)
    assert {k: getattr(base, k) for k in nominal} == nominal


def test_mujoco_physics_scaled_and_restored_bit_exactly():
    pytest.importorskip("mujoco")
    raw = gym.make("InvertedPendulum-v5")
    model = raw.unwrapped.model
    nominal = {k: getattr(model, k).copy() for k in ("body_mass", "body_inertia", "geom_friction", "dof_damping")}
    env = PhysicsRandomizationWrapper(raw, mass_range=(0.7, 1.4), friction_range=(0.7, 1.4), damping_range=(0.5, 2.0))
    for seed in range(30):
        _, info = env.reset(seed=seed)
        xi = info["shift"]
        assert set(xi) == {"mass_scale", "friction_scale", "damping_scale"}
        np.testing.assert_allclose(model.body_mass, nominal["body_mass"] * xi["mass_scale"], rtol=1e-15)
        np.testing.assert_allclose(model.body_inertia, nominal["body_inertia"] * xi["mass_scale"], rtol=1e-15)
        np.testing.assert_allclose(model.geom_friction, nominal["geom_friction"] * xi["friction_scale"], rtol=1e-15)
        np.testing.assert_allclose(model.dof_damping, nominal["dof_damping"] * xi["damping_scale"], rtol=1e-15)
        assert not np.array_equal(model.body_mass, nominal["body_mass"])
        for _ in range(3):
            env.step(env.action_space.sample())
    env.set_ranges()
    env.reset(seed=0)
    for key, value in nominal.items():
        assert np.array_equal(getattr(model, key), value), key


def test_physics_changes_dynamics():
    def final_obs(mass_range: tuple[float, float]) -> np.ndarray:
        env = PhysicsRandomizationWrapper(RemoveVelocityWrapper(PendulumEnv()), mass_range=mass_range)
        env.reset(seed=0)
        for _ in range(20):
            obs = env.step(np.array([1.0], dtype=np.float32))[0]
        return obs

    assert not np.allclose(final_obs((1.0, 1.0)), final_obs((3.0, 3.0)))


def test_physics_unsupported_env_raises():
    with pytest.raises(ValueError, match="mass_range"):
        PhysicsRandomizationWrapper(ProbeEnv(), mass_range=(0.5, 2.0))
    with pytest.raises(ValueError, match="friction_range"):
        PhysicsRandomizationWrapper(PendulumEnv(), friction_range=(0.5, 2.0))
    # trivial ranges are fine anywhere, and non-strict ignores unsupported quantities
    PhysicsRandomizationWrapper(ProbeEnv())
    env = PhysicsRandomizationWrapper(PendulumEnv(), mass_range=(0.5, 2.0), friction_range=(0.5, 2.0), strict=False)
    assert set(env.reset(seed=0)[1]["shift"]) == {"mass_scale", "length_scale"}
    with pytest.warns(UserWarning, match="cannot be randomised"):
        ShiftWrapper(ProbeEnv(), "moderate")


# ------------------------------------------------------------------------------------------------------------------
# ShiftWrapper, xi and seeding
# ------------------------------------------------------------------------------------------------------------------


@pytest.mark.parametrize("lane", FAST_LANES)
def test_nominal_is_bit_exact(lane: str):
    raw = make_fast_lane(lane, preset=None, max_episode_steps=100)
    shifted = make_fast_lane(lane, preset="nominal", max_episode_steps=100)
    assert isinstance(shifted.env, ShiftWrapper) and isinstance(shifted.env.env, RemoveVelocityWrapper)
    raw.action_space.seed(0)
    actions = [raw.action_space.sample() for _ in range(250)]
    assert_rollouts_equal(rollout(shifted, 42, actions), rollout(raw, 42, actions))


def test_nominal_xi_and_step_infos():
    env = ShiftWrapper(ProbeEnv(), "nominal")
    _, info = env.reset(seed=0)
    xi = info["shift"]
    assert xi["preset"] == "nominal" and xi["action_delay"] == 0 and xi["mass_scale"] == 1.0
    _, _, _, _, step_info = env.step(np.zeros(2, dtype=np.float32))
    assert step_info["shift"] == xi and step_info["shift"] is not xi


def test_xi_same_seed_same_shift_different_seed_different():
    def xi_of(seed: int) -> dict:
        env = make_fast_lane("PendulumNoVel", "moderate")
        _, info = env.reset(seed=seed)
        step_xi = [env.step(env.action_space.sample())[4]["shift"] for _ in range(3)]
        assert all(x == info["shift"] for x in step_xi)
        return info["shift"]

    xi = xi_of(7)
    assert xi == xi_of(7)
    assert xi != xi_of(8)
    assert json.loads(json.dumps(xi)) == xi
    assert all(isinstance(v, int | float | str) and not isinstance(v, bool) for v in xi.values())
    assert xi["preset"] == "moderate"
    assert len({json.dumps(xi_of(seed)) for seed in range(10)}) == 10


def test_xi_matches_applied_parameters():
    env = ShiftWrapper(PendulumEnv(), "severe")
    for seed in range(5):
        xi = env.reset(seed=seed)[1]["shift"]
        assert env.latency is not None and env.dropout is not None and env.corruption is not None
        assert env.latency.action_delay == xi["action_delay"] and env.latency.obs_delay == xi["obs_delay"]
        assert env.dropout.p == xi["dropout_p"] and env.dropout.mode == xi["dropout_mode"] == "hold"
        assert env.corruption.noise_std == xi["noise_std"] and env.corruption.p_stuck == xi["p_stuck"]
        assert env.unwrapped.m == xi["mass_scale"] and env.unwrapped.l == xi["length_scale"]
        assert xi["friction_scale"] == 1.0  # not applicable to Pendulum
        cfg = PRESETS["severe"]
        assert cfg.action_delay[0] <= xi["action_delay"] <= cfg.action_delay[1]
        assert cfg.mass_range[0] <= xi["mass_scale"] <= cfg.mass_range[1]


def test_unseeded_reset_continues_the_stream():
    def sequence() -> list[str]:
        env = make_fast_lane("CartPoleNoVel", "moderate")
        out = [json.dumps(env.reset(seed=11)[1]["shift"])]
        out += [json.dumps(env.reset()[1]["shift"]) for _ in range(3)]
        return out

    first = sequence()
    assert first == sequence()
    assert len(set(first)) == 4


def test_wrapper_streams_are_independent():
    # The physics draw of a seed does not depend on the other wrappers around it
    alone = PhysicsRandomizationWrapper(PendulumEnv(), mass_range=(0.8, 1.25), length_range=(0.9, 1.1))
    composed = ShiftWrapper(PendulumEnv(), "moderate")
    for seed in (0, 5, 123):
        xi_alone = alone.reset(seed=seed)[1]["shift"]
        xi_composed = composed.reset(seed=seed)[1]["shift"]
        assert xi_alone["mass_scale"] == xi_composed["mass_scale"]
        assert xi_alone["length_scale"] == xi_composed["length_scale"]


def test_common_random_numbers_across_presets():
    # For a seed, every preset places each parameter at the same relative position of its range
    def positions(preset: str, seed: int) -> list[float]:
        cfg = PRESETS[preset]
        xi = ShiftWrapper(PendulumEnv(), preset).reset(seed=seed)[1]["shift"]
        linear = [(xi[f] - getattr(cfg, f)[0]) / (getattr(cfg, f)[1] - getattr(cfg, f)[0]) for f in ("noise_std",)]
        low, high = cfg.mass_range
        return [*linear, (np.log(xi["mass_scale"]) - np.log(low)) / (np.log(high) - np.log(low))]

    for seed in range(5):
        reference = positions("mild", seed)
        for preset in ("moderate", "severe", "co-shift"):
            np.testing.assert_allclose(positions(preset, seed), reference, rtol=1e-9)
    xi_moderate = ShiftWrapper(PendulumEnv(), "moderate").reset(seed=3)[1]["shift"]
    xi_severe = ShiftWrapper(PendulumEnv(), "severe").reset(seed=3)[1]["shift"]
    assert (xi_severe["dropout_p"] - 0.1) / 0.1 == pytest.approx(xi_moderate["dropout_p"] / 0.1)


@pytest.mark.parametrize("preset", PRESET_NAMES)
@pytest.mark.parametrize("lane", FAST_LANES)
def test_outputs_stay_in_spaces(lane: str, preset: str):
    env = make_fast_lane(lane, preset, max_episode_steps=60)
    inner = env.unwrapped
    applied = []
    original_step = inner.step

    def recording_step(action: Any) -> Any:
        applied.append(action)
        return original_step(action)

    inner.step = recording_step
    env.action_space.seed(0)
    obs, _ = env.reset(seed=0)
    for _ in range(300):
        assert env.observation_space.contains(obs)
        obs, _, terminated, truncated, _ = env.step(env.action_space.sample())
        if terminated or truncated:
            obs, _ = env.reset()
    assert all(inner.action_space.contains(np.asarray(a, dtype=inner.action_space.dtype)) for a in applied)


@pytest.mark.parametrize("preset", PRESET_NAMES)
@pytest.mark.parametrize("lane", FAST_LANES)
def test_check_env_every_preset(lane: str, preset: str):
    env = gym.make(f"sb3_core/{lane}-v0", preset=preset)
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=".*symmetric and normalized.*")
        warnings.filterwarnings("ignore", message=".*different from the unwrapped version.*")
        warnings.filterwarnings("error", message=".*not within the observation space.*")
        gym_check_env(env, skip_render_check=True)
        sb3_check_env(env)


@pytest.mark.parametrize(
    "wrapper",
    [
        lambda e: LatencyWrapper(e, action_delay=2, obs_delay=1),
        lambda e: ObservationDropoutWrapper(e, p=0.5, mode="hold", per_dim=True),
        lambda e: ObservationDropoutWrapper(e, p=0.5, mode="zero"),
        lambda e: ActionCorruptionWrapper(e, noise_std=0.2, p_random=0.1, p_stuck=0.1),
        lambda e: PhysicsRandomizationWrapper(e, mass_range=(0.5, 2.0), length_range=(0.8, 1.2)),
    ],
    ids=["latency", "dropout-hold", "dropout-zero", "corruption", "physics"],
)
def test_check_env_each_wrapper(wrapper: Any):
    for lane in FAST_LANES:
        env = wrapper(make_fast_lane(lane, preset=None))
        with warnings.catch_warnings():
            warnings.filterwarnings("ignore", message=".*symmetric and normalized.*")
            warnings.filterwarnings("ignore", message=".*different from the unwrapped version.*")
            gym_check_env(env, skip_render_check=True)
            sb3_check_env(env)


# ------------------------------------------------------------------------------------------------------------------
# Config validation and presets
# ------------------------------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("action_delay", -1),
        ("action_delay", (2, 1)),
        ("obs_delay", 1.5),
        ("obs_delay", (0, -2)),
        ("dropout_p", 1.5),
        ("dropout_p", (-0.1, 0.2)),
        ("p_random", (0.0, 1.1)),
        ("p_stuck", (0.5, 0.2)),
        ("noise_std", -0.1),
        ("noise_std", (0.0, float("inf"))),
        ("mass_range", (1.2, 0.8)),
        ("friction_range", (0.0, 1.0)),
        ("damping_range", (-1.0, 1.0)),
        ("length_range", "long"),
        ("dropout_mode", "drop"),
    ],
)
def test_bad_config_names_the_field(field: str, value: Any):
    with pytest.raises(ValueError, match=field):
        ShiftConfig(**{field: value})
    with pytest.raises(ValueError, match=field):
        make_shift_config({"preset": "mild", field: value})


@pytest.mark.parametrize(
    ("factory", "field"),
    [
        (lambda e: LatencyWrapper(e, action_delay=-1), "action_delay"),
        (lambda e: LatencyWrapper(e, obs_delay=-3), "obs_delay"),
        (lambda e: ObservationDropoutWrapper(e, p=1.2), "p"),
        (lambda e: ObservationDropoutWrapper(e, p=0.1, mode="nan"), "mode"),
        (lambda e: ActionCorruptionWrapper(e, noise_std=-1.0), "noise_std"),
        (lambda e: ActionCorruptionWrapper(e, p_random=2.0), "p_random"),
        (lambda e: ActionCorruptionWrapper(e, p_stuck=-0.5), "p_stuck"),
        (lambda e: PhysicsRandomizationWrapper(e, mass_range=(2.0, 1.0)), "mass_range"),
        (lambda e: PhysicsRandomizationWrapper(e, length_range=(0.0, 1.0)), "length_range"),
    ],
)
def test_bad_wrapper_arguments_name_the_field(factory: Any, field: str):
    with pytest.raises(ValueError, match=f"^{field}:"):
        factory(PendulumEnv())


def test_unknown_preset_lists_the_known_ones():
    with pytest.raises(ValueError, match="extreme") as excinfo:
        make_shift_config("extreme")
    for name in PRESET_NAMES:
        assert name in str(excinfo.value)
    with pytest.raises(ValueError, match="known presets"):
        ShiftWrapper(PendulumEnv(), "extreme")
    with pytest.raises(ValueError, match="mass_scale"):
        make_shift_config({"mass_scale": 2.0})


def test_make_shift_config():
    assert make_shift_config(None) is PRESETS["nominal"]
    assert make_shift_config("CoShift") is PRESETS["co-shift"]
    assert make_shift_config(PRESETS["mild"]) is PRESETS["mild"]
    custom = make_shift_config({"preset": "moderate", "mass_range": [1.0, 1.0], "action_delay": 3})
    assert custom.mass_range == (1.0, 1.0) and custom.action_delay == (3, 3) and custom.name == "custom"
    assert custom.obs_delay == PRESETS["moderate"].obs_delay
    assert make_shift_config({"preset": "severe"}) == PRESETS["severe"]
    assert PRESETS["nominal"].is_nominal and not PRESETS["mild"].is_nominal
    assert json.loads(json.dumps(PRESETS["severe"].to_dict()))["mass_range"] == [0.6, 1.6]
    with pytest.raises(dataclasses_frozen_error()):
        PRESETS["mild"].action_delay = (0, 0)  # type: ignore[misc]


def dataclasses_frozen_error() -> type[Exception]:
    import dataclasses

    return dataclasses.FrozenInstanceError


def test_presets_grow_in_severity():
    order = [PRESETS[name] for name in PRESET_NAMES]
    for weaker, stronger in zip(order, order[1:], strict=False):
        for field in ("action_delay", "obs_delay", "dropout_p", "noise_std", "p_random", "p_stuck"):
            assert getattr(weaker, field)[1] <= getattr(stronger, field)[1], (stronger.name, field)
        for quantity, (low, high) in stronger.physics_ranges.items():
            weak_low, weak_high = weaker.physics_ranges[quantity]
            assert low <= weak_low and high >= weak_high, (stronger.name, quantity)
    coshift = PRESETS["co-shift"]
    assert coshift.has_latency and coshift.has_dropout and coshift.has_action_corruption and coshift.has_physics
    assert all(getattr(coshift, f)[0] > 0 for f in ("action_delay", "obs_delay", "dropout_p", "noise_std", "p_stuck"))
