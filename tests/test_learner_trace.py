"""benchmarks/learner_trace.py: SB3's split CSV rows joined per iteration, and traces compared over equal bins."""

import pathlib

import pytest
from benchmark_scripts import load_benchmark


@pytest.fixture(scope="module")
def learner_trace():
    return load_benchmark("learner_trace")


def _write_trace(folder: pathlib.Path, rows: list[tuple[int, float, float]]) -> None:
    """SB3's CSV layout: a rollout row (time/total_timesteps, rollout/ep_rew_mean), then the update's row."""
    folder.mkdir()
    lines = ["time/total_timesteps,rollout/ep_rew_mean,train/approx_kl"]
    for steps, ret, kl in rows:
        lines += [f"{steps},{ret},", f",,{kl}"]
    (folder / "progress.csv").write_text("\n".join(lines) + "\n")


def test_update_rows_join_the_rollout_before_them(learner_trace, tmp_path: pathlib.Path) -> None:
    _write_trace(tmp_path / "a", [(100, 1.0, 0.5), (200, 3.0, 0.25)])
    assert learner_trace.read_trace(str(tmp_path / "a")) == [
        (100, {"time/total_timesteps": 100.0, "rollout/ep_rew_mean": 1.0, "train/approx_kl": 0.5}),
        (200, {"time/total_timesteps": 200.0, "rollout/ep_rew_mean": 3.0, "train/approx_kl": 0.25}),
    ]


def test_compare_bins_up_to_the_shortest_trace(learner_trace, tmp_path: pathlib.Path) -> None:
    _write_trace(tmp_path / "long", [(100, 1.0, 0.5), (200, 3.0, 0.25), (300, 5.0, 0.1), (400, 9.0, 0.1)])
    _write_trace(tmp_path / "short", [(100, 2.0, 0.1), (200, 4.0, 0.3), (300, 6.0, 0.2)])
    table = learner_trace.compare([str(tmp_path / "long"), str(tmp_path / "short")], every=200)
    lines = table.splitlines()
    assert lines[0] == "(1) long / (2) short"
    # Bin (0, 200]: the returns' means 2 and 3, the KLs' 0.375 and 0.2
    assert lines[4].startswith("| 0-200 | 2 | 3 | 0.375 | 0.2 |")
    # Bin (200, 300]: the shortest trace ends at 300, so the long trace's step 400 is left out
    assert lines[5].startswith("| 200-300 | 5 | 6 | 0.1 | 0.2 |") and len(lines) == 6
