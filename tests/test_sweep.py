"""The sweep runner: spec validation, result files, resume after a kill, failed runs, both backends."""

from __future__ import annotations

import contextlib
import io
import json
import os
import signal
import subprocess
import sys
import time
import warnings
from pathlib import Path

import pytest
import yaml

from sb3_core.evidence import sweep
from sb3_core.evidence.sweep import SpecError, SweepSpec

TASK = "sb3_core/PendulumNoVel-Shift-v0"
# One rollout per run (4 envs x 256 steps), two held-out seeds, one preset: seconds per run
TINY = dict(suite="smoke", budget=512, eval_seeds=2, presets=["nominal"], seeds=1)


def tiny_spec(**fields) -> SweepSpec:
    return SweepSpec.from_dict({**TINY, **fields})


def write_spec(path, **fields) -> str:
    with open(path, "w", encoding="utf-8") as fh:
        yaml.safe_dump({**TINY, **fields}, fh)
    return str(path)


# ------------------------------------------------------------------------------------------------- the spec
def test_spec_fills_the_suites_defaults():
    spec = SweepSpec.from_dict({"suite": "fast"})
    suite = sweep.SUITES["fast"]
    assert spec.tasks == suite.tasks and spec.presets == suite.presets
    assert spec.seeds == tuple(range(suite.seeds)) and spec.budget == suite.budget
    assert spec.methods == tuple(sweep.METHODS)
    runs = spec.runs()
    assert len(runs) == len(suite.tasks) * suite.seeds * len(sweep.METHODS)
    assert len({r.run_id for r in runs}) == len(runs)
    # every run is evaluated on the same held-out seeds, away from the training seeds
    assert {r.eval_seeds for r in runs} == {tuple(range(sweep.EVAL_SEED_BASE, sweep.EVAL_SEED_BASE + 20))}


@pytest.mark.parametrize(
    "fields, match",
    [
        ({"suite": "fats"}, r"field 'suite': unknown suite 'fats' \(did you mean 'fast'\?\)"),
        ({"suite": "fast", "method": ["core"]}, r"field 'method': unknown field \(did you mean 'methods'\?\)"),
        ({"suite": "fast", "methods": ["core", "trpo"]}, r"field 'methods': unknown method 'trpo'"),
        ({"suite": "fast", "tasks": ["sb3_core/Pendulum-Shift-v0"]}, r"field 'tasks': unknown task"),
        ({"suite": "fast", "presets": ["extreme"]}, r"field 'presets': unknown preset 'extreme'"),
        ({"suite": "fast", "seeds": 0}, r"field 'seeds'"),
        ({"suite": "fast", "seeds": [1, 1]}, r"field 'seeds': seeds must be distinct"),
        ({"suite": "fast", "budget": -5}, r"field 'budget': must be an integer >= 1"),
        ({"suite": "fast", "overrides": {"cor": {}}}, r"field 'overrides': unknown method 'cor'"),
        ({"methods": ["core"]}, r"field 'suite' is required"),
    ],
)
def test_bad_spec_fails_fast_naming_the_field(fields, match):
    with pytest.raises(SpecError, match=match):
        SweepSpec.from_dict(fields, source="spec.yml")


def test_bad_hyperparameter_override_names_file_entry_and_key(tmp_path):
    spec = tiny_spec(methods=["core"], overrides={"core": {"gate_evry": 2}})
    with pytest.raises(SpecError, match=r"bad override 'gate_evry' of method 'core'.*did you mean 'gate_every'"):
        sweep.load_entry(spec.runs()[0])
    # the command refuses before running anything
    path = write_spec(tmp_path / "spec.yml", methods=["core"], overrides={"core": {"gate_evry": 2}})
    assert sweep.main([path, "--out", str(tmp_path / "out")]) == 2
    assert not (tmp_path / "out").exists()


def test_spec_file_errors(tmp_path):
    with pytest.raises(SpecError, match="sweep spec not found"):
        SweepSpec.from_file(tmp_path / "missing.yml")
    bad = tmp_path / "bad.yml"
    bad.write_text("suite: [fast\n")
    with pytest.raises(SpecError, match="not valid YAML"):
        SweepSpec.from_file(bad)


