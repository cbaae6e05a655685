"""benchmarks/learner_factors.py: every factor resolves to a method, its kwargs and the class to train."""

from __future__ import annotations

import pytest
from benchmark_scripts import load_benchmark

from sb3_core import CORE


@pytest.fixture(scope="module")
def factors():
    return load_benchmark("learner_factors")


def test_factor_entry_without_a_class_trains_core(factors) -> None:
    assert factors.factor_entry("chunk_len_8") == ("core_no_gate", {"chunk_len": 8}, None)


def test_factor_entry_names_its_core_subclass(factors) -> None:
    method, overrides, algo = factors.factor_entry("diag_twin_episodes")
    assert (method, overrides) == ("core_lane_no_gate", {})
    assert issubclass(algo, CORE)


def test_every_factor_resolves(factors) -> None:
    for name in factors.FACTORS:
        method, overrides, algo = factors.factor_entry(name)
        assert isinstance(method, str) and isinstance(overrides, dict)
        assert algo is None or issubclass(algo, CORE)


def test_gate_timeline_refuses_an_unknown_factor(monkeypatch, capsys) -> None:
    timeline = load_benchmark("gate_timeline")
    monkeypatch.setattr("sys.argv", ["gate_timeline.py", "--factor", "no_such_factor", "--log", "unused.jsonl"])
    with pytest.raises(SystemExit):
        timeline.main()
    assert "invalid choice: 'no_such_factor'" in capsys.readouterr().err
