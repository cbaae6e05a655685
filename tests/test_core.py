"""CORE: invariants of Algorithm 1, validation, determinism, persistence and the SB3 surface."""

from __future__ import annotations

import copy
import json

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from gymnasium import spaces
from recorders import Recorder
from toy_envs import TwoArmedBandit, safe_arm_probability

from sb3_core import CORE, GateLogCallback, StopOnRollbacksCallback
from sb3_core.common.callbacks import read_gate_log
from sb3_core.common.gate import get_gate_profile
from sb3_core.common.matched import run_matched_episodes, trajectory_uncertainty

PENDULUM = "Pendulum-v1"
FAST = dict(n_steps=64, batch_size=64, n_epochs=2, seed=0, policy_kwargs=dict(rnn_hidden_size=16))
# Short gate episodes keep each decision cheap in tests
# (fresh seeds at every decision, so that each one costs the same: 2 x 2 seeds x 20 steps)
FAST_GATE = dict(gate_mode="separate", gate_horizon=20, gate_kwargs=dict(n_seeds=2), gate_seed_refresh="always")


def actor_snapshot(model: CORE) -> tuple[list[th.Tensor], dict]:
    # state_dict() holds references to the live tensors: copy them
    return [p.detach().clone() for p in model.policy.actor_parameters()], copy.deepcopy(
        model.policy.optimizer.state_dict()
    )


def assert_optimizer_states_equal(a: dict, b: dict) -> None:
    assert a["param_groups"] == b["param_groups"]
    assert a["state"].keys() == b["state"].keys()
    for key in a["state"]:
        for name, value in a["state"][key].items():
            other = b["state"][key][name]
            if isinstance(value, th.Tensor):
                assert th.equal(value, other), name
            else:
                assert value == other


@pytest.mark.parametrize("policy", ["MlpLstmPolicy", "MlpGruPolicy", "MlpPolicy"])
def test_aliases_learn_and_predict(policy: str) -> None:
    model = CORE(policy, PENDULUM, **FAST, **FAST_GATE)
    model.learn(200)
    env = gym.make(PENDULUM)
    obs, _ = env.reset(seed=0)
    action, state = model.predict(obs, state=None, episode_start=np.array([True]), deterministic=True)
    assert action.shape == env.action_space.shape
    if policy == "MlpPolicy":
        assert state is None
    else:
        assert state is not None and state[0].shape[1] == 1


def test_gru_alias_is_the_paper_encoder() -> None:
    model = CORE("MlpGruPolicy", PENDULUM, n_steps=64, batch_size=64, seed=0, _init_setup_model=True)
    encoder = model.policy.actor_encoder
    assert encoder.rnn_type == "gru" and encoder.n_layers == 2 and encoder.hidden_size == 128
    assert model.policy.net_arch == [256, 256]
    assert model.chunk_len == 32


def test_discrete_actions() -> None:
    model = CORE("MlpLstmPolicy", "CartPole-v1", **FAST, **FAST_GATE)
    model.learn(200)
    action, _ = model.predict(np.zeros(4, np.float32), deterministic=True)
    assert int(action) in (0, 1)


