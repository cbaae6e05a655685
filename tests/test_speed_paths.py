"""The speed paths compute what the plain paths compute: bit for bit where the arithmetic is the same, and to
rounding where a fused kernel reorders it."""

from __future__ import annotations

import pytest
import torch as th
from stable_baselines3.common.env_util import make_vec_env

import sb3_core.envs  # noqa: F401  (registers the lanes)
from sb3_core import CORE, TRPOU, PPOCVaR
from sb3_core.common.policies import fused_adam_kwargs

SMALL = dict(n_steps=64, batch_size=64, n_epochs=4, seed=0, policy_kwargs=dict(lstm_hidden_size=16))


def _actor_critic_parameters(model) -> list[th.Tensor]:
    return [p.detach().clone() for p in model.policy.parameters()]


def test_fused_adam_kwargs() -> None:
    assert fused_adam_kwargs(th.optim.Adam, {}) == {"fused": True}
    assert fused_adam_kwargs(th.optim.AdamW, {"eps": 1e-5}) == {"eps": 1e-5, "fused": True}
    # The user's choice of implementation stands, and other optimisers are left alone
    assert fused_adam_kwargs(th.optim.Adam, {"foreach": True}) == {"foreach": True}
    assert fused_adam_kwargs(th.optim.Adam, {"fused": False}) == {"fused": False}
    assert fused_adam_kwargs(th.optim.SGD, {"momentum": 0.9}) == {"momentum": 0.9}


@pytest.mark.parametrize("algo", [CORE, PPOCVaR, TRPOU])
def test_policies_use_fused_adam_by_default(algo) -> None:
    model = algo("MlpLstmPolicy", "Pendulum-v1", n_steps=64, seed=0, policy_kwargs=dict(lstm_hidden_size=16))
    assert model.policy.optimizer.defaults["fused"] is True
    assert model.policy.critic_optimizer.defaults["fused"] is True
    # The saved kwargs are the user's: a reload builds the default again rather than freezing a choice
    assert "fused" not in model.policy.optimizer_kwargs


@pytest.mark.parametrize("env_id", ["Pendulum-v1", "sb3_core/CartPoleNoVel-v0"])
def test_fused_adam_learns_what_the_per_tensor_loop_learns(env_id) -> None:
    runs = []
    for optimizer_kwargs in ({}, {"fused": False}):
        kwargs = {**SMALL, "policy_kwargs": dict(lstm_hidden_size=16, optimizer_kwargs=optimizer_kwargs)}
        model = CORE("MlpLstmPolicy", make_vec_env(env_id, n_envs=2, seed=0), gate=False, **kwargs)
        model.learn(64 * 2 * 4)
        runs.append(_actor_critic_parameters(model))
    # Four rollouts of 16 updates each: the two kernels round differently, by a few float32 ulps
    for fused, loop in zip(*runs, strict=True):
        assert th.allclose(fused, loop, rtol=0.0, atol=1e-6)


def test_a_fresh_candidate_shares_the_working_actors_pass(monkeypatch) -> None:
    """A candidate taken at the last update is the working actor: one forward pass serves both, and the run is
    bit-identical to one that runs the candidate's copy separately."""

    def run(share: bool) -> tuple[list[th.Tensor], dict[str, int]]:
        original = CORE._acting_policies

        def acting(self):
            policies = original(self)
            shared.append(self._candidate_is_working)
            self._candidate_is_working = self._candidate_is_working and share
            return policies

        shared: list[bool] = []
        monkeypatch.setattr(CORE, "_acting_policies", acting)
        model = CORE(
            "MlpLstmPolicy",
            make_vec_env("Pendulum-v1", n_envs=4, seed=0),
            gate_kwargs=dict(n_seeds=2),
            **SMALL,
        )
        model.learn(64 * 4 * 8)
        monkeypatch.setattr(CORE, "_acting_policies", original)
        assert any(shared)  # the shared pass was taken in some rollout
        return _actor_critic_parameters(model), dict(model.gate_counts)

    (shared_params, shared_counts), (separate_params, separate_counts) = run(True), run(False)
    assert shared_counts == separate_counts and sum(shared_counts.values()) >= 1
    for a, b in zip(shared_params, separate_params, strict=True):
        assert th.equal(a, b)


@pytest.mark.parametrize("use_sde", [False, True])
def test_unchecked_distributions_learn_what_the_checked_ones_learn(monkeypatch, use_sde) -> None:
    """Torch's argument checks only check: without them (the policy's default) a run is bit-identical, and the
    global default is left as it was."""
    from stable_baselines3.common.policies import ActorCriticPolicy

    from sb3_core.common.policies import RecurrentEnsemblePolicy

    def run() -> list[th.Tensor]:
        model = CORE(
            "MlpLstmPolicy",
            make_vec_env("Pendulum-v1", n_envs=4, seed=0),
            use_sde=use_sde,
            gate_kwargs=dict(n_seeds=2),
            **SMALL,
        )
        model.learn(64 * 4 * 4)
        return _actor_critic_parameters(model)

    unchecked = run()
    assert th.distributions.Distribution._validate_args is True
    monkeypatch.setattr(
        RecurrentEnsemblePolicy, "_get_action_dist_from_latent", ActorCriticPolicy._get_action_dist_from_latent
    )
    checked = run()
    for a, b in zip(unchecked, checked, strict=True):
        assert th.equal(a, b)


def test_the_one_step_encoder_matches_the_sequence_kernel_across_episode_starts() -> None:
    """The one-step path skips the state reset on steps that start no episode: step by step it still gives what
    the fused sequence kernel gives on each episode, for both cell types and two layers."""
    from sb3_core.common.recurrent import RecurrentEncoder

    th.manual_seed(0)
    for rnn_type in ("lstm", "gru"):
        encoder = RecurrentEncoder(3, 5, n_layers=2, rnn_type=rnn_type)
        x = th.randn(6, 2, 3)  # (time, batch, features)
        starts = th.zeros(6, 2)
        starts[0] = 1.0
        starts[3, 1] = 1.0  # env 1 starts a new episode at step 3
        state = encoder.initial_state(2)
        steps = []
        with th.no_grad():
            for t in range(6):
                out, state = encoder.step(x[t], state, starts[t])
                steps.append(out)
            outputs = th.stack(steps)
            for env, (begin, end) in ((0, (0, 6)), (1, (0, 3)), (1, (3, 6))):
                seq = x[begin:end, env].unsqueeze(0)
                mask = th.ones(1, end - begin, dtype=th.bool)
                expected = encoder.forward_sequences(seq[0], encoder.initial_state(1), mask)
                assert th.allclose(outputs[begin:end, env], expected, atol=1e-6)
