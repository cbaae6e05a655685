"""Fair tuning: RL-Zoo's ``-optimize`` for CORE, PPO-CVaR and TRPO-U at one trial budget on each lane.

Every (lane, algorithm) study gets the same number of trials, the same training steps per trial, the same
sampler (TPE, one seed), pruner (median), intermediate evaluations and evaluation episodes; only the search space
differs (each algorithm's own sampler in ``zoo_plugin/samplers.py``). RecurrentPPO and PPO keep RL-Zoo's tuned
entries (``hyperparams/ppo_lstm.yml``, ``hyperparams/ppo.yml``).

Each study lives in an Optuna journal file, ``<out>/<algo>__<lane>.log`` (text, one JSON operation per line), so
that the same command resumes a killed tuning: the trials a killed process left running are marked failed and run
again, and ``--max-total-trials`` stops each study at the budget.

    python benchmarks/tune.py run --lanes sb3_core/PendulumNoVel-Shift-v0 --trials 20 --timesteps 100000
    python benchmarks/tune.py summary                      # -> <out>/summary.md
    python benchmarks/tune.py write --to hyperparams/tuned  # zoo files of the best trials, for a sweep's `hyperparams`
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import shutil
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

import optuna
import yaml
from optuna.storages.journal import JournalFileBackend
from optuna.trial import TrialState

ROOT = Path(__file__).resolve().parents[1]
TUNED_ALGOS = ("core", "ppo_cvar", "trpo_u")
#: Entries kept as RL-Zoo tuned them: copied into a written folder so that a sweep finds every method's file
ZOO_TUNED_FILES = ("ppo.yml", "ppo_lstm.yml")
LANES = ("sb3_core/PendulumNoVel-Shift-v0", "sb3_core/CartPoleNoVel-Shift-v0")
#: Trials that use up the budget (the zoo turns a trial's error into a pruned trial)
COUNTED = (TrialState.COMPLETE, TrialState.PRUNED)


@dataclasses.dataclass(frozen=True)
class TuningBudget:
    """The effort every study gets: trials, env steps per trial, and how each trial is scored and pruned.

    :param trials: trials per (lane, algorithm)
    :param timesteps: training env steps per trial (CORE's gate steps included)
    :param evaluations: evaluations during a trial (the median pruner compares trials at these)
    :param eval_episodes: deterministic episodes per evaluation
    :param seed: seed of the sampler and of every trial's training
    """

    trials: int = 16
    timesteps: int = 100_000
    evaluations: int = 4
    eval_episodes: int = 10
    seed: int = 0


def budget_path(out: Path) -> Path:
    return out / "budget.yaml"


def check_budget(out: Path, budget: TuningBudget) -> None:
    """Record the budget of ``out``'s studies, or refuse one that differs: every study gets the same effort."""
    path = budget_path(out)
    given = dataclasses.asdict(budget)
    if path.exists():
        stored = yaml.safe_load(path.read_text())
        if stored != given:
            raise SystemExit(f"{out} was tuned with {stored}, not {given}: use those values or another --out")
    else:
        path.write_text(yaml.safe_dump(given, sort_keys=False))


def stored_budget(out: Path) -> TuningBudget:
    path = budget_path(out)
    if not path.exists():
        raise SystemExit(f"{out} holds no tuning (no {path.name}); run `python benchmarks/tune.py run` first")
    return TuningBudget(**yaml.safe_load(path.read_text()))


def study_name(algo: str, lane: str) -> str:
    """The study's name and file stem: ``core__sb3_core-PendulumNoVel-Shift-v0``."""
    return f"{algo}__{lane.replace('/', '-')}"


def journal_path(out: Path, algo: str, lane: str) -> Path:
    return out / f"{study_name(algo, lane)}.log"


def _storage(path: Path) -> optuna.storages.JournalStorage:
    return optuna.storages.JournalStorage(JournalFileBackend(str(path)))


def load_study(out: Path, algo: str, lane: str) -> optuna.Study | None:
    """The stored study, or None before its first trial."""
    path = journal_path(out, algo, lane)
    if not path.exists():
        return None
    return optuna.load_study(study_name=study_name(algo, lane), storage=_storage(path))


def fail_stale_trials(study: optuna.Study) -> int:
    """Mark the trials still ``RUNNING`` (their process was killed) as failed, so that a resume runs them again.

    Call only while no process works on the study.

    :return: how many were marked
    """
    stale = study.get_trials(deepcopy=False, states=(TrialState.RUNNING,))
    for trial in stale:
        study._storage.set_trial_state_values(trial._trial_id, TrialState.FAIL)
    return len(stale)


def trials_done(study: optuna.Study | None) -> int:
    return 0 if study is None else len(study.get_trials(deepcopy=False, states=COUNTED))


def zoo_arguments(algo: str, lane: str, budget: TuningBudget, out: Path, trials_before: int = 0) -> list[str]:
    """``sb3-core-zoo train`` arguments of one study: the same for every algorithm but ``--algo``.

    :param trials_before: trials the study already holds. The zoo seeds its sampler (and the trials' training)
        with ``--seed``: a resumed study with the seed of its start would draw its first trials again, so it goes
        on with ``seed + trials_before``
    """
    return [
        "train",
        "--algo",
        algo,
        "--env",
        lane,
        "-f",
        str(out / "logs"),
        "-optimize",
        "--storage",
        str(journal_path(out, algo, lane)),
        "--study-name",
        study_name(algo, lane),
        "--max-total-trials",
        str(budget.trials),
        "--n-trials",
        str(budget.trials),
        "--n-jobs",
        "1",
        "-n",
        str(budget.timesteps),
        "--n-evaluations",
        str(budget.evaluations),
        "--eval-episodes",
        str(budget.eval_episodes),
        "--sampler",
        "tpe",
        "--pruner",
        "median",
        "--seed",
        str(budget.seed + trials_before),
        "--no-optim-plots",
    ]


def run_study(algo: str, lane: str, budget: TuningBudget, out: Path) -> str:
    """Run one study up to the trial budget (resuming a stored one); the zoo's output goes to ``logs/<name>.txt``."""
    study = load_study(out, algo, lane)
    stale = 0 if study is None else fail_stale_trials(study)
    before = trials_done(study)
    trials_before = 0 if study is None else len(study.trials)
    if before >= budget.trials:
        return f"{study_name(algo, lane)}: {before} trials, done"
    log = out / "logs" / f"{study_name(algo, lane)}.txt"
    log.parent.mkdir(parents=True, exist_ok=True)
    with log.open("a") as handle:
        completed = subprocess.run(
            [sys.executable, "-m", "zoo_plugin", *zoo_arguments(algo, lane, budget, out, trials_before)],
            stdout=handle,
            stderr=subprocess.STDOUT,
            cwd=ROOT,
            env={**os.environ, "OMP_NUM_THREADS": "1"},
            check=False,
        )
    after = trials_done(load_study(out, algo, lane))
    status = "ok" if completed.returncode == 0 else f"exit {completed.returncode}, see {log}"
    return f"{study_name(algo, lane)}: {before} -> {after} trials ({stale} stale marked failed), {status}"


# --------------------------------------------------------------------------------------------------- outputs
def _python_expression(value: Any) -> str:
    """A value of converted trial parameters as the Python expression RL-Zoo evaluates (``policy_kwargs``)."""
    if isinstance(value, dict):
        return "dict(" + ", ".join(f"{key}={_python_expression(item)}" for key, item in value.items()) + ")"
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_python_expression(item) for item in value) + "]"
    if isinstance(value, type):
        if value.__module__.startswith("torch.nn"):
            return f"nn.{value.__name__}"
        raise ValueError(f"no expression for the class {value!r}")
    return repr(value)


