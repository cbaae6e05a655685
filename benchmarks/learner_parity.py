"""Is CORE's learner as good as RecurrentPPO's, and what does its gate do to it? CORE(gate=False),
CORE(gate=False, robust=False), CORE with its paired gate, CORE with the separate gate and sb3-contrib's
RecurrentPPO side by side, at RL-Zoo's own tuned ``ppo_lstm`` settings, at equal total env steps.

The settings are read from the ``ppo_lstm.yml`` that ships with rl_zoo3 (entries ``CartPoleNoVel-v1`` and
``PendulumNoVel-v1``: n_envs, n_steps, batch_size, gamma, GAE lambda, epochs, learning-rate and clip schedules,
VecNormalize, gSDE, network sizes). CORE gets the same values where it has the parameter; what it does not take
is listed in the output. Each run trains on the lane (nominal, or the moderate shift preset) for the zoo's budget,
then its final policy is scored on ``--eval-seeds`` held-out matched seeds (deterministic actions, the training
run's VecNormalize statistics, frozen). Per method it prints the mean, the worst seed and CVaR_40 over seeds of
the per-seed mean return, and the training steps per second.

One JSON file per run under ``--out``/runs and a summary per lanes and variants; a rerun skips finished
runs, so the slow RecurrentPPO runs are paid once and CORE can be re-measured after a change. Runs go through a
process pool, one torch thread each.

    python benchmarks/learner_parity.py --seeds 1 2 3 4 5 --workers 2 --out benchmarks/results/learner_parity
"""

from __future__ import annotations

import argparse
import copy
import functools
import json
import os
import time
import warnings
from concurrent.futures import ProcessPoolExecutor, as_completed
from typing import Any, NamedTuple

import numpy as np

LANES = {"CartPoleNoVel": "CartPoleNoVel-v1", "PendulumNoVel": "PendulumNoVel-v1"}
VARIANTS = {"nominal": None, "moderate": "Shift"}
METHODS = (
    "recurrent_ppo",
    "recurrent_ppo_no_sde",
    "core_no_gate",
    "core_no_gate_no_robust",
    "core",
    "core_lane_no_gate",
    "core_separate",
)
#: RecurrentPPO's own default where the zoo entry leaves batch_size out
RECURRENT_PPO_BATCH_SIZE = 128


def zoo_entry(lane: str) -> dict[str, Any]:
    """The zoo's tuned ppo_lstm entry of ``lane``, as shipped with the installed rl_zoo3 (a copy: callers pop it)."""
    return dict(_zoo_entries()[LANES[lane]])


@functools.cache
def _zoo_entries() -> dict[str, Any]:
    import rl_zoo3
    import yaml

    path = os.path.join(os.path.dirname(rl_zoo3.__file__), "hyperparams", "ppo_lstm.yml")
    with open(path) as fh:
        return yaml.safe_load(fh)


def _settings(entry: dict[str, Any]) -> tuple[dict[str, Any], dict[str, Any]]:
    """(zoo keys, constructor kwargs) of an entry, schedules and policy_kwargs evaluated as the zoo does."""
    from rl_zoo3.utils import linear_schedule
    from torch import nn

    zoo: dict[str, Any] = {k: entry.pop(k) for k in ("n_timesteps", "n_envs", "normalize", "policy") if k in entry}
    kwargs = dict(entry)
    kwargs.setdefault("batch_size", RECURRENT_PPO_BATCH_SIZE)
    for key, value in list(kwargs.items()):
        if isinstance(value, str) and value.startswith("lin_"):
            kwargs[key] = linear_schedule(float(value[len("lin_") :]))
    if isinstance(kwargs.get("policy_kwargs"), str):
        kwargs["policy_kwargs"] = eval(kwargs["policy_kwargs"], {"nn": nn})  # the zoo's convention
    return zoo, kwargs


