"""Per-seed table of a sweep's results folder: mean return and success rate of each method and seed, the worst
seed, CVaR_40 of the per-seed returns (Eq. 1's lower-tail mean, ``sb3_core.common.risk.cvar``) and the gate's share
of the env steps.

    python benchmarks/sweep_summary.py benchmarks/results/metaworld_gate_reach

Several folders join into one table; ``FOLDER:OLD=NEW`` renames a method of that folder (several:
``FOLDER:OLD=NEW,OLD=NEW``), so that a sweep of one variant sits beside the sweep it is compared with.
``--complete`` keeps, per task, only the seeds every method of the table has finished (a comparison on the same
seeds), and the table is written to ``--out``:

    python benchmarks/sweep_summary.py benchmarks/results/metaworld_gate \\
        benchmarks/results/metaworld_gate_replay:core=core_replayed_pairs --complete \\
        --out benchmarks/results/metaworld_gate_replay/comparison.md

``--held-out N`` scores every run on the first N seeds of its held-out matched set, so that a sweep evaluated on
30 seeds sits beside one evaluated on 10 (the matched seeds are the same prefix); ``--preset P`` scores it on
another of its evaluation presets than the primary one.

``--against METHOD`` adds a second table: per task, each other method's mean and CVaR_40 minus METHOD's on the
seeds both have, with a paired bootstrap 95% interval of the CVaR_40 difference over those seeds
(``sb3_core.evidence.stats.delta_cvar_interval``), so that a "not below" can be read with its uncertainty:

    python benchmarks/sweep_summary.py benchmarks/results/metaworld_300k \\
        --methods core core_no_gate core_separate_gate --complete --against core_separate_gate --out /tmp/floor.md

``--curves STEPS`` writes the training curves instead: the mean return of the training episodes that ended in
each bin of STEPS env steps, one column per run (a dash where a run has no episode in the bin):

    python benchmarks/sweep_summary.py benchmarks/results/metaworld_gate_own_noise:core=block \\
        benchmarks/results/metaworld_gate_faucet_every_3 --tasks faucet-open-v3 --seeds 1 --curves 20000 \\
        --out /tmp/curves.md

``--late-rise FRACTION`` writes, per method, how much its training curves still rise over their last FRACTION of
env steps (``sb3_core.evidence.stats.late_rise``, the fitted line's rise, mean over seeds with a 95% t-interval)
and the mean training return there: whether a budget is one where the methods have converged:

    python benchmarks/sweep_summary.py benchmarks/results/fast_cartpole_tuned --late-rise 0.25 \\
        --out benchmarks/results/fast_cartpole_tuned/late_rise.md

``--figures DIR`` also draws, per task, every method's training curves (mean over seeds with a 95% CI band,
``sb3_core.evidence.figures.learning_curves``) and the gate timeline of ``--timeline METHOD``'s lowest seed
(``figures.gate_timeline``), as PNGs in DIR: the report's figures for a comparison across folders.
"""

from __future__ import annotations

import argparse
import os
from collections.abc import Iterator
from typing import Any

import numpy as np

from sb3_core.common.risk import cvar
from sb3_core.evidence.report import load_sources
from sb3_core.evidence.stats import delta_cvar_interval, late_rise, late_window, t_interval

CVAR_ALPHA = 0.4


def load_runs(source: str) -> list[dict[str, Any]]:
    """The finished runs of a results folder, ``FOLDER`` or ``FOLDER:OLD=NEW[,OLD=NEW...]`` (method OLD renamed
    NEW), read by the evidence report's own loader (``sb3_core.evidence.report.load_sources``)."""
    try:
        return load_sources([source]).ok
    except (ValueError, FileNotFoundError) as exc:
        raise SystemExit(str(exc)) from None


