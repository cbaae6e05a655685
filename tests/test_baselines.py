"""PPO-CVaR and TRPO-U, and the behaviour they share with CORE: learning, persistence, determinism, validation and
the SB3 surface. Tiny budgets and fixed seeds keep the file fast."""

from __future__ import annotations

import copy
import glob
import os
from collections.abc import Iterator
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from gymnasium import spaces
from stable_baselines3.common.callbacks import CheckpointCallback, EvalCallback
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.evaluation import evaluate_policy
from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecNormalize
from toy_envs import TwoArmedBandit, safe_arm_probability

from sb3_core import CORE, TRPOU, PPOCVaR
from sb3_core.common.base import RiskAwareOnPolicyAlgorithm
from sb3_core.trpo_u import trpo_u as trpo_u_module

PENDULUM = "Pendulum-v1"
CARTPOLE = "CartPole-v1"
ALGOS = [CORE, PPOCVaR, TRPOU]


@pytest.fixture(autouse=True, scope="module")
def one_thread() -> Iterator[None]:
    # Tiny networks: intra-op threads only add overhead (and oversubscribe a busy machine)
    n_threads = th.get_num_threads()
    th.set_num_threads(1)
    yield
    th.set_num_threads(n_threads)


def fast_kwargs(algo: type[RiskAwareOnPolicyAlgorithm], **overrides: Any) -> dict[str, Any]:
    """Small rollouts and networks; CORE with short, cheap gate episodes."""
    kwargs: dict[str, Any] = dict(n_steps=64, batch_size=64, seed=0, policy_kwargs=dict(rnn_hidden_size=16))
    if algo is CORE:
        kwargs.update(n_epochs=2, gate_horizon=20, gate_kwargs=dict(n_seeds=2))
    elif algo is PPOCVaR:
        kwargs.update(n_epochs=2)
    else:
        kwargs.update(n_critic_updates=2)
    kwargs.update(overrides)
    return kwargs


def actor_params(model: RiskAwareOnPolicyAlgorithm) -> list[th.Tensor]:
    return [p.detach().clone() for p in model.policy.actor_parameters()]


def all_params(model: RiskAwareOnPolicyAlgorithm) -> list[th.Tensor]:
    return [p.detach().clone() for p in model.policy.parameters()]


def assert_same(a: list[th.Tensor], b: list[th.Tensor]) -> None:
    assert len(a) == len(b)
    assert all(th.equal(x, y) for x, y in zip(a, b, strict=True))


class DictObservation(gym.ObservationWrapper):
    """CartPole's observation split into a Dict (for the ``MultiInput`` policies)."""

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        half = spaces.Box(-np.inf, np.inf, (2,), np.float32)
        self.observation_space = spaces.Dict({"position": half, "velocity": half})

    def observation(self, observation: np.ndarray) -> dict[str, np.ndarray]:
        return {"position": observation[::2].astype(np.float32), "velocity": observation[1::2].astype(np.float32)}


class Exploding(gym.Env):
    observation_space = spaces.Box(-1, 1, (2,), np.float32)
    action_space = spaces.Box(-1, 1, (1,), np.float32)

    def reset(self, *, seed: int | None = None, options: dict | None = None) -> Any:
        raise AssertionError("the environment must not be touched")

    def step(self, action: Any) -> Any:
        raise AssertionError("the environment must not be touched")


# ---------------------------------------------------------------------- common behaviour
@pytest.mark.parametrize("env_id", [PENDULUM, CARTPOLE])
@pytest.mark.parametrize("policy", ["MlpLstmPolicy", "MlpGruPolicy", "MlpPolicy"])
@pytest.mark.parametrize("algo", ALGOS)
def test_learn_and_predict(algo: type[RiskAwareOnPolicyAlgorithm], policy: str, env_id: str) -> None:
    model = algo(policy, env_id, **fast_kwargs(algo))
    model.learn(64)
    assert model.num_timesteps >= 64
    env = gym.make(env_id)
    obs, _ = env.reset(seed=0)
    action, state = model.predict(obs, state=None, episode_start=np.array([True]), deterministic=True)
    assert env.action_space.contains(action.astype(env.action_space.dtype))
    if policy == "MlpPolicy":
        assert state is None
    else:
        assert state is not None and state[0].shape[1] == 1
        # The state carries the history: feed it back
        action, _ = model.predict(obs, state=state, episode_start=np.array([False]), deterministic=True)
        assert env.action_space.contains(action.astype(env.action_space.dtype))


