"""How much of an episode's return do its first H steps tell? A scoring horizon (CORE's ``gate_horizon``) has the
gate judge each pair on the first H steps of its episodes; this measures, on kept policies of finished sweep runs,
how well those partial returns track the whole episode's.

Every kept policy of the chosen runs plays the same matched starts (seeds apart from the sweeps' held-out ones)
deterministically and with common-random-number action noise, once per horizon. Printed: each policy's mean
partial and whole returns, and over all policies the correlation of the partial with the whole return, per
episode and per policy mean (the gate compares means over pairs).

    python benchmarks/scoring_horizon.py benchmarks/results/metaworld_300k benchmarks/results/metaworld_300k_every_3 \
        benchmarks/results/metaworld_300k_one_slot --task button-press-v3 --seeds 1 3 4
"""

from __future__ import annotations

import argparse
import sys
from typing import Any

import numpy as np

from sb3_core import matched_evaluate
from sb3_core.evidence.evaluate import kept_policy, kept_runs, sweep_spec
from sb3_core.evidence.sweep import resolve_run, task_name

#: Starts of the probe: apart from the sweeps' held-out seeds (1_000_000 on), so nothing here tunes on those
PROBE_SEED_BASE = 900_000


def partial_returns(
    folders: list[str], task: str, seeds: list[int], horizons: list[int], n_starts: int, noise_seed: int
) -> list[tuple[str, bool, dict[int | None, np.ndarray]]]:
    """Per kept policy and action mode (deterministic, then stochastic): the returns of the first H steps of each
    start, for every horizon H and for the whole episode (key None)."""
    starts = list(range(PROBE_SEED_BASE, PROBE_SEED_BASE + n_starts))
    rows: list[tuple[str, bool, dict[int | None, np.ndarray]]] = []
    for folder in folders:
        spec = sweep_spec(folder)
        for run, _, path in kept_runs(folder, spec, sys.stderr):
            if task_name(run.task) != task or run.seed not in seeds:
                continue
            resolved = resolve_run(run)
            with kept_policy(folder, run, path, resolved) as (model, normalizer):
                for deterministic in (True, False):
                    returns: dict[int | None, np.ndarray] = {}
                    for horizon in [*horizons, None]:
                        (episodes,) = matched_evaluate(
                            model,
                            run.task,
                            starts,
                            deterministic=deterministic,
                            horizon=horizon,
                            noise_seed=noise_seed,
                            obs_normalizer=normalizer,
                            env_kwargs=dict(resolved.env.env_kwargs),
                        )
                        returns[horizon] = episodes.returns
                    rows.append((f"{folder.rstrip('/').split('/')[-1]}/{run.run_id}", deterministic, returns))
    return rows


def correlations(rows: list[tuple[str, bool, dict[int | None, np.ndarray]]], horizon: int) -> dict[str, Any]:
    """Pearson correlation of the H-step with the whole return, per episode and per policy mean, by action mode."""
    out: dict[str, Any] = {}
    for deterministic in (True, False):
        chosen = [r for _, d, r in rows if d == deterministic]
        if len(chosen) < 2:
            continue
        episode = np.corrcoef(np.concatenate([r[horizon] for r in chosen]), np.concatenate([r[None] for r in chosen]))
        means = np.corrcoef([r[horizon].mean() for r in chosen], [r[None].mean() for r in chosen])
        out["deterministic" if deterministic else "stochastic"] = (float(episode[0, 1]), float(means[0, 1]))
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("folders", nargs="+", help="sweep results folders whose kept policies to play")
    parser.add_argument("--task", required=True, help="short task name, e.g. button-press-v3")
    parser.add_argument("--seeds", nargs="+", type=int, required=True, help="training seeds of the runs to play")
    parser.add_argument("--horizons", nargs="+", type=int, default=[100, 150, 200])
    parser.add_argument("--starts", type=int, default=10, help="matched starts per policy")
    parser.add_argument("--noise-seed", type=int, default=7, help="seeds the stochastic episodes' action noise")
    args = parser.parse_args(argv)
    rows = partial_returns(args.folders, args.task, args.seeds, args.horizons, args.starts, args.noise_seed)
    if not rows:
        parser.error("no kept policy of those runs in those folders")
    print(f"{args.task}, {args.starts} matched starts from {PROBE_SEED_BASE}: mean return of the first H steps")
    print(f"{'policy':58s} {'actions':>13s} " + " ".join(f"{h:>7d}" for h in args.horizons) + "   whole")
    for name, deterministic, returns in rows:
        mode = "deterministic" if deterministic else "stochastic"
        cells = " ".join(f"{returns[h].mean():7.0f}" for h in args.horizons)
        print(f"{name:58s} {mode:>13s} {cells} {returns[None].mean():7.0f}")
    print("\ncorrelation with the whole return (per episode / per policy mean):")
    for horizon in args.horizons:
        cells = ", ".join(f"{mode} {e:.2f} / {m:.2f}" for mode, (e, m) in correlations(rows, horizon).items())
        print(f"  H = {horizon}: {cells}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
