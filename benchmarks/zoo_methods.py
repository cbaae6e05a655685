"""CORE, PPO-CVaR, TRPO-U, RecurrentPPO and SB3's PPO trained through the RL-Zoo plugin, from the same YAML files.

Each (algorithm, seed) is one ``sb3-core-zoo train`` run with the algorithm's entry in ``hyperparams/<algo>.yml``
(``core``, ``ppo_cvar``, ``trpo_u``, and the zoo's ``ppo_lstm`` = RecurrentPPO and ``ppo``); the saved model is
then evaluated on the same held-out matched seeds (deterministic), with its VecNormalize statistics if it has
any. A rerun skips finished training runs.

    python benchmarks/zoo_methods.py --env sb3_core/PendulumNoVel-Shift-v0 -n 100000 --seeds 0 1 2
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import warnings

import numpy as np

ALGOS = ("core", "ppo_cvar", "trpo_u", "ppo_lstm", "ppo")


def train(algo: str, env_id: str, n_timesteps: int, seed: int, out: str) -> str:
    folder = os.path.join(out, f"seed{seed}")
    env_name = env_id.replace("/", "-")
    run = os.path.join(folder, algo, f"{env_name}_1")
    if not os.path.exists(os.path.join(run, f"{env_name}.zip")):
        command = [sys.executable, "-m", "zoo_plugin", "train", "--algo", algo, "--env", env_id]
        command += ["-n", str(n_timesteps), "-f", folder, "--seed", str(seed), "--eval-freq", "-1"]
        subprocess.run(command, check=True, stdout=subprocess.DEVNULL)
    return run


def evaluate(algo: str, env_id: str, run: str, eval_seeds: list[int]) -> np.ndarray:
    import pickle

    from rl_zoo3.utils import ALGOS as ZOO_ALGOS

    import zoo_plugin
    from sb3_core import matched_evaluate

    zoo_plugin.register()
    env_name = env_id.replace("/", "-")
    model = ZOO_ALGOS[algo].load(os.path.join(run, f"{env_name}.zip"), device="cpu")
    stats = os.path.join(run, env_name, "vecnormalize.pkl")
    normalizer = None
    if os.path.exists(stats):
        with open(stats, "rb") as fh:
            vec_normalize = pickle.load(fh)
        normalizer = vec_normalize.normalize_obs
    (result,) = matched_evaluate(model, env_id, eval_seeds, deterministic=True, obs_normalizer=normalizer)
    return result.returns


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--env", default="sb3_core/PendulumNoVel-Shift-v0")
    parser.add_argument("-n", "--n-timesteps", type=int, default=100_000)
    parser.add_argument("--algos", nargs="+", default=list(ALGOS), choices=ALGOS)
    parser.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2])
    parser.add_argument("--eval-seeds", type=int, default=10)
    parser.add_argument("--out", default="logs/zoo_methods")
    args = parser.parse_args()
    warnings.filterwarnings("ignore")
    from sb3_core.common.risk import cvar

    eval_seeds = list(range(1_000_000, 1_000_000 + args.eval_seeds))
    print(f"{args.env}, {args.n_timesteps} steps per run (YAML entries of hyperparams/), seeds {args.seeds}")
    print(f"{'algo':>9} {'mean':>9} {'worst':>9} {'CVaR_40':>9}")
    for algo in args.algos:
        per_seed = []
        for seed in args.seeds:
            run = train(algo, args.env, args.n_timesteps, seed, args.out)
            per_seed.append(float(np.mean(evaluate(algo, args.env, run, eval_seeds))))
        values = np.array(per_seed)
        print(f"{algo:>9} {values.mean():9.1f} {values.min():9.1f} {cvar(values, 0.4):9.1f}", flush=True)


if __name__ == "__main__":
    main()
