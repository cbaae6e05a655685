"""Gate audit: how often does the deployed rule promote a worse candidate, or reject a better one?

CORE trains on a fast lane at the settings of ``learner_parity.py`` (RL-Zoo's tuned ppo_lstm entry, paired
gate). At every decision the incumbent and the candidate that were judged are kept. Afterwards each kept
decision is judged again, on ``--audit-seeds`` fresh matched seeds (64 by default) with the same stochastic,
common-random-number actions as the training pairs and the observation statistics of that moment. That large
sample is the reference: a candidate is *worse* when its mean paired delta is below zero by more than two standard
errors, *better* when above by more than two, otherwise *unclear*.

``--tasks`` audits sweep tasks instead (e.g. ``sb3_core/MetaWorld-faucet-open-v3-Shift-v0``), trained as the sweep
trains method ``core`` (its entry in ``hyperparams/core.yml``, or in the ``core.yml`` of ``--hyperparams``, e.g.
``hyperparams/tuned``) for ``--budget`` steps. ``--deterministic-reference``
judges every kept decision a second time with deterministic actions (the policies' modes), on the same seeds: what a
deterministic held-out evaluation sees, where the gate's pairs act stochastically. ``--from-step`` samples only the
decisions taken at or after that many env steps (the late ones, near convergence). The final decision
(``gate_final_decision``) is kept like the others.

Printed, per lane: the decisions, how the deployed rule split them, the false-promote rate (promoted, truly
worse; over the truly worse candidates), the false-reject rate (rolled back, truly better; over the truly better
ones), and beside the false-promote rate the mean of Eq. 10's envelope over the truly worse candidates,
``exp(-2 n delta^2 / (b - a)^2)`` with the decision's n pairs, ``delta = tau_green - mu`` (mu the reference's
two-sided score) and ``[a, b]`` the range of the reference's paired deltas. One JSON per lane and seed under
``--out``; a rerun skips finished ones and continues unfinished ones: a run's checkpoints, the decisions it has
kept and those judged are under ``--out``'s ``checkpoints/`` until its JSON is written (``audit_one``).

    python benchmarks/gate_audit.py --lanes CartPoleNoVel PendulumNoVel --seeds 1 2 3
    python benchmarks/gate_audit.py --tasks sb3_core/MetaWorld-faucet-open-v3-Shift-v0 --seeds 3 --budget 300000 \
        --from-step 150000 --max-decisions 10 --audit-seeds 32 --deterministic-reference --out DIR
    python benchmarks/gate_audit.py --tasks sb3_core/PendulumNoVel-Shift-v0 --budget 100000 \
        --hyperparams hyperparams/tuned --out DIR
"""

from __future__ import annotations

import argparse
import contextlib
import functools
import json
import math
import os
import pickle
import warnings
from concurrent.futures import ProcessPoolExecutor, as_completed
from typing import Any

import numpy as np
from learner_parity import LANES, VARIANTS, build_run

from sb3_core.evidence.sweep import portable_folder, task_name

#: The references a decision is judged against: the gate's own kind of actions, and the modes
REFERENCES = ("stochastic", "deterministic")


def judge(deltas: np.ndarray) -> tuple[float, float, str]:
    """The reference verdict on paired deltas: (mean, standard error, truth), truth ``better`` / ``worse`` when
    the mean is beyond two standard errors of zero, else ``unclear``."""
    mean, se = float(np.mean(deltas)), float(np.std(deltas, ddof=1) / math.sqrt(len(deltas)))
    truth = "better" if mean - 2 * se > 0 else "worse" if mean + 2 * se < 0 else "unclear"
    return mean, se, truth


def build_task_run(task: str, seed: int, budget: int, algo: type, hyperparams: str | None = None) -> tuple[str, Any]:
    """(env id, model) of method ``core`` on a sweep task, built as the sweep builds it (from the zoo files of
    ``hyperparams``, the package's own by default)."""
    from sb3_core.evidence.sweep import RunSpec, make_run_env, make_run_model, resolve_run

    run = RunSpec(
        task, "core", seed, budget, presets=(), primary_preset="", eval_seeds=(), suite="audit", hyperparams=hyperparams
    )
    resolved = resolve_run(run)
    return task, make_run_model(run, resolved, make_run_env(run, resolved), algo_class=algo)


