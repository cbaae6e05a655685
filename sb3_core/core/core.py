"""CORE: Conservative Online Reliability Enforcement (Algorithm 1 of the paper)."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from typing import Any, TypeVar

import gymnasium as gym
import numpy as np
import torch as th
from sb3_contrib.common.recurrent.type_aliases import RNNStates
from stable_baselines3.common.callbacks import BaseCallback, CallbackList
from stable_baselines3.common.distributions import Distribution
from stable_baselines3.common.type_aliases import GymEnv, MaybeCallback, Schedule
from stable_baselines3.common.utils import FloatSchedule, obs_as_tensor
from stable_baselines3.common.vec_env import VecEnv

from sb3_core.common import gate as gate_math
from sb3_core.common.base import (
    ActorState,
    CriticFit,
    RiskAwareOnPolicyAlgorithm,
    _base_vec_env,
    _require,
    _require_int,
)
from sb3_core.common.ensemble_math import ensemble_variance
from sb3_core.common.matched import (
    MatchedEnvPool,
    MatchedEpisodes,
    noise_shape,
    run_matched_episodes,
    trajectory_uncertainty,
)
from sb3_core.common.pairing import CANDIDATE, INCUMBENT, WORKING, MatchedPairs, ReplayedPairs
from sb3_core.common.policies import RecurrentEnsemblePolicy, gsde_with_noise, sample_with_noise
from sb3_core.common.records import GateRecord
from sb3_core.common.update_logs import SurrogateEpochs

SelfCORE = TypeVar("SelfCORE", bound="CORE")

MONITOR_MODES = ("keep", "blend")
ROLLBACK_MODES = ("restart", "keep")
NO_EVIDENCE_MODES = ("surrogate", "monitor")
SEED_REFRESH = ("always", "promote")
#: Where the gate's pairs come from: the training rollouts, or episodes run only for the gate
GATE_MODES = ("paired", "separate")
#: Paired mode: the incumbent's side of a pair acted live in the rollout, or replayed from its record
GATE_PAIRINGS = ("split", "replay")
#: The Eq. 6-9 fields of a gate record, named once
SCORE_FIELDS = tuple(f.name for f in dataclasses.fields(gate_math.GateScores) if f.name != "decision")


@dataclass(frozen=True)
class CandidateStep:
    """Eq. 3 on one rollout: the working actor's step, and how the trust region bounded it."""

    kl: float  # measured mean KL(pi_after || pi_before) on the whole batch, <= epsilon
    epsilon: float
    backtracks: int
    surrogate_gain: float  # Eq. 4's Delta^sur per step in raw reward units, over the policy the step started from
    epochs: SurrogateEpochs

    def record(self, logger: Any) -> None:
        self.epochs.record(logger)
        logger.record("train/kl_trust_region", self.kl)
        logger.record("train/trust_region_backtracks", float(self.backtracks))
        logger.record("train/trust_region_epsilon", self.epsilon)