def test_a_relative_hyperparams_folder_is_read_beside_the_spec_file(tmp_path, monkeypatch):
    specs = tmp_path / "benchmarks" / "sweeps"
    specs.mkdir(parents=True)
    (tmp_path / "hyperparams" / "tuned").mkdir(parents=True)
    path = specs / "spec.yml"
    path.write_text("suite: smoke\nhyperparams: ../../hyperparams/tuned\n")
    # from a working directory where the relative path names nothing
    monkeypatch.chdir(specs.parent)
    assert SweepSpec.from_file(path).hyperparams == str(tmp_path / "hyperparams" / "tuned")
    path.write_text("suite: smoke\nhyperparams: nowhere\n")
    with pytest.raises(SpecError, match="field 'hyperparams': not a folder: 'nowhere'"):
        SweepSpec.from_file(path)


def test_ablation_entries_switch_what_they_name():
    spec = tiny_spec(methods=list(sweep.ABLATIONS))
    entries = {run.method: sweep.load_entry(run) for run in spec.runs()}
    assert entries["core"]["policy"] == "MlpLstmPolicy" and entries["core"].get("gate", True) is True
    assert entries["core_no_gate"]["gate"] is False
    assert entries["core_no_robust"]["robust"] is False
    assert entries["core_no_history"]["policy"] == "MlpPolicy"
    assert entries["core_no_history_no_gate"]["policy"] == "MlpPolicy"
    assert entries["core_no_history_no_gate"]["gate"] is False


# --------------------------------------------------------------------------------------------- running it
def test_sweep_writes_one_complete_result_per_run_and_resumes(tmp_path, monkeypatch):
    # A copy of the tree without git names its commit this way; the workers inherit it
    monkeypatch.setenv("SB3_CORE_COMMIT", "c0ffee" * 6 + "c0ff")
    spec = tiny_spec(methods=["core", "ppo"])
    out = tmp_path / "results"
    report = sweep.run_sweep(spec, out, workers=2, stream=open(os.devnull, "w"))
    assert sorted(report.ok) == ["PendulumNoVel__core__seed0", "PendulumNoVel__ppo__seed0"] and not report.failed

    core = json.loads((out / "runs" / "PendulumNoVel__core__seed0.json").read_text())
    assert core["status"] == "ok" and core["algo"] == "CORE" and core["task"] == TASK
    steps = core["env_steps"]
    # The paired gate judges on the training rollouts: no env step of its own
    # One rollout of the lane's entry (4 envs x 1024 steps) covers the 512-step budget
    assert steps["total"] == steps["train"] + steps["gate"] and steps["gate"] == 0 and steps["train"] == 4096
    assert core["eval"]["seeds"] == [sweep.EVAL_SEED_BASE, sweep.EVAL_SEED_BASE + 1]
    returns = core["eval"]["presets"]["nominal"]["returns"]
    assert core["mean_return"] == pytest.approx(sum(returns) / 2)
    assert core["config"]["policy"] == "MlpLstmPolicy" and core["versions"]["stable_baselines3"]
    assert core["versions"]["sb3_core_commit"] == "c0ffee" * 6 + "c0ff"  # the commit the run's code came from
    assert sum(core["gate_counts"].values()) == len((out / core["gate_log"]).read_text().splitlines())
    ppo = json.loads((out / "runs" / "PendulumNoVel__ppo__seed0.json").read_text())
    assert ppo["env_steps"]["gate"] == 0 and ppo["gate_log"] is None and ppo["gate_counts"] is None
    # The final policies are kept beside the results (their checkpoint folders are gone), and a kept policy,
    # loaded with its normalisation statistics, scores the record's held-out returns again
    assert core["model"] == "models/PendulumNoVel__core__seed0.zip" and (out / core["model"]).is_file()
    assert ppo["model"] == "models/PendulumNoVel__ppo__seed0.zip"
    assert not list((out / "checkpoints").glob("*/*"))
    _assert_kept_model_scores_its_record(out, ppo)
    assert yaml.safe_load((out / "spec.yaml").read_text())["methods"] == ["core", "ppo"]

    # Same command again: nothing to do, finished files untouched
    mtime = os.stat(out / "runs" / "PendulumNoVel__ppo__seed0.json").st_mtime_ns
    again = sweep.run_sweep(spec, out, workers=2, stream=open(os.devnull, "w"))
    assert again.skipped == 2 and not again.ok
    assert os.stat(out / "runs" / "PendulumNoVel__ppo__seed0.json").st_mtime_ns == mtime
    # A torn result (a crash of an older writer, a disk error) is redone
    (out / "runs" / "PendulumNoVel__ppo__seed0.json").write_text('{"schema": 1, "run_')
    redo = sweep.run_sweep(spec, out, workers=1, stream=open(os.devnull, "w"))
    assert redo.ok == ["PendulumNoVel__ppo__seed0"]
    assert json.loads((out / "runs" / "PendulumNoVel__ppo__seed0.json").read_text())["eval"] == ppo["eval"]


