"""Optuna samplers of CORE, PPO-CVaR and TRPO-U for RL-Zoo's ``-optimize``.

Same signature as the zoo's samplers in ``rl_zoo3.hyperparams_opt``: ``(trial, n_actions, n_envs,
additional_args) -> constructor kwargs``. Each sampler draws trial parameters, then maps them with the matching
converter (``convert_*_params``, registered in ``HYPERPARAMS_CONVERTER`` so that ``--trial-id`` can rebuild
the hyperparameters of a stored trial). Parameter names with a dot go into a nested dict: ``gate_kwargs.n_seeds``
becomes ``gate_kwargs={"n_seeds": ...}``, ``policy_kwargs.n_ensemble`` becomes ``policy_kwargs={...}``.

Rollout sizes are powers of two: ``n_steps`` (>= 64) is then a multiple of every sampled ``chunk_len`` (8 or 16),
and ``batch_size`` is a power of two in ``[chunk_len, n_steps]`` (whole chunks, never more than a rollout).
"""

from __future__ import annotations

from typing import Any

import optuna
from torch import nn

__all__ = [
    "NET_ARCHS",
    "convert_core_params",
    "convert_ppo_cvar_params",
    "convert_trpo_u_params",
    "sample_core_params",
    "sample_ppo_cvar_params",
    "sample_trpo_u_params",
]

#: Named actor / critic head sizes (after the recurrent encoder).
NET_ARCHS: dict[str, dict[str, list[int]]] = {
    "tiny": {"pi": [64], "vf": [64]},
    "small": {"pi": [64, 64], "vf": [64, 64]},
    "medium": {"pi": [256, 256], "vf": [256, 256]},
}
ACTIVATIONS: dict[str, type[nn.Module]] = {"tanh": nn.Tanh, "relu": nn.ReLU}


def _convert_common(sampled: dict[str, Any]) -> dict[str, Any]:
    """Map the shared trial parameters to constructor kwargs (``*_pow`` sizes, ``one_minus_*``, nested keys)."""
    params = dict(sampled)
    out: dict[str, Any] = {}
    for name in ("gamma", "gae_lambda"):
        if f"one_minus_{name}" in params:
            out[name] = 1.0 - params.pop(f"one_minus_{name}")
    n_steps = 2 ** params.pop("n_steps_pow") if "n_steps_pow" in params else None
    if n_steps is not None:
        out["n_steps"] = n_steps
    if "batch_size_pow" in params:
        batch_size = 2 ** params.pop("batch_size_pow")
        chunk_len = int(params.get("chunk_len", 8))
        if n_steps is not None:
            # A minibatch is whole chunks, never more than a rollout (n_envs >= 1 rollouts of n_steps)
            batch_size = min(batch_size, n_steps)
        out["batch_size"] = max(batch_size, chunk_len)
    policy_kwargs: dict[str, Any] = {}
    if "net_arch" in params:
        policy_kwargs["net_arch"] = NET_ARCHS[params.pop("net_arch")]
    if "activation_fn" in params:
        policy_kwargs["activation_fn"] = ACTIVATIONS[params.pop("activation_fn")]
    nested: dict[str, dict[str, Any]] = {"policy_kwargs": policy_kwargs}
    for name in sorted(params):
        if "." in name:
            outer, inner = name.split(".", 1)
            nested.setdefault(outer, {})[inner] = params.pop(name)
    out.update(params)
    out.update({name: value for name, value in nested.items() if value})
    return out


def convert_core_params(sampled: dict[str, Any]) -> dict[str, Any]:
    """Trial parameters of :func:`sample_core_params` -> CORE constructor kwargs.

    :param sampled: ``trial.params``
    :return: the kwargs
    """
    return _convert_common(sampled)


def convert_ppo_cvar_params(sampled: dict[str, Any]) -> dict[str, Any]:
    """Trial parameters of :func:`sample_ppo_cvar_params` -> PPOCVaR constructor kwargs."""
    return _convert_common(sampled)