def rescored(run: dict[str, Any], n_seeds: int | None = None, preset: str | None = None) -> dict[str, Any]:
    """``run`` scored on the first ``n_seeds`` held-out matched seeds (None: all) of ``preset`` (None: its primary
    preset): ``mean_return`` and ``success_rate`` are those episodes' (a copy; ``run`` is left as it is)."""
    if n_seeds is not None and n_seeds < 1:
        raise SystemExit(f"--held-out must be >= 1 seed, got {n_seeds}")
    presets = run["eval"]["presets"]
    preset = run["eval"]["primary_preset"] if preset is None else preset
    if preset not in presets:
        raise SystemExit(f"{run['run_id']}: --preset {preset!r}, but it was evaluated on {sorted(presets)}")
    episodes = presets[preset]
    n_seeds = len(episodes["returns"]) if n_seeds is None else n_seeds
    if len(episodes["returns"]) < n_seeds:
        raise SystemExit(
            f"{run['run_id']}: --held-out {n_seeds}, but it was evaluated on {len(episodes['returns'])} held-out seeds"
        )
    scored = dict(run)
    scored["mean_return"] = float(np.mean(episodes["returns"][:n_seeds]))
    scored["success_rate"] = float(np.mean(episodes["successes"][:n_seeds]))
    return scored


def shared_seeds(of_task: list[dict[str, Any]], methods: list[str]) -> set[int]:
    """The seeds of one task's runs that every one of ``methods`` has finished."""
    finished = {(r["method"], r["seed"]) for r in of_task}
    return {s for _, s in finished if all((m, s) in finished for m in methods)}


def seed_groups(runs: list[dict[str, Any]], complete: bool = False) -> Iterator[tuple[str, str, list[dict[str, Any]]]]:
    """Per task (sorted) and method (sorted), that method's runs ordered by seed; with ``complete``, per task only
    the seeds every method has. Methods without a run there are skipped."""
    methods = sorted({r["method"] for r in runs})
    for task in sorted({r["task_name"] for r in runs}):
        of_task = [r for r in runs if r["task_name"] == task]
        seeds = shared_seeds(of_task, methods) if complete else {r["seed"] for r in of_task}
        for method in methods:
            group = sorted(
                (r for r in of_task if r["method"] == method and r["seed"] in seeds), key=lambda r: r["seed"]
            )
            if group:
                yield task, method, group


