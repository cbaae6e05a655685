"""Does CORE learn? CORE against RecurrentPPO, PPO-CVaR, TRPO-U and SB3's PPO on the shifted pendulum lane.

Each (method, seed) run trains for ``--budget`` environment steps (CORE's gate steps included), then the final
policy is evaluated on the same ``--eval-seeds`` held-out matched seeds as every other run (deterministic
actions). Per method it prints the mean over seeds of the per-seed mean return, the worst seed, CVaR_40 over
seeds, and for CORE the promotion rate and the share of gate steps. One JSON file per run under ``--out``;
a rerun skips finished runs (resume after a kill). Runs go through a process pool, one torch thread each.

    python benchmarks/learning_pendulum.py --seeds 10 --budget 100000 --workers 2 --out benchmarks/results/pendulum
"""

from __future__ import annotations

import argparse
import json
import os
import time
import warnings
from concurrent.futures import ProcessPoolExecutor, as_completed
from typing import Any

import numpy as np

ENV_ID = "sb3_core/PendulumNoVel-Shift-v0"
METHODS = ("CORE", "CORE-nogate", "RecurrentPPO", "PPOCVaR", "TRPOU", "PPO", "CORE-paper")


def hyperparameters(method: str) -> dict[str, Any]:
    """Shared settings (RL-Zoo's PendulumNoVel recurrent PPO settings, without gSDE); n_envs = 4."""
    from torch import nn

    recurrent = dict(lstm_hidden_size=64, net_arch=dict(pi=[64], vf=[64]), activation_fn=nn.ReLU, ortho_init=False)
    ppo_like = dict(n_steps=256, batch_size=256, gamma=0.9, learning_rate=1e-3, n_epochs=10)
    if method == "PPO":
        return dict(
            **ppo_like, policy_kwargs=dict(net_arch=dict(pi=[64], vf=[64]), activation_fn=nn.ReLU, ortho_init=False)
        )
    if method == "TRPOU":
        return dict(n_steps=256, batch_size=256, gamma=0.9, learning_rate=1e-3, policy_kwargs=recurrent)
    if method == "CORE-nogate":
        return dict(**ppo_like, gate=False, policy_kwargs=recurrent)
    if method == "CORE-paper":
        # The paper's gate constants and adaptive thresholds (Eqs. 8-9), otherwise CORE's defaults
        return dict(**ppo_like, gate_profile="paper", policy_kwargs=recurrent)
    return dict(**ppo_like, policy_kwargs=recurrent)


def build(method: str, env: Any, seed: int) -> Any:
    from sb3_contrib import RecurrentPPO
    from stable_baselines3 import PPO

    from sb3_core import CORE

    kwargs = hyperparameters(method)
    if method.startswith("CORE"):
        return CORE("MlpLstmPolicy", env, seed=seed, **kwargs)
    if method == "RecurrentPPO":
        return RecurrentPPO("MlpLstmPolicy", env, seed=seed, **kwargs)
    if method == "PPO":
        return PPO("MlpPolicy", env, seed=seed, **kwargs)
    import sb3_core

    cls = getattr(sb3_core, method)
    return cls("MlpLstmPolicy", env, seed=seed, **kwargs)


def run_one(method: str, seed: int, budget: int, eval_seeds: list[int], out_dir: str) -> dict[str, Any]:
    warnings.filterwarnings("ignore")
    import torch as th
    from stable_baselines3.common.env_util import make_vec_env

    import sb3_core.envs  # noqa: F401
    from sb3_core import matched_evaluate

    th.set_num_threads(1)
    env = make_vec_env(ENV_ID, n_envs=4, seed=seed)
    model = build(method, env, seed)
    start = time.perf_counter()
    model.learn(budget)
    elapsed = time.perf_counter() - start
    (result,) = matched_evaluate(model, ENV_ID, eval_seeds, deterministic=True)
    record: dict[str, Any] = dict(
        method=method,
        seed=seed,
        budget=budget,
        env_steps=int(model.num_timesteps),
        seconds=round(elapsed, 1),
        eval_seeds=eval_seeds,
        eval_returns=result.returns.tolist(),
        mean_return=float(result.returns.mean()),
    )
    if hasattr(model, "gate_counts"):
        record.update(gate_counts=dict(model.gate_counts), gate_env_steps=int(model.total_gate_env_steps))
    path = os.path.join(out_dir, f"{method}_seed{seed}.json")
    tmp = path + ".tmp"
    with open(tmp, "w", encoding="utf-8") as fh:
        json.dump(record, fh)
    os.replace(tmp, path)  # atomic: a killed run leaves no half-written result
    return record


