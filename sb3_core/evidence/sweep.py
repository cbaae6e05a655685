"""Sweeps: suite x methods x seeds x budget, each run trained then evaluated on held-out matched seeds.

A sweep is a declarative spec (a YAML file, see :class:`SweepSpec`). Every run trains one method on one task
for ``budget`` environment steps (CORE's gate steps included: budget parity) with the method's RL-Zoo
hyperparameters from ``hyperparams/<algo>.yml``, then evaluates the final policy on the suite's held-out
matched seeds under each of the suite's shift presets (deterministic actions, the same episodes for every
method). Each run leaves one JSON file (schema 1, :func:`write_result`) written atomically, so a killed sweep
resumed with the same command skips what finished and redoes what did not.

An entry becomes a model exactly as in ``sb3-core-zoo train``: :func:`zoo_plugin.resolve_entry` checks and
evaluates it for both (``"dict(...)"`` strings in the zoo's namespace, ``lin_<x>`` schedules, ``VecNormalize``
arguments with the entry's ``gamma``). The entry's ``env_kwargs`` reach the training envs and the final
evaluation's; there the sweep's ``preset`` replaces an entry's ``preset`` (which sets the training shift).
The warnings of a run are kept in its record (``"warnings"``), sb3_core's whatever the process's filters.

Backends: ``local`` (one fresh process per run, at most ``workers`` at a time, one torch thread each: a run
that crashes, even by a signal, is recorded as failed and the others go on) and ``ray`` (one Ray task per run;
``address`` joins a cluster, none starts Ray on the local cores). The same result files come out of both.
"""

from __future__ import annotations

import contextlib
import dataclasses
import difflib
import json
import multiprocessing
import os
import platform
import shutil
import signal
import sys
import tempfile
import threading
import time
import traceback
import warnings
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import yaml

from sb3_core.common.files import atomic_write_text
from sb3_core.envs.registration import fast_lane_id, metaworld_id
from sb3_core.envs.seeding import METAWORLD_TASKS

if TYPE_CHECKING:
    from stable_baselines3.common.vec_env import VecEnv

    from zoo_plugin import ResolvedEntry

SCHEMA_VERSION = 1
#: The final model in a run's checkpoint folder, moved to ``models/<run_id>.zip`` with its result
FINAL_MODEL = "final_model.zip"
FINAL_VECNORMALIZE = "final_vecnormalize.pkl"
#: First held-out evaluation seed: far from the training seeds (0, 1, ...) and the gate's draws.
EVAL_SEED_BASE = 1_000_000


class SpecError(ValueError):
    """A sweep spec that cannot run: names the file and the field, and says what would be valid."""


# ----------------------------------------------------------------------------------------------------- suites
@dataclass(frozen=True)
class Suite:
    """A set of tasks with its evaluation protocol.

    :param tasks: training env ids (registered sb3_core ids)
    :param presets: shift presets of the final evaluation (the ``preset=`` kwarg of our ids)
    :param primary_preset: the preset of the headline score (the training id's own preset)
    :param eval_seeds: number of held-out matched seeds per preset
    :param budget: default environment steps per run
    :param seeds: default number of training seeds
    """

    tasks: tuple[str, ...]
    presets: tuple[str, ...] = ("nominal", "mild", "moderate", "severe", "co-shift")
    primary_preset: str = "moderate"
    eval_seeds: int = 20
    budget: int = 50_000
    seeds: int = 10


def _metaworld(*tasks: str) -> tuple[str, ...]:
    return tuple(metaworld_id(task, "Shift") for task in tasks)


PENDULUM = fast_lane_id("PendulumNoVel", "Shift")

#: From cheap to paper scale: a smoke tier for CI, fast classic-control lanes, a MetaWorld subset, the 10 tasks.
SUITES: dict[str, Suite] = {
    # CI: seconds per run, two presets
    "smoke": Suite(tasks=(PENDULUM,), presets=("nominal", "moderate"), eval_seeds=4, budget=2048, seeds=2),
    # classic-control partial observation with shift: most of the evidence that fits one machine
    "fast": Suite(tasks=(PENDULUM,), budget=50_000, seeds=10),
    "fast-cartpole": Suite(tasks=(fast_lane_id("CartPoleNoVel", "Shift"),), budget=50_000, seeds=10),
    # one machine, about two hours
    "metaworld-subset": Suite(
        tasks=_metaworld("reach-v3", "button-press-v3", "faucet-open-v3"),
        presets=("nominal", "moderate", "severe"),
        eval_seeds=10,
        budget=200_000,
        seeds=3,
    ),
    # the paper's ten tasks: a cluster (Ray) lane
    "metaworld-10": Suite(
        tasks=_metaworld(*METAWORLD_TASKS), presets=("nominal", "moderate", "severe"), eval_seeds=20, budget=2_000_000
    ),
}


# ---------------------------------------------------------------------------------------------------- methods
@dataclass(frozen=True)
class Method:
    """A sweep method: an RL-Zoo algorithm with its hyperparameter file and ablation overrides.

    :param zoo_algo: the zoo's algorithm name; its file is ``<hyperparams>/<zoo_algo>.yml``
    :param overrides: hyperparameters set over the file's entry (the ablation switches)
    """

    zoo_algo: str
    overrides: Mapping[str, Any] = field(default_factory=dict)

    @property
    def inert(self) -> frozenset[str]:
        """Hyperparameters the switches leave without effect (``gate_every`` without a gate): a finished run is not
        refused for having run with another value of one."""
        return frozenset({"gate_every"}) if self.overrides.get("gate") is False else frozenset()

    @property
    def algo_class(self) -> type:
        """The class the zoo runs for :attr:`zoo_algo` (sb3_core's, SB3's PPO, sb3-contrib's RecurrentPPO)."""
        from zoo_plugin import algorithm_class

        return algorithm_class(self.zoo_algo)


#: The reference, its ablations (full, no-gate, separate gate, no-robust, no-history, no-history + no-gate) and
#: the baselines.
METHODS: dict[str, Method] = {
    "core": Method("core"),
    # gate_every paces the gate alone: pinned to 1 here so that the ablations' runs do not depend on the pace an
    # entry sets for the paired gate (MetaWorld's: 3). Without a gate it has no effect, so runs from before the
    # pin (fast_tuned's, at the tuned entry's 2) stay valid
    "core_no_gate": Method("core", {"gate": False, "gate_every": 1}),
    # The first gate design: extra matched gate episodes (capped at 200 steps) after each update
    "core_separate_gate": Method("core", {"gate_mode": "separate", "gate_horizon": 200, "gate_every": 1}),
    "core_no_robust": Method("core", {"robust": False}),
    "core_no_history": Method("core", {"policy": "MlpPolicy"}),
    "core_no_history_no_gate": Method("core", {"policy": "MlpPolicy", "gate": False, "gate_every": 1}),
    "ppo_cvar": Method("ppo_cvar"),
    "trpo_u": Method("trpo_u"),
    "recurrent_ppo": Method("ppo_lstm"),
    "ppo": Method("ppo"),
}
ABLATIONS = ("core", "core_no_gate", "core_no_robust", "core_no_history", "core_no_history_no_gate")


