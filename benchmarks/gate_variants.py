"""What the gate's settings do to promotion rate and learning, at equal budget, on the shifted pendulum lane.

Each variant spells out every gate setting it depends on (so it does not drift with CORE's defaults). Per
(variant, seed): train for ``--budget`` env steps (gate steps included), evaluate on 10 held-out matched seeds
(deterministic), print one JSON line: final mean and worst return, decisions, gate steps. Then a summary.

    python benchmarks/gate_variants.py --seeds 1 2 --budget 100000 --workers 2
"""

from __future__ import annotations

import argparse
import json
import os
import time
import warnings
from concurrent.futures import ProcessPoolExecutor
from typing import Any

import numpy as np

ENV_ID = "sb3_core/PendulumNoVel-Shift-v0"
DEEP_PIVOT = dict(pivot_factor=0.5, pivot_min_scale=0.125, pivot_relax=2.0)
NO_PIVOT = dict(pivot_factor=1.0, pivot_min_scale=1.0, pivot_relax=1.0)
SHALLOW_PIVOT = dict(pivot_factor=0.8, pivot_min_scale=0.5, pivot_relax=1.25)
VARIANTS: dict[str, dict[str, Any]] = {
    "no-gate": dict(gate=False),
    "spread-scaled, deep pivot": dict(score_scale="auto", gate_seed_refresh="always", **DEEP_PIVOT),
    "spread-scaled, no pivot": dict(score_scale="auto", gate_seed_refresh="always", **NO_PIVOT),
    "raw, deep pivot": dict(score_scale=1.0, gate_seed_refresh="always", **DEEP_PIVOT),
    "raw, no pivot": dict(score_scale=1.0, gate_seed_refresh="always", **NO_PIVOT),
    "raw, shallow pivot, cached (default)": dict(score_scale=1.0, gate_seed_refresh="promote", **SHALLOW_PIVOT),
    "raw, shallow pivot, cached, every 2": dict(
        score_scale=1.0, gate_seed_refresh="promote", gate_every=2, **SHALLOW_PIVOT
    ),
    "paper profile": dict(gate_profile="paper", score_scale=1.0, gate_seed_refresh="promote", **SHALLOW_PIVOT),
}


def run_one(variant: str, seed: int, budget: int) -> dict[str, Any]:
    warnings.filterwarnings("ignore")
    import torch as th
    from learning_pendulum import hyperparameters  # the sibling script: the same recipe as the learning sweep
    from stable_baselines3.common.env_util import make_vec_env

    import sb3_core.envs  # noqa: F401
    from sb3_core import CORE, matched_evaluate

    th.set_num_threads(1)
    env = make_vec_env(ENV_ID, n_envs=4, seed=seed)
    model = CORE("MlpLstmPolicy", env, seed=seed, **{**hyperparameters("CORE"), **VARIANTS[variant]})
    start = time.perf_counter()
    model.learn(budget)
    elapsed = time.perf_counter() - start
    (result,) = matched_evaluate(model, ENV_ID, list(range(10_000, 10_010)))
    return dict(
        variant=variant,
        seed=seed,
        mean=float(result.returns.mean()),
        worst=float(result.returns.min()),
        counts=dict(model.gate_counts),
        gate_steps=int(model.total_gate_env_steps),
        steps=int(model.num_timesteps),
        seconds=round(elapsed),
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--variants", nargs="+", default=list(VARIANTS), choices=list(VARIANTS))
    parser.add_argument("--seeds", nargs="+", type=int, default=[1, 2])
    parser.add_argument("--budget", type=int, default=100_000)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--out", default="benchmarks/results/gate_variants.jsonl")
    args = parser.parse_args()
    done = set()
    if os.path.exists(args.out):
        with open(args.out, encoding="utf-8") as fh:
            done = {(r["variant"], r["seed"]) for r in map(json.loads, filter(str.strip, fh))}
    todo = [(v, s) for v in args.variants for s in args.seeds if (v, s) not in done]
    with ProcessPoolExecutor(max_workers=args.workers) as pool:
        for row in pool.map(run_one, *zip(*todo, strict=True), [args.budget] * len(todo)) if todo else []:
            print(json.dumps(row), flush=True)
            with open(args.out, "a", encoding="utf-8") as fh:
                fh.write(json.dumps(row) + "\n")
    with open(args.out, encoding="utf-8") as fh:
        rows = [json.loads(line) for line in fh if line.strip()]
    print(f"\n{'variant':>40} {'seeds':>5} {'mean':>8} {'promote':>8} {'gate steps':>10}")
    for variant in args.variants:
        mine = [r for r in rows if r["variant"] == variant]
        if not mine:
            continue
        decisions = {k: sum(r["counts"][k] for r in mine) for k in ("promote", "monitor", "rollback")}
        rate = decisions["promote"] / max(1, sum(decisions.values()))
        share = np.mean([r["gate_steps"] / r["steps"] for r in mine])
        print(f"{variant:>40} {len(mine):>5} {np.mean([r['mean'] for r in mine]):8.1f} {rate:8.2f} {share:10.0%}")


if __name__ == "__main__":
    main()