#: CORE's own lane settings that the zoo's RecurrentPPO entry has no counterpart for, from hyperparams/core.yml
CORE_LANE_KEYS = ("chunk_len", "target_kl")
#: ... and the ones the gated arms (and their no-gate partner, core_lane_no_gate) take as well
GATE_LANE_KEYS = (
    "use_sde",
    "sde_sample_freq",
    "gate_mode",
    "gate_profile",
    "gate_kwargs",
    "gate_horizon",
    "gate_cut_at_horizon",
    "gate_pairing",
    "gate_replay_limit",
    "gate_common_noise",
    "gate_pair_slots",
    "gate_final_decision",
)
#: ... of which these configure the gate alone
GATE_ONLY_KEYS = tuple(k for k in GATE_LANE_KEYS if k.startswith("gate_"))


def core_lane_settings(lane: str, keys: tuple[str, ...] = CORE_LANE_KEYS, variant: str = "nominal") -> dict[str, Any]:
    """CORE's entry of ``lane`` under ``variant`` in this repository's hyperparams/core.yml, restricted to ``keys``."""
    from sb3_core.envs.registration import fast_lane_id

    entry = _core_entries()[fast_lane_id(lane, VARIANTS[variant])]
    return {k: copy.deepcopy(entry[k]) for k in keys if k in entry}  # the file's values stay as read


@functools.cache
def _core_entries() -> dict[str, Any]:
    """This repository's hyperparams/core.yml, read once (every cached run's settings are checked against it)."""
    import yaml

    path = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "hyperparams", "core.yml")
    with open(path) as fh:
        return yaml.safe_load(fh)


def method_kwargs(
    method: str, kwargs: dict[str, Any], lane: str | None = None, variant: str = "nominal"
) -> tuple[dict[str, Any], list[str]]:
    """Constructor kwargs of ``method`` from the zoo's RecurrentPPO kwargs, and the keys it does not take."""
    kwargs = {**kwargs, "policy_kwargs": dict(kwargs.get("policy_kwargs", {}))}
    dropped: list[str] = []
    if method == "recurrent_ppo":
        return kwargs, dropped
    if method == "recurrent_ppo_no_sde":
        for key in ("use_sde", "sde_sample_freq"):
            if kwargs.pop(key, None) is not None:
                dropped.append(key)
        return kwargs, dropped
    # CORE: a separate critic encoder is its only layout (the zoo's enable_critic_lstm=True)
    if kwargs["policy_kwargs"].pop("enable_critic_lstm", True) is not True:
        dropped.append("policy_kwargs.enable_critic_lstm")
    if lane is not None:
        gated_lane = method in ("core", "core_lane_no_gate", "core_separate")
        kwargs.update(core_lane_settings(lane, CORE_LANE_KEYS + (GATE_LANE_KEYS if gated_lane else ()), variant))
        if gated_lane and not kwargs.get("use_sde", False):
            kwargs.pop("sde_sample_freq", None)
    if method.startswith("core_no_gate") or method == "core_lane_no_gate":
        kwargs["gate"] = False
    if method == "core_no_gate_no_robust":
        kwargs["robust"] = False
    if method == "core_separate":
        # The first design's gate episodes, capped at 200 steps as in the MetaWorld sweeps
        kwargs.update(gate_mode="separate", gate_horizon=200)
    return kwargs, dropped


def run_kwargs(
    lane: str, variant: str, method: str, overrides: dict[str, Any] | None = None
) -> tuple[dict[str, Any], dict[str, Any], list[str]]:
    """The zoo's keys of ``lane``, the constructor kwargs of ``method`` with ``overrides``, and the zoo settings
    the method does not take."""
    zoo, base_kwargs = _settings(zoo_entry(lane))
    kwargs, dropped = method_kwargs(method, base_kwargs, lane, variant)
    kwargs.update(overrides or {})
    if kwargs.get("chunk_len") == "n_steps":
        kwargs["chunk_len"] = kwargs["n_steps"]  # one sequence per env and rollout, cut only at episode starts
    return zoo, kwargs, dropped