# ------------------------------------------------------------------------------------------------------- spec
@dataclass(frozen=True)
class SweepSpec:
    """What to run. Every field but ``suite`` has the suite's default.

    :param suite: a name of :data:`SUITES`
    :param methods: names of :data:`METHODS` (default: all)
    :param seeds: training seeds: a count ``n`` (seeds 0..n-1) or a list
    :param budget: environment steps per run (gate steps included)
    :param tasks: override of the suite's tasks
    :param presets: override of the suite's evaluation presets
    :param eval_seeds: number of held-out matched seeds
    :param hyperparams: folder of the RL-Zoo files (default: the repository's ``hyperparams/``)
    :param overrides: per method, hyperparameters set over its entry (``{core: {gate_every: 2}}``)
    :param checkpoint_every: iterations between run checkpoints (a killed sweep continues its runs from their
        last checkpoint)
    :param name: a label of the sweep
    """

    suite: str
    methods: tuple[str, ...] = tuple(METHODS)
    seeds: tuple[int, ...] = ()
    budget: int = 0
    tasks: tuple[str, ...] = ()
    presets: tuple[str, ...] = ()
    eval_seeds: int = 0
    hyperparams: str | None = None
    overrides: Mapping[str, Mapping[str, Any]] = field(default_factory=dict)
    checkpoint_every: int = 10
    name: str = "sweep"

    @classmethod
    def from_dict(cls, raw: Mapping[str, Any], source: str = "<spec>") -> SweepSpec:
        """Validate a raw spec (from YAML) and fill in the suite's defaults; raise :class:`SpecError`."""

        def fail(key: str, reason: str) -> SpecError:
            return SpecError(f"{source}: field '{key}': {reason}")

        if not isinstance(raw, Mapping):
            raise SpecError(f"{source}: a sweep spec is a mapping of fields, got {type(raw).__name__}")
        valid = [f.name for f in dataclasses.fields(cls)]
        for key in raw:
            if key not in valid:
                raise fail(str(key), f"unknown field{_did_you_mean(str(key), valid)}; valid fields: {valid}")
        if "suite" not in raw:
            raise SpecError(f"{source}: field 'suite' is required; known suites: {sorted(SUITES)}")
        suite_name = raw["suite"]
        if suite_name not in SUITES:
            raise fail(
                "suite",
                f"unknown suite {suite_name!r}{_did_you_mean(str(suite_name), SUITES)}; known suites: {sorted(SUITES)}",
            )
        suite = SUITES[suite_name]

        methods = _name_list(raw.get("methods", list(METHODS)), "methods", fail)
        for method in methods:
            if method not in METHODS:
                raise fail(
                    "methods",
                    f"unknown method {method!r}{_did_you_mean(method, METHODS)}; known methods: {list(METHODS)}",
                )
        seeds_raw = raw.get("seeds", suite.seeds)
        if _is_int(seeds_raw):
            if seeds_raw < 1:
                raise fail("seeds", f"a count of seeds must be >= 1, got {seeds_raw}")
            seeds = tuple(range(int(seeds_raw)))
        elif isinstance(seeds_raw, list) and seeds_raw and all(_is_int(s) and s >= 0 for s in seeds_raw):
            if len(set(seeds_raw)) != len(seeds_raw):
                raise fail("seeds", f"seeds must be distinct, got {seeds_raw}")
            seeds = tuple(int(s) for s in seeds_raw)
        else:
            raise fail("seeds", f"a count >= 1 or a non-empty list of integers >= 0, got {seeds_raw!r}")
        budget = raw.get("budget", suite.budget)
        if not _is_int(budget) or budget < 1:
            raise fail("budget", f"must be an integer >= 1 (environment steps), got {budget!r}")
        checkpoint_every = raw.get("checkpoint_every", 10)
        if not _is_int(checkpoint_every) or checkpoint_every < 1:
            raise fail("checkpoint_every", f"must be an integer >= 1 (iterations), got {checkpoint_every!r}")
        eval_seeds = raw.get("eval_seeds", suite.eval_seeds)
        if not _is_int(eval_seeds) or eval_seeds < 1:
            raise fail("eval_seeds", f"must be an integer >= 1, got {eval_seeds!r}")

        import gymnasium as gym

        import sb3_core.envs  # noqa: F401  (registers the ids)

        tasks = _name_list(raw.get("tasks", list(suite.tasks)), "tasks", fail)
        for task in tasks:
            if task not in gym.registry:
                ours = [k for k in gym.registry if k.startswith("sb3_core/")]
                raise fail(
                    "tasks",
                    f"unknown task {task!r}{_did_you_mean(task, ours)}; the sb3_core ids are "
                    "listed in README ('Environment ids')",
                )
        from sb3_core.envs.shift import PRESETS

        presets = _name_list(raw.get("presets", list(suite.presets)), "presets", fail)
        for preset in presets:
            if preset not in PRESETS:
                raise fail("presets", f"unknown preset {preset!r}; known presets: {list(PRESETS)}")
        hyperparams = raw.get("hyperparams")
        if hyperparams is not None and not os.path.isdir(str(hyperparams)):
            raise fail("hyperparams", f"not a folder: {hyperparams!r}")
        overrides = raw.get("overrides") or {}
        if not isinstance(overrides, Mapping):
            raise fail("overrides", f"a mapping method -> {{hyperparameter: value}}, got {overrides!r}")
        for method, values in overrides.items():
            if method not in METHODS:
                raise fail("overrides", f"unknown method {method!r}{_did_you_mean(str(method), METHODS)}")
            if not isinstance(values, Mapping):
                raise fail("overrides", f"overrides of {method!r} must be a mapping, got {values!r}")
        return cls(
            suite=suite_name,
            methods=tuple(methods),
            seeds=seeds,
            budget=int(budget),
            tasks=tuple(tasks),
            presets=tuple(presets),
            eval_seeds=int(eval_seeds),
            hyperparams=None if hyperparams is None else os.path.abspath(str(hyperparams)),
            overrides={m: dict(v) for m, v in overrides.items()},
            checkpoint_every=int(checkpoint_every),
            name=str(raw.get("name", suite_name)),
        )

    @classmethod
    def from_file(cls, path: str | os.PathLike[str]) -> SweepSpec:
        path = os.fspath(path)
        if not os.path.isfile(path):
            raise SpecError(f"sweep spec not found: {path}")
        with open(path, encoding="utf-8") as fh:
            try:
                raw = yaml.safe_load(fh)
            except yaml.YAMLError as error:
                raise SpecError(f"{path}: not valid YAML: {error}") from error
        raw = raw or {}
        # A relative hyperparameter folder is read from the spec file's folder when it is there (else from the
        # working directory), before the spec checks that it exists
        hyperparams = raw.get("hyperparams") if isinstance(raw, Mapping) else None
        if hyperparams is not None and not os.path.isabs(str(hyperparams)):
            folder = os.path.join(os.path.dirname(os.path.abspath(path)), str(hyperparams))
            if os.path.isdir(folder):
                raw = {**raw, "hyperparams": folder}
        return cls.from_dict(raw, source=path)

    def to_dict(self) -> dict[str, Any]:
        out = dataclasses.asdict(self)
        for key in ("methods", "seeds", "tasks", "presets"):
            out[key] = list(out[key])
        return out

    def to_record(self) -> dict[str, Any]:
        """The spec as a results folder's ``spec.yaml`` keeps it: :meth:`to_dict`, with a hyperparameter folder
        inside this checkout written relative to it, so the folder reads the same from another clone or copy."""
        return {**self.to_dict(), "hyperparams": portable_folder(self.hyperparams)}

    @classmethod
    def from_record(cls, raw: Mapping[str, Any], source: str = "<record>") -> SweepSpec:
        """The spec of a results folder's ``spec.yaml`` (:meth:`to_record`'s inverse)."""
        return cls.from_dict({**raw, "hyperparams": checkout_folder(raw.get("hyperparams"))}, source=source)

    @property
    def primary_preset(self) -> str:
        return SUITES[self.suite].primary_preset

    def runs(self) -> list[RunSpec]:
        """Every (task, method, seed), seeds outermost so that a partial sweep has whole seeds."""
        eval_seeds = tuple(range(EVAL_SEED_BASE, EVAL_SEED_BASE + self.eval_seeds))
        return [
            RunSpec(
                task=task,
                method=method,
                seed=seed,
                budget=self.budget,
                presets=self.presets,
                primary_preset=self.primary_preset,
                eval_seeds=eval_seeds,
                suite=self.suite,
                hyperparams=self.hyperparams,
                overrides=dict(self.overrides.get(method, {})),
                checkpoint_every=self.checkpoint_every,
            )
            for seed in self.seeds
            for task in self.tasks
            for method in self.methods
        ]


