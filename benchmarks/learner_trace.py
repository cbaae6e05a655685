"""Per-iteration trace of one sweep run's learner: SB3's training logs (action std, approx KL, clip fraction,
learning rate, ...) and the gate's, at every iteration, to see where a run that falls short stops moving.

The run is built as the sweep builds it (``resolve_run``, ``make_run_env``, the run's seed), so with the same
code it repeats the sweep's run; the trace is SB3's CSV logger output, ``<out>/<run id>/progress.csv``.

    python benchmarks/learner_trace.py benchmarks/sweeps/metaworld_gate_own_noise.yml \\
        --task sb3_core/MetaWorld-faucet-open-v3-Shift-v0 --method core --seed 1 --out benchmarks/results/learner_trace

``--compare FOLDER ...`` prints the traces side by side instead: each key's mean over bins of ``--every`` env
steps, up to the shortest trace (a killed trace still compares on the steps it reached):

    python benchmarks/learner_trace.py --compare benchmarks/results/learner_trace/faucet-open-v3__core__seed1 \\
        benchmarks/results/learner_trace/faucet-open-v3__core_no_gate__seed1
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import json
import os
import time
from typing import Any

import torch as th
import yaml
from diagnostic_models import SeededEpisodesCORE, TwinEpisodesCORE
from stable_baselines3.common.logger import configure

import sb3_core.envs  # noqa: F401  (registers the ids)
from sb3_core import CORE, GateLogCallback
from sb3_core.evidence.sweep import SweepSpec, make_run_env, make_run_model, resolve_run

#: --episodes: the no-gate learners whose envs restart with seeds in twos (the pairs' shared starts) or alone
DIAGNOSTIC_MODELS = {"twin": TwinEpisodesCORE, "seeded": SeededEpisodesCORE}

#: Keys of the side-by-side table: what the learner moved (KL, std, clip fraction) and what the critic fits
COMPARED_KEYS = (
    "rollout/ep_rew_mean",
    "train/approx_kl",
    "train/clip_fraction",
    "train/std",
    "train/learning_rate",
    "train/explained_variance",
)


def read_trace(folder: str) -> list[tuple[int, dict[str, float]]]:
    """``(env steps, values)`` per iteration. SB3 writes the rollout's keys and the update's keys on separate
    rows; each update's row is joined to the rollout row before it."""
    rows: list[tuple[int, dict[str, float]]] = []
    with open(os.path.join(folder, "progress.csv"), encoding="utf-8") as fh:
        for row in csv.DictReader(fh):
            values = {key: float(value) for key, value in row.items() if value not in ("", None)}
            if "time/total_timesteps" in values:
                rows.append((int(values["time/total_timesteps"]), values))
            elif rows:
                rows[-1][1].update(values)
    return rows


def compare(folders: list[str], every: int) -> str:
    """Markdown: per bin of ``every`` env steps, each trace's mean of every key of :data:`COMPARED_KEYS`."""
    traces = [read_trace(folder) for folder in folders]
    last = min(trace[-1][0] for trace in traces)
    names = [os.path.basename(os.path.normpath(folder)) for folder in folders]
    header = ["env steps", *[f"{key.split('/')[1]} ({n + 1})" for key in COMPARED_KEYS for n in range(len(traces))]]
    lines = [" / ".join(f"({n + 1}) {name}" for n, name in enumerate(names)), ""]
    lines += ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for start in range(0, last, every):
        cells = [f"{_steps(start)}-{_steps(min(start + every, last))}"]
        for key in COMPARED_KEYS:
            for trace in traces:
                values = [v[key] for t, v in trace if start < t <= start + every and t <= last and key in v]
                cells.append(f"{sum(values) / len(values):.4g}" if values else "-")
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def _steps(n: int) -> str:
    return f"{n // 1000}k" if n >= 1000 else str(n)


def _parse_setting(parser: argparse.ArgumentParser, item: str) -> tuple[str, Any]:
    key, sep, value = item.partition("=")
    if not sep or not key:
        parser.error(f"--set takes KEY=YAML, got {item!r}")
    return key, yaml.safe_load(value)


def _settings(items: list[str]) -> dict[str, str]:
    """--set items as they name the trace's folder (the YAML text, spaces and braces dropped)."""
    table = str.maketrans("", "", " {}'\"")
    return {
        key: value.translate(table).replace(":", "-").replace(",", "_")
        for key, _, value in (item.partition("=") for item in items)
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("spec", nargs="?", help="a sweep spec (benchmarks/sweeps/*.yml)")
    parser.add_argument("--task")
    parser.add_argument("--method")
    parser.add_argument("--seed", type=int)
    parser.add_argument("--budget", type=int, default=None, help="env steps (default: the spec's)")
    parser.add_argument("--out", default="benchmarks/results/learner_trace")
    parser.add_argument(
        "--episodes",
        choices=tuple(DIAGNOSTIC_MODELS),
        default=None,
        help="a no-gate CORE run whose envs restart together with seeds in twos (twin) or each its own (seeded); "
        "see diagnostic_models.py",
    )
    parser.add_argument(
        "--set",
        nargs="+",
        default=[],
        metavar="KEY=YAML",
        help="hyperparameters over the run's (as a spec's overrides), e.g. train_on_incumbent=false",
    )
    parser.add_argument("--label", default=None, help="the trace folder's suffix (default: from --set)")
    parser.add_argument("--compare", nargs="+", metavar="FOLDER", help="traces to print side by side")
    parser.add_argument("--every", type=int, default=20_000, help="--compare: env steps per bin")
    args = parser.parse_args()
    if args.compare:
        print(compare(args.compare, args.every), end="")
        return
    if args.spec is None or args.task is None or args.method is None or args.seed is None:
        parser.error("a trace needs SPEC, --task, --method and --seed (or --compare FOLDER ...)")

    spec = SweepSpec.from_file(args.spec)
    runs = [r for r in spec.runs() if (r.task, r.method, r.seed) == (args.task, args.method, args.seed)]
    if not runs:
        raise SystemExit(f"{args.spec} has no run of task {args.task!r}, method {args.method!r}, seed {args.seed}")
    run = runs[0]
    if args.set:
        sets = dict(_parse_setting(parser, item) for item in args.set)
        run = dataclasses.replace(run, overrides={**run.overrides, **sets})
    th.set_num_threads(1)
    resolved = resolve_run(run)
    env = make_run_env(run, resolved)
    algo_class = None
    name = run.run_id
    if args.episodes is not None:
        if resolved.algo_class is not CORE or resolved.kwargs.get("gate", True):
            parser.error("--episodes changes a no-gate CORE run (a method such as core_no_gate)")
        algo_class = DIAGNOSTIC_MODELS[args.episodes]
        name += f"__{args.episodes}_episodes"
    name += f"__{args.label}" if args.label else "".join(f"__{k}={v}" for k, v in sorted(_settings(args.set).items()))
    model = make_run_model(run, resolved, env, algo_class)
    folder = os.path.join(args.out, name)
    os.makedirs(folder, exist_ok=True)
    model.set_logger(configure(folder, ["csv"]))
    callbacks = [GateLogCallback(os.path.join(folder, "gate.jsonl"))] if getattr(model, "gate", False) else []
    start = time.perf_counter()
    model.learn(args.budget or run.budget, callback=callbacks or None)
    with open(os.path.join(folder, "run.json"), "w", encoding="utf-8") as fh:
        record = {"run_id": run.run_id, "spec": args.spec, "episodes": args.episodes}
        json.dump({**record, "seconds": time.perf_counter() - start}, fh)
    print(f"wrote {folder}/progress.csv")


if __name__ == "__main__":
    main()
