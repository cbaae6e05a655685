"""The verdict's reading of a paired comparison and the gate-log summary, against hand-computed cases."""

from __future__ import annotations

import dataclasses
import math

import pytest

from sb3_core.evidence.stats import compare_paired
from sb3_core.evidence.verdict import check_claim, gate_log_stats, longest_streak, split_into_phases


def test_check_claim_reads_the_three_parts() -> None:
    # core (-100, -110, -120, -130) against (-105, -115, -118, -140): Delta mean (5 + 5 - 2 + 10) / 4 = +4.5,
    # Delta worst -130 + 140 = +10, Delta CVaR_40 (2 lowest) -125 + 129 = +4
    cmp = compare_paired([-100.0, -110.0, -120.0, -130.0], [-105.0, -115.0, -118.0, -140.0])
    assert (cmp.delta_mean, cmp.delta_worst, cmp.delta_cvar) == (4.5, 10.0, 4.0)
    check = check_claim(cmp, p_holm=1.0)
    assert check.holds and check.reading() == "yes"
    # swapped: both tails lower, the mean lower but not significantly -> no, and the mean is not blamed
    swapped = check_claim(compare_paired([-105.0, -115.0, -118.0, -140.0], [-100.0, -110.0, -120.0, -130.0]), 0.5)
    assert not swapped.holds and not swapped.lowers_mean
    assert swapped.reading() == "no: worst seed not raised, CVaR_40 not raised"
    # a significant loss of the mean fails the claim even with both tails raised
    lowered = check_claim(dataclasses.replace(cmp, delta_mean=-1.0), p_holm=0.01)
    assert lowered.lowers_mean and lowered.reading() == "no: mean lowered (Holm p 0.0100)"
    # ties raise nothing; a NaN p never counts as a loss
    tie = check_claim(compare_paired([1.0, 2.0], [1.0, 2.0]), math.nan)
    assert (tie.raises_worst, tie.raises_cvar, tie.lowers_mean) == (False, False, False)


def test_longest_streak() -> None:
    assert longest_streak(["promote", "rollback", "rollback", "monitor"], "rollback") == 2
    assert longest_streak(["rollback"] * 3 + ["promote"] + ["rollback"] * 2, "rollback") == 3
    assert longest_streak([], "rollback") == 0
    assert longest_streak(["promote", "monitor"], "rollback") == 0


def test_gate_log_stats_counts_training_decisions_and_the_final_one() -> None:
    decisions = ["promote", "rollback", "rollback", "monitor", "rollback"]
    records = [{"decision": d, "reason": "gate"} for d in decisions]
    records[3]["reason"] = "no_evidence"
    records.append({"decision": "promote", "reason": "gate", "final": True})
    stats = gate_log_stats(records)
    assert (stats.decisions, stats.promotions, stats.monitors, stats.rollbacks) == (5, 1, 1, 3)
    assert (stats.no_evidence, stats.longest_rollback_streak, stats.final_decision) == (1, 2, "promote")
    assert stats.promotion_rate == pytest.approx(0.2) and stats.rollback_rate == pytest.approx(0.6)
    # thirds (P R | R M | R), the final decision apart
    assert stats.by_third == ((1, 0, 1), (0, 1, 1), (0, 0, 1))
    empty = gate_log_stats([])
    assert empty.decisions == 0 and empty.final_decision is None and math.isnan(empty.promotion_rate)
    assert empty.by_third == ((0, 0, 0),) * 3


def test_split_into_phases_gives_the_longer_parts_first() -> None:
    assert split_into_phases(list("abcde"), 3) == [["a", "b"], ["c", "d"], ["e"]]
    assert split_into_phases(list("abcdef"), 3) == [["a", "b"], ["c", "d"], ["e", "f"]]
    assert split_into_phases(["a"], 3) == [["a"], [], []]
    assert split_into_phases([], 2) == [[], []]
    with pytest.raises(ValueError, match="at least 1"):
        split_into_phases(["a"], 0)
