"""Training throughput of CORE against sb3-contrib's RecurrentPPO and SB3's PPO, side by side in one run.

Shifted MetaWorld reach-v3, 4 environments, 512 steps per environment per rollout, 10 epochs, minibatches of
256, recurrent hidden size 64 for both recurrent methods (PPO: its default MLP), one torch thread. CORE's
figure counts its gate steps (they are environment steps, and count against its budget). Methods run in
interleaved rounds so that machine noise hits all of them alike; the ratios are per round, then medians.

    python benchmarks/core_speed.py [--rollouts 2] [--rounds 2] [--env sb3_core/MetaWorld-reach-v3-Shift-v0]
"""

from __future__ import annotations

import argparse
import platform
import time
import warnings

import numpy as np


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--env", default="sb3_core/MetaWorld-reach-v3-Shift-v0")
    parser.add_argument("--rollouts", type=int, default=2, help="rollouts of 4 x 512 steps per method and round")
    parser.add_argument("--rounds", type=int, default=2)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    warnings.filterwarnings("ignore")

    import sb3_contrib
    import stable_baselines3
    import torch as th
    from sb3_contrib import RecurrentPPO
    from stable_baselines3 import PPO
    from stable_baselines3.common.env_util import make_vec_env

    import sb3_core
    import sb3_core.envs  # noqa: F401
    from sb3_core import CORE

    th.set_num_threads(1)
    n_envs, n_steps = 4, 512
    budget = args.rollouts * n_envs * n_steps
    common = dict(n_steps=n_steps, batch_size=256, n_epochs=10, seed=args.seed, verbose=0)
    methods = {
        "CORE": lambda env: CORE("MlpLstmPolicy", env, policy_kwargs=dict(lstm_hidden_size=64), **common),
        # The same without the gate: training steps only (gate steps are cheaper than training steps)
        "CORE no gate": lambda env: CORE(
            "MlpLstmPolicy", env, gate=False, policy_kwargs=dict(lstm_hidden_size=64), **common
        ),
        "RecurrentPPO": lambda env: RecurrentPPO(
            "MlpLstmPolicy", env, policy_kwargs=dict(lstm_hidden_size=64), **common
        ),
        "PPO": lambda env: PPO("MlpPolicy", env, **common),
    }
    rates: dict[str, list[float]] = {name: [] for name in methods}
    extra: dict[str, str] = {}
    for _ in range(args.rounds):
        for name, build in methods.items():
            env = make_vec_env(args.env, n_envs=n_envs, seed=args.seed)
            model = build(env)
            start = time.perf_counter()
            model.learn(budget)
            elapsed = time.perf_counter() - start
            rates[name].append(model.num_timesteps / elapsed)
            if name == "CORE":
                gate_steps = model.total_gate_env_steps
                extra[name] = f"(of {model.num_timesteps} steps, {gate_steps} gate; decisions {model.gate_counts})"
            env.close()
    print(f"{args.env}: {n_envs} envs x {n_steps} steps, 10 epochs, batch 256, hidden 64, 1 torch thread")
    print(
        f"python {platform.python_version()}, torch {th.__version__}, "
        f"stable-baselines3 {stable_baselines3.__version__}, sb3-contrib {sb3_contrib.__version__}, "
        f"sb3_core {sb3_core.__version__}; {args.rounds} rounds of {budget} steps"
    )
    for name, values in rates.items():
        print(
            f"{name:>13}: {np.median(values):7.0f} env steps/s  (rounds: {', '.join(f'{v:.0f}' for v in values)}) "
            f"{extra.get(name, '')}"
        )
    core, rppo, ppo = (np.array(rates[k]) for k in ("CORE", "RecurrentPPO", "PPO"))
    print(f"CORE / RecurrentPPO = {np.median(core / rppo):.2f} (goal >= 5)")
    print(f"CORE / PPO          = {np.median(core / ppo):.2f} (goal >= 0.6)")
    no_gate = np.array(rates["CORE no gate"])
    print(f"CORE no gate / RecurrentPPO = {np.median(no_gate / rppo):.2f}, / PPO = {np.median(no_gate / ppo):.2f}")


if __name__ == "__main__":
    main()
