"""``python -m sb3_core.evidence evaluate RESULTS --eval-seeds N --out OUT``: a sweep's kept policies scored again.

A sweep keeps each finished run's final policy (``models/<run>.zip``, with its VecNormalize statistics). This
command scores those policies on the first ``N`` held-out matched seeds of every preset of the sweep, without
training again, and writes a results folder that ``report`` and ``benchmarks/sweep_summary.py`` read like the
sweep's own:

* ``OUT/spec.yaml``: the sweep's spec with ``eval_seeds: N``;
* ``OUT/runs/<run>.json``: the run's record with the new ``eval``, ``mean_return`` and ``success_rate``, and
  ``evaluated_from`` (the source folder and its number of held-out seeds); the gate log beside it, copied.

The held-out seeds are a prefix-stable sequence, so the first seeds of the new evaluation are the sweep's own,
and a deterministic policy scores them alike. Runs without a kept model (finished before models were kept, on a
Ray node of their own, or in a clone: ``models/`` is not committed) are listed and left out. The same command
resumes: finished runs are skipped.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import json
import os
import shutil
import sys
from collections.abc import Callable, Iterator, Sequence
from typing import TYPE_CHECKING, Any

import yaml

from sb3_core.common.files import atomic_write_text
from sb3_core.evidence.sweep import (
    RunSpec,
    SpecError,
    SweepSpec,
    _check_same_config,
    _check_same_spec,
    _json_safe,
    evaluate_final_policy,
    kept_model_paths,
    read_result,
    resolve_run,
    result_path,
)

if TYPE_CHECKING:
    from zoo_plugin import ResolvedEntry


def sweep_spec(results_dir: str) -> SweepSpec:
    """The spec of the sweep whose results are in ``results_dir`` (its ``spec.yaml``).

    :raises SpecError: the folder holds no sweep
    """
    spec_path = os.path.join(results_dir, "spec.yaml")
    if not os.path.isfile(spec_path):
        raise SpecError(f"{results_dir} holds no sweep (no spec.yaml)")
    with open(spec_path, encoding="utf-8") as fh:
        return SweepSpec.from_record(yaml.safe_load(fh) or {}, source=spec_path)


def kept_policy_path(results_dir: str, record: dict[str, Any]) -> str | None:
    """The path of a finished run's kept policy, or None where the record names none or the file is not in this
    folder."""
    if record.get("model") is None:
        return None
    path = os.path.join(results_dir, record["model"])
    return path if os.path.isfile(path) else None


def kept_runs(results_dir: str, spec: SweepSpec, stream: Any) -> list[tuple[RunSpec, dict[str, Any], str]]:
    """The finished runs of ``spec`` in ``results_dir`` whose kept policy is there: each run, its record and the
    policy's path. The finished runs without one are listed on ``stream``."""
    kept, without_model = [], []
    for run in spec.runs():
        record = read_result(result_path(results_dir, run.run_id))
        if record is None or record.get("status") != "ok":
            continue
        model_path = kept_policy_path(results_dir, record)
        if model_path is None:
            without_model.append(run.run_id)
        else:
            kept.append((run, record, model_path))
    if without_model:
        print(f"{len(without_model)} finished runs have no kept model and are left out: {without_model}", file=stream)
    return kept


