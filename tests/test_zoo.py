"""RL-Zoo integration (``zoo_plugin``): registration, default hyperparameter files, fail-fast validation, Optuna
samplers, and end-to-end ``train`` / ``enjoy`` / ``-i`` / ``-optimize`` runs through ``python -m zoo_plugin`` in
subprocesses with tiny budgets (a few seconds each on 2 cores)."""

from __future__ import annotations

import glob
import math
import os
import re
import shlex
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import optuna
import pytest
import yaml

import zoo_plugin
from sb3_core.envs import ENV_IDS, FAST_LANE_IDS, METAWORLD_IDS
from zoo_plugin import samplers
from zoo_plugin.validation import EntrySource, HyperparameterError, check_constructor_values, check_entry_keys

REPO = Path(__file__).resolve().parent.parent
LANE = "sb3_core/PendulumNoVel-Shift-v0"
LANE_NAME = LANE.replace("/", "-")
OUR_ALGOS = ("core", "ppo_cvar", "trpo_u")
ALL_FILES = (*OUR_ALGOS, "ppo_lstm", "ppo")
TIMEOUT = 300


def run_zoo(*args: str, cwd: Path | None = None, timeout: float = TIMEOUT) -> subprocess.CompletedProcess[str]:
    """``python -m zoo_plugin <args>`` in a fresh interpreter (stdout and stderr captured)."""
    return subprocess.run(
        [sys.executable, "-m", "zoo_plugin", *args],
        cwd=cwd or REPO,
        capture_output=True,
        text=True,
        timeout=timeout,
        env={**os.environ, "PYTHONUNBUFFERED": "1"},
    )


def check_ok(result: subprocess.CompletedProcess[str]) -> str:
    """The combined output of a run that must have succeeded."""
    output = result.stdout + result.stderr
    assert result.returncode == 0, output[-4000:]
    return output


def train_args(algo: str, folder: Path, n: int = 2048) -> list[str]:
    return ["train", "--algo", algo, "--env", LANE, "-n", str(n), "-f", str(folder), "--seed", "1", "--eval-freq", "-1"]


def enjoy_args(algo: str, folder: Path, *extra: str) -> list[str]:
    return ["enjoy", "--algo", algo, "--env", LANE, "-f", str(folder), "-n", "200", "--no-render", *extra]


def saved_model(folder: Path, algo: str, run: int = 1) -> Path:
    return folder / algo / f"{LANE_NAME}_{run}" / f"{LANE_NAME}.zip"


@pytest.fixture(scope="module")
def trained(tmp_path_factory: pytest.TempPathFactory) -> Callable[[str], Path]:
    """Train an algorithm once per module with its default YAML entry (as the README does) -> the log folder."""
    folders: dict[str, Path] = {}

    def get(algo: str) -> Path:
        if algo not in folders:
            folder = tmp_path_factory.mktemp(f"zoo_{algo}")
            check_ok(run_zoo(*train_args(algo, folder)))
            folders[algo] = folder
        return folders[algo]

    return get


# ------------------------------------------------------------------------------------------------- registration


def test_register_is_idempotent_and_in_place() -> None:
    import rl_zoo3
    import rl_zoo3.hyperparams_opt as opt
    import rl_zoo3.utils as zoo_utils
    from rl_zoo3.exp_manager import ExperimentManager

    algos_before = zoo_utils.ALGOS
    init_before = None
    for _ in range(2):
        assert zoo_plugin.register() == sorted(OUR_ALGOS)
        init_before = init_before or ExperimentManager.__init__
        assert ExperimentManager.__init__ is init_before
    assert zoo_utils.ALGOS is algos_before is rl_zoo3.ALGOS
    import sb3_core

    assert zoo_utils.ALGOS["core"] is sb3_core.CORE
    assert zoo_utils.ALGOS["ppo_cvar"] is sb3_core.PPOCVaR
    assert zoo_utils.ALGOS["trpo_u"] is sb3_core.TRPOU
    assert {"ppo", "ppo_lstm", "trpo"} <= set(zoo_utils.ALGOS)
    assert opt.HYPERPARAMS_SAMPLER["core"] is samplers.sample_core_params
    assert opt.HYPERPARAMS_CONVERTER["trpo_u"] is samplers.convert_trpo_u_params
    import gymnasium as gym

    assert set(ENV_IDS) <= set(gym.registry)


