"""Who acts in a gated run's training rollouts? The share of env steps acted by the working actor (the policy the
update moves), by a candidate that is the working actor itself (no update since it was taken), by a frozen
candidate (taken some updates ago, waiting for its pairs to complete) and by theta_k (the incumbent's side of a
live pair).

A step a frozen candidate or theta_k acted is training data from a policy other than the one the update starts
from: the update corrects it with the behaviour log-probabilities (truncated), but the older that policy, the
less the step is worth to the learner. CORE trains on a fast lane at the settings of ``learner_parity.py`` (the
lane's paired gate, with ``--overrides`` on top), one run per seed; the counts cover every rollout step of
``learn()`` (the final decision's gate-only steps are not training data and are not counted). Also printed: the
share of those steps in episodes that a matched reset cut short (the env did not end them), and their mean length.

    python benchmarks/gate_staleness.py --lane CartPoleNoVel --variant nominal --seeds 4
    python benchmarks/gate_staleness.py --lane CartPoleNoVel --seeds 4 --overrides '{"gate_horizon": 100}'

``--task`` counts a run of any env id with an entry in ``hyperparams/core.yml`` (or ``--hyperparams DIR``'s
``core.yml``) instead, at its entry's settings and ``--timesteps`` env steps, built as the evidence sweep builds
its runs:

    python benchmarks/gate_staleness.py --task sb3_core/MetaWorld-faucet-open-v3-Shift-v0 --timesteps 20000 \
        --overrides '{"gate_pairing": "replay"}'
    python benchmarks/gate_staleness.py --task sb3_core/CartPoleNoVel-Shift-v0 --timesteps 300000 \
        --hyperparams hyperparams/tuned --seeds 6
"""

from __future__ import annotations

import argparse
import json
from typing import Any

import numpy as np
from learner_parity import LANES, VARIANTS, build_run

ACTORS = ("working actor", "candidate = working actor", "frozen candidate", "theta_k")


def count_actors(
    lane: str,
    variant: str,
    seed: int,
    overrides: dict[str, Any],
    task: str | None = None,
    timesteps: int = 0,
    hyperparams: str | None = None,
) -> dict[str, Any]:
    """Train one run with its rollout steps counted by who acted; a fast lane's (``lane``, ``variant``) or, with
    ``task``, the zoo entry's of that env id in ``hyperparams`` (None: the repository's) for ``timesteps`` steps."""
    import torch as th

    from sb3_core import CORE
    from sb3_core.common.pairing import CANDIDATE, INCUMBENT, WORKING

    th.set_num_threads(1)
    counts = dict.fromkeys(ACTORS, 0)
    ended: dict[str, list[int]] = {"natural": [], "cut": []}

    class Counted(CORE):
        lengths: np.ndarray | None = None

        def _on_rollout_start(self, env):  # type: ignore[no-untyped-def]
            if self.lengths is None:
                self.lengths = np.zeros(env.num_envs, dtype=np.int64)
            resets = self.matched_resets
            super()._on_rollout_start(env)
            if self.matched_resets > resets and not self._scoring_only:
                # The reset at the rollout's start cut every running episode
                ended["cut"] += [int(n) for n in self.lengths if n > 0]
                self.lengths[:] = 0

        def _on_env_step(self, env, pos, new_obs, rewards, dones, new_states):  # type: ignore[no-untyped-def]
            by_env = np.asarray(dones, dtype=bool).copy()
            new_obs = super()._on_env_step(env, pos, new_obs, rewards, dones, new_states)
            assert self.lengths is not None
            self.lengths += 1
            over = np.asarray(dones, dtype=bool)
            if not self._scoring_only:
                ended["natural"] += [int(n) for n in self.lengths[by_env]]
                ended["cut"] += [int(n) for n in self.lengths[over & ~by_env]]
            self.lengths[over] = 0
            return new_obs

        def _act(self, obs, rnn_states, episode_starts):  # type: ignore[no-untyped-def]
            out = super()._act(obs, rnn_states, episode_starts)
            if self._scoring_only:
                return out
            n_envs = len(episode_starts)
            if not (self._paired and self._acting is not None and self._pairs is not None):
                counts["working actor"] += n_envs
                return out
            roles = self._pairs.acting_roles()
            counts["working actor"] += int((roles == WORKING).sum())
            counts["theta_k"] += int((roles == INCUMBENT).sum())
            side = "candidate = working actor" if self._candidate_is_working else "frozen candidate"
            counts[side] += int((roles == CANDIDATE).sum())
            return out

    if task is None:
        run = build_run(lane, variant, "core", seed, overrides=overrides, algo=Counted)
        model, budget = run.model, int(run.zoo["n_timesteps"])
    else:
        model, budget = _task_model(task, seed, overrides, Counted, hyperparams), timesteps
    model.learn(budget)
    cut, natural = np.array(ended["cut"]), np.array(ended["natural"])
    return {
        "counts": counts,
        "gate_counts": dict(model.gate_counts),
        "cut_share": float(cut.sum() / max(1, cut.sum() + natural.sum())),
        "cut_mean_length": float(cut.mean()) if len(cut) else 0.0,
        "episodes": {"natural": len(natural), "cut": len(cut)},
    }


