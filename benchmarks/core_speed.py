"""Training throughput of CORE against sb3-contrib's RecurrentPPO and SB3's PPO, where the time goes, and memory.

Shifted MetaWorld reach-v3 by default, 4 environments, 512 steps per environment per rollout, 10 epochs,
minibatches of 256, one torch thread. One run prints, side by side:

* the ceiling: the raw step rate of the same VecEnv under random actions, for one method's budget;
* the throughput of CORE (its paired gate on), CORE without the gate, RecurrentPPO and PPO, and each one's ratio
  to the ceiling. CORE's figure counts the env steps that train (``num_timesteps - total_gate_env_steps``; the
  paired gate has no steps of its own);
* where learn()'s wall time goes: env stepping (``step_wait`` of the base VecEnv), the rollout's forward pass,
  the update (CORE's split into critic + ensemble, ensemble scoring, actor epochs and trust region), CORE's gate
  and the rest. Each timed call counts its own time only: a timed call inside another is taken out of the outer
  one, so nothing counts twice;
* the bytes per stored transition of each method's rollout buffer;
* the goals: CORE / PPO and CORE / RecurrentPPO against the targets of the chosen sizes.

Everything is measured in one process, in interleaved rounds (ceiling, then each method, every round) so that
machine noise hits all of them alike; ratios are taken per round, then their median. ``--sizes small``: recurrent
hidden size 64 for both recurrent methods, PPO its default MLP; ``--sizes paper``: CORE's paper encoder (GRU, 2
layers of 128, heads 2 x 256), RecurrentPPO an LSTM of the same size (it has no GRU), PPO heads 2 x 256.

    python benchmarks/core_speed.py [--sizes small|paper] [--rollouts 2] [--rounds 2] [--seed 0]
        [--env sb3_core/MetaWorld-reach-v3-Shift-v0] [--out benchmarks/results/core_speed.txt]
"""

from __future__ import annotations

import argparse
import copy
import os
import pathlib
import platform
import sys
import time
import warnings
from collections import defaultdict
from dataclasses import dataclass, field
from typing import Any

import numpy as np

N_ENVS, N_STEPS, BATCH_SIZE, N_EPOCHS = 4, 512, 256, 10
METHODS = ("CORE", "CORE no gate", "RecurrentPPO", "PPO")
CEILING = "ceiling"
#: Goals of CORE (gate included) per sizes: the least ratio of its throughput to each baseline's
GOALS = {"small": {"PPO": 0.9, "RecurrentPPO": 5.0}, "paper": {"PPO": 0.7, "RecurrentPPO": 8.0}}
PAPER_HEADS = dict(pi=[256, 256], vf=[256, 256])

#: Rows of the time table: (label, parent). A method's value of a parent row is its own time plus its children's
ROWS = (
    ("env stepping", None),
    ("rollout forward", None),
    ("update", None),
    ("critic + ensemble", "update"),
    ("ensemble scoring", "update"),
    ("actor epochs", "update"),
    ("trust region", "update"),
    ("update other", "update"),
    ("gate", None),
    ("other", None),
)
#: CORE's methods, timed on the instance, and the row each one's time goes to. ``train`` holds all the update
#: timers (and ``_judge_pairs``): its own time is the rest of the update (risk advantages, state copies, logging)
CORE_TIMERS = {
    "_act": "rollout forward",
    "train": "update other",
    "_fit_critic": "critic + ensemble",
    "_score_uncertainty": "ensemble scoring",
    "_clipped_surrogate_update": "actor epochs",
    "_enforce_trust_region": "trust region",
    "_distribution_params": "trust region",
    "_judge_pairs": "gate",
    "_on_env_step": "gate",
    "_on_rollout_start": "gate",
}


