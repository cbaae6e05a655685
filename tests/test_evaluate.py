"""``python -m sb3_core.evidence evaluate``: a sweep's kept policies scored on more held-out seeds."""

from __future__ import annotations

import json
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
    lines = []

    class Stream:
        def write(self, text: str) -> None:
            lines.append(text)

    assert evaluate.evaluate_results(str(source), str(tmp_path / "out"), eval_seeds=3, stream=Stream()) == []
    assert "1 finished runs have no kept model and are left out: ['PendulumNoVel__ppo__seed0']" in "".join(lines)