class CORE(RiskAwareOnPolicyAlgorithm):
    """Uncertainty-gated, risk-aware, trust-region policy optimisation (Algorithm 1).

    Each iteration: collect a rollout; fit the bootstrap ensemble critic (Eq. 2); judge the candidate against
    the incumbent on matched pairs (Eqs. 6-9) and promote, monitor or roll back; then move the working actor by
    the clipped surrogate of the CVaR objective (Eq. 1) minus beta times the ensemble uncertainty, backtracked
    until the measured mean KL to the actor it started from is <= epsilon (Eq. 3). Only promote commits.

    With ``gate_mode="paired"`` (the default) the pairs come from the training rollouts themselves: the envs are
    split into pairs reset with one seed and sharing their action noise; one env of each pair acts with the
    incumbent theta_k, the other with the candidate theta*, and both are training data (the update weights each
    step by its behaviour policy). The gate takes only the ``n_seeds`` pairs a decision needs: every step that no
    scored episode owns acts with the working actor (on-policy data for the update, with its own noise). The gate
    spends no env step of its own. With ``gate_mode="separate"``, the
    candidate and the incumbent are run on extra matched episodes after each update (counted in the budget).

    The parameters of :class:`~sb3_core.common.base.RiskAwareOnPolicyAlgorithm` apply, plus:

    :param clip_range: PPO clipping of the probability ratio in the surrogate (float or schedule)
    :param target_kl: epsilon, the trust-region radius of Eq. 3: after each update the measured mean
        KL(pi_after || pi_before) over the whole rollout is at most epsilon (backtracking guarantees it). 0.05 by
        default: 0.02 held the pendulum lane near an untrained policy (``benchmarks/learner_factors.py``)
    :param max_backtracks: halvings of the step toward theta_k before the candidate falls back to theta_k
    :param max_behaviour_weight: truncation of the importance weight pi_prox / pi_behaviour of the steps another
        policy acted (the paired gate's incumbent and candidate sides), > 0
    :param gate: False is the no-gate ablation (every candidate is committed)
    :param gate_mode: ``"paired"``: pairs from the training rollouts (no extra env steps); ``"separate"``:
        extra matched gate episodes after each update (the first design, kept for the ablation)
    :param gate_profile: ``"default"``, ``"paper"`` or a :class:`~sb3_core.common.gate.GateProfile`
    :param gate_kwargs: overrides of the profile's fields (e.g. ``dict(q=0.9, n_seeds=8)``), YAML-friendly;
        ``n_seeds`` is the number of pairs a decision needs
    :param gate_env: separate mode: environment of the matched evaluation, an env id or a factory; None uses
        the training environment's id (its registered spec)
    :param gate_env_kwargs: separate mode: keyword arguments of ``gym.make`` when ``gate_env`` is an id
    :param gate_horizon: score only the first ``gate_horizon`` steps of each paired episode (separate mode: cap
        the gate episodes); None: whole episodes. Paired mode: past the horizon the working actor runs the
        episode on, and the next window waits for its end (unless ``gate_cut_at_horizon``)
    :param gate_cut_at_horizon: paired mode with a ``gate_horizon``: a window ends when its scored episodes reach
        the horizon, and every env restarts then (the next window's matched reset, or seeds of their own once the
        decision has its pairs), the episodes it cuts bootstrapped with the critic. The two members of a pair then
        share their initial state and shift condition for ``gate_horizon`` steps rather than a whole episode: the
        rollout keeps as many distinct starts as without the gate, less one per pair and window
    :param gate_pair_slots: paired mode: the most pairs that run scored episodes at once (None: every pair of envs,
        ``n_envs // 2``). The envs past the slots always act with the working actor. While pairs run, the other
        envs' steps are the working actor's only on-policy data: with as many pairs as envs / 2 and episodes longer
        than a rollout (CartPoleNoVel: 500 steps, rollouts of 32), every step of a window was acted by the
        incumbent or the frozen candidate
    :param gate_pairing: paired mode: where the incumbent's side of a pair comes from. ``"split"``: the envs of a
        pair slot act with the incumbent and the candidate side by side, from one reset seed; ``"replay"``: the
        candidate replays the seeds (and action noise) of the incumbent's own scored episodes of earlier rollouts,
        so no env acts with theta_k and no episode start repeats within a rollout (see
        :class:`~sb3_core.common.pairing.ReplayedPairs`). Replays need ``gate_common_noise=True``
    :param gate_replay_limit: ``gate_pairing="replay"``: how many candidates that were not promoted may replay one
        of the incumbent's recorded episodes; a spent entry leaves the record, and its pair slot runs a live pair
        (theta_k acts) whose incumbent episode takes its place. None: every candidate until the next promotion,
        so that in a rollback streak all candidates replay the same few episodes (same starts, same noise)
    :param gate_final_decision: paired mode: after the last update of ``learn()``, judge it on extra pairs run in
        the training envs for the gate alone (counted in ``gate_env_steps`` and in ``num_timesteps``; frozen
        VecNormalize statistics; nothing of them trains). With ``gate_counts_budget`` their expected steps are
        reserved within ``total_timesteps``: the last update is the one after which another rollout would not
        leave room for them, and the run ends after the pairs, at or under the budget. Without it the committed
        policy ends at least one update behind the working actor, since the update after the last rollout is
        never judged
    :param gate_final_budget: the most env steps the final decision may take, as a share of ``total_timesteps``
        (with ``reset_num_timesteps=False``, of the run's total: a resumed run decides as the uninterrupted one),
        and with ``gate_counts_budget`` no more than the budget left. A decision expected to cost more (its
        windows x the longest scored episode so far x the envs), or with no pair scored yet, is skipped (nothing
        is reserved for it); one that reaches the cap before its pairs are complete keeps theta_k (a monitor,
        reason ``"final_budget"``, that accounts the steps)
    :param gate_final_pairs: complete pairs the final decision needs (None: ``n_seeds``, as every decision). The
        final decision sets the policy the run ends on, and its pairs cost only the gate's own steps (within
        ``gate_final_budget``): near convergence a task's episodes can be bimodal (MetaWorld's success or miss), and
        on four pairs one miss on one side moves the mean delta by a quarter of the gap
    :param gate_final_deterministic: the final decision's pairs act deterministically (each side's mode), as a
        deployed policy and the matched evaluation do; nothing of these steps trains, so they need no exploration.
        False: the sides act with the training noise, as in every other decision
    :param gate_common_noise: paired mode: the two sides of a pair share their action noise (common random
        numbers: a smaller variance of the paired deltas, but the two episodes of a pair are near-duplicates as
        training data); False draws each side's noise independently (the reset seeds stay matched)
    :param train_on_incumbent: paired mode: the incumbent's side of the pairs trains the actor (importance-weighted,
        as every step another policy acted). False keeps those steps out of the actor's loss (they still train the
        critic and score the gate): the actor then learns from the steps its own recent versions acted
    :param gate_every: paired mode: the next candidate is the working actor K updates after the last decision;
        in between the rollouts hold no pairs (the working actor acts in every env), so pairs take a smaller
        share of the data and each candidate is K updates away from its incumbent. Separate mode: judge the
        candidate every K iterations; in between, updates accumulate on a working copy while the committed policy
        collects the rollouts
    :param gate_deterministic: separate mode: deterministic gate actions; otherwise common random numbers
    :param gate_seed_refresh: separate mode: ``"promote"`` (default) keeps the matched set while the incumbent
        stays, so the incumbent's side of the pairs is reused (its uncertainty re-measured under the current
        critic) and a decision after a rollback costs half; ``"always"`` draws a new set every decision
    :param gate_counts_budget: gate environment steps count against ``total_timesteps`` (budget parity): the
        separate gate's, and the paired gate's final decision (its other pairs are rollout steps)
    :param score_scale: divide paired return deltas by this (default 1: raw returns), or ``"auto"``: by the
        standard deviation of recent training episode returns. With ``"auto"`` the paper's c_u and c_0 demand
        an improvement of 1-4% of the return spread per iteration, which stalled learning on the pendulum lane
        (see README); fit the constants to your task with the calibration tools before relying on them
    :param monitor_mode: ``"keep"`` keeps theta_k on monitor (Algorithm 1); ``"blend"`` moves
        ``blend_coef`` of the way to theta* (the paper's implementation paragraph)
    :param blend_coef: interpolation weight of the blend monitor mode, in (0, 1)
    :param rollback_mode: paired mode: what a rollback does to the working actor. The committed policy stays
        theta_k either way (Algorithm 1's invariant). ``"keep"`` (default) lets the working actor learn on, and the
        next candidate, the working actor, is judged against theta_k again; ``"restart"`` reloads theta_k into it,
        discarding every update since the candidate, including those made while its pairs ran (on CartPoleNoVel
        that cost one seed in five its learning, on MetaWorld faucet-open every figure; see docs/results.md).
        Separate mode judges the working actor itself: there a rollback always reloads theta_k
    :param no_evidence: a decision whose pairs carry no evidence (every paired delta zero) never rolls back.
        ``"surrogate"`` (default) promotes when the candidate's surrogate predicts a gain, else monitors;
        ``"monitor"`` always keeps theta_k (paired mode: the working actor learns on, so the next candidate differs
        more from theta_k, and learning does not stall)
    :param pivot_factor: on rollback, learning rate and epsilon are multiplied by this factor, in (0, 1]
    :param pivot_min_scale: lower bound of the pivot scale, in (0, 1]; a deep pivot (0.5 per rollback down to
        1/8) fed a spiral on the pendulum lane: smaller steps, smaller gains, more rollbacks
    :param pivot_relax: on promote, the pivot scale is multiplied by this (>= 1) and capped at 1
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
        target_kl: float = 0.05,
        max_backtracks: int = 10,
        max_behaviour_weight: float = 1.0,
        chunk_len: int = 32,
        cvar_alpha: float = 0.4,
        cvar_lambda: float = 0.95,
        cvar_estimator: str = "tail_advantage",
        cvar_trajectory: str = "episode",
        cvar_gamma: float | None = None,
        uncertainty_coef: float = 0.05,
        robust: bool = True,
        ensemble_coef: float = 1.0,
        bootstrap: str = "poisson",
        uncertainty_clip: float = 5.0,
        normalize_advantage: bool = True,
        nonfinite_env: str = "raise",
        gate: bool = True,
        gate_mode: str = "paired",
        gate_profile: str | gate_math.GateProfile = "default",
        gate_kwargs: dict[str, Any] | None = None,
        gate_env: str | Callable[[], gym.Env] | None = None,
        gate_env_kwargs: dict[str, Any] | None = None,
        gate_horizon: int | None = None,
        gate_cut_at_horizon: bool = False,
        gate_pair_slots: int | None = None,
        gate_pairing: str = "split",
        gate_replay_limit: int | None = None,
        gate_final_decision: bool = True,
        gate_final_budget: float = 0.1,
        gate_final_pairs: int | None = None,
        gate_final_deterministic: bool = False,
        gate_common_noise: bool = True,
        train_on_incumbent: bool = True,
        gate_every: int = 1,
        gate_deterministic: bool = True,
        gate_seed_refresh: str = "promote",
        gate_counts_budget: bool = True,
        score_scale: float | str = 1.0,
        monitor_mode: str = "keep",
        blend_coef: float = 0.5,
        rollback_mode: str = "keep",
        no_evidence: str = "surrogate",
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
        _require(max_behaviour_weight > 0, f"max_behaviour_weight must be > 0, got {max_behaviour_weight}")
        self.gate_profile = gate_math.get_gate_profile(gate_profile, **(gate_kwargs or {}))
        if gate_horizon is not None:
            _require_int("gate_horizon", gate_horizon, 1)
        _require(
            not gate_cut_at_horizon or (gate_horizon is not None and gate_mode == "paired"),
            "gate_cut_at_horizon=True cuts the paired windows at gate_horizon: it needs gate_mode='paired' and a "
            "gate_horizon",
        )
        _require_int("gate_every", gate_every, 1)
        if gate_pair_slots is not None:
            _require_int("gate_pair_slots", gate_pair_slots, 1)
        _require(
            isinstance(gate_final_budget, (int, float)) and 0.0 < gate_final_budget <= 1.0,
            f"gate_final_budget must be a share of total_timesteps in (0, 1], got {gate_final_budget!r}",
        )
        if gate_final_pairs is not None:
            # Two pairs at least, for a standard error
            _require_int("gate_final_pairs", gate_final_pairs, 2)
        _require(gate_mode in GATE_MODES, f"gate_mode must be one of {GATE_MODES}, got {gate_mode!r}")
        _require(gate_pairing in GATE_PAIRINGS, f"gate_pairing must be one of {GATE_PAIRINGS}, got {gate_pairing!r}")
        if gate_replay_limit is not None:
            _require_int("gate_replay_limit", gate_replay_limit, 1)
            _require(
                gate_pairing == "replay",
                f"gate_replay_limit limits the replays of the incumbent's record: it needs gate_pairing='replay', got "
                f"{gate_pairing!r}",
            )
        _require(
            gate_pairing != "replay" or gate_common_noise,
            "gate_pairing='replay' replays the incumbent's action noise with its seeds: it needs "
            "gate_common_noise=True",
        )
        _require(
            gate_mode != "paired" or self.gate_profile.n_seeds >= 2,
            f"the paired gate needs n_seeds >= 2 pairs per decision (for a standard error), got "
            f"{self.gate_profile.n_seeds}",
        )
        _require(
            gate_seed_refresh in SEED_REFRESH,
            f"gate_seed_refresh must be one of {SEED_REFRESH}, got {gate_seed_refresh!r}",
        )
        _require(monitor_mode in MONITOR_MODES, f"monitor_mode must be one of {MONITOR_MODES}, got {monitor_mode!r}")
        _require(
            rollback_mode in ROLLBACK_MODES, f"rollback_mode must be one of {ROLLBACK_MODES}, got {rollback_mode!r}"
        )
        _require(
            no_evidence in NO_EVIDENCE_MODES, f"no_evidence must be one of {NO_EVIDENCE_MODES}, got {no_evidence!r}"
        )
        _require(
            no_evidence == "surrogate" or gate_mode == "paired",
            f"no_evidence={no_evidence!r} needs gate_mode='paired' (a separate-gate monitor discards the candidate: "
            "ties would stall learning)",
        )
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
        self.gate_mode = gate_mode
        self.gate_env = gate_env
        self.gate_env_kwargs = dict(gate_env_kwargs or {})
        self.gate_horizon = gate_horizon
        self.gate_cut_at_horizon = gate_cut_at_horizon
        self.gate_pair_slots = gate_pair_slots
        self.gate_pairing = gate_pairing
        self.gate_replay_limit = gate_replay_limit
        self.gate_final_decision = gate_final_decision
        self.gate_final_budget = gate_final_budget
        self.gate_final_pairs = gate_final_pairs
        self.gate_final_deterministic = gate_final_deterministic
        self.gate_common_noise = gate_common_noise
        self.train_on_incumbent = train_on_incumbent
        self.gate_every = gate_every
        self.gate_deterministic = gate_deterministic
        self.gate_seed_refresh = gate_seed_refresh
        self.gate_counts_budget = gate_counts_budget
        self.score_scale = score_scale
        self.monitor_mode = monitor_mode
        self.blend_coef = blend_coef
        self.rollback_mode = rollback_mode
        self.no_evidence = no_evidence
        self.pivot_factor = pivot_factor
        self.pivot_min_scale = pivot_min_scale
        self.pivot_relax = pivot_relax
        # Separate mode: the training env id, kept so the gate can rebuild matched envs (also after load)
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
        self.max_behaviour_weight = max_behaviour_weight
        if _init_setup_model:
            self._setup_model()
            if self.gate and self.gate_mode == "separate" and self.env is not None:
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
            self.matched_resets = 0
            # The longest episode a pair has scored (the final decision's estimate of a window)
            self.longest_scored_episode = 0
            seed = 0 if self.seed is None else int(self.seed)
            self.gate_rng = np.random.default_rng(np.random.SeedSequence([seed, 7]))
            # theta_k, the committed policy (None until the first update)
            self._incumbent: ActorState | None = None
            # Paired mode: theta*, the candidate under judgement, and its pairs; the working actor (self.policy)
            # is what the updates move, ahead of both
            self._candidate: ActorState | None = None
            self._candidate_gain = float("nan")
            # Paired mode with gate_every > 1: updates of the working actor alone before the next candidate, and
            # the predicted gains of the updates since the last candidate (the next one's Delta^sur)
            self._updates_to_candidate = 0
            self._gain_since_candidate = 0.0
            self._pairs: MatchedPairs | None = None
            self._noise_rngs: list[np.random.Generator] | None = None
            # The working actor between two learn() calls (the model holds the incumbent in between)
            self._working: ActorState | None = None
            # Separate mode: the matched set and the incumbent's cached episodes
            self._gate_seeds: list[int] | None = None
            self._incumbent_cache: MatchedEpisodes | None = None
        # Runtime only, never saved
        self._acting: tuple[RecurrentEnsemblePolicy, RecurrentEnsemblePolicy] | None = None
        # Paired gSDE noise: steps since the pair noise was last reset (it is redrawn every sde_sample_freq steps
        # from each episode's start, so that a replay meets its recorded episode's matrices)
        self._noise_step = 0
        self._sde_noise: th.Tensor | None = None
        self._candidate_is_working = False
        # The actor states of the envs acted by the incumbent or a frozen candidate (the buffer keeps the working
        # actor's)
        self._acting_pi_states: tuple[th.Tensor, ...] | None = None
        # The final decision's pairs: steps acted for the gate alone (no buffer row), and each step's critic latent
        self._scoring_only = False
        self._step_critic_latent: th.Tensor | None = None
        self._gate_pool: MatchedEnvPool | None = None
        self._callback_root: BaseCallback | None = None
        self._stop_requested = False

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
        return [
            *super()._excluded_save_params(),
            "_acting",
            "_gate_pool",
            "_callback_root",
            "_sde_noise",
            "_candidate_is_working",
            "_acting_pi_states",
            "_scoring_only",
            "_step_critic_latent",
        ]

    def _restore_committed_policy(self) -> None:
        # An error in the middle of learn() leaves a working copy or a candidate loaded: theta_k is what stays
        if self._incumbent is not None:
            self.load_actor_state(self._incumbent)

    def _init_callback(self, callback: MaybeCallback, progress_bar: bool = False) -> BaseCallback:
        root = super()._init_callback(callback, progress_bar)
        self._callback_root = root
        self._stop_requested = False
        return root

    @property
    def _paired(self) -> bool:
        return self.gate and self.gate_mode == "paired"

    # ------------------------------------------------------------------ step 1: the (paired) rollout
    def collect_rollouts(self, env: VecEnv, callback: BaseCallback, rollout_buffer: Any, n_rollout_steps: int) -> bool:
        if self._stop_requested:
            return False
        return super().collect_rollouts(env, callback, rollout_buffer, n_rollout_steps)

    def _matched_pairs(self, n_envs: int) -> MatchedPairs:
        # "split" in models saved before gate_pairing existed
        pairs_class = ReplayedPairs if getattr(self, "gate_pairing", "split") == "replay" else MatchedPairs
        if self._pairs is None or self._pairs.n_envs != n_envs or type(self._pairs) is not pairs_class:
            seed = 0 if self.seed is None else int(self.seed)
            options: dict[str, Any] = {}
            if pairs_class is ReplayedPairs:
                options["max_replays"] = getattr(self, "gate_replay_limit", None)  # None in models saved before it
            self._pairs = pairs_class(
                n_envs,
                self.n_steps,
                horizon=self.gate_horizon,
                seed=seed,
                quota=self.gate_profile.n_seeds,
                max_slots=getattr(self, "gate_pair_slots", None),  # None in models saved before it existed
                cut_at_horizon=getattr(self, "gate_cut_at_horizon", False),
                **options,
            )
        return self._pairs

    def _on_rollout_start(self, env: VecEnv) -> None:
        """Paired gate: after a new candidate (or when every pair slot is done), all envs restart together, each
        pair with one seed and one action-noise stream. The episodes this cuts are training data as any other
        (the rollout before ended on a bootstrapped value)."""
        if self._incumbent is None:
            self._incumbent = self.actor_state()
        if self.gate and self.gate_mode == "separate" and self.gate_every > 1:
            # The committed policy collects the rollout: copy it once here, not at every step
            self._acting = self._acting_policies()
        if not self._paired:
            return
        self._reset_pair_noise()  # drawn anew at the start of a rollout, as SB3 resets gSDE's noise
        pairs = self._matched_pairs(env.num_envs)
        pairs.begin_rollout()
        # Before the first candidate there is nothing to judge: every env acts with the working actor
        if pairs.reset_due(self._scoring_only) and self._candidate is not None:
            self._last_obs = self._matched_reset(env, pairs)
            self._last_episode_starts = np.ones(env.num_envs, dtype=bool)
        elif self._noise_rngs is None or len(self._noise_rngs) != env.num_envs:
            self._noise_rngs = [np.random.default_rng(pairs.noise_seed(i)) for i in range(env.num_envs)]
        self._acting = self._acting_policies()

    def _matched_reset(self, env: VecEnv, pairs: MatchedPairs) -> Any:
        """Reset all envs, each pair with one seed and one action-noise stream; returns the first observations."""
        seeds = pairs.matched_reset(scoring_only=self._scoring_only)
        obs = _reset_with_seeds(env, seeds)
        self._noise_rngs = [self._noise_stream(pairs, s, role) for s, role in zip(seeds, pairs.roles, strict=True)]
        self._reset_pair_noise()
        self.matched_resets += 1
        pairs.record_first_observations(self._raw_obs(obs))
        return obs

    def _reset_pair_noise(self) -> None:
        """The pair noise starts anew with the scored episodes (gSDE: drawn at their first step)."""
        self._sde_noise = None
        self._noise_step = 0

    def _noise_stream(self, pairs: MatchedPairs, seed: int, role: int) -> np.random.Generator:
        """The action-noise generator of an episode reset with ``seed`` and acted by ``role``: one stream per pair
        with common random numbers, one per side without."""
        stream = 1 if not self.gate_common_noise and role == CANDIDATE else 0
        return np.random.default_rng(pairs.noise_seed(seed, stream))

    def _policy_copy(self) -> RecurrentEnsemblePolicy:
        """A new policy of the same class and sizes holding the current weights (``deepcopy`` cannot copy gSDE's
        exploration matrix, a non-leaf tensor)."""
        # Building a policy draws its initial weights: the run's torch generator must not see it (a resumed run
        # builds the copies at another point than the uninterrupted one)
        devices = [self.device] if self.device.type == "cuda" else []
        with th.random.fork_rng(devices=devices):
            policy = self.policy_class(  # type: ignore[call-arg]
                self.observation_space, self.action_space, self.lr_schedule, use_sde=self.use_sde, **self.policy_kwargs
            ).to(self.device)
        policy.load_state_dict(self.policy.state_dict())
        return policy  # type: ignore[return-value]

    def _acting_policies(self) -> tuple[RecurrentEnsemblePolicy, RecurrentEnsemblePolicy]:
        """Copies of the policy holding the incumbent's and the candidate's actor (the critic is not read)."""
        acting = self._acting or (self._policy_copy(), self._policy_copy())
        assert self._incumbent is not None
        for policy, state in zip(acting, (self._incumbent, self._candidate or self._incumbent), strict=True):
            with th.no_grad():
                for p, saved in zip(policy.actor_parameters(), state.params, strict=True):
                    p.copy_(saved)
            policy.set_training_mode(False)
        # A candidate taken at the last update is the working actor itself until the next update
        self._candidate_is_working = self._candidate is not None and _same_tensors(
            self.policy.actor_parameters(), self._candidate.params
        )
        return acting

    def _act(
        self, obs: th.Tensor | dict[str, th.Tensor], rnn_states: RNNStates, episode_starts: th.Tensor
    ) -> tuple[th.Tensor, th.Tensor, th.Tensor, RNNStates]:
        """Paired gate: each env acts with its side's actor, pair members with the same noise; the stored
        log-probabilities are the acting policy's (the behaviour policy of each step)."""
        if not self._paired or self._acting is None or self._incumbent is None:
            if self._acting is None or not self.gate or self.gate_mode != "separate" or self.gate_every == 1:
                return super()._act(obs, rnn_states, episode_starts)
            return self._act_committed(obs, rnn_states, episode_starts)
        assert self._pairs is not None and self._noise_rngs is not None
        incumbent, candidate = self._acting
        latent, vf_state = self.policy.critic_step(obs, rnn_states.vf, episode_starts)
        self._step_critic_latent = latent
        values = self.policy.value_from_latent(latent)
        roles = self._pairs.acting_roles()
        # The pair noise is drawn while some env runs a scored episode: every env then draws its pair's noise, used
        # or not, so that both members stay in step (a stream starts anew with each scored episode)
        if (roles != WORKING).any():
            if self.use_sde:
                # gSDE: one exploration matrix per env, redrawn every sde_sample_freq steps, the same within a pair
                redraw = self.sde_sample_freq > 0 and self._noise_step % self.sde_sample_freq == 0
                if self._sde_noise is None or redraw:
                    self._sde_noise = self._draw_sde_noise(incumbent)
            else:
                draw = "random" if self._discrete else "standard_normal"
                noise = np.stack([getattr(rng, draw)(self._noise_size) for rng in self._noise_rngs])
                noise_t = th.as_tensor(noise, dtype=th.float32, device=self.device)

        # One forward pass per actor. A recurrent working actor steps on every env, whoever acts: the buffer
        # stores its own states, because the update re-runs its recurrence from them (a state the incumbent's or a
        # frozen candidate's LSTM computed would condition the working actor on another network's memory). The
        # incumbent and a frozen candidate step from their own states, kept for acting only. A candidate that is the
        # working actor itself (no update since it was taken) shares its pass, with the pair noise on its scored rows
        sides = (
            (INCUMBENT, incumbent),
            (CANDIDATE, self.policy if self._candidate_is_working else candidate),
            (WORKING, self.policy),
        )
        passes: dict[int, tuple[Distribution, tuple[th.Tensor, ...]]] = {}
        if self.policy.is_recurrent:
            passes[id(self.policy)] = self.policy.actor_step(obs, rnn_states.pi, episode_starts)
        actions: th.Tensor | None = None
        log_probs: th.Tensor | None = None
        pi_state: tuple[th.Tensor, ...] | None = None
        for role, policy in sides:
            acts_here = roles == role
            if not acts_here.any():
                continue
            if id(policy) not in passes:
                states = rnn_states.pi if policy is self.policy else self._acting_states(rnn_states.pi)
                passes[id(policy)] = policy.actor_step(obs, states, episode_starts)
            dist, state = passes[id(policy)]
            if self._scoring_only and getattr(self, "gate_final_deterministic", False):
                side_actions = dist.get_actions(deterministic=True)  # the final decision's deterministic pairs
            elif role == WORKING:
                side_actions = dist.get_actions()  # the working actor's own noise (gSDE: its own matrices)
            elif self.use_sde:
                side_actions = gsde_with_noise(dist, policy.log_std, self._sde_noise)  # type: ignore[arg-type]
            else:
                side_actions = sample_with_noise(dist, noise_t)
            side_log_probs = dist.log_prob(side_actions)
            if actions is None or log_probs is None or pi_state is None:
                actions, log_probs, pi_state = side_actions, side_log_probs, state
                continue
            here = th.as_tensor(acts_here, device=self.device)
            actions = th.where(here.view(-1, *([1] * (actions.dim() - 1))), side_actions, actions)
            log_probs = th.where(here, side_log_probs, log_probs)
            pi_state = tuple(th.where(here.view(1, -1, 1), new, old) for new, old in zip(state, pi_state, strict=True))
        assert actions is not None and log_probs is not None and pi_state is not None
        if not self.train_on_incumbent and not self._scoring_only:
            # This step's row of the buffer (it is stored after the env step): the incumbent's side does not train
            # the actor
            self.rollout_buffer.actor_weights[self.rollout_buffer.pos] = roles != INCUMBENT
        self._acting_pi_states = pi_state
        actions = actions.reshape((-1, *(self.action_space.shape or ())))
        working_states = passes[id(self.policy)][1] if self.policy.is_recurrent else pi_state
        return actions, values, log_probs, RNNStates(working_states, vf_state)

    def _acting_states(self, working_states: tuple[th.Tensor, ...]) -> tuple[th.Tensor, ...]:
        """The actor states each env acts from: its acting policy's own (the incumbent's, or a frozen candidate's),
        of the same shape as the working actor's. A scored episode starts at a reset, where the state is zeroed,
        so envs that begin one need nothing carried over."""
        carried = self._acting_pi_states
        if carried is None or [c.shape for c in carried] != [w.shape for w in working_states]:
            carried = tuple(th.zeros_like(w) for w in working_states)
        return carried

    def _act_committed(
        self, obs: th.Tensor | dict[str, th.Tensor], rnn_states: RNNStates, episode_starts: th.Tensor
    ) -> tuple[th.Tensor, th.Tensor, th.Tensor, RNNStates]:
        """Separate mode with gate_every > 1: the committed policy acts, not the working copy (the critic is the
        current one); its copy was synced at the start of the rollout. As in the paired rollout, the buffer
        stores the working copy's own recurrent states, and the committed policy acts from its own."""
        assert self._acting is not None
        dist, self._acting_pi_states = self._acting[0].actor_step(
            obs, self._acting_states(rnn_states.pi), episode_starts
        )
        # The working copy's pass only carries its recurrence (a feed-forward policy has none)
        pi_state = (
            self.policy.actor_step(obs, rnn_states.pi, episode_starts)[1]
            if self.policy.is_recurrent
            else self._acting_pi_states
        )
        latent, vf_state = self.policy.critic_step(obs, rnn_states.vf, episode_starts)
        actions = dist.get_actions()
        log_probs = dist.log_prob(actions)
        actions = actions.reshape((-1, *(self.action_space.shape or ())))
        return actions, self.policy.value_from_latent(latent), log_probs, RNNStates(pi_state, vf_state)

    def _draw_sde_noise(self, policy: RecurrentEnsemblePolicy) -> th.Tensor:
        """Standard-normal gSDE exploration noise, (n_envs, latent_sde_dim, action_dim), from each env's stream."""
        assert self._noise_rngs is not None
        shape = tuple(policy.log_std.shape)
        noise = np.stack([rng.standard_normal(shape) for rng in self._noise_rngs])
        return th.as_tensor(noise, dtype=th.float32, device=self.device)

    @property
    def _discrete(self) -> bool:
        return isinstance(self.action_space, gym.spaces.Discrete)

    @property
    def _noise_size(self) -> int:
        """Noise per env and step, flattened: uniforms for the Gumbel-max draw (Discrete), normals per action
        dimension (the matched evaluator's noise shape)."""
        return int(np.prod(noise_shape(self.action_space)))

    def _on_env_step(
        self, env: VecEnv, pos: int, new_obs: Any, rewards: np.ndarray, dones: np.ndarray, new_states: RNNStates
    ) -> Any:
        """Paired gate: account the step of every scored episode (raw rewards). Once every pair slot is done, all
        envs restart together at once (the episodes this cuts are bootstrapped with the critic); with one env,
        each episode of a pair starts from its seed."""
        if not self._paired or self._pairs is None:
            return new_obs
        self._noise_step += 1
        pairs = self._pairs
        vec_normalize = self.get_vec_normalize_env()
        raw_rewards = vec_normalize.get_original_reward() if vec_normalize is not None else rewards
        reseed = pairs.step(pos, raw_rewards, dones)
        reset_due = pairs.reset_due(self._scoring_only)
        if reseed is not None:
            new_obs = _reset_with_seeds(env, [reseed])
            self._noise_rngs = [self._noise_stream(pairs, reseed, int(pairs.roles[0]))]
            self._reset_pair_noise()
            pairs.record_first_observations(self._raw_obs(new_obs))
        elif pos + 1 < self.n_steps and ((reset_due and self._candidate is not None) or pairs.free_reset_pending):
            # The next window of pairs for the same candidate starts now rather than at the next rollout; or, the
            # quota met, every env restarts with a seed of its own (pair members would repeat each other's starts)
            self._bootstrap_cut_episodes(new_obs, rewards, ~np.asarray(dones, dtype=bool), new_states)
            dones[:] = True
            if reset_due:
                new_obs = self._matched_reset(env, pairs)
            else:
                new_obs = _reset_with_seeds(env, pairs.free_reset())
        return new_obs

    def _raw_obs(self, obs: Any) -> Any:
        vec_normalize = self.get_vec_normalize_env()
        return vec_normalize.get_original_obs() if vec_normalize is not None else obs

    # ------------------------------------------------------------------ the iteration
    def train(self) -> None:
        """Steps 2-5 of Algorithm 1 on the rollout just collected (step 1)."""
        self.policy.set_training_mode(True)
        self._update_learning_rates(self.pivot_scale)
        epsilon = self.target_kl * self.pivot_scale
        clip_range = self.clip_range(self._current_progress_remaining)  # type: ignore[operator]
        if self._incumbent is None:
            self._incumbent = self.actor_state()
        self.gate_iteration += 1
        self.logger.record("train/clip_range", clip_range)

        # Eqs. 1-2: risk-aware advantages, value function and ensemble fit, per-step uncertainty. The critic keeps
        # learning whatever the gate decides
        critic = self._guarded_update(lambda _: self._critic_phase())
        if critic is None:
            self._decide_without_gate("rollback", "nonfinite", float("nan"), None)
            return
        critic.record(self.logger)

        # Eqs. 6-9, paired gate: the candidate against the incumbent on the pairs it has completed, before the
        # working actor moves on (a rollback restarts it from theta_k)
        judged = self._paired and self._candidate is not None and self._judge_pairs(critic)
        if judged:
            # The decided candidate is done with, whatever the update below does: the next one is taken after
            # the next good update, and no pair runs while there is none
            self._candidate = None
            self._updates_to_candidate = self.gate_every - 1
            self._matched_pairs(self.n_envs).restart()

        # Eq. 3: the working actor's step, backtracked into KL(pi_after || pi_before) <= epsilon
        step = self._guarded_update(lambda before: self._candidate_step(before, clip_range, epsilon))
        if step is None:
            self._decide_without_gate("rollback", "nonfinite", critic.u_rollout, None)
            return
        step.record(self.logger)
        self._n_updates += self.n_epochs
        self.logger.record("train/n_updates", self._n_updates, exclude="tensorboard")

        if not self.gate:
            self._decide_without_gate("promote", "no_gate", critic.u_rollout, step)
        elif self._paired:
            self._gain_since_candidate += step.surrogate_gain
            if self._candidate is None and self._updates_to_candidate > 0:
                self._updates_to_candidate -= 1
            elif self._candidate is None or (self._pairs is not None and not self._pairs.started):
                # The working actor becomes the next candidate; its pairs start with the next rollout (the pairs
                # were restarted at the last decision, and no pair runs while there is no candidate). A candidate
                # whose window has not begun (it waits for episodes to end) gives way to this later version, so
                # that the policy the pairs judge is as fresh as their start allows
                previous_gain = self._candidate_gain if self._candidate is not None else 0.0
                self._candidate = self.actor_state()
                self._candidate_gain = previous_gain + self._gain_since_candidate
                self._gain_since_candidate = 0.0
            if getattr(self, "gate_final_decision", False) and self._last_update():
                # The last iteration of learn(): this update has no next rollout to be judged in. Once its pairs
                # have run, the budget left is theirs: no rollout follows
                if self._final_decision():
                    self._stop_requested = True
        elif self.gate_iteration % self.gate_every == 0:
            self._separate_gate_decision(critic, step)

    def _candidate_step(self, before: ActorState, clip_range: float, epsilon: float) -> CandidateStep:
        """Eq. 3: clipped-surrogate epochs of the CVaR objective minus beta U, then the hard KL bound."""
        # Other policies acted in the rollout (paired gate, or the committed one while a working copy learns):
        # the update's proximal policy is the actor it starts from
        other_actors = self.gate and (self._paired or self.gate_every > 1)
        reference = self._distribution_params(store_proximal=other_actors)
        beta = self.uncertainty_coef if self.robust else 0.0
        # No minibatch early stop (SB3's target_kl rule): the backtracking below bounds the full-batch KL exactly,
        # and a noisy minibatch estimate stopped the epochs long before the bound (measured on the pendulum lane)
        epochs = self._clipped_surrogate_update(clip_range, beta, early_stop_kl=None)
        kl, backtracks, gain = self._enforce_trust_region(before, reference, epsilon)
        return CandidateStep(kl=kl, epsilon=epsilon, backtracks=backtracks, surrogate_gain=gain, epochs=epochs)

    def _enforce_trust_region(
        self, before: ActorState, reference: list[th.Tensor], epsilon: float
    ) -> tuple[float, int, float]:
        """Backtrack theta = theta_0 + s (theta* - theta_0), s = 1, 1/2, 1/4, ..., until the measured mean
        KL(pi_theta || pi_theta_0) on the whole batch is <= epsilon; s = 0 (theta_0 itself) as the last resort.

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
            self._interpolate(before.params, candidate, step)
            kl, gain = self._rollout_kl(reference)
        if kl > epsilon:
            self._interpolate(before.params, candidate, 0.0)
            kl, gain = self._rollout_kl(reference)
            backtracks += 1
        return kl, backtracks, gain

    def _interpolate(self, start: list[th.Tensor], end: list[th.Tensor], step: float) -> None:
        with th.no_grad():
            for p, a, b in zip(self.policy.actor_parameters(), start, end, strict=True):
                p.copy_(a + step * (b - a))

    # ------------------------------------------------------------------ the paired gate (Eqs. 6-9)
    def _judge_pairs(self, critic: CriticFit) -> bool:
        """Decide on the candidate once it has ``n_seeds`` complete pairs.

        :return: whether a decision was taken (then a new candidate follows this iteration's update)
        """
        assert self._pairs is not None
        self._pairs.add_uncertainty(self.rollout_buffer.uncertainty)
        self.logger.record("gate/pairs_complete", self._pairs.n_complete)
        if self._pairs.n_complete < self.gate_profile.n_seeds:
            return False
        self._decide_on_pairs(critic.u_rollout)
        return True

    def _decide_on_pairs(self, u_rollout: float, gate_steps: int = 0, final: bool = False) -> None:
        """Eqs. 6-9 on the candidate's complete pairs, and Algorithm 1's branch for the decision."""
        assert self._pairs is not None and self._candidate is not None and self._incumbent is not None
        pairs = self._pairs.take()
        self.longest_scored_episode = max(
            getattr(self, "longest_scored_episode", 0),
            int(pairs.candidate_lengths.max(initial=0)),
            int(pairs.incumbent_lengths.max(initial=0)),
        )
        scale = self._score_scale_value()
        scores = gate_math.evaluate_gate(
            pairs.candidate_returns / scale,
            pairs.incumbent_returns / scale,
            float(np.mean(pairs.candidate_uncertainty)),
            float(np.mean(pairs.incumbent_uncertainty)),
            self.gate_window,
            self.gate_profile,
        )
        decision, reason = self._decide(scores, pairs.candidate_returns - pairs.incumbent_returns, self._candidate_gain)

        # Algorithm 1's invariants: only promote commits theta*; monitor and rollback keep theta_k
        if decision == "promote":
            self._incumbent = self._candidate
            self.pivot_scale = min(1.0, self.pivot_scale * self.pivot_relax)
            self._pairs.settle("candidate")
        elif decision == "rollback":
            if self.rollback_mode == "restart":
                # The working actor (and its optimiser) restart from theta_k
                self.load_actor_state(self._incumbent)
            self._pivot_after_rollback()
            self._pairs.settle("kept")
        elif self.monitor_mode == "blend":
            self._incumbent = self._blend(self._incumbent, self._candidate)
            self._pairs.settle("new")  # the blend has not acted: it has no episodes to replay
        else:
            self._pairs.settle("kept")
        self.gate_counts[decision] += 1
        lengths = float(np.mean(pairs.candidate_lengths))
        self._emit(
            self._make_record(
                decision,
                reason,
                scores,
                candidate_returns=pairs.candidate_returns,
                incumbent_returns=pairs.incumbent_returns,
                u_candidate=float(np.mean(pairs.candidate_uncertainty)),
                u_incumbent=float(np.mean(pairs.incumbent_uncertainty)),
                scale=scale,
                u_rollout=u_rollout,
                step=None,
                surrogate_gain=self._candidate_gain * lengths / scale,
                gate_steps=gate_steps,
                seeds=pairs.seeds,
                unmatched=pairs.unmatched,
                final=final,
            )
        )
        if pairs.unmatched:
            self.logger.record("gate/unmatched_pairs", pairs.unmatched)

    def _last_update(self) -> bool:
        """Whether this update is learn()'s last: the budget is spent, or the next rollout would not leave room
        for the final decision's expected steps (reserved within ``total_timesteps`` when the gate's steps count
        against it, so that CORE's run takes no more env steps than a gate-free one's)."""
        assert self.env is not None
        if self.num_timesteps >= self._total_timesteps:
            return True
        reserve = self._final_reserve()
        rollout_steps = self.n_steps * self.env.num_envs
        return reserve > 0 and self.num_timesteps + rollout_steps + reserve > self._total_timesteps

    def _final_cap(self) -> int:
        """The most env steps the final decision may take: ``gate_final_budget`` of the run's total (a resumed
        run's total, as the uninterrupted one's: the same decisions), and, when the gate's steps count against
        the budget, no more than the budget left."""
        cap = int(getattr(self, "gate_final_budget", 0.1) * self._total_timesteps)
        if self.gate_counts_budget:
            cap = min(cap, self._total_timesteps - self.num_timesteps)
        return cap

    def _final_reserve(self) -> int:
        """The env steps kept back from training for the final decision, when they count against the budget and
        its expected steps fit its cap (else 0: no pair scored yet, a decision it would skip, or steps that are
        the gate's own). The reserve is the estimate with live pairs alone (the most windows), at most the cap:
        with replays the estimate varies with the replay record, and one that grew after the last update was
        chosen would leave the decision no room."""
        assert self.env is not None
        if not self.gate_counts_budget:
            return 0
        pairs = self._matched_pairs(self.env.num_envs)
        cap = self._final_cap()
        if not 0 < self._expected_final_steps(pairs) <= cap:
            return 0
        return min(self._expected_final_steps(pairs, replays=False), cap)

    def _final_decision(self) -> bool:
        """``gate_final_decision``: judge the working actor, the last update, against theta_k on pairs run for
        the gate alone; a candidate still collecting pairs gives way to it (the working actor is its later
        version). Nothing of these steps trains, and VecNormalize's statistics stay as the last rollout left them.

        :return: whether its pairs ran (False: nothing to judge, or skipped)
        """
        assert self._incumbent is not None and self.env is not None
        working = self.actor_state()
        if _same_tensors(working.params, self._incumbent.params):
            return False  # no update since the last commit: nothing to judge
        pairs = self._matched_pairs(self.env.num_envs)
        cap = self._final_cap()
        expected = self._expected_final_steps(pairs)
        self.logger.record("gate/final_expected_steps", expected)
        if expected == 0 or expected > cap:
            # No pair scored yet (a run too short for one decision has no estimate), or too dear for the budget
            # left: the last update waits for the next learn() call's first decision
            if self.verbose >= 1:
                print(f"CORE: no final decision, its pairs would take about {expected} env steps (cap {cap})")
            return False
        self._candidate_gain = (self._candidate_gain if self._candidate is not None else 0.0) + (
            self._gain_since_candidate
        )
        self._gain_since_candidate = 0.0
        self._candidate = working
        pairs.restart()
        pairs.quota = self._final_quota()  # this decision's alone: restored below
        vec_normalize = self.get_vec_normalize_env()
        was_training = vec_normalize.training if vec_normalize is not None else False
        if vec_normalize is not None:
            vec_normalize.training = False
        self._scoring_only = True
        try:
            steps, u_mean, stopped = self._collect_final_pairs(self.env, pairs, cap)
        finally:
            self._scoring_only = False
            if vec_normalize is not None:
                vec_normalize.training = was_training
        self._account_gate_steps(steps)
        if pairs.quota_met:
            self._decide_on_pairs(u_mean, gate_steps=steps, final=True)
        else:
            # The cap (or a non-finite env output) came first: theta_k stays, and a record still accounts the steps
            self.gate_counts["monitor"] += 1
            self._emit(self._make_record("monitor", stopped, None, u_rollout=u_mean, gate_steps=steps, final=True))
        # Whatever was decided, the next learn() starts without a candidate (its first update makes one)
        self._candidate = None
        self._updates_to_candidate = self.gate_every - 1
        pairs.quota = self.gate_profile.n_seeds
        pairs.restart()
        return True

    def _final_quota(self) -> int:
        """The complete pairs the final decision needs: ``gate_final_pairs``, else ``n_seeds``."""
        final_pairs = getattr(self, "gate_final_pairs", None)  # None in models saved before it existed
        return self.gate_profile.n_seeds if final_pairs is None else int(final_pairs)

    def _expected_final_steps(self, pairs: MatchedPairs, replays: bool = True) -> int:
        """The env steps of the final decision's pairs: windows x the longest scored episode of the run so far (a
        window lasts until its last pair ends) x the envs; 0 before any pair was scored. The length is the
        model's own saved state, so a resumed run estimates as the uninterrupted one.

        :param replays: count the second pair a replay unit scores while the replay record lasts; False: live
            pairs alone, one a slot (the most windows)
        """
        length = getattr(self, "longest_scored_episode", 0)
        windows = -(-self._final_quota() // pairs.pairs_per_window(scoring_only=replays))
        # A sequential window is a unit of two episodes in the one env
        return windows * length * (2 if pairs.sequential else pairs.n_envs)

    def _collect_final_pairs(self, env: VecEnv, pairs: MatchedPairs, cap: int) -> tuple[int, float, str]:
        """Step the training envs, each pair with its side's actor, until the candidate has its quota of pairs or
        the steps reach ``cap``.

        :return: the env steps taken, their mean clamped ensemble variance (U of these steps), and why the steps
            stopped short of the quota, if they did (``"final_budget"`` or ``"nonfinite"``)
        """
        self.policy.set_training_mode(False)
        self._on_rollout_start(env)  # the matched reset of every pair slot
        if self.use_sde:
            self.policy.reset_noise(env.num_envs)
        rnn_states = self._last_rnn_states
        if rnn_states is None:
            rnn_states = self.policy.initial_state(env.num_envs)
        uncertainty = np.zeros((self.n_steps, env.num_envs), dtype=np.float32)
        u_total, steps, pos = 0.0, 0, 0
        stopped = "final_budget"
        while not pairs.quota_met and steps + env.num_envs <= cap:
            if pos == self.n_steps:
                # Past one rollout's worth of steps: account it as a rollout and go on
                pairs.add_uncertainty(uncertainty)
                uncertainty.fill(0.0)
                pairs.begin_rollout()
                pos = 0
                if pairs.reset_due(scoring_only=True):
                    self._last_obs = self._matched_reset(env, pairs)
                    self._last_episode_starts = np.ones(env.num_envs, dtype=bool)
            with th.no_grad():
                obs_tensor = obs_as_tensor(self._last_obs, self.device)  # type: ignore[arg-type]
                starts = th.as_tensor(self._last_episode_starts, dtype=th.float32, device=self.device)
                actions, _, _, new_states = self._act(obs_tensor, rnn_states, starts)
                assert self._step_critic_latent is not None
                u = ensemble_variance(self.policy.ensemble_q(self._step_critic_latent, actions), self.uncertainty_clip)
            uncertainty[pos] = u.cpu().numpy()
            u_total += float(u.sum())
            new_obs, rewards, dones, infos = self._step_env(env, self._clip_to_action_space(actions.cpu().numpy()))
            steps += env.num_envs
            if self._check_env_output(new_obs, rewards, infos, pos):
                stopped = "nonfinite"  # nonfinite_env="skip_update": no decision on a broken episode
                break
            new_obs = self._on_env_step(env, pos, new_obs, rewards, dones, new_states)
            self._last_obs, self._last_episode_starts, rnn_states = new_obs, dones, new_states
            pos += 1
        pairs.add_uncertainty(uncertainty)
        self._last_rnn_states = rnn_states
        return steps, u_total / max(1, steps), stopped

    def _decide(self, scores: gate_math.GateScores, deltas: np.ndarray, surrogate_gain: float) -> tuple[str, str]:
        """Eq. 7's decision on the pairs' scores, or, without evidence (every pair tied), the surrogate's: promote
        on a predicted gain, else monitor, never a rollback. Only scored decisions enter the window of Eqs. 8-9.

        :return: the decision and its reason (``"gate"`` or ``"no_evidence"``)
        """
        if not gate_math.has_evidence(deltas):
            if self.no_evidence == "monitor":
                return gate_math.GateDecision.MONITOR.value, "no_evidence"
            return gate_math.no_evidence_decision(surrogate_gain).value, "no_evidence"
        self.gate_window.push(scores.observed_score)
        return scores.decision.value, "gate"

    def _blend(self, incumbent: ActorState, candidate: ActorState) -> ActorState:
        """The ``blend`` monitor mode: theta_k + blend_coef (theta* - theta_k), with the incumbent's optimiser."""
        params = [k + self.blend_coef * (c - k) for k, c in zip(incumbent.params, candidate.params, strict=True)]
        return ActorState(params=params, optimizer=incumbent.optimizer)

    # ------------------------------------------------------------------ the separate gate (gate_mode="separate")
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
                "CORE's separate gate needs environments it can reset with matched seeds: pass gate_env (an env id "
                "or a factory) when the training env was not made from a registered id, or use gate_mode='paired'"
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

    def _matched(self, seeds: list[int], noise_seed: int) -> MatchedEpisodes:
        envs = self._gate_envs(len(seeds))
        return run_matched_episodes(
            self.policy,
            envs,
            seeds,
            deterministic=self.gate_deterministic,
            horizon=self.gate_horizon,
            noise_seed=0 if self.gate_deterministic else noise_seed,
            obs_normalizer=self._obs_normalizer(),
            uncertainty_clip=self.uncertainty_clip,
            record_trajectories=self._cache_incumbent,
            uncertainty="offline",
        )

    def _score_scale_value(self) -> float:
        if self.score_scale != "auto":
            return float(self.score_scale)
        returns = [info["r"] for info in (self.ep_info_buffer or [])]
        scale = float(np.std(returns)) if len(returns) >= 2 else 0.0
        return scale if scale > 1e-8 else 1.0

    def _separate_gate_decision(self, critic: CriticFit, step: CandidateStep) -> None:
        """Evaluate incumbent and candidate on extra matched episodes and act on Eqs. 6-9."""
        assert self._incumbent is not None
        seeds = self._draw_seeds()
        # One noise stream per decision, shared by both sides (they are evaluated back to back)
        noise_seed = int(self.gate_rng.integers(0, 2**31 - 1))
        candidate_state = self.actor_state()
        gate_steps = 0
        # The incumbent's side, both sides measured under the same critic snapshot phi_k
        incumbent = self._incumbent_cache
        if incumbent is None:
            self.load_actor_state(self._incumbent)
            incumbent = self._matched(seeds, noise_seed)
            gate_steps += incumbent.env_steps
            self.load_actor_state(candidate_state)
        else:
            # Same seeds, same deterministic policy: the same episodes. Only the critic moved: re-measure U^ms
            incumbent = dataclasses.replace(
                incumbent, uncertainty=trajectory_uncertainty(self.policy, incumbent, self.uncertainty_clip)
            )
        candidate = self._matched(seeds, noise_seed)
        gate_steps += candidate.env_steps

        scale = self._score_scale_value()
        u_candidate, u_incumbent = float(np.mean(candidate.uncertainty)), float(np.mean(incumbent.uncertainty))
        scores = gate_math.evaluate_gate(
            candidate.returns / scale,
            incumbent.returns / scale,
            u_candidate,
            u_incumbent,
            self.gate_window,
            self.gate_profile,
        )
        decision, reason = self._decide(scores, candidate.returns - incumbent.returns, step.surrogate_gain)

        # Algorithm 1's invariants: only promote commits theta*; monitor / rollback keep theta_k
        if decision == "promote":
            self._incumbent = candidate_state
            # A new incumbent: a fresh matched set next time (whatever gate_seed_refresh says)
            self._gate_seeds = None
            self._incumbent_cache = None
            self.pivot_scale = min(1.0, self.pivot_scale * self.pivot_relax)
        elif decision == "monitor" and self.monitor_mode == "blend":
            self._incumbent = self._blend(self._incumbent, candidate_state)
            self.load_actor_state(self._incumbent)
            self._incumbent_cache = None
        else:
            self.load_actor_state(self._incumbent)
            self._incumbent_cache = incumbent if self._cache_incumbent else None
            if decision == "rollback":
                self._pivot_after_rollback()

        self._account_gate_steps(gate_steps)
        self.gate_counts[decision] += 1
        self._emit(
            self._make_record(
                decision,
                reason,
                scores,
                candidate_returns=candidate.returns,
                incumbent_returns=incumbent.returns,
                u_candidate=u_candidate,
                u_incumbent=u_incumbent,
                scale=scale,
                u_rollout=critic.u_rollout,
                step=step,
                surrogate_gain=step.surrogate_gain * float(np.mean(candidate.lengths)) / scale,
                gate_steps=gate_steps,
                seeds=seeds,
            )
        )

    # ------------------------------------------------------------------ decisions without a gate
    def _decide_without_gate(self, decision: str, reason: str, u_rollout: float, step: CandidateStep | None) -> None:
        """No gate (every update commits), or a non-finite update (rolled back to theta_k)."""
        if decision == "promote":
            self._incumbent = self.actor_state()
        else:
            assert self._incumbent is not None
            self.load_actor_state(self._incumbent)
            self._pivot_after_rollback()
        self.gate_counts[decision] += 1
        self._emit(self._make_record(decision, reason, None, u_rollout=u_rollout, step=step))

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
        scores: gate_math.GateScores | None,
        candidate_returns: np.ndarray | None = None,
        incumbent_returns: np.ndarray | None = None,
        u_candidate: float = float("nan"),
        u_incumbent: float = float("nan"),
        scale: float = float("nan"),
        u_rollout: float = float("nan"),
        step: CandidateStep | None = None,
        surrogate_gain: float = float("nan"),
        gate_steps: int = 0,
        seeds: list[int] | None = None,
        unmatched: int = 0,
        final: bool = False,
    ) -> GateRecord:
        nan = float("nan")
        score_values: dict[str, Any] = {f: nan if scores is None else getattr(scores, f) for f in SCORE_FIELDS}
        score_values["n_pairs"] = 0 if scores is None else int(scores.n_pairs)
        train_steps = self.num_timesteps - (self.total_gate_env_steps if self.gate_counts_budget else 0)
        return GateRecord(
            iteration=self.gate_iteration,
            timesteps=int(self.num_timesteps),
            decision=decision,
            reason=reason,
            **score_values,
            u_candidate=u_candidate,
            u_incumbent=u_incumbent,
            u_rollout=u_rollout,
            candidate_mean_return=float(np.mean(candidate_returns)) if candidate_returns is not None else nan,
            incumbent_mean_return=float(np.mean(incumbent_returns)) if incumbent_returns is not None else nan,
            score_scale=scale,
            kl=step.kl if step is not None else nan,
            surrogate_gain=surrogate_gain,
            kl_bound=step.epsilon if step is not None else self.target_kl * self.pivot_scale,
            backtracks=step.backtracks if step is not None else 0,
            pivot_scale=self.pivot_scale,
            gate_env_steps=gate_steps,
            total_gate_env_steps=self.total_gate_env_steps,
            train_env_steps=int(train_steps),
            promotions=self.gate_counts["promote"],
            monitors=self.gate_counts["monitor"],
            rollbacks=self.gate_counts["rollback"],
            profile=self.gate_profile.name,
            seeds=list(seeds or []),
            mode=self.gate_mode if self.gate else "no_gate",
            unmatched_pairs=unmatched,
            final=final,
        )

    def _emit(self, record: GateRecord) -> None:
        """Log under ``gate/...`` and hand the record to every callback with an ``on_gate_decision`` hook."""
        total = max(1, sum(self.gate_counts.values()))
        for key in (*SCORE_FIELDS, "u_candidate", "u_incumbent", "score_scale", "pivot_scale"):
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
        self.logger.record("gate/matched_resets", self.matched_resets)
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
        if self._working is not None:
            # Continue the working actor of the last learn() (the model held the incumbent in between)
            self.load_actor_state(self._working)
            self._working = None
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
            if self._incumbent is not None and self.gate:
                # Training ends on the committed policy, never on an unjudged working copy
                self._working = self.actor_state()
                self.load_actor_state(self._incumbent)
            logger = getattr(self, "_logger", None)  # unset when learn() failed before its setup
            if log_interval is not None and logger is not None and logger.name_to_value:
                # SB3 writes an iteration's train/ and gate/ records at the next iteration: flush the last one
                self.logger.dump(step=self.num_timesteps)

    def close_gate_envs(self) -> None:
        if self._gate_pool is not None:
            self._gate_pool.close()
            self._gate_pool = None