def tuned_entry(base: dict[str, Any], algo: str, params: dict[str, Any]) -> dict[str, Any]:
    """The zoo entry a trial trained with: the file's entry updated by the converted trial parameters.

    As in the zoo's objective, a sampled key replaces the file's (``policy_kwargs`` and ``gate_kwargs`` whole).

    :param base: the lane's entry of ``hyperparams/<algo>.yml``
    :param algo: ``core``, ``ppo_cvar`` or ``trpo_u``
    :param params: the trial's raw parameters (``trial.params``)
    """
    from zoo_plugin import samplers

    converted = getattr(samplers, f"convert_{algo}_params")(params)
    entry = dict(base)
    for key, value in converted.items():
        entry[key] = _python_expression(value) if key == "policy_kwargs" else value
    return entry


def read_zoo_file(path: Path) -> dict[str, Any]:
    with path.open() as handle:
        return yaml.safe_load(handle)


def write_hyperparams(out: Path, to: Path, lanes: tuple[str, ...]) -> list[str]:
    """Write ``<to>/<algo>.yml`` with each lane's best trial (lanes without a finished study are left out), and
    copy the zoo-tuned files, so that ``<to>`` serves as a sweep's ``hyperparams`` folder.

    :return: one line per entry written
    """
    to.mkdir(parents=True, exist_ok=True)
    written = []
    for algo in TUNED_ALGOS:
        base_file = read_zoo_file(ROOT / "hyperparams" / f"{algo}.yml")
        entries = {}
        for lane in lanes:
            study = load_study(out, algo, lane)
            if study is None or not study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,)):
                continue
            best = study.best_trial
            entries[lane] = tuned_entry(base_file[lane], algo, best.params)
            written.append(f"{algo} {lane}: trial {best.number}, value {best.value:.1f}")
        if entries:
            header = (
                f"# The best trial of each lane's study (benchmarks/tune.py; journals in {_shown(out)}):\n"
                f"# the entry of hyperparams/{algo}.yml with the trial's parameters.\n"
            )
            (to / f"{algo}.yml").write_text(header + yaml.safe_dump(entries, sort_keys=False))
    for name in ZOO_TUNED_FILES:
        shutil.copyfile(ROOT / "hyperparams" / name, to / name)
    return written