@pytest.mark.parametrize("policy", ["MlpLstmPolicy", "MlpPolicy"])
@pytest.mark.parametrize("algo", ALGOS)
def test_save_load_round_trip(algo: type[RiskAwareOnPolicyAlgorithm], policy: str, tmp_path) -> None:
    model = algo(policy, PENDULUM, **fast_kwargs(algo))
    model.learn(64)
    path = tmp_path / "model.zip"
    model.save(path)
    loaded = algo.load(path, env=gym.make(PENDULUM))
    assert type(loaded) is algo
    assert_same(all_params(model), all_params(loaded))
    obs = np.stack([gym.make(PENDULUM).reset(seed=s)[0] for s in range(3)])
    state_a = state_b = None
    starts = np.ones(3, dtype=bool)
    for _ in range(3):
        a1, state_a = model.predict(obs, state=state_a, episode_start=starts, deterministic=True)
        a2, state_b = loaded.predict(obs, state=state_b, episode_start=starts, deterministic=True)
        np.testing.assert_array_equal(a1, a2)
        if policy == "MlpPolicy":
            assert state_a is None and state_b is None
        else:
            for s1, s2 in zip(state_a, state_b, strict=True):
                np.testing.assert_array_equal(s1, s2)
        starts = np.zeros(3, dtype=bool)
    # Training goes on from the loaded model
    loaded.learn(64, reset_num_timesteps=False)
    assert loaded.num_timesteps > model.num_timesteps


def test_save_load_keeps_algorithm_settings(tmp_path) -> None:
    ppo = PPOCVaR("MlpPolicy", PENDULUM, **fast_kwargs(PPOCVaR, clip_range=0.1, target_kl=0.03, cvar_lambda=2.0))
    ppo.save(tmp_path / "ppo.zip")
    loaded_ppo = PPOCVaR.load(tmp_path / "ppo.zip")
    assert loaded_ppo.clip_range(1.0) == 0.1 and loaded_ppo.target_kl == 0.03 and loaded_ppo.cvar_lambda == 2.0
    trpo = TRPOU("MlpPolicy", PENDULUM, **fast_kwargs(TRPOU, target_kl=0.02, cg_max_steps=5, uncertainty_coef=0.3))
    trpo.save(tmp_path / "trpo.zip")
    loaded_trpo = TRPOU.load(tmp_path / "trpo.zip")
    assert (loaded_trpo.target_kl, loaded_trpo.cg_max_steps, loaded_trpo.uncertainty_coef) == (0.02, 5, 0.3)
    assert loaded_trpo.n_critic_updates == 2


@pytest.mark.parametrize("algo", ALGOS)
def test_same_seed_same_parameters(algo: type[RiskAwareOnPolicyAlgorithm]) -> None:
    def run(seed: int) -> list[th.Tensor]:
        model = algo("MlpLstmPolicy", CARTPOLE, **fast_kwargs(algo, seed=seed))
        model.learn(128)
        return all_params(model)

    first = run(0)
    assert_same(first, run(0))
    assert any(not th.equal(a, b) for a, b in zip(first, run(1), strict=True))


@pytest.mark.parametrize("algo", ALGOS)
def test_vec_normalize_subproc_and_callbacks(algo: type[RiskAwareOnPolicyAlgorithm], tmp_path) -> None:
    venv = VecNormalize(make_vec_env(PENDULUM, n_envs=2, seed=0, vec_env_cls=SubprocVecEnv))
    eval_env = VecNormalize(make_vec_env(PENDULUM, n_envs=1, seed=1), training=False, norm_reward=False)
    try:
        model = algo("MlpLstmPolicy", venv, **fast_kwargs(algo))
        callbacks = [
            EvalCallback(eval_env, n_eval_episodes=1, eval_freq=64, log_path=str(tmp_path / "eval"), verbose=0),
            CheckpointCallback(64, str(tmp_path / "ckpt"), save_vecnormalize=True),
        ]
        model.learn(256, callback=callbacks)
        assert model.get_vec_normalize_env() is venv
        assert os.path.exists(tmp_path / "eval" / "evaluations.npz")
        assert glob.glob(str(tmp_path / "ckpt" / "rl_model_*_steps.zip"))
        assert glob.glob(str(tmp_path / "ckpt" / "rl_model_vecnormalize_*_steps.pkl"))
        mean_reward, _ = evaluate_policy(model, eval_env, n_eval_episodes=1)
        assert np.isfinite(mean_reward)
    finally:
        venv.close()
        eval_env.close()


