"""Resuming a run from its checkpoints equals the uninterrupted run (CPU, same seed), also after a SIGKILL.

The SIGKILL test runs three processes: an uninterrupted run, a run killed right after its k-th checkpoint
(mid-rollout, mid-episode), and a fresh process that resumes it to the same total. This file is also the
worker script of those processes (``python tests/test_resume.py <mode> ...``).
"""

from __future__ import annotations

import json
import os
import pathlib
import signal
import subprocess
import sys
import threading
import time
import warnings

import numpy as np
import pytest
import torch as th
from sb3_contrib import RecurrentPPO
from stable_baselines3 import PPO
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import VecNormalize

import sb3_core.envs  # noqa: F401  (registers the ids)
from sb3_core import CORE, TRPOU, GateLogCallback, PPOCVaR, RunCheckpointCallback, latest_good_checkpoint, resume
from sb3_core.common.base import CheckpointError
from sb3_core.common.callbacks import read_gate_log
from sb3_core.common.checkpoints import CheckpointWarning, list_checkpoints

LANE = "sb3_core/PendulumNoVel-Shift-v0"
N_ENVS = 2
# CORE: 128 rollout steps + 2 policies x 2 seeds x 20 gate steps = 208 steps per iteration
CORE_ITERATION = N_ENVS * 64 + 80
CORE_TOTAL = 10 * CORE_ITERATION
KILL_AFTER_CHECKPOINTS = 3


def make_env(wrapper: str = "none"):
    env = make_vec_env(LANE, n_envs=N_ENVS, seed=0)
    return VecNormalize(env, gamma=0.9) if wrapper == "vecnormalize" else env


def make_model(cls, env, **core_kwargs):
    baseline = dict(n_steps=64, batch_size=64, n_epochs=2, seed=0)
    if cls is PPO:
        return PPO("MlpPolicy", env, **baseline, policy_kwargs=dict(net_arch=[16]), **core_kwargs)
    if cls is RecurrentPPO:
        return RecurrentPPO("MlpLstmPolicy", env, **baseline, policy_kwargs=dict(lstm_hidden_size=16, net_arch=[16]))
    kwargs = dict(n_steps=64, batch_size=64, seed=0, policy_kwargs=dict(rnn_hidden_size=16, net_arch=[16]))
    if cls is CORE:
        kwargs.update(
            {"n_epochs": 2, "gate_horizon": 20, "gate_kwargs": dict(n_seeds=2), "gate_env": LANE, **core_kwargs}
        )
    elif cls is PPOCVaR:
        kwargs.update(n_epochs=2)
    return cls("MlpLstmPolicy", env, **kwargs)


def parameters(model) -> dict[str, th.Tensor]:
    return {name: value.detach().clone() for name, value in model.policy.state_dict().items()}


def assert_bit_identical(a: dict[str, th.Tensor], b: dict[str, th.Tensor]) -> None:
    assert a.keys() == b.keys()
    different = [name for name in a if not th.equal(a[name], b[name])]
    assert not different, f"parameters differ: {different}"


# ---------------------------------------------------------------------------------------------------------------------
# The worker processes
# ---------------------------------------------------------------------------------------------------------------------


def worker(mode: str, folder: str, log: str, out: str) -> None:
    th.set_num_threads(1)
    env = make_env()
    if mode == "full":
        model = make_model(CORE, env)
        model.learn(CORE_TOTAL, callback=GateLogCallback(log))
    elif mode == "train":
        model = make_model(CORE, env)
        model.learn(CORE_TOTAL, callback=[RunCheckpointCallback(folder), GateLogCallback(log)])
    else:
        model = resume(CORE, folder, env)
        print(f"resumed at {model.num_timesteps}", flush=True)
        model.learn(
            CORE_TOTAL - model.num_timesteps,
            callback=[RunCheckpointCallback(folder), GateLogCallback(log, resume=True)],
            reset_num_timesteps=False,
        )
    th.save(parameters(model), out)


def _spawn(mode: str, tmp_path: pathlib.Path, name: str) -> subprocess.Popen:
    args = [sys.executable, __file__, mode, str(tmp_path / "ckpt"), str(tmp_path / f"{name}.jsonl")]
    args.append(str(tmp_path / f"{name}.pt"))
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    return subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=env)


