"""The README's main job, ``python -m sb3_core demo``, on a tiny budget."""

from __future__ import annotations

import json
import subprocess
import sys


def test_demo_trains_and_prints_the_gate_decisions(tmp_path) -> None:
    # Three iterations of the pendulum lane (4 x 1024 steps): the first installs a candidate, two decide
    out = subprocess.run(
        [
            sys.executable,
            "-m",
            "sb3_core",
            "demo",
            "--timesteps",
            "9000",
            "--eval-seeds",
            "2",
            "--log-dir",
            str(tmp_path),
        ],
        capture_output=True,
        text=True,
        timeout=300,
        check=True,
    ).stdout
    rows = [json.loads(line) for line in (tmp_path / "gate.jsonl").read_text().splitlines()]
    assert rows and "Gate decisions" in out and "promotion rate" in out
    assert (tmp_path / "core_model.zip").exists()


def test_demo_trains_with_the_pendulum_lane_settings_of_core_yml() -> None:
    # The README's main job trains at the lane's settings: hyperparams/core.yml and the demo must not drift apart
    from pathlib import Path

    import yaml

    from sb3_core.__main__ import PENDULUM_LANE

    entry = yaml.safe_load((Path(__file__).parent.parent / "hyperparams" / "core.yml").read_text())
    lane = entry["sb3_core/PendulumNoVel-Shift-v0"]
    assert {key: lane[key] for key in PENDULUM_LANE} == PENDULUM_LANE
    assert lane["use_sde"] is True and lane["target_kl"] == 0.2


def test_demo_marks_the_final_decision() -> None:
    from sb3_core.__main__ import _format_row

    row = dict(iteration=25, timesteps=104_000, decision="promote", base_score=0.5, total_penalty=0.1)
    row.update(observed_score=0.4, tau_yellow=-0.2, tau_green=-0.2, pivot_scale=1.0, n_pairs=4, reason="gate")
    assert _format_row(row).endswith(" 4 gate")
    assert _format_row({**row, "final": True}).endswith(" 4 gate (final decision)")