def test_default_config_files() -> None:
    for algo in OUR_ALGOS:
        assert zoo_plugin.default_config(algo, "Pendulum-v1") == str(REPO / "hyperparams" / f"{algo}.yml")
    assert zoo_plugin.default_config("ppo_lstm", LANE) == str(REPO / "hyperparams" / "ppo_lstm.yml")
    assert zoo_plugin.default_config("ppo", METAWORLD_IDS[1]) == str(REPO / "hyperparams" / "ppo.yml")
    # The zoo's own files stay the default elsewhere
    assert zoo_plugin.default_config("ppo", "CartPole-v1") is None
    assert zoo_plugin.default_config("trpo", LANE) is None


def test_help_lists_our_algorithms() -> None:
    output = check_ok(run_zoo("train", "--help"))
    choices = re.search(r"--algo \{([^}]*)\}", output)
    assert choices is not None, output
    assert {"core", "ppo_cvar", "trpo_u", "ppo", "ppo_lstm", "trpo"} <= set(choices.group(1).split(","))
    assert "core" in check_ok(run_zoo("enjoy", "--help"))


def test_usage_errors() -> None:
    result = run_zoo("fly")
    assert result.returncode == 2 and "unknown command 'fly'" in result.stderr
    assert run_zoo().returncode == 2
    assert "plot_train" in check_ok(run_zoo("--help"))


# ------------------------------------------------------------------------------------------------- YAML files


@pytest.mark.parametrize("algo", ALL_FILES)
def test_yaml_covers_every_id_and_validates(algo: str) -> None:
    import rl_zoo3.exp_manager as exp_manager
    from rl_zoo3.utils import ALGOS, linear_schedule

    zoo_plugin.register()
    path = REPO / "hyperparams" / f"{algo}.yml"
    entries = yaml.safe_load(path.read_text())
    assert set(ENV_IDS) <= set(entries), sorted(set(ENV_IDS) - set(entries))
    algo_class = ALGOS[algo]
    for env_id in ENV_IDS:
        entry = dict(entries[env_id])
        source = EntrySource(algo, str(path), env_id)
        assert isinstance(entry["n_timesteps"], float) and entry["n_timesteps"] >= 1e5
        check_entry_keys(source, entry, algo_class, vars(exp_manager), n_timesteps_given=False)
        kwargs = {k: v for k, v in entry.items() if k not in zoo_plugin.ZOO_KEYS}
        if isinstance(kwargs.get("policy_kwargs"), str):
            kwargs["policy_kwargs"] = eval(kwargs["policy_kwargs"], vars(exp_manager))
        for key, value in list(kwargs.items()):
            if isinstance(value, str) and value.startswith("lin_"):  # as the zoo's _preprocess_schedules does
                kwargs[key] = linear_schedule(float(value[len("lin_") :]))
        check_constructor_values(source, kwargs, algo_class)
        # MetaWorld, and the fast lanes at RL-Zoo's tuned recurrent settings, normalise
        assert entry.get("normalize", False) is True
        if algo == "core":
            assert isinstance(entry["gate_kwargs"], dict)


# ------------------------------------------------------------------------------------------------- samplers


@pytest.mark.parametrize(
    "algo, sampler, converter",
    [
        ("core", samplers.sample_core_params, samplers.convert_core_params),
        ("ppo_cvar", samplers.sample_ppo_cvar_params, samplers.convert_ppo_cvar_params),
        ("trpo_u", samplers.sample_trpo_u_params, samplers.convert_trpo_u_params),
    ],
)
def test_samplers_give_valid_arguments(algo: str, sampler: Callable[..., dict[str, Any]], converter: Any) -> None:
    from rl_zoo3.utils import ALGOS

    zoo_plugin.register()
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    study = optuna.create_study(sampler=optuna.samplers.RandomSampler(seed=0))
    seen_rules = set()
    for _ in range(40):
        trial = study.ask()
        params = sampler(trial, 1, 4, {})
        chunk_len = params["chunk_len"]
        assert params["n_steps"] % chunk_len == 0
        assert params["batch_size"] % chunk_len == 0 and chunk_len <= params["batch_size"] <= params["n_steps"]
        assert 0 < params["gamma"] < 1 and 0 < params["gae_lambda"] < 1
        assert {"n_ensemble", "lstm_hidden_size", "net_arch"} <= set(params["policy_kwargs"])
        if algo == "core":
            assert {"target_kl", "cvar_alpha", "cvar_lambda", "uncertainty_coef", "gate_every", "monitor_mode"} <= set(
                params
            )
            seen_rules.add(params["gate_kwargs"]["threshold_rule"])
        # The constructor accepts them, and --trial-id rebuilds the same ones from the stored trial
        ALGOS[algo](params.pop("policy", "MlpLstmPolicy"), env=None, _init_setup_model=False, **params)
        assert converter(trial.params) == sampler(optuna.trial.FixedTrial(trial.params), 1, 4, {})
        study.tell(trial, 0.0)
    if algo == "core":
        assert seen_rules == {"anchored", "adaptive"}