def select_runs(
    runs: Sequence[RunSpec], methods: Sequence[str] | None = None, seeds: Sequence[int] | None = None
) -> list[RunSpec]:
    """The runs of ``runs`` with one of ``methods`` and one of ``seeds`` (None keeps every one), in their order.

    A name or seed the runs do not have is an error rather than an empty selection: a typo would run nothing.
    """
    spec_methods = {run.method for run in runs}
    spec_seeds = {run.seed for run in runs}
    # each sorted in its own type: seeds in numeric order (10 after 9), not as strings
    for label, unknown, present in (
        ("method", sorted(set(methods or ()) - spec_methods), sorted(spec_methods)),
        ("seed", sorted(set(seeds or ()) - spec_seeds), sorted(spec_seeds)),
    ):
        if unknown:
            raise ValueError(f"the spec has no {label} {unknown}; it has {present}")
    return [run for run in runs if (methods is None or run.method in methods) and (seeds is None or run.seed in seeds)]


def _is_int(value: Any) -> bool:
    return isinstance(value, (int, np.integer)) and not isinstance(value, bool)


def _did_you_mean(name: str, candidates: Iterable[str]) -> str:
    close = difflib.get_close_matches(name, list(candidates), n=1, cutoff=0.6)
    return f" (did you mean {close[0]!r}?)" if close else ""


def _name_list(value: Any, key: str, fail: Callable[[str, str], SpecError]) -> list[str]:
    if isinstance(value, str):
        value = [value]
    if not isinstance(value, list) or not value or not all(isinstance(v, str) for v in value):
        raise fail(key, f"a non-empty list of names, got {value!r}")
    if len(set(value)) != len(value):
        raise fail(key, f"names must be distinct, got {value}")
    return list(value)


def task_name(task: str) -> str:
    """``sb3_core/MetaWorld-reach-v3-Shift-v0`` -> ``reach-v3``; ``sb3_core/PendulumNoVel-Shift-v0`` ->
    ``PendulumNoVel``."""
    short = task.split("/")[-1]
    if short.startswith("MetaWorld-"):
        short = short[len("MetaWorld-") :]
        return short.split("-Shift")[0].split("-Nominal")[0]
    return short.split("-")[0]


# ------------------------------------------------------------------------------------------------------- runs
@dataclass(frozen=True)
class RunSpec:
    """One run of a sweep (picklable: it travels to worker processes and Ray tasks)."""

    task: str
    method: str
    seed: int
    budget: int
    presets: tuple[str, ...]
    primary_preset: str
    eval_seeds: tuple[int, ...]
    suite: str
    hyperparams: str | None = None
    overrides: Mapping[str, Any] = field(default_factory=dict)
    checkpoint_every: int = 10

    @property
    def run_id(self) -> str:
        return f"{task_name(self.task)}__{self.method}__seed{self.seed}"


#: Zoo keys of an entry the sweep runner does not apply (it rejects them rather than ignore them).
UNSUPPORTED_KEYS = frozenset({"env_wrapper", "vec_env_wrapper", "frame_stack", "callback"})


def _checkout() -> Path:
    """The checkout this package runs from: the folder of ``sb3_core/`` and ``hyperparams/``."""
    return Path(__file__).resolve().parents[2]


def portable_folder(folder: str | None) -> str | None:
    """``folder`` relative to this checkout (POSIX separators) when it lies inside it, else as it is. A relative
    folder is taken as relative to the checkout already (a ``spec.yaml``'s), not to the working directory."""
    if folder is None or not os.path.isabs(str(folder)):
        return folder
    path = Path(folder).resolve()
    return path.relative_to(_checkout()).as_posix() if path.is_relative_to(_checkout()) else str(folder)


def checkout_folder(folder: str | None) -> str | None:
    """:func:`portable_folder`'s inverse: a relative folder is read inside this checkout."""
    if folder is None or os.path.isabs(str(folder)):
        return folder
    return str(_checkout() / str(folder))


def _hyperparams_folder(folder: str | None) -> str:
    if folder is not None:
        return folder
    from zoo_plugin.registration import hyperparams_dir

    return str(hyperparams_dir())


def resolve_run(run: RunSpec) -> ResolvedEntry:
    """The run's hyperparameters, checked and evaluated by :func:`zoo_plugin.resolve_entry` (the zoo plugin's path):
    the RL-Zoo entry of its task in ``<hyperparams>/<algo>.yml``, the method's ablation switches, then the spec's
    overrides (later wins).

    :raises SpecError: a file or entry is missing, an override is bad, or the entry sets what the sweep does not apply
    :raises HyperparameterError: a bad value of the file's entry (named as the zoo plugin names it)
    """
    from zoo_plugin import EntrySource, HyperparameterError, resolve_entry

    method = METHODS[run.method]
    path = os.path.join(_hyperparams_folder(run.hyperparams), f"{method.zoo_algo}.yml")
    if not os.path.isfile(path):
        raise SpecError(f"hyperparameter file not found: {path}")
    with open(path, encoding="utf-8") as fh:
        entries = yaml.safe_load(fh) or {}
    if run.task not in entries:
        raise SpecError(f"{path} has no entry for {run.task!r} (method {run.method!r})")
    source = EntrySource(method.zoo_algo, path, run.task)
    try:
        resolved = resolve_entry(
            method.zoo_algo, entries[run.task], {**method.overrides, **run.overrides}, source=source
        )
    except HyperparameterError as error:
        if error.key in run.overrides:
            raise SpecError(
                f"bad override '{error.key}' of method '{run.method}' in the sweep spec (over {path}, entry "
                f"'{run.task}'): {error.reason}"
            ) from error
        raise
    unsupported = sorted(UNSUPPORTED_KEYS & set(resolved.hyperparams))
    if unsupported:
        raise SpecError(f"{path}, entry {run.task!r}: the sweep runner does not apply {unsupported}")
    return resolved


