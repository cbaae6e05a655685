"""The evidence report of a results folder: ``report.md`` plus PNG figures.

``python -m sb3_core.evidence report RESULTS_DIR [--out DIR] [--metric return|success] [--reference core]
[--lam 0.95] [--gate-audit DIR]`` reads ``RESULTS_DIR/runs/*.json`` (written by the sweep runner, schema 1) and writes
``<out>/report.md`` (default ``RESULTS_DIR/report/``) with the verdict (the paper's claim of the reference
against PPO-CVaR, the no-gate ablation and the separate gate, per task), then per task: the per-method summary
over seeds (Table III's shape), the paired comparisons of the reference against every other method (Table IV's
shape, Holm-adjusted over the whole report's family), the gate's decisions from the gate logs, the scenario
matrix, the ablations and their interaction residual; then the aggregate over tasks (rliable), the
budget-parity audit, the calibration of c_u and c_0 per task, the gate audit (``--gate-audit DIR``), the failed
runs, and the versions and configuration of the runs.

``--join FOLDER ...`` adds the runs of other results folders, for methods that ran in sweeps of their own, and
``FOLDER:OLD=NEW`` reads a folder's method OLD as NEW (several: ``FOLDER:OLD=NEW,OLD=NEW``); ``--methods`` keeps
only the methods named (after the renames). A (task, method, seed) found in two folders is an error.

A per-seed score is one run's ``mean_return`` (metric ``"return"``) or ``success_rate`` (``"success"``): the
mean over the held-out evaluation episodes of the primary shift preset. Runs are paired across methods by
``(task, seed)``; every run of a sweep uses the same evaluation seeds.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import re
import sys
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from sb3_core.common.files import atomic_write_text
from sb3_core.evidence import figures
from sb3_core.evidence.calibrate import CalibrationError, calibrate
from sb3_core.evidence.figures import method_label, sort_methods
from sb3_core.evidence.stats import (
    CVAR_ALPHA,
    PAPER_LAMBDA,
    PairedComparison,
    Summary,
    aggregate_estimates,
    budget_parity,
    compare_paired,
    holm_adjust,
    interaction_residual,
    minmax_normalize,
    performance_profile,
    summary,
)
from sb3_core.evidence.verdict import GateLogStats, check_claim, gate_log_stats

__all__ = ["METRICS", "RunSet", "load_runs", "main", "run_score", "write_report"]

METRICS = ("return", "success")
ABLATIONS = ("core_no_gate", "core_no_robust", "core_no_history", "core_no_history_no_gate")
SIGNIFICANCE = 0.05
#: The verdict's baselines: the paper's claim (PPO-CVaR), then the gate's floor (no gate, the separate gate).
VERDICT_BASELINES = ("ppo_cvar", "core_no_gate", "core_separate_gate")
_REQUIRED = ("run_id", "status", "task", "method", "seed")


@dataclass
class RunSet:
    """The runs of a results folder.

    Attributes:
        ok: runs with ``status == "ok"`` (sorted by task, method, seed).
        failed: runs with any other status (their ``error`` says why).
        unreadable: ``(path, reason)`` of files that are not valid run JSON.
        spec_text: ``spec.yaml`` verbatim, if present.
        joined: the sources read beside ``results_dir`` (``load_sources``), as given.
        seeds: the seeds the runs were restricted to (``load_sources``), None when every seed is read.
    """

    results_dir: Path
    ok: list[dict[str, Any]] = field(default_factory=list)
    failed: list[dict[str, Any]] = field(default_factory=list)
    unreadable: list[tuple[str, str]] = field(default_factory=list)
    spec_text: str | None = None
    joined: list[str] = field(default_factory=list)
    seeds: list[int] | None = None


def load_runs(results_dir: str | os.PathLike[str]) -> RunSet:
    """Read every ``runs/*.json`` of a results folder (gate logs ``*.gate.jsonl`` are left to the report).

    Failed runs are collected apart; a file that is not valid JSON, not an object, or lacks one of run_id,
    status, task, method, seed is listed in ``unreadable`` with a warning. Two ok runs with the same
    ``(task, method, seed)`` keep the later ``run_id`` (with a warning).

    Raises:
        FileNotFoundError: ``results_dir`` has no ``runs/`` folder.
    """
    root = Path(results_dir)
    runs_dir = root / "runs"
    if not runs_dir.is_dir():
        raise FileNotFoundError(f"{root} is not a results folder: no runs/ inside")
    out = RunSet(results_dir=root)
    spec = root / "spec.yaml"
    if spec.is_file():
        out.spec_text = spec.read_text(encoding="utf-8", errors="replace")
    seen: dict[tuple[str, str, int], dict[str, Any]] = {}
    for path in sorted(runs_dir.glob("*.json")):
        try:
            data = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
            reason = f"{type(exc).__name__}: {exc}"
            warnings.warn(f"{path}: unreadable run file ({reason})", stacklevel=2)
            out.unreadable.append((str(path), reason))
            continue
        missing = [k for k in _REQUIRED if not isinstance(data, dict) or k not in data]
        if missing:
            reason = "not a JSON object" if not isinstance(data, dict) else f"missing {missing}"
            warnings.warn(f"{path}: unreadable run file ({reason})", stacklevel=2)
            out.unreadable.append((str(path), reason))
            continue
        if data.get("schema", 1) != 1:
            warnings.warn(f"{path}: schema {data.get('schema')!r}, read as schema 1", stacklevel=2)
        if data["status"] != "ok":
            out.failed.append(data)
            continue
        key = (str(data["task"]), str(data["method"]), int(data["seed"]))
        if key in seen:
            warnings.warn(f"duplicate run {key}: {seen[key]['run_id']} and {data['run_id']}", stacklevel=2)
            if str(data["run_id"]) < str(seen[key]["run_id"]):
                continue
        seen[key] = data
    out.ok = [seen[k] for k in sorted(seen)]
    out.failed.sort(key=lambda r: str(r.get("run_id")))
    return out


def run_score(run: Mapping[str, Any], metric: str) -> float | None:
    """The per-seed score of a run: ``mean_return`` (``"return"``) or ``success_rate`` (``"success"``); None
    when absent or non-finite."""
    if metric not in METRICS:
        raise ValueError(f"metric must be one of {METRICS}, got {metric!r}")
    v = run.get("mean_return" if metric == "return" else "success_rate")
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(float(v)):
        return None
    return float(v)


# --------------------------------------------------------------------------------------------------------------
# formatting


def _decimals(values: Sequence[float] | np.ndarray) -> int:
    """Decimals for a table whose largest magnitude is ``max |v|``: 1 from 100 up, 3 from 1 up, else 4."""
    finite = [abs(float(v)) for v in values if math.isfinite(float(v))]
    a = max(finite, default=0.0)
    return 1 if a >= 100 else 3 if a >= 1 else 4


def _fmt(x: float | None, signed: bool = False, digits: int | None = None) -> str:
    if x is None or not math.isfinite(x):
        return "n/a"
    if digits is None:
        digits = _decimals([x])
    return f"{x:+.{digits}f}" if signed else f"{x:.{digits}f}"


def _fmt_p(p: float) -> str:
    if not math.isfinite(p):
        return "n/a"
    return "<0.0001" if p < 1e-4 else f"{p:.4f}"


def _ci(s: Summary, digits: int | None = None) -> str:
    if not math.isfinite(s.ci_low):
        return "n/a (1 seed)"
    return f"[{_fmt(s.ci_low, digits=digits)}, {_fmt(s.ci_high, digits=digits)}]"


def _slug(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", text).strip("_") or "task"


def _table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> list[str]:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return lines


def _reading(cmp: PairedComparison, p_holm: float, reference: str) -> str:
    if math.isfinite(p_holm) and p_holm < SIGNIFICANCE and cmp.delta_mean != 0:
        direction = "higher" if cmp.delta_mean > 0 else "lower"
        return f"significant (Holm p < {SIGNIFICANCE}): {method_label(reference)} {direction}"
    return "not significant"


# --------------------------------------------------------------------------------------------------------------
# the report


@dataclass
class _Task:
    key: str
    name: str
    runs: dict[str, dict[int, dict[str, Any]]]  # method -> seed -> run
    scores: dict[str, dict[int, float]]  # method -> seed -> score


def _tasks(runs: Sequence[dict[str, Any]], metric: str) -> tuple[list[_Task], list[str]]:
    by_task: dict[str, _Task] = {}
    notes: list[str] = []
    for run in runs:
        key = str(run["task"])
        task = by_task.setdefault(key, _Task(key, str(run.get("task_name") or key), {}, {}))
        method, seed = str(run["method"]), int(run["seed"])
        task.runs.setdefault(method, {})[seed] = run
        score = run_score(run, metric)
        if score is None:
            notes.append(f"{run['run_id']}: no finite {metric} score; left out of the statistics")
            continue
        task.scores.setdefault(method, {})[seed] = score
    return [by_task[k] for k in sorted(by_task, key=lambda k: by_task[k].name)], notes


def _paired(task: _Task, a: str, b: str) -> tuple[np.ndarray, np.ndarray]:
    seeds = sorted(set(task.scores.get(a, {})) & set(task.scores.get(b, {})))
    return (
        np.array([task.scores[a][s] for s in seeds], dtype=np.float64),
        np.array([task.scores[b][s] for s in seeds], dtype=np.float64),
    )


def _preset_values(run: Mapping[str, Any], preset: str, metric: str) -> np.ndarray | None:
    presets = (run.get("eval") or {}).get("presets") or {}
    entry = presets.get(preset)
    if not isinstance(entry, Mapping):
        return None
    values = entry.get("returns" if metric == "return" else "successes")
    if not values:
        return None
    arr = np.asarray([v if v is not None else math.nan for v in values], dtype=np.float64)
    arr = arr[np.isfinite(arr)]
    return arr if arr.size else None


def _scenario(task: _Task, metric: str) -> tuple[dict[str, dict[str, float]], list[str]]:
    matrix: dict[str, dict[str, float]] = {}
    order: list[str] = []
    for method in sort_methods(list(task.runs)):
        per_preset: dict[str, list[float]] = {}
        for run in task.runs[method].values():
            for preset in (run.get("eval") or {}).get("presets") or {}:
                if preset not in order:
                    order.append(preset)
                vals = _preset_values(run, preset, metric)
                if vals is not None:
                    per_preset.setdefault(preset, []).append(float(vals.mean()))
        matrix[method] = {p: float(np.mean(v)) for p, v in per_preset.items()}
    known = [p for p in ("nominal", "mild", "moderate", "severe", "coshift") if p in order]
    return matrix, known + [p for p in order if p not in known]


def parse_source(source: str | os.PathLike[str]) -> tuple[Path, dict[str, str]]:
    """``FOLDER``, or ``FOLDER:OLD=NEW[,OLD=NEW...]`` (method OLD of that folder read as NEW): ``(folder, renames)``.

    Raises:
        ValueError: a rename without both names, or one method renamed twice.
    """
    text = os.fspath(source)
    folder, sep, spec = text.partition(":")
    renames: dict[str, str] = {}
    if not sep:
        return Path(folder), renames
    for rename in spec.split(","):
        old, _, new = rename.partition("=")
        if not (old and new):
            raise ValueError(f"{text!r}: a renamed source is FOLDER:OLD=NEW (several: FOLDER:OLD=NEW,OLD=NEW)")
        if old in renames:
            raise ValueError(f"{text!r}: {old!r} is renamed twice")
        renames[old] = new
    return Path(folder), renames


def load_sources(
    sources: Sequence[str | os.PathLike[str]],
    methods: Sequence[str] | None = None,
    seeds: Sequence[int] | None = None,
) -> RunSet:
    """The runs of several results folders as one set, for a comparison whose methods ran in separate sweeps.

    Each source is ``FOLDER`` or ``FOLDER:OLD=NEW[,OLD=NEW...]``; ``methods`` (after the renames) keeps only those
    methods, ``seeds`` only those seeds (a suite still under way, read at the seeds every method has finished).
    The first folder is the set's own (its spec and the report's default output); each run remembers the folder
    it came from, where its gate log lies.

    Raises:
        FileNotFoundError: a folder has no ``runs/``.
        ValueError: a bad rename, the same (task, method, seed) in two folders (rename one or filter it out), or
            a seed of ``seeds`` that no kept run has.
    """
    if not sources:
        raise ValueError("no results folder given")
    keep = set(methods) if methods is not None else None
    keep_seeds = {int(seed) for seed in seeds} if seeds is not None else None
    merged: RunSet | None = None
    origin: dict[tuple[str, str, int], Path] = {}
    for source in sources:
        folder, renames = parse_source(source)
        runset = load_runs(folder)
        for run in [*runset.ok, *runset.failed]:
            run["method"] = renames.get(run["method"], run["method"])
            run["results_dir"] = str(folder)
        ok = [run for run in runset.ok if _kept(run, keep, keep_seeds)]
        failed = [run for run in runset.failed if _kept(run, keep, keep_seeds)]
        for run in ok:
            key = (str(run["task"]), str(run["method"]), int(run["seed"]))
            if key in origin:
                raise ValueError(
                    f"run {key} is in both {origin[key]} and {folder}: rename one (FOLDER:OLD=NEW) or leave its "
                    "method out"
                )
            origin[key] = folder
        if merged is None:
            merged = RunSet(results_dir=folder, ok=ok, failed=failed, unreadable=runset.unreadable)
            merged.spec_text = runset.spec_text
        else:
            merged.ok += ok
            merged.failed += failed
            merged.unreadable += runset.unreadable
            merged.joined.append(os.fspath(source))
    assert merged is not None
    if keep_seeds is not None:
        missing = sorted(keep_seeds - {int(run["seed"]) for run in [*merged.ok, *merged.failed]})
        if missing:
            raise ValueError(f"no run has seed(s) {missing}")
        merged.seeds = sorted(keep_seeds)
    merged.ok.sort(key=lambda r: (str(r["task"]), str(r["method"]), int(r["seed"])))
    return merged


def _kept(run: Mapping[str, Any], methods: set[str] | None, seeds: set[int] | None) -> bool:
    """Whether ``run`` passes the method and seed filters of ``load_sources`` (None: no filter)."""
    return (methods is None or run["method"] in methods) and (seeds is None or int(run["seed"]) in seeds)


def _gate_log_path(results_dir: Path, run: Mapping[str, Any]) -> Path | None:
    """The run's gate log, when it names one and the file is there."""
    rel = run.get("gate_log")
    folder = Path(run["results_dir"]) if run.get("results_dir") else results_dir  # a joined folder's run
    path = folder / str(rel) if rel else None
    return path if path is not None and path.is_file() else None


def _gate_log_records(results_dir: Path, run: Mapping[str, Any]) -> list[dict[str, Any]] | None:
    path = _gate_log_path(results_dir, run)
    if path is None:
        return None
    from sb3_core.common.callbacks import read_gate_log

    return read_gate_log(path)


def _unit(metric: str) -> str:
    """The name of the per-seed score in headings and axis labels."""
    return "return" if metric == "return" else "success rate"


def _header_lines(
    root: Path,
    runset: RunSet,
    tasks: Sequence[_Task],
    score_notes: Sequence[str],
    metric: str,
    reference: str,
    lam: float,
) -> list[str]:
    """The title, the reading guide of the tables and the notes on runs without a finite score."""
    md: list[str] = [f"# Evidence report: {root.name}", ""]
    md += [
        f"- Results folder: `{root}`; {len(runset.ok)} ok runs, {len(runset.failed)} failed, "
        f"{len(runset.unreadable)} unreadable files; {len(tasks)} task(s)."
        + (f" Joined: {', '.join(f'`{s}`' for s in runset.joined)}." if runset.joined else "")
        + (f" Only seeds {', '.join(map(str, runset.seeds))}." if runset.seeds is not None else ""),
        f"- Per-seed score: the run's `{'mean_return' if metric == 'return' else 'success_rate'}` (mean over its "
        "held-out evaluation episodes under the primary shift preset). Higher is better.",
        "- Worst = the lowest seed; CVaR_40 = mean of the lowest ceil(0.4 n) seeds; CI95 = Student-t interval "
        "of the mean over seeds.",
        f"- Reference: {method_label(reference)} (`{reference}`). Paired tables show reference - method on the "
        "seeds both have: exact two-sided sign-flip permutation test of the mean difference, Holm-adjusted over "
        "the family of all reference comparisons in this report, paired Cohen's d_z. "
        f"Delta J_lambda = Delta mean + lambda Delta CVaR_40 with lambda = {lam:g}.",
        f"- A difference is called significant only when its Holm-adjusted p is below {SIGNIFICANCE}; otherwise "
        "the table says 'not significant'. No p-value is computed for Delta CVaR_40 or Delta J_lambda.",
        "",
    ]
    for note in score_notes:
        md.append(f"- Note: {note}")
    if score_notes:
        md.append("")
    return md


def _reference_comparisons(
    tasks: Sequence[_Task], reference: str, lam: float
) -> tuple[list[tuple[_Task, str, PairedComparison]], dict[tuple[str, str], float]]:
    """The family of reference comparisons over all tasks and their Holm-adjusted p per ``(task key, method)``."""
    comparisons: list[tuple[_Task, str, PairedComparison]] = []
    for task in tasks:
        if reference not in task.scores:
            continue
        for method in sort_methods(list(task.scores)):
            if method == reference:
                continue
            a, b = _paired(task, reference, method)
            if a.size:
                comparisons.append((task, method, compare_paired(a, b, lam=lam, alpha=CVAR_ALPHA)))
    holm = holm_adjust([c.p_value for _, _, c in comparisons]) if comparisons else np.array([])
    holm_of = {(t.key, m): float(p) for (t, m, _), p in zip(comparisons, holm, strict=True)}
    return comparisons, holm_of


def _verdict_section(
    tasks: Sequence[_Task],
    comparisons: Sequence[tuple[_Task, str, PairedComparison]],
    holm_of: Mapping[tuple[str, str], float],
    reference: str,
) -> list[str]:
    """The verdict table of the suite: the paper's claim of the reference against each baseline, per task."""
    md = [
        "## Verdict",
        "",
        f"Does {method_label(reference)} raise the worst seed and CVaR_40 at equal env steps without lowering the "
        "mean? Per task and baseline, on the seeds both have. A lower mean counts when its Holm-adjusted p is "
        f"below {SIGNIFICANCE}; ties do not raise a tail. 'k of n' seeds: the pair has k of the n seeds the task "
        "has in this folder (an incomplete seed set). Where the claim fails, each task's 'Gate decisions' table "
        "shows what the gate did on every seed: its promotion rate, rollback streaks and share of the env steps.",
        "",
    ]
    found = {(t.key, m): c for t, m, c in comparisons}
    rows, plain = [], []
    for baseline in VERDICT_BASELINES:
        held = checked = 0
        for task in tasks:
            cmp = found.get((task.key, baseline))
            if cmp is None:
                continue
            check = check_claim(cmp, holm_of[(task.key, baseline)], SIGNIFICANCE)
            held, checked = held + check.holds, checked + 1
            a, b = (summary(x) for x in _paired(task, reference, baseline))
            dec = _decimals([a.mean, b.mean, a.worst, b.worst])
            n_seeds = len(set().union(*(set(s) for s in task.scores.values())))
            rows.append(
                [
                    task.name,
                    method_label(baseline),
                    f"{cmp.n}" if cmp.n == n_seeds else f"{cmp.n} of {n_seeds}",
                    " / ".join(_fmt(v, digits=dec) for v in (a.mean, a.worst, a.cvar)),
                    " / ".join(_fmt(v, digits=dec) for v in (b.mean, b.worst, b.cvar)),
                    f"{_fmt(cmp.delta_mean, True, dec)} ({_fmt_p(check.p_holm)})",
                    _fmt(cmp.delta_worst, True, dec),
                    _fmt(cmp.delta_cvar, True, dec),
                    check.reading(),
                ]
            )
        if checked:
            plain.append(f"- Against {method_label(baseline)}: the claim holds on {held} of {checked} task(s).")
    if not rows:
        md += [f"No verdict: `{reference}` and none of {', '.join(VERDICT_BASELINES)} share a task here.", ""]
        return md
    md += _table(
        [
            "task",
            "against",
            "paired seeds",
            f"{method_label(reference)} mean / worst / CVaR_40",
            "baseline mean / worst / CVaR_40",
            "Delta mean (Holm p)",
            "Delta worst",
            "Delta CVaR_40",
            "claim holds",
        ],
        rows,
    )
    md += ["", *plain, ""]
    return md


#: The GateLogStats counts of a decision split, in the tables' order.
_SPLIT = ("promotions", "monitors", "rollbacks")


def _gate_section(task: _Task, root: Path, reference: str) -> list[str]:
    """What the gate did in each gated method's runs of a task, and per seed of the reference."""
    per_method: dict[str, list[tuple[int, dict[str, Any], GateLogStats]]] = {}
    for method in sort_methods(list(task.runs)):
        for seed in sorted(task.runs[method]):
            run = task.runs[method][seed]
            records = _gate_log_records(root, run)
            if records:
                per_method.setdefault(method, []).append((seed, run, gate_log_stats(records)))
    if not per_method:
        return []
    md = [
        "### Gate decisions",
        "",
        "From the runs' gate logs: training decisions (the final decision of `learn()` apart), how they split, "
        "decisions without evidence, the longest streak of rollbacks, the gate's share of the run's env steps "
        "and the final decision.",
        "",
    ]
    rows = []
    for method, entries in per_method.items():
        stats = [st for _, _, st in entries]
        n = sum(st.decisions for st in stats)
        finals = [st.final_decision for st in stats if st.final_decision is not None]
        rows.append(
            [
                method_label(method),
                str(len(entries)),
                f"{n / len(entries):.1f}",
                " / ".join(_percent(sum(getattr(st, k) for st in stats), n) for k in _SPLIT),
                str(sum(st.no_evidence for st in stats)),
                str(max(st.longest_rollback_streak for st in stats)),
                _percent_mean([_gate_share(run) for _, run, _ in entries]),
                f"{finals.count('promote')} of {len(finals)} promoted" if finals else "none",
            ]
        )
    md += _table(
        [
            "method",
            "runs",
            "decisions per run",
            "promote / monitor / rollback",
            "no evidence",
            "longest rollback streak",
            "gate share",
            "final decision",
        ],
        rows,
    )
    md += [
        "",
        "How the split moved over training: each run's training decisions cut into thirds, pooled over the runs "
        "(promote / monitor / rollback in each third).",
        "",
    ]
    md += _table(
        ["method", "first third", "middle third", "last third"],
        [[method_label(method), *_thirds([st for _, _, st in entries])] for method, entries in per_method.items()],
    )
    md.append("")
    if reference in per_method:
        dec = _decimals(list(task.scores.get(reference, {}).values()))
        md += [f"Per seed of {method_label(reference)}:", ""]
        md += _table(
            [
                "seed",
                "score",
                "decisions",
                "promote / monitor / rollback",
                "promotions by third",
                "longest rollback streak",
                "gate share",
                "final decision",
            ],
            [
                [
                    str(seed),
                    _fmt(task.scores.get(reference, {}).get(seed), digits=dec),
                    str(st.decisions),
                    " / ".join(str(getattr(st, k)) for k in _SPLIT),
                    " / ".join(str(split[0]) for split in st.by_third),
                    str(st.longest_rollback_streak),
                    _percent_mean([_gate_share(run)]),
                    st.final_decision or "none",
                ]
                for seed, run, st in per_method[reference]
            ],
        )
        md.append("")
    return md


def _thirds(stats: Sequence[GateLogStats]) -> list[str]:
    """Per third of training, the promote / monitor / rollback split pooled over ``stats`` (in percent)."""
    cells = []
    for k in range(3):
        counts = [sum(st.by_third[k][j] for st in stats) for j in range(3)]
        cells.append(" / ".join(_percent(c, sum(counts)) for c in counts))
    return cells


def _percent(count: int, total: int) -> str:
    return f"{100 * count / total:.0f}%" if total else "n/a"


def _percent_mean(values: Sequence[float]) -> str:
    finite = [v for v in values if math.isfinite(v)]
    return f"{100 * float(np.mean(finite)):.1f}%" if finite else "n/a"


def _gate_share(run: Mapping[str, Any]) -> float:
    """Env steps spent only on the gate over the run's total env steps."""
    steps = run.get("env_steps") or {}
    total, gate = steps.get("total"), steps.get("gate")
    return float(gate) / float(total) if total and gate is not None else math.nan


def _calibration_section(tasks: Sequence[_Task], root: Path, reference: str) -> list[str]:
    """c_u and c_0 fitted per task on the reference's gate logs (score units of that task)."""
    md = [
        "## Calibration of c_u and c_0",
        "",
        "Fitted per task on the gate logs of "
        f"{method_label(reference)} (`python -m sb3_core.evidence calibrate`): the gain error "
        "|base_score - surrogate_gain| against c_u (U* + U) + 2 c_0 at 95% coverage, fit and holdout split by run. "
        "Both sides are in the task's score units (paired return difference over score_scale), so c_0 is in those "
        "units and c_u in those units per unit of U; constants of different tasks are not comparable.",
        "",
    ]
    rows = []
    for task in tasks:
        paths = [path for run in task.runs.get(reference, {}).values() if (path := _gate_log_path(root, run))]
        if not paths:
            continue
        try:
            result = calibrate(paths)
        except CalibrationError as exc:
            rows.append([task.name, "n/a", "n/a", "n/a", "n/a", "n/a", f"not fitted: {exc}"])
            continue
        fit, hold = result["fit"], result["fit"]["holdout"]
        kw = result["gate_kwargs"]
        rows.append(
            [
                task.name,
                f"{fit['n_fit']} / {fit['n_holdout']}",
                f"{kw['c_u']:.4g}",
                f"{kw['c_0']:.4g}",
                f"{hold['coverage']:.2f}",
                f"{hold['mae']:.4g}",
                f"logged decisions reproduced {fit['logged_agreement']:.2f}; at most "
                f"{fit['perturbation']['max_changed_fraction']:.2f} change for c x 0.5-1.5",
            ]
        )
    if not rows:
        return []
    md += _table(
        ["task", "decisions (fit / holdout)", "c_u", "c_0", "holdout coverage", "holdout MAE", "decisions"], rows
    )
    md.append("")
    return md


def _summary_section(summaries: Mapping[str, Summary], dec: int, unit: str) -> list[str]:
    """The per-method summary over seeds of a task (Table III's shape)."""
    md = [f"### Per-method summary over seeds ({unit}; Table III shape)", ""]
    md += _table(
        ["method", "n seeds", "mean", "worst", "CVaR_40", "CI95"],
        [
            [
                method_label(m),
                str(sm.n),
                _fmt(sm.mean, digits=dec),
                _fmt(sm.worst, digits=dec),
                _fmt(sm.cvar, digits=dec),
                _ci(sm, dec),
            ]
            for m, sm in summaries.items()
        ],
    )
    md.append("")
    return md


def _paired_section(
    task_comparisons: Sequence[tuple[str, PairedComparison, float]], reference: str, lam: float, dec: int
) -> list[str]:
    """The paired comparisons ``reference - method`` of a task (Table IV's shape), given as (method, cmp, Holm p)."""
    rows = [
        [
            f"{method_label(reference)} - {method_label(method)}",
            str(cmp.n),
            _fmt(cmp.delta_mean, True, dec),
            _fmt(cmp.delta_worst, True, dec),
            _fmt(cmp.delta_cvar, True, dec),
            _fmt(cmp.delta_j, True, dec),
            _fmt_p(cmp.p_value),
            _fmt_p(p_h),
            _fmt(cmp.cohens_d, True, 3),
            _reading(cmp, p_h, reference),
        ]
        for method, cmp, p_h in task_comparisons
    ]
    md = [f"### Paired comparisons, {method_label(reference)} - method (Table IV shape)", ""]
    if rows:
        md += _table(
            [
                "comparison",
                "n pairs",
                "Delta mean",
                "Delta worst",
                "Delta CVaR_40",
                f"Delta J_lambda (lambda={lam:g})",
                "p (sign-flip)",
                "p (Holm)",
                "d_z",
                "reading",
            ],
            rows,
        )
    else:
        md.append(f"No paired comparison: `{reference}` has no runs on this task, or no other method does.")
    md.append("")
    return md


def _ablation_section(task: _Task, summaries: Mapping[str, Summary], dec: int) -> list[str]:
    """The ablations of CORE on a task and their gate x history interaction residual (empty without ablations)."""
    if "core" not in task.scores or not any(m in task.scores for m in ABLATIONS):
        return []
    md = ["### Ablations (full = CORE)", ""]
    abl_rows = []
    for m in ("core", *ABLATIONS):
        if m not in task.scores:
            continue
        sm = summaries[m]
        if m == "core":
            abl_rows.append([method_label(m), str(sm.n), _fmt(sm.mean, digits=dec), _fmt(sm.cvar, digits=dec), "", ""])
            continue
        a, b = _paired(task, m, "core")
        delta = _fmt(float(np.mean(a - b)), True, dec) if a.size else "n/a"
        abl_rows.append(
            [
                method_label(m),
                str(sm.n),
                _fmt(sm.mean, digits=dec),
                _fmt(sm.cvar, digits=dec),
                delta,
                str(a.size),
            ]
        )
    md += _table(["variant", "n seeds", "mean", "CVaR_40", "variant - full (paired mean)", "n pairs"], abl_rows)
    md.append("")
    four = ("core", "core_no_gate", "core_no_history", "core_no_history_no_gate")
    if not all(m in task.scores for m in four):
        return md + [
            "Interaction residual: needs core, core_no_gate, core_no_history and core_no_history_no_gate on this task.",
            "",
        ]
    seeds = sorted(set.intersection(*(set(task.scores[m]) for m in four)))
    if seeds:
        arrays = [[task.scores[m][s] for s in seeds] for m in four]
        res = interaction_residual(*arrays)
        md += [
            "Gate x history interaction residual r = J(full) - J(no gate) - J(no history) + "
            "J(no history + no gate), per paired seed: "
            f"mean {_fmt(res.mean, True, dec)} over {res.n} seeds "
            f"(sign-flip p = {_fmt_p(res.p_value)}, not adjusted for multiplicity"
            f"{'; not significant' if res.p_value >= SIGNIFICANCE else ''}). "
            "r < 0: removing both costs more than the two removals separately (worse than additive).",
            "",
        ]
    return md


def _scenario_section(
    matrix: Mapping[str, Mapping[str, float]], presets: Sequence[str], dec: int, unit: str
) -> list[str]:
    """The scenario matrix of a task: mean score per method and shift preset, best in bold (empty without presets)."""
    if not presets:
        return []
    md = [f"### Scenario matrix (mean {unit} over seeds per shift preset; best in bold)", ""]
    best = {p: max((matrix[m][p] for m in matrix if p in matrix[m]), default=math.nan) for p in presets}
    srows = []
    for m in sort_methods(list(matrix)):
        cells = []
        for p in presets:
            v = matrix[m].get(p)
            cell = _fmt(v, digits=dec)
            cells.append(f"**{cell}**" if v is not None and v == best[p] else cell)
        srows.append([method_label(m), *cells])
    md += _table(["method", *presets], srows)
    md.append("")
    return md


def _closest_pair_outcomes(
    task: _Task, reference: str, other: str, metric: str
) -> tuple[dict[str, np.ndarray], list[int]]:
    """The primary-preset episode outcomes of ``reference`` and ``other`` pooled over their paired seeds."""
    seeds = sorted(set(task.scores[reference]) & set(task.scores[other]))
    pooled: dict[str, np.ndarray] = {}
    for m in (reference, other):
        chunks = []
        for s in seeds:
            run = task.runs[m][s]
            primary = str((run.get("eval") or {}).get("primary_preset", ""))
            vals = _preset_values(run, primary, metric)
            if vals is not None:
                chunks.append(vals)
        if chunks:
            pooled[m] = np.concatenate(chunks)
    return pooled, seeds


def _training_curves(task: _Task, metric: str) -> dict[str, list[tuple[Any, Any]]]:
    """The training curves ``(timesteps, values)`` of a task's runs per method."""
    curves: dict[str, list[tuple[Any, Any]]] = {}
    for m in sort_methods(list(task.runs)):
        for run in task.runs[m].values():
            c = run.get("curve") or {}
            ys = c.get("success_rate") if metric == "success" and c.get("success_rate") else c.get("mean_return")
            if c.get("timesteps") and ys:
                curves.setdefault(m, []).append((c["timesteps"], ys))
    return curves


def _gate_run(task: _Task, reference: str) -> dict[str, Any] | None:
    """The first run with a gate log of a task, the reference's first, then the lowest seed in method order."""
    for m in [reference, *sort_methods(list(task.runs))]:
        for s in sorted(task.runs.get(m, {})):
            if task.runs[m][s].get("gate_log"):
                return task.runs[m][s]
    return None


def _task_figures(
    task: _Task,
    root: Path,
    out: Path,
    *,
    summaries: Mapping[str, Summary],
    task_comparisons: Sequence[tuple[str, PairedComparison, float]],
    matrix: Mapping[str, Mapping[str, float]],
    presets: Sequence[str],
    metric: str,
    reference: str,
) -> list[str]:
    """Draw the figures of a task into ``out`` and list them (with a note when the gate log is missing)."""
    slug = _slug(task.name)
    unit = _unit(metric)
    md: list[str] = []
    task_figs: list[tuple[str, Path]] = []
    if summaries:
        task_figs.append(
            (
                "mean vs CVaR_40",
                figures.mean_vs_cvar(
                    summaries, out / f"mean_vs_cvar_{slug}.png", f"{task.name}: mean vs CVaR$_{{40}}$", unit
                ),
            )
        )
    closest = [(abs(c.delta_mean), m) for m, c, _ in task_comparisons]
    if closest:
        pooled, seeds = _closest_pair_outcomes(task, reference, min(closest)[1], metric)
        if len(pooled) == 2:
            task_figs.append(
                (
                    f"{'return' if metric == 'return' else 'success'} CDFs of the closest pair",
                    figures.outcome_cdfs(
                        pooled,
                        out / f"cdf_{slug}.png",
                        f"{task.name}: closest pair, {len(seeds)} paired seeds pooled",
                        "episode return" if metric == "return" else "episode success (0/1)",
                    ),
                )
            )
    if presets:
        task_figs.append(
            (
                "scenario matrix",
                figures.scenario_matrix(
                    matrix, out / f"scenario_{slug}.png", f"{task.name}: scenario matrix", f"mean {unit}", presets
                ),
            )
        )
    curves = _training_curves(task, metric)
    if curves:
        task_figs.append(
            (
                "learning curves",
                figures.learning_curves(
                    curves,
                    out / f"curves_{slug}.png",
                    f"{task.name}: learning curves",
                    "training success rate" if metric == "success" else "training episode return",
                ),
            )
        )
    gate_run = _gate_run(task, reference)
    if gate_run is not None:
        records = _gate_log_records(root, gate_run)
        if records:
            task_figs.append(
                (
                    f"gate timeline of {gate_run['run_id']}",
                    figures.gate_timeline(
                        records, out / f"gate_timeline_{slug}.png", f"{task.name}: gate of {gate_run['run_id']}"
                    ),
                )
            )
        else:
            md += [f"Gate log of {gate_run['run_id']} missing or empty: no gate timeline.", ""]
    if task_figs:
        md += ["### Figures", ""]
        md += [f"- {name}: ![{name}]({p.name})" for name, p in task_figs]
        md.append("")
    return md


def _task_section(
    task: _Task,
    root: Path,
    out: Path,
    comparisons: Sequence[tuple[_Task, str, PairedComparison]],
    holm_of: Mapping[tuple[str, str], float],
    metric: str,
    reference: str,
    lam: float,
) -> list[str]:
    """The section of one task: summary, paired comparisons, ablations, scenario matrix and figures."""
    md = [f"## Task {task.name}", "", f"Environment `{task.key}`.", ""]
    methods = sort_methods(list(task.scores))
    summaries = {m: summary(list(task.scores[m].values())) for m in methods}
    dec = _decimals([v for m in methods for v in task.scores[m].values()])
    unit = _unit(metric)
    task_comparisons = [(m, c, holm_of[(task.key, m)]) for t, m, c in comparisons if t is task]
    matrix, presets = _scenario(task, metric)
    md += _summary_section(summaries, dec, unit)
    md += _paired_section(task_comparisons, reference, lam, dec)
    md += _gate_section(task, root, reference)
    md += _ablation_section(task, summaries, dec)
    md += _scenario_section(matrix, presets, dec, unit)
    md += _task_figures(
        task,
        root,
        out,
        summaries=summaries,
        task_comparisons=task_comparisons,
        matrix=matrix,
        presets=presets,
        metric=metric,
        reference=reference,
    )
    return md


def _aggregate_input(tasks: Sequence[_Task], metric: str) -> tuple[dict[str, np.ndarray], list[str], str]:
    """The normalised ``(n_seeds, n_tasks)`` scores per method, the methods left out (and why), the note on the
    normalisation."""
    agg_input = {}
    task_by_key = {t.key: t for t in tasks}
    if metric == "return":
        normalised = minmax_normalize(
            {t.key: {m: [t.scores[m][s] for s in sorted(t.scores[m])] for m in t.scores} for t in tasks}
        )
        norm_note = (
            "Scores are min-max normalised per task over all runs of that task (every method and seed): "
            "0 = the worst run of the task, 1 = the best. They compare the methods of this folder only."
        )
    else:
        normalised = {
            t.key: {m: np.array([t.scores[m][s] for s in sorted(t.scores[m])]) for m in t.scores} for t in tasks
        }
        norm_note = "Success rates are used as they are (already in [0, 1])."
    all_methods = sort_methods(sorted({m for t in tasks for m in t.scores}))
    left_out = []
    for m in all_methods:
        if not all(m in task_by_key[k].scores for k in task_by_key):
            left_out.append(f"{method_label(m)} (not run on every task)")
            continue
        common = sorted(set.intersection(*(set(task_by_key[k].scores[m]) for k in task_by_key)))
        if not common:
            left_out.append(f"{method_label(m)} (no seed common to all tasks)")
            continue
        cols = []
        for k in sorted(task_by_key):
            seeds = sorted(task_by_key[k].scores[m])
            cols.append([normalised[k][m][seeds.index(s)] for s in common])
        agg_input[m] = np.asarray(cols, dtype=np.float64).T  # (n_seeds, n_tasks)
    return agg_input, left_out, norm_note


def _aggregate_section(tasks: Sequence[_Task], out: Path, metric: str, reps: int, seed: int) -> list[str]:
    """The aggregate over tasks (rliable IQM and mean, performance profile) and its two figures."""
    md = ["## Aggregate over tasks (rliable)", ""]
    agg_input, left_out, norm_note = _aggregate_input(tasks, metric)
    md += [
        norm_note
        + f" IQM and mean over (seed, task) with 95% stratified-bootstrap percentile intervals ({reps} replicates, "
        f"seed {seed}); seeds used: those every task has for the method.",
        "",
    ]
    if left_out:
        md += ["Left out of the aggregate: " + "; ".join(left_out) + ".", ""]
    if not agg_input:
        return md + ["No method has scores on every task.", ""]
    try:
        estimates = aggregate_estimates(agg_input, reps=reps, seed=seed)
        profile = performance_profile(agg_input, reps=reps, seed=seed)
    except ImportError as exc:
        return md + [f"Aggregate unavailable: {exc}", ""]
    md += _table(
        ["method", "n seeds", "n tasks", "IQM", "IQM 95% CI", "mean", "mean 95% CI"],
        [
            [
                method_label(m),
                str(agg_input[m].shape[0]),
                str(agg_input[m].shape[1]),
                _fmt(e["iqm"].point, digits=3),
                f"[{_fmt(e['iqm'].low, digits=3)}, {_fmt(e['iqm'].high, digits=3)}]",
                _fmt(e["mean"].point, digits=3),
                f"[{_fmt(e['mean'].low, digits=3)}, {_fmt(e['mean'].high, digits=3)}]",
            ]
            for m, e in ((m, estimates[m]) for m in sort_methods(list(estimates)))
        ],
    )
    label = "normalised return" if metric == "return" else "success rate"
    agg_path = figures.aggregate_intervals(
        estimates, out / "aggregate.png", f"Aggregate over {len(tasks)} task(s)", label
    )
    prof_path = figures.performance_profile_plot(
        profile, out / "performance_profile.png", "Performance profile", f"{label} threshold tau"
    )
    md += [
        "",
        f"- aggregate IQM and mean: ![aggregate]({agg_path.name})",
        f"- performance profile: ![performance profile]({prof_path.name})",
        "",
    ]
    return md


def _budget_section(runs: Sequence[Mapping[str, Any]], tasks: Sequence[_Task], tolerance: float) -> list[str]:
    """The budget-parity audit: env steps (total, train, gate) per task and method, and the spread per task."""
    audit = budget_parity(runs, tolerance=tolerance)
    md = ["## Budget-parity audit (environment steps)", ""]
    md += [
        f"Max relative spread of mean total env steps between methods of a task: "
        f"{100 * audit.max_rel_delta:.2f}% (tolerance {100 * audit.tolerance:.0f}%): **{audit.flag}**. "
        "Total = train + gate steps (CORE's gate episodes count against its budget).",
        "",
    ]
    brows = []
    for task in tasks:
        for m in sort_methods(list(audit.per_task.get(task.key, {}))):
            st = audit.per_task[task.key][m]
            tot, tr, gt = st["total"], st["train"], st["gate"]
            share = gt.mean / tot.mean if tot.mean and math.isfinite(gt.mean) else math.nan
            brows.append(
                [
                    task.name,
                    method_label(m),
                    str(tot.n_runs),
                    ", ".join(str(b) for b in audit.budget.get(task.key, {}).get(m, [])) or "n/a",
                    f"{tot.mean:.0f} ({tot.min:.0f}-{tot.max:.0f})",
                    f"{tr.mean:.0f}",
                    f"{gt.mean:.0f}",
                    f"{100 * share:.1f}%" if math.isfinite(share) else "n/a",
                ]
            )
        if task.key in audit.rel_delta:
            brows.append([task.name, "(spread)", "", "", f"{100 * audit.rel_delta[task.key]:.2f}%", "", "", ""])
    md += _table(
        ["task", "method", "runs", "budget", "total mean (min-max)", "train mean", "gate mean", "gate share"], brows
    )
    md.append("")
    return md


def _gate_audit_section(folder: str | os.PathLike[str] | None) -> list[str]:
    """The gate audit's summary (``benchmarks/gate_audit.py``), when a folder of it is given."""
    md = ["## Gate audit", ""]
    if folder is None:
        return md + [
            "Not included: pass `--gate-audit DIR`, a folder written by `benchmarks/gate_audit.py` (the deployed "
            "decisions re-judged on 64 or more fresh matched seeds).",
            "",
        ]
    path = Path(folder) / "summary.md"
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no gate audit summary (run benchmarks/gate_audit.py --out {folder})")
    return md + [f"From `{path}`:", "", path.read_text(encoding="utf-8").strip(), ""]


def _failed_section(runset: RunSet) -> list[str]:
    """The failed runs with their error, then the unreadable run files."""
    md = ["## Failed runs", ""]
    if runset.failed:
        frows = []
        for r in runset.failed:
            err = r.get("error") or {}
            msg = str(err.get("message", "")).replace("|", "\\|").replace("\n", " ")
            frows.append(
                [
                    str(r.get("run_id")),
                    str(r.get("task_name") or r.get("task")),
                    str(r.get("method")),
                    str(r.get("seed")),
                    str(err.get("type", "")),
                    msg[:300],
                ]
            )
        md += _table(["run", "task", "method", "seed", "error type", "message"], frows)
    else:
        md.append("None.")
    md.append("")
    if runset.unreadable:
        md += ["Unreadable files:", ""] + [f"- `{p}`: {reason}" for p, reason in runset.unreadable] + [""]
    return md


def _versions_section(runset: RunSet) -> list[str]:
    """The package versions of all runs, the distinct configs per method and the sweep spec."""
    md = ["## Versions and configuration", ""]
    versions: dict[str, set[str]] = {}
    for r in runset.ok + runset.failed:
        for k, v in (r.get("versions") or {}).items():
            versions.setdefault(str(k), set()).add(str(v))
    if versions:
        md += _table(["package", "version(s)"], [[k, ", ".join(sorted(v))] for k, v in sorted(versions.items())])
        md.append("")
    configs: dict[str, dict[str, list[str]]] = {}
    for r in runset.ok:
        text = json.dumps(r.get("config"), indent=2, sort_keys=True, default=str)
        configs.setdefault(str(r["method"]), {}).setdefault(text, []).append(str(r.get("task_name") or r["task"]))
    for m in sort_methods(list(configs)):
        for text, where in configs[m].items():
            md += [
                f"Config of `{m}` ({', '.join(sorted(set(where)))}; {len(where)} runs):",
                "",
                "```json",
                text,
                "```",
                "",
            ]
    if runset.spec_text is not None:
        md += ["Sweep spec (`spec.yaml`):", "", "```yaml", runset.spec_text.rstrip("\n"), "```", ""]
    return md


def _write_atomically(path: Path, md: Sequence[str]) -> Path:
    """Write the lines ``md`` to ``path`` through a temporary file and a rename; return ``path``."""
    atomic_write_text(path, "\n".join(md) + "\n")
    return path


def write_report(
    results_dir: str | os.PathLike[str],
    out_dir: str | os.PathLike[str] | None = None,
    metric: str = "return",
    reference: str = "core",
    lam: float = PAPER_LAMBDA,
    reps: int = 2000,
    seed: int = 0,
    budget_tolerance: float = 0.05,
    gate_audit: str | os.PathLike[str] | None = None,
    join: Sequence[str | os.PathLike[str]] = (),
    methods: Sequence[str] | None = None,
    seeds: Sequence[int] | None = None,
) -> Path:
    """Write ``<out_dir>/report.md`` and its PNG figures for the runs of ``results_dir``; return the path.

    Args:
        results_dir: a results folder (``runs/*.json``), or ``FOLDER:OLD=NEW`` to read its method OLD as NEW.
        out_dir: where to write (default ``results_dir/report``).
        metric: ``"return"`` (mean_return) or ``"success"`` (success_rate) as the per-seed score.
        reference: the method every other is compared with (``reference - method``).
        lam: lambda of ``Delta J_lambda = Delta Mean + lambda Delta CVaR_40`` (default: the paper's 0.95).
        reps: bootstrap replicates of the aggregate intervals and the performance profile.
        seed: seed of those bootstraps.
        budget_tolerance: the budget-parity audit's PASS threshold on the relative step spread.
        gate_audit: a folder written by ``benchmarks/gate_audit.py``; its ``summary.md`` goes into the report.
        join: more results folders (each ``FOLDER`` or ``FOLDER:OLD=NEW``) whose runs join the comparison: a
            method that ran in a sweep of its own beside the others (``load_sources``).
        methods: only these methods (after the renames); None: every method.
        seeds: only these seeds; None: every seed.
    """
    if metric not in METRICS:
        raise ValueError(f"metric must be one of {METRICS}, got {metric!r}")
    root = parse_source(results_dir)[0]
    runset = load_sources([results_dir, *join], methods, seeds)
    out = Path(out_dir) if out_dir is not None else root / "report"
    out.mkdir(parents=True, exist_ok=True)
    tasks, score_notes = _tasks(runset.ok, metric)
    md = _header_lines(root, runset, tasks, score_notes, metric, reference, lam)
    comparisons, holm_of = _reference_comparisons(tasks, reference, lam)
    md += _verdict_section(tasks, comparisons, holm_of, reference)
    for task in tasks:
        md += _task_section(task, root, out, comparisons, holm_of, metric, reference, lam)
    md += _aggregate_section(tasks, out, metric, reps, seed)
    md += _budget_section(runset.ok, tasks, budget_tolerance)
    md += _calibration_section(tasks, root, reference)
    md += _gate_audit_section(gate_audit)
    md += _failed_section(runset)
    md += _versions_section(runset)
    return _write_atomically(out / "report.md", md)


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m sb3_core.evidence report RESULTS_DIR [--join FOLDER ...] [--methods M ...] [--seeds S ...]
    [--out DIR] [--metric return|success] [--reference core] [--lam 0.95] [--gate-audit DIR]``."""
    parser = argparse.ArgumentParser(
        prog="python -m sb3_core.evidence report",
        description="Write report.md and figures (PNG) for a results folder of the sweep runner.",
    )
    parser.add_argument("results_dir", help="results folder (with runs/*.json); FOLDER:OLD=NEW renames a method")
    parser.add_argument(
        "--join",
        nargs="+",
        default=[],
        metavar="FOLDER",
        help="more results folders (FOLDER or FOLDER:OLD=NEW) whose runs join the comparison",
    )
    parser.add_argument("--methods", nargs="+", default=None, help="only these methods (after any renames)")
    parser.add_argument("--seeds", nargs="+", type=int, default=None, help="only these seeds")
    parser.add_argument("--out", default=None, help="output folder (default: RESULTS_DIR/report)")
    parser.add_argument("--metric", choices=METRICS, default="return", help="per-seed score (default: return)")
    parser.add_argument("--reference", default="core", help="method compared with every other (default: core)")
    parser.add_argument(
        "--lam", type=float, default=PAPER_LAMBDA, help=f"lambda of Delta J_lambda (default {PAPER_LAMBDA})"
    )
    parser.add_argument("--reps", type=int, default=2000, help="bootstrap replicates (default 2000)")
    parser.add_argument("--seed", type=int, default=0, help="bootstrap seed (default 0)")
    parser.add_argument(
        "--gate-audit", default=None, help="a folder of benchmarks/gate_audit.py whose summary.md to include"
    )
    args = parser.parse_args(argv)
    try:
        path = write_report(
            args.results_dir,
            args.out,
            metric=args.metric,
            reference=args.reference,
            lam=args.lam,
            reps=args.reps,
            seed=args.seed,
            gate_audit=args.gate_audit,
            join=args.join,
            methods=args.methods,
            seeds=args.seeds,
        )
    except (FileNotFoundError, ValueError) as exc:
        print(f"report: error: {exc}", file=sys.stderr)
        return 2
    print(f"wrote {path}")
    return 0