def _assert_kept_model_scores_its_record(out, record) -> None:
    from stable_baselines3 import PPO
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import VecNormalize

    from sb3_core import matched_evaluate

    model = PPO.load(out / record["model"], device="cpu")
    stats = out / "models" / f"{record['run_id']}.vecnormalize.pkl"
    normalizer = None
    if stats.is_file():
        normalize = VecNormalize.load(str(stats), make_vec_env(TASK, n_envs=1))
        normalize.training = False
        normalizer = normalize.normalize_obs
    (episodes,) = matched_evaluate(
        model,
        TASK,
        record["eval"]["seeds"],
        deterministic=True,
        obs_normalizer=normalizer,
        env_kwargs={"preset": "nominal"},
    )
    assert episodes.returns.tolist() == pytest.approx(record["eval"]["presets"]["nominal"]["returns"])


def test_resuming_into_another_sweeps_folder_is_refused(tmp_path):
    sweep.run_sweep(tiny_spec(methods=["ppo"]), tmp_path, workers=1, stream=open(os.devnull, "w"))
    with pytest.raises(SpecError, match="budget=512.*use another results folder"):
        sweep.run_sweep(tiny_spec(methods=["ppo"], budget=1024), tmp_path, workers=1)


def test_a_no_gate_run_is_not_refused_for_the_gate_pace_it_ran_with(tmp_path):
    (run,) = tiny_spec(methods=["core_no_gate"]).runs()
    config = sweep._json_safe(sweep.resolve_run(run).hyperparams)
    assert config["gate"] is False and config["gate_every"] == 1
    # trained before the ablation pinned gate_every (at an entry's 2): without a gate the pace has no effect
    sweep._check_same_config(run, {"status": "ok", "config": {**config, "gate_every": 2}}, str(tmp_path))
    with pytest.raises(SpecError, match="n_epochs"):
        sweep._check_same_config(run, {"status": "ok", "config": {**config, "n_epochs": 99}}, str(tmp_path))
    (gated,) = tiny_spec(methods=["core"]).runs()
    gated_config = sweep._json_safe(sweep.resolve_run(gated).hyperparams)
    with pytest.raises(SpecError, match="gate_every"):
        sweep._check_same_config(gated, {"status": "ok", "config": {**gated_config, "gate_every": 2}}, str(tmp_path))


def test_a_results_folder_resumes_from_another_copy_of_the_checkout(tmp_path, monkeypatch):
    # Two copies of a checkout (a clone, a snapshot), each with its own hyperparams/tuned
    first, second = tmp_path / "first", tmp_path / "second"
    for checkout in (first, second):
        (checkout / "hyperparams" / "tuned").mkdir(parents=True)
    results = tmp_path / "results"
    results.mkdir()
    spec_path = str(results / "spec.yaml")

    monkeypatch.setattr(sweep, "_checkout", lambda: first)
    spec = tiny_spec(hyperparams=str(first / "hyperparams" / "tuned"))
    record = spec.to_record()
    assert record["hyperparams"] == "hyperparams/tuned"  # spec.yaml names no path of the machine
    Path(spec_path).write_text(yaml.safe_dump(record, sort_keys=False))

    monkeypatch.setattr(sweep, "_checkout", lambda: second)
    from sb3_core.evidence.evaluate import sweep_spec

    assert sweep_spec(str(results)).hyperparams == str(second / "hyperparams" / "tuned")
    sweep._check_same_spec(tiny_spec(hyperparams=str(second / "hyperparams" / "tuned")), spec_path)
    monkeypatch.chdir(second / "hyperparams")  # the record's relative folder is not read from the working directory
    sweep._check_same_spec(tiny_spec(hyperparams=str(second / "hyperparams" / "tuned")), spec_path)
    (second / "other").mkdir()
    with pytest.raises(SpecError, match="hyperparams='hyperparams/tuned', the spec says 'other'"):
        sweep._check_same_spec(tiny_spec(hyperparams=str(second / "other")), spec_path)
    outside = tmp_path / "outside"
    outside.mkdir()
    with pytest.raises(SpecError, match="use another results folder"):
        sweep._check_same_spec(tiny_spec(hyperparams=str(outside)), spec_path)
    assert tiny_spec(hyperparams=str(outside)).to_record()["hyperparams"] == str(outside)