def convert_trpo_u_params(sampled: dict[str, Any]) -> dict[str, Any]:
    """Trial parameters of :func:`sample_trpo_u_params` -> TRPOU constructor kwargs."""
    return _convert_common(sampled)


def _finish(trial: optuna.Trial, kwargs: dict[str, Any]) -> dict[str, Any]:
    """Show the derived values in the study (as the zoo's samplers do) and return the kwargs."""
    for name in ("gamma", "gae_lambda", "n_steps", "batch_size"):
        if name in kwargs:
            trial.set_user_attr(name, kwargs[name])
    return kwargs


def _sample_rollout(trial: optuna.Trial, chunk_lens: tuple[int, ...] = (8, 16, 32)) -> dict[str, Any]:
    """Rollout and optimiser parameters shared by the three algorithms."""
    return {
        "learning_rate": trial.suggest_float("learning_rate", 1e-5, 3e-3, log=True),
        "n_steps_pow": trial.suggest_int("n_steps_pow", 6, 11),
        "batch_size_pow": trial.suggest_int("batch_size_pow", 5, 10),
        "chunk_len": trial.suggest_categorical("chunk_len", list(chunk_lens)),
        "one_minus_gamma": trial.suggest_float("one_minus_gamma", 1e-4, 0.1, log=True),
        "one_minus_gae_lambda": trial.suggest_float("one_minus_gae_lambda", 1e-3, 0.1, log=True),
        "max_grad_norm": trial.suggest_float("max_grad_norm", 0.3, 2.0),
    }


def _sample_policy(trial: optuna.Trial) -> dict[str, Any]:
    """Recurrent encoder, heads and bootstrap ensemble size (Eq. 2)."""
    return {
        "net_arch": trial.suggest_categorical("net_arch", list(NET_ARCHS)),
        "activation_fn": trial.suggest_categorical("activation_fn", list(ACTIVATIONS)),
        "policy_kwargs.lstm_hidden_size": trial.suggest_categorical("policy_kwargs.lstm_hidden_size", [32, 64, 128]),
        "policy_kwargs.n_ensemble": trial.suggest_categorical("policy_kwargs.n_ensemble", [3, 5, 8]),
    }


def _sample_cvar(trial: optuna.Trial, max_lambda: float = 2.0) -> dict[str, Any]:
    """The CVaR objective of Eq. 1: tail level alpha and weight lambda."""
    return {
        "cvar_alpha": trial.suggest_float("cvar_alpha", 0.05, 1.0),
        "cvar_lambda": trial.suggest_float("cvar_lambda", 0.0, max_lambda),
    }


def _sample_gate(trial: optuna.Trial) -> dict[str, Any]:
    """The matched-seed gate: how often, how many seeds, which threshold rule and its constants."""
    params: dict[str, Any] = {
        "gate_every": trial.suggest_categorical("gate_every", [1, 2, 4]),
        "gate_kwargs.n_seeds": trial.suggest_categorical("gate_kwargs.n_seeds", [2, 4, 8]),
        "gate_seed_refresh": trial.suggest_categorical("gate_seed_refresh", ["always", "promote"]),
        "monitor_mode": trial.suggest_categorical("monitor_mode", ["keep", "blend"]),
        # Paired mode: whether a rollback restarts the working actor from theta_k
        "rollback_mode": trial.suggest_categorical("rollback_mode", ["keep", "restart"]),
        # Paired mode: whether the incumbent's side of the pairs trains the actor
        "train_on_incumbent": trial.suggest_categorical("train_on_incumbent", [True, False]),
    }
    rule = trial.suggest_categorical("gate_kwargs.threshold_rule", ["anchored", "adaptive"])
    params["gate_kwargs.threshold_rule"] = rule
    if rule == "anchored":
        # Proposition 1: rollback below -z_yellow SE, promote from z_green SE (z_green >= -z_yellow holds)
        params["gate_kwargs.z_yellow"] = trial.suggest_float("gate_kwargs.z_yellow", 0.0, 2.0)
        params["gate_kwargs.z_green"] = trial.suggest_float("gate_kwargs.z_green", 0.0, 1.5)
    else:
        # Eqs. 8-9: quantile level, spread weight and hysteresis width of the adaptive thresholds
        params["gate_kwargs.q"] = trial.suggest_float("gate_kwargs.q", 0.5, 0.95)
        params["gate_kwargs.eta"] = trial.suggest_float("gate_kwargs.eta", 0.0, 0.5)
        params["gate_kwargs.delta"] = trial.suggest_float("gate_kwargs.delta", 0.0, 1.0)
    if params["monitor_mode"] == "blend":
        params["blend_coef"] = trial.suggest_float("blend_coef", 0.1, 0.9)
    return params