@pytest.mark.parametrize(
    "kwargs, name",
    [
        (dict(cvar_alpha=0.0), "cvar_alpha"),
        (dict(cvar_alpha=1.5), "cvar_alpha"),
        (dict(cvar_lambda=-1.0), "cvar_lambda"),
        (dict(uncertainty_coef=-0.1), "uncertainty_coef"),
        (dict(target_kl=0.0), "target_kl"),
        (dict(policy_kwargs=dict(n_ensemble=1)), "n_ensemble"),
        (dict(gate_kwargs=dict(n_seeds=0)), "n_seeds"),
        (dict(gate_kwargs=dict(warmup=20, window=12)), "warm-up"),
        (dict(gate_kwargs=dict(threshold_rule="anchored", z_yellow=-1.0, z_green=-2.0)), "z_green"),
        (dict(gate_profile="nope"), "gate profile"),
        (dict(gate_kwargs=dict(bogus=1)), "bogus"),
        (dict(n_steps=60), "chunk_len"),
        (dict(monitor_mode="maybe"), "monitor_mode"),
        (dict(pivot_factor=0.0), "pivot_factor"),
        (dict(gate_every=0), "gate_every"),
        (dict(max_behaviour_weight=0.0), "max_behaviour_weight"),
        (dict(gate_mode="replay"), "gate_mode"),
    ],
)
def test_invalid_settings_raise_before_any_step(kwargs: dict, name: str) -> None:
    class Exploding(gym.Env):
        observation_space = spaces.Box(-1, 1, (2,), np.float32)
        action_space = spaces.Box(-1, 1, (1,), np.float32)

        def reset(self, *, seed=None, options=None):
            raise AssertionError("the environment must not be touched")

        def step(self, action):
            raise AssertionError("the environment must not be touched")

    with pytest.raises(ValueError, match=name):
        CORE("MlpLstmPolicy", Exploding(), **{**dict(n_steps=64, batch_size=64), **kwargs})


def test_unsupported_action_space() -> None:
    class MultiBin(gym.Env):
        observation_space = spaces.Box(-1, 1, (2,), np.float32)
        action_space = spaces.MultiBinary(3)

    with pytest.raises(ValueError):
        CORE("MlpLstmPolicy", MultiBin(), n_steps=64, batch_size=64)


def test_rollback_leaves_actor_and_optimizer_bit_identical() -> None:
    # First promote everything (anchor far below any score) so that Adam has a state to protect
    model = CORE(
        "MlpLstmPolicy",
        PENDULUM,
        **FAST,
        gate_mode="separate",
        gate_horizon=20,
        gate_kwargs=dict(n_seeds=2, threshold_rule="anchored", anchor=-1e9),
    )
    model.learn(64)
    assert model.gate_counts["promote"] == 1 and model.policy.optimizer.state_dict()["state"]
    # Then an anchor far above any improvement: tau_yellow = anchor - SE > every score -> always rollback
    model.gate_profile = get_gate_profile(model.gate_profile, anchor=1e9)
    params, opt = actor_snapshot(model)
    recorder = Recorder()
    model.learn(128, callback=recorder, reset_num_timesteps=False)
    assert recorder.records and all(r.decision == "rollback" for r in recorder.records)
    for before, after in zip(params, model.policy.actor_parameters(), strict=True):
        assert th.equal(before, after)
    assert_optimizer_states_equal(opt, model.policy.optimizer.state_dict())
    # The pivot rule tightened and is bounded
    # One promotion relaxed the scale to its cap of 1; every rollback since multiplied it by pivot_factor
    expected = max(model.pivot_min_scale, model.pivot_factor ** model.gate_counts["rollback"])
    assert model.pivot_scale == pytest.approx(expected, rel=1e-12)


def test_promote_commits_exactly_the_candidate(monkeypatch: pytest.MonkeyPatch) -> None:
    model = CORE(
        "MlpLstmPolicy",
        PENDULUM,
        **FAST,
        gate_mode="separate",
        gate_horizon=20,
        gate_kwargs=dict(n_seeds=2, threshold_rule="anchored", anchor=-1e9),
    )
    candidates = []
    original = CORE._enforce_trust_region

    def spy(self, *args, **kwargs):
        out = original(self, *args, **kwargs)
        candidates.append([p.detach().clone() for p in self.policy.actor_parameters()])
        return out

    monkeypatch.setattr(CORE, "_enforce_trust_region", spy)
    before = [p.detach().clone() for p in model.policy.actor_parameters()]
    recorder = Recorder()
    model.learn(64, callback=recorder)
    assert [r.decision for r in recorder.records] == ["promote"]
    after = list(model.policy.actor_parameters())
    assert any(not th.equal(a, b) for a, b in zip(before, after, strict=True))
    for cand, p in zip(candidates[-1], after, strict=True):
        assert th.equal(cand, p)