def load_rows(out_dir: str, method: str) -> list[dict[str, Any]]:
    rows = []
    for name in sorted(os.listdir(out_dir)):
        if name.startswith(f"{method}_seed") and name.endswith(".json"):
            with open(os.path.join(out_dir, name), encoding="utf-8") as fh:
                rows.append(json.load(fh))
    return sorted(rows, key=lambda r: r["seed"])


def compare(out_dir: str, methods: list[str], reference: str = "CORE") -> None:
    """CORE against each other method, paired by training seed (same held-out evaluation seeds)."""
    from sb3_core.evidence.stats import holm_adjust, paired_cohens_d, paired_permutation_test

    ours = {r["seed"]: r["mean_return"] for r in load_rows(out_dir, reference)}
    lines = []
    for method in methods:
        theirs = {r["seed"]: r["mean_return"] for r in load_rows(out_dir, method)}
        seeds = sorted(set(ours) & set(theirs))
        if method == reference or len(seeds) < 2:
            continue
        a, b = np.array([ours[s] for s in seeds]), np.array([theirs[s] for s in seeds])
        lines.append((method, len(seeds), float((a - b).mean()), paired_permutation_test(a, b), paired_cohens_d(a, b)))
    if not lines:
        return
    adjusted = holm_adjust([line[3] for line in lines])
    print(f"\n{reference} - method, paired by seed: exact sign-flip permutation p, Holm-adjusted over the family")
    print(f"{'method':>13} {'pairs':>5} {'delta mean':>10} {'p':>7} {'p_holm':>7} {'d_z':>6}")
    for (method, n, delta, p, d), p_holm in zip(lines, adjusted, strict=True):
        print(f"{method:>13} {n:>5} {delta:10.1f} {p:7.3f} {p_holm:7.3f} {d:6.2f}")


def summarise(out_dir: str, methods: list[str]) -> None:
    from sb3_core.common.risk import cvar

    print(f"{'method':>13} {'seeds':>5} {'mean':>9} {'worst':>9} {'CVaR_40':>9}  notes")
    for method in methods:
        rows = load_rows(out_dir, method)
        if not rows:
            continue
        per_seed = np.array([r["mean_return"] for r in rows])
        notes = ""
        if rows[0].get("gate_env_steps", 0) > 0:
            counts = {k: sum(r["gate_counts"][k] for r in rows) for k in ("promote", "monitor", "rollback")}
            total = max(1, sum(counts.values()))
            gate_share = np.mean([r["gate_env_steps"] / r["env_steps"] for r in rows])
            notes = (
                f"promotion rate {counts['promote'] / total:.2f} (promote {counts['promote']}, monitor "
                f"{counts['monitor']}, rollback {counts['rollback']}); gate steps {gate_share:.0%} of the budget"
            )
        tail = cvar(per_seed, 0.4)
        print(f"{method:>13} {len(rows):>5} {per_seed.mean():9.1f} {per_seed.min():9.1f} {tail:9.1f}  {notes}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--methods", nargs="+", default=list(METHODS), choices=METHODS)
    parser.add_argument("--seeds", type=int, default=10)
    parser.add_argument("--budget", type=int, default=100_000)
    parser.add_argument("--eval-seeds", type=int, default=20)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--out", default="benchmarks/results/pendulum")
    parser.add_argument("--summary-only", action="store_true")
    args = parser.parse_args()
    os.makedirs(args.out, exist_ok=True)
    eval_seeds = list(range(1_000_000, 1_000_000 + args.eval_seeds))
    todo = [
        (m, s)
        for s in range(args.seeds)
        for m in args.methods
        if not os.path.exists(os.path.join(args.out, f"{m}_seed{s}.json"))
    ]
    if todo and not args.summary_only:
        print(f"{len(todo)} runs to do ({args.workers} workers), results in {args.out}", flush=True)
        start = time.perf_counter()
        with ProcessPoolExecutor(max_workers=args.workers) as pool:
            futures = {pool.submit(run_one, m, s, args.budget, eval_seeds, args.out): (m, s) for m, s in todo}
            for done, future in enumerate(as_completed(futures), 1):
                method, seed = futures[future]
                try:
                    record = future.result()
                    status = f"mean {record['mean_return']:.1f} in {record['seconds']:.0f} s"
                except Exception as error:  # noqa: BLE001  (one failed run must not stop the sweep)
                    status = f"FAILED: {type(error).__name__}: {error}"
                elapsed = time.perf_counter() - start
                eta = elapsed / done * (len(todo) - done)
                print(f"[{done}/{len(todo)}] {method} seed {seed}: {status}; ETA {eta / 60:.0f} min", flush=True)
    summarise(args.out, args.methods)
    compare(args.out, args.methods)


if __name__ == "__main__":
    main()
