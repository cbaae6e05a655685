"""``python -m sb3_core demo``: train CORE on a shifted environment and show every gate decision.

Usage::

    python -m sb3_core demo [--env sb3_core/PendulumNoVel-Shift-v0] [--timesteps 40000] [--seed 0]
                            [--log-dir runs/demo] [--policy MlpLstmPolicy] [--eval-seeds 10]
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from typing import Any

import numpy as np


def _format_row(row: dict) -> str:
    def f(value: float | None) -> str:
        return "   n/a" if value is None else f"{value:+.3f}"

    return (
        f"{row['iteration']:>4} {row['timesteps']:>8} {row['decision']:>9} {f(row['base_score']):>8} "
        f"{f(row['total_penalty']):>8} {f(row['observed_score']):>8} {f(row['tau_yellow']):>8} "
        f"{f(row['tau_green']):>8} {row['pivot_scale']:>6.3f} {row.get('n_pairs', 0):>5} {row['reason']}"
        + (" (final decision)" if row.get("final") else "")
    )


#: The shifted pendulum lanes' entry of hyperparams/core.yml (RL-Zoo's tuned ppo_lstm settings of PendulumNoVel with
#: gSDE, CORE's chunk length, trust region, promote rule and pair noise), the demo's settings; a test keeps the two
#: in step
PENDULUM_LANE: dict[str, Any] = dict(
    n_steps=1024,
    batch_size=128,
    gamma=0.9,
    gae_lambda=0.95,
    learning_rate=1e-3,
    n_epochs=10,
    clip_range=0.2,
    ent_coef=0.0,
    use_sde=True,
    sde_sample_freq=4,
    target_kl=0.2,
    chunk_len=32,
    gate_kwargs=dict(n_seeds=4, threshold_rule="anchored", z_yellow=1.0, z_green=-1.0),
    gate_final_decision=True,
    gate_common_noise=False,
)


def pendulum_lane_kwargs() -> dict[str, Any]:
    """CORE's keyword arguments on the pendulum lane: :data:`PENDULUM_LANE` and its policy_kwargs."""
    from torch import nn

    policy_kwargs = dict(ortho_init=False, activation_fn=nn.ReLU, lstm_hidden_size=64, net_arch=dict(pi=[64], vf=[64]))
    return {**PENDULUM_LANE, "policy_kwargs": policy_kwargs}


def demo(args: argparse.Namespace) -> int:
    import torch as th
    from stable_baselines3.common.env_util import make_vec_env

    import sb3_core.envs  # noqa: F401  (registers the shifted ids)
    from sb3_core import CORE, GateLogCallback, matched_evaluate
    from sb3_core.common.callbacks import read_gate_log
    from sb3_core.common.risk import cvar

    th.set_num_threads(1)
    os.makedirs(args.log_dir, exist_ok=True)
    log_path = os.path.join(args.log_dir, "gate.jsonl")
    from stable_baselines3.common.vec_env import VecNormalize

    env = VecNormalize(make_vec_env(args.env, n_envs=4, seed=args.seed), gamma=PENDULUM_LANE["gamma"])
    model = CORE(
        args.policy,
        env,
        seed=args.seed,
        verbose=0,
        tensorboard_log=os.path.join(args.log_dir, "tb"),
        **pendulum_lane_kwargs(),
    )
    print(f"Training CORE ({args.policy}) on {args.env} for {args.timesteps} env steps (gate steps included)")
    start = time.perf_counter()
    model.learn(args.timesteps, callback=GateLogCallback(log_path), progress_bar=False)
    elapsed = time.perf_counter() - start
    rows = read_gate_log(log_path)
    print(f"\nGate decisions ({log_path}):")
    print("iter    steps  decision     base  penalty observed  tau_yel  tau_grn  pivot pairs reason")
    for row in rows:
        print(_format_row(row))
    counts = model.gate_counts
    total = max(1, sum(counts.values()))
    print(
        f"\npromote {counts['promote']}, monitor {counts['monitor']}, rollback {counts['rollback']} "
        f"(promotion rate {counts['promote'] / total:.2f}); env steps: {model.num_timesteps} "
        f"= {model.num_timesteps - model.total_gate_env_steps} training + {model.total_gate_env_steps} gate; "
        f"{elapsed:.0f} s"
    )
    seeds = list(range(10_000, 10_000 + args.eval_seeds))
    env.training = False  # the final observation statistics, frozen
    (result,) = matched_evaluate(model, args.env, seeds, deterministic=True, obs_normalizer=env.normalize_obs)
    returns = result.returns
    print(
        f"Final policy on {len(seeds)} held-out matched seeds: mean {np.mean(returns):.1f}, "
        f"worst {np.min(returns):.1f}, CVaR_40 {cvar(returns, 0.4):.1f}"
    )
    model.save(os.path.join(args.log_dir, "core_model"))
    print(f"Model saved to {os.path.join(args.log_dir, 'core_model.zip')}; tensorboard: {args.log_dir}/tb")
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m sb3_core", description=__doc__.split("\n")[0])
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("demo", help="train CORE on a shifted env and print the gate's decisions")
    p.add_argument("--env", default="sb3_core/PendulumNoVel-Shift-v0")
    p.add_argument("--policy", default="MlpLstmPolicy")
    p.add_argument("--timesteps", type=int, default=40_000)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--eval-seeds", type=int, default=10)
    p.add_argument("--log-dir", default="runs/demo")
    args = parser.parse_args(argv)
    if args.command == "demo":
        return demo(args)
    return 2


if __name__ == "__main__":
    sys.exit(main())