def make_run_env(run: RunSpec, resolved: ResolvedEntry) -> VecEnv:
    """The run's training VecEnv as its entry sets it up: ``n_envs`` copies of the task seeded from the run's seed,
    the entry's env and Monitor keyword arguments (MetaWorld's ``success`` logged per episode), and VecNormalize
    when the entry normalises."""
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import VecNormalize

    settings = resolved.env
    monitor_kwargs = dict(settings.monitor_kwargs)
    if "MetaWorld" in run.task:
        monitor_kwargs.setdefault("info_keywords", ("success",))
    env = make_vec_env(
        run.task,
        n_envs=settings.n_envs,
        seed=run.seed,
        env_kwargs=dict(settings.env_kwargs),
        monitor_kwargs=monitor_kwargs or None,
    )
    if settings.normalize:
        env = VecNormalize(env, **settings.normalize_kwargs)
    return env


def make_run_model(run: RunSpec, resolved: ResolvedEntry, env: VecEnv, algo_class: type | None = None) -> Any:
    """The run's new model as the sweep trains it: the entry's algorithm (or ``algo_class``, a subclass standing in
    for it in a diagnostic) on ``env``, with the entry's keyword arguments and the run's seed."""
    return (algo_class or resolved.algo_class)(env=env, seed=run.seed, verbose=0, **resolved.kwargs)


def load_entry(run: RunSpec) -> dict[str, Any]:
    """The run's hyperparameter entry as resolved (file, ablation switches, overrides), checked by
    :func:`resolve_run`."""
    return dict(resolve_run(run).hyperparams)


def code_commit(directory: str | None = None) -> str:
    """The git commit the running code came from: ``SB3_CORE_COMMIT`` when set (a copy of the tree without git),
    else the HEAD of the checkout that holds ``directory`` (default: the sb3_core package's), else "" (not in a git
    checkout, as an installed wheel)."""
    import subprocess

    if os.environ.get("SB3_CORE_COMMIT"):
        return os.environ["SB3_CORE_COMMIT"]
    if directory is None:
        import sb3_core

        directory = os.path.dirname(os.path.abspath(sb3_core.__file__))
    try:
        done = subprocess.run(
            ["git", "rev-parse", "HEAD"], cwd=directory, capture_output=True, text=True, check=True, timeout=10
        )
    except (OSError, subprocess.SubprocessError):
        return ""
    return done.stdout.strip()


def _versions(task: str) -> dict[str, str]:
    import gymnasium
    import sb3_contrib
    import stable_baselines3
    import torch

    import sb3_core

    out = {
        "sb3_core": sb3_core.__version__,
        "sb3_core_commit": code_commit(),
        "stable_baselines3": stable_baselines3.__version__,
        "sb3_contrib": sb3_contrib.__version__,
        "torch": torch.__version__,
        "gymnasium": gymnasium.__version__,
        "numpy": np.__version__,
        "python": platform.python_version(),
    }
    if "MetaWorld" in task:
        from importlib.metadata import version

        out["metaworld"] = version("metaworld")
        out["mujoco"] = version("mujoco")
    return out


def _json_safe(value: Any) -> Any:
    if isinstance(value, Mapping):
        return {str(k): _json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_json_safe(v) for v in value]
    if isinstance(value, (np.integer, np.floating)):
        return value.item()
    if isinstance(value, float) and not np.isfinite(value):
        return None
    if value is None or isinstance(value, (bool, int, float, str)):
        return value
    return repr(value)


def _new_record(run: RunSpec) -> dict[str, Any]:
    """A run's result record (schema 1) before anything ran: status "failed" until the run succeeds."""
    return {
        "schema": SCHEMA_VERSION,
        "run_id": run.run_id,
        "status": "failed",
        "suite": run.suite,
        "task": run.task,
        "task_name": task_name(run.task),
        "method": run.method,
        "algo": None,
        "seed": run.seed,
        "budget": run.budget,
        "config": None,
        "versions": None,
        "env_steps": None,
        "seconds": None,
        "gate_counts": None,
        "eval": None,
        "mean_return": None,
        "success_rate": None,
        "curve": None,
        "gate_log": None,
        "model": None,
        "resumed_from": None,
        "error": None,
        "warnings": None,
        "host": platform.node(),
    }


def execute_run(run: RunSpec, checkpoint_dir: str | None = None, algo_class: type | None = None) -> dict[str, Any]:
    """Train and evaluate one run; never raises for a failure of the run itself (the record says failed).

    The warnings of the run (sb3_core's always, such as a ``CheckpointWarning`` for a damaged checkpoint skipped,
    and the others that the process's filters show) are listed in the record's ``"warnings"`` (category,
    message, where, count) and issued again, once each, when the run is over: a worker prints them on its
    stderr, a caller's filters see them.

    :param run: the run
    :param checkpoint_dir: the run's checkpoint folder. Every method (SB3's PPO and sb3-contrib's RecurrentPPO
        too) saves a run checkpoint there every ``run.checkpoint_every`` iterations (with the gate log and the
        learning curve so far) and continues from the newest good one when it holds one: a killed sweep resumes
        its runs mid-run. None: no checkpoints (a temporary folder holds the gate log)
    :param algo_class: a subclass of the entry's algorithm standing in for it (a diagnostic that changes one thing
        about the run, ``benchmarks/episode_cuts.py``); it trains, resumes and is evaluated as the entry's would
    :return: the result record (schema 1) with the gate log's lines under ``"_gate_log_lines"``
    """
    record = _new_record(run)
    with tempfile.TemporaryDirectory(prefix="sb3_core_run_") as tmp, warnings.catch_warnings(record=True) as caught:
        _filter_run_warnings()
        log_path = os.path.join(checkpoint_dir or tmp, "gate.jsonl")
        try:
            _train_and_evaluate(run, record, log_path, checkpoint_dir, algo_class)
            record["status"] = "ok"
        except Exception as error:  # noqa: BLE001  (a failed run is a result: recorded, the sweep goes on)
            record["error"] = {
                "type": type(error).__name__,
                "message": str(error),
                "traceback": traceback.format_exc(),
            }
        if os.path.isfile(log_path):
            with open(log_path, encoding="utf-8") as fh:
                record["_gate_log_lines"] = [line for line in fh.read().split("\n") if line.strip()]
    record["warnings"] = _issue_again(caught)
    return record


def _filter_run_warnings() -> None:
    """Inside ``catch_warnings``: the process's filters, and sb3_core's warnings always, whatever those say.

    No third-party warning is filtered out: sweep runs of every method on the fast lanes and MetaWorld (local
    and Ray backends, resumed runs included) issue none that the process's default filters show, and one that
    shows up says something about the run (SB3's truncated mini-batch warning for an override, for one).
    """
    from sb3_core.common.checkpoints import CheckpointWarning

    # Inserted last, so first in the list: no filter of the process hides them
    warnings.filterwarnings("always", module=r"sb3_core(\.|$)")
    warnings.filterwarnings("always", category=CheckpointWarning)