# ------------------------------------------------------------------------------------------------- end to end


@pytest.mark.parametrize("algo", OUR_ALGOS)
def test_train_then_enjoy(algo: str, trained: Callable[[str], Path]) -> None:
    folder = trained(algo)
    assert saved_model(folder, algo).is_file()
    config = yaml.load((saved_model(folder, algo).parent / LANE_NAME / "config.yml").read_text(), Loader=yaml.Loader)
    assert dict(config)["policy"] == "MlpLstmPolicy"
    output = check_ok(run_zoo(*enjoy_args(algo, folder)))
    assert "Mean episode length: 200.00" in output


def test_continue_training(trained: Callable[[str], Path]) -> None:
    from sb3_core import CORE

    folder = trained("core")
    start = saved_model(folder, "core")
    # Gate settings given for the continued run take effect (SB3's load alone would leave a profile name string)
    output = check_ok(
        run_zoo(*train_args("core", folder, n=1024), "-i", str(start), "--hyperparams", "gate_profile:'paper'")
    )
    assert "Loading pretrained agent" in output
    model = CORE.load(saved_model(folder, "core", run=2))
    assert model.gate_profile.name == "paper" and model.gate_profile.n_seeds == 4
    assert model.gate_iteration >= 2  # the first run's iterations plus this run's, gate state carried over


def test_zoo_ppo_lstm_on_our_id(tmp_path: Path) -> None:
    output = check_ok(run_zoo(*train_args("ppo_lstm", tmp_path, n=1024)))
    assert f"Loading hyperparameters from: {REPO / 'hyperparams' / 'ppo_lstm.yml'}" in output
    assert saved_model(tmp_path, "ppo_lstm").is_file()
    check_ok(run_zoo(*enjoy_args("ppo_lstm", tmp_path)))


def test_gym_packages_and_subprocess_workers(tmp_path: Path) -> None:
    args = train_args("ppo_cvar", tmp_path, n=512)
    output = check_ok(
        run_zoo(*args, "--gym-packages", "sb3_core.envs", "--vec-env", "subproc", "--hyperparams", "n_steps:64")
    )
    assert "Saving to" in output and saved_model(tmp_path, "ppo_cvar").is_file()


def test_zoo_own_script_with_auto_registration(tmp_path: Path) -> None:
    """The zoo's own train script: ``--gym-packages zoo_plugin.auto`` makes our ppo.yml the default on our ids."""
    args = ["--algo", "ppo", "--env", LANE, "-n", "512", "-f", str(tmp_path), "--eval-freq", "-1", "--num-threads", "1"]
    result = subprocess.run(
        [sys.executable, "-m", "rl_zoo3.train", *args, "--gym-packages", "zoo_plugin.auto"],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=TIMEOUT,
    )
    output = check_ok(result)
    assert f"Loading hyperparameters from: {REPO / 'hyperparams' / 'ppo.yml'}" in output
    assert saved_model(tmp_path, "ppo").is_file()


BAD_ENTRIES = {
    "gate_kwags": "gate_kwags: {n_seeds: 2}",
    "cvar_alpha": "cvar_alpha: 2.0",
    "gate_kwargs": "gate_kwargs: {n_seeds: 0}",
    "n_steps": "n_steps: 100",
}


@pytest.mark.parametrize("key", BAD_ENTRIES)
def test_bad_hyperparameter_fails_fast(key: str, tmp_path: Path) -> None:
    conf = tmp_path / "bad.yml"
    conf.write_text(f"{LANE}:\n  n_timesteps: !!float 1e5\n  policy: 'MlpLstmPolicy'\n  {BAD_ENTRIES[key]}\n")
    start = time.monotonic()
    result = run_zoo("train", "--algo", "core", "--env", LANE, "-f", str(tmp_path), "-conf", str(conf), timeout=60)
    elapsed = time.monotonic() - start
    assert result.returncode == 2, result.stdout[-2000:] + result.stderr[-2000:]
    message = result.stderr.strip().splitlines()[-1]
    assert f"bad hyperparameter '{key}'" in message and str(conf) in message and f"entry '{LANE}'" in message
    assert "Traceback" not in result.stderr
    if key == "gate_kwags":
        assert "did you mean 'gate_kwargs'" in message
    # Nothing was built: no run folder, and well within the time of one training iteration
    assert not (tmp_path / "core").exists()
    assert elapsed < 30


