"""Matched pairs drawn from the training rollouts (the gate's evidence, Eqs. 6-9, at no extra env steps).

The training envs are split into pairs. Both envs of a pair are reset together with one seed (so they meet the
same initial state and the same shift condition xi) and draw the same action noise at every step (common random
numbers); one acts with the incumbent theta_k, the other with the candidate theta*. Their first episodes after
that reset are the pair: both are training data, and the difference of their returns is one paired delta of
Eq. 6. With a single env the pair is sequential: an incumbent episode, then a candidate episode reset with the
same seed.

The gate takes only the pairs a decision needs: once the candidate has ``quota`` complete pairs, no new pair
starts until the next candidate. Every step that no scored episode owns (an env whose pair episode has ended or
reached the scoring horizon, the odd env out, every env once the quota is met) acts with the working actor, the
policy the update is moving: those steps are on-policy training data, with their own action noise. With a scoring
horizon, an env whose scored episode reached it runs that episode on to its natural end, and the next matched
reset waits for those ends: a window cuts short no episode it began, and the scored policies act for the horizon
only. With ``cut_at_horizon`` the window ends at the horizon instead: every env restarts at once (the next
window's matched reset, or, the quota met, seeds of their own), so the two members of a pair share their initial
state and shift condition for ``horizon`` steps, not for a whole episode of training data.

:class:`ReplayedPairs` takes the incumbent's side from its record instead: the candidate replays the seeds and the
noise of theta_k's own earlier scored episodes, so no env acts with theta_k (``gate_pairing="replay"``).

:class:`MatchedPairs` is the bookkeeping only (numpy, no env, no torch): which env acts with which policy, which
steps of a rollout belong to a scored episode, the returns and uncertainties of the scored episodes, and when a
pair is complete. The algorithm steps the env and asks it what to do.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

INCUMBENT = 0
CANDIDATE = 1
#: An env that no scored episode holds now: it acts with the working actor (the policy being updated)
WORKING = 2


@dataclass(frozen=True)
class PairSet:
    """Completed pairs of one candidate: entry i of every array is pair i."""

    candidate_returns: np.ndarray
    incumbent_returns: np.ndarray
    candidate_uncertainty: np.ndarray  # mean clamped ensemble variance over the scored steps (U^ms per episode)
    incumbent_uncertainty: np.ndarray
    candidate_lengths: np.ndarray
    incumbent_lengths: np.ndarray
    seeds: list[int]
    unmatched: int  # pairs whose first observations differed (an env that ignores its reset seed)

    @property
    def n_pairs(self) -> int:
        return len(self.seeds)


@dataclass(eq=False)
class _Episode:
    """A scored episode in progress or done."""

    env: int
    role: int
    seed: int
    ret: float = 0.0
    steps: int = 0
    u_sum: float = 0.0
    done: bool = False
    first_obs: Any = None
    # ReplayedPairs: the incumbent's side of the pair a candidate episode belongs to (a live episode or a recorded
    # one), and what the episode is: one side of a live pair ("live"), a replay of a recorded episode ("replay"),
    # or the candidate's own seed, in no pair ("fresh")
    partner: _Episode | None = None
    kind: str = "live"
    # ReplayedPairs: the candidates that have replayed this episode of the record, monitored or rolled back since
    replays: int = 0


@dataclass
class MatchedPairs:
    """Pairs of scored episodes, incumbent against candidate, in the training envs.

    :param n_envs: number of training envs; with 2 or more, envs ``2i`` (incumbent) and ``2i + 1`` (candidate)
        form pair slot ``i`` and the envs past the last slot (an odd last env) are never scored (they act with the
        working actor); with one env, pairs are sequential
    :param n_steps: steps per env per rollout (the shape of :meth:`add_uncertainty`'s array)
    :param horizon: score only the first ``horizon`` steps of an episode (None: the whole episode)
    :param seed: seeds the generator of reset seeds
    :param quota: complete pairs a decision needs: once a candidate has them, no new pair starts (None: pairs
        go on until the candidate changes)
    :param max_slots: the most pairs scored at once (None: ``n_envs // 2``); the envs past the slots never run a
        scored episode and always act with the working actor, so it keeps on-policy data while pairs run
    :param cut_at_horizon: with a horizon, end a window as soon as its scored episodes reach it: the next reset
        (matched, or each env its own once the quota is met) is due then and cuts the running episodes
    """

    n_envs: int
    n_steps: int
    horizon: int | None = None
    seed: int = 0
    quota: int | None = None
    max_slots: int | None = None
    cut_at_horizon: bool = False
    rng: np.random.Generator = field(init=False)
    roles: np.ndarray = field(init=False)
    # This candidate's scored episodes, appended in pairs: (2j, 2j + 1) = (incumbent, candidate) of pair j
    _episodes: list[_Episode] = field(init=False, default_factory=list)
    _owner: np.ndarray = field(init=False)  # (n_steps, n_envs) index into _episodes of each scored step, or -1
    _reset_pending: bool = field(init=False, default=True)
    _free_reset_pending: bool = field(init=False, default=False)
    _freed: bool = field(init=False, default=False)  # this candidate's free reset has happened
    _scoring_only: bool = field(init=False, default=False)  # the current window's episodes serve the gate alone
    # (n_envs,) with a horizon, the slot envs whose episode begun at the last matched reset has not ended yet
    _running: np.ndarray = field(init=False)

    def __post_init__(self) -> None:
        if self.n_envs < 1:
            raise ValueError(f"n_envs must be >= 1, got {self.n_envs}")
        if self.horizon is not None and self.horizon < 1:
            raise ValueError(f"horizon must be >= 1 or None, got {self.horizon}")
        if self.quota is not None and self.quota < 1:
            raise ValueError(f"quota must be >= 1 or None, got {self.quota}")
        if self.max_slots is not None and self.max_slots < 1:
            raise ValueError(f"max_slots must be >= 1 or None, got {self.max_slots}")
        if self.cut_at_horizon and (self.horizon is None or self.sequential):
            raise ValueError("cut_at_horizon needs a horizon and two or more envs (pairs of envs, not sequential)")
        self.rng = np.random.default_rng(np.random.SeedSequence([int(self.seed), 11]))
        self.roles = np.zeros(self.n_envs, dtype=np.int64)
        if not self.sequential:
            self.roles[1 : 2 * self.n_slots : 2] = CANDIDATE
        self._owner = np.full((self.n_steps, self.n_envs), -1, dtype=np.int64)
        self._running = np.zeros(self.n_envs, dtype=bool)

    @property
    def sequential(self) -> bool:
        return self.n_envs == 1

    @property
    def n_slots(self) -> int:
        """Pairs scored per matched reset (one at a time when sequential)."""
        if self.sequential:
            return 1
        slots = self.n_envs // 2
        return slots if self.max_slots is None else min(slots, self.max_slots)

    @property
    def reset_pending(self) -> bool:
        """Whether the next rollout must start with a matched reset of all envs."""
        return self._reset_pending

    def reset_due(self, scoring_only: bool = False) -> bool:
        """Whether the pending matched reset can happen now: not while an episode that the last one began still
        runs (past the scoring horizon, acted by the working actor), which the reset would cut. A window for the
        gate alone (``scoring_only``: nothing of it trains) does not wait.
        """
        if not self._reset_pending:
            return False
        if scoring_only or self.cut_at_horizon:  # a model saved before the field reads the class default, False
            return True
        running = getattr(self, "_running", None)  # None in models saved before windows waited
        return running is None or not bool(running.any())

    @property
    def started(self) -> bool:
        """Whether a scored episode of the current candidate has begun (its window is under way)."""
        return bool(self._episodes)

    @property
    def free_reset_pending(self) -> bool:
        """Whether the envs should restart now with seeds of their own: the quota was met at a step that ended
        every env's episode, and the members of a pair, reset with one seed, would otherwise draw the same
        initial states again at their next resets."""
        return self._free_reset_pending

    def _complete(self) -> list[int]:
        return [
            j for j in range(len(self._episodes) // 2) if self._episodes[2 * j].done and self._episodes[2 * j + 1].done
        ]

    @property
    def n_complete(self) -> int:
        """Complete pairs of the current candidate."""
        return len(self._complete())

    @property
    def quota_met(self) -> bool:
        """Whether the candidate has the pairs its decision needs (then no new pair starts)."""
        return self.quota is not None and self.n_complete >= self.quota

    def acting_roles(self) -> np.ndarray:
        """Who acts in each env now: the side of the scored episode it runs (``INCUMBENT`` or ``CANDIDATE``), or
        ``WORKING`` where no scored episode runs."""
        acting = np.full(self.n_envs, WORKING, dtype=np.int64)
        for k in self._active():
            episode = self._episodes[k]
            acting[episode.env] = episode.role
        return acting

    def _draw(self) -> int:
        return int(self.rng.integers(0, 2**31 - 1))

    @staticmethod
    def noise_seed(seed: int, stream: int = 0) -> int:
        """The action-noise seed of the episodes reset with ``seed``: both sides of a pair draw the same noise
        (common random numbers) unless they ask for different ``stream``s."""
        entropy = [seed, 13] if stream == 0 else [seed, 13, stream]
        return int(np.random.SeedSequence(entropy).generate_state(1)[0])

    def restart(self) -> None:
        """A new candidate: drop every pair so far (they judged another policy); reset the envs next rollout."""
        self._episodes = []
        self._owner.fill(-1)  # no step belongs to a dropped episode
        self._reset_pending = True
        self._free_reset_pending = False
        self._freed = False
        if self.sequential:
            self.roles[0] = INCUMBENT

    def begin_rollout(self) -> None:
        self._owner.fill(-1)

    def settle(self, incumbent: str) -> None:
        """After a decision, which policy theta_k is now: ``"candidate"`` (promoted), ``"kept"`` (monitor or
        rollback) or ``"new"`` (a blend, a policy that has not acted). Live pairs keep no record: nothing to do."""

    def pairs_per_window(self, scoring_only: bool = False) -> int:
        """Pairs one matched reset scores when every slot completes (a sequential unit: one pair)."""
        return self.n_slots

    def _keep(self, pairs: list[int]) -> None:
        """Keep only the given pairs (re-indexing the steps they own in this rollout)."""
        new_index = np.full(len(self._episodes) + 1, -1, dtype=np.int64)  # the extra entry maps -1 to -1
        kept: list[_Episode] = []
        for j in pairs:
            for k in (2 * j, 2 * j + 1):
                new_index[k] = len(kept)
                kept.append(self._episodes[k])
        self._owner = new_index[self._owner]
        self._episodes = kept

    def matched_reset(self, scoring_only: bool = False) -> list[int]:
        """Reset seeds for all envs at once; pair members get the same one, unpaired envs one of their own.

        Scoring starts with the episodes this reset begins; complete pairs of the same candidate are kept,
        unfinished ones are dropped (their episodes are cut by the reset).

        :param scoring_only: the episodes serve the gate alone (the final decision); see :class:`ReplayedPairs`
        """
        self._reset_pending = False
        self._keep(self._complete())
        self._scoring_only = scoring_only
        seeds = []
        if self.sequential:
            first, _ = self._new_unit(0, 0)
            self.roles[0] = first.role
            return [first.seed]
        for slot in range(self.n_slots):
            first, second = self._new_unit(2 * slot, 2 * slot + 1)
            seeds += [first.seed, second.seed]
        seeds += [self._draw() for _ in range(self.n_envs - 2 * self.n_slots)]
        self._running = np.zeros(self.n_envs, dtype=bool)
        if self.horizon is not None:
            # Without a horizon a window ends with its scored episodes' own ends: it has nothing to wait for
            self._running[: 2 * self.n_slots] = True
        return seeds

    def _new_unit(self, first_env: int, second_env: int) -> tuple[_Episode, _Episode]:
        """Append the two scored episodes of a new unit (here a pair: the incumbent's and the candidate's, one
        seed); with one env, the second starts when the first ends."""
        seed = self._draw()
        unit = (_Episode(first_env, INCUMBENT, seed), _Episode(second_env, CANDIDATE, seed))
        self._episodes += unit
        return unit

    def free_reset(self) -> list[int]:
        """Reset seeds for all envs at once, every env its own (no pair is scored until the next candidate)."""
        self._free_reset_pending = False
        return [self._draw() for _ in range(self.n_envs)]

    def _active(self) -> list[int]:
        """Indices of the scored episodes that are running now (one per env at most)."""
        if self.sequential:
            if not self._episodes:
                return []
            inc, cand = len(self._episodes) - 2, len(self._episodes) - 1
            return [inc] if not self._episodes[inc].done else ([cand] if not self._episodes[cand].done else [])
        return [k for k, e in enumerate(self._episodes) if not e.done]

    def record_first_observations(self, observations: Any) -> None:
        """The first observation of every scored episode that just began (to check that pairs really match)."""
        for k in self._active():
            episode = self._episodes[k]
            if episode.first_obs is None and episode.steps == 0:
                episode.first_obs = _row(observations, episode.env)

    def step(self, pos: int, raw_rewards: np.ndarray, dones: np.ndarray) -> int | None:
        """Account the env step at rollout position ``pos`` of every scored episode.

        :param raw_rewards: (n_envs,) rewards as the env gave them (before any normalisation)
        :param dones: (n_envs,) episode ends
        :return: sequential pairs only: the seed to reset the env with now (an episode of a pair begins), else None
        """
        for k in self._active():
            episode = self._episodes[k]
            i = episode.env
            if self.horizon is None or episode.steps < self.horizon:
                episode.ret += float(raw_rewards[i])
                episode.steps += 1
                self._owner[pos, i] = k
            if dones[i] or (not self.sequential and self.horizon is not None and episode.steps >= self.horizon):
                episode.done = True
        if not self.sequential:
            running = getattr(self, "_running", None)
            if running is not None:
                running &= ~np.asarray(dones, dtype=bool)
            if self._episodes and all(e.done for e in self._episodes):
                if self.quota_met and not self._freed:
                    # Restart apart only where that cuts no episode (every env just ended one, as fixed-length
                    # episodes do) or where windows end at the horizon; otherwise the envs run on, and twins'
                    # next starts may repeat each other
                    self._free_reset_pending = bool(np.all(dones)) or self.cut_at_horizon
                    self._freed = True
                elif not self.quota_met:
                    # Every slot has its pair: a new matched reset follows (same candidate)
                    self._reset_pending = True
            return None
        if not dones[0] or not self._episodes:
            return None
        if not self._episodes[-1].done:
            # The unit's first episode ended (a pair: the incumbent's): its second starts (the candidate's twin),
            # whatever the quota (a pair's quota is met only once its second episode ends)
            self.roles[0] = self._episodes[-1].role
            return self._episodes[-1].seed
        if self.quota_met:
            return None
        # A unit is complete: the next one starts
        first, _ = self._new_unit(0, 0)
        self.roles[0] = first.role
        return first.seed

    def add_uncertainty(self, uncertainty: np.ndarray) -> None:
        """Add the rollout's per-step uncertainty, (n_steps, n_envs), to the scored episodes its steps belong to."""
        owners = self._owner.reshape(-1)
        scored = owners >= 0
        sums = np.bincount(owners[scored], weights=uncertainty.reshape(-1)[scored], minlength=len(self._episodes))
        for episode, u_sum in zip(self._episodes, sums, strict=False):
            episode.u_sum += float(u_sum)

    def take(self) -> PairSet:
        """The complete pairs of the current candidate (for a decision); they are removed, the others kept."""
        complete = self._complete()
        incumbent = [self._episodes[2 * j] for j in complete]
        candidate = [self._episodes[2 * j + 1] for j in complete]
        self._keep([j for j in range(len(self._episodes) // 2) if j not in complete])
        return _pair_set(incumbent, candidate)


def _pair_set(incumbent: list[_Episode], candidate: list[_Episode]) -> PairSet:
    """The arrays of the pairs (incumbent[i], candidate[i])."""

    def returns(side: list[_Episode]) -> np.ndarray:
        return np.array([e.ret for e in side], dtype=np.float64)

    def mean_u(side: list[_Episode]) -> np.ndarray:
        return np.array([e.u_sum / max(1, e.steps) for e in side], dtype=np.float64)

    return PairSet(
        candidate_returns=returns(candidate),
        incumbent_returns=returns(incumbent),
        candidate_uncertainty=mean_u(candidate),
        incumbent_uncertainty=mean_u(incumbent),
        candidate_lengths=np.array([e.steps for e in candidate], dtype=np.int64),
        incumbent_lengths=np.array([e.steps for e in incumbent], dtype=np.int64),
        seeds=[e.seed for e in incumbent],
        unmatched=sum(not _same(a.first_obs, b.first_obs) for a, b in zip(incumbent, candidate, strict=True)),
    )


def _row(observations: Any, index: int) -> Any:
    if isinstance(observations, dict):
        return {k: np.array(v[index], copy=True) for k, v in observations.items()}
    return np.array(observations[index], copy=True)


def _same(a: Any, b: Any) -> bool:
    if a is None or b is None:
        return True
    if isinstance(a, dict):
        return all(np.array_equal(a[k], b[k]) for k in a)
    return bool(np.array_equal(a, b))


@dataclass
class ReplayedPairs(MatchedPairs):
    """Matched pairs whose incumbent side is replayed from its record: no env acts with theta_k.

    theta_k's scored episodes are kept (their seeds, returns, uncertainty and first observations). Each pair slot
    runs a unit of two of the candidate's episodes: on one env it replays a recorded episode of theta_k (the same
    reset seed and the same action-noise stream, so the two meet the same initial state, shift condition and
    noise), and on the other it begins a seed of its own. The replay and its recorded episode are a pair of Eq. 6.
    When the candidate is promoted, its complete fresh episodes become the record: not its replays, which won the
    decision and so carry its luck with them. On a monitor or a rollback theta_k's record stays, and the next
    candidate replays the same entries.

    Every scored episode is then the candidate's, so within a rollout no episode start repeats another and no step
    is acted by theta_k; when the candidate is the working actor (an update's first rollout), every step of the
    rollout is on-policy. The two sides of a pair run in different rollouts, under VecNormalize statistics that
    may have moved in between (the raw returns are compared).

    With ``max_replays``, an entry is dropped from the record once that many candidates have replayed it and been
    monitored or rolled back: in a rollback streak every candidate would otherwise replay the same few episodes,
    the same starts with the same noise, so the decisions of the streak share one draw of theta_k's luck and the
    learner's batches repeat those episodes decision after decision.

    A unit is a live pair (theta_k acts, as in :class:`MatchedPairs`) where the record holds no entry this
    candidate has not replayed: the first candidate, after a blend (``settle("new")``), or once ``max_replays``
    has used the record up. Its episodes seed the
    record (the new incumbent's after a promotion, theta_k's otherwise), so the next decision replays episodes
    that a decision selected on; the fresh episodes replace them after the next promotion. Each entry is replayed
    at most once per candidate (two replays of one seed by one policy with one noise stream would be the same
    episode twice). A window that serves the gate alone (``scoring_only``) replays on both envs of a unit.

    :param max_replays: how many monitored or rolled-back candidates may replay one entry of the record (None: every
        candidate until the next promotion); the other parameters are :class:`MatchedPairs`'
    """

    max_replays: int | None = None
    _record: list[_Episode] = field(init=False, default_factory=list)
    _replays: int = field(init=False, default=0)  # record entries the current candidate has taken

    def __post_init__(self) -> None:
        if self.max_replays is not None and self.max_replays < 1:
            raise ValueError(f"max_replays must be >= 1 or None, got {self.max_replays}")
        super().__post_init__()

    def _next_recorded(self) -> _Episode | None:
        if self._replays >= len(self._record):
            return None
        entry = self._record[self._replays]
        self._replays += 1
        return entry

    def _new_unit(self, first_env: int, second_env: int) -> tuple[_Episode, _Episode]:
        recorded = self._next_recorded()
        if recorded is None:
            incumbent, candidate = super()._new_unit(first_env, second_env)
            candidate.partner = incumbent  # a live pair
            return incumbent, candidate
        replay = _Episode(first_env, CANDIDATE, recorded.seed, partner=recorded, kind="replay")
        second_recorded = self._next_recorded() if self._scoring_only else None
        if second_recorded is not None:
            second = _Episode(second_env, CANDIDATE, second_recorded.seed, partner=second_recorded, kind="replay")
        else:
            second = _Episode(second_env, CANDIDATE, self._draw(), kind="fresh")
        self._episodes += (replay, second)
        return replay, second

    def _pairs(self) -> list[tuple[_Episode, _Episode]]:
        """(incumbent side, candidate side) of every complete pair not yet taken: a replay and its recorded
        episode, or a live pair."""
        return [(e.partner, e) for e in self._episodes if e.partner is not None and e.done and e.partner.done]

    @property
    def n_complete(self) -> int:
        return len(self._pairs())

    def take(self) -> PairSet:
        """The complete pairs of the current candidate; they stay (as the candidate's record) until the next
        :meth:`restart`, but no later :meth:`take` returns them again."""
        pairs = self._pairs()
        for _, candidate in pairs:
            candidate.partner = None
        return _pair_set([i for i, _ in pairs], [c for _, c in pairs])

    def settle(self, incumbent: str) -> None:
        if incumbent == "candidate":
            # Only the fresh episodes: the replays are the ones the promotion selected on (it promoted because
            # they beat theta_k's), so their returns are biased upwards, and a successor replaying them would be
            # judged against a lucky draw (winner's curse). The live ones only where no fresh one ran (the first
            # candidate); never the replays (a final decision's window has no fresh episode: live pairs follow)
            mine = [e for e in self._episodes if e.role == CANDIDATE and e.done]
            self._record = [e for e in mine if e.kind == "fresh"] or [e for e in mine if e.kind == "live"]
        elif incumbent == "kept":
            if self.max_replays is not None:
                # The entries this candidate took have served one more decision; the spent ones leave
                for entry in self._record[: self._replays]:
                    entry.replays += 1
                self._record = [e for e in self._record if e.replays < self.max_replays]
            # theta_k's own live episodes (units where the record had run out) join its record
            self._record += [e for e in self._episodes if e.role == INCUMBENT and e.done]
        elif incumbent == "new":
            self._record = []
        else:
            raise ValueError(f"incumbent must be 'candidate', 'kept' or 'new', got {incumbent!r}")
        for entry in self._record:
            entry.env, entry.partner = -1, None  # a record entry runs in no env

    def restart(self) -> None:
        """A new candidate: as :meth:`MatchedPairs.restart`; it replays the record from its first entry."""
        self._replays = 0
        super().restart()

    def pairs_per_window(self, scoring_only: bool = False) -> int:
        if not scoring_only:
            return self.n_slots
        # A window for the gate alone: a second pair in each replay unit while the record lasts
        replay_units = min(len(self._record), self.n_slots)
        return self.n_slots + min(len(self._record) - replay_units, replay_units)