def cached_run(
    path: str, lane: str, variant: str, method: str, overrides: dict[str, Any] | None = None
) -> dict[str, Any] | None:
    """The run stored at ``path`` if it was trained with the settings ``method`` has now, else None (the caller
    trains it again): a lane's settings in hyperparams/core.yml may have changed since."""
    if not os.path.exists(path):
        return None
    with open(path) as fh:
        record = json.load(fh)
    _, kwargs, _ = run_kwargs(lane, variant, method, overrides)
    planned = _compared({k: repr(v) for k, v in kwargs.items()})
    stored = _compared(record.get("settings", {}))
    if stored != planned:
        changed = sorted(k for k in planned.keys() | stored.keys() if planned.get(k) != stored.get(k))
        print(f"{os.path.basename(path)}: trained with other settings ({', '.join(changed)}), not reused")
        return None
    return record


def _compared(settings: dict[str, str]) -> dict[str, str]:
    """A run's recorded settings as two runs are compared: without the gate, the gate's own settings do nothing
    (the no-gate partner of a gated lane takes the lane's entry, gate settings included)."""
    if settings.get("gate") != repr(False):
        return settings
    return {k: v for k, v in settings.items() if k not in GATE_ONLY_KEYS}


class LaneRun(NamedTuple):
    """A model built on a lane at the zoo's settings, ready to learn (see :func:`build_run`)."""

    env_id: str
    env: Any  # the VecEnv, VecNormalize-wrapped where the zoo's entry normalises
    model: Any
    zoo: dict[str, Any]  # the zoo's keys of the entry (n_envs, n_timesteps, normalize, policy)
    kwargs: dict[str, Any]  # the constructor kwargs the model got
    dropped: list[str]  # the zoo settings the method does not take


def build_run(
    lane: str,
    variant: str,
    method: str,
    seed: int,
    overrides: dict[str, Any] | None = None,
    algo: type | None = None,
) -> LaneRun:
    """The lane's VecEnv and the model of ``method`` on it (``algo``: another class to build, a CORE subclass)."""
    from sb3_contrib import RecurrentPPO
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import VecNormalize

    import sb3_core.envs  # noqa: F401  (registers the lanes)
    from sb3_core import CORE
    from sb3_core.envs.registration import fast_lane_id

    env_id = fast_lane_id(lane, VARIANTS[variant])
    zoo, kwargs, dropped = run_kwargs(lane, variant, method, overrides)
    env = make_vec_env(env_id, n_envs=int(zoo["n_envs"]), seed=seed)
    if zoo.get("normalize"):
        env = VecNormalize(env, gamma=float(kwargs.get("gamma", 0.99)))
    if algo is None:
        algo = RecurrentPPO if method.startswith("recurrent_ppo") else CORE
    model = algo(zoo["policy"], env, seed=seed, device="cpu", **kwargs)
    return LaneRun(env_id, env, model, zoo, kwargs, dropped)


def run_one(
    lane: str,
    variant: str,
    method: str,
    seed: int,
    eval_seeds: list[int],
    out: str,
    budget: int | None = None,
    overrides: dict[str, Any] | None = None,
    label: str | None = None,
    algo: type | None = None,
) -> dict[str, Any]:
    """Train one run and score it; ``overrides`` change CORE's kwargs (``label`` names the variant, ``algo`` is a
    CORE subclass to train instead)."""
    import torch as th

    th.set_num_threads(1)
    warnings.filterwarnings("ignore")
    from stable_baselines3.common.vec_env import VecNormalize

    from sb3_core import matched_evaluate

    env_id, env, model, zoo, kwargs, dropped = build_run(lane, variant, method, seed, overrides, algo=algo)
    label = label or method
    budget = int(budget or zoo["n_timesteps"])
    start = time.perf_counter()
    model.learn(budget)
    seconds = time.perf_counter() - start
    normalizer = None
    if isinstance(env, VecNormalize):
        env.training = False
        normalizer = env.normalize_obs
    (episodes,) = matched_evaluate(model, env_id, eval_seeds, deterministic=True, obs_normalizer=normalizer)
    working_returns = None
    if getattr(model, "_working", None) is not None:
        # Diagnostic: the gated run deploys its incumbent; the working actor (its last, unjudged update) beside it
        deployed = model.actor_state()
        model.load_actor_state(model._working)
        (working,) = matched_evaluate(model, env_id, eval_seeds, deterministic=True, obs_normalizer=normalizer)
        model.load_actor_state(deployed)
        working_returns = [float(r) for r in working.returns]
    record = {
        "lane": lane,
        "variant": variant,
        "env_id": env_id,
        "method": label,
        "base_method": method,
        "overrides": {k: repr(v) for k, v in (overrides or {}).items()},
        "algo": type(model).__name__,
        "seed": seed,
        "budget": budget,
        "num_timesteps": int(model.num_timesteps),
        "seconds": seconds,
        "steps_per_second": model.num_timesteps / seconds,
        "eval_seeds": eval_seeds,
        "returns": [float(r) for r in episodes.returns],
        "mean_return": float(np.mean(episodes.returns)),
        "gate": _gate_summary(model),
        "working_actor_returns": working_returns,
        "not_applied": dropped,
        "settings": {k: repr(v) for k, v in kwargs.items()},
        "versions": _versions(),
    }
    path = run_path(out, lane, variant, label, seed)
    tmp = f"{path}.tmp"
    with open(tmp, "w") as fh:
        json.dump(record, fh, indent=1)
    os.replace(tmp, path)
    return record


