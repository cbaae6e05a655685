"""One run's gate decisions, one line each: who was judged, on what evidence, and what was decided.

CORE trains on a fast lane at the settings of ``learner_parity.py`` (RL-Zoo's tuned ppo_lstm entry, CORE's lane
settings from ``hyperparams/core.yml``), optionally with a factor of ``learner_factors.py`` on top, and logs every
decision with :class:`~sb3_core.GateLogCallback`. Printed per decision: the iteration, the decision and its reason,
the mean paired delta and its standard error, the incumbent's and the candidate's mean return over the pairs, and
the pivot scale. The JSON lines stay in ``--log``.

    python benchmarks/gate_timeline.py --lane PendulumNoVel --variant nominal --factor gate_promote_unless_worse \
        --seed 4 --log gate.jsonl
"""

from __future__ import annotations

import argparse
import json
import math
import warnings
from typing import Any

from learner_factors import FACTORS, factor_entry
from learner_parity import LANES, VARIANTS, build_run


def timeline(
    lane: str, variant: str, method: str, overrides: dict[str, Any], seed: int, log: str, algo: type | None = None
) -> None:
    import torch as th

    th.set_num_threads(1)
    warnings.filterwarnings("ignore")
    from sb3_core import GateLogCallback

    run = build_run(lane, variant, method, seed, overrides, algo)
    run.model.learn(int(run.zoo["n_timesteps"]), callback=GateLogCallback(log))


def _number(value: Any) -> float:
    return math.nan if value is None else float(value)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--lane", default="PendulumNoVel", choices=list(LANES))
    parser.add_argument("--variant", default="nominal", choices=list(VARIANTS))
    parser.add_argument(
        "--factor", default=None, choices=list(FACTORS), help="a factor of learner_factors.py (default: CORE's lane)"
    )
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--log", required=True, help="JSON lines of the gate records (overwritten)")
    args = parser.parse_args()
    method, overrides, algo = factor_entry(args.factor) if args.factor else ("core", {}, None)
    open(args.log, "w").close()
    timeline(args.lane, args.variant, method, overrides, args.seed, args.log, algo)
    print("iter decision  reason       delta      SE  incumbent  candidate  pivot")
    with open(args.log) as fh:
        for line in fh:
            r = json.loads(line)
            print(
                f"{r['iteration']:4d} {r['decision']:9s} {r['reason']:9s} {_number(r['base_score']):8.1f} "
                f"{_number(r['standard_error']):7.1f} {_number(r['incumbent_mean_return']):10.1f} "
                f"{_number(r['candidate_mean_return']):10.1f} {_number(r['pivot_scale']):6.2f}"
            )


if __name__ == "__main__":
    main()
