"""The typed record of one gate decision, as logged, sent to callbacks and written to JSON lines."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any


@dataclass(frozen=True)
class GateRecord:
    """Everything about one decision of CORE's gate (Algorithm 1)."""

    iteration: int
    timesteps: int
    decision: str  # "promote" | "monitor" | "rollback"
    reason: str  # "gate", "no_evidence", "nonfinite", "no_gate" or "final_budget" (the final decision's cap)
    base_score: float
    total_penalty: float
    observed_score: float
    one_sided_score: float
    standard_error: float
    tau_yellow: float
    tau_green: float
    n_pairs: int
    u_candidate: float
    u_incumbent: float
    u_rollout: float
    candidate_mean_return: float
    incumbent_mean_return: float
    score_scale: float
    kl: float
    # Delta^sur of Eq. 4 in base_score's units: the per-step gain in raw reward units (plain GAE advantages,
    # VecNormalize's reward scaling undone) x the mean scored episode length / score_scale
    surrogate_gain: float
    kl_bound: float
    backtracks: int
    pivot_scale: float
    gate_env_steps: int
    total_gate_env_steps: int
    train_env_steps: int
    promotions: int
    monitors: int
    rollbacks: int
    profile: str
    seeds: list[int] = field(default_factory=list)
    mode: str = "paired"  # where the pairs came from: "paired" (training rollouts) or "separate" (gate episodes)
    unmatched_pairs: int = 0  # pairs whose first observations differed (an env that ignores its reset seed)
    final: bool = False  # the decision on the last update of learn(), on pairs run for the gate alone

    def to_dict(self) -> dict[str, Any]:
        """JSON-safe: non-finite floats become None."""
        out = dataclasses.asdict(self)
        for key, value in out.items():
            if isinstance(value, float) and not math.isfinite(value):
                out[key] = None
        return out