def _gate_summary(model: Any) -> dict[str, Any] | None:
    """CORE's gate counts and its own env steps (None for other methods or without a gate)."""
    if not getattr(model, "gate", False):
        return None
    return {
        "mode": model.gate_mode,
        "counts": dict(model.gate_counts),
        "promotion_rate": model.promotion_rate,
        "gate_env_steps": int(model.total_gate_env_steps),
        "gate_share": model.total_gate_env_steps / max(1, model.num_timesteps),
    }


def _versions() -> dict[str, str]:
    import sb3_contrib
    import stable_baselines3
    import torch

    import sb3_core
    from sb3_core.evidence.sweep import code_commit

    return {
        # The commit the run's code came from (SB3_CORE_COMMIT when run from a copy of the tree without git)
        "sb3_core_commit": code_commit(),
        "sb3_core": sb3_core.__version__,
        "stable_baselines3": stable_baselines3.__version__,
        "sb3_contrib": sb3_contrib.__version__,
        "torch": torch.__version__,
    }


def run_path(out: str, lane: str, variant: str, name: str, seed: int) -> str:
    """Where the run of method or factor ``name`` on ``lane`` / ``variant`` with ``seed`` is stored under ``out``."""
    return os.path.join(out, "runs", f"{lane}-{variant}-{name}-seed{seed}.json")


