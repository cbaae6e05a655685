"""benchmarks/gate_audit.py: the reference verdict, the error rates against both references, and a killed audit."""

from __future__ import annotations

import math

import numpy as np
import pytest
from benchmark_scripts import load_benchmark


@pytest.fixture(scope="module")
def audit():
    return load_benchmark("gate_audit")


def test_judge_is_two_standard_errors_of_the_mean(audit) -> None:
    # deltas 1, 2, 3, 6: mean 3, sd sqrt(14/3), se sqrt(14/3)/2 = 1.0801; 3 - 2.16 > 0: better
    mean, se, truth = audit.judge(np.array([1.0, 2.0, 3.0, 6.0]))
    assert mean == pytest.approx(3.0)
    assert se == pytest.approx(math.sqrt(14 / 3) / 2)
    assert truth == "better"
    assert audit.judge(np.array([-1.0, -2.0, -3.0, -6.0]))[2] == "worse"
    # deltas -1, 3: mean 1, sd 2 sqrt(2), se 2; 1 - 4 < 0 < 1 + 4: unclear
    assert audit.judge(np.array([-1.0, 3.0]))[2] == "unclear"


def _decision(decision: str, truth: str, mode_truth: str | None) -> dict:
    entry = {"decision": decision, "truth": truth, "eq10_envelope": 0.5}
    if mode_truth is not None:
        entry["deterministic"] = {"truth": mode_truth}
    return entry


def test_rates_against_each_reference(audit) -> None:
    decisions = [
        _decision("promote", "better", "worse"),
        _decision("promote", "unclear", "worse"),
        _decision("rollback", "worse", "better"),
        _decision("monitor", "worse", "unclear"),
        _decision("promote", "better", None),  # judged before the deterministic reference existed
    ]
    stochastic = audit.rates(decisions)
    assert stochastic["decisions"] == 5
    assert stochastic["truth"] == {"better": 2, "unclear": 1, "worse": 2}
    assert stochastic["false_promote_rate"] == 0.0  # neither truly worse one promoted
    assert stochastic["false_reject_rate"] == 0.0
    assert stochastic["eq10_envelope_mean"] == pytest.approx(0.5)
    modes = audit.rates(decisions, "deterministic")
    assert modes["decisions"] == 4  # the last one has no deterministic verdict
    assert modes["truth"] == {"better": 1, "unclear": 1, "worse": 2}
    assert modes["false_promote_rate"] == 1.0  # both worse modes were promoted
    assert modes["false_reject_rate"] == 1.0  # the one better mode was rolled back
    assert math.isnan(modes["eq10_envelope_mean"])  # Eq. 10 bounds the gate's own reference only


def test_a_task_needs_a_budget(audit, monkeypatch, capsys) -> None:
    monkeypatch.setattr("sys.argv", ["gate_audit.py", "--tasks", "sb3_core/MetaWorld-reach-v3-Shift-v0"])
    with pytest.raises(SystemExit):
        audit.main()
    assert "--tasks needs --budget" in capsys.readouterr().err


def test_a_task_trains_at_the_settings_of_its_hyperparams_folder(audit, monkeypatch, capsys) -> None:
    from pathlib import Path

    from sb3_core import CORE

    tuned = str(Path(__file__).resolve().parents[1] / "hyperparams" / "tuned")
    _, default = audit.build_task_run("sb3_core/PendulumNoVel-Shift-v0", 0, 1000, CORE)
    _, model = audit.build_task_run("sb3_core/PendulumNoVel-Shift-v0", 0, 1000, CORE, tuned)
    # hyperparams/tuned/core.yml's entry: n_steps 128 and a learning rate of 0.00157; the lane's of hyperparams/
    assert model.n_steps == 128 and model.lr_schedule(1.0) == pytest.approx(0.0015673890647376057)
    assert (default.n_steps, default.lr_schedule(1.0)) == (1024, pytest.approx(0.001))
    monkeypatch.setattr("sys.argv", ["gate_audit.py", "--hyperparams", tuned])
    with pytest.raises(SystemExit):
        audit.main()
    assert "--hyperparams needs --tasks" in capsys.readouterr().err