def result_name(target: str, variant: str, seed: int) -> str:
    return f"{target}-{variant}-seed{seed}" if target in LANES else f"{task_name(target)}-seed{seed}"


def _kept_files(decisions_dir: str) -> list[str]:
    """The decisions a run has kept, in the order taken (``<iteration>-<sequence>.pt``; a kill's temporary files
    left out)."""
    return sorted(f for f in os.listdir(decisions_dir) if f.endswith(".pt"))


def audit_one(
    target: str,
    variant: str,
    seed: int,
    audit_seeds: int,
    max_decisions: int,
    out: str,
    budget: int | None = None,
    from_step: int = 0,
    deterministic_reference: bool = False,
    hyperparams: str | None = None,
    checkpoint_every: int = 10,
) -> dict[str, Any]:
    """Train ``target`` (a fast lane, or a sweep task id), keep its decisions, and judge a sample of them again.

    Nothing finished is lost to a kill: the run saves a checkpoint every ``checkpoint_every`` iterations under
    ``out/checkpoints/<name>/``, each kept decision (its record, the judged pair's actor parameters and the
    observation statistics of that moment) is written there as it is taken, and each judged decision's result too.
    A rerun continues the training from its newest checkpoint (the decisions taken after it are taken again) and
    judges only what is left; the folder is removed when the result is written."""
    import shutil

    import torch as th

    th.set_num_threads(1)
    warnings.filterwarnings("ignore")
    from sb3_core import CORE, GateCallback, matched_evaluate
    from sb3_core.common.base import CheckpointError
    from sb3_core.common.checkpoints import RunCheckpointCallback, list_checkpoints, resume
    from sb3_core.common.files import atomic_write_text
    from sb3_core.common.gate import two_sided_penalty
    from sb3_core.common.persistence import atomic_save

    name = result_name(target, variant, seed)
    work = os.path.join(out, "checkpoints", name)
    run_dir, decisions_dir = os.path.join(work, "run"), os.path.join(work, "decisions")
    trained_path, judged_path = os.path.join(work, "trained.json"), os.path.join(work, "judged.json")
    os.makedirs(decisions_dir, exist_ok=True)
    pending: list[dict[str, Any]] = []

    class Audited(CORE):
        def _decide_on_pairs(self, u_rollout, gate_steps=0, final=False):  # type: ignore[no-untyped-def]
            # Every judged decision, the final one too; VecNormalize's pickle leaves its VecEnv out (__getstate__)
            incumbent, candidate = self._incumbent, self._candidate
            vec_normalize = self.get_vec_normalize_env()
            statistics = pickle.dumps(vec_normalize) if vec_normalize is not None else None
            pending.clear()
            super()._decide_on_pairs(u_rollout, gate_steps, final)
            for record in pending:
                if record["reason"] == "gate" and record["timesteps"] >= from_step:
                    state = {
                        "record": record,
                        "incumbent": incumbent.params,
                        "candidate": candidate.params,
                        "vec_normalize": statistics,
                    }
                    sequence = len(_kept_files(decisions_dir))
                    path = os.path.join(decisions_dir, f"{record['iteration']:08d}-{sequence:05d}.pt")
                    atomic_save(functools.partial(th.save, state), path)

    class Keep(GateCallback):
        def _on_gate_decision(self, record) -> bool:  # type: ignore[no-untyped-def]
            pending.append(record.to_dict())
            return True

    if target in LANES:
        env_id, _, model, zoo, _, _ = build_run(target, variant, "core", seed, algo=Audited)
        budget = int(budget or zoo["n_timesteps"])
    else:
        if budget is None:
            raise ValueError(f"--budget is required for a task ({target})")
        env_id, model = build_task_run(target, seed, budget, Audited, hyperparams)
    if list_checkpoints(run_dir):
        try:
            model = resume(Audited, run_dir, model.get_env())
        except CheckpointError:  # none loads: the run starts over
            pass
    finished = None
    if os.path.exists(trained_path):
        with open(trained_path) as fh:
            finished = json.load(fh)["num_timesteps"]
    if finished != model.num_timesteps:
        # Training goes on from the checkpoint (none: from the start); the decisions after it are taken again
        for stale in (trained_path, judged_path):
            if os.path.exists(stale):
                os.remove(stale)
        for kept_file in _kept_files(decisions_dir):
            if int(kept_file.split("-")[0]) > getattr(model, "gate_iteration", 0):
                os.remove(os.path.join(decisions_dir, kept_file))
        callbacks = [Keep(), RunCheckpointCallback(run_dir, save_freq=checkpoint_every, keep=2)]
        resumed = model.num_timesteps > 0
        model.learn(max(0, budget - model.num_timesteps), callback=callbacks, reset_num_timesteps=not resumed)
        atomic_write_text(trained_path, json.dumps({"num_timesteps": int(model.num_timesteps)}))
    files = _kept_files(decisions_dir)
    rng = np.random.default_rng(seed)
    if len(files) > max_decisions:
        files = [files[i] for i in sorted(rng.choice(len(files), max_decisions, replace=False))]
    judged: dict[str, dict[str, Any]] = {}
    if os.path.exists(judged_path):
        with open(judged_path) as fh:
            judged = json.load(fh)
    # Not deepcopy: gSDE's exploration matrix is a non-leaf tensor, which deepcopy refuses (the shifted pendulum)
    incumbent_policy, candidate_policy = model._policy_copy(), model._policy_copy()
    for index, kept_file in enumerate(files):
        if kept_file in judged:
            continue
        entry = th.load(os.path.join(decisions_dir, kept_file), weights_only=False)
        for policy, params in ((incumbent_policy, entry["incumbent"]), (candidate_policy, entry["candidate"])):
            with th.no_grad():
                for p, saved in zip(policy.actor_parameters(), params, strict=True):
                    p.copy_(saved)
        statistics = entry["vec_normalize"]
        normalizer = pickle.loads(statistics).normalize_obs if statistics is not None else None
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
        mean, se, truth = judge(deltas)
        penalty = two_sided_penalty(
            float(np.mean(cand.uncertainty)),
            float(np.mean(inc.uncertainty)),
            model.gate_profile.c_u,
            model.gate_profile.c_0,
        )
        mu = mean - penalty
        width = float(np.ptp(deltas)) or 1.0
        margin = record["tau_green"] - mu
        envelope = math.exp(-2 * record["n_pairs"] * margin**2 / width**2) if margin > 0 else 1.0
        result = {
            "iteration": record["iteration"],
            "timesteps": record["timesteps"],
            "final": bool(record.get("final", False)),
            "decision": record["decision"],
            "n_pairs": record["n_pairs"],
            "deployed_base_score": record["base_score"],
            "reference_mean_delta": mean,
            "reference_se": se,
            "truth": truth,
            "eq10_envelope": envelope,
            "incumbent_return": float(np.mean(inc.returns)),
            "candidate_return": float(np.mean(cand.returns)),
            # What the deployed rule saw of each side on its n pairs: beside the fresh seeds' returns above, how far
            # the incumbent's record (replayed pairs keep it while theta_k stays) is from theta_k's reference
            "deployed_incumbent_return": record.get("incumbent_mean_return"),
            "deployed_candidate_return": record.get("candidate_mean_return"),
        }
        if deterministic_reference:
            inc_mode, cand_mode = matched_evaluate(
                [incumbent_policy, candidate_policy], env_id, seeds, deterministic=True, obs_normalizer=normalizer
            )
            mode_mean, mode_se, mode_truth = judge((cand_mode.returns - inc_mode.returns) / scale)
            result["deterministic"] = {
                "reference_mean_delta": mode_mean,
                "reference_se": mode_se,
                "truth": mode_truth,
                "incumbent_return": float(np.mean(inc_mode.returns)),
                "candidate_return": float(np.mean(cand_mode.returns)),
            }
        judged[kept_file] = result
        atomic_write_text(judged_path, json.dumps(judged, indent=1))
    summary = {
        "lane": target,
        "variant": variant,
        "seed": seed,
        "audit_seeds": audit_seeds,
        "decisions": [judged[f] for f in files],
    }
    atomic_write_text(os.path.join(out, f"{name}.json"), json.dumps(summary, indent=1))
    shutil.rmtree(work)
    with contextlib.suppress(OSError):  # the last run's: nothing else is in progress
        os.rmdir(os.path.join(out, "checkpoints"))
    return summary