def test_hyperparameter_error_names_command_line_keys() -> None:
    source = EntrySource("core", "core.yml", LANE, frozenset({"cvar_alpha"}))
    error = HyperparameterError(source, "cvar_alpha", "cvar_alpha must be in (0, 1], got 2.0")
    assert "given with --hyperparams" in str(error) and "core.yml" in str(error) and LANE in str(error)


def test_optimize_smoke(tmp_path: Path) -> None:
    args = ["train", "--algo", "core", "--env", LANE, "-f", str(tmp_path), "--seed", "3", "-optimize"]
    args += ["--n-trials", "2", "--n-jobs", "1", "-n", "2048", "--sampler", "random", "--pruner", "none"]
    args += ["--no-optim-plots", "--eval-episodes", "1", "--hyperparams", "n_envs:1"]
    output = check_ok(run_zoo(*args))
    assert "Number of finished trials:  2" in output
    reports = glob.glob(str(tmp_path / "core" / "report_*.csv"))
    assert len(reports) == 1
    import pandas as pd

    values = pd.read_csv(reports[0])["value"]
    assert len(values) == 2 and values.map(math.isfinite).all(), values.tolist()


@pytest.mark.parametrize("gate", [True, False])
def test_trial_callback_evaluates_core_at_the_end(gate: bool) -> None:
    """The gate's steps end CORE's training before the zoo's scheduled evaluation: one is added at the end."""
    import rl_zoo3.exp_manager as exp_manager
    from stable_baselines3.common.env_util import make_vec_env

    from sb3_core import CORE
    from zoo_plugin.callbacks import GateAwareTrialEvalCallback

    zoo_plugin.register()
    assert exp_manager.TrialEvalCallback is GateAwareTrialEvalCallback
    trial = optuna.create_study().ask()
    callback = GateAwareTrialEvalCallback(make_vec_env(LANE, 1), trial, n_eval_episodes=1, eval_freq=10_000)
    small = dict(n_steps=64, batch_size=64, n_epochs=1, gate_horizon=20, gate_kwargs={"n_seeds": 2}, seed=0)
    model = CORE("MlpLstmPolicy", LANE, gate=gate, **small)
    model.learn(128, callback=callback)
    assert callback.eval_idx == (1 if gate else 0)
    assert math.isfinite(callback.last_mean_reward) is gate


# ------------------------------------------------------------------------------------------------- README


def readme_commands() -> list[str]:
    """Short-budget ``train`` / ``enjoy`` commands of the README (lines with ``-n`` up to 5000 steps)."""
    readme = REPO / "README.md"
    commands = []
    for line in readme.read_text().splitlines() if readme.is_file() else []:
        line = line.strip()
        for prefix in ("sb3-core-zoo ", "python -m zoo_plugin "):
            if not line.startswith(prefix):
                continue
            words = shlex.split(line[len(prefix) :], comments=True)
            if words[0] in ("train", "enjoy") and "-n" in words and int(words[words.index("-n") + 1]) <= 5000:
                commands.append(line)
    return commands


def test_readme_commands_work_as_written(tmp_path: Path) -> None:
    commands = readme_commands()
    # The README documents train, enjoy and continue (-i) for the three algorithms and the zoo's ppo_lstm
    assert len(commands) >= 8, commands
    bin_dir = str(Path(sys.executable).parent)
    environment = {**os.environ, "PATH": bin_dir + os.pathsep + os.environ.get("PATH", "")}
    for command in commands:
        words = shlex.split(command, comments=True)
        if words[0] == "python":
            words[0] = sys.executable
        result = subprocess.run(words, cwd=tmp_path, capture_output=True, text=True, timeout=TIMEOUT, env=environment)
        assert result.returncode == 0, f"{command}\n{(result.stdout + result.stderr)[-3000:]}"


def test_fast_lanes_have_entries_in_every_file() -> None:
    for algo in ALL_FILES:
        entries = yaml.safe_load((REPO / "hyperparams" / f"{algo}.yml").read_text())
        for env_id in FAST_LANE_IDS:
            # One rollout layout for every method: RL-Zoo's tuned ppo_lstm settings of the lane
            assert entries[env_id]["n_envs"] == (4 if "Pendulum" in env_id else 8)
            assert entries[env_id]["gamma"] == (0.9 if "Pendulum" in env_id else 0.98)