def _category_name(category: type[Warning]) -> str:
    return (
        category.__qualname__ if category.__module__ == "builtins" else f"{category.__module__}.{category.__qualname__}"
    )


def _issue_again(caught: Sequence[warnings.WarningMessage]) -> list[dict[str, Any]]:
    """The distinct warnings a run recorded (with their count), each issued again once for the caller's filters."""
    distinct: dict[tuple[str, str, str, int], dict[str, Any]] = {}
    first: list[warnings.WarningMessage] = []
    for caught_warning in caught:
        key = (
            _category_name(caught_warning.category),
            str(caught_warning.message),
            caught_warning.filename,
            caught_warning.lineno,
        )
        if key in distinct:
            distinct[key]["count"] += 1
            continue
        category, message, filename, lineno = key
        distinct[key] = {"category": category, "message": message, "filename": filename, "lineno": lineno, "count": 1}
        first.append(caught_warning)
    for caught_warning in first:
        try:
            warnings.warn_explicit(
                caught_warning.message, caught_warning.category, caught_warning.filename, caught_warning.lineno
            )
        except Warning:
            pass  # the caller's filters turn it into an error: it is in the record, the run is not failed for it
    return list(distinct.values())


def _train_and_evaluate(
    run: RunSpec, record: dict[str, Any], gate_log_path: str, checkpoint_dir: str | None, stand_in: type | None
) -> None:
    import torch as th
    from stable_baselines3.common.callbacks import BaseCallback, CallbackList
    from stable_baselines3.common.on_policy_algorithm import OnPolicyAlgorithm
    from stable_baselines3.common.vec_env import VecNormalize

    import sb3_core.envs  # noqa: F401
    from sb3_core import GateLogCallback
    from sb3_core.common.base import CheckpointError
    from sb3_core.common.checkpoints import RunCheckpointCallback, list_checkpoints, resume
    from sb3_core.core import CORE

    th.set_num_threads(1)
    resolved = resolve_run(run)
    if stand_in is not None and not issubclass(stand_in, resolved.algo_class):
        raise TypeError(f"{stand_in.__name__} stands in for {resolved.algo_class.__name__}: it must subclass it")
    algo_class = stand_in or resolved.algo_class
    settings = resolved.env
    record["algo"] = algo_class.__name__
    record["config"] = _json_safe(resolved.hyperparams)
    record["versions"] = _versions(run.task)

    env = make_run_env(run, resolved)
    resumable = checkpoint_dir is not None and issubclass(algo_class, OnPolicyAlgorithm)
    curve: dict[str, list[Any]] = {"timesteps": [], "mean_return": [], "success_rate": []}
    curve_path = os.path.join(checkpoint_dir, "curve.json") if resumable and checkpoint_dir else None
    model: Any = None
    if resumable and checkpoint_dir and list_checkpoints(checkpoint_dir):
        # A killed sweep: continue this run from its newest good checkpoint (resume falls back past damaged
        # ones, with a warning each, and raises when none loads: then the run starts over)
        try:
            model = resume(algo_class, checkpoint_dir, env)
        except CheckpointError:
            model = None
    resumed = model is not None
    if resumed:
        record["resumed_from"] = int(model.num_timesteps)
        if curve_path and os.path.isfile(curve_path):
            with open(curve_path, encoding="utf-8") as fh:
                saved = json.load(fh)
            # Points after the checkpoint are collected again
            keep = [i for i, t in enumerate(saved["timesteps"]) if t <= model.num_timesteps]
            curve = {key: [saved[key][i] for i in keep] for key in curve}
    else:
        model = make_run_model(run, resolved, env, algo_class)

    class _Curve(BaseCallback):
        """SB3's rollout/ep_rew_mean (mean of the last 100 training episodes) at the end of every rollout."""

        def _on_step(self) -> bool:
            return True

        def _on_rollout_end(self) -> None:
            infos = list(self.model.ep_info_buffer or [])
            if not infos:
                return
            curve["timesteps"].append(int(self.model.num_timesteps))
            curve["mean_return"].append(float(np.mean([info["r"] for info in infos])))
            successes = [float(info["success"]) for info in infos if "success" in info]
            curve["success_rate"].append(float(np.mean(successes)) if successes else None)
            if curve_path is not None:
                atomic_write_text(curve_path, json.dumps(curve))

    callbacks: list[BaseCallback] = [_Curve()]
    if resumable and checkpoint_dir:
        callbacks.append(RunCheckpointCallback(checkpoint_dir, save_freq=run.checkpoint_every, keep=2))
    if isinstance(model, CORE) and model.gate:
        callbacks.append(GateLogCallback(gate_log_path, resume=resumed))
        record["gate_log"] = f"runs/{run.run_id}.gate.jsonl"
    start = time.perf_counter()
    remaining = max(0, run.budget - int(model.num_timesteps))
    model.learn(remaining, callback=CallbackList(callbacks), reset_num_timesteps=not resumed)
    train_seconds = time.perf_counter() - start

    gate_steps = int(getattr(model, "total_gate_env_steps", 0))
    counts_budget = bool(getattr(model, "gate_counts_budget", False))
    record["env_steps"] = {
        "total": int(model.num_timesteps),
        "train": int(model.num_timesteps) - (gate_steps if counts_budget else 0),
        "gate": gate_steps,
    }
    if isinstance(model, CORE):
        record["gate_counts"] = dict(model.gate_counts)
        model.close_gate_envs()
    if checkpoint_dir is not None:
        # The final policy, for a later evaluation on more seeds or presets: write_result moves it to models/
        os.makedirs(checkpoint_dir, exist_ok=True)
        model.save(os.path.join(checkpoint_dir, FINAL_MODEL))
        if isinstance(env, VecNormalize):
            env.save(os.path.join(checkpoint_dir, FINAL_VECNORMALIZE))
    record["curve"] = curve if any(v is not None for v in curve["success_rate"]) else {**curve, "success_rate": None}

    start = time.perf_counter()
    normalizer = env.normalize_obs if isinstance(env, VecNormalize) else None
    record.update(evaluate_final_policy(model, run, settings.env_kwargs, normalizer))
    env.close()
    record["seconds"] = {"train": round(train_seconds, 2), "eval": round(time.perf_counter() - start, 2)}