def sample_core_params(
    trial: optuna.Trial, n_actions: int, n_envs: int, additional_args: dict[str, Any]
) -> dict[str, Any]:
    """Sampler of CORE's hyperparameters: rollout, PPO epochs and clipping, trust region epsilon, CVaR (alpha,
    lambda), uncertainty penalty beta, ensemble size and the gate (frequency, seeds, threshold rule, monitor mode).

    :param trial: the Optuna trial
    :param n_actions: action dimension (unused, the zoo's signature)
    :param n_envs: number of training envs (unused)
    :param additional_args: the zoo's extra arguments (unused)
    :return: CORE constructor kwargs
    """
    sampled = {
        **_sample_rollout(trial),
        "n_epochs": trial.suggest_categorical("n_epochs", [3, 5, 10, 20]),
        "clip_range": trial.suggest_categorical("clip_range", [0.1, 0.2, 0.3]),
        "target_kl": trial.suggest_float("target_kl", 3e-3, 0.1, log=True),
        "uncertainty_coef": trial.suggest_float("uncertainty_coef", 1e-3, 0.5, log=True),
        **_sample_cvar(trial),
        **_sample_policy(trial),
        **_sample_gate(trial),
    }
    return _finish(trial, convert_core_params(sampled))


def sample_ppo_cvar_params(
    trial: optuna.Trial, n_actions: int, n_envs: int, additional_args: dict[str, Any]
) -> dict[str, Any]:
    """Sampler of PPO-CVaR: rollout, PPO epochs, clipping, entropy bonus, CVaR (alpha, lambda), network sizes.

    :param trial: the Optuna trial
    :param n_actions: action dimension (unused)
    :param n_envs: number of training envs (unused)
    :param additional_args: the zoo's extra arguments (unused)
    :return: PPOCVaR constructor kwargs
    """
    sampled = {
        **_sample_rollout(trial),
        "n_epochs": trial.suggest_categorical("n_epochs", [3, 5, 10, 20]),
        "clip_range": trial.suggest_categorical("clip_range", [0.1, 0.2, 0.3]),
        "ent_coef": trial.suggest_float("ent_coef", 1e-8, 0.05, log=True),
        **_sample_cvar(trial),
        **_sample_policy(trial),
    }
    return _finish(trial, convert_ppo_cvar_params(sampled))


def sample_trpo_u_params(
    trial: optuna.Trial, n_actions: int, n_envs: int, additional_args: dict[str, Any]
) -> dict[str, Any]:
    """Sampler of TRPO-U: rollout, critic epochs, conjugate-gradient steps, KL radius, uncertainty penalty beta,
    CVaR weight (0 keeps the mean objective), network sizes.

    :param trial: the Optuna trial
    :param n_actions: action dimension (unused)
    :param n_envs: number of training envs (unused)
    :param additional_args: the zoo's extra arguments (unused)
    :return: TRPOU constructor kwargs
    """
    sampled = {
        **_sample_rollout(trial),
        "n_critic_updates": trial.suggest_int("n_critic_updates", 5, 30),
        "cg_max_steps": trial.suggest_int("cg_max_steps", 5, 30),
        "target_kl": trial.suggest_float("target_kl", 1e-3, 0.1, log=True),
        "uncertainty_coef": trial.suggest_float("uncertainty_coef", 1e-3, 0.5, log=True),
        **_sample_cvar(trial, max_lambda=1.0),
        **_sample_policy(trial),
    }
    return _finish(trial, convert_trpo_u_params(sampled))