def _swept_with_a_copy_of(algo: str, tmp_path) -> tuple[SweepSpec, Path, Path]:
    """A tiny sweep of ``algo`` run on a copy of its hyperparameter file: the spec, the copy and the results."""
    import shutil

    from zoo_plugin.registration import hyperparams_dir

    hyperparams = tmp_path / "hyperparams"
    hyperparams.mkdir()
    shutil.copy(os.path.join(hyperparams_dir(), f"{algo}.yml"), hyperparams / f"{algo}.yml")
    spec = tiny_spec(methods=[algo], hyperparams=str(hyperparams))
    out = tmp_path / "out"
    sweep.run_sweep(spec, out, workers=1, stream=open(os.devnull, "w"))
    return spec, hyperparams / f"{algo}.yml", out


def test_resuming_after_the_hyperparameter_file_changed_is_refused(tmp_path):
    spec, path, out = _swept_with_a_copy_of("ppo", tmp_path)
    entries = yaml.safe_load(path.read_text())
    trained_with = entries[TASK]["learning_rate"]
    entries[TASK]["learning_rate"] = "lin_3e-4"
    path.write_text(yaml.safe_dump(entries))
    # The spec is the same, so only the runs' own records can tell the two settings apart
    with pytest.raises(SpecError, match=rf"learning_rate: {trained_with!r} -> 'lin_3e-4'.*use another results folder"):
        sweep.run_sweep(spec, out, workers=1, stream=open(os.devnull, "w"))


def test_failed_run_is_recorded_with_its_traceback_and_the_sweep_goes_on(tmp_path):
    spec = tiny_spec(
        methods=["core", "ppo"], overrides={"core": {"gate_mode": "separate", "gate_env": "sb3_core/NoSuchEnv-v0"}}
    )
    report = sweep.run_sweep(spec, tmp_path, workers=2, stream=open(os.devnull, "w"))
    assert report.failed == ["PendulumNoVel__core__seed0"] and report.ok == ["PendulumNoVel__ppo__seed0"]
    failed = json.loads((tmp_path / "runs" / "PendulumNoVel__core__seed0.json").read_text())
    assert failed["status"] == "failed"
    assert "NoSuchEnv" in failed["error"]["message"] and "Traceback" in failed["error"]["traceback"]
    # kept on resume unless asked
    assert sweep.run_sweep(spec, tmp_path, workers=1, stream=open(os.devnull, "w")).skipped == 2


def _die(run, results_dir):  # a worker killed by the OS (out of memory, a signal): no Python exception
    os._exit(3)


def test_worker_that_dies_is_recorded_as_failed(tmp_path):
    runs = tiny_spec(methods=["ppo"]).runs()
    report = sweep.SweepReport(str(tmp_path), total=1, skipped=0)
    progress = sweep._Progress(1, 0, 1, open(os.devnull, "w"))
    sweep._run_local(runs, str(tmp_path), 1, progress, report, target=_die)
    record = json.loads((tmp_path / "runs" / f"{runs[0].run_id}.json").read_text())
    assert record["status"] == "failed" and record["error"]["type"] == "WorkerDied"
    assert "exited with code 3" in record["error"]["message"]


_SWEEP_OF_ONE_SLEEPING_RUN = """
import json, os, sys, time
from sb3_core.evidence import sweep

def sleep_forever(run, folder):
    # folder: the results folder (local pool) or the run's checkpoint folder inside it (Ray)
    results_dir = folder if os.path.isdir(os.path.join(folder, "runs")) else os.path.dirname(os.path.dirname(folder))
    with open(os.path.join(results_dir, "worker.pid"), "w") as fh:
        fh.write(str(os.getpid()))
    time.sleep(600)

if __name__ == "__main__":
    backend, results_dir, spec = sys.argv[1], sys.argv[2], json.loads(sys.argv[3])
    os.makedirs(os.path.join(results_dir, "runs"))
    runs = sweep.SweepSpec.from_dict(spec).runs()
    report = sweep.SweepReport(results_dir, total=1, skipped=0)
    progress = sweep._Progress(1, 0, 1, open(os.devnull, "w"))
    if backend == "local":
        sweep._run_local(runs, results_dir, 1, progress, report, target=sleep_forever)
    else:
        sweep._run_ray(runs, results_dir, 1, None, progress, report, task=sleep_forever)
"""


