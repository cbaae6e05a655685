"""Training curves of one learner-parity run: SB3's logger output of every update, for comparing two arms.

Trains the run that ``learner_parity.py`` (or ``learner_factors.py`` with ``--overrides``) would train, with the
same settings and seed, and writes SB3's CSV log of every update (``progress.csv``: ``rollout/ep_rew_mean``,
``train/*``, ``risk/*``, ``gate/*``) to ``--out``. Nothing is scored: the run's final score is its JSON in
``benchmarks/results/learner_parity/runs/``. Then it prints a few columns every ``--every`` updates.

    python benchmarks/training_curves.py --lane PendulumNoVel --variant moderate --method core --seed 10
        [--overrides '{"target_kl": 10.0}'] [--out /tmp/curves/core-seed10] [--every 3]
"""

from __future__ import annotations

import argparse
import csv
import json
import pathlib
import sys
import warnings

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
from learner_parity import METHODS, VARIANTS, build_run  # noqa: E402

#: Columns printed (when the run logs them)
COLUMNS = ("time/total_timesteps", "rollout/ep_rew_mean", "train/entropy_loss", "train/std", "gate/decision")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--lane", choices=("CartPoleNoVel", "PendulumNoVel"), required=True)
    parser.add_argument("--variant", choices=tuple(VARIANTS), default="moderate")
    parser.add_argument("--method", choices=tuple(METHODS), required=True)
    parser.add_argument("--seed", type=int, required=True)
    parser.add_argument("--overrides", default="{}", help="JSON object of CORE keyword arguments to change")
    parser.add_argument("--budget", type=int, default=None, help="env steps (default: the zoo's)")
    parser.add_argument("--out", default=None, help="folder of the CSV log (default: a temporary folder)")
    parser.add_argument("--every", type=int, default=3, help="print every n-th update")
    args = parser.parse_args()
    overrides = json.loads(args.overrides)
    if not isinstance(overrides, dict):
        parser.error("--overrides must be a JSON object")
    warnings.filterwarnings("ignore")
    import tempfile

    import torch as th
    from stable_baselines3.common.logger import configure

    th.set_num_threads(1)
    out = args.out or tempfile.mkdtemp(prefix="training_curves_")
    run = build_run(args.lane, args.variant, args.method, args.seed, overrides)
    model = run.model
    model.set_logger(configure(out, ["csv"]))
    model.learn(int(args.budget or run.zoo["n_timesteps"]))
    with open(pathlib.Path(out) / "progress.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    shown = [c for c in COLUMNS if rows and c in rows[0]]
    print(f"{args.lane} {args.variant} {args.method} seed {args.seed} {overrides or ''}: {out}/progress.csv")
    print("  ".join(f"{c:>22}" for c in shown))
    for row in rows[:: max(1, args.every)]:
        print("  ".join(f"{row[c]:>22}" if row[c] == "" else f"{float(row[c]):>22.3f}" for c in shown))


if __name__ == "__main__":
    main()
