"""Calibration of the gate's constants ``c_u`` and ``c_0`` from logged gate decisions (Design Lemma 1).

Assumption 2 of Design Lemma 1 bounds each policy's gain error by its matched-seed uncertainty,
``e(theta) <= c_u U(theta) + c_0``. Applied to the candidate and the incumbent it gives Eq. 4's two-sided
form, the one CORE's gate deploys (``sb3_core.common.gate.two_sided_penalty``)::

    e_k = |realised_k - predicted_k| <= c_u (U*_k + U_k) + 2 c_0

with, per logged decision ``k`` (one :class:`~sb3_core.common.records.GateRecord` line):

* ``realised_k  = base_score``      (mean paired return delta of candidate minus incumbent, score units);
* ``predicted_k = surrogate_gain``  (Eq. 4's Delta^sur converted to the same score units);
* ``x_k = u_candidate + u_incumbent`` (U* + U).

The envelope ``e <= a x + b`` is fitted as a linear quantile regression at level ``coverage`` (pinball loss,
a linear programme solved by ``scipy.optimize.linprog``) with ``a, b >= 0``; then ``c_u = a`` and
``c_0 = b / 2``, so the fitted constants drop into ``GateProfile`` unchanged (the gate subtracts
``c_u (U* + U) + 2 c_0``).

Fit and holdout are disjoint sets of runs (one run = one gate log), drawn by a seeded permutation. On the
holdout: coverage (fraction of decisions with ``e <= envelope``), MAE of the envelope as a prediction of the
gain error (``mean |e - (c_u x + 2 c_0)|``), the largest violation, and the gate's sensitivity to the
constants: every holdout decision is recomputed as ``decide(base_score - c_u' x - 2 c_0', tau_yellow,
tau_green)`` for a 5 x 5 grid of multiplicative perturbations ``c_u' = f_u c_u``, ``c_0' = f_0 c_0``, against
the decisions under the fitted constants. The logged thresholds are held fixed: exact for the anchored rule
(its thresholds depend on the paired standard error only), an approximation for the adaptive rule (Eqs. 8-9
would move with the window of past scores, which the constants also shift).

Records with ``reason != "gate"`` (no gate, non-finite scores) or a missing / non-finite field are skipped and
counted.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from sb3_core.common.callbacks import read_gate_log
from sb3_core.common.files import atomic_write_text
from sb3_core.common.gate import decide

__all__ = [
    "DEFAULT_FACTORS",
    "MIN_FIT_DECISIONS",
    "MIN_HOLDOUT_DECISIONS",
    "CalibrationError",
    "GateSamples",
    "calibrate",
    "decisions_under",
    "envelope",
    "fit_envelope",
    "gate_log_paths",
    "load_calibration",
    "load_gate_samples",
    "main",
    "perturbation_grid",
    "split_runs",
    "write_calibration",
    "yaml_snippet",
]

#: Multiplicative perturbations of c_u and of c_0 (5 x 5 grid) for the decision-sensitivity check.
DEFAULT_FACTORS: tuple[float, ...] = (0.5, 0.75, 1.0, 1.25, 1.5)
#: Fewer usable decisions than this in the fit split (or the holdout) is an error, not a fit.
MIN_FIT_DECISIONS = 10
MIN_HOLDOUT_DECISIONS = 5

_FIELDS = ("base_score", "surrogate_gain", "u_candidate", "u_incumbent", "tau_yellow", "tau_green")
FORM = "two-sided (Eq. 4): |base_score - surrogate_gain| <= c_u (u_candidate + u_incumbent) + 2 c_0"


class CalibrationError(ValueError):
    """Too few usable gate decisions, or inputs without gate logs."""


# --------------------------------------------------------------------------------------------------------------
# inputs


def gate_log_paths(inputs: Iterable[str | os.PathLike[str]]) -> list[Path]:
    """Gate logs named by ``inputs``: a file is taken as it is; a folder (a results folder or any folder of
    logs) gives every ``*.gate.jsonl`` below it, sorted.

    Raises:
        CalibrationError: an input does not exist, or no gate log was found.
    """
    paths: list[Path] = []
    for item in inputs:
        p = Path(item)
        if p.is_dir():
            paths.extend(sorted(p.rglob("*.gate.jsonl")))
        elif p.is_file():
            paths.append(p)
        else:
            raise CalibrationError(f"no such gate log or results folder: {p}")
    if not paths:
        raise CalibrationError(f"no gate logs (*.gate.jsonl) found in {[str(i) for i in inputs]}")
    return list(dict.fromkeys(paths))


def _run_id(path: Path) -> str:
    name = path.name
    for suffix in (".gate.jsonl", ".jsonl"):
        if name.endswith(suffix):
            return name[: -len(suffix)]
    return name


@dataclass(frozen=True)
class GateSamples:
    """Usable gate decisions, one entry per decision (arrays of equal length).

    ``error = |base_score - surrogate_gain|``, ``x = u_candidate + u_incumbent``.
    """

    run: np.ndarray  # str
    base_score: np.ndarray
    surrogate_gain: np.ndarray
    u_candidate: np.ndarray
    u_incumbent: np.ndarray
    tau_yellow: np.ndarray
    tau_green: np.ndarray
    decision: np.ndarray  # str, the logged decision
    skipped: dict[str, int]
    sources: list[str]

    @property
    def n(self) -> int:
        return int(self.base_score.size)

    @property
    def x(self) -> np.ndarray:
        return self.u_candidate + self.u_incumbent

    @property
    def error(self) -> np.ndarray:
        return np.abs(self.base_score - self.surrogate_gain)

    def subset(self, mask: np.ndarray) -> GateSamples:
        return GateSamples(
            run=self.run[mask],
            base_score=self.base_score[mask],
            surrogate_gain=self.surrogate_gain[mask],
            u_candidate=self.u_candidate[mask],
            u_incumbent=self.u_incumbent[mask],
            tau_yellow=self.tau_yellow[mask],
            tau_green=self.tau_green[mask],
            decision=self.decision[mask],
            skipped=self.skipped,
            sources=self.sources,
        )


def _finite_number(value: Any) -> float | None:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return None
    v = float(value)
    return v if math.isfinite(v) else None


def load_gate_samples(inputs: Iterable[str | os.PathLike[str]]) -> GateSamples:
    """Read the gate logs named by ``inputs`` (see :func:`gate_log_paths`) into :class:`GateSamples`.

    Skipped (and counted in ``skipped``): ``reason != "gate"``; a missing or non-finite field among
    base_score, surrogate_gain, u_candidate, u_incumbent, tau_yellow, tau_green; negative uncertainty;
    ``tau_yellow > tau_green``.
    """
    paths = gate_log_paths(inputs)
    cols: dict[str, list[Any]] = {k: [] for k in ("run", "decision", *_FIELDS)}
    skipped = {"reason_not_gate": 0, "missing_or_nonfinite": 0, "invalid": 0}
    for path in paths:
        run = _run_id(path)
        for rec in read_gate_log(path):
            if rec.get("reason") != "gate":
                skipped["reason_not_gate"] += 1
                continue
            values = {k: _finite_number(rec.get(k)) for k in _FIELDS}
            if any(v is None for v in values.values()):
                skipped["missing_or_nonfinite"] += 1
                continue
            vals: dict[str, float] = {k: float(v) for k, v in values.items() if v is not None}
            if vals["u_candidate"] < 0 or vals["u_incumbent"] < 0 or vals["tau_yellow"] > vals["tau_green"]:
                skipped["invalid"] += 1
                continue
            cols["run"].append(run)
            cols["decision"].append(str(rec.get("decision")))
            for k in _FIELDS:
                cols[k].append(vals[k])
    return GateSamples(
        run=np.asarray(cols["run"], dtype=object),
        decision=np.asarray(cols["decision"], dtype=object),
        skipped=skipped,
        sources=[str(p) for p in paths],
        **{k: np.asarray(cols[k], dtype=np.float64) for k in _FIELDS},
    )


# --------------------------------------------------------------------------------------------------------------
# the fit


def fit_envelope(x: ArrayLike, e: ArrayLike, coverage: float = 0.95) -> tuple[float, float]:
    """Linear quantile regression ``e ~ a x + b`` at level ``coverage`` with ``a >= 0`` and ``b >= 0``.

    Minimises the pinball loss ``sum_i rho_tau(e_i - a x_i - b)``, ``rho_tau(r) = tau r`` for ``r >= 0`` and
    ``(tau - 1) r`` for ``r < 0`` (``tau = coverage``), as the linear programme::

        min  sum_i tau u_i + (1 - tau) v_i
        s.t. a x_i + b + u_i - v_i = e_i,    a, b, u_i, v_i >= 0

    so roughly a fraction ``tau`` of the points lies on or below the fitted line (an upper envelope).

    Returns:
        ``(a, b)``: slope and intercept.

    Raises:
        ValueError: unequal or empty inputs, non-finite values, ``coverage`` outside ``(0, 1)``.
        CalibrationError: the solver fails.
    """
    from scipy.optimize import linprog
    from scipy.sparse import csr_array, hstack, identity

    xs = np.asarray(x, dtype=np.float64).ravel()
    es = np.asarray(e, dtype=np.float64).ravel()
    if xs.shape != es.shape or xs.size == 0:
        raise ValueError(f"x and e must be non-empty and of equal length, got {xs.size} and {es.size}")
    if not (np.isfinite(xs).all() and np.isfinite(es).all()):
        raise ValueError("x and e must be finite")
    if not 0.0 < coverage < 1.0:
        raise ValueError(f"coverage must be in (0, 1), got {coverage!r}")
    n = xs.size
    cost = np.concatenate([[0.0, 0.0], np.full(n, coverage), np.full(n, 1.0 - coverage)])
    eye = identity(n, format="csr")
    a_eq = hstack([csr_array(np.column_stack([xs, np.ones(n)])), eye, -eye], format="csr")
    res = linprog(cost, A_eq=a_eq, b_eq=es, bounds=(0, None), method="highs")
    if not res.success:
        raise CalibrationError(f"quantile regression failed: {res.message}")
    return float(res.x[0]), float(res.x[1])


def split_runs(runs: Sequence[str], seed: int = 0, fit_fraction: float = 0.5) -> tuple[list[str], list[str]]:
    """Deterministic disjoint split of run ids: sort, permute with ``numpy.random.default_rng(seed)``, the
    first ``round(fit_fraction * n)`` (at least 1, at most n - 1) are the fit split, the rest the holdout.

    Raises:
        CalibrationError: fewer than two runs.
    """
    unique = sorted(set(runs))
    if len(unique) < 2:
        raise CalibrationError(f"a split by run needs at least 2 runs, got {len(unique)}")
    if not 0.0 < fit_fraction < 1.0:
        raise ValueError(f"fit_fraction must be in (0, 1), got {fit_fraction!r}")
    order = np.random.default_rng(seed).permutation(len(unique))
    n_fit = min(len(unique) - 1, max(1, round(fit_fraction * len(unique))))
    fit = sorted(unique[i] for i in order[:n_fit])
    holdout = sorted(unique[i] for i in order[n_fit:])
    return fit, holdout


def envelope(samples: GateSamples, c_u: float, c_0: float) -> np.ndarray:
    """The fitted bound on the gain error per decision: ``c_u (u_candidate + u_incumbent) + 2 c_0``."""
    return c_u * samples.x + 2.0 * c_0


def decisions_under(samples: GateSamples, c_u: float, c_0: float) -> np.ndarray:
    """Each decision recomputed with constants ``(c_u, c_0)``: ``decide(base_score - c_u x - 2 c_0, tau_y, tau_g)``
    with the LOGGED thresholds held fixed (``sb3_core.common.gate.decide``, Eq. 7)."""
    observed = samples.base_score - envelope(samples, c_u, c_0)
    return np.asarray(
        [
            decide(float(s), float(ty), float(tg)).value
            for s, ty, tg in zip(observed, samples.tau_yellow, samples.tau_green, strict=True)
        ],
        dtype=object,
    )


def perturbation_grid(
    samples: GateSamples, c_u: float, c_0: float, factors: Sequence[float] = DEFAULT_FACTORS
) -> np.ndarray:
    """Fraction of decisions that change when ``(c_u, c_0)`` become ``(f_u c_u, f_0 c_0)``.

    Returns:
        ``grid[i, j]`` for ``f_u = factors[i]``, ``f_0 = factors[j]``, against :func:`decisions_under` with the
        unperturbed constants.
    """
    reference = decisions_under(samples, c_u, c_0)
    grid = np.zeros((len(factors), len(factors)))
    for i, fu in enumerate(factors):
        for j, f0 in enumerate(factors):
            grid[i, j] = float(np.mean(decisions_under(samples, fu * c_u, f0 * c_0) != reference))
    return grid


def _holdout_metrics(samples: GateSamples, c_u: float, c_0: float) -> dict[str, float]:
    bound = envelope(samples, c_u, c_0)
    err = samples.error
    excess = err - bound
    return {
        "coverage": float(np.mean(err <= bound + 1e-12)),
        "mae": float(np.mean(np.abs(err - bound))),
        "max_violation": float(max(0.0, excess.max())),
        "mean_gain_error": float(err.mean()),
        "mean_envelope": float(bound.mean()),
    }


def calibrate(
    inputs: Iterable[str | os.PathLike[str]],
    coverage: float = 0.95,
    seed: int = 0,
    fit_fraction: float = 0.5,
    factors: Sequence[float] = DEFAULT_FACTORS,
) -> dict[str, Any]:
    """Fit ``c_u, c_0`` on the fit split of the gate logs and check them on the holdout (module docstring).

    With a single run the split falls back to the decisions of that run (seeded permutation; recorded as
    ``"split": "by_decision"``: fit and holdout are then not independent runs).

    Returns:
        ``{"gate_kwargs": {"c_u": ..., "c_0": ...}, "fit": {...diagnostics...}}`` (JSON-safe).

    Raises:
        CalibrationError: no gate log, or fewer than :data:`MIN_FIT_DECISIONS` usable decisions in the fit
            split or :data:`MIN_HOLDOUT_DECISIONS` in the holdout.
    """
    samples = load_gate_samples(inputs)
    runs = sorted(set(samples.run.tolist()))
    skipped_total = sum(samples.skipped.values())
    need = MIN_FIT_DECISIONS + MIN_HOLDOUT_DECISIONS
    if samples.n < need:
        raise CalibrationError(
            f"too few usable gate decisions: {samples.n} in {len(samples.sources)} log(s) "
            f"({skipped_total} skipped: {samples.skipped}); calibration needs at least {need} "
            f"({MIN_FIT_DECISIONS} to fit, {MIN_HOLDOUT_DECISIONS} to check)"
        )
    if len(runs) >= 2:
        split = "by_run"
        fit_runs, holdout_runs = split_runs(runs, seed, fit_fraction)
        fit_mask = np.isin(samples.run, fit_runs)
    else:
        split = "by_decision"
        fit_runs, holdout_runs = runs, runs
        order = np.random.default_rng(seed).permutation(samples.n)
        fit_mask = np.zeros(samples.n, dtype=bool)
        fit_mask[order[: round(fit_fraction * samples.n)]] = True
    fit, hold = samples.subset(fit_mask), samples.subset(~fit_mask)
    if fit.n < MIN_FIT_DECISIONS or hold.n < MIN_HOLDOUT_DECISIONS:
        raise CalibrationError(
            f"too few usable gate decisions after the {split} split (seed {seed}): {fit.n} to fit "
            f"(need >= {MIN_FIT_DECISIONS}), {hold.n} to check (need >= {MIN_HOLDOUT_DECISIONS})"
        )
    slope, intercept = fit_envelope(fit.x, fit.error, coverage)
    c_u, c_0 = slope, intercept / 2.0
    grid = perturbation_grid(hold, c_u, c_0, factors)
    worst = np.unravel_index(int(np.argmax(grid)), grid.shape)
    fitted_decisions = decisions_under(hold, c_u, c_0)
    return {
        "gate_kwargs": {"c_u": c_u, "c_0": c_0},
        "fit": {
            "form": FORM,
            "method": "linear quantile regression (pinball loss, scipy.optimize.linprog/highs), c_u >= 0, c_0 >= 0",
            "coverage_target": float(coverage),
            "seed": int(seed),
            "fit_fraction": float(fit_fraction),
            "split": split,
            "fit_runs": fit_runs,
            "holdout_runs": holdout_runs,
            "n_fit": fit.n,
            "n_holdout": hold.n,
            "fit_coverage": _holdout_metrics(fit, c_u, c_0)["coverage"],
            "holdout": _holdout_metrics(hold, c_u, c_0),
            "mae_definition": "mean over holdout decisions of | |base_score - surrogate_gain| - "
            "(c_u (u_candidate + u_incumbent) + 2 c_0) |",
            "perturbation": {
                "factors": [float(f) for f in factors],
                "changed_fraction": grid.tolist(),
                "rows": "c_u factor",
                "columns": "c_0 factor",
                "max_changed_fraction": float(grid.max()),
                "at": {"c_u_factor": float(factors[int(worst[0])]), "c_0_factor": float(factors[int(worst[1])])},
                "reference": "holdout decisions recomputed with the fitted constants",
                "thresholds": "logged tau_yellow / tau_green held fixed",
            },
            "logged_agreement": float(np.mean(fitted_decisions == hold.decision)),
            "logged_agreement_definition": "fraction of holdout decisions that the fitted constants reproduce "
            "(the logged decisions used the constants of the run's own profile)",
            "skipped": dict(samples.skipped),
            "sources": samples.sources,
        },
    }


# --------------------------------------------------------------------------------------------------------------
# outputs


def yaml_snippet(result: dict[str, Any]) -> str:
    """RL-Zoo hyperparameter snippet: merge ``gate_kwargs`` into a CORE entry of ``hyperparams/core.yml``."""
    kw = result["gate_kwargs"]
    fit = result.get("fit", {})
    hold = fit.get("holdout", {})
    return (
        "# Fitted by `python -m sb3_core.evidence calibrate` "
        f"(coverage target {fit.get('coverage_target')}, holdout coverage {hold.get('coverage')}, "
        f"{fit.get('n_fit')} fit / {fit.get('n_holdout')} holdout decisions).\n"
        "# Merge into an entry of hyperparams/core.yml (keep its other gate_kwargs keys):\n"
        f"gate_kwargs: {{c_u: {kw['c_u']!r}, c_0: {kw['c_0']!r}}}\n"
    )


def write_calibration(result: dict[str, Any], out: str | os.PathLike[str]) -> tuple[Path, Path]:
    """Write ``result`` as JSON to ``out`` and the YAML snippet beside it (same name, ``.yaml``)."""
    path = Path(out)
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_text(path, json.dumps(result, indent=2, sort_keys=False) + "\n")
    yaml_path = path.with_suffix(".yaml")
    atomic_write_text(yaml_path, yaml_snippet(result))
    return path, yaml_path


def load_calibration(path: str | os.PathLike[str]) -> dict[str, float]:
    """The fitted ``{"c_u": ..., "c_0": ...}`` from a calibration JSON (or its YAML snippet), ready for
    ``CORE(..., gate_kwargs=load_calibration(path))`` (merge with other overrides as needed).

    Raises:
        ValueError: the file lacks ``gate_kwargs`` with finite, non-negative ``c_u`` and ``c_0``.
    """
    p = Path(path)
    text = p.read_text(encoding="utf-8")
    if p.suffix in (".yaml", ".yml"):
        import yaml

        data = yaml.safe_load(text)
    else:
        data = json.loads(text)
    kw = data.get("gate_kwargs") if isinstance(data, dict) else None
    if not isinstance(kw, dict):
        raise ValueError(f"{p}: no gate_kwargs mapping")
    out: dict[str, float] = {}
    for key in ("c_u", "c_0"):
        v = _finite_number(kw.get(key))
        if v is None or v < 0:
            raise ValueError(f"{p}: gate_kwargs.{key} must be a finite number >= 0, got {kw.get(key)!r}")
        out[key] = v
    return out


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m sb3_core.evidence calibrate INPUT... [--out PATH] [--coverage 0.95] [--seed 0]``."""
    parser = argparse.ArgumentParser(
        prog="python -m sb3_core.evidence calibrate",
        description="Fit the gate constants c_u, c_0 from gate logs (Design Lemma 1, Assumption 2; Eq. 4's "
        "two-sided form) on a fit split of the runs and check them on the disjoint holdout.",
    )
    parser.add_argument("inputs", nargs="+", help="results folder(s) (every runs/*.gate.jsonl) or gate-log files")
    parser.add_argument(
        "--out",
        default=None,
        help="output JSON (default: <first input folder>/calibration.json); a .yaml snippet is written beside it",
    )
    parser.add_argument("--coverage", type=float, default=0.95, help="quantile level of the envelope (0.95)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the fit/holdout split (0)")
    parser.add_argument("--fit-fraction", type=float, default=0.5, help="share of runs in the fit split (0.5)")
    args = parser.parse_args(argv)
    if args.out is None:
        first = Path(args.inputs[0])
        args.out = str((first if first.is_dir() else first.parent) / "calibration.json")
    try:
        result = calibrate(args.inputs, coverage=args.coverage, seed=args.seed, fit_fraction=args.fit_fraction)
    except (CalibrationError, ValueError) as exc:
        print(f"calibrate: error: {exc}", file=sys.stderr)
        return 2
    json_path, yaml_path = write_calibration(result, args.out)
    fit = result["fit"]
    hold = fit["holdout"]
    print(
        f"c_u = {result['gate_kwargs']['c_u']:.6g}, c_0 = {result['gate_kwargs']['c_0']:.6g} "
        f"({fit['n_fit']} fit / {fit['n_holdout']} holdout decisions, split {fit['split']})\n"
        f"holdout: coverage {hold['coverage']:.3f} (target {fit['coverage_target']}), MAE {hold['mae']:.4g}, "
        f"max violation {hold['max_violation']:.4g}; worst decision change under perturbed constants "
        f"{fit['perturbation']['max_changed_fraction']:.3f}\n"
        f"wrote {json_path} and {yaml_path}"
    )
    return 0