def _truth(decision: dict[str, Any], reference: str) -> str:
    return decision["truth"] if reference == "stochastic" else decision[reference]["truth"]


def rates(decisions: list[dict[str, Any]], reference: str = "stochastic") -> dict[str, Any]:
    """False-promote and false-reject rates of the deployed rule against the reference (``REFERENCES``)."""
    decisions = [d for d in decisions if reference == "stochastic" or reference in d]
    worse = [d for d in decisions if _truth(d, reference) == "worse"]
    better = [d for d in decisions if _truth(d, reference) == "better"]
    promoted_worse = [d for d in worse if d["decision"] == "promote"]
    rejected_better = [d for d in better if d["decision"] == "rollback"]
    return {
        "decisions": len(decisions),
        "split": {k: sum(d["decision"] == k for d in decisions) for k in ("promote", "monitor", "rollback")},
        "truth": {k: sum(_truth(d, reference) == k for d in decisions) for k in ("better", "unclear", "worse")},
        "false_promote_rate": len(promoted_worse) / len(worse) if worse else float("nan"),
        "false_reject_rate": len(rejected_better) / len(better) if better else float("nan"),
        # Eq. 10 bounds the gate's own (stochastic) reference only
        "eq10_envelope_mean": (
            float(np.mean([d["eq10_envelope"] for d in worse])) if worse and reference == "stochastic" else float("nan")
        ),
        "promoted_and_worse": len(promoted_worse),
        "promotions": sum(d["decision"] == "promote" for d in decisions),
    }