class SelfTimer:
    """Wall time of wrapped calls, each call's own time only: the time of a timed call made inside another
    timed call is counted once, under the inner call's row, and taken out of the outer call's."""

    def __init__(self) -> None:
        self.seconds: dict[str, float] = defaultdict(float)
        self._inner: list[float] = []  # per active timed call: the time of the timed calls inside it so far
        self._wrapped: list[tuple[Any, str]] = []

    def wrap(self, owner: Any, name: str, row: str) -> None:
        """Time ``owner.name`` (a bound method) under ``row``, with an instance attribute shadowing it."""
        if name in vars(owner):
            raise RuntimeError(f"{type(owner).__name__}.{name} is already an instance attribute")
        original = getattr(owner, name)

        def timed(*args: Any, **kwargs: Any) -> Any:
            self._inner.append(0.0)
            start = time.perf_counter()
            try:
                return original(*args, **kwargs)
            finally:
                elapsed = time.perf_counter() - start
                self.seconds[row] += elapsed - self._inner.pop()
                if self._inner:
                    self._inner[-1] += elapsed

        setattr(owner, name, timed)
        self._wrapped.append((owner, name))

    def unwrap(self) -> None:
        """Remove every wrapper: the class's methods show through again."""
        for owner, name in reversed(self._wrapped):
            delattr(owner, name)
        self._wrapped.clear()


@dataclass
class Spec:
    """How to build one method's model."""

    algo: str  # "CORE", "RecurrentPPO" or "PPO"
    policy: str
    policy_kwargs: dict[str, Any]
    kwargs: dict[str, Any] = field(default_factory=dict)

    def describe(self) -> str:
        kwargs = {**self.kwargs, **({"policy_kwargs": self.policy_kwargs} if self.policy_kwargs else {})}
        return f'{self.algo}("{self.policy}"{", " if kwargs else ""}{_call_args(kwargs)})'


@dataclass
class Run:
    """One method's learn() in one round."""

    wall: float
    rate: float  # env steps that train per second of learn()
    env_steps: int  # every env step of learn() (training and gate)
    seconds: dict[str, float]  # per leaf row of the time table
    buffer_bytes: dict[str, int]  # per numpy array of the rollout buffer
    transitions: int  # buffer_size * n_envs
    n_params: int
    note: str = ""
    shape: tuple[str, ...] = ()  # what the sizes do not say (CORE: its encoders, chunk length and ensemble)


def method_specs(sizes: str) -> dict[str, Spec]:
    """The four methods at the chosen sizes (RecurrentEnsemblePolicy takes sb3-contrib's ``lstm_*`` names as
    aliases of its ``rnn_*`` ones)."""
    if sizes == "small":
        core = Spec("CORE", "MlpLstmPolicy", dict(lstm_hidden_size=64))
        rppo = Spec("RecurrentPPO", "MlpLstmPolicy", dict(lstm_hidden_size=64))
        ppo = Spec("PPO", "MlpPolicy", {})
    else:
        core = Spec("CORE", "MlpGruPolicy", dict(rnn_hidden_size=128, n_rnn_layers=2, net_arch=PAPER_HEADS))
        rppo = Spec("RecurrentPPO", "MlpLstmPolicy", dict(lstm_hidden_size=128, n_lstm_layers=2, net_arch=PAPER_HEADS))
        ppo = Spec("PPO", "MlpPolicy", dict(net_arch=PAPER_HEADS))
    no_gate = Spec("CORE", core.policy, core.policy_kwargs, dict(gate=False))
    return {"CORE": core, "CORE no gate": no_gate, "RecurrentPPO": rppo, "PPO": ppo}


def build_model(spec: Spec, env: Any, seed: int) -> Any:
    from sb3_contrib import RecurrentPPO
    from stable_baselines3 import PPO

    from sb3_core import CORE

    algo = {"CORE": CORE, "RecurrentPPO": RecurrentPPO, "PPO": PPO}[spec.algo]
    return algo(
        spec.policy,
        env,
        n_steps=N_STEPS,
        batch_size=BATCH_SIZE,
        n_epochs=N_EPOCHS,
        seed=seed,
        verbose=0,
        policy_kwargs=copy.deepcopy(spec.policy_kwargs),
        **spec.kwargs,
    )


def buffer_arrays(buffer: Any) -> dict[str, int]:
    """Bytes of each numpy array the buffer holds as an attribute or in a dict attribute (Dict observations);
    a view is counted once, under the array that owns its memory."""
    seen: set[int] = set()
    sizes: dict[str, int] = {}
    attributes = sorted(vars(buffer).items(), key=lambda item: isinstance(item[1], dict))  # owners first
    for name, value in attributes:
        entries = value.items() if isinstance(value, dict) else [(None, value)]
        for key, array in entries:
            if not isinstance(array, np.ndarray):
                continue
            owner = array
            while isinstance(owner.base, np.ndarray):
                owner = owner.base
            if id(owner) in seen:
                continue
            seen.add(id(owner))
            sizes[name if key is None else f"{name}[{key}]"] = owner.nbytes
    return sizes