def test_trust_region_bound_holds_after_every_update() -> None:
    # A large step size forces backtracking
    model = CORE("MlpLstmPolicy", PENDULUM, **{**FAST, "n_epochs": 8}, learning_rate=3e-2, target_kl=0.01, gate=False)
    recorder = Recorder()
    model.learn(640, callback=recorder)
    assert len(recorder.records) == 10
    assert all(r.kl <= r.kl_bound + 1e-9 for r in recorder.records)
    assert any(r.backtracks > 0 for r in recorder.records)


def test_nonfinite_update_is_rolled_back() -> None:
    model = CORE("MlpLstmPolicy", PENDULUM, **FAST, **FAST_GATE)
    model.learn(64)
    params, opt = actor_snapshot(model)
    model.uncertainty_coef = float("nan")  # poisons the actor loss
    recorder = Recorder()
    model.learn(64, callback=recorder, reset_num_timesteps=False)
    assert [(r.decision, r.reason) for r in recorder.records] == [("rollback", "nonfinite")]
    assert model.nonfinite_events == 1
    for before, after in zip(params, model.policy.actor_parameters(), strict=True):
        assert th.equal(before, after)
    assert all(bool(th.isfinite(p).all()) for p in model.policy.parameters())


def test_same_seed_same_run() -> None:
    def run():
        recorder = Recorder()
        model = CORE("MlpLstmPolicy", PENDULUM, **FAST, **FAST_GATE)
        model.learn(640, callback=recorder)
        return [(r.decision, r.observed_score) for r in recorder.records], [
            p.detach() for p in model.policy.parameters()
        ]

    decisions_a, params_a = run()
    decisions_b, params_b = run()
    assert decisions_a == decisions_b
    assert all(th.equal(a, b) for a, b in zip(params_a, params_b, strict=True))


@pytest.mark.parametrize("gate_mode", ["paired", "separate"])
def test_without_a_gate_gate_every_changes_nothing(gate_mode: str) -> None:
    # The sweep's no-gate ablations count gate_every as inert (Method.inert): the runs must be the same
    def run(gate_every: int) -> list[th.Tensor]:
        model = CORE("MlpLstmPolicy", PENDULUM, **FAST, gate=False, gate_mode=gate_mode, gate_every=gate_every)
        model.learn(384)
        return [p.detach() for p in model.policy.parameters()]

    assert all(th.equal(a, b) for a, b in zip(run(1), run(3), strict=True))


def test_budget_parity_counts_gate_steps() -> None:
    recorder = Recorder()
    model = CORE("MlpLstmPolicy", PENDULUM, **FAST, **FAST_GATE)
    model.learn(64, callback=recorder)
    (record,) = recorder.records
    # 2 policies x 2 seeds x 20 steps of gate episodes, on top of 64 rollout steps
    assert record.gate_env_steps == 80
    assert model.num_timesteps == 64 + 80 == record.timesteps
    assert record.train_env_steps == 64
    off = CORE("MlpLstmPolicy", PENDULUM, **FAST, **FAST_GATE, gate_counts_budget=False)
    off.learn(64)
    assert off.num_timesteps == 64 and off.total_gate_env_steps == 80


def test_gate_log_callback_writes_json_lines(tmp_path) -> None:
    path = tmp_path / "run" / "gate.jsonl"
    model = CORE("MlpLstmPolicy", PENDULUM, **FAST, **FAST_GATE)
    model.learn(3 * 144, callback=GateLogCallback(path))  # 3 x (64 rollout + 80 gate steps)
    rows = [json.loads(line) for line in path.read_text().splitlines()]
    assert len(rows) == 3
    for row in rows:
        assert row["decision"] in ("promote", "monitor", "rollback")
        assert row["observed_score"] == pytest.approx(row["base_score"] - row["total_penalty"])
        assert row["tau_yellow"] <= row["tau_green"]
    assert read_gate_log(path) == rows
    # A torn last line (a killed run) is skipped
    with open(path, "a") as fh:
        fh.write('{"iteration": 4, "deci')
    assert read_gate_log(path) == rows