#: The returns :func:`record_against_reference` averages: each side on the deployed pairs and on the fresh seeds.
RETURN_KEYS = ("deployed_incumbent_return", "incumbent_return", "deployed_candidate_return", "candidate_return")


def record_against_reference(decisions: list[dict[str, Any]]) -> dict[str, float] | None:
    """Mean return of each side as the deployed rule saw it (its n pairs) and on the fresh seeds, over the decisions
    that kept both (judged after the audit began to keep the deployed side); None when there is none.

    Replayed pairs judge every candidate against theta_k's record until one is promoted: a record far above
    theta_k's reference is the luck that the decisions of a rollback streak share."""
    kept = [d for d in decisions if d.get("deployed_incumbent_return") is not None]
    if not kept:
        return None
    return {
        "decisions": len(kept),
        **{key: float(np.mean([d[key] for d in kept])) for key in RETURN_KEYS},
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--lanes", nargs="+", default=list(LANES), choices=list(LANES))
    parser.add_argument("--tasks", nargs="+", default=None, help="sweep task ids to audit instead of --lanes")
    parser.add_argument("--variant", default="nominal", choices=list(VARIANTS))
    parser.add_argument("--seeds", nargs="+", type=int, default=[1, 2, 3])
    parser.add_argument("--audit-seeds", type=int, default=64)
    parser.add_argument("--max-decisions", type=int, default=15, help="decisions re-judged per run (sampled)")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--budget", type=int, default=None, help="env steps per run (default: the zoo's)")
    parser.add_argument("--from-step", type=int, default=0, help="sample only decisions at or after this env step")
    parser.add_argument(
        "--deterministic-reference", action="store_true", help="judge again with the modes, on the same seeds"
    )
    parser.add_argument(
        "--hyperparams", default=None, help="with --tasks: the folder of zoo files (e.g. hyperparams/tuned)"
    )
    parser.add_argument(
        "--checkpoint-every", type=int, default=10, help="iterations between a run's checkpoints (a rerun resumes)"
    )
    parser.add_argument("--out", default="benchmarks/results/gate_audit")
    args = parser.parse_args()
    if args.tasks is not None and args.budget is None:
        parser.error("--tasks needs --budget (a task's zoo entry gives no budget the audit can afford)")
    if args.checkpoint_every < 1:
        parser.error(f"--checkpoint-every must be >= 1 (iterations), got {args.checkpoint_every}")
    if args.hyperparams is not None and args.tasks is None:
        parser.error("--hyperparams needs --tasks (the lanes train at the settings of learner_parity.py)")
    hyperparams = os.path.abspath(args.hyperparams) if args.hyperparams is not None else None
    targets = args.tasks if args.tasks is not None else args.lanes
    variant = args.variant if args.tasks is None else "task"  # a task id names its shift itself
    os.makedirs(args.out, exist_ok=True)
    summaries, jobs = [], []
    for target in targets:
        for seed in args.seeds:
            path = os.path.join(args.out, f"{result_name(target, variant, seed)}.json")
            if os.path.exists(path):
                with open(path) as fh:
                    summaries.append(json.load(fh))
            else:
                jobs.append(
                    (target, variant, seed, args.audit_seeds, args.max_decisions, args.out, args.budget)
                    + (args.from_step, args.deterministic_reference, hyperparams, args.checkpoint_every)
                )
    with ProcessPoolExecutor(max_workers=args.workers) as pool:
        for future in as_completed([pool.submit(audit_one, *job) for job in jobs]):
            summaries.append(future.result())
    where = "tasks" if args.tasks is not None else f"{args.variant} lanes"
    if hyperparams is not None:
        where += f" at the settings of {portable_folder(hyperparams)}"  # the checkout's folder, not this machine's
    late = f", decisions from step {args.from_step}" if args.from_step else ""
    lines = [
        f"Gate audit: deployed decisions re-judged on {args.audit_seeds} fresh matched seeds (stochastic, common "
        f"random numbers{'; again with deterministic actions' if args.deterministic_reference else ''}), {where}, "
        f"seeds {args.seeds}{late}",
        "",
        "| lane | decisions | promote / monitor / rollback | better / unclear / worse | false promote | "
        "Eq. 10 envelope | false reject |",
        "|---|---|---|---|---|---|---|",
    ]
    references = REFERENCES if args.deterministic_reference else REFERENCES[:1]
    # Every judged decision of each lane's runs (one summary per lane and seed), gathered once for both tables
    decisions_of = {t: [d for s in summaries if s["lane"] == t for d in s["decisions"]] for t in targets}
    for target, reference in ((t, r) for t in targets for r in references):
        r = rates(decisions_of[target], reference)
        split, truth = r["split"], r["truth"]
        name = target if target in LANES else task_name(target)
        label = name if reference == "stochastic" else f"{name} (deterministic reference)"
        lines.append(
            f"| {label} | {r['decisions']} | {split['promote']} / {split['monitor']} / {split['rollback']} | "
            f"{truth['better']} / {truth['unclear']} / {truth['worse']} | {r['false_promote_rate']:.2f} "
            f"({r['promoted_and_worse']} of {truth['worse']}) | {r['eq10_envelope_mean']:.2f} | "
            f"{r['false_reject_rate']:.2f} |"
        )
    returns = [(t, record_against_reference(decisions_of[t])) for t in targets]
    if any(sides is not None for _, sides in returns):
        lines += [
            "",
            "Mean return of each side, on the decisions' own pairs (as the rule saw it) and on the fresh seeds:",
            "",
            "| lane | decisions | theta_k: pairs / fresh seeds | candidate: pairs / fresh seeds |",
            "|---|---|---|---|",
        ]
        for target, sides in returns:
            if sides is not None:
                name = target if target in LANES else task_name(target)
                incumbent = f"{sides['deployed_incumbent_return']:.1f} / {sides['incumbent_return']:.1f}"
                candidate = f"{sides['deployed_candidate_return']:.1f} / {sides['candidate_return']:.1f}"
                lines.append(f"| {name} | {sides['decisions']:.0f} | {incumbent} | {candidate} |")
    text = "\n".join(lines) + "\n"
    print(text)
    with open(os.path.join(args.out, "summary.md"), "w") as fh:
        fh.write(text)


if __name__ == "__main__":
    main()
