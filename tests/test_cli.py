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
