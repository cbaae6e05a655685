"""The final decision on the held-out starts: would a gated run have scored higher ending on its last update?

A gated CORE run ends on theta_k, the committed policy, unless its last update is promoted (``gate_final_decision``:
the working actor against theta_k on a few pairs run for the gate alone). The model keeps that last update, the
working actor, beside theta_k (``_working``, what the next ``learn()`` continues). This plays both, for every kept
CORE run with a gate in the folders, on the run's own held-out matched seeds of its primary preset, deterministically
as the sweep scores: nothing is trained, nothing is tuned (no setting is chosen from these figures).

Printed, per run: the final decision, the committed policy's mean return
(which must equal the run record's: checked) and the working actor's, with their success rates; per task and method,
mean / worst seed / CVaR_40 over the seeds of the committed policies against those of "end on the last update".
``--out`` writes the tables as markdown.

    python benchmarks/final_decision.py benchmarks/results/metaworld_300k_horizon_200 --methods core \\
        --out benchmarks/results/metaworld_300k_horizon_200/final_decision.md
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import sys
from collections.abc import Sequence
from typing import Any

import numpy as np

from sb3_core.common.callbacks import read_gate_log
from sb3_core.common.risk import cvar
from sb3_core.core.core import _same_tensors  # CORE's own test of bit-identical parameters
from sb3_core.evidence.evaluate import kept_policy, kept_runs, sweep_spec
from sb3_core.evidence.sweep import evaluate_final_policy, resolve_run, task_name

ALPHA = 0.4


@dataclasses.dataclass(frozen=True)
class FinalRow:
    """One run: its final gate record and the held-out scores of its two policies."""

    folder: str  # the results folder's name
    task: str
    method: str
    seed: int
    decision: str  # the final record's decision, or "none" where the run logged no final decision
    committed: float
    committed_success: float
    working: float
    working_success: float
    same_policy: bool  # the working actor is theta_k (promoted at the end, or no update since)


def score_runs(folder: str, methods: Sequence[str], stream: Any) -> list[FinalRow]:
    """Both policies of every kept gated run of ``methods`` in ``folder``, scored on the run's held-out seeds."""
    import sb3_core.envs  # noqa: F401  (registers the tasks)

    spec = sweep_spec(folder)
    rows = []
    for run, record, path in kept_runs(folder, spec, stream):
        if run.method not in methods or not record.get("gate_log"):
            continue
        log = read_gate_log(os.path.join(folder, record["gate_log"]))
        if not log:
            continue
        final = [r for r in log if r.get("final")]
        primary = record["eval"]["primary_preset"]
        one_preset = dataclasses.replace(run, presets=(primary,), primary_preset=primary)
        resolved = resolve_run(run)
        with kept_policy(folder, run, path, resolved) as (model, normalizer):
            working_state = model._working
            if working_state is None:
                continue  # not a gated run
            committed = evaluate_final_policy(model, one_preset, resolved.env.env_kwargs, normalizer)
            same = _same_tensors(working_state.params, model.actor_state().params)
            model.load_actor_state(working_state)
            working = evaluate_final_policy(model, one_preset, resolved.env.env_kwargs, normalizer)
        if not np.isclose(committed["mean_return"], record["mean_return"], rtol=0, atol=1e-6):
            print(
                f"{run.run_id}: the committed policy scores {committed['mean_return']:.3f} here, the record "
                f"{record['mean_return']:.3f}: not the sweep's evaluation",
                file=stream,
            )
        rows.append(
            FinalRow(
                folder=os.path.basename(os.path.normpath(folder)),
                task=task_name(run.task),
                method=run.method,
                seed=run.seed,
                decision=final[-1]["decision"] if final else "none",
                committed=committed["mean_return"],
                committed_success=committed["success_rate"],
                working=working["mean_return"],
                working_success=working["success_rate"],
                same_policy=same,
            )
        )
        print(
            f"{run.run_id}: final {rows[-1].decision}, committed {committed['mean_return']:.1f}, "
            f"last update {working['mean_return']:.1f}",
            file=stream,
            flush=True,
        )
    return rows


def cells(values: Sequence[float]) -> str:
    """mean / worst seed / CVaR_40 of per-seed mean returns."""
    arr = np.asarray(values, dtype=np.float64)
    return f"{arr.mean():.0f} / {arr.min():.0f} / {cvar(arr, ALPHA):.0f}"


def tables(rows: Sequence[FinalRow]) -> str:
    """Markdown: one row per run, then per task and method (and folder, where the rows come from several) the
    mean / worst seed / CVaR_40 of both endings."""
    by_folder = len({r.folder for r in rows}) > 1
    folder_head, folder_rule = ("folder | ", "---|") if by_folder else ("", "")

    def folder_cell(folder: str) -> str:
        return f"{folder} | " if by_folder else ""

    lines = [
        f"| {folder_head}task | method | seed | final decision | committed (scored) | last update | difference |",
        f"|{folder_rule}---|---|---|---|---|---|---|",
    ]
    for r in sorted(rows, key=lambda r: (r.folder, r.task, r.method, r.seed)):
        lines.append(
            f"| {folder_cell(r.folder)}{r.task} | {r.method} | {r.seed} | "
            f"{r.decision}{' (same policy)' if r.same_policy else ''} | "
            f"{r.committed:.1f} ({r.committed_success:.1f}) | "
            f"{r.working:.1f} ({r.working_success:.1f}) | {r.committed - r.working:+.1f} |"
        )
    lines += [
        "",
        "Per task, mean / worst seed / CVaR_40 over the seeds:",
        "",
        f"| {folder_head}task | method | seeds | committed (scored) | end on the last update |",
        f"|{folder_rule}---|---|---|---|---|",
    ]
    groups: dict[tuple[str, str, str], list[FinalRow]] = {}
    for r in rows:
        groups.setdefault((r.folder, r.task, r.method), []).append(r)
    for (folder, task, method), group in sorted(groups.items()):
        lines.append(
            f"| {folder_cell(folder)}{task} | {method} | {len(group)} | {cells([r.committed for r in group])} | "
            f"{cells([r.working for r in group])} |"
        )
    return "\n".join(lines) + "\n"


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("folders", nargs="+", help="sweep results folders with kept models (models/)")
    parser.add_argument("--methods", nargs="+", default=["core"], help="gated methods to read (default: core)")
    parser.add_argument("--out", help="write the tables here (markdown)")
    args = parser.parse_args(argv)
    rows = [row for folder in args.folders for row in score_runs(folder, args.methods, sys.stderr)]
    if not rows:
        print("no kept gated run in these folders", file=sys.stderr)
        return 1
    text = tables(rows)
    print(text)
    if args.out:
        with open(args.out, "w", encoding="utf-8") as fh:
            fh.write(f"`python benchmarks/final_decision.py {' '.join(argv or sys.argv[1:])}`\n\n{text}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
