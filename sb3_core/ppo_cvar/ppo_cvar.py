"""PPO-CVaR: PPO's clipped surrogate on the risk-sensitive CVaR objective (Eq. 1), without the gate of CORE."""

from __future__ import annotations

from typing import Any, TypeVar

import torch as th
from stable_baselines3.common.type_aliases import GymEnv, MaybeCallback, Schedule
from stable_baselines3.common.utils import FloatSchedule

from sb3_core.common.base import ActorState, RiskAwareOnPolicyAlgorithm, _require
from sb3_core.common.policies import RecurrentEnsemblePolicy

SelfPPOCVaR = TypeVar("SelfPPOCVaR", bound="PPOCVaR")


class PPOCVaR(RiskAwareOnPolicyAlgorithm):
    """PPO with the CVaR objective of CORE (the paper's "PPO-CVaR" baseline, ext2).

    Each iteration: collect a rollout; weight the advantages with the Tamar CVaR estimator of
    ``J = E[R] - lambda * CVaR_alpha(-R)`` (Eq. 1); fit the value function and the bootstrap ensemble (Eq. 2,
    kept so that logs and policies are comparable with CORE; the ensemble uncertainty is only logged, under
    ``train/uncertainty``); run PPO epochs on the clipped surrogate. There is no uncertainty penalty, no
    measured trust-region bound and no gate: every update is committed. The policy family (``MlpLstmPolicy``,
    ``MlpGruPolicy``, ``MlpPolicy`` and their ``MultiInput`` twins) is CORE's.

    :param policy: the policy model to use (``MlpLstmPolicy``, ``MlpGruPolicy``, ``MlpPolicy``, ...)
    :param env: the environment to learn from (if registered in Gym, can be str)
    :param learning_rate: learning rate of actor and critic, a float or a schedule of the remaining progress
    :param n_steps: steps per environment per rollout (a multiple of ``chunk_len``)
    :param batch_size: minibatch size in steps (whole sequences of at most ``chunk_len`` steps)
    :param n_epochs: epochs over the rollout for actor and critic
    :param gamma: discount factor
    :param gae_lambda: GAE lambda
    :param clip_range: PPO clipping of the probability ratio (float or schedule of the remaining progress)
    :param ent_coef: entropy coefficient
    :param vf_coef: value-loss coefficient
    :param max_grad_norm: gradient clipping norm
    :param use_sde: generalized state-dependent exploration (gSDE) instead of action noise (Box actions)
    :param sde_sample_freq: draw a new gSDE noise matrix every n steps (-1: only at the start of each rollout)
    :param target_kl: stop the epochs of an update early once the approximate minibatch KL exceeds
        ``1.5 * target_kl`` (SB3's PPO rule); None disables early stopping
    :param chunk_len: truncated-BPTT length: training sequences of at most this many steps (a divisor of
        ``n_steps``). 32 by default: the paper's 8-step history learned much slower on the fast lanes (see
        ``benchmarks/learner_factors.py``); the recurrent state carries the history beyond it either way
    :param cvar_alpha: tail level alpha of CVaR_alpha (Eq. 1), in (0, 1]
    :param cvar_lambda: weight lambda >= 0 of the CVaR term (Eq. 1); 0 is plain (mean-objective) PPO
    :param cvar_estimator: the CVaR policy-gradient estimator, ``"tail_advantage"`` or ``"tamar"`` (see the base class)
    :param cvar_trajectory: what the CVaR tail ranks, ``"episode"`` or ``"segment"`` (see the base class)
    :param cvar_gamma: the discount of the returns the CVaR tail ranks (None: ``gamma``; 1.0: undiscounted)
    :param robust: False switches the CVaR term off (lambda = 0)
    :param ensemble_coef: weight of the ensemble regression loss in the critic loss
    :param bootstrap: ``"poisson"`` or ``"bernoulli"`` masks per transition per head
    :param uncertainty_clip: clamp of the logged ensemble variance, [0, uncertainty_clip]
    :param normalize_advantage: normalise advantages per minibatch
    :param nonfinite_env: a NaN or infinite observation or reward from the environment: ``"raise"`` an error
        naming the step and the env index (default), or ``"skip_update"``: warn and roll the rollout's update back
    :param stats_window_size: window of the rollout logging statistics
    :param tensorboard_log: tensorboard log folder
    :param policy_kwargs: keyword arguments of the policy
    :param verbose: 0 none, 1 info, 2 debug
    :param seed: seed of the random generators
    :param device: torch device
    :param _init_setup_model: build the networks at construction
    """

    def __init__(
        self,
        policy: str | type[RecurrentEnsemblePolicy],
        env: GymEnv | str,
        learning_rate: float | Schedule = 3e-4,
        n_steps: int = 256,
        batch_size: int = 256,
        n_epochs: int = 10,
        gamma: float = 0.99,
        gae_lambda: float = 0.95,
        clip_range: float | Schedule = 0.2,
        ent_coef: float = 0.0,
        vf_coef: float = 0.5,
        max_grad_norm: float = 0.5,
        use_sde: bool = False,
        sde_sample_freq: int = -1,
        target_kl: float | None = None,
        chunk_len: int = 32,
        cvar_alpha: float = 0.4,
        cvar_lambda: float = 0.95,
        cvar_estimator: str = "tail_advantage",
        cvar_trajectory: str = "episode",
        cvar_gamma: float | None = None,
        robust: bool = True,
        ensemble_coef: float = 1.0,
        bootstrap: str = "poisson",
        uncertainty_clip: float = 5.0,
        normalize_advantage: bool = True,
        nonfinite_env: str = "raise",
        stats_window_size: int = 100,
        tensorboard_log: str | None = None,
        policy_kwargs: dict[str, Any] | None = None,
        verbose: int = 0,
        seed: int | None = None,
        device: th.device | str = "auto",
        _init_setup_model: bool = True,
    ) -> None:
        # Validation before any environment is built or stepped
        if isinstance(clip_range, (int, float)):
            _require(clip_range > 0, f"clip_range must be > 0, got {clip_range}")
        _require(target_kl is None or target_kl > 0, f"target_kl must be > 0 or None, got {target_kl}")
        self.clip_range = clip_range
        self.target_kl = target_kl
        super().__init__(
            policy,
            env,
            learning_rate=learning_rate,
            n_steps=n_steps,
            batch_size=batch_size,
            n_epochs=n_epochs,
            gamma=gamma,
            gae_lambda=gae_lambda,
            ent_coef=ent_coef,
            vf_coef=vf_coef,
            max_grad_norm=max_grad_norm,
            use_sde=use_sde,
            sde_sample_freq=sde_sample_freq,
            chunk_len=chunk_len,
            cvar_alpha=cvar_alpha,
            cvar_lambda=cvar_lambda,
            cvar_estimator=cvar_estimator,
            cvar_trajectory=cvar_trajectory,
            cvar_gamma=cvar_gamma,
            # PPO-CVaR is risk-sensitive only: no uncertainty penalty
            uncertainty_coef=0.0,
            robust=robust,
            ensemble_coef=ensemble_coef,
            bootstrap=bootstrap,
            uncertainty_clip=uncertainty_clip,
            normalize_advantage=normalize_advantage,
            nonfinite_env=nonfinite_env,
            stats_window_size=stats_window_size,
            tensorboard_log=tensorboard_log,
            policy_kwargs=policy_kwargs,
            verbose=verbose,
            seed=seed,
            device=device,
            _init_setup_model=False,
        )
        if _init_setup_model:
            self._setup_model()

    def _setup_model(self) -> None:
        super()._setup_model()
        self.clip_range = FloatSchedule(self.clip_range)

    def train(self) -> None:
        """One PPO update of the CVaR objective on the rollout just collected."""
        self.policy.set_training_mode(True)
        self._update_learning_rates()
        clip_range = self.clip_range(self._current_progress_remaining)  # type: ignore[operator]

        def update(_: ActorState) -> None:
            critic = self._critic_phase()
            critic.record(self.logger)
            # The ensemble only feeds the diagnostics: no uncertainty penalty in PPO-CVaR
            self.logger.record("train/uncertainty", critic.u_rollout)
            self._clipped_surrogate_update(clip_range, beta=0.0, early_stop_kl=self.target_kl).record(self.logger)

        self._guarded_update(update)
        self._n_updates += self.n_epochs
        self.logger.record("train/n_updates", self._n_updates, exclude="tensorboard")
        self.logger.record("train/clip_range", clip_range)

    def learn(
        self: SelfPPOCVaR,
        total_timesteps: int,
        callback: MaybeCallback = None,
        log_interval: int = 1,
        tb_log_name: str = "PPOCVaR",
        reset_num_timesteps: bool = True,
        progress_bar: bool = False,
    ) -> SelfPPOCVaR:
        return super().learn(
            total_timesteps=total_timesteps,
            callback=callback,
            log_interval=log_interval,
            tb_log_name=tb_log_name,
            reset_num_timesteps=reset_num_timesteps,
            progress_bar=progress_bar,
        )