def test_gate_hook_can_stop_training() -> None:
    model = CORE(
        "MlpLstmPolicy",
        PENDULUM,
        **FAST,
        gate_mode="separate",
        gate_horizon=20,
        gate_kwargs=dict(n_seeds=2, threshold_rule="anchored", anchor=1e9),
    )
    model.learn(10_000, callback=StopOnRollbacksCallback(max_consecutive=2))
    assert sum(model.gate_counts.values()) == 2


def test_save_load_midrun_keeps_gate_state(tmp_path) -> None:
    model = CORE("MlpLstmPolicy", PENDULUM, **FAST, **FAST_GATE)
    model.learn(320)
    path = tmp_path / "core.zip"
    model.save(path)
    loaded = CORE.load(path, env=gym.make(PENDULUM))
    assert loaded.gate_window.values() == model.gate_window.values()
    assert loaded.pivot_scale == model.pivot_scale
    assert loaded.gate_counts == model.gate_counts
    assert loaded.gate_iteration == model.gate_iteration
    assert loaded.total_gate_env_steps == model.total_gate_env_steps
    assert loaded.gate_profile == model.gate_profile
    obs = np.stack([gym.make(PENDULUM).reset(seed=s)[0] for s in range(3)])
    starts = np.ones(3, dtype=bool)
    a1, s1 = model.predict(obs, episode_start=starts, deterministic=True)
    a2, s2 = loaded.predict(obs, episode_start=starts, deterministic=True)
    np.testing.assert_array_equal(a1, a2)
    np.testing.assert_array_equal(s1[0], s2[0])
    # Continue training from the loaded model
    loaded.learn(2 * 144, reset_num_timesteps=False)
    assert loaded.gate_iteration == model.gate_iteration + 2
    assert sum(loaded.gate_counts.values()) == sum(model.gate_counts.values()) + 2


def test_recorded_trajectories_reproduce_the_online_uncertainty() -> None:
    model = CORE("MlpLstmPolicy", PENDULUM, **FAST, **FAST_GATE)
    model.learn(64)
    envs = [gym.make(PENDULUM) for _ in range(3)]
    episodes = run_matched_episodes(model.policy, envs, [5, 6, 7], horizon=30, record_trajectories=True)
    offline = trajectory_uncertainty(model.policy, episodes, model.uncertainty_clip)
    np.testing.assert_allclose(offline, episodes.uncertainty, rtol=1e-4, atol=1e-7)
    batched = run_matched_episodes(model.policy, envs, [5, 6, 7], horizon=30, uncertainty="offline")
    np.testing.assert_allclose(batched.uncertainty, episodes.uncertainty, rtol=1e-4, atol=1e-7)
    np.testing.assert_array_equal(batched.returns, episodes.returns)


def test_cached_incumbent_halves_gate_steps_after_a_rollback() -> None:
    recorder = Recorder()
    model = CORE(
        "MlpLstmPolicy",
        PENDULUM,
        **FAST,
        gate_mode="separate",
        gate_horizon=20,
        gate_seed_refresh="promote",
        gate_kwargs=dict(n_seeds=2, threshold_rule="anchored", anchor=1e9),
    )
    model.learn(3 * 144, callback=recorder)
    assert [r.decision for r in recorder.records][:3] == ["rollback"] * 3
    # 2 seeds x 20 steps per side; from the second decision on only the candidate is run
    assert [r.gate_env_steps for r in recorder.records][:3] == [80, 40, 40]
    assert recorder.records[1].seeds == recorder.records[0].seeds
    assert recorder.records[1].incumbent_mean_return == recorder.records[0].incumbent_mean_return