def evaluate_final_policy(
    model: Any,
    run: RunSpec,
    env_kwargs: Mapping[str, Any],
    obs_normalizer: Callable[[Any], Any] | None = None,
) -> dict[str, Any]:
    """The final matched evaluation of a run's policy: the same held-out seeds for every method, one deterministic
    pass per preset, in envs made with the entry's ``env_kwargs``; the sweep's preset replaces an entry's
    ``preset`` (the training one).

    :return: the record's ``eval`` (seeds, primary preset, per preset the returns, successes and lengths),
        ``mean_return`` and ``success_rate`` (the primary preset's)
    """
    from sb3_core import matched_evaluate

    presets: dict[str, Any] = {}
    for preset in run.presets:
        (episodes,) = matched_evaluate(
            model,
            run.task,
            list(run.eval_seeds),
            deterministic=True,
            obs_normalizer=obs_normalizer,
            env_kwargs={**env_kwargs, "preset": preset},
        )
        presets[preset] = {
            "returns": episodes.returns.tolist(),
            "successes": episodes.successes.astype(bool).tolist(),
            "lengths": episodes.lengths.tolist(),
        }
    primary = run.primary_preset if run.primary_preset in presets else run.presets[0]
    return {
        "eval": {"seeds": list(run.eval_seeds), "primary_preset": primary, "presets": presets},
        "mean_return": float(np.mean(presets[primary]["returns"])),
        "success_rate": float(np.mean(presets[primary]["successes"])),
    }


# ---------------------------------------------------------------------------------------------------- results
def result_path(results_dir: str | os.PathLike[str], run_id: str) -> str:
    return os.path.join(os.fspath(results_dir), "runs", f"{run_id}.json")


def write_result(results_dir: str | os.PathLike[str], record: dict[str, Any]) -> str:
    """Write a run's files: the gate log first, the JSON last (its presence marks the run as finished)."""
    record = dict(record)
    lines = record.pop("_gate_log_lines", None)
    if lines is not None and record.get("gate_log"):
        log_path = os.path.join(os.fspath(results_dir), record["gate_log"])
        atomic_write_text(log_path, "".join(f"{line}\n" for line in lines))
    if record.get("status") == "ok":
        record["model"] = _keep_final_model(results_dir, record["run_id"])
    path = result_path(results_dir, record["run_id"])
    atomic_write_text(path, json.dumps(_json_safe(record), indent=1))
    # The result is final: the run's checkpoints are not needed any more
    shutil.rmtree(checkpoint_path(results_dir, record["run_id"]), ignore_errors=True)
    return path


def _keep_final_model(results_dir: str | os.PathLike[str], run_id: str) -> str | None:
    """Move a run's final model (and its VecNormalize statistics) from its checkpoint folder to
    ``models/<run_id>.zip`` (``models/<run_id>.vecnormalize.pkl``); the path relative to ``results_dir``, or None
    when the run left none there (a Ray worker on another node keeps its checkpoint folder on its own disk)."""
    source = checkpoint_path(results_dir, run_id)
    if not os.path.isfile(os.path.join(source, FINAL_MODEL)):
        return None
    model, statistics = kept_model_paths(results_dir, run_id)
    os.makedirs(os.path.dirname(model), exist_ok=True)
    if os.path.isfile(os.path.join(source, FINAL_VECNORMALIZE)):
        os.replace(os.path.join(source, FINAL_VECNORMALIZE), statistics)
    os.replace(os.path.join(source, FINAL_MODEL), model)
    return os.path.relpath(model, os.fspath(results_dir))


def kept_model_paths(results_dir: str | os.PathLike[str], run_id: str) -> tuple[str, str]:
    """Where a finished run's policy is kept: ``models/<run_id>.zip`` and its VecNormalize statistics,
    ``models/<run_id>.vecnormalize.pkl`` (there only when the entry normalises)."""
    models = os.path.join(os.fspath(results_dir), "models")
    return os.path.join(models, f"{run_id}.zip"), os.path.join(models, f"{run_id}.vecnormalize.pkl")


def checkpoint_path(results_dir: str | os.PathLike[str], run_id: str) -> str:
    return os.path.join(os.fspath(results_dir), "checkpoints", run_id)


def read_result(path: str | os.PathLike[str]) -> dict[str, Any] | None:
    """A run's record, or None when the file is unreadable (it is then redone)."""
    try:
        with open(path, encoding="utf-8") as fh:
            record = json.load(fh)
    except (OSError, json.JSONDecodeError):
        return None
    return record if isinstance(record, dict) and record.get("schema") == SCHEMA_VERSION else None


def _run_in_child(run: RunSpec, results_dir: str) -> None:
    """Body of a local worker process: the child writes its own result (it survives the parent's death)."""
    write_result(results_dir, execute_run(run, checkpoint_path(results_dir, run.run_id)))


def _ray_task(run: RunSpec, checkpoint_dir: str) -> dict[str, Any]:
    # On a cluster the checkpoint folder is on the worker's disk: a run resumed on another node starts over
    return execute_run(run, checkpoint_dir)


# ------------------------------------------------------------------------------------------------------ sweep
@dataclass
class SweepReport:
    """What one invocation did."""

    results_dir: str
    total: int
    skipped: int
    ok: list[str] = field(default_factory=list)
    failed: list[str] = field(default_factory=list)
    seconds: float = 0.0


class _Progress:
    def __init__(self, todo: int, skipped: int, workers: int, stream: Any) -> None:
        self.todo, self.done, self.workers, self.stream = todo, 0, workers, stream
        self.start = time.perf_counter()
        print(f"{todo} runs to do, {skipped} finished before; {workers} workers", file=stream, flush=True)

    def update(self, record: dict[str, Any]) -> None:
        self.done += 1
        elapsed = time.perf_counter() - self.start
        eta = elapsed / self.done * (self.todo - self.done)
        if record.get("status") == "ok":
            status = f"ok, mean return {record['mean_return']:.1f}"
            if record.get("success_rate") is not None and "MetaWorld" in str(record.get("task")):
                status += f", success {record['success_rate']:.2f}"
        else:
            error = record.get("error") or {}
            status = f"FAILED: {error.get('type')}: {error.get('message')}"
        caught = record.get("warnings") or []
        if caught:
            first = caught[0]
            status += f"; {len(caught)} warning(s), first {first['category']}: {first['message'][:120]}"
        print(
            f"[{self.done}/{self.todo}] {record['run_id']}: {status}; elapsed {elapsed / 60:.1f} min, "
            f"ETA {eta / 60:.1f} min",
            file=self.stream,
            flush=True,
        )


