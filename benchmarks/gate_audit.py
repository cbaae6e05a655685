"""Gate audit: how often does the deployed rule promote a worse candidate, or reject a better one?

CORE trains on a fast lane at the settings of ``learner_parity.py`` (RL-Zoo's tuned ppo_lstm entry, paired
gate). At every decision the incumbent and the candidate that were judged are kept. Afterwards each kept
decision is judged again, on ``--audit-seeds`` fresh matched seeds (64 by default) with the same stochastic,
common-random-number actions as the training pairs and the observation statistics of that moment. That large
sample is the reference: a candidate is *worse* when its mean paired delta is below zero by more than two standard
errors, *better* when above by more than two, otherwise *unclear*.

Printed, per lane: the decisions, how the deployed rule split them, the false-promote rate (promoted, truly
worse; over the truly worse candidates), the false-reject rate (rolled back, truly better; over the truly better
ones), and beside the false-promote rate the mean of Eq. 10's envelope over the truly worse candidates,
``exp(-2 n delta^2 / (b - a)^2)`` with the decision's n pairs, ``delta = tau_green - mu`` (mu the reference's
two-sided score) and ``[a, b]`` the range of the reference's paired deltas. One JSON per lane and seed under
``--out``; a rerun skips finished ones.

    python benchmarks/gate_audit.py --lanes CartPoleNoVel PendulumNoVel --seeds 1 2 3
"""

from __future__ import annotations

import argparse
import copy
import json
import math
import os
import warnings
from concurrent.futures import ProcessPoolExecutor, as_completed
from typing import Any

import numpy as np
from learner_parity import LANES, VARIANTS, build_run


def audit_one(
    lane: str, variant: str, seed: int, audit_seeds: int, max_decisions: int, out: str, budget: int | None = None
) -> dict[str, Any]:
    import torch as th

    th.set_num_threads(1)
    warnings.filterwarnings("ignore")
    from sb3_core import CORE, GateCallback, matched_evaluate
    from sb3_core.common.gate import two_sided_penalty

    kept: list[dict[str, Any]] = []

    class Audited(CORE):
        def _judge_pairs(self, critic):  # type: ignore[no-untyped-def]
            before = (self._incumbent, self._candidate, copy.deepcopy(self.get_vec_normalize_env()))
            decided = super()._judge_pairs(critic)
            if decided:
                kept[-1]["states"] = before
            return decided

    class Keep(GateCallback):
        def _on_gate_decision(self, record) -> bool:  # type: ignore[no-untyped-def]
            kept.append({"record": record.to_dict()})
            return True

    env_id, _, model, zoo, _, _ = build_run(lane, variant, "core", seed, algo=Audited)
    model.learn(int(budget or zoo["n_timesteps"]), callback=Keep())
    decisions = [k for k in kept if "states" in k and k["record"]["reason"] == "gate"]
    rng = np.random.default_rng(seed)
    if len(decisions) > max_decisions:
        decisions = [decisions[i] for i in sorted(rng.choice(len(decisions), max_decisions, replace=False))]
    # Not deepcopy: gSDE's exploration matrix is a non-leaf tensor, which deepcopy refuses (the shifted pendulum)
    incumbent_policy, candidate_policy = model._policy_copy(), model._policy_copy()
    results = []
    for index, entry in enumerate(decisions):
        incumbent, candidate, vec_normalize = entry["states"]
        for policy, state in ((incumbent_policy, incumbent), (candidate_policy, candidate)):
            with th.no_grad():
                for p, saved in zip(policy.actor_parameters(), state.params, strict=True):
                    p.copy_(saved)
        normalizer = vec_normalize.normalize_obs if vec_normalize is not None else None
        seeds = [int(s) for s in np.random.default_rng([seed, index]).integers(0, 2**31 - 1, audit_seeds)]
        inc, cand = matched_evaluate(
            [incumbent_policy, candidate_policy],
            env_id,
            seeds,
            deterministic=False,
            noise_seed=index,
            obs_normalizer=normalizer,
        )
        record = entry["record"]
        scale = record["score_scale"] or 1.0
        deltas = (cand.returns - inc.returns) / scale
        mean, se = float(np.mean(deltas)), float(np.std(deltas, ddof=1) / math.sqrt(len(deltas)))
        penalty = two_sided_penalty(
            float(np.mean(cand.uncertainty)),
            float(np.mean(inc.uncertainty)),
            model.gate_profile.c_u,
            model.gate_profile.c_0,
        )
        truth = "better" if mean - 2 * se > 0 else "worse" if mean + 2 * se < 0 else "unclear"
        mu = mean - penalty
        width = float(np.ptp(deltas)) or 1.0
        margin = record["tau_green"] - mu
        envelope = math.exp(-2 * record["n_pairs"] * margin**2 / width**2) if margin > 0 else 1.0
        results.append(
            {
                "iteration": record["iteration"],
                "decision": record["decision"],
                "n_pairs": record["n_pairs"],
                "deployed_base_score": record["base_score"],
                "reference_mean_delta": mean,
                "reference_se": se,
                "truth": truth,
                "eq10_envelope": envelope,
            }
        )
    summary = {"lane": lane, "variant": variant, "seed": seed, "audit_seeds": audit_seeds, "decisions": results}
    path = os.path.join(out, f"{lane}-{variant}-seed{seed}.json")
    with open(f"{path}.tmp", "w") as fh:
        json.dump(summary, fh, indent=1)
    os.replace(f"{path}.tmp", path)
    return summary


