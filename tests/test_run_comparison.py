"""benchmarks/run_comparison.sh: the paper's comparison queue, run with a stand-in for Python."""

import os
import stat
import subprocess
from pathlib import Path

SCRIPT = Path(__file__).resolve().parents[1] / "benchmarks" / "run_comparison.sh"

# Records each call; the exit status of a call whose arguments contain $FAIL_ON is $FAIL_STATUS
_STAND_IN = """#!/usr/bin/env bash
echo "$*" >> "$CALLS"
case "$*" in *"$FAIL_ON"*) exit "$FAIL_STATUS";; esac
exit 0
"""


def _queue(tmp_path: Path, fail_on: str, fail_status: int) -> tuple[int, list[str]]:
    stand_in = tmp_path / "python"
    stand_in.write_text(_STAND_IN)
    stand_in.chmod(stand_in.stat().st_mode | stat.S_IXUSR)
    calls = tmp_path / "calls.txt"
    env = {
        **os.environ,
        "PYTHON": str(stand_in),
        "RESULTS": str(tmp_path / "results"),
        "WORKERS": "3",
        "CALLS": str(calls),
        "FAIL_ON": fail_on,
        "FAIL_STATUS": str(fail_status),
    }
    rc = subprocess.run(["bash", str(SCRIPT)], env=env, capture_output=True, timeout=60).returncode
    return rc, calls.read_text().splitlines()


def test_the_queue_runs_every_sweep_then_the_reports(tmp_path):
    rc, calls = _queue(tmp_path, fail_on="no call has this", fail_status=1)
    assert rc == 0
    sweeps = [c.split()[3] for c in calls if c.split()[:3] == ["-m", "sb3_core.evidence", "sweep"]]
    assert [Path(s).name for s in sweeps] == [
        "metaworld_300k_horizon_200.yml",
        "metaworld_300k_baselines.yml",
        # the CartPole suites first: their runs take minutes
        "fast_cartpole_tuned.yml",
        "fast_cartpole_lane_settings.yml",
        "fast_tuned.yml",
        "fast_lane_settings.yml",
        "fast_cartpole_tuned_300k.yml",  # the longer budget last
        # the settings the 300k suite adopts: CORE and its partners, the other ablations, then the set at 100k
        "fast_cartpole_tuned_300k_lin_lr_replay_limit_every_3.yml",
        "fast_cartpole_tuned_300k_lin_lr_partners.yml",
        "fast_cartpole_tuned_adopted_300k.yml",
        "fast_cartpole_tuned_adopted_300k_within_budget.yml",  # CORE, the final decision within budget
        "fast_cartpole_tuned_adopted.yml",
        "fast_pendulum_tuned_300k.yml",  # the longest last
    ]
    assert all(Path(s).is_file() for s in sweeps)  # every spec the queue names exists
    assert f"--out {tmp_path}/results/fast_cartpole_tuned --workers 3" in calls[3]
    reports = [c for c in calls if c.split()[:3] == ["-m", "sb3_core.evidence", "report"]]
    assert len(reports) == 8 and len(calls) == 25
    assert f"--join {tmp_path}/results/metaworld_300k_horizon_200" in reports[0]
    # the adopted suite's report joins the suite's runs of the methods that kept their entries, the rest renamed
    assert f"{tmp_path}/results/fast_cartpole_tuned_300k:core=core_constant_rate," in reports[6]
    assert "ppo_cvar=ppo_cvar_constant_rate --methods" in reports[6] and "--gate-audit" not in reports[6]
    # CORE's runs are the within-budget folder's
    assert f"--join {tmp_path}/results/fast_cartpole_tuned_adopted_300k_within_budget " in reports[6]
    # each gate audit runs after the sweep whose settings it audits, before the reports
    audit_runs = [c for c in calls if c.split()[0].endswith("gate_audit.py")]
    assert [calls.index(c) for c in audit_runs] == [2, 4, 7, 10]
    assert all(Path(c.split()[0]).is_file() and "--tasks" in c for c in audit_runs)
    assert all("--hyperparams" in c and Path(c.split("--hyperparams ")[1].split()[0]).is_dir() for c in audit_runs[1:])
    audited = {c.split("--out ")[1].split()[0] for c in audit_runs}
    # every audit a report names is one the queue ran, or a committed folder with a summary
    audits = [c.split("--gate-audit ")[1].split()[0] for c in reports if "--gate-audit" in c]
    results = Path(__file__).resolve().parents[1] / "benchmarks" / "results"
    assert len(audits) == 6 and set(audits) >= audited
    assert all((results / Path(a).name / "summary.md").is_file() for a in set(audits) - audited)


def test_a_failed_sweep_lets_the_queue_go_on_and_exit_1(tmp_path):
    rc, calls = _queue(tmp_path, fail_on="fast_tuned.yml", fail_status=1)
    assert rc == 1 and len(calls) == 25


def test_a_sweep_stopped_by_a_signal_stops_the_queue(tmp_path):
    rc, calls = _queue(tmp_path, fail_on="fast_tuned.yml", fail_status=143)
    assert rc == 143 and len(calls) == 7  # nothing after the stopped sweep