def summary(out: Path, lanes: tuple[str, ...], budget: TuningBudget) -> str:
    """A markdown table per lane: each algorithm's trials (complete / pruned / failed), best value and parameters."""
    lines = [
        "# Fair tuning",
        "",
        f"RL-Zoo `-optimize`, the same budget for every study: {budget.trials} trials of {budget.timesteps} env "
        f"steps, TPE sampler (seed {budget.seed}; a resumed study goes on from the seed plus its trials), median "
        f"pruner, {budget.evaluations} evaluations of "
        f"{budget.eval_episodes} deterministic episodes per trial (`python benchmarks/tune.py run`).",
    ]
    for lane in lanes:
        lines += ["", f"## {lane}", "", "| algorithm | complete | pruned | failed | best value | best parameters |"]
        lines.append("|---|---|---|---|---|---|")
        for algo in TUNED_ALGOS:
            study = load_study(out, algo, lane)
            if study is None:
                lines.append(f"| {algo} | 0 | 0 | 0 | - | not run |")
                continue
            counts = {state: len(study.get_trials(deepcopy=False, states=(state,))) for state in TrialState}
            complete = counts[TrialState.COMPLETE]
            best = "-" if not complete else f"{study.best_value:.1f}"
            params = (
                "-"
                if not complete
                else ", ".join(f"{key}={_short(value)}" for key, value in study.best_trial.params.items())
            )
            row = [algo, complete, counts[TrialState.PRUNED], counts[TrialState.FAIL], best, params]
            lines.append("| " + " | ".join(str(cell) for cell in row) + " |")
    return "\n".join(lines) + "\n"


def _shown(path: Path) -> str:
    """A path relative to the repository where it is inside it (no machine's absolute path in written files)."""
    resolved = path.resolve()
    return resolved.relative_to(ROOT).as_posix() if resolved.is_relative_to(ROOT) else resolved.as_posix()


def _short(value: Any) -> str:
    return f"{value:.3g}" if isinstance(value, float) else str(value)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("command", choices=("run", "summary", "write"))
    parser.add_argument("--lanes", nargs="+", default=list(LANES))
    parser.add_argument("--algos", nargs="+", default=list(TUNED_ALGOS), choices=list(TUNED_ALGOS))
    parser.add_argument("--trials", type=int, default=TuningBudget.trials)
    parser.add_argument("--timesteps", type=int, default=TuningBudget.timesteps)
    parser.add_argument("--evaluations", type=int, default=TuningBudget.evaluations)
    parser.add_argument("--eval-episodes", type=int, default=TuningBudget.eval_episodes)
    parser.add_argument("--seed", type=int, default=TuningBudget.seed)
    parser.add_argument("--workers", type=int, default=2, help="studies run at once (one process, one thread each)")
    parser.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "results" / "tuning")
    parser.add_argument("--to", type=Path, default=None, help="write: folder of the zoo files")
    args = parser.parse_args(argv)
    if args.trials < 1 or args.timesteps < 1 or args.evaluations < 1 or args.eval_episodes < 1:
        parser.error("--trials, --timesteps, --evaluations and --eval-episodes must be >= 1")
    lanes = tuple(args.lanes)
    if args.command == "run":
        budget = TuningBudget(args.trials, args.timesteps, args.evaluations, args.eval_episodes, args.seed)
        args.out.mkdir(parents=True, exist_ok=True)
        check_budget(args.out, budget)
        jobs = [(algo, lane) for lane in lanes for algo in args.algos]
        with ThreadPoolExecutor(max_workers=args.workers) as pool:
            for line in pool.map(lambda job: run_study(job[0], job[1], budget, args.out), jobs):
                print(line, flush=True)
    else:
        budget = stored_budget(args.out)
    if args.command in ("run", "summary"):
        (args.out / "summary.md").write_text(summary(args.out, lanes, budget))
        print(f"wrote {args.out / 'summary.md'}")
    if args.command == "write":
        if args.to is None:
            parser.error("write needs --to FOLDER")
        for line in write_hyperparams(args.out, args.to, lanes):
            print(line)
    return 0


if __name__ == "__main__":
    sys.exit(main())