def measure_ceiling(env_id: str, seed: int, budget: int) -> float:
    """Env steps per second of the VecEnv alone, random actions drawn before the clock starts."""
    from stable_baselines3.common.env_util import make_vec_env

    env = make_vec_env(env_id, n_envs=N_ENVS, seed=seed)
    try:
        env.action_space.seed(seed)
        actions = np.stack(
            [np.stack([env.action_space.sample() for _ in range(env.num_envs)]) for _ in range(budget // N_ENVS)]
        )
        env.reset()
        start = time.perf_counter()
        for batch in actions:
            env.step(batch)
        return len(actions) * env.num_envs / (time.perf_counter() - start)
    finally:
        env.close()


def measure_method(spec: Spec, env_id: str, seed: int, budget: int) -> Run:
    """learn(budget) on a fresh env, with the timers of the time table; timers removed and env closed after."""
    from stable_baselines3.common.env_util import make_vec_env

    from sb3_core.common.vec_env_guard import base_vec_env

    env = make_vec_env(env_id, n_envs=N_ENVS, seed=seed)
    try:
        model = build_model(spec, env, seed)
        timer = SelfTimer()
        timer.wrap(base_vec_env(env), "step_wait", "env stepping")
        if spec.algo == "CORE":
            for name, row in CORE_TIMERS.items():
                timer.wrap(model, name, row)
        else:
            # Only the rollout calls forward (train() calls evaluate_actions, the bootstraps predict_values)
            timer.wrap(model.policy, "forward", "rollout forward")
            timer.wrap(model, "train", "update")
        try:
            start = time.perf_counter()
            model.learn(budget)
            wall = time.perf_counter() - start
        finally:
            timer.unwrap()
        seconds = dict(timer.seconds)
        seconds["other"] = wall - sum(seconds.values())
        train_steps = model.num_timesteps - getattr(model, "total_gate_env_steps", 0)
        note = ""
        if spec.algo == "CORE" and model.gate:
            decisions = ", ".join(f"{k} {v}" for k, v in model.gate_counts.items())
            note = f"gate: {model.total_gate_env_steps} own steps; {decisions}"
        shape: tuple[str, ...] = ()
        if spec.algo == "CORE":
            policy = model.policy
            shape = (
                f"{policy.rnn_type} encoders {policy.n_rnn_layers} x {policy.rnn_hidden_size}",
                f"chunk_len {model.chunk_len}",
                f"{policy.n_ensemble} Q heads {policy.ensemble_net_arch}",
            )
        buffer = model.rollout_buffer
        return Run(
            wall=wall,
            rate=train_steps / wall,
            env_steps=int(model.num_timesteps),
            seconds=seconds,
            buffer_bytes=buffer_arrays(buffer),
            transitions=buffer.buffer_size * buffer.n_envs,
            n_params=sum(p.numel() for p in model.policy.parameters()),
            note=note,
            shape=shape,
        )
    finally:
        env.close()


def row_seconds(runs: list[Run], row: str) -> float:
    """A row's time summed over rounds: its own time plus its children's."""
    rows = {row} | {child for child, parent in ROWS if parent == row}
    return sum(run.seconds.get(r, 0.0) for run in runs for r in rows)


def has_row(runs: list[Run], row: str) -> bool:
    rows = {row} | {child for child, parent in ROWS if parent == row}
    return any(r in run.seconds for run in runs for r in rows) or row == "other"


def load_average_line() -> str:
    """The machine's load when a report ends: other processes slow every method of one run alike, so a report's
    ratios hold under load, its absolute times do not."""
    return f"load average at the end (1, 5, 15 min): {', '.join(f'{x:.2f}' for x in os.getloadavg())}"


def emit_report(lines: list[str], out: str | os.PathLike[str] | None) -> None:
    """Print a benchmark's report, and write it to ``out`` too (its folder created) when given."""
    text = "\n".join(lines)
    print(text)
    if out is not None:
        path = pathlib.Path(out)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text + "\n")


def median_ratio(a: list[float], b: list[float]) -> float:
    return float(np.median(np.array(a) / np.array(b)))


def report(
    args: argparse.Namespace, specs: dict[str, Spec], ceiling: list[float], runs: dict[str, list[Run]], budget: int
) -> list[str]:
    import sb3_contrib
    import stable_baselines3
    import torch as th

    import sb3_core

    lines = [
        "core_speed: CORE against RecurrentPPO and PPO: throughput, where the time goes, memory",
        f"{args.env}: {N_ENVS} envs x {N_STEPS} steps per rollout, {N_EPOCHS} epochs, batch {BATCH_SIZE}, "
        f"{th.get_num_threads()} torch thread{'s' if th.get_num_threads() > 1 else ''}",
        f"python {platform.python_version()}, torch {th.__version__}, "
        f"stable-baselines3 {stable_baselines3.__version__}, sb3-contrib {sb3_contrib.__version__}, "
        f"sb3_core {sb3_core.__version__}",
        f"sizes {args.sizes}; budget {budget} env steps ({args.rollouts} rollout{'s' if args.rollouts > 1 else ''} "
        f"of {N_ENVS} x {N_STEPS}) per method and round; "
        f"{args.rounds} round{'s' if args.rounds > 1 else ''}; seed {args.seed}",
        "models:",
    ]
    for name, spec in specs.items():
        run = runs[name][0]
        parts = [spec.describe(), f"{run.n_params:,} parameters", *run.shape]
        lines += _wrap("; ".join(parts), f"  {name:<13}", " " * 16)
    if args.sizes == "paper":
        lines.append("  (RecurrentPPO has no GRU: at paper sizes it runs an LSTM of the same size, 2 layers of 128)")

    rates = {name: [run.rate for run in method_runs] for name, method_runs in runs.items()}
    lines += [
        "",
        "Throughput: env steps per second of learn() that train (CORE: gate steps excluded); median over rounds,",
        "each round in brackets; '/ ceiling' is the median of the per-round ratios",
        f"  {'':<24} {'steps/s':>8} {'/ ceiling':>9}  rounds",
        f"  {'ceiling (random actions)':<24} {np.median(ceiling):8.0f} {1.0:9.2f}  [{_join(ceiling)}]",
    ]
    for name, values in rates.items():
        lines.append(
            f"  {name:<24} {np.median(values):8.0f} {median_ratio(values, ceiling):9.2f}  [{_join(values)}]"
            f"  {runs[name][-1].note}".rstrip()
        )

    width = max(len(name) for name in METHODS) + 1
    lines += [
        "",
        "Where the time goes: share of learn() wall time, all rounds summed ('-': not timed for that method)",
        f"  {'':<21}" + "".join(f"{name:>{width}}" for name in runs),
    ]
    for row, parent in ROWS:
        cells = []
        for method_runs in runs.values():
            wall = sum(run.wall for run in method_runs)
            share = f"{100 * row_seconds(method_runs, row) / wall:.1f}%" if has_row(method_runs, row) else "-"
            cells.append(f"{share:>{width}}")
        label = f"  {row}" if parent else row
        lines.append(f"  {label:<21}" + "".join(cells))
    totals = []
    for method_runs in runs.values():
        wall = sum(run.wall for run in method_runs)
        top = sum(row_seconds(method_runs, row) for row, parent in ROWS if parent is None)
        totals.append(f"{100 * top / wall:.1f}%")
    lines.append(f"  {'total':<21}" + "".join(f"{t:>{width}}" for t in totals))
    lines.append(
        f"  {'learn() s (median)':<21}"
        + "".join(f"{np.median([run.wall for run in method_runs]):>{width}.2f}" for method_runs in runs.values())
    )
    # The env's own rate inside learn() (ceiling: the same env alone); the gap is what sharing the process costs
    lines.append(
        f"  {'env steps/s stepping':<21}"
        + "".join(
            f"{sum(r.env_steps for r in method_runs) / row_seconds(method_runs, 'env stepping'):>{width}.0f}"
            for method_runs in runs.values()
        )
    )

    lines += ["", "Memory: rollout buffer bytes per stored transition (its numpy arrays, views counted once)"]
    for name, method_runs in runs.items():
        run = method_runs[-1]
        total = sum(run.buffer_bytes.values())
        arrays = sorted(run.buffer_bytes.items(), key=lambda item: -item[1])
        detail = [f"{k} {v / run.transitions:.0f}" for k, v in arrays if v / run.transitions >= 0.5]
        lines.append(
            f"  {name:<13} {total / run.transitions:7.0f} B  ({total / 2**20:.2f} MiB for {run.transitions} "
            "transitions)"
        )
        lines += _wrap(", ".join(detail), "    ", "    ")

    lines += ["", f"Goals ({args.sizes} sizes; CORE with its gate; medians of per-round ratios)"]
    for baseline, goal in GOALS[args.sizes].items():
        ratio = median_ratio(rates["CORE"], rates[baseline])
        verdict = "MET" if ratio >= goal else "NOT MET"
        lines.append(f"  CORE / {baseline:<12} = {ratio:5.2f}  (goal >= {goal:g})  {verdict}")
    lines.append(
        f"  (CORE no gate / PPO = {median_ratio(rates['CORE no gate'], rates['PPO']):.2f}, "
        f"/ RecurrentPPO = {median_ratio(rates['CORE no gate'], rates['RecurrentPPO']):.2f})"
    )
    return lines


def _wrap(text: str, first: str, indent: str, width: int = 120) -> list[str]:
    """``text`` after ``first`` in lines of at most ``width`` characters (where it can), continued after
    ``indent``, broken only after a comma or a semicolon outside square brackets."""
    pieces, depth, current = [], 0, ""
    for word in text.split(" "):
        current = f"{current} {word}" if current else word
        depth += word.count("[") - word.count("]")
        if depth == 0 and word.endswith((",", ";")):
            pieces.append(current)
            current = ""
    pieces += [current] if current else []
    lines = [first]
    for piece in pieces:
        if lines[-1].strip() and len(lines[-1]) + 1 + len(piece) > width:
            lines.append(indent)
        lines[-1] += (" " if lines[-1].strip() else "") + piece
    return lines


def _call_args(kwargs: dict[str, Any]) -> str:
    """Keyword arguments as Python writes them in a call, dicts as ``dict(...)``."""

    def value(v: Any) -> str:
        return f"dict({_call_args(v)})" if isinstance(v, dict) else repr(v)

    return ", ".join(f"{k}={value(v)}" for k, v in kwargs.items())


def _join(values: list[float]) -> str:
    return ", ".join(f"{v:.0f}" for v in values)


def _progress(round_: int, rounds: int, name: str, rate: float) -> None:
    print(f"round {round_ + 1}/{rounds}: {name} {rate:.0f} steps/s", file=sys.stderr, flush=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--env", default="sb3_core/MetaWorld-reach-v3-Shift-v0")
    parser.add_argument("--sizes", choices=sorted(GOALS), default="small")
    parser.add_argument("--rollouts", type=int, default=2, help="rollouts of 4 x 512 steps per method and round")
    parser.add_argument("--rounds", type=int, default=2)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=pathlib.Path, default=None, help="also write the printout to this file")
    args = parser.parse_args()
    warnings.filterwarnings("ignore")

    import torch as th

    import sb3_core.envs  # noqa: F401  (registers the env ids)

    th.set_num_threads(1)
    budget = args.rollouts * N_ENVS * N_STEPS
    specs = method_specs(args.sizes)
    ceiling: list[float] = []
    runs: dict[str, list[Run]] = {name: [] for name in specs}
    for round_ in range(args.rounds):
        # Interleaved: the ceiling, then each method, in every round
        ceiling.append(measure_ceiling(args.env, args.seed, budget))
        _progress(round_, args.rounds, CEILING, ceiling[-1])
        for name, spec in specs.items():
            runs[name].append(measure_method(spec, args.env, args.seed, budget))
            _progress(round_, args.rounds, name, runs[name][-1].rate)

    emit_report(report(args, specs, ceiling, runs, budget), args.out)


if __name__ == "__main__":
    main()