@pytest.mark.parametrize("cvar_lambda, safe", [(3.0, True), (0.0, False)])
def test_core_cvar_objective_prefers_the_safe_arm_only_when_risk_averse(cvar_lambda: float, safe: bool) -> None:
    # The gate judges candidates on the mean return, so it is off here: this checks the objective of Eq. 1
    model = CORE(
        "MlpPolicy",
        TwoArmedBandit(),
        n_steps=64,
        batch_size=64,
        n_epochs=4,
        learning_rate=3e-3,
        cvar_alpha=0.4,
        cvar_lambda=cvar_lambda,
        gate=False,
        seed=0,
        target_kl=0.1,
    )
    model.learn(1024)
    p_safe = safe_arm_probability(model)
    assert p_safe > 0.8 if safe else p_safe < 0.2


def test_pivot_rule_is_bounded_and_relaxes_after_promotions() -> None:
    model = CORE(
        "MlpLstmPolicy",
        PENDULUM,
        **FAST,
        gate_mode="separate",
        gate_horizon=20,
        pivot_factor=0.5,
        pivot_min_scale=0.25,
        pivot_relax=2.0,
        learning_rate=1e-3,
        gate_seed_refresh="always",
        gate_kwargs=dict(n_seeds=2, threshold_rule="anchored", anchor=1e9),
    )
    recorder = Recorder()
    model.learn(4 * 144, callback=recorder)
    # Rollbacks: 1 -> 0.5 -> 0.25 -> 0.25 (bounded); learning rate and epsilon follow the scale
    assert [r.pivot_scale for r in recorder.records] == [0.5, 0.25, 0.25, 0.25]
    assert [r.kl_bound for r in recorder.records] == [model.target_kl * s for s in (1.0, 0.5, 0.25, 0.25)]
    # (the actor's optimiser was restored with the incumbent; each update sets the pivoted rate before it starts)
    assert model.policy.critic_optimizer.param_groups[0]["lr"] == pytest.approx(1e-3 * 0.25)
    model.gate_profile = get_gate_profile(model.gate_profile, anchor=-1e9)
    model.learn(2 * 144, callback=recorder, reset_num_timesteps=False)
    assert [r.decision for r in recorder.records[4:]] == ["promote", "promote"]
    assert [r.pivot_scale for r in recorder.records[4:]] == [0.5, 1.0]


def test_every_gate_decision_reaches_tensorboard(tmp_path) -> None:
    event_accumulator = pytest.importorskip("tensorboard.backend.event_processing.event_accumulator")
    model = CORE("MlpLstmPolicy", PENDULUM, **FAST, **FAST_GATE, tensorboard_log=str(tmp_path))
    model.learn(3 * 144)
    (run,) = [p for p in tmp_path.iterdir() if p.is_dir()]
    events = event_accumulator.EventAccumulator(str(run))
    events.Reload()
    assert len(events.Scalars("gate/observed_score")) == 3 == sum(model.gate_counts.values())
    for tag in ("gate/tau_yellow", "gate/tau_green", "gate/promotion_rate", "gate/total_env_steps"):
        assert len(events.Scalars(tag)) == 3


def test_load_with_another_gate_profile(tmp_path) -> None:
    model = CORE("MlpLstmPolicy", PENDULUM, **FAST, **FAST_GATE)
    model.learn(3 * 144)
    model.save(tmp_path / "core.zip")
    loaded = CORE.load(
        tmp_path / "core.zip", env=gym.make(PENDULUM), gate_profile="paper", gate_kwargs=dict(window=2, warmup=1)
    )
    assert loaded.gate_profile.name == "paper" and loaded.gate_profile.window == 2
    assert loaded.gate_window.values() == model.gate_window.values()[-2:]
    recorder = Recorder()
    loaded.learn(144, callback=recorder, reset_num_timesteps=False)
    assert recorder.records[0].profile == "paper" and recorder.records[0].n_pairs == 8
