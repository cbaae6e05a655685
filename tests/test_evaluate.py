"""``python -m sb3_core.evidence evaluate``: a sweep's kept policies scored on more held-out seeds."""

from __future__ import annotations

import json
import math
import os

import pytest
import yaml

from sb3_core.evidence import evaluate, sweep
from sb3_core.evidence.sweep import SpecError, SweepSpec

# One rollout per run, two held-out seeds, one preset (as test_sweep's tiny sweep)
TINY = dict(suite="smoke", budget=512, eval_seeds=2, presets=["nominal"], seeds=1)


@pytest.fixture(scope="module")
def swept(tmp_path_factory):
    out = tmp_path_factory.mktemp("sweep")
    sweep.run_sweep(
        SweepSpec.from_dict({**TINY, "methods": ["core", "ppo"]}), out, workers=2, stream=open(os.devnull, "w")
    )
    return out


def _record(folder, run_id: str) -> dict:
    return json.loads((folder / "runs" / f"{run_id}.json").read_text())


def test_kept_policies_score_their_own_seeds_again_and_more(swept, tmp_path):
    out = tmp_path / "eval3"
    scored = evaluate.evaluate_results(str(swept), str(out), eval_seeds=3, stream=open(os.devnull, "w"))
    assert sorted(scored) == ["PendulumNoVel__core__seed0", "PendulumNoVel__ppo__seed0"]
    assert yaml.safe_load((out / "spec.yaml").read_text())["eval_seeds"] == 3
    for run_id in scored:
        before, after = _record(swept, run_id), _record(out, run_id)
        old, new = before["eval"]["presets"]["nominal"]["returns"], after["eval"]["presets"]["nominal"]["returns"]
        # the held-out seeds are a prefix-stable sequence and the policy is deterministic: the sweep's two seeds
        # score as before, and a third is added
        assert len(new) == 3 and new[:2] == pytest.approx(old)
        assert after["eval"]["seeds"] == [sweep.EVAL_SEED_BASE + i for i in range(3)]
        assert after["mean_return"] == pytest.approx(sum(new) / 3)
        assert after["evaluated_from"] == {"results": str(swept), "eval_seeds": 2}
        assert after["config"] == before["config"] and after["curve"] == before["curve"]
    # CORE's gate log travels with its record, so the report reads the new folder as it reads the sweep's
    core = _record(out, "PendulumNoVel__core__seed0")
    assert (out / core["gate_log"]).read_text() == (swept / core["gate_log"]).read_text()
    # the same command resumes: nothing left to score
    assert evaluate.evaluate_results(str(swept), str(out), eval_seeds=3, stream=open(os.devnull, "w")) == []


def test_bad_requests_are_refused_naming_what_is_wrong(swept, tmp_path):
    with pytest.raises(SpecError, match="another folder than the sweep's"):
        evaluate.evaluate_results(str(swept), str(swept), eval_seeds=3)
    with pytest.raises(SpecError, match="--eval-seeds must be an integer >= 1"):
        evaluate.evaluate_results(str(swept), str(tmp_path / "x"), eval_seeds=0)
    with pytest.raises(SpecError, match="holds no sweep"):
        evaluate.evaluate_results(str(tmp_path), str(tmp_path / "x"), eval_seeds=3)
    # an evaluation folder of another size is not mixed into
    evaluate.evaluate_results(str(swept), str(tmp_path / "eval3"), eval_seeds=3, stream=open(os.devnull, "w"))
    with pytest.raises(SpecError, match="eval_seeds=3.*use another results folder"):
        evaluate.evaluate_results(str(swept), str(tmp_path / "eval3"), eval_seeds=4)
    # the command line gives the error and exit code 2
    assert evaluate.main([str(swept), "--eval-seeds", "3", "--out", str(swept)]) == 2