def rates(decisions: list[dict[str, Any]]) -> dict[str, Any]:
    """False-promote and false-reject rates of the deployed rule against the reference."""
    worse = [d for d in decisions if d["truth"] == "worse"]
    better = [d for d in decisions if d["truth"] == "better"]
    promoted_worse = [d for d in worse if d["decision"] == "promote"]
    rejected_better = [d for d in better if d["decision"] == "rollback"]
    return {
        "decisions": len(decisions),
        "split": {k: sum(d["decision"] == k for d in decisions) for k in ("promote", "monitor", "rollback")},
        "truth": {k: sum(d["truth"] == k for d in decisions) for k in ("better", "unclear", "worse")},
        "false_promote_rate": len(promoted_worse) / len(worse) if worse else float("nan"),
        "false_reject_rate": len(rejected_better) / len(better) if better else float("nan"),
        "eq10_envelope_mean": float(np.mean([d["eq10_envelope"] for d in worse])) if worse else float("nan"),
        "promoted_and_worse": len(promoted_worse),
        "promotions": sum(d["decision"] == "promote" for d in decisions),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--lanes", nargs="+", default=list(LANES), choices=list(LANES))
    parser.add_argument("--variant", default="nominal", choices=list(VARIANTS))
    parser.add_argument("--seeds", nargs="+", type=int, default=[1, 2, 3])
    parser.add_argument("--audit-seeds", type=int, default=64)
    parser.add_argument("--max-decisions", type=int, default=15, help="decisions re-judged per run (sampled)")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--budget", type=int, default=None, help="env steps per run (default: the zoo's)")
    parser.add_argument("--out", default="benchmarks/results/gate_audit")
    args = parser.parse_args()
    os.makedirs(args.out, exist_ok=True)
    summaries, jobs = [], []
    for lane in args.lanes:
        for seed in args.seeds:
            path = os.path.join(args.out, f"{lane}-{args.variant}-seed{seed}.json")
            if os.path.exists(path):
                with open(path) as fh:
                    summaries.append(json.load(fh))
            else:
                jobs.append((lane, args.variant, seed, args.audit_seeds, args.max_decisions, args.out, args.budget))
    with ProcessPoolExecutor(max_workers=args.workers) as pool:
        for future in as_completed([pool.submit(audit_one, *job) for job in jobs]):
            summaries.append(future.result())
    lines = [
        f"Gate audit: deployed decisions re-judged on {args.audit_seeds} fresh matched seeds (stochastic, common "
        f"random numbers), {args.variant} lanes, seeds {args.seeds}",
        "",
        "| lane | decisions | promote / monitor / rollback | better / unclear / worse | false promote | "
        "Eq. 10 envelope | false reject |",
        "|---|---|---|---|---|---|---|",
    ]
    for lane in args.lanes:
        decisions = [d for s in summaries if s["lane"] == lane for d in s["decisions"]]
        r = rates(decisions)
        split, truth = r["split"], r["truth"]
        lines.append(
            f"| {lane} | {r['decisions']} | {split['promote']} / {split['monitor']} / {split['rollback']} | "
            f"{truth['better']} / {truth['unclear']} / {truth['worse']} | {r['false_promote_rate']:.2f} "
            f"({r['promoted_and_worse']} of {truth['worse']}) | {r['eq10_envelope_mean']:.2f} | "
            f"{r['false_reject_rate']:.2f} |"
        )
    text = "\n".join(lines) + "\n"
    print(text)
    with open(os.path.join(args.out, "summary.md"), "w") as fh:
        fh.write(text)


if __name__ == "__main__":
    main()
