"""Calibration of c_u, c_0 from gate logs: the quantile-regression envelope, the split, the holdout checks."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from sb3_core.common.gate import decide
from sb3_core.common.records import GateRecord
from sb3_core.evidence.calibrate import (
    CalibrationError,
    calibrate,
    decisions_under,
    fit_envelope,
    load_calibration,
    load_gate_samples,
    main,
    perturbation_grid,
    split_runs,
    write_calibration,
)

Z95 = 1.6448536269514722  # standard normal 0.95-quantile


def gate_record(
    k: int,
    base: float,
    surrogate: float,
    u_c: float,
    u_i: float,
    se: float = 0.1,
    c_u: float = 1.0191,
    c_0: float = 0.0041,
    reason: str = "gate",
) -> dict:
    """One GateRecord line as CORE writes it, decided with the anchored rule (tau_y = -SE, tau_g = 0)."""
    penalty = c_u * (u_c + u_i) + 2 * c_0
    tau_y, tau_g = -se, 0.0
    decision = decide(base - penalty, tau_y, tau_g).value
    return GateRecord(
        iteration=k,
        timesteps=1000 * (k + 1),
        decision=decision,
        reason=reason,
        base_score=base,
        total_penalty=penalty,
        observed_score=base - penalty,
        one_sided_score=base - 2 * (c_u * u_c + c_0),
        standard_error=se,
        tau_yellow=tau_y,
        tau_green=tau_g,
        n_pairs=4,
        u_candidate=u_c,
        u_incumbent=u_i,
        u_rollout=0.3,
        candidate_mean_return=-500.0 + base,
        incumbent_mean_return=-500.0,
        score_scale=1.0,
        kl=0.01,
        surrogate_gain=surrogate,
        kl_bound=0.02,
        backtracks=0,
        pivot_scale=1.0,
        gate_env_steps=1600,
        total_gate_env_steps=1600 * (k + 1),
        train_env_steps=1024 * (k + 1),
        promotions=0,
        monitors=0,
        rollbacks=0,
        profile="default",
        seeds=[1, 2, 3, 4],
    ).to_dict()


def write_gate_log(
    path: Path,
    n: int,
    rng: np.random.Generator,
    c_u: float = 0.8,
    c_0: float = 0.05,
    sigma: float = 0.02,
) -> list[dict]:
    """``n`` decisions whose gain error has the 0.95-quantile envelope ``c_u (U* + U) + 2 c_0`` exactly."""
    rows = []
    for k in range(n):
        u_c, u_i = rng.uniform(0.0, 1.0, 2)
        err = abs(c_u * (u_c + u_i) + 2 * c_0 + sigma * (rng.normal() - Z95))
        surrogate = rng.normal(0.0, 0.3)
        base = surrogate + err * rng.choice((-1.0, 1.0))
        rows.append(gate_record(k, base, surrogate, u_c, u_i))
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("".join(json.dumps(r) + "\n" for r in rows), encoding="utf-8")
    return rows


def test_fit_envelope_hand_cases() -> None:
    x = np.arange(10.0)
    # points exactly on e = 2x + 1: every quantile line is that line
    a, b = fit_envelope(x, 2 * x + 1, coverage=0.75)
    assert (a, b) == (pytest.approx(2.0, abs=1e-9), pytest.approx(1.0, abs=1e-9))
    # e falls with x: the slope bound binds (a = 0) and b is the 0.75-quantile of e = 10..1, the
    # ceil(0.75 * 10) = 8th smallest = 8 (pinball loss: 7 * 0.25 < 3 * 0.75 below it, 8 * 0.25 > 2 * 0.75 above)
    a, b = fit_envelope(x, 10 - x, coverage=0.75)
    assert (a, b) == (pytest.approx(0.0, abs=1e-9), pytest.approx(8.0, abs=1e-9))
    # the intercept bound binds: e = 3x - 5 on x >= 2 would need b = -5; b = 0 and the slope covers 75%
    xs = np.arange(2.0, 12.0)
    a, b = fit_envelope(xs, 3 * xs - 5, coverage=0.75)
    assert b == pytest.approx(0.0, abs=1e-9)
    assert np.mean(3 * xs - 5 <= a * xs + b + 1e-9) >= 0.75
    with pytest.raises(ValueError):
        fit_envelope([1.0], [1.0, 2.0])
    with pytest.raises(ValueError):
        fit_envelope([1.0], [1.0], coverage=1.0)


def test_split_runs_is_deterministic_and_disjoint() -> None:
    runs = [f"r{i}" for i in range(7)]
    fit, hold = split_runs(runs, seed=3)
    assert (fit, hold) == split_runs(list(reversed(runs)), seed=3)
    assert not set(fit) & set(hold) and sorted(fit + hold) == sorted(runs) and len(fit) == 4
    assert split_runs(runs, seed=4) != (fit, hold) or split_runs(runs, seed=5) != (fit, hold)
    with pytest.raises(CalibrationError):
        split_runs(["only"])


def test_decisions_under_perturbed_constants_by_hand(tmp_path: Path) -> None:
    # base 1.0, x = 0.5, tau = (0, 0.5). observed = 1 - f_u * 0.5 - f_0 * 0.2; fitted (1, 1): 0.3 -> monitor.
    # (0.5, 0.5) 0.65, (0.5, 1) 0.55 -> promote; (0.5, 1.5) 0.45 -> monitor; (1.5, 1.5) -0.05 -> rollback
    path = tmp_path / "runs" / "a.gate.jsonl"
    rec = gate_record(0, 1.0, 0.0, 0.25, 0.25)
    rec.update(tau_yellow=0.0, tau_green=0.5)
    path.parent.mkdir(parents=True)
    path.write_text(json.dumps(rec) + "\n")
    samples = load_gate_samples([path])
    assert decisions_under(samples, 1.0, 0.1).tolist() == ["monitor"]
    grid = perturbation_grid(samples, 1.0, 0.1, factors=(0.5, 1.0, 1.5))
    np.testing.assert_allclose(grid, [[1, 1, 0], [0, 0, 0], [0, 0, 1]])


def test_calibrate_recovers_known_constants(tmp_path: Path) -> None:
    rng = np.random.default_rng(0)
    for r in range(8):
        write_gate_log(tmp_path / "runs" / f"Pend__core__seed{r}.gate.jsonl", 40, rng)
    result = calibrate([tmp_path], coverage=0.95, seed=1)
    kw, fit = result["gate_kwargs"], result["fit"]
    assert kw["c_u"] == pytest.approx(0.8, abs=0.05)
    assert kw["c_0"] == pytest.approx(0.05, abs=0.015)
    assert fit["split"] == "by_run" and fit["n_fit"] == fit["n_holdout"] == 160
    assert not set(fit["fit_runs"]) & set(fit["holdout_runs"])
    assert 0.88 <= fit["holdout"]["coverage"] <= 1.0
    # the gain error's 0.95-quantile line is exact, so the MAE is about sigma * E|eps - z95|, ~0.033
    assert 0.0 < fit["holdout"]["mae"] < 0.06
    grid = np.asarray(fit["perturbation"]["changed_fraction"])
    assert grid.shape == (5, 5) and grid[2, 2] == 0.0 and fit["perturbation"]["max_changed_fraction"] == grid.max()
    assert 0.0 <= fit["logged_agreement"] <= 1.0
    # deterministic
    assert calibrate([tmp_path], coverage=0.95, seed=1) == result

    json_path, yaml_path = write_calibration(result, tmp_path / "out" / "calibration.json")
    assert json.loads(json_path.read_text())["gate_kwargs"] == kw
    assert yaml.safe_load(yaml_path.read_text()) == {"gate_kwargs": kw}
    assert load_calibration(json_path) == kw and load_calibration(yaml_path) == kw


def test_skips_non_gate_and_nan_records(tmp_path: Path) -> None:
    rng = np.random.default_rng(1)
    path = tmp_path / "log.gate.jsonl"
    rows = write_gate_log(path, 20, rng)
    extra = [
        gate_record(20, 0.1, 0.0, 0.1, 0.1, reason="no_gate"),
        gate_record(21, math.nan, 0.0, 0.1, 0.1),  # written as null
        {**gate_record(22, 0.1, 0.0, 0.1, 0.1), "surrogate_gain": None},
        {**gate_record(23, 0.1, 0.0, 0.1, 0.1), "u_incumbent": float("nan")},
    ]
    with path.open("a") as fh:
        for r in extra:
            fh.write(json.dumps(r) + "\n")
    samples = load_gate_samples([path])
    assert samples.n == len(rows)
    assert samples.skipped == {"reason_not_gate": 1, "missing_or_nonfinite": 3, "invalid": 0}
    # one run only: the split falls back to decisions and says so
    result = calibrate([path], seed=0)
    assert result["fit"]["split"] == "by_decision" and result["fit"]["n_fit"] == 10


def test_too_few_decisions_is_a_clear_error(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    rng = np.random.default_rng(2)
    write_gate_log(tmp_path / "runs" / "a.gate.jsonl", 6, rng)
    write_gate_log(tmp_path / "runs" / "b.gate.jsonl", 6, rng)
    with pytest.raises(CalibrationError, match="too few usable gate decisions"):
        calibrate([tmp_path])
    assert main([str(tmp_path), "--out", str(tmp_path / "c.json")]) == 2
    assert "too few usable gate decisions" in capsys.readouterr().err
    assert not (tmp_path / "c.json").exists()
    (tmp_path / "empty").mkdir()
    with pytest.raises(CalibrationError, match="no gate logs"):
        calibrate([tmp_path / "empty"])
    with pytest.raises(CalibrationError, match="no such gate log"):
        calibrate([tmp_path / "missing"])


def test_main_writes_json_and_yaml(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    rng = np.random.default_rng(3)
    for r in range(4):
        write_gate_log(tmp_path / "res" / "runs" / f"r{r}.gate.jsonl", 15, rng)
    assert main([str(tmp_path / "res"), "--coverage", "0.9", "--seed", "2"]) == 0
    out = capsys.readouterr().out
    assert "c_u = " in out and "holdout: coverage" in out
    data = json.loads((tmp_path / "res" / "calibration.json").read_text())
    assert data["fit"]["coverage_target"] == 0.9 and data["fit"]["seed"] == 2
    assert (tmp_path / "res" / "calibration.yaml").read_text().count("gate_kwargs:") == 1


def test_core_accepts_the_fitted_constants(tmp_path: Path) -> None:
    import sb3_core.envs  # noqa: F401  (registers the environments)
    from sb3_core import CORE

    path = tmp_path / "calibration.json"
    write_calibration({"gate_kwargs": {"c_u": 0.731, "c_0": 0.0123}, "fit": {}}, path)
    model = CORE(
        "MlpLstmPolicy",
        "sb3_core/PendulumNoVel-Shift-v0",
        n_steps=64,
        batch_size=64,
        gate_kwargs=load_calibration(path),
    )
    assert model.gate_profile.c_u == 0.731 and model.gate_profile.c_0 == 0.0123
    model.env.close()
