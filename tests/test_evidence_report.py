"""The evidence report on small synthetic results folders (the sweep runner's layout, schema 1)."""

from __future__ import annotations

import json
import warnings
from pathlib import Path

import numpy as np
import pytest
from scipy import stats as scipy_stats
from test_calibrate import write_gate_log

from sb3_core.evidence.report import load_runs, load_sources, main, run_score, write_report

PRESETS = ("nominal", "moderate", "severe")
PRESET_OFFSET = {"nominal": 20.0, "moderate": 0.0, "severe": -30.0}
EPISODE_OFFSETS = np.array([-2.0, -1.0, 0.0, 1.0, 2.0])  # 5 eval episodes per preset, mean 0

# Task A's per-seed scores (seeds 0..3), chosen for hand computation
SCORES_A = {
    "core": [-100.0, -110.0, -120.0, -130.0],
    "ppo_cvar": [-105.0, -115.0, -118.0, -140.0],
    "ppo": [-150.0, -140.0, -160.0, -170.0],
}


def write_run(
    root: Path,
    task_name: str,
    method: str,
    seed: int,
    score: float,
    success: float | None = None,
    status: str = "ok",
    gate_lines: int = 20,
) -> dict:
    run_id = f"{task_name}__{method}__seed{seed}"
    is_core = method.startswith("core")
    gate = 24176 if is_core and "no_gate" not in method else 0
    presets = {}
    for p in PRESETS:
        returns = (score + PRESET_OFFSET[p] + EPISODE_OFFSETS).tolist()
        successes = None if success is None else [float(i < round(5 * success)) for i in range(5)]
        presets[p] = {"returns": returns, "successes": successes, "lengths": [200] * 5}
    run = {
        "schema": 1,
        "run_id": run_id,
        "status": status,
        "suite": "fast",
        "task": f"sb3_core/{task_name}-Shift-v0",
        "task_name": task_name,
        "method": method,
        "algo": "CORE" if is_core else method.upper(),
        "seed": seed,
        "budget": 50000,
        "config": {"n_steps": 256, "learning_rate": 0.001, "method": method},
        "versions": {"sb3_core": "0.1.0", "stable_baselines3": "2.9.2", "torch": "2.13.0+cpu", "python": "3.11.7"},
        "env_steps": {"total": 50176, "train": 50176 - gate, "gate": gate},
        "seconds": {"train": 31.2, "eval": 2.0},
        "gate_counts": {"promote": 10, "monitor": 3, "rollback": 5} if is_core else None,
        "eval": {"seeds": [1_000_000 + i for i in range(5)], "primary_preset": "moderate", "presets": presets},
        "mean_return": score,
        "success_rate": success,
        "curve": {
            "timesteps": [1024 * (i + 1) for i in range(10)],
            "mean_return": [score - 10.0 * (9 - i) + seed for i in range(10)],
            "success_rate": None,
        },
        "gate_log": f"runs/{run_id}.gate.jsonl" if is_core and gate else None,
        "error": None,
    }
    if status != "ok":
        run["error"] = {"type": "RuntimeError", "message": "NaN in actor loss", "traceback": "Traceback ..."}
        run["mean_return"] = None
    runs = root / "runs"
    runs.mkdir(parents=True, exist_ok=True)
    (runs / f"{run_id}.json").write_text(json.dumps(run), encoding="utf-8")
    if run["gate_log"] and status == "ok":
        write_gate_log(root / run["gate_log"], gate_lines, np.random.default_rng(seed))
    return run