@pytest.mark.filterwarnings("ignore:rich is experimental")
@pytest.mark.parametrize("algo", ALGOS)
def test_tensorboard_and_progress_bar(algo: type[RiskAwareOnPolicyAlgorithm], tmp_path) -> None:
    model = algo("MlpPolicy", PENDULUM, tensorboard_log=str(tmp_path), **fast_kwargs(algo))
    model.learn(64, progress_bar=True)
    assert glob.glob(str(tmp_path / f"{algo.__name__}_1" / "events.out.tfevents.*"))


@pytest.mark.parametrize("algo", ALGOS)
def test_set_env_and_a_different_number_of_envs(algo: type[RiskAwareOnPolicyAlgorithm], tmp_path) -> None:
    model = algo("MlpLstmPolicy", PENDULUM, **fast_kwargs(algo))
    model.learn(64)
    model.set_env(make_vec_env(PENDULUM, n_envs=1, seed=3))
    model.learn(64, reset_num_timesteps=False)
    two_envs = make_vec_env(PENDULUM, n_envs=2, seed=4)
    # SB3's contract: set_env keeps the number of envs; load(path, env) changes it
    with pytest.raises(AssertionError, match="number of environments"):
        model.set_env(two_envs)
    model.save(tmp_path / "model.zip")
    loaded = algo.load(tmp_path / "model.zip", env=two_envs)
    loaded.learn(128, reset_num_timesteps=False)
    assert loaded.n_envs == 2 and loaded.rollout_buffer.n_envs == 2
    assert loaded._last_rnn_states is not None and loaded._last_rnn_states.pi[0].shape[1] == 2


COMMON_INVALID = [
    (dict(cvar_alpha=0.0), "cvar_alpha"),
    (dict(cvar_alpha=1.5), "cvar_alpha"),
    (dict(cvar_lambda=-1.0), "cvar_lambda"),
    (dict(n_steps=60), "chunk_len"),
    (dict(batch_size=0), "batch_size"),
    (dict(cvar_estimator="quantile"), "cvar_estimator"),
    (dict(gamma=0.0), "gamma"),
    (dict(bootstrap="jackknife"), "bootstrap"),
    (dict(uncertainty_clip=0.0), "uncertainty_clip"),
    (dict(policy_kwargs=dict(n_ensemble=1)), "n_ensemble"),
]
INVALID = [
    *[(algo, kwargs, name) for algo in ALGOS for kwargs, name in COMMON_INVALID],
    (PPOCVaR, dict(clip_range=0.0), "clip_range"),
    (PPOCVaR, dict(target_kl=0.0), "target_kl"),
    (PPOCVaR, dict(n_epochs=0), "n_epochs"),
    (PPOCVaR, dict(ent_coef=-0.1), "ent_coef"),
    (TRPOU, dict(target_kl=0.0), "target_kl"),
    (TRPOU, dict(target_kl=float("inf")), "target_kl"),
    (TRPOU, dict(uncertainty_coef=-0.1), "uncertainty_coef"),
    (TRPOU, dict(cg_max_steps=0), "cg_max_steps"),
    (TRPOU, dict(cg_damping=-0.1), "cg_damping"),
    (TRPOU, dict(line_search_shrinking_factor=0.0), "line_search_shrinking_factor"),
    (TRPOU, dict(line_search_shrinking_factor=1.0), "line_search_shrinking_factor"),
    (TRPOU, dict(line_search_max_iter=0), "line_search_max_iter"),
    (TRPOU, dict(n_critic_updates=0), "n_critic_updates"),
    (TRPOU, dict(sub_sampling_factor=0), "sub_sampling_factor"),
]


