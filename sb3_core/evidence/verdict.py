"""The verdict of a sweep and the gate logs behind it.

The paper's claim, per task: at equal env steps CORE raises the worst seed and CVaR_40 against a baseline
(PPO-CVaR in the paper; CORE's no-gate ablation and the separate gate for the gate's floor) without lowering the
mean. :func:`check_claim` reads one paired comparison that way. Where CORE loses, :func:`gate_log_stats`
summarises what its gate did in a run: how often it promoted, the longest streak of rollbacks, how many decisions
had no evidence, how the split moved from the first to the last third of training, and how the final decision
went.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from sb3_core.evidence.stats import PairedComparison

__all__ = ["ClaimCheck", "GateLogStats", "check_claim", "gate_log_stats", "longest_streak", "split_into_phases"]


@dataclass(frozen=True)
class ClaimCheck:
    """CORE against one baseline on one task's paired seeds.

    Attributes:
        raises_worst: ``min(core) - min(baseline) > 0``.
        raises_cvar: ``CVaR_40(core) - CVaR_40(baseline) > 0``.
        lowers_mean: ``mean(core - baseline) < 0`` with a Holm-adjusted p below the significance level.
        p_holm: that Holm-adjusted p of the mean difference.
    """

    raises_worst: bool
    raises_cvar: bool
    lowers_mean: bool
    p_holm: float

    @property
    def holds(self) -> bool:
        """The claim: both tail measures raised and the mean not credibly lowered."""
        return self.raises_worst and self.raises_cvar and not self.lowers_mean

    def reading(self) -> str:
        """``"yes"``, or ``"no: "`` and what failed."""
        if self.holds:
            return "yes"
        failed = []
        if not self.raises_worst:
            failed.append("worst seed not raised")
        if not self.raises_cvar:
            failed.append("CVaR_40 not raised")
        if self.lowers_mean:
            failed.append(f"mean lowered (Holm p {self.p_holm:.4f})")
        return "no: " + ", ".join(failed)


def check_claim(comparison: PairedComparison, p_holm: float, significance: float = 0.05) -> ClaimCheck:
    """Read ``core - baseline`` as the paper's claim (module docstring).

    A tie on the worst seed or on CVaR_40 does not raise it. A lower mean counts only when the sign-flip test of
    the mean difference, Holm-adjusted over the report's family, is below ``significance``: with few seeds a
    small negative difference is not evidence of a loss, and the table shows its sign beside the reading.

    :param comparison: ``core - baseline`` on paired seeds (:func:`~sb3_core.evidence.stats.compare_paired`)
    :param p_holm: the Holm-adjusted p of its mean difference
    :param significance: the level below which a lower mean counts
    :return: the three parts of the claim
    """
    lowers = comparison.delta_mean < 0 and math.isfinite(p_holm) and p_holm < significance
    return ClaimCheck(
        raises_worst=comparison.delta_worst > 0,
        raises_cvar=comparison.delta_cvar > 0,
        lowers_mean=bool(lowers),
        p_holm=float(p_holm),
    )


def longest_streak(decisions: Sequence[str], value: str) -> int:
    """The length of the longest run of consecutive ``value`` in ``decisions`` (0 if it never occurs).

    :param decisions: decisions in order, e.g. ``["promote", "rollback", "rollback", "monitor"]``
    :param value: the decision counted, e.g. ``"rollback"``
    :return: e.g. 2 for the example and ``"rollback"``
    """
    longest = current = 0
    for decision in decisions:
        current = current + 1 if decision == value else 0
        longest = max(longest, current)
    return longest


def split_into_phases(decisions: Sequence[str], phases: int = 3) -> list[list[str]]:
    """Cut ``decisions`` into ``phases`` consecutive parts of nearly equal length, the longer parts first.

    With ``n = len(decisions)`` the first ``n mod phases`` parts hold ``n // phases + 1`` decisions and the others
    ``n // phases`` (some empty when ``n < phases``), so the parts are the thirds of a run's training for
    ``phases=3``.

    :param decisions: decisions in order, e.g. five of them
    :param phases: how many parts, at least 1
    :return: e.g. parts of 2, 2 and 1 decisions for five decisions in 3 phases
    """
    if phases < 1:
        raise ValueError(f"phases must be at least 1, got {phases}")
    size, extra = divmod(len(decisions), phases)
    parts, start = [], 0
    for k in range(phases):
        stop = start + size + (1 if k < extra else 0)
        parts.append(list(decisions[start:stop]))
        start = stop
    return parts


@dataclass(frozen=True)
class GateLogStats:
    """What the gate did in one run, from its gate log (one :class:`~sb3_core.common.records.GateRecord` a line).

    Attributes:
        decisions: the training decisions (every record but the final decision).
        promotions / monitors / rollbacks: how those split.
        no_evidence: training decisions without evidence (reason ``"no_evidence"``: every paired difference
            zero, or too few pairs).
        longest_rollback_streak: the most consecutive rollbacks among the training decisions.
        final_decision: the final decision of ``learn()`` (``None`` when the run had none).
        by_third: ``(promotions, monitors, rollbacks)`` in each third of the training decisions
            (:func:`split_into_phases`), to show whether the gate grows stricter as training goes on.
    """

    decisions: int
    promotions: int
    monitors: int
    rollbacks: int
    no_evidence: int
    longest_rollback_streak: int
    final_decision: str | None
    by_third: tuple[tuple[int, int, int], ...]

    @property
    def promotion_rate(self) -> float:
        """``promotions / decisions`` (NaN without decisions)."""
        return self.promotions / self.decisions if self.decisions else math.nan

    @property
    def rollback_rate(self) -> float:
        """``rollbacks / decisions`` (NaN without decisions)."""
        return self.rollbacks / self.decisions if self.decisions else math.nan


def gate_log_stats(records: Sequence[Mapping[str, Any]]) -> GateLogStats:
    """Summarise one run's gate log (its records in order).

    :param records: the run's gate records as read from its JSON lines
    :return: the counts, the longest rollback streak, the split by third of training and the final decision
    """
    training = [r for r in records if not r.get("final")]
    finals = [r for r in records if r.get("final")]
    decisions = [str(r["decision"]) for r in training]
    return GateLogStats(
        decisions=len(decisions),
        promotions=decisions.count("promote"),
        monitors=decisions.count("monitor"),
        rollbacks=decisions.count("rollback"),
        no_evidence=sum(1 for r in training if r.get("reason") == "no_evidence"),
        longest_rollback_streak=longest_streak(decisions, "rollback"),
        final_decision=str(finals[-1]["decision"]) if finals else None,
        by_third=tuple(
            (part.count("promote"), part.count("monitor"), part.count("rollback"))
            for part in split_into_phases(decisions, 3)
        ),
    )