def _process_exists(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    return True


@pytest.mark.parametrize("backend", ["local", "ray"])
def test_terminated_sweep_stops_its_workers(tmp_path, backend):
    # kill (SIGTERM) on the sweep alone, as a scheduler stops a job: a worker left running would go on training
    # beside the runs of a resumed sweep
    if backend == "ray":
        pytest.importorskip("ray")
    (tmp_path / "sweep_of_one.py").write_text(_SWEEP_OF_ONE_SLEEPING_RUN)
    spec = json.dumps({**TINY, "methods": ["ppo"]})
    process = subprocess.Popen([sys.executable, str(tmp_path / "sweep_of_one.py"), backend, str(tmp_path), spec])
    pid_file = tmp_path / "worker.pid"
    deadline = time.time() + 120
    while not (pid_file.is_file() and pid_file.read_text()) and time.time() < deadline:
        time.sleep(0.1)
    assert pid_file.is_file(), "the worker did not start in 120 s"
    worker = int(pid_file.read_text())
    process.send_signal(signal.SIGTERM)
    try:
        assert process.wait(timeout=60) == 128 + signal.SIGTERM
        # A local worker is the sweep's child, reaped before the sweep exits; a Ray worker is the raylet's, gone
        # once Ray has shut down (it may take the kernel a moment to reap it)
        deadline = time.time() + 30
        while _process_exists(worker) and time.time() < deadline:
            time.sleep(0.1)
        assert not _process_exists(worker)
    finally:
        with contextlib.suppress(ProcessLookupError):
            os.kill(worker, signal.SIGKILL)


def test_killed_sweep_resumes_without_redoing_finished_runs(tmp_path):
    spec_path = write_spec(tmp_path / "spec.yml", methods=["ppo"], seeds=4)
    out = tmp_path / "out"
    command = [sys.executable, "-m", "sb3_core.evidence", "sweep", spec_path, "--out", str(out), "--workers", "1"]
    process = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)

    def finished_runs() -> list[str]:
        return sorted(p.name for p in (out / "runs").glob("*.json")) if (out / "runs").is_dir() else []

    try:
        deadline = time.time() + 120
        while not finished_runs() and time.time() < deadline:
            time.sleep(0.2)
        finished = finished_runs()
        assert finished, "no run finished in 120 s"
    finally:
        os.killpg(process.pid, signal.SIGKILL)  # the sweep and its worker, mid-run
        process.wait()
    mtimes = {name: os.stat(out / "runs" / name).st_mtime_ns for name in finished}
    done = subprocess.run(command, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert f"{len(finished)} finished before" in done.stdout
    assert len(list((out / "runs").glob("*.json"))) == 4
    assert all(os.stat(out / "runs" / name).st_mtime_ns == t for name, t in mtimes.items())
    assert not list((out / "runs").glob(".*.tmp"))  # a write the kill interrupted leaves no temporary file behind


# RecurrentPPO at RL-Zoo's pendulum entry collects 4096 steps per iteration: 64 per env here, for a few iterations
KILLED_SWEEPS = {
    "core": dict(budget=8000),
    "recurrent_ppo": dict(budget=2560, overrides={"recurrent_ppo": {"n_steps": 64, "batch_size": 64, "n_epochs": 2}}),
}


@pytest.mark.parametrize("method", sorted(KILLED_SWEEPS))
def test_killed_sweep_continues_a_run_from_its_checkpoint_exactly(method, tmp_path):
    """Pendulum episodes are pickled with the checkpoint: the resumed run equals the uninterrupted one, for CORE
    and for a baseline of another library (sb3-contrib's RecurrentPPO)."""
    fields = dict(methods=[method], checkpoint_every=1, **KILLED_SWEEPS[method])
    run_id = f"PendulumNoVel__{method}__seed0"
    reference = sweep.run_sweep(tiny_spec(**fields), tmp_path / "reference", workers=1, stream=open(os.devnull, "w"))
    assert reference.ok == [run_id]

    out = tmp_path / "killed"
    command = [sys.executable, "-m", "sb3_core.evidence", "sweep", write_spec(tmp_path / "spec.yml", **fields)]
    command += ["--out", str(out), "--workers", "1"]
    checkpoints = out / "checkpoints" / run_id
    process = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    try:
        deadline = time.time() + 120
        while time.time() < deadline and not (checkpoints.is_dir() and list(checkpoints.glob("checkpoint_*"))):
            time.sleep(0.05)
        assert list(checkpoints.glob("checkpoint_*")), "no checkpoint in 120 s"
    finally:
        os.killpg(process.pid, signal.SIGKILL)
        process.wait()
    assert not (out / "runs" / f"{run_id}.json").exists(), "the run finished before the kill"
    done = subprocess.run(command, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr

    resumed = json.loads((out / "runs" / f"{run_id}.json").read_text())
    expected = json.loads((tmp_path / "reference" / "runs" / f"{run_id}.json").read_text())
    assert 0 < resumed["resumed_from"] < fields["budget"] and expected["resumed_from"] is None
    assert resumed["eval"] == expected["eval"] and resumed["env_steps"] == expected["env_steps"]
    assert resumed["gate_counts"] == expected["gate_counts"] and resumed["curve"] == expected["curve"]
    if method == "core":
        log = f"runs/{run_id}.gate.jsonl"
        assert (out / log).read_text() == (tmp_path / "reference" / log).read_text()
    assert not checkpoints.exists()  # removed once the result is written


def test_ray_backend_writes_the_same_results_as_the_local_pool(tmp_path):
    pytest.importorskip("ray")
    spec = tiny_spec(methods=["core", "ppo"])
    local = sweep.run_sweep(spec, tmp_path / "local", workers=2, stream=open(os.devnull, "w"))
    ray_report = sweep.run_sweep(spec, tmp_path / "ray", backend="ray", workers=2, stream=open(os.devnull, "w"))
    assert sorted(ray_report.ok) == sorted(local.ok)
    for run_id in local.ok:
        a = json.loads((tmp_path / "local" / "runs" / f"{run_id}.json").read_text())
        b = json.loads((tmp_path / "ray" / "runs" / f"{run_id}.json").read_text())
        assert a["eval"] == b["eval"] and a["env_steps"] == b["env_steps"] and a["config"] == b["config"]
    log = "runs/PendulumNoVel__core__seed0.gate.jsonl"
    assert (tmp_path / "ray" / log).read_text() == (tmp_path / "local" / log).read_text()


def test_select_runs_keeps_the_named_methods_and_seeds_and_refuses_unknown_ones():
    runs = tiny_spec(methods=["core", "ppo"], seeds=3).runs()
    assert [r.run_id for r in sweep.select_runs(runs, ["ppo"], [0, 2])] == [
        "PendulumNoVel__ppo__seed0",
        "PendulumNoVel__ppo__seed2",
    ]
    assert sweep.select_runs(runs) == runs
    with pytest.raises(ValueError, match=r"no method \['trpo_u'\]; it has \['core', 'ppo'\]"):
        sweep.select_runs(runs, ["trpo_u"])
    with pytest.raises(ValueError, match=r"no seed \[7\]; it has \[0, 1, 2\]"):
        sweep.select_runs(runs, None, [1, 7])


def test_a_selection_runs_only_its_runs_and_keeps_the_whole_spec_in_the_folder(tmp_path, capsys):
    path = write_spec(tmp_path / "spec.yml", methods=["core", "ppo"], seeds=2)
    out = tmp_path / "out"
    assert sweep.main([path, "--out", str(out), "--methods", "ppo", "--seeds", "1", "--dry-run"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines == [
        "PendulumNoVel__ppo__seed1  to do",
        f"1 runs: 0 done, 0 failed, 1 to do (0 from a checkpoint); results in {out}",
    ]
    assert sweep.main([path, "--out", str(out), "--methods", "trpo_u"]) == 2
    assert "the spec has no method ['trpo_u']" in capsys.readouterr().err

    report = sweep.run_sweep(
        SweepSpec.from_file(path), out, workers=1, stream=io.StringIO(), methods=["ppo"], seeds=[1]
    )
    assert report.ok == ["PendulumNoVel__ppo__seed1"] and report.total == 1
    assert sorted(p.name for p in (out / "runs").glob("*.json")) == ["PendulumNoVel__ppo__seed1.json"]
    # spec.yaml is the spec, not the selection: the rest of the sweep resumes into the folder
    assert yaml.safe_load((out / "spec.yaml").read_text()) == SweepSpec.from_file(path).to_record()


def test_cli_dry_run_lists_each_runs_state_in_the_results_folder(tmp_path, capsys):
    path = write_spec(tmp_path / "spec.yml", methods=["core", "ppo"], seeds=2)
    out = tmp_path / "out"
    assert sweep.main([path, "--out", str(out), "--dry-run"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[-1] == f"4 runs: 0 done, 0 failed, 4 to do (0 from a checkpoint); results in {out}"
    assert lines[0].split() == ["PendulumNoVel__core__seed0", "to", "do"]

    runs = {run.run_id: run for run in SweepSpec.from_file(path).runs()}
    sweep.write_result(
        out, {**sweep._new_record(runs["PendulumNoVel__core__seed0"]), "status": "ok", "mean_return": -812.34}
    )
    sweep.write_result(
        out, {**sweep._new_record(runs["PendulumNoVel__ppo__seed0"]), "error": {"type": "ValueError", "message": "x"}}
    )
    (Path(sweep.checkpoint_path(out, "PendulumNoVel__core__seed1")) / "checkpoint_000000002048").mkdir(parents=True)
    assert sweep.main([path, "--out", str(out), "--dry-run"]) == 0
    states = {line.split()[0]: " ".join(line.split()[1:]) for line in capsys.readouterr().out.splitlines()[:-1]}
    assert states == {
        "PendulumNoVel__core__seed0": "done, mean return -812.3",
        "PendulumNoVel__ppo__seed0": "failed, ValueError",
        "PendulumNoVel__core__seed1": "to do, resumes from a checkpoint at 2048 env steps",
        "PendulumNoVel__ppo__seed1": "to do",
    }
    # nothing ran and nothing was written: a dry run leaves the folder as it was
    assert not (out / "spec.yaml").exists()

    # A finished run the sweep would refuse (trained with other hyperparameters) is reported as such, and the dry
    # run fails as the sweep would
    record = sweep.read_result(sweep.result_path(out, "PendulumNoVel__core__seed0"))
    config = sweep._json_safe(sweep.resolve_run(runs["PendulumNoVel__core__seed0"]).hyperparams)
    sweep.write_result(out, {**record, "config": {**config, "n_epochs": 99}})
    assert sweep.main([path, "--out", str(out), "--dry-run"]) == 2
    captured = capsys.readouterr()
    states = {line.split()[0]: " ".join(line.split()[1:]) for line in captured.out.splitlines()[:-1]}
    expected = f"refused, trained with other hyperparameters (n_epochs: 99 -> {config['n_epochs']!r})"
    assert states["PendulumNoVel__core__seed0"] == expected
    assert captured.out.splitlines()[-1].startswith("4 runs: 0 done, 1 failed, 2 to do")
    assert "1 finished runs were trained with other hyperparameters" in captured.err

    # A folder of another sweep (here another budget) is refused by the dry run as by the sweep
    record = SweepSpec.from_file(path).to_record()
    (out / "spec.yaml").write_text(yaml.safe_dump({**record, "budget": record["budget"] + 1}, sort_keys=False))
    assert sweep.main([path, "--out", str(out), "--dry-run"]) == 2
    assert "this folder holds a sweep with budget=" in capsys.readouterr().err


def test_evidence_cli_lists_commands(capsys):
    from sb3_core.evidence.__main__ import main

    assert main([]) == 0 and "sweep SPEC" in capsys.readouterr().out
    assert main(["plot"]) == 2


# ------------------------------------------------------------------------------------ entry -> run details
def _folder_with_entry(folder, algo: str, **values) -> str:
    """A hyperparameter folder whose ``<algo>.yml`` is the repository's entry of TASK with ``values`` set."""
    from zoo_plugin import hyperparams_dir

    entry = yaml.safe_load((hyperparams_dir() / f"{algo}.yml").read_text())[TASK]
    folder.mkdir(parents=True, exist_ok=True)
    (folder / f"{algo}.yml").write_text(yaml.safe_dump({TASK: {**entry, **values}}))
    return str(folder)


def test_final_evaluation_uses_the_entrys_env_kwargs_with_the_sweeps_preset(tmp_path, monkeypatch):
    import sb3_core

    # The entry shortens the episodes (200 steps otherwise) and trains under another preset
    folder = _folder_with_entry(tmp_path / "hp", "ppo", env_kwargs={"max_episode_steps": 50, "preset": "severe"})
    (run,) = tiny_spec(methods=["ppo"], hyperparams=folder).runs()
    seen = []
    evaluate = sb3_core.matched_evaluate

    def spy(*args, **kwargs):
        seen.append(kwargs["env_kwargs"])
        return evaluate(*args, **kwargs)

    monkeypatch.setattr(sb3_core, "matched_evaluate", spy)
    record = sweep.execute_run(run)
    assert record["status"] == "ok", record["error"]
    # The sweep's preset wins over the entry's, the entry's other env kwargs reach the evaluation envs
    assert seen == [{"max_episode_steps": 50, "preset": "nominal"}]
    assert record["eval"]["presets"]["nominal"]["lengths"] == [50, 50]
    assert record["config"]["env_kwargs"] == {"max_episode_steps": 50, "preset": "severe"}


def test_checkpoint_warnings_of_a_run_are_shown_and_recorded(tmp_path):
    """A damaged checkpoint is skipped with a CheckpointWarning: the caller sees it, the result file lists it."""
    from sb3_core.common.checkpoints import CheckpointWarning

    spec = tiny_spec(methods=["ppo_cvar"])
    (run,) = spec.runs()
    damaged = tmp_path / "checkpoints" / "checkpoint_000000004096"
    damaged.mkdir(parents=True)  # no manifest: the run starts over
    filters = list(warnings.filters)
    with pytest.warns(CheckpointWarning, match="skipping damaged checkpoint"):
        record = sweep.execute_run(run, str(tmp_path / "checkpoints"))
    assert warnings.filters == filters  # the run's filters do not leak into the caller's
    assert record["status"] == "ok" and record["resumed_from"] is None
    (caught,) = [w for w in record["warnings"] if w["category"].endswith(".CheckpointWarning")]
    assert caught["category"] == "sb3_core.common.checkpoints.CheckpointWarning" and caught["count"] == 1
    assert "skipping damaged checkpoint" in caught["message"]

    # A sweep's worker process: in the run's result file and in the progress line
    out = tmp_path / "sweep"
    (out / "checkpoints" / run.run_id / damaged.name).mkdir(parents=True)
    progress = io.StringIO()
    report = sweep.run_sweep(spec, out, workers=1, stream=progress)
    assert report.ok == [run.run_id]
    saved = json.loads((out / "runs" / f"{run.run_id}.json").read_text())
    assert [w["category"] for w in saved["warnings"]] == ["sb3_core.common.checkpoints.CheckpointWarning"]
    assert "1 warning(s), first sb3_core.common.checkpoints.CheckpointWarning: skipping damaged" in progress.getvalue()


def test_code_commit_is_the_checkouts_head_or_empty_outside_one(tmp_path, monkeypatch):
    import subprocess

    monkeypatch.delenv("SB3_CORE_COMMIT", raising=False)
    repo = tmp_path / "repo"
    repo.mkdir()
    git = ["git", "-c", "user.name=t", "-c", "user.email=t@example.com"]
    subprocess.run([*git, "init", "-q"], cwd=repo, check=True)
    (repo / "f.txt").write_text("x")
    subprocess.run([*git, "add", "f.txt"], cwd=repo, check=True)
    subprocess.run([*git, "commit", "-q", "-m", "one"], cwd=repo, check=True)
    head = subprocess.run(["git", "rev-parse", "HEAD"], cwd=repo, capture_output=True, text=True, check=True)
    assert sweep.code_commit(str(repo)) == head.stdout.strip() and len(head.stdout.strip()) == 40
    outside = tmp_path / "plain"
    outside.mkdir()
    monkeypatch.setenv("GIT_CEILING_DIRECTORIES", str(tmp_path))  # no checkout above it counts either
    assert sweep.code_commit(str(outside)) == ""
    monkeypatch.setenv("SB3_CORE_COMMIT", "abc")
    assert sweep.code_commit(str(repo)) == "abc"


def test_a_key_the_entry_gains_at_its_default_keeps_the_runs_and_another_value_is_refused(tmp_path):
    spec, path, out = _swept_with_a_copy_of("core", tmp_path)
    entries = yaml.safe_load(path.read_text())
    assert "gate_every" not in entries[TASK]
    # CORE's default pace: the runs trained with it, so resuming skips them
    entries[TASK]["gate_every"] = 1
    path.write_text(yaml.safe_dump(entries))
    report = sweep.run_sweep(spec, out, workers=1, stream=open(os.devnull, "w"))
    assert report.skipped == len(spec.runs()) and not report.ok
    entries[TASK]["gate_every"] = 3
    path.write_text(yaml.safe_dump(entries))
    with pytest.raises(SpecError, match=r"gate_every: unset \(the default 1\) -> 3.*use another results folder"):
        sweep.run_sweep(spec, out, workers=1, stream=open(os.devnull, "w"))
