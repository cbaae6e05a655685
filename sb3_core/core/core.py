"""CORE: Conservative Online Reliability Enforcement (Algorithm 1 of the paper)."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Iterator
from typing import Any, ClassVar, TypeVar

import gymnasium as gym
import numpy as np
import torch as th
from stable_baselines3.common.callbacks import BaseCallback, CallbackList
from stable_baselines3.common.type_aliases import GymEnv, MaybeCallback, Schedule
from stable_baselines3.common.utils import FloatSchedule
from stable_baselines3.common.vec_env import VecEnv

from sb3_core.common import gate as gate_math
from sb3_core.common.base import RiskAwareOnPolicyAlgorithm, _require, _require_int
from sb3_core.common.matched import MatchedEnvPool, MatchedEpisodes, run_matched_episodes, trajectory_uncertainty
from sb3_core.common.policies import RecurrentEnsemblePolicy
from sb3_core.common.records import GateRecord

SelfCORE = TypeVar("SelfCORE", bound="CORE")

MONITOR_MODES = ("keep", "blend")
SEED_REFRESH = ("always", "promote")


class CORE(RiskAwareOnPolicyAlgorithm):
    """Uncertainty-gated, risk-aware, trust-region policy optimisation (Algorithm 1).

    Each iteration: collect a rollout with the committed policy; fit the bootstrap ensemble critic (Eq. 2);
    build the candidate by maximising the clipped surrogate of the CVaR objective (Eq. 1) minus beta times the
    ensemble uncertainty, then backtrack toward the incumbent until the measured mean
    KL(pi_candidate || pi_incumbent) on the batch is <= epsilon (Eq. 3); evaluate candidate and incumbent on one
    matched seed set and promote, monitor or roll back (Eqs. 6-9). Only promote commits the candidate.

    The parameters of :class:`~sb3_core.common.base.RiskAwareOnPolicyAlgorithm` apply, plus:

    :param clip_range: PPO clipping of the probability ratio in the surrogate (float or schedule)
    :param target_kl: epsilon, the trust-region radius of Eq. 3 on the mean KL(pi_theta* || pi_theta_k)
    :param max_backtracks: halvings of the step toward theta_k before the candidate falls back to theta_k
    :param gate: False is the no-gate ablation (every candidate is committed)
    :param gate_profile: ``"default"``, ``"paper"`` or a :class:`~sb3_core.common.gate.GateProfile`
    :param gate_kwargs: overrides of the profile's fields (e.g. ``dict(q=0.9, n_seeds=8)``), YAML-friendly
    :param gate_env: environment of the matched evaluation: an env id or a factory; None uses the training
        environment's id (its registered spec)
    :param gate_env_kwargs: keyword arguments of ``gym.make`` when ``gate_env`` is an id
    :param gate_horizon: cap on the length of gate episodes (None: full episodes)
    :param gate_every: judge the candidate every K iterations; in between, updates accumulate on a working copy
        and the last committed policy stays the incumbent
    :param gate_deterministic: deterministic gate actions; otherwise common random numbers per seed
    :param gate_seed_refresh: ``"promote"`` (default) keeps the matched set while the incumbent stays, so the
        incumbent's side of the pairs is reused (its uncertainty re-measured under the current critic) and a
        decision after a rollback costs half; ``"always"`` draws a new set every decision
    :param gate_counts_budget: gate environment steps count against ``total_timesteps`` (budget parity)
    :param score_scale: divide paired return deltas by this (default 1: raw returns), or ``"auto"``: by the
        standard deviation of recent training episode returns. With ``"auto"`` the paper's c_u and c_0 demand
        an improvement of 1-4% of the return spread per iteration, which stalled learning on the pendulum lane
        (see README); fit the constants to your task with the calibration tools before relying on them
    :param monitor_mode: ``"keep"`` keeps theta_k on monitor (Algorithm 1); ``"blend"`` moves
        ``blend_coef`` of the way to theta* (the paper's implementation paragraph)
    :param blend_coef: interpolation weight of the blend monitor mode, in (0, 1)
    :param pivot_factor: on rollback, learning rate and epsilon are multiplied by this factor, in (0, 1]
    :param pivot_min_scale: lower bound of the pivot scale, in (0, 1]; a deep pivot (0.5 per rollback down to
        1/8) fed a spiral on the pendulum lane: smaller steps, smaller gains, more rollbacks
    :param pivot_relax: on promote, the pivot scale is multiplied by this (>= 1) and capped at 1
    """

    alias_policy_kwargs: ClassVar[dict[str, dict[str, Any]]] = RiskAwareOnPolicyAlgorithm.alias_policy_kwargs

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
        target_kl: float = 0.02,
        max_backtracks: int = 10,
        chunk_len: int = 8,
        cvar_alpha: float = 0.4,
        cvar_lambda: float = 0.95,
        uncertainty_coef: float = 0.05,
        robust: bool = True,
        ensemble_coef: float = 1.0,
        bootstrap: str = "poisson",
        uncertainty_clip: float = 5.0,
        normalize_advantage: bool = True,
        nonfinite_env: str = "raise",
        gate: bool = True,
        gate_profile: str | gate_math.GateProfile = "default",
        gate_kwargs: dict[str, Any] | None = None,
        gate_env: str | Callable[[], gym.Env] | None = None,
        gate_env_kwargs: dict[str, Any] | None = None,
        gate_horizon: int | None = None,
        gate_every: int = 1,
        gate_deterministic: bool = True,
        gate_seed_refresh: str = "promote",
        gate_counts_budget: bool = True,
        score_scale: float | str = 1.0,
        monitor_mode: str = "keep",
        blend_coef: float = 0.5,
        pivot_factor: float = 0.8,
        pivot_min_scale: float = 0.5,
        pivot_relax: float = 1.25,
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
        _require(target_kl > 0, f"target_kl (epsilon) must be > 0, got {target_kl}")
        _require_int("max_backtracks", max_backtracks, 0)
        self.gate_profile = gate_math.get_gate_profile(gate_profile, **(gate_kwargs or {}))
        if gate_horizon is not None:
            _require_int("gate_horizon", gate_horizon, 1)
        _require_int("gate_every", gate_every, 1)
        _require(
            gate_seed_refresh in SEED_REFRESH,
            f"gate_seed_refresh must be one of {SEED_REFRESH}, got {gate_seed_refresh!r}",
        )
        _require(monitor_mode in MONITOR_MODES, f"monitor_mode must be one of {MONITOR_MODES}, got {monitor_mode!r}")
        _require(0.0 < blend_coef < 1.0, f"blend_coef must be in (0, 1), got {blend_coef}")
        _require(0.0 < pivot_factor <= 1.0, f"pivot_factor must be in (0, 1], got {pivot_factor}")
        _require(0.0 < pivot_min_scale <= 1.0, f"pivot_min_scale must be in (0, 1], got {pivot_min_scale}")
        _require(pivot_relax >= 1.0, f"pivot_relax must be >= 1, got {pivot_relax}")
        _require(
            score_scale == "auto" or (isinstance(score_scale, (int, float)) and 0 < score_scale < float("inf")),
            f"score_scale must be 'auto' or a finite number > 0, got {score_scale!r}",
        )
        self.gate_kwargs = dict(gate_kwargs or {})
        self.clip_range = clip_range
        self.target_kl = target_kl
        self.max_backtracks = max_backtracks
        self.gate = gate
        self.gate_env = gate_env
        self.gate_env_kwargs = dict(gate_env_kwargs or {})
        self.gate_horizon = gate_horizon
        self.gate_every = gate_every
        self.gate_deterministic = gate_deterministic
        self.gate_seed_refresh = gate_seed_refresh
        self.gate_counts_budget = gate_counts_budget
        self.score_scale = score_scale
        self.monitor_mode = monitor_mode
        self.blend_coef = blend_coef
        self.pivot_factor = pivot_factor
        self.pivot_min_scale = pivot_min_scale
        self.pivot_relax = pivot_relax
        # The training env id, kept so the gate can rebuild matched envs (also after load)
        self._train_env_id = env if isinstance(env, str) else None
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
            chunk_len=chunk_len,
            cvar_alpha=cvar_alpha,
            cvar_lambda=cvar_lambda,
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
        if _init_setup_model:
            self._setup_model()
            if self.gate and self.env is not None:
                # Build the matched-seed environments with the training ones, before learn() (after a load they
                # are built at the first decision)
                self._gate_envs(self.gate_profile.n_seeds)

    # ------------------------------------------------------------------ setup and persistence
    def _setup_model(self) -> None:
        super()._setup_model()
        self.clip_range = FloatSchedule(self.clip_range)
        # load(path, gate_profile=..., gate_kwargs=...) sets the raw values: derive the profile again
        self.gate_profile = gate_math.get_gate_profile(self.gate_profile, **self.gate_kwargs)
        # Gate state is saved with the model; SB3's load() restores it before calling _setup_model
        if getattr(self, "gate_window", None) is not None:
            self._adapt_gate_state_to_profile()
        else:
            self.gate_window = gate_math.GateWindow.from_profile(self.gate_profile)
            self.pivot_scale = 1.0
            self.gate_counts = {"promote": 0, "monitor": 0, "rollback": 0}
            self.gate_iteration = 0
            self.total_gate_env_steps = 0
            seed = 0 if self.seed is None else int(self.seed)
            self.gate_rng = np.random.default_rng(np.random.SeedSequence([seed, 7]))
            self._gate_seeds: list[int] | None = None
            self._incumbent_cache: MatchedEpisodes | None = None
            # theta_k of the last decision (None until the first update): with gate_every > 1 it differs from
            # the working actor between decisions
            self._committed_actor: dict[str, Any] | None = None
        # Runtime only, never saved
        self._gate_pool: MatchedEnvPool | None = None
        self._callback_root: BaseCallback | None = None
        self._stop_requested = False
        self._last_surrogate_gain = float("nan")

    def _adapt_gate_state_to_profile(self) -> None:
        """After a load with another profile: a window of the new length (most recent scores kept), and a fresh
        matched set if the number of seeds changed."""
        if self.gate_window.maxlen != self.gate_profile.window:
            window = gate_math.GateWindow.from_profile(self.gate_profile)
            for score in self.gate_window.values():
                window.push(score)
            self.gate_window = window
        if self._gate_seeds is not None and len(self._gate_seeds) != self.gate_profile.n_seeds:
            self._gate_seeds = None
            self._incumbent_cache = None

    def _excluded_save_params(self) -> list[str]:
        return [*super()._excluded_save_params(), "_gate_pool", "_callback_root"]

    def _restore_committed_policy(self) -> None:
        # An error during a gate evaluation leaves the candidate loaded: the incumbent theta_k is what stays
        if self._committed_actor is not None:
            self.load_actor_state(self._committed_actor)

    def _init_callback(self, callback: MaybeCallback, progress_bar: bool = False) -> BaseCallback:
        root = super()._init_callback(callback, progress_bar)
        self._callback_root = root
        self._stop_requested = False
        return root

    def collect_rollouts(self, env: VecEnv, callback: BaseCallback, rollout_buffer: Any, n_rollout_steps: int) -> bool:
        if self._stop_requested:
            return False
        return super().collect_rollouts(env, callback, rollout_buffer, n_rollout_steps)

    # ------------------------------------------------------------------ the iteration
    def train(self) -> None:
        """Steps 2-5 of Algorithm 1 on the rollout just collected (step 1)."""
        self.policy.set_training_mode(True)
        self._update_learning_rates(self.pivot_scale)
        epsilon = self.target_kl * self.pivot_scale
        clip_range = self.clip_range(self._current_progress_remaining)  # type: ignore[operator]
        if self._committed_actor is None:
            self._committed_actor = self.actor_state()

        def candidate_update(theta_k: dict) -> dict[str, float]:
            # Eq. 1 and Eq. 2: risk-aware advantages; the ensemble critic keeps learning whatever the gate decides
            logs, u_rollout = self._critic_phase()
            # Eq. 3: candidate = argmax surrogate - beta U, then backtrack into KL(pi* || pi_k) <= epsilon
            reference = self._distribution_params()
            beta = self.uncertainty_coef if self.robust else 0.0
            logs.update(self._clipped_surrogate_update(clip_range, beta, early_stop_kl=epsilon))
            kl, backtracks, gain = self._enforce_trust_region(theta_k, reference, epsilon)
            logs.update({"train/kl_to_incumbent": kl, "train/trust_region_backtracks": float(backtracks)})
            logs["gate/surrogate_gain_per_step"] = gain
            logs["gate/u_rollout"] = u_rollout
            return logs

        logs, nonfinite = self._guarded_update(candidate_update)
        kl = logs.get("train/kl_to_incumbent", 0.0)
        backtracks = int(logs.get("train/trust_region_backtracks", 0))
        u_rollout = logs.get("gate/u_rollout", float("nan"))
        self._last_surrogate_gain = logs.get("gate/surrogate_gain_per_step", float("nan"))
        logs["train/trust_region_epsilon"] = epsilon
        for key, value in logs.items():
            self.logger.record(key, value)
        self._n_updates += self.n_epochs
        self.logger.record("train/n_updates", self._n_updates, exclude="tensorboard")
        self.logger.record("train/clip_range", clip_range)

        # Eqs. 6-9: the gate, every gate_every iterations (always right away after a non-finite update)
        self.gate_iteration += 1
        if nonfinite:
            self._decide_without_gate("rollback", "nonfinite", u_rollout, kl, epsilon, backtracks)
        elif not self.gate:
            self._decide_without_gate("promote", "no_gate", u_rollout, kl, epsilon, backtracks)
        elif self.gate_iteration % self.gate_every == 0:
            self._gate_decision(u_rollout, kl, epsilon, backtracks)

    def _enforce_trust_region(
        self, theta_k: dict[str, Any], reference: list[th.Tensor], epsilon: float
    ) -> tuple[float, int, float]:
        """Backtrack theta = theta_k + s (theta* - theta_k), s = 1, 1/2, 1/4, ..., until the measured mean
        KL(pi_theta || pi_theta_k) on the whole batch is <= epsilon; s = 0 (theta_k itself) as the last resort.

        :return: the KL, the number of backtracks and the surrogate gain per step of the accepted actor
        """
        params = self.policy.actor_parameters()
        candidate = [p.detach().clone() for p in params]
        kl, gain = self._rollout_kl(reference)
        step = 1.0
        backtracks = 0
        while kl > epsilon and backtracks < self.max_backtracks:
            backtracks += 1
            step *= 0.5
            self._interpolate(theta_k["params"], candidate, step)
            kl, gain = self._rollout_kl(reference)
        if kl > epsilon:
            self._interpolate(theta_k["params"], candidate, 0.0)
            kl, gain = self._rollout_kl(reference)
            backtracks += 1
        return kl, backtracks, gain

    def _interpolate(self, start: list[th.Tensor], end: list[th.Tensor], step: float) -> None:
        with th.no_grad():
            for p, a, b in zip(self.policy.actor_parameters(), start, end, strict=True):
                p.copy_(a + step * (b - a))

    # ------------------------------------------------------------------ the gate
    def _gate_factory(self) -> Callable[[], gym.Env]:
        spec: Any = self.gate_env
        if callable(spec) and not isinstance(spec, str):
            return spec
        if spec is None:
            spec = self._train_env_id
        kwargs = dict(self.gate_env_kwargs)
        if spec is None and self.env is not None:
            # The registered spec of the training env, without the wrappers SB3 added (Monitor)
            train_spec = self.env.get_attr("spec")[0]
            if train_spec is not None:
                spec = train_spec.id
                kwargs = {**train_spec.kwargs, "max_episode_steps": train_spec.max_episode_steps, **kwargs}
        if spec is None:
            raise ValueError(
                "CORE's gate needs environments it can reset with matched seeds: pass gate_env (an env id or a "
                "factory) when the training env was not made from a registered id"
            )
        return lambda: gym.make(spec, **kwargs)

    def _obs_normalizer(self) -> Callable[[Any], Any] | None:
        vec_norm = self.get_vec_normalize_env()
        if vec_norm is None or not vec_norm.norm_obs:
            return None
        return vec_norm.normalize_obs

    def _draw_seeds(self) -> list[int]:
        refresh = self.gate_seed_refresh == "always" or self._gate_seeds is None
        if refresh:
            self._gate_seeds = [int(s) for s in self.gate_rng.integers(0, 2**31 - 1, size=self.gate_profile.n_seeds)]
            self._incumbent_cache = None
        assert self._gate_seeds is not None
        return self._gate_seeds

    @property
    def _cache_incumbent(self) -> bool:
        """Reuse the incumbent's episodes while it stays: only with fixed seeds and deterministic actions (with
        common random numbers the noise stream is drawn anew each decision)."""
        return self.gate_seed_refresh == "promote" and self.gate_deterministic

    def _gate_envs(self, n: int) -> list[gym.Env]:
        if self._gate_pool is None:
            self._gate_pool = MatchedEnvPool(self._gate_factory())
        return self._gate_pool.get(n)

    def _matched(self, seeds: list[int]) -> MatchedEpisodes:
        envs = self._gate_envs(len(seeds))
        if self.gate_deterministic:
            noise_seed = 0
        else:
            # One noise stream per decision, shared by both sides (they are evaluated back to back)
            noise_seed = self._decision_noise_seed
        episodes = run_matched_episodes(
            self.policy,
            envs,
            seeds,
            deterministic=self.gate_deterministic,
            horizon=self.gate_horizon,
            noise_seed=noise_seed,
            obs_normalizer=self._obs_normalizer(),
            uncertainty_clip=self.uncertainty_clip,
            record_trajectories=self._cache_incumbent,
            uncertainty="offline",
        )
        return episodes

    def _score_scale_value(self) -> float:
        if self.score_scale != "auto":
            return float(self.score_scale)
        returns = [info["r"] for info in (self.ep_info_buffer or [])]
        scale = float(np.std(returns)) if len(returns) >= 2 else 0.0
        return scale if scale > 1e-8 else 1.0

    def _gate_decision(self, u_rollout: float, kl: float, epsilon: float, backtracks: int) -> None:
        """Evaluate incumbent and candidate on one matched seed set and act on Eqs. 6-9."""
        assert self._committed_actor is not None
        seeds = self._draw_seeds()
        self._decision_noise_seed = int(self.gate_rng.integers(0, 2**31 - 1))
        candidate_state = self.actor_state()
        gate_steps = 0
        # The incumbent's side, both sides measured under the same critic snapshot phi_k
        incumbent = self._incumbent_cache
        if incumbent is None:
            self.load_actor_state(self._committed_actor)
            incumbent = self._matched(seeds)
            gate_steps += incumbent.env_steps
            self.load_actor_state(candidate_state)
        else:
            # Same seeds, same deterministic policy: the same episodes. Only the critic moved: re-measure U^ms
            incumbent = dataclasses.replace(
                incumbent, uncertainty=trajectory_uncertainty(self.policy, incumbent, self.uncertainty_clip)
            )
        candidate = self._matched(seeds)
        gate_steps += candidate.env_steps

        scale = self._score_scale_value()
        scores = gate_math.evaluate_gate(
            candidate.returns / scale,
            incumbent.returns / scale,
            float(np.mean(candidate.uncertainty)) if np.isfinite(candidate.uncertainty).all() else 0.0,
            float(np.mean(incumbent.uncertainty)) if np.isfinite(incumbent.uncertainty).all() else 0.0,
            self.gate_window,
            self.gate_profile,
        )
        self.gate_window.push(scores.observed_score)
        decision = scores.decision.value

        # Algorithm 1's invariants: only promote commits theta*; monitor / rollback keep theta_k
        if decision == "promote":
            self._committed_actor = candidate_state
            # A new incumbent: a fresh matched set next time (whatever gate_seed_refresh says)
            self._gate_seeds = None
            self._incumbent_cache = None
            self.pivot_scale = min(1.0, self.pivot_scale * self.pivot_relax)
        elif decision == "monitor" and self.monitor_mode == "blend":
            self.load_actor_state(self._committed_actor)
            self._interpolate(self._committed_actor["params"], candidate_state["params"], self.blend_coef)
            self._committed_actor = self.actor_state()
            self._incumbent_cache = None
        else:
            self.load_actor_state(self._committed_actor)
            self._incumbent_cache = incumbent if self._cache_incumbent else None
            if decision == "rollback":
                self._pivot_after_rollback()

        self._account_gate_steps(gate_steps)
        self.gate_counts[decision] += 1
        record = self._make_record(
            decision,
            "gate",
            scores.as_dict(),
            candidate,
            incumbent,
            scale,
            u_rollout,
            kl,
            epsilon,
            backtracks,
            gate_steps,
            seeds,
        )
        self._emit(record)

    def _decide_without_gate(
        self, decision: str, reason: str, u_rollout: float, kl: float, epsilon: float, backtracks: int
    ) -> None:
        if decision == "promote":
            self._committed_actor = self.actor_state()
        else:
            assert self._committed_actor is not None
            self.load_actor_state(self._committed_actor)
            self._pivot_after_rollback()
        self.gate_counts[decision] += 1
        nan = float("nan")
        scores = dict(
            base_score=nan,
            total_penalty=nan,
            observed_score=nan,
            one_sided_score=nan,
            standard_error=nan,
            tau_yellow=nan,
            tau_green=nan,
            n_pairs=0,
        )
        record = self._make_record(decision, reason, scores, None, None, nan, u_rollout, kl, epsilon, backtracks, 0, [])
        self._emit(record)

    def _pivot_after_rollback(self) -> None:
        """The bounded pivot of Algorithm 1's rollback branch: a smaller step and trust region next time."""
        self.pivot_scale = max(self.pivot_min_scale, self.pivot_scale * self.pivot_factor)

    def _account_gate_steps(self, steps: int) -> None:
        self.total_gate_env_steps += steps
        if self.gate_counts_budget:
            self.num_timesteps += steps

    def _make_record(
        self,
        decision: str,
        reason: str,
        scores: dict[str, Any],
        candidate: MatchedEpisodes | None,
        incumbent: MatchedEpisodes | None,
        scale: float,
        u_rollout: float,
        kl: float,
        epsilon: float,
        backtracks: int,
        gate_steps: int,
        seeds: list[int],
    ) -> GateRecord:
        nan = float("nan")
        train_steps = self.num_timesteps - (self.total_gate_env_steps if self.gate_counts_budget else 0)
        return GateRecord(
            iteration=self.gate_iteration,
            timesteps=int(self.num_timesteps),
            decision=decision,
            reason=reason,
            base_score=float(scores["base_score"]),
            total_penalty=float(scores["total_penalty"]),
            observed_score=float(scores["observed_score"]),
            one_sided_score=float(scores["one_sided_score"]),
            standard_error=float(scores["standard_error"]),
            tau_yellow=float(scores["tau_yellow"]),
            tau_green=float(scores["tau_green"]),
            n_pairs=int(scores["n_pairs"]),
            u_candidate=float(np.mean(candidate.uncertainty)) if candidate is not None else nan,
            u_incumbent=float(np.mean(incumbent.uncertainty)) if incumbent is not None else nan,
            u_rollout=u_rollout,
            candidate_mean_return=float(np.mean(candidate.returns)) if candidate is not None else nan,
            incumbent_mean_return=float(np.mean(incumbent.returns)) if incumbent is not None else nan,
            score_scale=scale,
            kl=kl,
            surrogate_gain=(
                self._last_surrogate_gain * float(np.mean(candidate.lengths)) / scale if candidate is not None else nan
            ),
            kl_bound=epsilon,
            backtracks=backtracks,
            pivot_scale=self.pivot_scale,
            gate_env_steps=gate_steps,
            total_gate_env_steps=self.total_gate_env_steps,
            train_env_steps=int(train_steps),
            promotions=self.gate_counts["promote"],
            monitors=self.gate_counts["monitor"],
            rollbacks=self.gate_counts["rollback"],
            profile=self.gate_profile.name,
            seeds=list(seeds),
        )

    def _emit(self, record: GateRecord) -> None:
        """Log under ``gate/...`` and hand the record to every callback with an ``on_gate_decision`` hook."""
        total = max(1, sum(self.gate_counts.values()))
        for key in (
            "base_score",
            "total_penalty",
            "observed_score",
            "one_sided_score",
            "standard_error",
            "tau_yellow",
            "tau_green",
            "u_candidate",
            "u_incumbent",
            "score_scale",
            "pivot_scale",
        ):
            self.logger.record(f"gate/{key}", getattr(record, key))
        self.logger.record("gate/decision", {"promote": 1, "monitor": 0, "rollback": -1}[record.decision])
        self.logger.record("gate/promotions", record.promotions)
        self.logger.record("gate/monitors", record.monitors)
        self.logger.record("gate/rollbacks", record.rollbacks)
        self.logger.record("gate/promotion_rate", self.promotion_rate)
        self.logger.record("gate/rollback_rate", self.gate_counts["rollback"] / total)
        self.logger.record("gate/env_steps", record.gate_env_steps)
        self.logger.record("gate/total_env_steps", record.total_gate_env_steps)
        self.logger.record("gate/train_env_steps", record.train_env_steps)
        for hook in _gate_hooks(self._callback_root):
            if hook.on_gate_decision(record) is False:
                self._stop_requested = True

    # ------------------------------------------------------------------ public helpers
    @property
    def promotion_rate(self) -> float:
        total = sum(self.gate_counts.values())
        return self.gate_counts["promote"] / total if total else float("nan")

    def learn(
        self: SelfCORE,
        total_timesteps: int,
        callback: MaybeCallback = None,
        log_interval: int = 1,
        tb_log_name: str = "CORE",
        reset_num_timesteps: bool = True,
        progress_bar: bool = False,
    ) -> SelfCORE:
        try:
            return super().learn(
                total_timesteps=total_timesteps,
                callback=callback,
                log_interval=log_interval,
                tb_log_name=tb_log_name,
                reset_num_timesteps=reset_num_timesteps,
                progress_bar=progress_bar,
            )
        finally:
            if self._committed_actor is not None and self.gate_every > 1:
                # Training ends on the committed policy, never on an unjudged working copy
                self.load_actor_state(self._committed_actor)
            if log_interval is not None and self.logger.name_to_value:
                # SB3 writes an iteration's train/ and gate/ records at the next iteration: flush the last one
                self.logger.dump(step=self.num_timesteps)

    def close_gate_envs(self) -> None:
        if self._gate_pool is not None:
            self._gate_pool.close()
            self._gate_pool = None


def _gate_hooks(callback: BaseCallback | None) -> Iterator[Any]:
    """Callbacks in the tree that implement ``on_gate_decision``."""
    if callback is None:
        return
    if hasattr(callback, "on_gate_decision"):
        yield callback
    if isinstance(callback, CallbackList):
        for child in callback.callbacks:
            yield from _gate_hooks(child)
