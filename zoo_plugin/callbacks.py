"""Callbacks the plugin substitutes in RL-Zoo's hyperparameter optimisation."""

from __future__ import annotations

from rl_zoo3.callbacks import TrialEvalCallback

__all__ = ["GateAwareTrialEvalCallback", "counts_gate_steps"]


def counts_gate_steps(model: object) -> bool:
    """Whether ``model`` is a CORE whose gate steps count against ``total_timesteps``."""
    return bool(getattr(model, "gate", False)) and bool(getattr(model, "gate_counts_budget", False))


class GateAwareTrialEvalCallback(TrialEvalCallback):
    """The zoo's ``TrialEvalCallback``, plus a last evaluation when a CORE trial ends between two scheduled ones.

    The zoo schedules a trial's evaluations every ``n_timesteps / n_evaluations`` training env steps (callback
    calls). CORE's gate steps count against the same ``n_timesteps`` (budget parity), so its training reaches
    fewer calls than the schedule assumes: a trial could end before its first evaluation (value ``-inf``) or
    long after its last one. For such models the policy is evaluated (and reported) once more at the end of
    training; for every other model this class is the zoo's.
    """

    def _on_training_end(self) -> None:
        super()._on_training_end()
        if self.is_pruned or self.eval_freq <= 0 or self.n_calls == 0 or not counts_gate_steps(self.model):
            return
        if self.n_calls % self.eval_freq == 0:
            return  # the last step was an evaluation already
        scheduled = self.eval_freq
        self.eval_freq = self.n_calls  # makes the current call an evaluation step
        try:
            self._on_step()
        finally:
            self.eval_freq = scheduled