@contextlib.contextmanager
def kept_policy(
    results_dir: str, run: RunSpec, model_path: str, resolved: ResolvedEntry
) -> Iterator[tuple[Any, Callable[[Any], Any] | None]]:
    """A run's kept policy loaded on the CPU, with its VecNormalize statistics (frozen) as an observation
    normaliser, or None where the run kept none.

    Inside, torch runs on one thread, as every sweep run does: another thread count rounds the forward passes
    differently, and a long MetaWorld episode can then end elsewhere (measured: one of ten starts of a reach-v3
    policy, 3669 against the record's 3719). The thread count and the statistics' env are restored and closed
    on exit.
    """
    import torch as th
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import VecNormalize

    threads = th.get_num_threads()
    th.set_num_threads(1)
    stats_env = None
    try:
        algo_class: Any = resolved.algo_class  # an SB3 algorithm class: CORE, PPO-CVaR, TRPO-U, PPO, RecurrentPPO
        model = algo_class.load(model_path, device="cpu")
        _, stats = kept_model_paths(results_dir, run.run_id)
        if not os.path.isfile(stats):
            yield model, None
            return
        stats_env = VecNormalize.load(stats, make_vec_env(run.task, n_envs=1, env_kwargs=dict(resolved.env.env_kwargs)))
        stats_env.training = False
        yield model, stats_env.normalize_obs
    finally:
        if stats_env is not None:
            stats_env.close()
        th.set_num_threads(threads)


def evaluate_results(results_dir: str, out_dir: str, eval_seeds: int, stream: Any = None) -> list[str]:
    """Score the kept policies of the sweep in ``results_dir`` on ``eval_seeds`` held-out seeds into ``out_dir``.

    :return: the run ids scored (those already in ``out_dir`` are skipped)
    :raises SpecError: ``results_dir`` holds no sweep, ``eval_seeds`` < 1, ``out_dir`` is ``results_dir`` or holds
        another evaluation, or a run's hyperparameter entry has changed since it was trained
    """
    import sb3_core.envs  # noqa: F401  (registers the tasks)

    stream = sys.stdout if stream is None else stream
    if not isinstance(eval_seeds, int) or eval_seeds < 1:
        raise SpecError(f"--eval-seeds must be an integer >= 1, got {eval_seeds!r}")
    if os.path.abspath(out_dir) == os.path.abspath(results_dir):
        raise SpecError(f"--out must be another folder than the sweep's ({results_dir}): its records stay as they are")
    spec = dataclasses.replace(sweep_spec(results_dir), eval_seeds=eval_seeds)
    out_spec = os.path.join(out_dir, "spec.yaml")
    _check_same_spec(spec, out_spec)
    atomic_write_text(out_spec, yaml.safe_dump(spec.to_record(), sort_keys=False))

    scored = []
    for run, record, model_path in kept_runs(results_dir, spec, stream):
        if read_result(result_path(out_dir, run.run_id)) is not None:
            continue
        # The entry gives the evaluation's env settings: it must still be the one the policy was trained with
        resolved = resolve_run(run)
        _check_same_config(run, record, results_dir, resolved)
        with kept_policy(results_dir, run, model_path, resolved) as (model, normalizer):
            evaluation = evaluate_final_policy(model, run, resolved.env.env_kwargs, normalizer)
        if record.get("gate_log"):
            source_log = os.path.join(results_dir, record["gate_log"])
            if os.path.isfile(source_log):
                os.makedirs(os.path.join(out_dir, "runs"), exist_ok=True)
                shutil.copyfile(source_log, os.path.join(out_dir, record["gate_log"]))
        rescored = {
            **record,
            **evaluation,
            "model": os.path.relpath(model_path, out_dir),
            "evaluated_from": {"results": results_dir, "eval_seeds": len(record["eval"]["seeds"])},
        }
        atomic_write_text(result_path(out_dir, run.run_id), json.dumps(_json_safe(rescored), indent=1))
        scored.append(run.run_id)
        print(f"{run.run_id}: mean return {evaluation['mean_return']:.1f} on {eval_seeds} seeds", file=stream)
    return scored


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m sb3_core.evidence evaluate",
        description="Score a sweep's kept final policies on more held-out matched seeds, without training again.",
    )
    parser.add_argument("results", help="the sweep's results folder")
    parser.add_argument("--eval-seeds", type=int, required=True, help="held-out matched seeds per preset")
    parser.add_argument("--out", required=True, help="the new results folder")
    args = parser.parse_args(argv)
    try:
        evaluate_results(args.results, args.out, args.eval_seeds)
    except SpecError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    return 0
