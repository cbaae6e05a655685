"""Do the paired gate's episode cuts cost the learner? A no-gate run of a sweep spec, its episodes cut at random.

When a window of the paired gate's pairs ends, every env restarts at once and the episodes still running are cut
(bootstrapped with the critic). On the 300k CartPole suite a candidate every update cut 697 episodes of a run
(seed 6), one every third update 491, with the same share of the steps in cut episodes; the second scored higher
in the tail. This script tests the cuts apart from the gate: it trains a spec's no-gate run with
``diagnostic_models.CutEpisodesCORE``, which cuts every env's running episode at once at random steps, on average
every ``--cut-every`` rollout steps, and scores the final policy as the sweep does (the spec's held-out matched
seeds). The results folder is a sweep's (``runs/*.json`` under the spec's method name, the cut counts under
``"episode_cuts"`` in each record), so ``sweep_summary.py`` and the report compare it with the uncut runs. A cut
every 425 steps is the gated run's count: its 697 cut episodes over 8 envs are about 87 cuts in 37,500 rollout
steps per env:

    python benchmarks/episode_cuts.py benchmarks/sweeps/fast_cartpole_tuned_300k_lin_lr_partners.yml \\
        --method core_no_gate --seeds 0 1 2 3 4 5 6 7 8 9 --cut-every 425 \\
        --out benchmarks/results/episode_cuts/every_425 --workers 2
    python benchmarks/sweep_summary.py benchmarks/results/fast_cartpole_tuned_300k_lin_lr_partners \\
        benchmarks/results/episode_cuts/every_425:core_no_gate=cut_every_425 --methods core_no_gate cut_every_425 \\
        --seeds 0 1 2 3 4 5 6 7 8 9 --complete --against core_no_gate

Runs resume from their checkpoints (``<out>/checkpoints``) and a finished run is not run again.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
from concurrent.futures import ProcessPoolExecutor
from typing import Any

from diagnostic_models import CutEpisodesCORE

from sb3_core.evidence.sweep import (
    RunSpec,
    SweepSpec,
    checkpoint_path,
    execute_run,
    read_result,
    resolve_run,
    result_path,
    write_result,
)


def cut_summary(counts: dict[str, Any], cut_every: float) -> dict[str, Any]:
    """The record's ``"episode_cuts"``: the setting and what it cut (episodes, their mean length, the share of the
    counted steps in cut episodes)."""
    ended, cut = int(counts.get("ended", 0)), int(counts.get("cut", 0))
    ended_steps, cut_steps = int(counts.get("ended_steps", 0)), int(counts.get("cut_steps", 0))
    total = ended_steps + cut_steps
    return {
        "cut_every": cut_every,
        "ended_by_env": ended,
        "cut": cut,
        "mean_cut_length": round(cut_steps / cut, 1) if cut else None,
        "cut_step_share": round(cut_steps / total, 4) if total else None,
    }


def run_one(run: RunSpec, cut_every: float, out: str) -> str:
    """Train and score one cut run (in a worker process); the line to print."""
    CutEpisodesCORE.cut_every = cut_every
    CutEpisodesCORE.last_counts = None
    record = execute_run(run, checkpoint_path(out, run.run_id), algo_class=CutEpisodesCORE)
    if record["status"] == "ok":
        record["episode_cuts"] = cut_summary(CutEpisodesCORE.last_counts or {}, cut_every)
    write_result(out, record)
    if record["status"] != "ok":
        return f"{run.run_id}: failed ({record['error']['type']}: {record['error']['message']})"
    cuts = record["episode_cuts"]
    return (
        f"{run.run_id}: {record['mean_return']:.1f}; {cuts['cut']} episodes cut "
        f"({cuts['mean_cut_length']} steps on average, {cuts['cut_step_share']:.1%} of the steps), "
        f"{cuts['ended_by_env']} ended by the env"
    )


def _finished(out: str, run_id: str) -> bool:
    record = read_result(result_path(out, run_id))
    return record is not None and record.get("status") == "ok"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("spec", help="a sweep spec holding the no-gate runs")
    parser.add_argument("--method", default="core_no_gate", help="a no-gate CORE method of the spec")
    parser.add_argument("--seeds", type=int, nargs="+", required=True)
    parser.add_argument("--cut-every", type=float, required=True, help="mean rollout steps between cuts (> 1)")
    parser.add_argument("--out", required=True, help="the results folder")
    parser.add_argument("--workers", type=int, default=1)
    args = parser.parse_args(argv)
    if not args.cut_every > 1 or math.isnan(args.cut_every):
        parser.error(f"--cut-every is the mean number of rollout steps between cuts, > 1; got {args.cut_every}")
    spec = SweepSpec.from_file(args.spec)
    runs = {r.seed: r for r in spec.runs() if r.method == args.method}
    if not runs:
        parser.error(f"{args.spec} has no method {args.method!r}")
    missing = sorted(set(args.seeds) - set(runs))
    if missing:
        parser.error(f"{args.spec} has no run of {args.method} with seed(s) {missing}")
    resolved = resolve_run(runs[args.seeds[0]])
    if not issubclass(CutEpisodesCORE, resolved.algo_class) or resolved.kwargs.get("gate", True):
        parser.error(f"{args.method} is not a no-gate CORE method (the cuts stand for the gate's; a gate has its own)")
    todo = [seed for seed in args.seeds if not _finished(args.out, runs[seed].run_id)]
    print(f"{len(todo)} runs to do, {len(args.seeds) - len(todo)} finished before; cut every {args.cut_every} steps")
    os.makedirs(os.path.join(args.out, "runs"), exist_ok=True)
    with ProcessPoolExecutor(max_workers=max(1, args.workers)) as pool:
        futures = [pool.submit(run_one, runs[seed], args.cut_every, args.out) for seed in todo]
        for future in futures:
            print(future.result(), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