def test_resume_after_sigkill_equals_the_uninterrupted_run(tmp_path) -> None:
    full = _spawn("full", tmp_path, "full")
    killed = _spawn("train", tmp_path, "run")
    deadline = time.monotonic() + 120
    while len(list_checkpoints(tmp_path / "ckpt")) < KILL_AFTER_CHECKPOINTS:
        assert killed.poll() is None, f"the run ended before it could be killed:\n{killed.communicate()[0]}"
        assert time.monotonic() < deadline, "no checkpoint appeared"
        time.sleep(0.005)
    os.kill(killed.pid, signal.SIGKILL)
    assert killed.wait(timeout=30) == -signal.SIGKILL
    assert not (tmp_path / "run.pt").exists()

    resumed = subprocess.run(
        [sys.executable, __file__, "resume", str(tmp_path / "ckpt"), str(tmp_path / "run.jsonl")]
        + [str(tmp_path / "run.pt")],
        capture_output=True,
        text=True,
        timeout=120,
        env={**os.environ, "OMP_NUM_THREADS": "1"},
    )
    assert resumed.returncode == 0, resumed.stdout + resumed.stderr
    resumed_at = int(resumed.stdout.split("resumed at ")[1].split()[0])
    assert 0 < resumed_at < CORE_TOTAL  # it did continue a run killed mid-way
    assert full.wait(timeout=120) == 0, full.communicate()[0]

    assert_bit_identical(th.load(tmp_path / "full.pt"), th.load(tmp_path / "run.pt"))
    full_log, run_log = read_gate_log(tmp_path / "full.jsonl"), read_gate_log(tmp_path / "run.jsonl")
    assert [r["decision"] for r in run_log] == [r["decision"] for r in full_log]
    # One record per decision, none repeated by the resume (the final decision shares the last iteration)
    decisions = [(r["iteration"], r["final"]) for r in run_log]
    assert run_log and decisions == sorted({(r["iteration"], r["final"]) for r in full_log})
    assert run_log[-1]["final"]  # the uninterrupted run's final decision, decided again after the resume
    assert run_log == full_log  # every score, threshold, seed and counter of every decision


# ---------------------------------------------------------------------------------------------------------------------
# In one process: checkpoint at iteration k, load, continue
# ---------------------------------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "cls, wrapper, core_kwargs",
    [
        (PPOCVaR, "none", {}),
        (TRPOU, "none", {}),
        (PPOCVaR, "vecnormalize", {}),
        (CORE, "vecnormalize", {}),
        # Whole 200-step pair episodes in 64-step rollouts: the checkpoint falls inside a window, where the
        # incumbent and the frozen candidate act from recurrent states of their own
        (CORE, "none", {"gate_horizon": None}),
        # Replayed pairs: the incumbent's record travels with the checkpoint
        (CORE, "none", {"gate_pairing": "replay"}),
        # The sweep's baselines: SB3's PPO with gSDE, whose rollout noise is drawn before the checkpoint is
        # written (one draw per rollout, or every 4 steps as well), and RecurrentPPO, whose load() resets its
        # LSTM states
        (PPO, "vecnormalize", {"use_sde": True}),
        (PPO, "none", {"use_sde": True, "sde_sample_freq": 4}),
        (RecurrentPPO, "none", {}),
    ],
)
def test_continuing_from_a_checkpoint_equals_the_uninterrupted_run(cls, wrapper, core_kwargs, tmp_path) -> None:
    total = 6 * (CORE_ITERATION if cls is CORE else N_ENVS * 64)
    uninterrupted = make_model(cls, make_env(wrapper), **core_kwargs)
    uninterrupted.learn(total)
    checkpointed = make_model(cls, make_env(wrapper), **core_kwargs)
    checkpointed.learn(total, callback=RunCheckpointCallback(tmp_path))
    assert_bit_identical(parameters(checkpointed), parameters(uninterrupted))  # saving changes nothing

    checkpoint = list_checkpoints(tmp_path)[3]  # after the 3rd iteration (newest first: 6, 5, 4, 3, ...)
    env = make_env(wrapper)
    model = resume(cls, checkpoint, env)
    assert model.num_timesteps == int(checkpoint.name.split("_")[1]) < total
    if "gate_horizon" in core_kwargs:
        assert model._acting_pi_states is not None and model._pairs.n_complete < model.gate_profile.n_seeds
    if core_kwargs.get("gate_pairing") == "replay":
        assert model._pairs._record, "no record to replay at the checkpoint"
    model.learn(total - model.num_timesteps, reset_num_timesteps=False)
    assert model.num_timesteps == uninterrupted.num_timesteps
    assert_bit_identical(parameters(model), parameters(uninterrupted))
    # SB3's policies have one optimiser; sb3_core's a second for the critic
    for name in [n for n in ("optimizer", "critic_optimizer") if hasattr(uninterrupted.policy, n)]:
        mine, theirs = getattr(model.policy, name).state_dict(), getattr(uninterrupted.policy, name).state_dict()
        for key, entry in theirs["state"].items():
            for field, value in entry.items():
                assert th.equal(th.as_tensor(mine["state"][key][field]), th.as_tensor(value)), (name, key, field)
    if wrapper == "vecnormalize":
        assert isinstance(env, VecNormalize)
        assert env is model.get_vec_normalize_env()
        np.testing.assert_array_equal(env.obs_rms.mean, uninterrupted.get_vec_normalize_env().obs_rms.mean)
        assert (tmp_path / checkpoint.name / "vecnormalize.pkl").exists()