def run_sweep(
    spec: SweepSpec,
    results_dir: str | os.PathLike[str],
    backend: str = "local",
    workers: int | None = None,
    address: str | None = None,
    retry_failed: bool = False,
    stream: Any = None,
    methods: Sequence[str] | None = None,
    seeds: Sequence[int] | None = None,
) -> SweepReport:
    """Run every run of ``spec`` that has no result in ``results_dir`` yet.

    :param spec: the sweep
    :param results_dir: output folder (``spec.yaml``, ``runs/<run_id>.json`` and gate logs)
    :param backend: ``"local"`` or ``"ray"``
    :param workers: parallel runs (default: the machine's cores); with Ray and no address, the local cores
        Ray is started with
    :param address: Ray cluster address (``ray.init(address=...)``); None starts Ray locally
    :param retry_failed: run again the runs recorded as failed (by default they are kept and reported)
    :param stream: where progress goes (default stdout)
    :param methods: run only these of the spec's methods (default all); the folder's ``spec.yaml`` stays the whole
        spec, so a later run of the rest resumes into it
    :param seeds: run only these of the spec's seeds (default all)
    """
    if backend not in ("local", "ray"):
        raise ValueError(f"backend must be 'local' or 'ray', got {backend!r}")
    workers = int(workers or os.cpu_count() or 1)
    if workers < 1:
        raise ValueError(f"workers must be >= 1, got {workers}")
    stream = stream or sys.stdout
    results_dir = os.fspath(results_dir)
    os.makedirs(os.path.join(results_dir, "runs"), exist_ok=True)
    spec_path = os.path.join(results_dir, "spec.yaml")
    _check_same_spec(spec, spec_path)
    atomic_write_text(spec_path, yaml.safe_dump(spec.to_record(), sort_keys=False))

    for stale in Path(results_dir, "runs").glob(".*.tmp"):
        stale.unlink()  # a write a kill interrupted: the run it belonged to is redone
    runs = select_runs(spec.runs(), methods, seeds)
    todo, skipped, kept_failed = [], 0, []
    for run in runs:
        previous = read_result(result_path(results_dir, run.run_id))
        if previous is None or (retry_failed and previous["status"] != "ok"):
            todo.append(run)
        else:
            _check_same_config(run, previous, results_dir)
            skipped += 1
            if previous["status"] != "ok":
                kept_failed.append(run.run_id)
    if kept_failed:
        print(f"{len(kept_failed)} failed runs kept (--retry-failed runs them again): {kept_failed}", file=stream)
    report = SweepReport(results_dir=results_dir, total=len(runs), skipped=skipped)
    progress = _Progress(len(todo), skipped, workers, stream)
    start = time.perf_counter()
    if todo:
        if backend == "local":
            _run_local(todo, results_dir, workers, progress, report)
        else:
            _run_ray(todo, results_dir, workers, address, progress, report)
    report.seconds = time.perf_counter() - start
    print(
        f"sweep {spec.name}: {len(report.ok)} ok, {len(report.failed)} failed, {skipped} skipped "
        f"in {report.seconds / 60:.1f} min; results in {results_dir}",
        file=stream,
        flush=True,
    )
    return report


def _check_same_spec(spec: SweepSpec, spec_path: str) -> None:
    """Resuming into a folder of another sweep would mix results: refuse unless only methods/seeds/tasks grew."""
    if not os.path.isfile(spec_path):
        return
    with open(spec_path, encoding="utf-8") as fh:
        old = yaml.safe_load(fh) or {}
    # A folder is compared as spec.yaml keeps it (relative to the checkout): the same sweep resumed from another
    # clone or copy of the repository is the same sweep
    old = {**old, "hyperparams": portable_folder(old.get("hyperparams"))}
    new = spec.to_record()
    for key in ("suite", "budget", "presets", "eval_seeds", "hyperparams", "overrides"):
        if old.get(key) != new.get(key):
            raise SpecError(
                f"{spec_path}: this folder holds a sweep with {key}={old.get(key)!r}, the spec says "
                f"{new.get(key)!r}; use another results folder"
            )


def _setting(config: Mapping[str, Any], key: str, defaults: Mapping[str, Any]) -> str:
    """How a config sets ``key``, for an error message: its value, else the constructor's default it falls to."""
    if key in config:
        return repr(config[key])
    return f"unset (the default {defaults[key]!r})" if key in defaults else "unset"


def _config_changes(run: RunSpec, previous: Mapping[str, Any], resolved: ResolvedEntry | None = None) -> list[str]:
    """The hyperparameters a finished run was trained with that the spec now gives otherwise, each as
    ``"key: before -> now"`` (empty for a run the spec still gives what it ran with, and for a failed run). A key
    the entry gained since the run is no change where its value is the constructor's default, nor is a key the
    method's switches leave without effect (:attr:`Method.inert`).

    :param resolved: the run's entry when the caller has resolved it already (None: resolved here)
    """
    from zoo_plugin.validation import constructor_parameters

    if previous.get("status") != "ok" or previous.get("config") is None:
        return []
    resolved = resolved or resolve_run(run)
    now = _json_safe(resolved.hyperparams)
    before = dict(previous["config"])
    # A key the entry gained since the run, set to the constructor's default, is what the run ran with
    parameters = constructor_parameters(resolved.algo_class).values()
    defaults = {p.name: p.default for p in parameters if p.default is not p.empty}
    for key in set(now) - set(before):
        if key in defaults and _json_safe(defaults[key]) == now[key]:
            before[key] = now[key]
    inert = METHODS[run.method].inert  # resolve_run above has looked the method up
    changed = sorted(key for key in set(now) | set(before) if now.get(key) != before.get(key) and key not in inert)
    return [f"{key}: {_setting(before, key, defaults)} -> {_setting(now, key, defaults)}" for key in changed]


def _check_same_config(
    run: RunSpec, previous: Mapping[str, Any], results_dir: str, resolved: ResolvedEntry | None = None
) -> None:
    """A finished run is skipped only if the spec still gives it the hyperparameters it was trained with
    (:func:`_config_changes`): an edited hyperparameter file leaves the spec as it was, and resuming would mix the
    two settings in one table.

    :param resolved: the run's entry when the caller has resolved it already (None: resolved here)
    """
    changed = _config_changes(run, previous, resolved)
    if changed:
        raise SpecError(
            f"{result_path(results_dir, run.run_id)} was trained with other hyperparameters than the spec gives it "
            f"now ({', '.join(changed)}); use another results folder"
        )


def _record(report: SweepReport, progress: _Progress, record: dict[str, Any]) -> None:
    (report.ok if record.get("status") == "ok" else report.failed).append(record["run_id"])
    progress.update(record)


def _run_local(
    todo: Sequence[RunSpec],
    results_dir: str,
    workers: int,
    progress: _Progress,
    report: SweepReport,
    target: Callable[[RunSpec, str], None] = _run_in_child,
) -> None:
    """One fresh process per run (spawned: no state leaks between runs), ``workers`` at a time.

    SIGTERM (``kill``, a scheduler's stop) ends the sweep as Ctrl-C does, through the ``finally`` that stops the
    workers. By default it ends this process alone: its workers trained on, and a sweep resumed in the same folder
    ran their runs a second time beside them.
    """
    context = multiprocessing.get_context("spawn")
    pending = list(todo)
    running: dict[Any, RunSpec] = {}
    with _sigterm_exits():
        try:
            while pending or running:
                while pending and len(running) < workers:
                    run = pending.pop(0)
                    process = context.Process(target=target, args=(run, results_dir), name=run.run_id)
                    process.start()
                    running[process] = run
                time.sleep(0.2)
                for process in [p for p in running if not p.is_alive()]:
                    run = running.pop(process)
                    process.join()
                    record = read_result(result_path(results_dir, run.run_id))
                    if record is None:
                        # The child died before writing (a signal, os._exit, out of memory): say so in the result
                        record = _died_record(
                            run, f"worker process exited with code {process.exitcode} before writing its result"
                        )
                        write_result(results_dir, record)
                    _record(report, progress, record)
        finally:
            _stop_processes(running)


def _stop_processes(running: Mapping[Any, RunSpec]) -> None:
    for process in running:
        process.terminate()
    for process in running:
        process.join(timeout=10)
        if process.is_alive():
            process.kill()


