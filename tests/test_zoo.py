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
from zoo_plugin.validation import EntrySource, HyperparameterError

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
    from rl_zoo3.utils import ALGOS

    zoo_plugin.register()
    path = REPO / "hyperparams" / f"{algo}.yml"
    entries = yaml.safe_load(path.read_text())
    assert set(ENV_IDS) <= set(entries), sorted(set(ENV_IDS) - set(entries))
    for env_id in ENV_IDS:
        entry = dict(entries[env_id])
        assert isinstance(entry["n_timesteps"], float) and entry["n_timesteps"] >= 1e5
        # Keys, then the constructor's own validation of the evaluated arguments
        resolved = zoo_plugin.resolve_entry(algo, entry, source=EntrySource(algo, str(path), env_id))
        assert resolved.algo_class is ALGOS[algo]
        # MetaWorld, and the fast lanes at RL-Zoo's tuned recurrent settings, normalise
        assert resolved.env.normalize is True and resolved.env.normalize_kwargs["gamma"] == entry["gamma"]
        if algo == "core":
            assert isinstance(entry["gate_kwargs"], dict)


# ------------------------------------------------------------------------------------------------- one path

# A zoo-style entry whose strings need the zoo's namespace: RMSpropTFLike is a name of rl_zoo3.exp_manager only
SHARED_POLICY_KWARGS = (
    "dict(ortho_init=False, activation_fn=nn.ReLU, lstm_hidden_size=64, net_arch=dict(pi=[64], vf=[64]), "
    "optimizer_class=RMSpropTFLike)"
)
SHARED_ENTRY: dict[str, Any] = {
    "n_timesteps": 1e5,
    "policy": "MlpLstmPolicy",
    "n_envs": 2,
    "n_steps": 64,
    "batch_size": 64,
    "gamma": 0.95,
    "learning_rate": "lin_0.001",
    "clip_range": 0.2,
    "normalize": "dict(norm_obs=True, norm_reward=False)",
    "env_kwargs": {"max_episode_steps": 50},
    "policy_kwargs": SHARED_POLICY_KWARGS,
}
CORE_ENTRY: dict[str, Any] = {
    **SHARED_ENTRY,
    "chunk_len": 32,
    "gate_kwargs": "dict(n_seeds=2, threshold_rule='adaptive')",
}
#: zoo algorithm -> (the entry, the sweep method that runs it)
SHARED_ENTRIES = {"core": (CORE_ENTRY, "core"), "ppo_lstm": (SHARED_ENTRY, "recurrent_ppo")}


def comparable(value: Any) -> Any:
    """Schedules (no __eq__) as their values along training; mappings recursively; anything else as it is."""
    if isinstance(value, dict):
        return {key: comparable(item) for key, item in value.items()}
    if callable(value) and not isinstance(value, type):
        return (type(value).__name__, [value(progress) for progress in (1.0, 0.5, 0.0)])
    return value


def zoo_manager(algo: str, config: Path) -> Any:
    """RL-Zoo's ExperimentManager as ``train --algo <algo> --env LANE -conf <config>`` builds it."""
    import argparse

    from rl_zoo3.exp_manager import ExperimentManager

    zoo_plugin.register()
    return ExperimentManager(argparse.Namespace(), algo, LANE, str(config.parent), config=str(config), verbose=0)


def sweep_run(method: str, folder: Path) -> Any:
    from sb3_core.evidence import sweep

    spec = sweep.SweepSpec.from_dict(
        {"suite": "smoke", "tasks": [LANE], "methods": [method], "seeds": 1, "hyperparams": str(folder)}
    )
    return spec.runs()[0]


def write_entry(folder: Path, algo: str, entry: dict[str, Any]) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"{algo}.yml"
    path.write_text(yaml.safe_dump({LANE: entry}))
    return path


