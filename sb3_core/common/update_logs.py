"""What one update measured, as typed records that log themselves.

A field's name is its logger key after the record's prefix (``train/value_loss``, ``risk/cvar_alpha``), so each
key is named once, in the field list; SB3's own key names where SB3 logs the same quantity. A field that is None
(``std`` of a policy without a state-independent log std) is not logged.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any, ClassVar


@dataclass(frozen=True)
class LoggedRecord:
    """Base of the records: ``record`` writes every field under ``prefix + name``."""

    prefix: ClassVar[str] = "train/"

    def record(self, logger: Any) -> None:
        for field in dataclasses.fields(self):
            value = getattr(self, field.name)
            if value is not None:
                logger.record(self.prefix + field.name, float(value))


@dataclass(frozen=True)
class RiskStats(LoggedRecord):
    """Eq. 1 on one rollout: the trajectory returns the CVaR tail ranks, and how large the CVaR term is."""

    prefix: ClassVar[str] = "risk/"

    segments: int  # trajectories ranked (episodes or critic-bootstrapped segments)
    var_alpha: float
    cvar_alpha: float
    mean_return: float
    cvar_term_ratio: float  # mean |A^CVaR - A^GAE| over mean |A^GAE|


@dataclass(frozen=True)
class CriticLosses(LoggedRecord):
    """Eq. 2's fit on one rollout: the value function's and the ensemble's mean losses over the epochs."""

    value_loss: float
    ensemble_loss: float
    explained_variance: float


@dataclass(frozen=True)
class SurrogateEpochs(LoggedRecord):
    """The clipped-surrogate epochs of one update (Eqs. 1 and 3): means over the minibatches stepped."""

    policy_gradient_loss: float
    uncertainty_penalty: float
    entropy_loss: float
    clip_fraction: float
    approx_kl: float
    std: float | None  # exp(log_std) averaged over the action dimensions; None without a log std parameter


@dataclass(frozen=True)
class NaturalGradientStep(LoggedRecord):
    """TRPO-U's step: the surrogate and KL of the accepted actor, and how the line search ended."""

    policy_objective: float
    kl_divergence_loss: float
    is_line_search_success: bool
    line_search_iterations: int
    uncertainty_penalty: float