def summary(records: list[dict[str, Any]], methods: list[str], baseline: str | None = None) -> str:
    """One row per lane, variant and method. With ``baseline`` (a method), a last column gives each other method's
    CVaR_40 minus the baseline's on the seeds both ran, with its paired bootstrap 95% interval: with 20 seeds the
    tail is 8 scores, and the interval says whether a gap in CVaR_40 is one a rerun would keep."""
    from sb3_core.common.risk import cvar
    from sb3_core.evidence.stats import delta_cvar_interval

    columns = ["lane", "variant", "method", "seeds", "mean", "worst seed", "CVaR_40", "steps/s"]
    columns += ["vs RecurrentPPO (mean)", "gate"] + ([f"CVaR_40 - {baseline}'s [95% CI]"] if baseline else [])
    lines = ["| " + " | ".join(columns) + " |", "|---" * len(columns) + "|"]
    groups: dict[tuple[str, str], dict[str, list[dict[str, Any]]]] = {}
    for r in records:
        groups.setdefault((r["lane"], r["variant"]), {}).setdefault(r["method"], []).append(r)
    for (lane, variant), by_method in sorted(groups.items()):
        reference = by_method.get("recurrent_ppo")
        ref_mean = float(np.mean([r["mean_return"] for r in reference])) if reference else None
        base = {r["seed"]: r["mean_return"] for r in by_method.get(baseline, [])} if baseline else {}
        for method in methods:
            runs = sorted(by_method.get(method, []), key=lambda r: r["seed"])
            if not runs:
                continue
            means = np.array([r["mean_return"] for r in runs])
            speed = float(np.mean([r["steps_per_second"] for r in runs]))
            # Returns can be negative (pendulum): the ratio is "how far from RecurrentPPO", signed
            # Blank where the folder holds no RecurrentPPO run to compare with
            rel = f"{(means.mean() - ref_mean) / abs(ref_mean):+.1%}" if ref_mean else ""
            gates = [r["gate"] for r in runs if r.get("gate")]
            gate = (
                f"promotes {np.mean([g['promotion_rate'] for g in gates]):.0%} of "
                f"{np.mean([sum(g['counts'].values()) for g in gates]):.0f} decisions, "
                f"{np.mean([g['gate_share'] for g in gates]):.1%} of steps"
                if gates
                else ""
            )
            row = (
                f"| {lane} | {variant} | {method} | {len(runs)} | {means.mean():.1f} | {means.min():.1f} | "
                f"{cvar(means, 0.4):.1f} | {speed:.0f} | {rel} | {gate} |"
            )
            if baseline:
                shared = [r for r in runs if r["seed"] in base]
                cell = ""
                if method != baseline and shared:
                    ours, theirs = [r["mean_return"] for r in shared], [base[r["seed"]] for r in shared]
                    low, high = delta_cvar_interval(ours, theirs)
                    cell = f"{cvar(ours, 0.4) - cvar(theirs, 0.4):+.1f} [{low:+.1f}, {high:+.1f}] ({len(shared)} seeds)"
                row += f" {cell} |"
            lines.append(row)
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--lanes", nargs="+", default=list(LANES), choices=list(LANES))
    parser.add_argument("--variants", nargs="+", default=list(VARIANTS), choices=list(VARIANTS))
    parser.add_argument("--methods", nargs="+", default=list(METHODS), choices=list(METHODS))
    parser.add_argument("--seeds", nargs="+", type=int, default=[1, 2, 3, 4, 5])
    parser.add_argument("--eval-seeds", type=int, default=20)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--out", default="benchmarks/results/learner_parity")
    parser.add_argument("--budget", type=int, default=None, help="env steps per run (default: the zoo's)")
    parser.add_argument("--rerun", nargs="*", default=[], choices=list(METHODS), help="methods to train again")
    parser.add_argument("--baseline", default=None, choices=list(METHODS), help="add each method's CVaR_40 gap to it")
    parser.add_argument("--write", default=None, help="the summary's file (default: --out/summary-LANES-VARIANTS.md)")
    args = parser.parse_args()
    os.makedirs(os.path.join(args.out, "runs"), exist_ok=True)
    eval_seeds = list(range(10_000, 10_000 + args.eval_seeds))
    jobs, records = [], []
    for lane in args.lanes:
        for variant in args.variants:
            for method in args.methods:
                for seed in args.seeds:
                    path = run_path(args.out, lane, variant, method, seed)
                    record = None if method in args.rerun else cached_run(path, lane, variant, method)
                    if record is not None:
                        records.append(record)
                    else:
                        jobs.append((lane, variant, method, seed))
    print(f"{len(records)} runs found, {len(jobs)} to run", flush=True)
    with ProcessPoolExecutor(max_workers=args.workers) as pool:
        futures = {pool.submit(run_one, *job, eval_seeds, args.out, args.budget): job for job in jobs}
        for future in as_completed(futures):
            record = future.result()
            records.append(record)
            print(
                f"{record['lane']} {record['variant']} {record['method']} seed {record['seed']}: "
                f"{record['mean_return']:.1f} ({record['steps_per_second']:.0f} steps/s)",
                flush=True,
            )
    wanted = [r for r in records if r["lane"] in args.lanes and r["variant"] in args.variants]
    table = summary(wanted, args.methods, args.baseline)
    not_applied = sorted({k for r in wanted if r["method"].startswith("core") for k in r["not_applied"]})
    text = (
        f"RL-Zoo ppo_lstm settings of the installed rl_zoo3, the zoo's budget, seeds {args.seeds}, "
        f"{args.eval_seeds} held-out matched seeds (deterministic)\n\n{table}\n\n"
        f"zoo settings CORE does not take: {not_applied or 'none'}\n"
    )
    print(text)
    name = f"summary-{'-'.join(args.lanes)}-{'-'.join(args.variants)}.md"
    with open(args.write or os.path.join(args.out, name), "w") as fh:
        fh.write(text)


if __name__ == "__main__":
    main()
