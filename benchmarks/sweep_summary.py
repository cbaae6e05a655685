"""Per-seed table of a sweep's results folder: mean return and success rate of each method and seed, and the gate's
share of the env steps.

    python benchmarks/sweep_summary.py benchmarks/results/metaworld_gate_reach
"""

from __future__ import annotations

import argparse
import glob
import json
import os

import numpy as np


def summary(folder: str) -> str:
    runs = [json.load(open(path)) for path in sorted(glob.glob(os.path.join(folder, "runs", "*.json")))]
    runs = [r for r in runs if r.get("status") == "ok"]
    lines = [
        "| task | method | return per seed | success per seed | mean return | worst seed | gate's share of steps |",
        "|---|---|---|---|---|---|---|",
    ]
    for task, method in sorted({(r["task_name"], r["method"]) for r in runs}):
        group = sorted((r for r in runs if r["task_name"] == task and r["method"] == method), key=lambda r: r["seed"])
        returns = np.array([r["mean_return"] for r in group])
        success = ", ".join(f"{r['success_rate']:.1f}" for r in group)
        share = np.mean([r["env_steps"]["gate"] / max(1, r["env_steps"]["total"]) for r in group])
        lines.append(
            f"| {task} | {method} | {', '.join(f'{x:.0f}' for x in returns)} | {success} | {returns.mean():.0f} | "
            f"{returns.min():.0f} | {share:.0%} |"
        )
    return "\n".join(lines) + "\n"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("folder")
    args = parser.parse_args()
    table = summary(args.folder)
    print(table)
    with open(os.path.join(args.folder, "summary.md"), "w") as fh:
        fh.write(table)


if __name__ == "__main__":
    main()