@pytest.mark.parametrize(
    "algo, kwargs, name", INVALID, ids=[f"{algo.__name__}-{name}-{i}" for i, (algo, _, name) in enumerate(INVALID)]
)
def test_invalid_settings_raise_before_any_step(
    algo: type[RiskAwareOnPolicyAlgorithm], kwargs: dict[str, Any], name: str
) -> None:
    with pytest.raises(ValueError, match=name):
        algo("MlpLstmPolicy", Exploding(), **{**dict(n_steps=64, batch_size=64), **kwargs})


@pytest.mark.parametrize("algo, poison", [(PPOCVaR, "ent_coef"), (TRPOU, "uncertainty_coef")])
def test_nonfinite_update_is_rolled_back(algo: type[RiskAwareOnPolicyAlgorithm], poison: str) -> None:
    model = algo("MlpLstmPolicy", PENDULUM, **fast_kwargs(algo))
    model.learn(64)
    before = all_params(model)
    setattr(model, poison, float("nan"))  # poisons the actor loss
    model.learn(64, reset_num_timesteps=False)
    assert model.nonfinite_events == 1
    # Actor and critic are back to their state before the update
    assert_same(before, all_params(model))


# ---------------------------------------------------------------------- TRPO-U
class TrainSpy:
    """Wraps ``model.train``: the exact mean KL over the whole rollout and the logged values of every update."""

    def __init__(self, model: TRPOU) -> None:
        self.model = model
        self.train = model.train
        self.records: list[dict[str, float]] = []
        model.train = self  # type: ignore[method-assign]

    def __call__(self) -> None:
        reference = self.model._distribution_params()
        actor_before = actor_params(self.model)
        self.train()
        logged = self.model.logger.name_to_value
        self.records.append(
            dict(
                kl=self.model._rollout_kl(reference)[0],
                logged_kl=logged["train/kl_divergence_loss"],
                success=logged["train/is_line_search_success"],
                moved=float(
                    any(not th.equal(a, b) for a, b in zip(actor_before, actor_params(self.model), strict=True))
                ),
            )
        )


@pytest.mark.parametrize(
    "policy, env_id", [("MlpLstmPolicy", CARTPOLE), ("MlpGruPolicy", PENDULUM), ("MlpPolicy", PENDULUM)]
)
def test_trpou_kl_within_target_after_every_update(policy: str, env_id: str) -> None:
    # CartPole's short episodes start inside chunks: the recurrent Fisher-vector product resets states mid-chunk
    model = TRPOU(policy, env_id, **fast_kwargs(TRPOU, n_steps=128, target_kl=0.005))
    spy = TrainSpy(model)
    model.learn(5 * 128)
    assert len(spy.records) == 5
    for record in spy.records:
        assert record["kl"] <= model.target_kl
        assert record["logged_kl"] == pytest.approx(record["kl"], rel=1e-4, abs=1e-7)
        assert record["moved"] == record["success"]
    assert any(record["success"] for record in spy.records)


def test_trpou_failed_line_search_leaves_actor_bit_identical(monkeypatch: pytest.MonkeyPatch) -> None:
    model = TRPOU("MlpLstmPolicy", PENDULUM, **fast_kwargs(TRPOU))
    model.learn(64)
    actor_before, critic_before = actor_params(model), [p.detach().clone() for p in model.policy.critic_parameters()]
    solver = trpo_u_module.conjugate_gradient_solver

    # Search downhill: no step size can improve the surrogate
    def downhill(*args: Any, **kwargs: Any) -> th.Tensor:
        return -solver(*args, **kwargs)

    monkeypatch.setattr(trpo_u_module, "conjugate_gradient_solver", downhill)
    spy = TrainSpy(model)
    model.learn(128, reset_num_timesteps=False)
    assert [record["success"] for record in spy.records] == [0.0, 0.0]
    assert all(record["logged_kl"] == 0.0 for record in spy.records)
    assert_same(actor_before, actor_params(model))
    # The critic keeps learning
    assert any(not th.equal(a, b) for a, b in zip(critic_before, model.policy.critic_parameters(), strict=True))