@pytest.mark.parametrize("algo", SHARED_ENTRIES)
def test_zoo_and_sweep_build_the_same_model_arguments(algo: str, tmp_path: Path) -> None:
    """One entry, two paths: the zoo's ExperimentManager (our plugin for core, the zoo itself for ppo_lstm) and the
    sweep give the constructor the same arguments and build the same environments."""
    from rl_zoo3.exp_manager import RMSpropTFLike
    from torch import nn

    from sb3_core.evidence import sweep

    entry, method = SHARED_ENTRIES[algo]
    config = write_entry(tmp_path, algo, entry)
    manager = zoo_manager(algo, config)
    hyperparams, _ = manager.read_hyperparameters()
    zoo_kwargs, _, _, _ = manager._preprocess_hyperparams(hyperparams)

    resolved = sweep.resolve_run(sweep_run(method, tmp_path))
    assert resolved.algo_class is sweep.METHODS[method].algo_class
    assert comparable(resolved.kwargs) == comparable(zoo_kwargs)
    policy_kwargs = resolved.kwargs["policy_kwargs"]
    assert policy_kwargs["activation_fn"] is nn.ReLU and policy_kwargs["optimizer_class"] is RMSpropTFLike
    assert comparable(resolved.kwargs["learning_rate"]) == ("SimpleLinearSchedule", [0.001, 0.0005, 0.0])
    if algo == "core":
        assert resolved.kwargs["gate_kwargs"] == {"n_seeds": 2, "threshold_rule": "adaptive"}
    settings = resolved.env
    assert (settings.n_envs, settings.normalize) == (manager.n_envs, manager.normalize) == (2, True)
    assert (
        dict(settings.normalize_kwargs)
        == manager.normalize_kwargs
        == {"norm_obs": True, "norm_reward": False, "gamma": 0.95}
    )
    assert dict(settings.env_kwargs) == manager.env_kwargs == {"max_episode_steps": 50}
    assert settings.n_timesteps == manager.n_timesteps == 100_000


@pytest.mark.parametrize(
    "key, value, reason",
    [
        ("policy_kwargs", "dict(activation_fn=nn.Relu)", "cannot evaluate 'dict(activation_fn=nn.Relu)'"),
        ("policy_kwargs", "dict(lstm_hiden_size=64)", "did you mean 'lstm_hidden_size'"),
        ("gate_kwargs", "dict(n_seeds=2", "cannot evaluate"),
        ("learning_rate", "lin_fast", "a string must be a schedule 'lin_<initial value>'"),
    ],
)
def test_bad_entry_string_gives_one_error_naming_the_key_on_both_paths(
    key: str, value: str, reason: str, tmp_path: Path
) -> None:
    from sb3_core.evidence import sweep

    config = write_entry(tmp_path, "core", {**CORE_ENTRY, key: value})
    manager = zoo_manager("core", config)
    hyperparams, _ = manager.read_hyperparameters()
    with pytest.raises(HyperparameterError) as zoo_error:
        manager._preprocess_hyperparams(hyperparams)
    run = sweep_run("core", tmp_path)
    with pytest.raises(HyperparameterError) as sweep_error:
        sweep.resolve_run(run)
    assert zoo_error.value.key == sweep_error.value.key == key
    message = str(sweep_error.value)
    assert message == str(zoo_error.value)
    assert (
        message.startswith(f"bad hyperparameter '{key}' for core in {config}, entry '{LANE}': ") and reason in message
    )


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
    "policy_kwargs": 'policy_kwargs: "dict(activation_fn=nn.Relu)"',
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


def documented_commands() -> list[str]:
    """Short-budget ``train`` / ``enjoy`` commands of docs/zoo.md and the README (lines with ``-n`` up to 5000
    steps), in docs/zoo.md's order (train before enjoy and the continued run); the README's are a subset."""
    commands: list[str] = []
    for doc in (REPO / "docs" / "zoo.md", REPO / "README.md"):
        for line in doc.read_text().splitlines() if doc.is_file() else []:
            line = line.strip()
            for prefix in ("sb3-core-zoo ", "python -m zoo_plugin "):
                if not line.startswith(prefix) or line in commands:
                    continue
                words = shlex.split(line[len(prefix) :], comments=True)
                if words[0] in ("train", "enjoy") and "-n" in words and int(words[words.index("-n") + 1]) <= 5000:
                    commands.append(line)
    return commands


def test_documented_commands_work_as_written(tmp_path: Path) -> None:
    commands = documented_commands()
    # docs/zoo.md documents train, enjoy and continue (-i) for the three algorithms and the zoo's ppo_lstm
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
