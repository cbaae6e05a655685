"""TRPO-U: a natural-gradient trust-region step with the ensemble uncertainty penalty, without the gate of CORE."""

from __future__ import annotations

import math
from functools import partial
from typing import Any, TypeVar

import torch as th
from sb3_contrib.common.utils import conjugate_gradient_solver, flat_grad
from stable_baselines3.common.type_aliases import GymEnv, MaybeCallback, Schedule
from torch import nn

from sb3_core.common import risk
from sb3_core.common.base import ActorState, RiskAwareOnPolicyAlgorithm, _require, _require_int
from sb3_core.common.buffers import ChunkSamples
from sb3_core.common.policies import RecurrentEnsemblePolicy
from sb3_core.common.update_logs import NaturalGradientStep

SelfTRPOU = TypeVar("SelfTRPOU", bound="TRPOU")


class TRPOU(RiskAwareOnPolicyAlgorithm):
    """Trust-region policy optimisation with uncertainty regularisation (the paper's "TRPO-U" baseline, ext1).

    Each iteration: collect a rollout; compute the (optionally CVaR-weighted, Eq. 1) advantages; fit the value
    function and the bootstrap ensemble critic (Eq. 2) and score the per-step ensemble uncertainty u_t; then take
    one natural-gradient step on the actor, as sb3-contrib's TRPO does, on the surrogate

        L(theta) = mean(ratio_t * A_t) - beta * mean(ratio_t * u_t),  ratio_t = pi_theta(a_t | h_t) / pi_old(a_t | h_t)

    subject to mean KL(pi_theta || pi_old) <= ``target_kl`` over the batch. The KL and its Fisher-vector products
    (double backpropagation) are computed on whole chunks of ``chunk_len`` steps, starting from the recurrent
    states stored during the rollout, so recurrent policies get the Fisher matrix over sequences. The search
    direction comes from conjugate gradients, the step from a backtracking line search that accepts the first
    point where the KL is within ``target_kl`` and the surrogate improved; when none is accepted, the actor keeps
    its parameters exactly. There is no gate: an accepted step is committed.

    By default the objective is the mean return (``cvar_lambda=0.0``): TRPO-U is a trust-region method with
    uncertainty regularisation; ``cvar_lambda > 0`` adds the CVaR term of Eq. 1 as in CORE.

    :param policy: the policy model to use (``MlpLstmPolicy``, ``MlpGruPolicy``, ``MlpPolicy``, ...)
    :param env: the environment to learn from (if registered in Gym, can be str)
    :param learning_rate: learning rate of the critic (value function and ensemble), a float or a schedule of the
        remaining progress; the actor moves by natural-gradient steps and uses no optimiser
    :param n_steps: steps per environment per rollout (a multiple of ``chunk_len``)
    :param batch_size: minibatch size in steps of the critic updates
    :param gamma: discount factor
    :param gae_lambda: GAE lambda
    :param cg_max_steps: maximum number of conjugate-gradient iterations
    :param cg_damping: damping added to the Fisher-vector product
    :param line_search_shrinking_factor: step-size reduction factor of the backtracking line search, in (0, 1)
    :param line_search_max_iter: maximum number of line-search iterations
    :param n_critic_updates: epochs of critic updates over the rollout per policy update
    :param target_kl: trust-region radius on the mean KL(pi_theta || pi_old) over the batch
    :param sub_sampling_factor: use one chunk in ``sub_sampling_factor`` for the actor step (faster)
    :param uncertainty_coef: beta >= 0, the weight of the ensemble uncertainty penalty
    :param vf_coef: weight of the value loss in the critic loss
    :param max_grad_norm: gradient clipping norm of the critic updates
    :param use_sde: generalized state-dependent exploration (gSDE) instead of action noise (Box actions)
    :param sde_sample_freq: draw a new gSDE noise matrix every n steps (-1: only at the start of each rollout)
    :param chunk_len: truncated-BPTT length: training sequences of at most this many steps (a divisor of
        ``n_steps``). 32 by default: the paper's 8-step history learned much slower on the fast lanes (see
        ``benchmarks/learner_factors.py``); the recurrent state carries the history beyond it either way
    :param cvar_alpha: tail level alpha of CVaR_alpha (Eq. 1), in (0, 1]
    :param cvar_lambda: weight lambda >= 0 of the CVaR term (Eq. 1); 0 (the default) is the mean objective
    :param cvar_estimator: the CVaR policy-gradient estimator, ``"tail_advantage"`` or ``"tamar"`` (see the base class)
    :param cvar_trajectory: what the CVaR tail ranks, ``"episode"`` or ``"segment"`` (see the base class)
    :param cvar_gamma: the discount of the returns the CVaR tail ranks (None: ``gamma``; 1.0: undiscounted)
    :param robust: False switches off both the CVaR term and the uncertainty penalty
    :param ensemble_coef: weight of the ensemble regression loss in the critic loss
    :param bootstrap: ``"poisson"`` or ``"bernoulli"`` masks per transition per head
    :param uncertainty_clip: clamp of the ensemble variance, [0, uncertainty_clip]
    :param normalize_advantage: normalise the advantages over the batch of the actor step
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
        learning_rate: float | Schedule = 1e-3,
        n_steps: int = 2048,
        batch_size: int = 128,
        gamma: float = 0.99,
        gae_lambda: float = 0.95,
        cg_max_steps: int = 15,
        cg_damping: float = 0.1,
        line_search_shrinking_factor: float = 0.8,
        line_search_max_iter: int = 10,
        n_critic_updates: int = 10,
        target_kl: float = 0.01,
        sub_sampling_factor: int = 1,
        uncertainty_coef: float = 0.05,
        vf_coef: float = 0.5,
        max_grad_norm: float = 0.5,
        use_sde: bool = False,
        sde_sample_freq: int = -1,
        chunk_len: int = 32,
        cvar_alpha: float = 0.4,
        cvar_lambda: float = 0.0,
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
        _require(math.isfinite(target_kl) and target_kl > 0, f"target_kl must be a finite number > 0, got {target_kl}")
        _require_int("cg_max_steps", cg_max_steps, 1)
        risk.validate_nonneg("cg_damping", cg_damping)
        _require(
            0.0 < line_search_shrinking_factor < 1.0,
            f"line_search_shrinking_factor must be in (0, 1), got {line_search_shrinking_factor}",
        )
        _require_int("line_search_max_iter", line_search_max_iter, 1)
        _require_int("n_critic_updates", n_critic_updates, 1)
        _require_int("sub_sampling_factor", sub_sampling_factor, 1)
        self.cg_max_steps = cg_max_steps
        self.cg_damping = cg_damping
        self.line_search_shrinking_factor = line_search_shrinking_factor
        self.line_search_max_iter = line_search_max_iter
        self.target_kl = target_kl
        self.sub_sampling_factor = sub_sampling_factor
        super().__init__(
            policy,
            env,
            learning_rate=learning_rate,
            n_steps=n_steps,
            batch_size=batch_size,
            n_epochs=n_critic_updates,
            gamma=gamma,
            gae_lambda=gae_lambda,
            ent_coef=0.0,  # TRPO has no entropy bonus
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
            uncertainty_coef=uncertainty_coef,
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
        self.n_critic_updates = n_critic_updates
        if _init_setup_model:
            self._setup_model()

    def _setup_model(self) -> None:
        # n_critic_updates is TRPO's name for the base class's n_epochs; a plain attribute, so that
        # load(path, n_critic_updates=...) takes effect
        self.n_epochs = self.n_critic_updates
        super()._setup_model()

    # ------------------------------------------------------------------ the iteration
    def train(self) -> None:
        """Critic fit, then one natural-gradient step of the actor on the rollout just collected."""
        self.policy.set_training_mode(True)
        self._update_learning_rates()

        def update(_: ActorState) -> bool:
            critic = self._critic_phase()
            critic.record(self.logger)
            self.logger.record("train/uncertainty", critic.u_rollout)
            beta = self.uncertainty_coef if self.robust else 0.0
            self._natural_gradient_step(beta).record(self.logger)
            return True

        if self._guarded_update(update) is None:
            self.logger.record("train/is_line_search_success", 0.0)
            self.logger.record("train/kl_divergence_loss", 0.0)
        self._n_updates += 1
        self.logger.record("train/n_updates", self._n_updates, exclude="tensorboard")

    # ------------------------------------------------------------------ the actor step
    def _actor_batch(self) -> ChunkSamples:
        """The whole rollout as one batch of chunks (one chunk in ``sub_sampling_factor``)."""
        return next(iter(self.rollout_buffer.get_sequences(None, shuffle=False, subsample=self.sub_sampling_factor)))

    def _surrogate(
        self, batch: ChunkSamples, actions: th.Tensor, advantages: th.Tensor, beta: float
    ) -> tuple[th.Tensor, th.Tensor, Any]:
        """:return: the surrogate L(theta), the uncertainty term mean(ratio * u) and the action distribution"""
        distribution = self.policy.actor_distribution_sequences(
            batch.observations, batch.rnn_states.pi, batch.sequence_mask
        )
        ratio = th.exp(distribution.log_prob(actions) - batch.old_log_prob)
        penalty = (ratio * batch.uncertainty).mean()
        return (ratio * advantages).mean() - beta * penalty, penalty, distribution

    def _natural_gradient_step(self, beta: float) -> NaturalGradientStep:
        """Conjugate gradients on the Fisher-vector product, then a backtracking line search on surrogate and KL.

        :param beta: weight of the uncertainty penalty in the surrogate
        :return: what the step measured
        """
        batch = self._actor_batch()
        actions = self._policy_actions(batch)
        advantages = self._normalised_advantages(batch)
        params = self.policy.actor_parameters()

        # cuDNN's RNN kernels have no double backward; the Fisher-vector product needs one
        with th.backends.cudnn.flags(enabled=False):
            objective, penalty, distribution = self._surrogate(batch, actions, advantages, beta)
        reference = self._dist_tensor(distribution).detach()
        kl = self._kl_to(distribution, reference).mean()
        self._check_finite(objective, "surrogate objective")
        self._check_finite(kl, "KL divergence")

        # Parameters with a KL gradient; the graph of that gradient is kept for the Fisher-vector products
        kl_grads = th.autograd.grad(kl, params, create_graph=True, allow_unused=True)
        actor_params = [p for p, g in zip(params, kl_grads, strict=True) if g is not None]
        grad_kl = th.cat([g.reshape(-1) for g in kl_grads if g is not None])
        objective_gradient = flat_grad(objective, actor_params, retain_graph=True)
        self._check_finite(objective_gradient, "surrogate gradient")

        fisher_vector_product = partial(self.hessian_vector_product, actor_params, grad_kl)
        search_direction = conjugate_gradient_solver(
            fisher_vector_product, objective_gradient, max_iter=self.cg_max_steps
        )
        self._check_finite(search_direction, "search direction")
        curvature = float(th.dot(search_direction, fisher_vector_product(search_direction, retain_graph=False)))

        original_params = [p.detach().clone() for p in actor_params]
        old_objective = float(objective.item())
        new_objective, new_kl, new_penalty = old_objective, 0.0, float(penalty.item())
        is_success = False
        n_iter = 0
        if math.isfinite(curvature) and curvature > 0:
            # Largest step of the quadratic model of the KL: 1/2 s^T F s = target_kl
            max_step = math.sqrt(2 * self.target_kl / curvature)
            coeff = 1.0
            with th.no_grad():
                for n_iter in range(1, self.line_search_max_iter + 1):  # noqa: B007 (read after the loop)
                    self._set_params(actor_params, original_params, search_direction, coeff * max_step)
                    candidate, candidate_penalty, distribution = self._surrogate(batch, actions, advantages, beta)
                    candidate_kl = float(self._kl_to(distribution, reference).mean().item())
                    candidate_objective = float(candidate.item())
                    # NaN compares false: a non-finite candidate is never accepted
                    if candidate_kl <= self.target_kl and candidate_objective > old_objective:
                        is_success = True
                        new_objective, new_kl = candidate_objective, candidate_kl
                        new_penalty = float(candidate_penalty.item())
                        break
                    coeff *= self.line_search_shrinking_factor
        if not is_success:
            # The actor keeps its parameters, bit for bit
            with th.no_grad():
                for param, original in zip(actor_params, original_params, strict=True):
                    param.copy_(original)
        for param in actor_params:
            self._check_finite(param, "actor parameter")
        return NaturalGradientStep(
            policy_objective=new_objective,
            kl_divergence_loss=new_kl,
            is_line_search_success=is_success,
            line_search_iterations=n_iter,
            uncertainty_penalty=new_penalty,
        )

    @staticmethod
    def _set_params(params: list[nn.Parameter], originals: list[th.Tensor], direction: th.Tensor, step: float) -> None:
        """theta = theta_old + step * direction, the flat direction split over the parameters."""
        start = 0
        for param, original in zip(params, originals, strict=True):
            n = param.numel()
            param.copy_(original + step * direction[start : start + n].view_as(param))
            start += n

    def hessian_vector_product(
        self, params: list[nn.Parameter], grad_kl: th.Tensor, vector: th.Tensor, retain_graph: bool = True
    ) -> th.Tensor:
        """The product of the Fisher matrix (the Hessian of the mean KL at theta_old) with a vector, plus damping.

        :param params: parameters of the Hessian
        :param grad_kl: flat gradient of the KL divergence, with its graph
        :param vector: the vector to multiply
        :param retain_graph: keep the graph for further products
        :return: ``F v + cg_damping * v``
        """
        jacobian_vector_product = (grad_kl * vector).sum()
        return flat_grad(jacobian_vector_product, params, retain_graph=retain_graph) + self.cg_damping * vector

    def learn(
        self: SelfTRPOU,
        total_timesteps: int,
        callback: MaybeCallback = None,
        log_interval: int = 1,
        tb_log_name: str = "TRPOU",
        reset_num_timesteps: bool = True,
        progress_bar: bool = False,
    ) -> SelfTRPOU:
        return super().learn(
            total_timesteps=total_timesteps,
            callback=callback,
            log_interval=log_interval,
            tb_log_name=tb_log_name,
            reset_num_timesteps=reset_num_timesteps,
            progress_bar=progress_bar,
        )
