"""benchmarks/tune.py: one budget for every study, resume after a kill, and zoo files the zoo reads back."""

import pathlib

import optuna
import pytest
import yaml
from benchmark_scripts import load_benchmark
from optuna.trial import TrialState

LANE = "sb3_core/PendulumNoVel-Shift-v0"


@pytest.fixture(scope="module")
def tune():
    return load_benchmark("tune")


def _new_study(tune, out: pathlib.Path, algo: str = "core") -> optuna.Study:
    return optuna.create_study(
        study_name=tune.study_name(algo, LANE),
        storage=tune._storage(tune.journal_path(out, algo, LANE)),
        direction="maximize",
    )


def test_every_algorithm_gets_the_same_zoo_arguments_but_its_name(tune, tmp_path: pathlib.Path) -> None:
    budget = tune.TuningBudget(trials=7, timesteps=5000, evaluations=2, eval_episodes=3, seed=4)
    core = tune.zoo_arguments("core", LANE, budget, tmp_path)
    trpo = tune.zoo_arguments("trpo_u", LANE, budget, tmp_path)
    differing = [(a, b) for a, b in zip(core, trpo, strict=True) if a != b]
    # --algo, --storage and --study-name name the algorithm; nothing else differs
    assert [a for a, _ in differing] == [
        "core",
        str(tune.journal_path(tmp_path, "core", LANE)),
        tune.study_name("core", LANE),
    ]
    assert core[core.index("--max-total-trials") + 1] == "7" and core[core.index("-n") + 1] == "5000"
    assert core[core.index("--n-evaluations") + 1] == "2" and core[core.index("--eval-episodes") + 1] == "3"
    assert core[core.index("--seed") + 1] == "4" and "-optimize" in core
    # A resumed study must not redraw its first trials: its sampler goes on from the seed plus the trials it holds
    resumed = tune.zoo_arguments("core", LANE, budget, tmp_path, trials_before=5)
    assert resumed[resumed.index("--seed") + 1] == "9"


def test_stale_running_trials_are_failed_and_not_counted(tune, tmp_path: pathlib.Path) -> None:
    study = _new_study(tune, tmp_path)
    study.tell(study.ask(), 1.0)
    pruned = study.ask()
    study.tell(pruned, state=TrialState.PRUNED)
    study.ask()  # a trial whose process was killed: it stays RUNNING in the journal
    stored = tune.load_study(tmp_path, "core", LANE)
    assert tune.trials_done(stored) == 2
    assert tune.fail_stale_trials(stored) == 1
    reloaded = tune.load_study(tmp_path, "core", LANE)
    states = [trial.state for trial in reloaded.trials]
    assert states == [TrialState.COMPLETE, TrialState.PRUNED, TrialState.FAIL]
    assert tune.trials_done(reloaded) == 2 and tune.fail_stale_trials(reloaded) == 0


def test_a_different_budget_is_refused(tune, tmp_path: pathlib.Path) -> None:
    tune.check_budget(tmp_path, tune.TuningBudget(trials=3))
    tune.check_budget(tmp_path, tune.TuningBudget(trials=3))  # the same budget resumes
    with pytest.raises(SystemExit, match="was tuned with"):
        tune.check_budget(tmp_path, tune.TuningBudget(trials=4))
    assert tune.stored_budget(tmp_path) == tune.TuningBudget(trials=3)
    with pytest.raises(SystemExit, match="holds no tuning"):
        tune.stored_budget(tmp_path / "other")


def test_tuned_entry_is_the_file_entry_with_the_converted_trial(tune) -> None:
    base = {"n_envs": 4, "n_steps": 1024, "gamma": 0.9, "policy_kwargs": "dict(ortho_init=False)", "use_sde": True}
    params = {"n_steps_pow": 9, "one_minus_gamma": 0.25, "net_arch": "tiny", "activation_fn": "relu"}
    params["policy_kwargs.lstm_hidden_size"] = 32
    params["gate_kwargs.n_seeds"] = 2
    entry = tune.tuned_entry(base, "core", params)
    assert entry["n_steps"] == 512 and entry["gamma"] == pytest.approx(0.75)
    assert entry["n_envs"] == 4 and entry["use_sde"] is True  # keys the trial did not sample stay
    # As in the zoo's objective, a sampled policy_kwargs replaces the file's; written as the expression it evaluates
    assert entry["policy_kwargs"] == "dict(net_arch=dict(pi=[64], vf=[64]), activation_fn=nn.ReLU, lstm_hidden_size=32)"
    assert entry["gate_kwargs"] == {"n_seeds": 2}
    with pytest.raises(ValueError, match="no expression"):
        tune._python_expression(dict)


def test_tuning_resumes_and_writes_a_folder_the_zoo_reads(tune, tmp_path: pathlib.Path) -> None:
    budget = tune.TuningBudget(trials=2, timesteps=512, evaluations=1, eval_episodes=1, seed=0)
    args = ["--lanes", LANE, "--algos", "core", "--trials", "2", "--timesteps", "512", "--evaluations", "1"]
    args += ["--eval-episodes", "1", "--out", str(tmp_path / "tuning")]
    # A killed run left one trial running: the resume fails it and runs the budget's two
    (tmp_path / "tuning").mkdir()
    _new_study(tune, tmp_path / "tuning").ask()
    tune.check_budget(tmp_path / "tuning", budget)
    assert tune.main(["run", *args]) == 0
    study = tune.load_study(tmp_path / "tuning", "core", LANE)
    assert tune.trials_done(study) == 2
    assert [trial.state for trial in study.trials][0] == TrialState.FAIL
    summary = (tmp_path / "tuning" / "summary.md").read_text()
    assert "| core | " in summary and "| ppo_cvar | 0 | 0 | 0 | - | not run |" in summary
    assert tune.main(["write", "--lanes", LANE, "--out", str(tmp_path / "tuning"), "--to", str(tmp_path / "hp")]) == 0
    written = yaml.safe_load((tmp_path / "hp" / "core.yml").read_text())
    assert list(written) == [LANE]
    assert {path.name for path in (tmp_path / "hp").iterdir()} == {"core.yml", "ppo.yml", "ppo_lstm.yml"}

    # The written entry trains through the zoo's own parsing
    from zoo_plugin.__main__ import main as zoo_main

    conf = str(tmp_path / "hp" / "core.yml")
    logs = str(tmp_path / "logs")
    assert zoo_main(
        ["train", "--algo", "core", "--env", LANE, "-conf", conf, "-n", "256", "-f", logs, "--eval-freq", "-1"]
    ) in (0, None)