@pytest.fixture(scope="module")
def results(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """3 methods x 4 seeds x 2 tasks, one failed run, one unreadable file, gate logs for CORE."""
    root = tmp_path_factory.mktemp("results")
    (root / "spec.yaml").write_text("suite: fast\nseeds: [0, 1, 2, 3]\n")
    rng = np.random.default_rng(0)
    for method, scores in SCORES_A.items():
        for seed, score in enumerate(scores):
            write_run(root, "PendulumNoVel", method, seed, score)
    for method, base in (("core", 400.0), ("ppo_cvar", 380.0), ("ppo", 300.0)):
        for seed in range(4):
            write_run(root, "CartPoleNoVel", method, seed, base + rng.normal(0, 20), success=0.2 * (seed + 1))
    write_run(root, "CartPoleNoVel", "trpo_u", 0, 0.0, status="failed")
    (root / "runs" / "broken.json").write_text('{"run_id": "torn', encoding="utf-8")
    return root


@pytest.fixture(scope="module")
def report(results: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("report")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return write_report(results, out, reps=200)


def test_load_runs_collects_failed_and_unreadable(results: Path) -> None:
    with pytest.warns(UserWarning, match="broken.json"):
        runset = load_runs(results)
    assert len(runset.ok) == 24 and [r["run_id"] for r in runset.failed] == ["CartPoleNoVel__trpo_u__seed0"]
    assert len(runset.unreadable) == 1 and runset.unreadable[0][0].endswith("broken.json")
    assert runset.spec_text is not None and "suite: fast" in runset.spec_text
    assert run_score(runset.ok[0], "return") is not None
    with pytest.raises(FileNotFoundError):
        load_runs(results / "runs")


def test_report_tables_match_hand_computation(report: Path) -> None:
    md = report.read_text()
    # CORE on task A: mean -115, worst -130, CVaR_40 = mean of the 2 lowest = -125, CI95 from scipy's t
    core = np.array(SCORES_A["core"])
    lo, hi = scipy_stats.t.interval(0.95, 3, loc=core.mean(), scale=scipy_stats.sem(core))
    assert f"| CORE | 4 | -115.0 | -130.0 | -125.0 | [{lo:.1f}, {hi:.1f}] |" in md
    # CORE - PPO: d = (50, 30, 40, 40): Delta mean 40, Delta worst -130 + 170 = 40, Delta CVaR_40 -125 + 165 = 40,
    # Delta J = 40 + 0.95 * 40 = 78, exact p = 2/16 (all signs positive), d_z = 40 / sd(d) = 4.899;
    # Holm over the 4 comparisons of the report (2 tasks x 2 methods): 0.125 is the smallest p -> 4 * 0.125 = 0.5
    assert "| CORE - PPO | 4 | +40.0 | +40.0 | +40.0 | +78.0 | 0.1250 | 0.5000 | +4.899 | not significant |" in md
    assert "significant (Holm" not in md
    # sections
    for heading in (
        "## Task PendulumNoVel",
        "## Task CartPoleNoVel",
        "### Per-method summary over seeds",
        "### Paired comparisons, CORE - method",
        "### Scenario matrix",
        "## Aggregate over tasks (rliable)",
        "## Budget-parity audit",
        "## Failed runs",
        "## Versions and configuration",
    ):
        assert heading in md, heading
    # scenario matrix of task A: CORE best under every preset (mean -115 + offset), in bold
    assert "| CORE | **-95.0** | **-115.0** | **-145.0** |" in md
    assert "**PASS**" in md
    assert "| CartPoleNoVel__trpo_u__seed0 | CartPoleNoVel | trpo_u | 0 | RuntimeError | NaN in actor loss |" in md
    assert "broken.json" in md
    assert "| stable_baselines3 | 2.9.2 |" in md and '"learning_rate": 0.001' in md and "suite: fast" in md
    assert "IQM 95% CI" in md


def test_report_figures_exist(report: Path) -> None:
    out = report.parent
    names = ["aggregate.png", "performance_profile.png"]
    for task in ("PendulumNoVel", "CartPoleNoVel"):
        names += [f"{kind}_{task}.png" for kind in ("mean_vs_cvar", "cdf", "scenario", "curves", "gate_timeline")]
    for name in names:
        path = out / name
        assert path.is_file() and path.stat().st_size > 1000, name
        assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        assert f"]({name})" in report.read_text()


def test_ablation_table_interaction_and_significance_wording(tmp_path: Path) -> None:
    # 10 seeds; every reference comparison has the same sign on all seeds -> exact p = 2 / 1024 each
    full = np.linspace(-100.0, -91.0, 10)
    scores = {
        "core": full,
        "core_no_gate": full - 5.0,
        "core_no_history": full - 10.0,
        "core_no_history_no_gate": full - 12.0 + np.arange(10) % 2,
        "ppo": full - 50.0,
    }
    for method, values in scores.items():
        for seed, score in enumerate(values):
            write_run(tmp_path / "res", "Pend", method, seed, float(score), gate_lines=12)
    assert main([str(tmp_path / "res"), "--out", str(tmp_path / "rep"), "--reps", "100", "--lam", "0.5"]) == 0
    md = (tmp_path / "rep" / "report.md").read_text()
    assert "### Ablations (full = CORE)" in md
    # r_i = J(full) - J(no gate) - J(no history) + J(both) = 5 + 10 - 12 + (i % 2) = 3 or 4 -> mean 3.5
    assert "mean +3.5 over 10 seeds" in md
    assert "| CORE, no gate | 10 | -100.5 | -103.5 | -5.0 | 10 |" in md
    # CORE - PPO: +50 on each of 10 seeds, p = 2/1024 = 0.00195; Holm over 4 equal p-values: 4 x 0.00195 = 0.0078
    assert "| CORE - PPO | 10 | +50.0 | +50.0 | +50.0 | +75.0 | 0.0020 | 0.0078 | n/a |" in md
    assert "significant (Holm p < 0.05): CORE higher" in md
    assert "Delta J_lambda (lambda=0.5)" in md


def test_success_metric_and_cli_errors(results: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        path = write_report(results, tmp_path / "succ", metric="success", reps=100)
    md = path.read_text()
    # CartPole success rates 0.2, 0.4, 0.6, 0.8 for every method; the Pendulum runs report none
    assert "| CORE | 4 | 0.5000 | 0.2000 | 0.3000 |" in md
    assert "no finite success score" in md
    assert main([str(tmp_path / "nothing")]) == 2
    assert "no runs/" in capsys.readouterr().err


def test_verdict_and_calibration_sections(report: Path, results: Path) -> None:
    md = report.read_text()
    assert md.index("## Verdict") < md.index("## Task PendulumNoVel")
    # CORE against PPO-CVaR on task A: means -115.0 and -119.5, worst -130 / -140, CVaR_40 -125 / -129
    row = "| PendulumNoVel | PPO-CVaR | 4 | -115.0 / -130.0 / -125.0 | -119.5 / -140.0 / -129.0 | +4.5 ("
    assert row in md
    assert "| +10.0 | +4.0 | yes |" in md.split(row, 1)[1].split("\n", 1)[0]
    assert "- Against PPO-CVaR: the claim holds on" in md
    # calibration: the CORE logs of each task, split by run; the constants are calibrate()'s on the same logs
    from sb3_core.evidence.calibrate import calibrate

    paths = sorted((results / "runs").glob("PendulumNoVel__core__seed*.gate.jsonl"))
    kw = calibrate(paths)["gate_kwargs"]
    assert "## Calibration of c_u and c_0" in md
    assert f"| PendulumNoVel | 40 / 40 | {kw['c_u']:.4g} | {kw['c_0']:.4g} |" in md
    assert "## Gate audit" in md and "--gate-audit DIR" in md


def _gate_log(path: Path, decisions: list[str], final: str | None, no_evidence_at: int | None = None) -> None:
    from test_calibrate import gate_record

    rows = []
    for k, decision in enumerate(decisions):
        row = gate_record(k, 1.0, 0.5, 0.1, 0.1)
        row["decision"], row["reason"] = decision, "no_evidence" if k == no_evidence_at else "gate"
        rows.append(row)
    if final is not None:
        rows.append({**gate_record(len(decisions), 1.0, 0.5, 0.1, 0.1), "decision": final, "final": True})
    path.write_text("".join(json.dumps(r) + "\n" for r in rows), encoding="utf-8")


def test_gate_decisions_section_and_gate_audit(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    root = tmp_path / "res"
    for seed, score in enumerate((-100.0, -110.0)):
        write_run(root, "Pend", "core", seed, score)
        write_run(root, "Pend", "ppo_cvar", seed, score - 5.0)
    _gate_log(
        root / "runs" / "Pend__core__seed0.gate.jsonl",
        ["promote", "rollback", "rollback", "monitor", "promote"],
        "promote",
    )
    _gate_log(
        root / "runs" / "Pend__core__seed1.gate.jsonl",
        ["rollback", "rollback", "rollback", "promote", "monitor"],
        None,
        4,
    )
    audit = tmp_path / "audit"
    audit.mkdir()
    (audit / "summary.md").write_text("| lane | false promote |\n|---|---|\n| Pend | 0.10 |\n", encoding="utf-8")
    assert main([str(root), "--out", str(tmp_path / "rep"), "--reps", "50", "--gate-audit", str(audit)]) == 0
    md = (tmp_path / "rep" / "report.md").read_text()
    # 10 decisions: promote 3 (30%), monitor 2 (20%), rollback 5 (50%); one without evidence; the longest streak 3;
    # the gate's share 24176 / 50176 = 48.2%; one final decision, a promotion
    assert "| CORE | 2 | 5.0 | 30% / 20% / 50% | 1 | 3 | 48.2% | 1 of 1 promoted |" in md
    # thirds of 2, 2 and 1 decisions: seed 0 (P R | R M | P), seed 1 (R R | R P | M); pooled, the first third
    # P 1, R 3 of 4; the middle P 1, M 1, R 2 of 4; the last P 1, M 1 of 2
    assert "| CORE | 25% / 0% / 75% | 25% / 25% / 50% | 50% / 50% / 0% |" in md
    assert "| 0 | -100.0 | 5 | 2 / 1 / 2 | 1 / 0 / 1 | 2 | 48.2% | promote |" in md
    assert "| 1 | -110.0 | 5 | 1 / 1 / 3 | 0 / 1 / 0 | 3 | 48.2% | none |" in md
    # two runs of 5 decisions: too few to calibrate, said in the table rather than raised
    assert "| Pend | n/a | n/a | n/a | n/a | n/a | not fitted: too few usable gate decisions" in md
    assert "| Pend | 0.10 |" in md
    assert main([str(root), "--out", str(tmp_path / "rep2"), "--gate-audit", str(tmp_path / "none")]) == 2
    assert "no gate audit summary" in capsys.readouterr().err


def test_learning_curve_band_is_the_t_interval_of_the_mean() -> None:
    from sb3_core.evidence.figures import _mean_ci_on_grid

    # two seeds, 0..10 and 2..12 over the same steps: mean 1 + x, sd sqrt(2), half-width t_{0.975,1} sqrt(2)/sqrt(2)
    grid, mean, half, n = _mean_ci_on_grid([([0, 10], [0.0, 10.0]), ([0, 10], [2.0, 12.0])])
    assert n == 2 and grid[0] == 0.0 and grid[-1] == 10.0
    assert mean[0] == pytest.approx(1.0) and mean[-1] == pytest.approx(11.0)
    assert half == pytest.approx(np.full(100, scipy_stats.t.ppf(0.975, 1)))
    # one seed: no band
    _, _, half_one, n_one = _mean_ci_on_grid([([0, 10], [0.0, 10.0])])
    assert n_one == 1 and not half_one.any()


def test_joined_folders_rename_filter_and_read_each_gate_log_from_its_folder(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # Folder A: a stale CORE and PPO; folder B: the CORE that the comparison is about, with its gate logs
    old, new = tmp_path / "a", tmp_path / "b"
    for seed, score in enumerate(SCORES_A["ppo"]):
        write_run(old, "PendulumNoVel", "ppo", seed, score)
        write_run(old, "PendulumNoVel", "core", seed, score - 100.0)
    for seed, score in enumerate(SCORES_A["core"]):
        write_run(new, "PendulumNoVel", "core", seed, score)
    runset = load_sources([f"{old}:core=core_old", new], methods=["core", "ppo"])
    assert sorted({(r["method"], Path(r["results_dir"]).name) for r in runset.ok}) == [("core", "b"), ("ppo", "a")]
    assert runset.results_dir == old and runset.joined == [str(new)]

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        path = write_report(f"{old}:core=core_old", tmp_path / "out", reps=200, join=[new], methods=["core", "ppo"])
    md = path.read_text()
    # The same hand-computed figures as the one-folder report: CORE's seeds are B's, the stale ones left out;
    # one comparison in the family, so Holm leaves p = 2/16 as it is
    assert "| CORE | 4 | -115.0 | -130.0 | -125.0 |" in md and "core_old" not in md
    assert "| CORE - PPO | 4 | +40.0 | +40.0 | +40.0 | +78.0 | 0.1250 | 0.1250 | +4.899 | not significant |" in md
    assert f"Joined: `{new}`." in md
    assert (tmp_path / "out" / "gate_timeline_PendulumNoVel.png").is_file()  # B's gate log, read from B

    # The same (task, method, seed) in two folders, and a bad rename: clear errors, exit status 2 from the CLI
    with pytest.raises(ValueError, match=r"PendulumNoVel.*'core', 0\) is in both"):
        load_sources([old, new])
    assert main([str(old), "--join", str(new), "--out", str(tmp_path / "x")]) == 2
    assert "rename one (FOLDER:OLD=NEW)" in capsys.readouterr().err
    with pytest.raises(ValueError, match="FOLDER:OLD=NEW"):
        load_sources([f"{old}:core"])


def test_seeds_restrict_the_report_and_an_unknown_seed_is_an_error(
    results: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # CORE on task A at seeds 0-2: (-100, -110, -120), mean -110, worst -120, CVaR_40 = mean of the 2 lowest -115;
    # CORE - PPO: d = (50, 30, 40), all positive, exact p = 2/8
    runset = load_sources([results], methods=["core", "ppo"], seeds=[0, 1, 2])
    assert {int(r["seed"]) for r in runset.ok} == {0, 1, 2} and runset.seeds == [0, 1, 2]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        md = write_report(results, tmp_path / "out", reps=200, methods=["core", "ppo"], seeds=[2, 0, 1]).read_text()
    assert "| CORE | 3 | -110.0 | -120.0 | -115.0 |" in md and "Only seeds 0, 1, 2." in md
    assert "| CORE - PPO | 3 | +40.0 | +40.0 | +40.0 | +78.0 | 0.2500 |" in md

    with pytest.raises(ValueError, match=r"no run has seed\(s\) \[7\]"):
        load_sources([results], seeds=[0, 7])
    assert main([str(results), "--seeds", "0", "7", "--out", str(tmp_path / "x")]) == 2
    assert "no run has seed(s) [7]" in capsys.readouterr().err