def test_trpou_sub_sampling_keeps_whole_sequences() -> None:
    model = TRPOU("MlpLstmPolicy", CARTPOLE, **fast_kwargs(TRPOU, sub_sampling_factor=3))
    model.learn(64)
    buffer = model.rollout_buffer
    full = next(iter(buffer.get_sequences(None, shuffle=False)))
    sub = next(iter(buffer.get_sequences(None, shuffle=False, subsample=3)))
    lengths = buffer.layout.lengths
    offsets = np.concatenate([[0], np.cumsum(lengths)])
    kept = range(0, len(lengths), 3)
    assert sub.sequence_mask.shape[0] == len(kept)
    sub_offset = 0
    for i, seq in enumerate(kept):
        rows = slice(offsets[seq], offsets[seq + 1])
        sub_rows = slice(sub_offset, sub_offset + lengths[seq])
        sub_offset += lengths[seq]
        assert th.equal(sub.observations[sub_rows], full.observations[rows])
        assert th.equal(sub.advantages[sub_rows], full.advantages[rows])
        assert all(th.equal(s[:, i], f[:, seq]) for s, f in zip(sub.rnn_states.pi, full.rnn_states.pi, strict=True))


def test_trpou_does_not_touch_the_actor_optimizer() -> None:
    model = TRPOU("MlpPolicy", CARTPOLE, **fast_kwargs(TRPOU))
    model.learn(128)
    assert not model.policy.optimizer.state_dict()["state"]
    assert model.policy.critic_optimizer.state_dict()["state"]


# ---------------------------------------------------------------------- PPO-CVaR
@pytest.mark.parametrize("seed", [0, 1])
@pytest.mark.parametrize("cvar_lambda, safe", [(3.0, True), (0.0, False)])
def test_ppo_cvar_prefers_the_safe_arm_only_when_risk_averse(cvar_lambda: float, safe: bool, seed: int) -> None:
    model = PPOCVaR(
        "MlpPolicy",
        TwoArmedBandit(),
        n_steps=64,
        batch_size=64,
        n_epochs=4,
        learning_rate=3e-3,
        cvar_alpha=0.4,
        cvar_lambda=cvar_lambda,
        seed=seed,
    )
    model.learn(1024)
    p_safe = safe_arm_probability(model)
    assert p_safe > 0.8 if safe else p_safe < 0.2


def test_ppo_cvar_logs_uncertainty_and_commits_every_update() -> None:
    model = PPOCVaR("MlpLstmPolicy", PENDULUM, **fast_kwargs(PPOCVaR))
    before = actor_params(model)
    model.learn(64)
    logged = copy.copy(model.logger.name_to_value)
    assert np.isfinite(logged["train/uncertainty"]) and logged["train/uncertainty"] >= 0
    assert "train/clip_range" in logged and "risk/cvar_alpha" in logged
    assert any(not th.equal(a, b) for a, b in zip(before, model.policy.actor_parameters(), strict=True))


@pytest.mark.parametrize("algo, extra", [(PPOCVaR, {}), (TRPOU, dict(sub_sampling_factor=2))])
def test_dict_observations(algo: type[RiskAwareOnPolicyAlgorithm], extra: dict[str, Any]) -> None:
    model = algo("MultiInputLstmPolicy", DictObservation(gym.make(CARTPOLE)), **fast_kwargs(algo, **extra))
    model.learn(128)
    action, state = model.predict(model.env.reset(), deterministic=True)
    assert action.shape == (1,) and state is not None


def test_baselines_accept_dummy_vec_env_with_several_envs() -> None:
    for algo in (PPOCVaR, TRPOU):
        model = algo("MlpGruPolicy", DummyVecEnv([lambda: gym.make(CARTPOLE)] * 3), **fast_kwargs(algo))
        model.learn(3 * 64)
        assert model.num_timesteps == 3 * 64


def test_trpo_u_load_takes_new_critic_updates(tmp_path) -> None:
    model = TRPOU("MlpLstmPolicy", PENDULUM, **fast_kwargs(TRPOU))
    model.save(tmp_path / "trpo.zip")
    loaded = TRPOU.load(tmp_path / "trpo.zip", n_critic_updates=3)
    assert loaded.n_critic_updates == 3 and loaded.n_epochs == 3