class _Killed(Exception):
    """Stands for the kill of a session's end."""


def _kill_on_call(monkeypatch, owner, name: str, call: int) -> None:
    """``owner.name`` raises ``_Killed`` at its ``call``-th call (1-based)."""
    original, calls = getattr(owner, name), [0]

    def wrapped(*args, **kwargs):
        calls[0] += 1
        if calls[0] == call:
            raise _Killed
        return original(*args, **kwargs)

    monkeypatch.setattr(owner, name, wrapped)


def test_a_killed_audit_resumes_and_loses_nothing(audit, monkeypatch, tmp_path) -> None:
    from pathlib import Path

    import sb3_core
    from sb3_core import CORE

    tuned = str(Path(__file__).resolve().parents[1] / "hyperparams" / "tuned")
    # The tuned pendulum entry: 512 env steps an iteration, 16 iterations, 5 decisions of which 3 are sampled
    args = ("sb3_core/PendulumNoVel-Shift-v0", "task", 0, 4, 3)
    kwargs = {"budget": 8192, "hyperparams": tuned, "checkpoint_every": 2}
    whole = audit.audit_one(*args, str(tmp_path / "whole"), **kwargs)
    assert len(whole["decisions"]) == 3
    assert not (tmp_path / "whole" / "checkpoints").exists()  # removed once the result is written

    out = tmp_path / "killed"
    work = out / "checkpoints" / "PendulumNoVel-seed0"
    with monkeypatch.context() as patch:
        _kill_on_call(patch, CORE, "_decide_on_pairs", 4)  # in training, after checkpoints and 3 kept decisions
        with pytest.raises(_Killed):
            audit.audit_one(*args, str(out), **kwargs)
    assert len(list((work / "decisions").iterdir())) == 3 and any((work / "run").iterdir())
    assert not (out / "PendulumNoVel-seed0.json").exists()

    starts = []
    with monkeypatch.context() as patch:
        learn = CORE.learn
        patch.setattr(CORE, "learn", lambda self, *a, **k: starts.append(self.num_timesteps) or learn(self, *a, **k))
        _kill_on_call(patch, sb3_core, "matched_evaluate", 2)  # in judging, after the first decision's
        with pytest.raises(_Killed):
            audit.audit_one(*args, str(out), **kwargs)
    assert starts and starts[0] > 0  # training went on from a checkpoint
    assert (work / "trained.json").exists() and (work / "judged.json").exists()

    evaluations = []
    with monkeypatch.context() as patch:
        patch.setattr(CORE, "learn", lambda *a, **k: pytest.fail("a trained run is not trained again"))
        original = sb3_core.matched_evaluate
        patch.setattr(sb3_core, "matched_evaluate", lambda *a, **k: evaluations.append(1) or original(*a, **k))
        resumed = audit.audit_one(*args, str(out), **kwargs)
    assert len(evaluations) == 2  # only the two decisions not judged before the kill
    # Continuing from the checkpoint and the kept decisions gives the uninterrupted audit, number for number
    assert resumed == whole
    assert not work.exists()


def test_record_against_reference_averages_each_side_where_the_deployed_side_was_kept(audit) -> None:
    decisions = [
        {
            "deployed_incumbent_return": 440.0,
            "incumbent_return": 280.0,
            "deployed_candidate_return": 330.0,
            "candidate_return": 270.0,
        },
        {
            "deployed_incumbent_return": 440.0,
            "incumbent_return": 300.0,
            "deployed_candidate_return": 350.0,
            "candidate_return": 310.0,
        },
        {"incumbent_return": 1.0, "candidate_return": 2.0},  # judged before the audit kept the deployed side
    ]
    # theta_k: (440 + 440) / 2 on its record, (280 + 300) / 2 = 290 fresh; candidate 340 and 290
    assert audit.record_against_reference(decisions) == {
        "decisions": 2,
        "deployed_incumbent_return": 440.0,
        "incumbent_return": 290.0,
        "deployed_candidate_return": 340.0,
        "candidate_return": 290.0,
    }
    assert audit.record_against_reference(decisions[2:]) is None
