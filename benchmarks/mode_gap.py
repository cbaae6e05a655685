"""The mode against the sampled policy: a sweep's kept final policies on the same held-out starts, once acting with
their mode (the sweep's deterministic evaluation) and once sampling their actions (common random numbers per
start, so every policy meets the same noise).

The sweep scores deployed policies deterministically. A gate that judges stochastic episodes (CORE's paired gate:
its pairs are training episodes) does not see a mode that fails where the sampled policy succeeds; the separate
gate judges the mode. This prints, per run, both means on the same starts and their gap, side by side:

    python benchmarks/mode_gap.py benchmarks/results/metaworld_300k --eval-seeds 10 --out mode_gap.md

Runs without a kept model (``models/`` is not committed, so a clone has none) are listed and left out.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch as th

from sb3_core import matched_evaluate
from sb3_core.evidence.evaluate import kept_policy, kept_runs, sweep_spec
from sb3_core.evidence.sweep import _check_same_config, resolve_run, task_name


@dataclass(frozen=True)
class ModeGap:
    """One run's held-out returns on the same starts, acting with the mode and sampling."""

    run_id: str
    task: str
    method: str
    seed: int
    preset: str
    mode_returns: np.ndarray
    sampled_returns: np.ndarray
    #: the Gaussian policy's state-independent action std averaged over the action dims; nan for gSDE or another
    #: distribution
    action_std: float = float("nan")

    @property
    def gap(self) -> float:
        """mean(sampled) - mean(mode): positive where the mode does worse than the policy it summarises."""
        return float(np.mean(self.sampled_returns) - np.mean(self.mode_returns))


def action_std(policy: Any) -> float:
    """exp(log_std) averaged over the action dims, for a diagonal Gaussian whose std does not depend on the state
    (SB3's default); nan otherwise (gSDE's std depends on the state, a categorical policy has none)."""
    log_std = getattr(policy, "log_std", None)
    if not isinstance(log_std, th.Tensor) or getattr(policy, "use_sde", False):
        return float("nan")
    return float(log_std.detach().exp().mean())


def mode_gaps(
    results_dir: str, eval_seeds: int, preset: str | None = None, noise_seed: int = 0, stream: Any = None
) -> list[ModeGap]:
    """Score every finished run with a kept model on the first ``eval_seeds`` held-out seeds of ``preset`` (by
    default the preset of the run's headline score) with the mode and with sampled actions; the finished runs
    without one are listed on ``stream`` (stderr by default).

    :raises ValueError: ``eval_seeds`` < 1, the folder holds no sweep, or a run's hyperparameter entry has changed
        since it was trained
    """
    import sb3_core.envs  # noqa: F401  (registers the tasks)

    stream = sys.stderr if stream is None else stream
    if eval_seeds < 1:
        raise ValueError(f"--eval-seeds must be >= 1, got {eval_seeds}")
    gaps = []
    for run, record, model_path in kept_runs(results_dir, sweep_spec(results_dir), stream):
        # The entry gives the evaluation's env settings: it must still be the one the policy was trained with
        resolved = resolve_run(run)
        _check_same_config(run, record, results_dir, resolved)
        scored_preset = preset or record["eval"]["primary_preset"]
        env_kwargs = {**resolved.env.env_kwargs, "preset": scored_preset}
        seeds = list(run.eval_seeds)[:eval_seeds]
        with kept_policy(results_dir, run, model_path, resolved) as (model, normalizer):
            (mode,) = matched_evaluate(
                model, run.task, seeds, deterministic=True, obs_normalizer=normalizer, env_kwargs=env_kwargs
            )
            (sampled,) = matched_evaluate(
                model,
                run.task,
                seeds,
                deterministic=False,
                noise_seed=noise_seed,
                obs_normalizer=normalizer,
                env_kwargs=env_kwargs,
            )
            std = action_std(model.policy)
        gaps.append(
            ModeGap(run.run_id, run.task, run.method, run.seed, scored_preset, mode.returns, sampled.returns, std)
        )
    return gaps


def table(gaps: Sequence[ModeGap], eval_seeds: int) -> str:
    """Per run, and per task and method over the seeds: mean return with the mode, sampling, and the gap."""
    presets = ", ".join(sorted({g.preset for g in gaps}))
    lines = [
        f"Held-out starts: the first {eval_seeds}, preset {presets}; mode = deterministic actions, sampled = "
        "stochastic actions with common random numbers. Mean return over the starts:",
        "",
        "| run | mode | sampled | sampled - mode | worst start, mode | worst start, sampled | action std |",
        "|---|---|---|---|---|---|---|",
    ]
    for g in gaps:
        lines.append(
            f"| {g.run_id} | {np.mean(g.mode_returns):.0f} | {np.mean(g.sampled_returns):.0f} | {g.gap:+.0f} | "
            f"{np.min(g.mode_returns):.0f} | {np.min(g.sampled_returns):.0f} | {g.action_std:.2f} |"
        )
    groups: dict[tuple[str, str], list[ModeGap]] = {}
    for g in gaps:
        groups.setdefault((task_name(g.task), g.method), []).append(g)
    lines += [
        "",
        "| task | method | seeds | mode | sampled | sampled - mode | action std |",
        "|---|---|---|---|---|---|---|",
    ]
    for (task, method), group in groups.items():
        mode = float(np.mean([np.mean(g.mode_returns) for g in group]))
        sampled = float(np.mean([np.mean(g.sampled_returns) for g in group]))
        std = float(np.mean([g.action_std for g in group]))
        seeds = ", ".join(str(g.seed) for g in group)
        lines.append(
            f"| {task} | {method} | {seeds} | {mode:.0f} | {sampled:.0f} | {sampled - mode:+.0f} | {std:.2f} |"
        )
    return "\n".join(lines) + "\n"


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("results", help="a sweep's results folder, with kept models")
    parser.add_argument("--eval-seeds", type=int, default=10, help="the first N held-out seeds (default 10)")
    parser.add_argument("--preset", help="the shift preset (default: the sweep's primary one)")
    parser.add_argument("--noise-seed", type=int, default=0, help="seeds the common action-noise streams")
    parser.add_argument("--out", help="also write the tables to this file")
    args = parser.parse_args(argv)
    try:
        gaps = mode_gaps(args.results, args.eval_seeds, args.preset, args.noise_seed)
    except ValueError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    if not gaps:
        print(f"error: no finished run in {args.results} has a kept model", file=sys.stderr)
        return 2
    text = table(gaps, args.eval_seeds)
    print(text, end="")
    if args.out:
        with open(args.out, "w", encoding="utf-8") as fh:
            fh.write(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