def test_runs_without_a_kept_model_are_listed_and_left_out(swept, tmp_path):
    source = tmp_path / "old"
    (source / "runs").mkdir(parents=True)
    (source / "spec.yaml").write_text((swept / "spec.yaml").read_text())
    record = _record(swept, "PendulumNoVel__ppo__seed0")
    (source / "runs" / "PendulumNoVel__ppo__seed0.json").write_text(json.dumps({**record, "model": None}))
    # a clone has the records but not models/ (it is not committed): the model the record names is not there
    core = _record(swept, "PendulumNoVel__core__seed0")
    (source / "runs" / "PendulumNoVel__core__seed0.json").write_text(json.dumps(core))
    assert core["model"] is not None and not (source / core["model"]).exists()
    lines = []

    class Stream:
        def write(self, text: str) -> None:
            lines.append(text)

    assert evaluate.evaluate_results(str(source), str(tmp_path / "out"), eval_seeds=3, stream=Stream()) == []
    left_out = "['PendulumNoVel__core__seed0', 'PendulumNoVel__ppo__seed0']"
    assert f"2 finished runs have no kept model and are left out: {left_out}" in "".join(lines)


def test_mode_gap_scores_the_mode_as_the_sweep_did_and_the_sampled_policy_reproducibly(swept, tmp_path):
    from benchmark_scripts import load_benchmark

    mode_gap = load_benchmark("mode_gap")
    gaps = mode_gap.mode_gaps(str(swept), eval_seeds=2)
    assert [g.run_id for g in gaps] == ["PendulumNoVel__core__seed0", "PendulumNoVel__ppo__seed0"]
    for g in gaps:
        # the mode is the sweep's own deterministic evaluation, on the same starts
        assert g.mode_returns.tolist() == pytest.approx(
            _record(swept, g.run_id)["eval"]["presets"]["nominal"]["returns"]
        )
        assert g.gap == pytest.approx(g.sampled_returns.mean() - g.mode_returns.mean())
    # common random numbers: the sampled episodes are the same on a second pass, and another noise seed moves them
    again = mode_gap.mode_gaps(str(swept), eval_seeds=2)
    assert [g.sampled_returns.tolist() for g in again] == [g.sampled_returns.tolist() for g in gaps]
    other = mode_gap.mode_gaps(str(swept), eval_seeds=2, noise_seed=1)
    assert [g.sampled_returns.tolist() for g in other] != [g.sampled_returns.tolist() for g in gaps]
    out = tmp_path / "gap.md"
    assert mode_gap.main([str(swept), "--eval-seeds", "2", "--out", str(out)]) == 0
    assert "| PendulumNoVel | core | 0 |" in out.read_text()
    assert mode_gap.main([str(tmp_path), "--eval-seeds", "2"]) == 2  # no sweep there


def test_action_std_is_the_mean_std_of_a_state_independent_gaussian_only():
    from types import SimpleNamespace

    import torch as th
    from benchmark_scripts import load_benchmark

    mode_gap = load_benchmark("mode_gap")
    log_std = th.log(th.tensor([0.5, 1.0]))
    assert mode_gap.action_std(SimpleNamespace(log_std=log_std)) == pytest.approx(0.75)  # (0.5 + 1.0) / 2
    assert math.isnan(mode_gap.action_std(SimpleNamespace(log_std=log_std, use_sde=True)))  # gSDE: state-dependent
    assert math.isnan(mode_gap.action_std(SimpleNamespace()))  # a categorical policy


def test_a_kept_policy_is_scored_on_one_torch_thread_as_the_sweep_ran_it(swept):
    import torch as th

    run = next(r for r in evaluate.sweep_spec(str(swept)).runs() if r.method == "ppo")
    record = _record(swept, run.run_id)
    before = th.get_num_threads()
    th.set_num_threads(2)
    try:
        with evaluate.kept_policy(
            str(swept), run, evaluate.kept_policy_path(str(swept), record), sweep.resolve_run(run)
        ):
            assert th.get_num_threads() == 1
        assert th.get_num_threads() == 2  # restored on exit
    finally:
        th.set_num_threads(before)