# ---------------------------------------------------------------------------------------------------------------------
# Damaged checkpoints, pruning, environments that cannot be saved
# ---------------------------------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def three_checkpoints(tmp_path_factory) -> pathlib.Path:
    folder = tmp_path_factory.mktemp("ckpt")
    make_model(PPOCVaR, make_env()).learn(3 * N_ENVS * 64, callback=RunCheckpointCallback(folder))
    return folder


def _copy(folder: pathlib.Path, tmp_path: pathlib.Path) -> pathlib.Path:
    import shutil

    return pathlib.Path(shutil.copytree(folder, tmp_path / "ckpt"))


@pytest.mark.parametrize("damaged_file", ["model.zip", "run_state.pkl", "manifest.json"])
def test_resume_falls_back_past_a_damaged_checkpoint_and_says_so(three_checkpoints, tmp_path, damaged_file) -> None:
    folder = _copy(three_checkpoints, tmp_path)
    newest, older = list_checkpoints(folder)[:2]
    data = (newest / damaged_file).read_bytes()
    (newest / damaged_file).write_bytes(data[: len(data) // 2])
    pattern = f"skipping damaged checkpoint.*{newest.name}/{damaged_file}"
    with pytest.warns(CheckpointWarning, match=pattern):
        assert latest_good_checkpoint(folder) == older
    with pytest.warns(CheckpointWarning) as record:
        model = resume(PPOCVaR, folder, make_env())
    messages = [str(w.message) for w in record]
    assert any(f"{newest.name}/{damaged_file}" in m for m in messages), messages
    assert any(f"resuming from the older checkpoint {older}" in m for m in messages), messages
    assert model.num_timesteps == 2 * N_ENVS * 64


def test_resume_with_no_loadable_checkpoint_names_what_it_tried(three_checkpoints, tmp_path) -> None:
    folder = _copy(three_checkpoints, tmp_path)
    for checkpoint in list_checkpoints(folder):
        (checkpoint / "model.zip").write_bytes(b"garbage")
    with pytest.warns(CheckpointWarning), pytest.raises(CheckpointError, match="(?s)no loadable checkpoint.*model.zip"):
        resume(PPOCVaR, folder, make_env())
    with pytest.raises(CheckpointError, match=r"no loadable checkpoint in .*empty \(none found\)"):
        resume(PPOCVaR, tmp_path / "empty", make_env())


def test_a_corrupted_file_that_matches_its_manifest_still_gives_a_checkpoint_error(three_checkpoints, tmp_path):
    # Damage the manifest's record too: only loading can tell
    folder = _copy(three_checkpoints, tmp_path)
    newest = list_checkpoints(folder)[0]
    (newest / "model.zip").write_bytes(b"not a zip file" * 10)
    manifest = json.loads((newest / "manifest.json").read_text())
    import hashlib

    manifest["files"]["model.zip"] = {"size": 140, "sha256": hashlib.sha256(b"not a zip file" * 10).hexdigest()}
    (newest / "manifest.json").write_text(json.dumps(manifest))
    with pytest.warns(CheckpointWarning) as record:
        model = resume(PPOCVaR, folder, make_env())
    assert "model.zip: the checkpoint is truncated or corrupted" in str(record[0].message)
    assert model.num_timesteps == 2 * N_ENVS * 64


def test_keep_prunes_old_checkpoints_and_a_killed_save_leaves_no_trace(tmp_path) -> None:
    (tmp_path / ".checkpoint_000000000128.4242.tmp").mkdir(parents=True)  # a save killed half-way
    make_model(PPOCVaR, make_env()).learn(4 * N_ENVS * 64, callback=RunCheckpointCallback(tmp_path, keep=2))
    assert sorted(p.name for p in tmp_path.iterdir()) == ["checkpoint_000000000384", "checkpoint_000000000512"]
    with pytest.raises(ValueError, match="keep must be >= 1"):
        RunCheckpointCallback(tmp_path, keep=0)
    with pytest.raises(ValueError, match="save_freq must be >= 1"):
        RunCheckpointCallback(tmp_path, save_freq=0)


@pytest.mark.parametrize("cls", [PPOCVaR, RecurrentPPO])
def test_an_env_that_cannot_be_saved_restarts_its_episodes_with_a_warning(cls, tmp_path) -> None:
    env = make_env()
    env.envs[0].unwrapped.lock = threading.Lock()  # cannot be pickled, as open files or renderers cannot
    model = make_model(cls, env)
    model.learn(2 * N_ENVS * 64, callback=RunCheckpointCallback(tmp_path))
    with pytest.warns(CheckpointWarning, match="environment was not saved .*cannot be pickled.*episodes restart"):
        resumed = resume(cls, tmp_path, make_env())
    assert resumed._last_obs is None  # learn() resets the env, and the recurrent states with it
    if cls is RecurrentPPO:
        assert all(not s.any() for part in resumed._last_lstm_states for s in part)
        assert any(s.any() for part in model._last_lstm_states for s in part)  # mid-episode when saved
    else:
        assert resumed._last_rnn_states is None
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        resumed.learn(N_ENVS * 64, reset_num_timesteps=False)
    assert resumed.num_timesteps == 3 * N_ENVS * 64


def test_resume_refuses_an_env_built_differently(tmp_path) -> None:
    make_model(PPOCVaR, make_env("vecnormalize")).learn(N_ENVS * 64, callback=RunCheckpointCallback(tmp_path))
    with pytest.raises(ValueError, match="was saved with VecNormalize statistics: wrap the env in VecNormalize"):
        resume(PPOCVaR, tmp_path, make_env())
    make_model(PPOCVaR, make_env()).learn(N_ENVS * 64, callback=RunCheckpointCallback(tmp_path / "plain"))
    with pytest.raises(ValueError, match="environment was DummyVecEnv, the env given is VecNormalize -> DummyVecEnv"):
        resume(PPOCVaR, tmp_path / "plain", make_env("vecnormalize"))


# ---------------------------------------------------------------------------------------------------------------------
# The gate log across a kill
# ---------------------------------------------------------------------------------------------------------------------


def _write_log(path: pathlib.Path, iterations: int, torn: bool) -> list[dict]:
    rows = [{"iteration": i, "decision": "promote"} for i in range(1, iterations + 1)]
    text = "".join(json.dumps(row) + "\n" for row in rows)
    torn_line = '{"iteration": ' + str(iterations + 1) + ', "deci'
    path.write_text(text + (torn_line if torn else ""))
    return rows


def test_read_gate_log_skips_a_torn_last_line_and_says_so(tmp_path) -> None:
    path = tmp_path / "gate.jsonl"
    rows = _write_log(path, 3, torn=True)
    with pytest.warns(UserWarning, match=r"gate.jsonl: skipped a torn last line .*'\{\"iteration\": 4, \"deci'"):
        assert read_gate_log(path) == rows
    path.write_text('{"iteration": 1}\n{"broken\n{"iteration": 3}\n')
    with pytest.raises(json.JSONDecodeError):
        read_gate_log(path)  # a bad line in the middle is not a torn tail


def test_gate_log_callback_repairs_the_log_it_appends_to(tmp_path) -> None:
    path = tmp_path / "gate.jsonl"
    rows = _write_log(path, 3, torn=True)
    # The separate gate decides after every update: one record per iteration
    model = make_model(CORE, make_env(), gate_mode="separate")
    with pytest.warns(UserWarning, match="removed a torn last line"):
        model.learn(CORE_ITERATION, callback=GateLogCallback(path, append=True))
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # valid JSONL again: no torn line to skip
        log = read_gate_log(path)
    assert log[:3] == rows and len(log) == 4 and log[3]["iteration"] == 1


def test_gate_log_callback_on_resume_drops_the_records_the_run_redoes(tmp_path) -> None:
    path = tmp_path / "gate.jsonl"
    _write_log(path, 5, torn=True)
    model = make_model(CORE, make_env())
    model.gate_iteration = 2  # as if resumed from the checkpoint after iteration 2
    callback = GateLogCallback(path, resume=True)
    callback.init_callback(model)
    with pytest.warns(UserWarning) as record:
        callback.on_training_start({}, {})
    callback.on_training_end()
    assert [json.loads(line)["iteration"] for line in path.read_text().splitlines()] == [1, 2]
    messages = " ".join(str(w.message) for w in record)
    assert "removed a torn last line" in messages and "removed 3 record(s) after iteration 2" in messages


if __name__ == "__main__":
    worker(*sys.argv[1:])
