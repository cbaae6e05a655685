"""Figures of the evidence report: one function per figure, each saving a PNG and returning its path.

Drawn on matplotlib's Agg canvas through ``matplotlib.figure.Figure`` directly (no pyplot: no global state,
no display needed, safe to call from worker processes). Methods keep one colour and one label everywhere
(:func:`method_label`, :func:`method_color`).
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Rectangle
from numpy.typing import ArrayLike

from sb3_core.evidence.stats import Interval, PerformanceProfile, Summary, t_half_width

__all__ = [
    "METHOD_LABELS",
    "METHOD_ORDER",
    "aggregate_intervals",
    "gate_timeline",
    "learning_curves",
    "mean_vs_cvar",
    "method_color",
    "method_label",
    "outcome_cdfs",
    "performance_profile_plot",
    "scenario_matrix",
    "sort_methods",
]

#: Display order: the reference, its ablations, then the baselines.
METHOD_ORDER: tuple[str, ...] = (
    "core",
    "core_no_gate",
    "core_separate_gate",
    "core_no_robust",
    "core_no_history",
    "core_no_history_no_gate",
    "ppo_cvar",
    "trpo_u",
    "recurrent_ppo",
    "ppo",
)
METHOD_LABELS: dict[str, str] = {
    "core": "CORE",
    "core_no_gate": "CORE, no gate",
    "core_separate_gate": "CORE, separate gate",
    "core_no_robust": "CORE, no robust",
    "core_no_history": "CORE, no history",
    "core_no_history_no_gate": "CORE, no history + no gate",
    "ppo_cvar": "PPO-CVaR",
    "trpo_u": "TRPO-U",
    "recurrent_ppo": "RecurrentPPO",
    "ppo": "PPO",
}
_PALETTE = (
    "#1f77b4",  # core
    "#17becf",  # core_no_gate
    "#393b79",  # core_separate_gate
    "#9467bd",  # core_no_robust
    "#8c564b",  # core_no_history
    "#e377c2",  # core_no_history_no_gate
    "#d62728",  # ppo_cvar
    "#ff7f0e",  # trpo_u
    "#2ca02c",  # recurrent_ppo
    "#7f7f7f",  # ppo
    "#bcbd22",
    "#637939",
    "#843c39",
    "#7b4173",
)
_DECISION_COLORS = {"promote": "#2ca02c", "monitor": "#ff9f1c", "rollback": "#d62728"}


def method_label(method: str) -> str:
    return METHOD_LABELS.get(method, method)


def sort_methods(methods: Sequence[str] | Any) -> list[str]:
    """Known methods in :data:`METHOD_ORDER`, then the others alphabetically."""
    known = [m for m in METHOD_ORDER if m in methods]
    return known + sorted(m for m in methods if m not in METHOD_ORDER)


def method_color(method: str) -> str:
    if method in METHOD_ORDER:
        return _PALETTE[METHOD_ORDER.index(method)]
    return _PALETTE[len(METHOD_ORDER) + sum(map(ord, method)) % (len(_PALETTE) - len(METHOD_ORDER))]


def _figure(width: float, height: float, nrows: int = 1, ncols: int = 1, **kw: Any) -> tuple[Figure, Any]:
    fig = Figure(figsize=(width, height), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(nrows, ncols, squeeze=False, **kw)
    return fig, axes


def _save(fig: Figure, path: str | os.PathLike[str]) -> Path:
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=120)
    return out


def mean_vs_cvar(
    summaries: Mapping[str, Summary], path: str | os.PathLike[str], title: str, unit: str = "return"
) -> Path:
    """Scatter of each method's mean over seeds (x) against its CVaR_40 over seeds (y), points labelled.

    Up and to the right is better; the diagonal marks CVaR = mean (no spread between seeds).
    """
    fig, axes = _figure(6.4, 4.8)
    ax = axes[0, 0]
    xs, ys = [], []
    for method in sort_methods(list(summaries)):
        s = summaries[method]
        xs.append(s.mean)
        ys.append(s.cvar)
        ax.scatter([s.mean], [s.cvar], s=60, color=method_color(method), zorder=3, edgecolor="black", linewidth=0.5)
        ax.annotate(
            f"{method_label(method)} (n={s.n})",
            (s.mean, s.cvar),
            textcoords="offset points",
            xytext=(6, 4),
            fontsize=8,
        )
    if xs:
        lo, hi = min(xs + ys), max(xs + ys)
        pad = 0.05 * (hi - lo) if hi > lo else 1.0
        ax.plot(
            [lo - pad, hi + pad], [lo - pad, hi + pad], color="0.7", linestyle=":", linewidth=1, label="CVaR = mean"
        )
        ax.legend(loc="lower right", fontsize=8)
    ax.set_xlabel(f"mean over seeds ({unit})")
    ax.set_ylabel(f"CVaR$_{{40}}$ over seeds ({unit})")
    ax.set_title(title)
    ax.grid(True, alpha=0.3)
    return _save(fig, path)


def outcome_cdfs(
    samples: Mapping[str, ArrayLike], path: str | os.PathLike[str], title: str, xlabel: str = "episode return"
) -> Path:
    """Empirical CDFs of per-episode outcomes (returns or successes), one step curve per method.

    A curve further right (below the other) is better: fewer episodes at or below each value.
    """
    fig, axes = _figure(6.4, 4.4)
    ax = axes[0, 0]
    for k, method in enumerate(sort_methods(list(samples))):
        x = np.sort(np.asarray(samples[method], dtype=np.float64).ravel())
        x = x[np.isfinite(x)]
        if x.size == 0:
            continue
        y = np.arange(1, x.size + 1) / x.size
        ax.step(
            np.concatenate([[x[0]], x]),
            np.concatenate([[0.0], y]),
            where="post",
            color=method_color(method),
            label=f"{method_label(method)} ({x.size} episodes)",
            linewidth=1.8,
            linestyle=("-", "--", ":", "-.")[k % 4],
        )
    ax.set_xlabel(xlabel)
    ax.set_ylabel("fraction of episodes <= x")
    ax.set_ylim(0.0, 1.02)
    ax.set_title(title)
    ax.grid(True, alpha=0.3)
    ax.legend(loc="upper left", fontsize=8)
    return _save(fig, path)


def scenario_matrix(
    matrix: Mapping[str, Mapping[str, float]],
    path: str | os.PathLike[str],
    title: str,
    value_label: str = "mean return",
    presets: Sequence[str] | None = None,
) -> Path:
    """Heatmap of methods (rows) x shift presets (columns); the best method of each preset is outlined and
    starred (higher is better)."""
    methods = sort_methods(list(matrix))
    cols = list(presets) if presets is not None else sorted({p for row in matrix.values() for p in row})
    values = np.array([[matrix[m].get(p, math.nan) for p in cols] for m in methods], dtype=np.float64)
    fig, axes = _figure(1.8 + 1.5 * max(1, len(cols)), 1.4 + 0.45 * max(1, len(methods)))
    ax = axes[0, 0]
    finite = values[np.isfinite(values)]
    im = ax.imshow(
        np.ma.masked_invalid(values),
        cmap="viridis",
        aspect="auto",
        vmin=float(finite.min()) if finite.size else 0.0,
        vmax=float(finite.max()) if finite.size else 1.0,
    )
    fig.colorbar(im, ax=ax, label=value_label)
    ax.set_xticks(range(len(cols)), cols)
    ax.set_yticks(range(len(methods)), [method_label(m) for m in methods])
    ax.set_xlabel("shift preset")
    mid = float(np.nanmean(finite)) if finite.size else 0.0
    for j in range(len(cols)):
        column = values[:, j]
        best = int(np.nanargmax(column)) if np.isfinite(column).any() else -1
        for i in range(len(methods)):
            v = values[i, j]
            text = "n/a" if not math.isfinite(v) else f"{v:.4g}" + (" *" if i == best else "")
            ax.text(j, i, text, ha="center", va="center", fontsize=8, color="black" if v > mid else "white")
        if best >= 0:
            ax.add_patch(Rectangle((j - 0.5, best - 0.5), 1, 1, fill=False, edgecolor="red", linewidth=2))
    ax.set_title(f"{title}\n(* and red box: best method per preset)")
    return _save(fig, path)


def _mean_ci_on_grid(
    curves: Sequence[tuple[ArrayLike, ArrayLike]], confidence: float = 0.95
) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
    """The seeds' curves on a common grid: ``(grid, mean, half-width of the t-interval of the mean, n seeds)``.

    The half-width is ``t_{(1+c)/2, n-1} sd(ddof=1) / sqrt(n)`` at each grid point (zero for one seed).
    """
    cleaned = []
    for ts, vs in curves:
        t = np.asarray(ts, dtype=np.float64).ravel()
        v = np.asarray(vs, dtype=np.float64).ravel()
        if t.size != v.size:
            continue
        ok = np.isfinite(t) & np.isfinite(v)
        t, v = t[ok], v[ok]
        if t.size >= 2:
            order = np.argsort(t, kind="stable")
            cleaned.append((t[order], v[order]))
    if not cleaned:
        return np.array([]), np.array([]), np.array([]), 0
    lo = max(t[0] for t, _ in cleaned)
    hi = min(t[-1] for t, _ in cleaned)
    if hi <= lo:  # no common range: the longest single curve
        t, v = max(cleaned, key=lambda c: c[0].size)
        return t, v, np.zeros_like(v), 1
    grid = np.linspace(lo, hi, 100)
    stack = np.stack([np.interp(grid, t, v) for t, v in cleaned])
    n = len(cleaned)
    if n < 2:
        return grid, stack[0], np.zeros_like(grid), 1
    return grid, stack.mean(axis=0), t_half_width(stack.std(axis=0, ddof=1), n, confidence), n


def learning_curves(
    curves: Mapping[str, Sequence[tuple[ArrayLike, ArrayLike]]],
    path: str | os.PathLike[str],
    title: str,
    ylabel: str = "training episode return",
) -> Path:
    """Mean over seeds of each method's training curve against environment steps, with a 95% CI band (Student-t
    interval of the mean over seeds).

    ``curves[method]`` lists one ``(timesteps, values)`` pair per seed; the seeds are interpolated onto a
    common grid over the range all of them cover.
    """
    fig, axes = _figure(7.0, 4.4)
    ax = axes[0, 0]
    for method in sort_methods(list(curves)):
        grid, mean, half, n = _mean_ci_on_grid(curves[method])
        if n == 0:
            continue
        color = method_color(method)
        ax.plot(grid, mean, color=color, label=f"{method_label(method)} (n={n})", linewidth=1.6)
        ax.fill_between(grid, mean - half, mean + half, color=color, alpha=0.18, linewidth=0)
    ax.set_xlabel("environment steps")
    ax.set_ylabel(ylabel)
    ax.set_title(f"{title}\n(mean over seeds, 95% CI band)")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8, loc="best")
    return _save(fig, path)


def _column(records: Sequence[Mapping[str, Any]], key: str) -> np.ndarray:
    out = []
    for r in records:
        v = r.get(key)
        out.append(float(v) if isinstance(v, (int, float)) and not isinstance(v, bool) else math.nan)
    return np.asarray(out, dtype=np.float64)


def gate_timeline(records: Sequence[Mapping[str, Any]], path: str | os.PathLike[str], title: str) -> Path:
    """Gate log of one CORE run: per decision the observed (penalised) score as a marker coloured by the
    decision, the thresholds tau_yellow / tau_green as step lines (top); u_candidate and u_incumbent (bottom)."""
    fig, axes = _figure(8.0, 5.6, nrows=2, ncols=1, sharex=True, height_ratios=(2, 1))
    top, bottom = axes[0, 0], axes[1, 0]
    it = _column(records, "iteration")
    if not np.isfinite(it).all():
        it = np.arange(len(records), dtype=np.float64)
    observed = _column(records, "observed_score")
    top.plot(it, observed, color="0.6", linewidth=0.8, zorder=1)
    decisions = [str(r.get("decision")) for r in records]
    for name, color in _DECISION_COLORS.items():
        mask = np.array([d == name for d in decisions], dtype=bool)
        if mask.any():
            top.scatter(it[mask], observed[mask], color=color, s=28, zorder=3, label=f"{name} ({int(mask.sum())})")
    top.step(it, _column(records, "tau_yellow"), where="mid", color="#ff9f1c", linestyle="--", label="tau_yellow")
    top.step(it, _column(records, "tau_green"), where="mid", color="#2ca02c", linestyle="--", label="tau_green")
    top.axhline(0.0, color="black", linewidth=0.6, alpha=0.5)
    top.set_ylabel("observed score\n(paired gain - penalty)")
    top.set_title(title)
    top.grid(True, alpha=0.3)
    top.legend(fontsize=8, ncol=3, loc="best")
    bottom.plot(it, _column(records, "u_candidate"), color="#1f77b4", marker=".", label="u_candidate (U*)")
    bottom.plot(it, _column(records, "u_incumbent"), color="#7f7f7f", marker=".", label="u_incumbent (U)")
    bottom.set_xlabel("gate decision (iteration)")
    bottom.set_ylabel("matched-seed\nuncertainty")
    bottom.grid(True, alpha=0.3)
    bottom.legend(fontsize=8, loc="best")
    return _save(fig, path)


def aggregate_intervals(
    estimates: Mapping[str, Mapping[str, Interval]],
    path: str | os.PathLike[str],
    title: str = "Aggregate over tasks",
    xlabel: str = "normalised score",
) -> Path:
    """IQM and mean over (seed, task) per method as points with 95% stratified-bootstrap CI bars."""
    methods = sort_methods(list(estimates))
    fig, axes = _figure(8.0, 1.4 + 0.45 * max(1, len(methods)), nrows=1, ncols=2, sharey=True)
    for ax, key, name in ((axes[0, 0], "iqm", "IQM"), (axes[0, 1], "mean", "Mean")):
        for i, method in enumerate(methods):
            iv = estimates[method][key]
            ax.errorbar(
                [iv.point],
                [i],
                xerr=[[iv.point - iv.low], [iv.high - iv.point]],
                fmt="o",
                color=method_color(method),
                capsize=4,
                markersize=6,
            )
        ax.set_yticks(range(len(methods)), [method_label(m) for m in methods])
        ax.set_xlabel(xlabel)
        ax.set_title(f"{name} (95% CI)")
        ax.grid(True, axis="x", alpha=0.3)
    axes[0, 0].invert_yaxis()
    fig.suptitle(title)
    return _save(fig, path)


def performance_profile_plot(
    profile: PerformanceProfile,
    path: str | os.PathLike[str],
    title: str = "Performance profile",
    xlabel: str = "normalised score threshold tau",
) -> Path:
    """Run-score distributions: fraction of (seed, task) runs with score > tau, with 95% bootstrap bands."""
    fig, axes = _figure(6.4, 4.4)
    ax = axes[0, 0]
    methods = sort_methods(list(profile.profiles))
    band_alpha = 0.15 if len(methods) <= 4 else 0.06
    for method in methods:
        color = method_color(method)
        ax.plot(profile.taus, profile.profiles[method], color=color, label=method_label(method), linewidth=1.8)
        ax.fill_between(profile.taus, profile.lows[method], profile.highs[method], color=color, alpha=band_alpha)
    ax.set_xlabel(xlabel)
    ax.set_ylabel("fraction of runs with score > tau")
    ax.set_ylim(-0.02, 1.02)
    ax.set_title(title)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8, loc="best")
    return _save(fig, path)