def summary(runs: list[dict[str, Any]], complete: bool = False) -> str:
    """The table of ``runs``; with ``complete``, per task only the seeds that every method of the table has."""
    lines = [
        "| task | method | seeds | return per seed | success per seed | mean return | worst seed | CVaR_40 | "
        "gate's share of steps |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for task, method, group in seed_groups(runs, complete):
        returns = np.array([r["mean_return"] for r in group])
        success = ", ".join(f"{r['success_rate']:.1f}" for r in group)
        share = np.mean([r["env_steps"]["gate"] / max(1, r["env_steps"]["total"]) for r in group])
        lines.append(
            f"| {task} | {method} | {', '.join(str(r['seed']) for r in group)} | "
            f"{', '.join(f'{x:.0f}' for x in returns)} | {success} | {returns.mean():.0f} | {returns.min():.0f} | "
            f"{cvar(returns, CVAR_ALPHA):.0f} | {share:.0%} |"
        )
    return "\n".join(lines) + "\n"


def against(runs: list[dict[str, Any]], baseline: str, complete: bool = False) -> str:
    """Per task, each other method's mean return and CVaR_40 minus ``baseline``'s, paired by training seed on
    the seeds both have (with ``complete``, the seeds every method has), and the paired bootstrap 95% interval
    of the CVaR_40 difference (20,000 resamples of the seed pairs)."""
    if baseline not in {r["method"] for r in runs}:
        raise SystemExit(f"--against {baseline!r}: no finished run of that method in the table")
    methods = sorted({r["method"] for r in runs} - {baseline})
    lines = [
        f"| task | method | seeds | mean minus {baseline}'s | CVaR_40 minus {baseline}'s | 95% interval |",
        "|---|---|---|---|---|---|",
    ]
    for task in sorted({r["task_name"] for r in runs}):
        of_task = [r for r in runs if r["task_name"] == task]
        score = {(r["method"], r["seed"]): r["mean_return"] for r in of_task}
        every = shared_seeds(of_task, methods + [baseline]) if complete else None
        for method in methods:
            seeds = sorted(s for s in shared_seeds(of_task, [method, baseline]) if every is None or s in every)
            if not seeds:
                continue
            ours = np.array([score[method, s] for s in seeds])
            theirs = np.array([score[baseline, s] for s in seeds])
            low, high = delta_cvar_interval(ours, theirs, alpha=CVAR_ALPHA)
            lines.append(
                f"| {task} | {method} | {', '.join(map(str, seeds))} | {ours.mean() - theirs.mean():+.0f} | "
                f"{cvar(ours, CVAR_ALPHA) - cvar(theirs, CVAR_ALPHA):+.0f} | [{low:+.0f}, {high:+.0f}] |"
            )
    return "\n".join(lines) + "\n"


def curves(runs: list[dict[str, Any]], every: int) -> str:
    """Per task, the mean return of the training episodes ending in each bin of ``every`` env steps, one column
    per (method, seed); the bins go as far as the longest run."""
    if every < 1:
        raise SystemExit(f"--curves must be >= 1 env step, got {every}")
    lines = []
    for task in sorted({r["task_name"] for r in runs}):
        of_task = sorted((r for r in runs if r["task_name"] == task), key=lambda r: (r["method"], r["seed"]))
        series = [(np.asarray(r["curve"]["timesteps"]), np.asarray(r["curve"]["mean_return"])) for r in of_task]
        last = max((int(t.max()) for t, _ in series if t.size), default=0)
        lines += [
            f"| {task}, env steps | " + " | ".join(f"{r['method']} s{r['seed']}" for r in of_task) + " |",
            "|---" * (len(of_task) + 1) + "|",
        ]
        for end in range(every, last + every, every):
            cells = []
            for steps, returns in series:
                in_bin = returns[(steps > end - every) & (steps <= end)]
                cells.append(f"{in_bin.mean():.0f}" if in_bin.size else "-")
            lines.append(f"| {end} | " + " | ".join(cells) + " |")
        lines.append("")
    return "\n".join(lines)


def rises(runs: list[dict[str, Any]], fraction: float, complete: bool = False) -> str:
    """Per task and method, over seeds: the mean training return of the episodes in the curves' last ``fraction``
    of env steps, and the rise of the fitted line there (``late_rise``) with its 95% t-interval; with
    ``complete``, only the seeds every method has."""
    percent = f"{fraction:.0%}"
    lines = [
        f"| task | method | seeds | training return, last {percent} | rise over the last {percent} | 95% interval |",
        "|---|---|---|---|---|---|",
    ]
    for task, method, group in seed_groups(runs, complete):
        rise, level = [], []
        for run in group:
            steps, returns = np.asarray(run["curve"]["timesteps"]), np.asarray(run["curve"]["mean_return"])
            try:
                rise.append(late_rise(steps, returns, fraction))
            except ValueError as exc:
                raise SystemExit(f"{run['run_id']}: {exc}") from None
            level.append(returns[late_window(steps, fraction)].mean())
        low, high = t_interval(rise)
        interval = f"[{low:+.0f}, {high:+.0f}]" if len(rise) > 1 else "-"  # one seed has no spread
        lines.append(
            f"| {task} | {method} | {', '.join(str(r['seed']) for r in group)} | {np.mean(level):.0f} | "
            f"{np.mean(rise):+.0f} | {interval} |"
        )
    return "\n".join(lines) + "\n"


def draw_figures(runs: list[dict[str, Any]], out_dir: str, timeline_method: str) -> list[str]:
    """Per task, the training curves of every method and the gate timeline of ``timeline_method``'s lowest seed,
    written to ``out_dir``: the paths written."""
    from sb3_core.common.callbacks import read_gate_log
    from sb3_core.evidence import figures

    os.makedirs(out_dir, exist_ok=True)
    written = []
    for task in sorted({r["task_name"] for r in runs}):
        of_task = sorted((r for r in runs if r["task_name"] == task), key=lambda r: (r["method"], r["seed"]))
        per_method: dict[str, list[tuple[Any, Any]]] = {}
        for run in of_task:
            per_method.setdefault(run["method"], []).append((run["curve"]["timesteps"], run["curve"]["mean_return"]))
        path = os.path.join(out_dir, f"curves_{task}.png")
        written.append(str(figures.learning_curves(per_method, path, f"{task}: training episodes")))
        gated = [r for r in of_task if r["method"] == timeline_method and r.get("gate_log")]
        if gated:
            run = gated[0]
            records = read_gate_log(os.path.join(run["results_dir"], run["gate_log"]))
            path = os.path.join(out_dir, f"gate_timeline_{task}.png")
            title = f"{task}: the gate of {timeline_method}, seed {run['seed']}"
            written.append(str(figures.gate_timeline(records, path, title)))
    return written


def selected(run: dict[str, Any], tasks: list[str] | None, seeds: list[int] | None, methods: list[str] | None) -> bool:
    """Whether a run passes the filters (None: any task, seed or method)."""
    return (
        (tasks is None or run["task_name"] in tasks)
        and (seeds is None or run["seed"] in seeds)
        and (methods is None or run["method"] in methods)
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("folders", nargs="+", metavar="FOLDER", help="results folders, FOLDER:OLD=NEW renames")
    parser.add_argument("--complete", action="store_true", help="per task, only seeds every method has")
    parser.add_argument("--tasks", nargs="+", metavar="TASK", help="only these tasks (e.g. faucet-open-v3)")
    parser.add_argument("--seeds", nargs="+", type=int, metavar="SEED", help="only these training seeds")
    parser.add_argument("--methods", nargs="+", metavar="METHOD", help="only these methods (after any renames)")
    parser.add_argument("--held-out", type=int, metavar="N", help="score runs on their first N held-out seeds")
    parser.add_argument("--preset", help="score runs on this evaluation preset (default: each run's primary one)")
    parser.add_argument("--against", metavar="METHOD", help="add each method's differences to this method's")
    parser.add_argument("--curves", type=int, metavar="STEPS", help="write the training curves in bins of STEPS")
    parser.add_argument("--late-rise", type=float, metavar="FRACTION", help="the curves' rise over their last FRACTION")
    parser.add_argument("--out", help="where to write the table (default: the one folder's summary.md)")
    parser.add_argument("--figures", metavar="DIR", help="also draw training curves and a gate timeline per task")
    parser.add_argument("--timeline", default="core", metavar="METHOD", help="whose gate --figures draws (core)")
    args = parser.parse_args()
    if args.out is None and (len(args.folders) > 1 or args.curves is not None or args.late_rise is not None):
        parser.error("several folders, --curves and --late-rise need --out")
    if args.curves is not None and args.late_rise is not None:
        parser.error("--curves and --late-rise write different tables; give one")
    if args.against is not None and (args.curves is not None or args.late_rise is not None):
        parser.error("--against compares final scores; it does not apply to --curves or --late-rise")
    runs = [
        run
        for source in args.folders
        for run in load_runs(source)
        if selected(run, args.tasks, args.seeds, args.methods)
    ]
    if args.held_out is not None or args.preset is not None:
        runs = [rescored(run, args.held_out, args.preset) for run in runs]
    if args.curves is not None:
        table = curves(runs, args.curves)
    elif args.late_rise is not None:
        table = rises(runs, args.late_rise, complete=args.complete)
    else:
        table = summary(runs, complete=args.complete)
    if args.against is not None:
        table += "\n" + against(runs, args.against, complete=args.complete)
    print(table)
    out = args.out or os.path.join(args.folders[0].partition(":")[0], "summary.md")
    with open(out, "w", encoding="utf-8") as fh:
        fh.write(table)
    if args.figures is not None:
        for path in draw_figures(runs, args.figures, args.timeline):
            print(f"wrote {path}")


if __name__ == "__main__":
    main()