@contextlib.contextmanager
def _sigterm_exits() -> Iterator[None]:
    """SIGTERM raises ``SystemExit(128 + 15)`` inside the block, so its ``finally`` clauses stop the workers.

    Python's default for SIGTERM ends the process at once, cleanup skipped. Off the main thread a handler cannot be
    set, and the block runs with the default.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    received: list[int] = []

    def exit_on_signal(signum: int, frame: Any) -> None:
        received.append(signum)
        raise SystemExit(128 + signum)

    previous = signal.signal(signal.SIGTERM, exit_on_signal)
    try:
        yield
    except SystemExit as error:
        # ray.wait turns the handler's SystemExit into a SystemExit(1) of its own: exit with the signal's status
        if received and error.code != 128 + received[0]:
            raise SystemExit(128 + received[0]) from error
        raise
    finally:
        signal.signal(signal.SIGTERM, previous)


def _died_record(run: RunSpec, message: str) -> dict[str, Any]:
    return {**_new_record(run), "error": {"type": "WorkerDied", "message": message, "traceback": ""}}


def _run_ray(
    todo: Sequence[RunSpec],
    results_dir: str,
    workers: int,
    address: str | None,
    progress: _Progress,
    report: SweepReport,
    task: Callable[[RunSpec, str], dict[str, Any]] = _ray_task,
) -> None:
    """One Ray task per run; the driver writes the results (workers of a cluster need no shared disk).

    SIGTERM ends the sweep as in the local pool, with status 128 + 15: the tasks not yet collected are cancelled
    (their workers killed) and a Ray started here is shut down, so no run trains on beside a resumed sweep. Ray's
    own handler, which ``ray.init`` sets, would exit with status 1 and leave the cleanup to Ray's driver-exit path.
    """
    try:
        import ray
    except ImportError as error:
        raise ImportError("the ray backend needs Ray: pip install 'sb3_core[distributed]'") from error
    started_here = not ray.is_initialized()
    if started_here:
        # Workers import sb3_core and zoo_plugin from the installed package: install it on every node
        if address is None:
            ray.init(num_cpus=workers, include_dashboard=False, log_to_driver=False)
        else:
            ray.init(address=address, log_to_driver=False)
    remaining: list[Any] = []
    try:
        # Set after ray.init, which replaces the process's SIGTERM handler with its own
        with _sigterm_exits():
            remote = ray.remote(num_cpus=1, max_retries=0)(task)
            futures = {remote.remote(run, checkpoint_path(results_dir, run.run_id)): run for run in todo}
            remaining = list(futures)
            while remaining:
                ready, remaining = ray.wait(remaining, num_returns=1)
                run = futures[ready[0]]
                try:
                    record = ray.get(ready[0])
                except Exception as error:  # noqa: BLE001  (a crashed worker is a failed run)
                    record = _died_record(run, f"Ray task failed: {type(error).__name__}: {error}")
                write_result(results_dir, record)
                _record(report, progress, {k: v for k, v in record.items() if k != "_gate_log_lines"})
    finally:
        for future in remaining:
            ray.cancel(future, force=True)
        if started_here:
            ray.shutdown()


def run_state(results_dir: str | os.PathLike[str], run: RunSpec, resolved: ResolvedEntry | None = None) -> str:
    """Where a run of a sweep stands in ``results_dir``: ``done`` (with its mean return), ``refused`` (finished
    with hyperparameters the spec no longer gives it: the sweep stops on it), ``failed`` (with the error's type),
    ``to do, resumes from a checkpoint at N env steps`` or ``to do``.

    :param resolved: the run's entry when the caller has resolved it already (None: resolved here)
    """
    from sb3_core.common.checkpoints import checkpoint_timesteps, list_checkpoints

    record = read_result(result_path(results_dir, run.run_id))
    if record is not None and record.get("status") == "ok":
        changed = _config_changes(run, record, resolved)
        if changed:
            return f"refused, trained with other hyperparameters ({', '.join(changed)})"
        return f"done, mean return {record['mean_return']:.1f}"
    if record is not None:
        return f"failed, {(record.get('error') or {}).get('type', 'no error recorded')}"
    checkpoints = list_checkpoints(checkpoint_path(results_dir, run.run_id))
    if checkpoints:
        return f"to do, resumes from a checkpoint at {checkpoint_timesteps(checkpoints[0])} env steps"
    return "to do"


def main(argv: Sequence[str] | None = None) -> int:
    import argparse

    parser = argparse.ArgumentParser(
        prog="python -m sb3_core.evidence sweep",
        description="Run a sweep (resumable: finished runs are skipped).",
    )
    parser.add_argument("spec", help="the sweep spec (YAML)")
    parser.add_argument("--out", required=True, help="results folder")
    parser.add_argument("--backend", choices=("local", "ray"), default="local")
    parser.add_argument("--workers", type=int, default=None, help="parallel runs (default: the cores)")
    parser.add_argument("--address", default=None, help="Ray cluster address (backend ray)")
    parser.add_argument("--retry-failed", action="store_true", help="run failed runs again")
    parser.add_argument("--methods", nargs="+", default=None, help="run only these of the spec's methods")
    parser.add_argument("--seeds", nargs="+", type=int, default=None, help="run only these of the spec's seeds")
    parser.add_argument(
        "--dry-run",
        action="store_true",
        help="check the runs' hyperparameters and list each run's state in --out (done, failed, to do); run nothing",
    )
    args = parser.parse_args(argv)
    try:
        spec = SweepSpec.from_file(args.spec)
        runs = select_runs(spec.runs(), args.methods, args.seeds)
        # fail fast: a bad entry is found before the first run starts
        resolved = {run.run_id: resolve_run(run) for run in runs}
    except (SpecError, ValueError) as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    if args.dry_run:
        # What the sweep itself would refuse, the dry run reports: the folder's spec, then each finished run's config
        try:
            _check_same_spec(spec, os.path.join(args.out, "spec.yaml"))
        except SpecError as error:
            print(f"error: {error}", file=sys.stderr)
            return 2
        states = [run_state(args.out, run, resolved[run.run_id]) for run in runs]
        width = max(len(run.run_id) for run in runs)
        for run, state in zip(runs, states, strict=True):
            print(f"{run.run_id:<{width}}  {state}")
        done = sum(state.startswith("done") for state in states)
        failed = sum(state.startswith("failed") for state in states)
        refused = sum(state.startswith("refused") for state in states)
        resumable = sum("checkpoint" in state for state in states)
        print(
            f"{len(runs)} runs: {done} done, {failed} failed, {len(runs) - done - failed - refused} to do "
            f"({resumable} from a checkpoint); results in {args.out}"
        )
        if refused:
            print(
                f"error: {refused} finished runs were trained with other hyperparameters than the spec gives them now: "
                "the sweep stops on them (remove them to run them again, or use another results folder)",
                file=sys.stderr,
            )
            return 2
        return 0
    report = run_sweep(
        spec,
        args.out,
        args.backend,
        args.workers,
        args.address,
        args.retry_failed,
        methods=args.methods,
        seeds=args.seeds,
    )
    return 0 if not report.failed else 1
