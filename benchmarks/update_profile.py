"""Where one update's time goes, by kind of tensor operation: CORE against RecurrentPPO and PPO, one process.

``core_speed.py`` splits learn()'s wall time by phase; this looks inside the update (``train()``), where CORE
spends the largest share after env stepping. Each method collects one rollout of the ``core_speed`` setup
(shifted MetaWorld reach-v3, 4 envs x 512 steps, 10 epochs, minibatches of 256, one torch thread), then its
``train()`` runs again on that same rollout, ``--repeats`` times per method in interleaved rounds: timed without
the profiler (median wall time), and once under ``torch.profiler``, whose self CPU time per operator is summed by
kind:

* recurrent kernels: the fused LSTM/GRU calls of the sequences and their backward passes;
* matrix products: linear layers and the ensemble's batched heads (``mm``, ``addmm``, ``bmm``, ``baddbmm``);
* activations: tanh / ReLU / sigmoid and their backward passes;
* optimiser: Adam's steps and ``zero_grad``;
* other: every other operator (indexing, copies, losses, norms, the autograd engine's own bookkeeping).

CORE runs without its gate: the paired gate adds nothing to the update's tensor work, and ``train()`` may then run
again on the same rollout. The figures show what the update computes, not only Python around it: the recurrent
kernels and the ensemble's products are work that PPO's MLP does not have.

    python benchmarks/update_profile.py [--sizes small|paper] [--repeats 3] [--seed 0]
        [--env sb3_core/MetaWorld-reach-v3-Shift-v0] [--out benchmarks/results/update_profile.txt]
"""

from __future__ import annotations

import argparse
import pathlib
import platform
import statistics
import sys
import time
import warnings
from collections import defaultdict
from typing import Any

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
from core_speed import N_ENVS, N_STEPS, emit_report, load_average_line, method_specs  # noqa: E402
from core_speed import build_model as build_speed_model  # noqa: E402

METHODS = ("CORE no gate", "RecurrentPPO", "PPO")
#: Operator kinds, each with the name fragments that put an operator in it (first match wins); the rest is "other"
KINDS = (
    ("recurrent kernels", ("rnn", "lstm", "gru")),
    ("matrix products", ("aten::mm", "aten::addmm", "aten::bmm", "aten::baddbmm", "aten::matmul", "aten::linear")),
    ("activations", ("tanh", "relu", "threshold", "sigmoid")),
    ("optimiser", ("optimizer", "adam")),
)
OTHER = "other"


def kind_of(name: str) -> str:
    """The kind of an operator, by its profiler name (``MmBackward0`` counts as a matrix product)."""
    lowered = name.lower()
    for kind, fragments in KINDS:
        if any(fragment in lowered for fragment in fragments):
            return kind
    if "mmbackward" in lowered or "addmmbackward" in lowered or "bmmbackward" in lowered:
        return "matrix products"
    return OTHER


def profile_kinds(train: Any) -> dict[str, float]:
    """Self CPU seconds of one ``train()`` call, summed by operator kind."""
    from torch.profiler import ProfilerActivity, profile

    with profile(activities=[ProfilerActivity.CPU]) as prof:
        train()
    seconds: dict[str, float] = defaultdict(float)
    for event in prof.key_averages():
        seconds[kind_of(event.key)] += event.self_cpu_time_total / 1e6
    return dict(seconds)


def prepared_model(name: str, sizes: str, env_id: str, seed: int) -> Any:
    """A model of ``core_speed``'s setup that has collected one rollout and updated once on it."""
    from stable_baselines3.common.env_util import make_vec_env

    spec = method_specs(sizes)[name]
    env = make_vec_env(env_id, n_envs=N_ENVS, seed=seed)
    model = build_speed_model(spec, env, seed)
    model.learn(N_ENVS * N_STEPS)
    return model


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--sizes", choices=("small", "paper"), default="small")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--env", default="sb3_core/MetaWorld-reach-v3-Shift-v0")
    parser.add_argument("--out", default=None, help="also write the report here")
    args = parser.parse_args()
    if args.repeats < 1:
        parser.error("--repeats must be >= 1")
    warnings.filterwarnings("ignore")
    import stable_baselines3
    import torch as th

    import sb3_core.envs  # noqa: F401  (registers the ids)

    th.set_num_threads(1)
    models = {name: prepared_model(name, args.sizes, args.env, args.seed) for name in METHODS}
    walls: dict[str, list[float]] = {name: [] for name in METHODS}
    for _ in range(args.repeats):
        for name, model in models.items():
            start = time.perf_counter()
            model.train()
            walls[name].append(time.perf_counter() - start)
    kinds = {name: profile_kinds(model.train) for name, model in models.items()}

    lines = [
        "update_profile: one update's time by kind of tensor operation (self CPU time under torch.profiler)",
        f"{args.env}: {N_ENVS} envs x {N_STEPS} steps per rollout, 10 epochs, batch 256, 1 torch thread, "
        f"sizes {args.sizes}, seed {args.seed}",
        f"python {platform.python_version()}, torch {th.__version__}, "
        f"stable-baselines3 {stable_baselines3.__version__}",
        load_average_line(),
        "",
        f"{'':26}" + "".join(f"{name:>24}" for name in METHODS),
        f"{'train() wall s (median)':26}" + "".join(f"{statistics.median(walls[n]):>24.3f}" for n in METHODS),
        f"{'  rounds':26}" + "".join(f"{' '.join(f'{w:.2f}' for w in walls[n]):>24}" for n in METHODS),
        "profiled self CPU s:",
    ]
    for kind in (*(k for k, _ in KINDS), OTHER):
        lines.append(f"{'  ' + kind:26}" + "".join(f"{kinds[n].get(kind, 0.0):>24.3f}" for n in METHODS))
    lines.append(f"{'  total':26}" + "".join(f"{sum(kinds[n].values()):>24.3f}" for n in METHODS))
    core, ppo = "CORE no gate", "PPO"
    floor = kinds[core].get("recurrent kernels", 0.0) + kinds[core].get("matrix products", 0.0)
    lines += [
        "",
        f"CORE / PPO, train() wall time: {statistics.median(walls[core]) / statistics.median(walls[ppo]):.2f}",
        f"CORE's recurrent kernels and matrix products alone / PPO's whole profiled update: "
        f"{floor / sum(kinds[ppo].values()):.2f}",
    ]
    emit_report(lines, args.out)


if __name__ == "__main__":
    main()
