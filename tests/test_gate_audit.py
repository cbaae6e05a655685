"""benchmarks/gate_audit.py: the reference verdict and the error rates, against both references."""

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
