"""benchmarks/final_decision.py: the committed policy against the last update, per run and per task."""

import pytest
from benchmark_scripts import load_benchmark


@pytest.fixture(scope="module")
def final_decision():
    return load_benchmark("final_decision")


def test_cells_are_mean_worst_and_cvar_40(final_decision):
    # CVaR_40 of five seeds: the mean of the ceil(0.4 * 5) = 2 lowest, (10 + 20) / 2
    assert final_decision.cells([30.0, 10.0, 50.0, 20.0, 40.0]) == "30 / 10 / 15"


def test_tables_give_each_run_and_each_tasks_two_endings(final_decision):
    row = final_decision.FinalRow
    rows = [
        row("h200", "reach-v3", "core", 1, "monitor", 300.0, 0.5, 100.0, 0.2, False),
        row("h200", "reach-v3", "core", 0, "promote", 200.0, 0.4, 200.0, 0.4, True),
    ]
    lines = final_decision.tables(rows).splitlines()
    assert lines[2] == "| reach-v3 | core | 0 | promote (same policy) | 200.0 (0.4) | 200.0 (0.4) | +0.0 |"
    assert lines[3] == "| reach-v3 | core | 1 | monitor | 300.0 (0.5) | 100.0 (0.2) | +200.0 |"
    # two seeds: CVaR_40 is the lowest one's
    assert lines[-1] == "| reach-v3 | core | 2 | 250 / 200 / 200 | 150 / 100 / 100 |"

    # rows of several folders name their folder, and each folder's task is its own group
    lines = final_decision.tables(
        [*rows, row("every_3", "reach-v3", "core", 3, "rollback", 50.0, 0.1, 80.0, 0.2, False)]
    )
    lines = lines.splitlines()
    assert lines[0].startswith("| folder | task |")
    assert lines[2] == "| every_3 | reach-v3 | core | 3 | rollback | 50.0 (0.1) | 80.0 (0.2) | -30.0 |"
    assert lines[-2:] == [
        "| every_3 | reach-v3 | core | 1 | 50 / 50 / 50 | 80 / 80 / 80 |",
        "| h200 | reach-v3 | core | 2 | 250 / 200 / 200 | 150 / 100 / 100 |",
    ]
