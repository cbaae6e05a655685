"""benchmarks/episode_cuts.py: a no-gate sweep run whose episodes are cut at random, as the paired gate cuts them."""

import json
import re

import pytest
import yaml
from benchmark_scripts import load_benchmark

from sb3_core.evidence import sweep
from sb3_core.evidence.report import load_runs

# One rollout of the pendulum lane's entry (4 envs x 1024 steps), two held-out seeds: seconds per run
TINY = dict(suite="smoke", budget=512, eval_seeds=2, presets=["nominal"], seeds=1, methods=["core_no_gate", "core"])


@pytest.fixture(scope="module")
def episode_cuts():
    return load_benchmark("episode_cuts")


@pytest.fixture
def spec_path(tmp_path):
    path = tmp_path / "spec.yml"
    path.write_text(yaml.safe_dump(TINY))
    return str(path)


def test_cut_summary_by_hand(episode_cuts):
    counts = {"ended": 3, "ended_steps": 600, "cut": 4, "cut_steps": 200}
    assert episode_cuts.cut_summary(counts, 375.0) == {
        "cut_every": 375.0,
        "ended_by_env": 3,
        "cut": 4,
        "mean_cut_length": 50.0,  # 200 / 4
        "cut_step_share": 0.25,  # 200 / (600 + 200)
    }
    assert episode_cuts.cut_summary({}, 2.0)["mean_cut_length"] is None


def test_a_cut_run_is_a_sweep_record_with_its_cuts(episode_cuts, spec_path, tmp_path):
    out = tmp_path / "cuts"
    assert episode_cuts.main([spec_path, "--seeds", "0", "--cut-every", "50", "--out", str(out)]) == 0
    record = json.loads((out / "runs" / "PendulumNoVel__core_no_gate__seed0.json").read_text())
    assert record["status"] == "ok" and record["algo"] == "CutEpisodesCORE" and record["method"] == "core_no_gate"
    cuts = record["episode_cuts"]
    # About 1023 / 50 cut steps of the one rollout, each cutting the 4 envs' episodes (200 steps long: none ends
    # at a cut step); every counted step is in an episode that ended or was cut, or in the 4 still running
    assert cuts["cut"] > 0 and cuts["cut"] % 4 == 0
    assert cuts["mean_cut_length"] < 50 * 2
    assert load_runs(out).ok[0]["run_id"] == record["run_id"]  # the report's loader reads it
    # A finished run is not run again
    assert episode_cuts.main([spec_path, "--seeds", "0", "--cut-every", "50", "--out", str(out)]) == 0


def test_never_cutting_repeats_the_sweeps_run(episode_cuts, spec_path, tmp_path):
    (run,) = [r for r in sweep.SweepSpec.from_file(spec_path).runs() if r.method == "core_no_gate"]
    plain = sweep.execute_run(run, str(tmp_path / "plain"))
    episode_cuts.CutEpisodesCORE.cut_every = float("inf")
    uncut = sweep.execute_run(run, str(tmp_path / "uncut"), algo_class=episode_cuts.CutEpisodesCORE)
    assert uncut["status"] == plain["status"] == "ok"
    assert uncut["eval"] == plain["eval"] and uncut["curve"] == plain["curve"]
    assert episode_cuts.CutEpisodesCORE.last_counts["cut"] == 0


def test_bad_input_is_refused(episode_cuts, spec_path, tmp_path, capsys):
    out = str(tmp_path / "cuts")
    for argv, message in [
        (["--seeds", "0", "--cut-every", "1"], "--cut-every is the mean number of rollout steps between cuts"),
        (["--seeds", "5", "--cut-every", "50"], r"no run of core_no_gate with seed\(s\) \[5\]"),
        (["--seeds", "0", "--cut-every", "50", "--method", "core"], "not a no-gate CORE method"),
        (["--seeds", "0", "--cut-every", "50", "--method", "nope"], "has no method 'nope'"),
    ]:
        with pytest.raises(SystemExit) as exit_info:
            episode_cuts.main([spec_path, *argv, "--out", out])
        assert exit_info.value.code == 2
        assert re.search(message, capsys.readouterr().err)


def test_a_stand_in_must_subclass_the_entrys_algorithm(spec_path, tmp_path):
    from sb3_core import PPOCVaR

    (run,) = [r for r in sweep.SweepSpec.from_file(spec_path).runs() if r.method == "core_no_gate"]
    record = sweep.execute_run(run, None, algo_class=PPOCVaR)
    assert record["status"] == "failed" and "must subclass" in record["error"]["message"]


def test_the_cut_learner_refuses_a_gate(episode_cuts, spec_path):
    (run,) = [r for r in sweep.SweepSpec.from_file(spec_path).runs() if r.method == "core"]
    record = sweep.execute_run(run, None, algo_class=episode_cuts.CutEpisodesCORE)
    assert record["status"] == "failed" and "build it with gate=False" in record["error"]["message"]