def _same_tensors(a: Iterable[th.Tensor], b: Iterable[th.Tensor]) -> bool:
    """Whether two lists of parameters are bit-identical, tensor by tensor."""
    return all(th.equal(x, y) for x, y in zip(a, b, strict=True))


def _reset_with_seeds(env: VecEnv, seeds: list[int]) -> Any:
    """Reset every env of ``env`` (through its wrappers, VecNormalize included), env ``i`` with ``seeds[i]``.

    SB3's ``VecEnv.seed(s)`` gives env ``i`` the seed ``s + i``; pairs need equal seeds, so the seeds the next
    ``reset()`` passes on are set directly.
    """
    base = _base_vec_env(env)
    if not hasattr(base, "_seeds"):
        raise ValueError(
            f"CORE's paired gate resets the training envs with chosen seeds; {type(base).__name__} has no per-env "
            "seeds (SB3's DummyVecEnv and SubprocVecEnv do). Use gate_mode='separate' for this env"
        )
    base._seeds = [int(s) for s in seeds]
    return env.reset()


def _gate_hooks(callback: BaseCallback | None) -> Iterator[Any]:
    """Callbacks in the tree that implement ``on_gate_decision``."""
    if callback is None:
        return
    if hasattr(callback, "on_gate_decision"):
        yield callback
    if isinstance(callback, CallbackList):
        for child in callback.callbacks:
            yield from _gate_hooks(child)