def _task_model(task: str, seed: int, overrides: dict[str, Any], algo: type, hyperparams: str | None) -> Any:
    """``algo`` on ``task`` at its entry in ``<hyperparams>/core.yml``, built as the evidence sweep builds a run."""
    import sb3_core.envs  # noqa: F401  (registers the tasks)
    from sb3_core.evidence.sweep import RunSpec, make_run_env, resolve_run

    spec = RunSpec(
        task=task,
        method="core",
        seed=seed,
        budget=0,
        presets=(),
        primary_preset="",
        eval_seeds=(),
        suite="",
        hyperparams=hyperparams,
        overrides=overrides,
    )
    resolved = resolve_run(spec)
    return algo(env=make_run_env(spec, resolved), seed=seed, verbose=0, **resolved.kwargs)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--lane", default="CartPoleNoVel", choices=list(LANES))
    parser.add_argument("--variant", default="nominal", choices=list(VARIANTS))
    parser.add_argument("--seeds", nargs="+", type=int, default=[1])
    parser.add_argument("--overrides", default="{}", help="CORE keyword arguments on top of the lane's, as JSON")
    parser.add_argument("--task", help="an env id with an entry in hyperparams/core.yml, instead of a fast lane")
    parser.add_argument("--timesteps", type=int, default=20_000, help="env steps of a --task run")
    parser.add_argument("--hyperparams", help="the folder of the --task run's core.yml (default: hyperparams/)")
    args = parser.parse_args()
    if args.hyperparams and not args.task:
        parser.error("--hyperparams names the folder of a --task run's entry; a lane runs learner_parity's settings")
    overrides = json.loads(args.overrides)
    where = f"{args.task}, {args.timesteps} steps" if args.task else f"{args.lane} {args.variant}"
    if args.task and args.hyperparams:
        where += f" ({args.hyperparams})"
    print(f"{where}, the entry's gate with {overrides or 'no overrides'}: share of training steps")
    print(f"{'seed':>5} " + " ".join(f"{a:>26}" for a in ACTORS) + "   decisions")
    for seed in args.seeds:
        result = count_actors(args.lane, args.variant, seed, overrides, args.task, args.timesteps, args.hyperparams)
        total = sum(result["counts"].values())
        shares = " ".join(f"{result['counts'][a] / total:>26.1%}" for a in ACTORS)
        print(f"{seed:>5} {shares}   {result['gate_counts']} of {total} steps")
        print(
            f"      episodes: {result['episodes']['natural']} ended by the env, {result['episodes']['cut']} cut by a "
            f"matched reset ({result['cut_share']:.1%} of the steps, {result['cut_mean_length']:.0f} steps long "
            "on average)"
        )


if __name__ == "__main__":
    main()
