"""Matched pairs from the training rollouts: the bookkeeping (hand-computed), and CORE's paired gate end to end."""

from __future__ import annotations

import collections

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from gymnasium import spaces
from recorders import Recorder
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

import sb3_core.envs  # noqa: F401  (registers the lanes)
from sb3_core import CORE
from sb3_core.common.gate import GateDecision, get_gate_profile, has_evidence, no_evidence_decision
from sb3_core.common.pairing import CANDIDATE, INCUMBENT, WORKING, MatchedPairs, ReplayedPairs
from sb3_core.core.core import _same_tensors

LANE = "sb3_core/CartPoleNoVel-Shift-v0"
SMALL = dict(n_steps=32, batch_size=64, n_epochs=2, seed=0, policy_kwargs=dict(rnn_hidden_size=16))


# ---------------------------------------------------------------------------------------------- bookkeeping
def test_pair_slots_share_seeds_and_roles() -> None:
    pairs = MatchedPairs(n_envs=5, n_steps=4, seed=3)
    assert pairs.n_slots == 2 and pairs.reset_pending
    assert pairs.roles.tolist() == [INCUMBENT, CANDIDATE, INCUMBENT, CANDIDATE, INCUMBENT]
    seeds = pairs.matched_reset()
    assert len(seeds) == 5 and seeds[0] == seeds[1] and seeds[2] == seeds[3]
    assert len(set(seeds)) == 3  # the odd env has a seed of its own
    assert not pairs.reset_pending
    assert MatchedPairs.noise_seed(seeds[0]) == MatchedPairs.noise_seed(seeds[1])


def test_max_slots_leaves_the_envs_past_the_slots_to_the_working_actor() -> None:
    pairs = MatchedPairs(n_envs=8, n_steps=4, seed=3, quota=4, max_slots=2)
    assert pairs.n_slots == 2
    seeds = pairs.matched_reset()
    # Two pairs share their seeds; the four other envs draw seeds of their own and run no scored episode
    assert seeds[0] == seeds[1] and seeds[2] == seeds[3] and len(set(seeds)) == 6
    assert pairs.acting_roles().tolist() == [INCUMBENT, CANDIDATE, INCUMBENT, CANDIDATE] + [WORKING] * 4
    # Both windows of two pairs end: the quota of four needs a second matched reset
    pairs.begin_rollout()
    pairs.step(0, np.ones(8), np.array([True] * 4 + [False] * 4))
    assert pairs.n_complete == 2 and pairs.reset_pending
    pairs.matched_reset()
    pairs.step(1, np.ones(8), np.array([True] * 4 + [False] * 4))
    assert pairs.n_complete == 4 and pairs.quota_met
    assert MatchedPairs(n_envs=8, n_steps=4, max_slots=9).n_slots == 4
    with pytest.raises(ValueError, match="max_slots"):
        MatchedPairs(n_envs=8, n_steps=4, max_slots=0)


def test_returns_uncertainty_and_completion_by_hand() -> None:
    pairs = MatchedPairs(n_envs=4, n_steps=3, seed=0)
    seeds = pairs.matched_reset()
    pairs.begin_rollout()
    # env 0 (incumbent, slot 0) ends after 2 steps, env 1 (candidate) after 3; slot 1 runs on
    pairs.step(0, np.array([1.0, 2.0, 5.0, 5.0]), np.array([False, False, False, False]))
    pairs.step(1, np.array([1.0, 2.0, 5.0, 5.0]), np.array([True, False, False, False]))
    assert pairs.n_complete == 0
    # After its episode ended, env 0's steps are not scored any more
    pairs.step(2, np.array([100.0, 2.0, 5.0, 5.0]), np.array([False, True, False, False]))
    assert pairs.n_complete == 1 and not pairs.reset_pending
    u = np.array([[0.1, 0.2, 9.0, 9.0], [0.3, 0.2, 9.0, 9.0], [7.0, 0.5, 9.0, 9.0]])
    pairs.add_uncertainty(u)
    taken = pairs.take()
    assert taken.n_pairs == 1 and taken.seeds == [seeds[0]]
    np.testing.assert_allclose(taken.incumbent_returns, [2.0])
    np.testing.assert_allclose(taken.candidate_returns, [6.0])
    np.testing.assert_allclose(taken.incumbent_uncertainty, [(0.1 + 0.3) / 2])
    np.testing.assert_allclose(taken.candidate_uncertainty, [(0.2 + 0.2 + 0.5) / 3])
    assert taken.incumbent_lengths.tolist() == [2] and taken.candidate_lengths.tolist() == [3]
    # Slot 1 is still open; when it completes every slot is done: the next rollout starts a new matched reset
    pairs.begin_rollout()
    pairs.step(0, np.array([0.0, 0.0, 1.0, 3.0]), np.array([False, False, True, True]))
    assert pairs.n_complete == 1 and pairs.reset_pending
    taken = pairs.take()
    np.testing.assert_allclose(taken.incumbent_returns, [5.0 * 3 + 1.0])
    np.testing.assert_allclose(taken.candidate_returns, [5.0 * 3 + 3.0])
    np.testing.assert_allclose(taken.incumbent_uncertainty, [27.0 / 4])  # three steps of 9 in the first rollout


def test_horizon_caps_the_scored_steps() -> None:
    pairs = MatchedPairs(n_envs=2, n_steps=5, horizon=2, seed=0)
    pairs.matched_reset()
    pairs.begin_rollout()
    for t in range(3):
        pairs.step(t, np.array([1.0, 3.0]), np.array([False, False]))
    taken = pairs.take()
    np.testing.assert_allclose(taken.incumbent_returns, [2.0])
    np.testing.assert_allclose(taken.candidate_returns, [6.0])


def test_a_window_with_a_horizon_waits_for_its_episodes_to_end() -> None:
    pairs = MatchedPairs(n_envs=2, n_steps=8, horizon=2, seed=0, quota=2)
    pairs.matched_reset()
    pairs.begin_rollout()
    for t in range(2):
        pairs.step(t, np.ones(2), np.zeros(2, dtype=bool))
    # The pair is complete at the horizon; its episodes run on with the working actor, and the second window
    # (the quota is two pairs) waits for them to end rather than cut them
    assert pairs.n_complete == 1 and pairs.reset_pending and not pairs.reset_due()
    assert pairs.acting_roles().tolist() == [WORKING, WORKING]
    assert pairs.reset_due(scoring_only=True)  # a window for the gate alone cuts: nothing of it trains
    pairs.step(2, np.ones(2), np.array([True, False]))
    assert not pairs.reset_due()
    # Env 0's next episode (begun by its own reset) does not hold the window up
    pairs.step(3, np.ones(2), np.array([False, True]))
    assert pairs.reset_due()
    pairs.matched_reset()
    assert not pairs.reset_pending and pairs.acting_roles().tolist() == [INCUMBENT, CANDIDATE]


def test_a_window_cut_at_the_horizon_ends_there_and_the_envs_then_restart_apart() -> None:
    pairs = MatchedPairs(n_envs=2, n_steps=8, horizon=2, seed=0, quota=2, cut_at_horizon=True)
    first_seeds = pairs.matched_reset()
    pairs.begin_rollout()
    for t in range(2):
        pairs.step(t, np.ones(2), np.zeros(2, dtype=bool))
    # The pair is complete at the horizon and the second window is due at once: its reset cuts the episodes
    assert pairs.n_complete == 1 and pairs.reset_due() and not pairs.free_reset_pending
    second_seeds = pairs.matched_reset()
    assert first_seeds[0] == first_seeds[1] and second_seeds[0] == second_seeds[1] != first_seeds[0]
    for t in range(2, 4):
        pairs.step(t, np.full(2, 2.0), np.zeros(2, dtype=bool))
    # The quota met mid-episode: every env restarts with a seed of its own now (no episode has ended)
    assert pairs.quota_met and pairs.free_reset_pending and not pairs.reset_pending
    apart = pairs.free_reset()
    assert len(set(apart)) == 2 and pairs.acting_roles().tolist() == [WORKING, WORKING]
    np.testing.assert_allclose(pairs.take().candidate_returns, [2.0, 4.0])


def test_cut_at_horizon_needs_a_horizon_and_pairs_of_envs() -> None:
    with pytest.raises(ValueError, match="cut_at_horizon needs a horizon"):
        MatchedPairs(n_envs=2, n_steps=8, cut_at_horizon=True)
    with pytest.raises(ValueError, match="cut_at_horizon needs a horizon"):
        MatchedPairs(n_envs=1, n_steps=8, horizon=2, cut_at_horizon=True)
    with pytest.raises(ValueError, match="gate_cut_at_horizon=True cuts the paired windows"):
        CORE("MlpLstmPolicy", LANE, gate_cut_at_horizon=True)
    with pytest.raises(ValueError, match="gate_cut_at_horizon=True cuts the paired windows"):
        CORE("MlpLstmPolicy", LANE, gate_mode="separate", gate_horizon=8, gate_cut_at_horizon=True)


def test_without_a_horizon_a_window_ends_with_its_episodes() -> None:
    pairs = MatchedPairs(n_envs=4, n_steps=8, seed=0, quota=4)
    pairs.matched_reset()
    pairs.begin_rollout()
    pairs.step(0, np.ones(4), np.array([True, True, False, False]))
    assert not pairs.reset_pending and not pairs.reset_due()
    pairs.step(1, np.ones(4), np.array([False, False, True, True]))
    assert pairs.reset_pending and pairs.reset_due()


def test_unscored_envs_act_with_the_working_actor_and_the_quota_stops_pairing() -> None:
    pairs = MatchedPairs(n_envs=5, n_steps=4, seed=0, quota=2)
    assert pairs.acting_roles().tolist() == [WORKING] * 5  # before the first matched reset
    pairs.matched_reset()
    pairs.begin_rollout()
    assert pairs.acting_roles().tolist() == [INCUMBENT, CANDIDATE, INCUMBENT, CANDIDATE, WORKING]
    # Slot 0's incumbent episode ends: that env acts with the working actor until the next window
    pairs.step(0, np.ones(5), np.array([True, False, False, False, False]))
    assert pairs.acting_roles().tolist() == [WORKING, CANDIDATE, INCUMBENT, CANDIDATE, WORKING]
    # Every slot done and the quota (2 pairs) met: no new window, everyone acts with the working actor
    pairs.step(1, np.ones(5), np.array([False, True, True, True, False]))
    assert pairs.quota_met and not pairs.reset_pending
    assert pairs.acting_roles().tolist() == [WORKING] * 5
    # Envs 0 and 4 are inside episodes: no restart apart (it would cut them)
    assert not pairs.free_reset_pending
    # A new candidate: pairing starts again
    pairs.restart()
    assert pairs.reset_pending and not pairs.quota_met and not pairs.free_reset_pending


def test_envs_restart_apart_once_when_the_quota_is_met_at_a_common_episode_end() -> None:
    pairs = MatchedPairs(n_envs=4, n_steps=4, seed=0, quota=2)
    pairs.matched_reset()
    pairs.begin_rollout()
    pairs.step(0, np.ones(4), np.zeros(4, dtype=bool))
    pairs.step(1, np.ones(4), np.ones(4, dtype=bool))  # fixed-length episodes: all end together
    assert pairs.free_reset_pending
    seeds = pairs.free_reset()
    assert len(set(seeds)) == 4 and not pairs.free_reset_pending
    pairs.step(2, np.ones(4), np.ones(4, dtype=bool))
    assert not pairs.free_reset_pending  # once per candidate


def test_sequential_pairs_stop_at_the_quota() -> None:
    pairs = MatchedPairs(n_envs=1, n_steps=8, seed=0, quota=1)
    (seed,) = pairs.matched_reset()
    pairs.begin_rollout()
    assert pairs.step(0, np.array([1.0]), np.array([True])) == seed
    assert pairs.step(1, np.array([1.0]), np.array([True])) is None  # the pair is complete: no next pair
    assert pairs.quota_met and pairs.acting_roles().tolist() == [WORKING]


def test_sequential_pairs_with_one_env() -> None:
    pairs = MatchedPairs(n_envs=1, n_steps=8, seed=0)
    (seed,) = pairs.matched_reset()
    assert pairs.roles.tolist() == [INCUMBENT]
    pairs.begin_rollout()
    assert pairs.step(0, np.array([1.0]), np.array([False])) is None
    # The incumbent's episode ends: the candidate's starts with the same seed
    assert pairs.step(1, np.array([1.0]), np.array([True])) == seed
    assert pairs.roles.tolist() == [CANDIDATE]
    pairs.step(2, np.array([4.0]), np.array([False]))
    next_seed = pairs.step(3, np.array([4.0]), np.array([True]))
    assert next_seed is not None and next_seed != seed and pairs.roles.tolist() == [INCUMBENT]
    taken = pairs.take()
    assert taken.seeds == [seed]
    np.testing.assert_allclose(taken.incumbent_returns, [2.0])
    np.testing.assert_allclose(taken.candidate_returns, [8.0])


def test_a_new_candidate_drops_its_predecessors_pairs() -> None:
    pairs = MatchedPairs(n_envs=2, n_steps=2, seed=0)
    pairs.matched_reset()
    pairs.begin_rollout()
    pairs.step(0, np.array([1.0, 1.0]), np.array([True, True]))
    assert pairs.n_complete == 1
    pairs.restart()
    assert pairs.n_complete == 0 and pairs.reset_pending


def test_unmatched_first_observations_are_counted() -> None:
    pairs = MatchedPairs(n_envs=2, n_steps=2, seed=0)
    pairs.matched_reset()
    pairs.record_first_observations(np.array([[0.0, 1.0], [0.0, 2.0]]))
    pairs.begin_rollout()
    pairs.step(0, np.array([1.0, 1.0]), np.array([True, True]))
    assert pairs.take().unmatched == 1


def _finish_window(pairs: MatchedPairs, rewards: list[float], pos: int = 0) -> None:
    """Every env ends its episode at step ``pos`` with the given reward."""
    pairs.step(pos, np.array(rewards), np.ones(len(rewards), dtype=bool))


def test_replayed_pairs_replay_the_incumbents_record_by_hand() -> None:
    pairs = ReplayedPairs(n_envs=4, n_steps=2, seed=0, quota=2)
    # The first candidate: no record yet, so live pairs as in MatchedPairs
    live = pairs.matched_reset()
    assert live[0] == live[1] and live[2] == live[3]
    assert pairs.acting_roles().tolist() == [INCUMBENT, CANDIDATE, INCUMBENT, CANDIDATE]
    pairs.begin_rollout()
    _finish_window(pairs, [1.0, 2.0, 3.0, 5.0])
    assert pairs.quota_met
    first = pairs.take()
    np.testing.assert_allclose(first.incumbent_returns, [1.0, 3.0])
    np.testing.assert_allclose(first.candidate_returns, [2.0, 5.0])
    assert pairs.n_complete == 0  # taken pairs are not returned twice
    pairs.settle("candidate")  # promoted: the candidate's two episodes (seeds live[1], live[3]) are the record
    pairs.restart()

    # The next candidate replays them on envs 0 and 2, and begins fresh seeds on envs 1 and 3; no env acts
    # with theta_k
    seeds = pairs.matched_reset()
    assert [seeds[0], seeds[2]] == [live[1], live[3]]
    assert len({seeds[1], seeds[3], live[0], live[2]}) == 4
    assert pairs.acting_roles().tolist() == [CANDIDATE] * 4
    pairs.begin_rollout()
    _finish_window(pairs, [4.0, 7.0, 1.0, 8.0])
    # A replay is complete when it ends: two pairs against the recorded returns 2 and 5
    taken = pairs.take()
    assert taken.seeds == [live[1], live[3]]
    np.testing.assert_allclose(taken.incumbent_returns, [2.0, 5.0])
    np.testing.assert_allclose(taken.candidate_returns, [4.0, 1.0])

    # A rollback keeps theta_k's record: the next candidate replays the same entries
    pairs.settle("kept")
    pairs.restart()
    again = pairs.matched_reset()
    assert [again[0], again[2]] == [live[1], live[3]]

    # Promoted: only the fresh episodes are the record (the replays won the decision: their returns are biased)
    pairs.begin_rollout()
    _finish_window(pairs, [6.0, 9.0, 6.0, 10.0])
    pairs.take()
    pairs.settle("candidate")
    assert [e.seed for e in pairs._record] == [again[1], again[3]]
    pairs.restart()
    fresh_first = pairs.matched_reset()
    assert [fresh_first[0], fresh_first[2]] == [again[1], again[3]]
    pairs.begin_rollout()
    _finish_window(pairs, [0.0] * 4)
    np.testing.assert_allclose(pairs.take().incumbent_returns, [9.0, 10.0])


def test_replayed_pairs_rotate_through_the_record_and_go_live_when_it_runs_out() -> None:
    pairs = ReplayedPairs(n_envs=4, n_steps=2, seed=1, quota=2)
    pairs.matched_reset()
    pairs.begin_rollout()
    _finish_window(pairs, [1.0] * 4)
    pairs.take()
    pairs.settle("candidate")  # a record of 2 entries
    pairs.restart()
    # One slot: the record's first entry; a blend then leaves theta_k without a record
    pairs.matched_reset()
    pairs.begin_rollout()
    _finish_window(pairs, [1.0] * 4)
    pairs.take()
    pairs.settle("new")
    pairs.restart()
    pairs.matched_reset()
    assert pairs.acting_roles().tolist() == [INCUMBENT, CANDIDATE, INCUMBENT, CANDIDATE]
    with pytest.raises(ValueError, match="incumbent"):
        pairs.settle("promote")


def test_a_replay_limit_spends_the_record_and_refreshes_it_with_live_pairs() -> None:
    pairs = ReplayedPairs(n_envs=4, n_steps=2, seed=0, quota=2, max_replays=2)
    live = pairs.matched_reset()
    pairs.begin_rollout()
    _finish_window(pairs, [1.0, 2.0, 3.0, 5.0])
    pairs.take()
    pairs.settle("candidate")  # the record: the candidate's episodes of seeds live[1], live[3]
    record = [live[1], live[3]]
    # Two candidates in a row replay the record and are rolled back
    for _ in range(2):
        pairs.restart()
        seeds = pairs.matched_reset()
        assert [seeds[0], seeds[2]] == record
        assert pairs.acting_roles().tolist() == [CANDIDATE] * 4
        pairs.begin_rollout()
        _finish_window(pairs, [0.0] * 4)
        np.testing.assert_allclose(pairs.take().incumbent_returns, [2.0, 5.0])
        pairs.settle("kept")
    # Spent: the third candidate meets theta_k live, on new seeds
    assert pairs._record == []
    pairs.restart()
    third = pairs.matched_reset()
    assert pairs.acting_roles().tolist() == [INCUMBENT, CANDIDATE, INCUMBENT, CANDIDATE]
    assert third[0] == third[1] and not {third[0], third[2]} & set(record)
    pairs.begin_rollout()
    _finish_window(pairs, [7.0, 1.0, 8.0, 1.0])
    pairs.take()
    pairs.settle("kept")  # rolled back: theta_k's live episodes are its new record
    pairs.restart()
    fourth = pairs.matched_reset()
    assert [fourth[0], fourth[2]] == [third[0], third[2]]
    pairs.begin_rollout()
    _finish_window(pairs, [0.0] * 4)
    np.testing.assert_allclose(pairs.take().incumbent_returns, [7.0, 8.0])
    with pytest.raises(ValueError, match="max_replays"):
        ReplayedPairs(n_envs=4, n_steps=2, max_replays=0)


def test_a_window_for_the_gate_alone_replays_on_both_envs() -> None:
    pairs = ReplayedPairs(n_envs=4, n_steps=2, seed=0, quota=4)
    live = pairs.matched_reset()
    pairs.begin_rollout()
    _finish_window(pairs, [1.0, 2.0, 3.0, 4.0])
    live += pairs.matched_reset()  # a second live window (the quota is 4)
    _finish_window(pairs, [1.0, 2.0, 3.0, 4.0], pos=1)
    pairs.take()
    pairs.settle("candidate")
    pairs.restart()
    assert pairs.pairs_per_window(scoring_only=True) == 4 and pairs.pairs_per_window() == 2
    seeds = pairs.matched_reset(scoring_only=True)
    assert set(seeds) <= set(live) and len(set(seeds)) == 4
    pairs.begin_rollout()
    _finish_window(pairs, [0.0] * 4)
    assert pairs.quota_met and pairs.n_complete == 4
    # Promoted on replays alone: none of them may be the record, so the next candidate runs live pairs
    pairs.take()
    pairs.settle("candidate")
    pairs.restart()
    pairs.matched_reset()
    assert pairs.acting_roles().tolist() == [INCUMBENT, CANDIDATE, INCUMBENT, CANDIDATE]


def test_sequential_replays_alternate_with_fresh_episodes() -> None:
    pairs = ReplayedPairs(n_envs=1, n_steps=8, seed=0, quota=2)
    (seed,) = pairs.matched_reset()
    pairs.begin_rollout()
    assert pairs.step(0, np.array([1.0]), np.array([True])) == seed  # a live pair: the candidate's twin
    second = pairs.step(1, np.array([3.0]), np.array([True]))
    assert pairs.step(2, np.array([1.0]), np.array([True])) == second
    assert pairs.step(3, np.array([5.0]), np.array([True])) is None  # two pairs: the quota
    pairs.take()
    pairs.settle("candidate")
    pairs.restart()
    assert pairs.matched_reset() == [seed] and pairs.roles.tolist() == [CANDIDATE]  # the replay
    fresh = pairs.step(4, np.array([2.0]), np.array([True]))
    assert fresh not in (None, seed, second) and pairs.roles.tolist() == [CANDIDATE]
    assert pairs.step(5, np.array([0.0]), np.array([True])) == second  # the next unit replays the next entry
    # The quota is met with this replay; the unit's fresh episode still starts, for the record
    fresh_2 = pairs.step(6, np.array([4.0]), np.array([True]))
    assert pairs.quota_met and fresh_2 not in (None, seed, second, fresh)
    assert pairs.step(7, np.array([0.5]), np.array([True])) is None  # no new unit past the quota
    taken = pairs.take()
    assert taken.seeds == [seed, second]
    np.testing.assert_allclose(taken.incumbent_returns, [3.0, 5.0])
    np.testing.assert_allclose(taken.candidate_returns, [2.0, 4.0])
    pairs.settle("candidate")
    assert [(e.seed, e.ret) for e in pairs._record] == [(fresh, 0.0), (fresh_2, 0.5)]


def test_no_evidence_decision_falls_back_to_the_surrogate() -> None:
    assert no_evidence_decision(0.3) == GateDecision.PROMOTE
    assert no_evidence_decision(0.0) == GateDecision.MONITOR
    assert no_evidence_decision(-1.0) == GateDecision.MONITOR
    assert no_evidence_decision(float("nan")) == GateDecision.MONITOR


def test_has_evidence() -> None:
    assert not has_evidence([0.0, 0.0, 0.0, 0.0])
    assert not has_evidence([3.0])  # one pair: no standard error
    assert has_evidence([0.0, -1.0])
    with pytest.raises(ValueError, match="min_pairs"):
        has_evidence([1.0, 2.0], min_pairs=0)


# ---------------------------------------------------------------------------------------------- CORE end to end
def test_no_pairs_before_the_first_candidate() -> None:
    # Nothing to judge yet: every env acts with the working actor, from the envs' own resets
    model = CORE("MlpLstmPolicy", make_vec_env(LANE, n_envs=4, seed=0), **SMALL)
    model.learn(32)
    obs = model.rollout_buffer.observations
    assert model.matched_resets == 0
    assert not np.array_equal(obs[0, 0], obs[0, 1])


def test_paired_gate_spends_no_env_step_of_its_own() -> None:
    # While it trains (the final decision's own steps are tested below)
    recorder = Recorder()
    model = CORE(
        "MlpLstmPolicy",
        make_vec_env(LANE, n_envs=4, seed=0),
        **SMALL,
        gate_kwargs=dict(n_seeds=2),
        gate_final_decision=False,
    )
    model.learn(2048, callback=recorder)
    assert recorder.records, "no decision in 2048 steps"
    assert model.total_gate_env_steps == 0 and all(r.gate_env_steps == 0 for r in recorder.records)
    assert model.num_timesteps == 2048 and all(r.mode == "paired" for r in recorder.records)
    assert all(r.n_pairs >= 2 for r in recorder.records)


def test_pairs_meet_the_same_episodes_with_the_same_noise() -> None:
    # With a zero learning rate the candidate equals its incumbent: both sides of every pair act identically,
    # step for step (the first rollout has no candidate, so the second is the first paired one)
    env = make_vec_env(LANE, n_envs=4, seed=0)
    model = CORE("MlpLstmPolicy", env, **SMALL, learning_rate=lambda _: 0.0)
    model.learn(256)
    buf = model.rollout_buffer
    obs, actions = buf.observations, buf.actions
    # The pair's first episodes (the scored ones), up to their end
    ends = np.flatnonzero(buf.episode_starts[1:, 0] > 0.5)
    first = int(ends[0]) + 1 if ends.size else len(obs)
    np.testing.assert_array_equal(obs[:first, 0], obs[:first, 1])
    np.testing.assert_array_equal(actions[:first, 0], actions[:first, 1])
    assert not np.array_equal(obs[:, 0], obs[:, 2])


@pytest.mark.parametrize("use_sde", [False, True])
def test_replays_meet_their_recorded_episodes_and_theta_k_never_acts(use_sde) -> None:
    # With a zero learning rate every candidate equals its incumbent: a replay (the same seed, the same noise
    # stream, gSDE matrices redrawn from the episode's start) must give its recorded episode's return exactly,
    # in another rollout than the one that recorded it
    lane = "sb3_core/PendulumNoVel-Shift-v0" if use_sde else LANE
    model = CORE(
        "MlpLstmPolicy",
        make_vec_env(lane, n_envs=4, seed=0),
        **{**SMALL, "n_steps": 64},
        learning_rate=lambda _: 0.0,
        gate_pairing="replay",
        gate_kwargs=dict(n_seeds=2),
        gate_final_decision=False,
        use_sde=use_sde,
        sde_sample_freq=3,
    )
    recorder = Recorder()
    roles: list[np.ndarray] = []
    act = model._act

    def spy(*args, **kwargs):
        if model._pairs is not None and model._candidate is not None:
            roles.append(model._pairs.acting_roles())
        return act(*args, **kwargs)

    model._act = spy
    model.learn(3072 if use_sde else 1024, callback=recorder)
    replayed = recorder.records[1:]  # the first decision's pairs are live
    assert len(replayed) >= 1
    for record in replayed:
        assert record.candidate_mean_return == record.incumbent_mean_return
        assert record.base_score == 0.0 and record.reason == "no_evidence" and record.unmatched_pairs == 0
    # theta_k acted only in the first candidate's live pairs
    first_decision = next(i for i, r in enumerate(roles) if not (r == INCUMBENT).any() and (r != WORKING).any())
    assert not any((r == INCUMBENT).any() for r in roles[first_decision:])


def test_replay_needs_common_noise() -> None:
    with pytest.raises(ValueError, match="gate_common_noise"):
        CORE("MlpLstmPolicy", make_vec_env(LANE, n_envs=2), gate_pairing="replay", gate_common_noise=False)
    with pytest.raises(ValueError, match="gate_pairing"):
        CORE("MlpLstmPolicy", make_vec_env(LANE, n_envs=2), gate_pairing="live")


def test_a_replay_limit_needs_replayed_pairs_and_reaches_them() -> None:
    with pytest.raises(ValueError, match="gate_replay_limit limits the replays"):
        CORE("MlpLstmPolicy", make_vec_env(LANE, n_envs=2), gate_replay_limit=1)
    with pytest.raises(ValueError, match="gate_replay_limit must be an integer >= 1"):
        CORE("MlpLstmPolicy", make_vec_env(LANE, n_envs=2), gate_pairing="replay", gate_replay_limit=0)
    model = CORE("MlpLstmPolicy", make_vec_env(LANE, n_envs=4), gate_pairing="replay", gate_replay_limit=3)
    pairs = model._matched_pairs(4)
    assert isinstance(pairs, ReplayedPairs) and pairs.max_replays == 3


def test_without_common_noise_pairs_share_only_their_reset() -> None:
    # gate_common_noise=False: the same first observation, then each side draws its own action noise
    env = make_vec_env(LANE, n_envs=4, seed=0)
    model = CORE("MlpLstmPolicy", env, **SMALL, learning_rate=lambda _: 0.0, gate_common_noise=False)
    model.learn(256)
    obs = model.rollout_buffer.observations
    actions = model.rollout_buffer.actions
    np.testing.assert_array_equal(obs[0, 0], obs[0, 1])
    assert not np.array_equal(actions[:, 0], actions[:, 1])
    assert MatchedPairs.noise_seed(7, stream=1) != MatchedPairs.noise_seed(7)


def _pendulum_pairs(n_steps: int, rollouts: int, final_steps: int = 0, **kwargs) -> tuple[CORE, Recorder]:
    """CORE's paired gate on four Pendulum-v1 envs, two pairs a decision, trained for ``rollouts`` rollouts and
    a budget of ``final_steps`` beyond them for the final decision."""
    recorder = Recorder()
    env = make_vec_env("Pendulum-v1", n_envs=4, seed=0)
    settings = {**SMALL, "n_steps": n_steps, "chunk_len": 16}
    gate_kwargs = {"n_seeds": 2, **kwargs.pop("gate_kwargs", {})}
    model = CORE("MlpLstmPolicy", env, **settings, gate_kwargs=gate_kwargs, **kwargs)
    model.learn(n_steps * 4 * rollouts + final_steps, callback=recorder)
    return model, recorder


#: Anchored thresholds that settle every decision with evidence: promote at any score, or roll back at any score
ALWAYS_PROMOTE = dict(threshold_rule="anchored", z_yellow=1e6, z_green=-1e6)
ALWAYS_ROLLBACK = dict(threshold_rule="anchored", z_yellow=-1e6, z_green=1e6)


def _spy_final_decision(monkeypatch: pytest.MonkeyPatch) -> dict[str, object]:
    """Record the model's state as the final decision starts."""
    seen: dict[str, object] = {}
    original = CORE._final_decision

    def spy(self: CORE) -> bool:
        assert self._incumbent is not None
        seen["working"] = [p.detach().clone() for p in self.policy.actor_parameters()]
        seen["incumbent"] = [p.clone() for p in self._incumbent.params]
        seen["critic"] = self.critic_state()
        vec_normalize = self.get_vec_normalize_env()
        if vec_normalize is not None:
            seen["obs_mean"] = vec_normalize.obs_rms.mean.copy()
        return original(self)

    monkeypatch.setattr(CORE, "_final_decision", spy)
    return seen


def _same(a: list[th.Tensor], b: list[th.Tensor]) -> bool:
    return len(a) == len(b) and all(th.equal(x, y) for x, y in zip(a, b, strict=True))


def test_final_decision_judges_the_last_update_on_pairs_of_its_own(monkeypatch: pytest.MonkeyPatch) -> None:
    # Two rollouts of 256 steps on four 200-step envs: the candidate of update 1 is judged in rollout 2 (one
    # window of two slots), update 2 is judged after it on pairs of its own: one window, 200 steps x 4 envs, within
    # the budget (the 800 steps beyond the two rollouts are too few for a third)
    seen = _spy_final_decision(monkeypatch)
    model, recorder = _pendulum_pairs(256, 2, final_steps=800, gate_final_budget=1.0, gate_kwargs=ALWAYS_PROMOTE)
    assert [(r.decision, r.final, r.gate_env_steps) for r in recorder.records] == [
        ("promote", False, 0),
        ("promote", True, 800),
    ]
    final = recorder.records[-1]
    assert final.n_pairs == 2 and final.timesteps == 2 * 256 * 4 + 800 == model.num_timesteps
    assert model.total_gate_env_steps == 800 and final.train_env_steps == 2 * 256 * 4
    # Promoted: the model ends on the last update itself, and nothing of the gate's steps trained the critic
    assert _same(list(model.policy.actor_parameters()), seen["working"])  # type: ignore[arg-type]
    critic = model.critic_state()
    assert _same(critic["params"], seen["critic"]["params"])  # type: ignore[index]
    # The next learn() starts on a fresh candidate: its first rollout runs no pairs
    assert model._candidate is None and model._pairs is not None and model._pairs.n_complete == 0


@pytest.mark.parametrize(
    "settings, final_pairs, gate_steps, scored_length",
    [
        # The final decision needs four pairs: two windows of the two slots, 2 x 200 steps x 4 envs, while the
        # decisions of training keep n_seeds = 2
        (dict(gate_final_pairs=4), 4, 1600, 200),
        # A scoring horizon of 50 (windows not cut): in training, the pair's policies act the first 50 steps of
        # each 200-step episode and the working actor the rest; the final decision's windows are the gate's
        # alone and end at the horizon: one window, 50 steps x 4 envs
        (dict(gate_horizon=50), 2, 200, 50),
    ],
)
def test_the_final_decisions_windows(
    monkeypatch: pytest.MonkeyPatch, settings: dict, final_pairs: int, gate_steps: int, scored_length: int
) -> None:
    _spy_final_decision(monkeypatch)
    model, recorder = _pendulum_pairs(
        256, 2, final_steps=gate_steps, gate_final_budget=1.0, gate_kwargs=ALWAYS_PROMOTE, **settings
    )
    assert [(r.decision, r.final, r.n_pairs, r.gate_env_steps) for r in recorder.records] == [
        ("promote", False, 2, 0),
        ("promote", True, final_pairs, gate_steps),
    ]
    assert model.total_gate_env_steps == gate_steps and model.num_timesteps == 2 * 256 * 4 + gate_steps
    assert model.longest_scored_episode == scored_length
    # The next learn()'s decisions need n_seeds pairs again
    assert model._pairs is not None and model._pairs.quota == 2 and model._final_quota() == final_pairs


def test_gate_final_pairs_must_be_two_or_more() -> None:
    with pytest.raises(ValueError, match="gate_final_pairs must be an integer >= 2"):
        CORE("MlpLstmPolicy", LANE, gate_final_pairs=1)


@pytest.mark.parametrize("deterministic", [True, False])
def test_deterministic_final_pairs_score_what_the_matched_evaluation_scores(deterministic: bool) -> None:
    # Promoted, the model ends on the working actor the final pairs judged. With deterministic final pairs, its
    # side of them is its deterministic return from each pair's seed (Pendulum-v1 follows its reset seed), the
    # matched evaluation's; with the training noise it is not
    from sb3_core import matched_evaluate

    model, recorder = _pendulum_pairs(
        256,
        2,
        final_steps=800,
        gate_final_budget=1.0,
        gate_final_deterministic=deterministic,
        gate_kwargs=ALWAYS_PROMOTE,
    )
    final = recorder.records[-1]
    assert final.final and final.decision == "promote" and len(final.seeds) == 2
    (scores,) = matched_evaluate(model, "Pendulum-v1", seeds=final.seeds)
    matches = np.isclose(final.candidate_mean_return, scores.returns.mean(), rtol=1e-4)
    assert matches == deterministic


def test_final_rollback_leaves_the_committed_policy_bit_identical(monkeypatch: pytest.MonkeyPatch) -> None:
    seen = _spy_final_decision(monkeypatch)
    recorder = Recorder()
    env = VecNormalize(make_vec_env("Pendulum-v1", n_envs=4, seed=0))
    settings = {**SMALL, "n_steps": 256, "chunk_len": 16}
    model = CORE(
        "MlpLstmPolicy",
        env,
        **settings,
        gate_final_budget=1.0,
        gate_kwargs=dict(n_seeds=2, **ALWAYS_ROLLBACK),
    )
    model.learn(2 * 256 * 4 + 800, callback=recorder)
    assert [(r.decision, r.final) for r in recorder.records] == [("rollback", False), ("rollback", True)]
    assert _same(list(model.policy.actor_parameters()), seen["incumbent"])  # type: ignore[arg-type]
    # The working actor (rollback_mode "keep") learns on in the next learn(); VecNormalize did not move
    assert model._working is not None and _same(model._working.params, seen["working"])  # type: ignore[arg-type]
    np.testing.assert_array_equal(env.obs_rms.mean, seen["obs_mean"])  # type: ignore[arg-type]
    assert env.training


def test_without_final_decision_the_last_update_stays_unjudged() -> None:
    model, recorder = _pendulum_pairs(256, 2, gate_final_decision=False, gate_kwargs=ALWAYS_PROMOTE)
    assert [r.final for r in recorder.records] == [False]
    assert model.num_timesteps == 2 * 256 * 4 and model.total_gate_env_steps == 0


def test_the_final_decisions_steps_are_reserved_within_the_budget() -> None:
    # Three rollouts' budget, 3,072 steps: after rollout 2 the final decision's 800 expected steps (one window,
    # 200 steps x 4 envs) leave no room for rollout 3, so update 2 is the last; the run ends at 2,048 + 800
    model, recorder = _pendulum_pairs(256, 3, gate_final_budget=1.0, gate_kwargs=ALWAYS_PROMOTE)
    assert [(r.decision, r.final, r.gate_env_steps) for r in recorder.records] == [
        ("promote", False, 0),
        ("promote", True, 800),
    ]
    assert model.num_timesteps == 2 * 256 * 4 + 800 < 3 * 256 * 4
    assert recorder.records[-1].train_env_steps == 2 * 256 * 4


def test_without_counting_against_the_budget_the_final_steps_come_after_it() -> None:
    # gate_counts_budget=False: nothing is reserved, the rollouts use the whole budget and the final decision's
    # steps are the gate's own (not in num_timesteps)
    model, recorder = _pendulum_pairs(
        256, 2, gate_final_budget=1.0, gate_counts_budget=False, gate_kwargs=ALWAYS_PROMOTE
    )
    assert [(r.final, r.gate_env_steps) for r in recorder.records] == [(False, 0), (True, 800)]
    assert model.num_timesteps == 2 * 256 * 4 and model.total_gate_env_steps == 800


@pytest.mark.parametrize(
    "budget_share, counts_budget, reserve",
    [
        (1.0, True, 1600),  # live pairs alone: 4 pairs on 2 slots, two windows of 200 steps x 4 envs
        (0.01, True, 1000),  # at most the cap, 1% of 100k (the 800 expected fit it)
        (0.007, True, 0),  # the 800 expected do not fit 700: nothing reserved, the decision will be skipped
        (1.0, False, 0),  # the steps are the gate's own
    ],
)
def test_the_reserve_counts_live_pairs_alone(budget_share: float, counts_budget: bool, reserve: int) -> None:
    # With replays a window can score two pairs a slot while the replay record lasts, so the estimate varies with
    # the record; the reserve takes the most windows, so that a record spent after the last update was chosen
    # still leaves the decision its room
    env = make_vec_env("Pendulum-v1", n_envs=4, seed=0)
    model = CORE(
        "MlpLstmPolicy",
        env,
        **SMALL,
        gate_pairing="replay",
        gate_final_pairs=4,
        gate_final_budget=budget_share,
        gate_counts_budget=counts_budget,
        gate_kwargs=dict(n_seeds=2),
    )
    model._total_timesteps, model.num_timesteps, model.longest_scored_episode = 100_000, 0, 200
    pairs = model._matched_pairs(4)
    pairs.pairs_per_window = lambda scoring_only=False: 4 if scoring_only else 2  # type: ignore[method-assign]
    assert model._expected_final_steps(pairs) == 800 and model._expected_final_steps(pairs, replays=False) == 1600
    assert model._final_reserve() == reserve


def test_a_final_decision_over_its_budget_is_skipped() -> None:
    # One window of two slots, 200-step episodes, four envs: 800 steps expected, over 10% of the 2,048 steps.
    # Nothing is reserved for it, and the two rollouts use the whole budget
    model, recorder = _pendulum_pairs(256, 2, gate_kwargs=ALWAYS_PROMOTE)
    assert model._pairs is not None and model._expected_final_steps(model._pairs) == 200 * 4
    assert [r.final for r in recorder.records] == [False] and model.total_gate_env_steps == 0
    assert model.num_timesteps == 2 * 256 * 4
    # Room for the pairs after two rollouts, but over gate_final_budget's cap (712): nothing is reserved, the
    # rollouts go on (a third, as SB3's loop runs them) and the final decision is skipped
    model, recorder = _pendulum_pairs(256, 2, final_steps=800, gate_final_budget=0.25, gate_kwargs=ALWAYS_PROMOTE)
    assert not any(r.final for r in recorder.records) and model.total_gate_env_steps == 0
    assert model.num_timesteps == 3 * 256 * 4
    with pytest.raises(ValueError, match="gate_final_budget"):
        CORE("MlpLstmPolicy", LANE, gate_final_budget=0.0)


@pytest.mark.parametrize(
    "budget_share, final_steps, cap",
    [
        (1.0, 796, 796),  # the budget left after two rollouts stops the pairs
        (0.25, 800, int(0.25 * (2 * 256 * 4 + 800))),  # gate_final_budget's share of the run (712) stops them
    ],
)
def test_a_final_decision_stops_at_its_cap(
    monkeypatch: pytest.MonkeyPatch, budget_share: float, final_steps: int, cap: int
) -> None:
    # An estimate that falls short (1 step): the cap stops the pairs before their 200 steps x 4 envs, so nothing
    # is decided and theta_k stays; the steps taken (whole steps of the four envs) still count
    monkeypatch.setattr(CORE, "_expected_final_steps", lambda self, pairs, replays=True: 1)
    model, recorder = _pendulum_pairs(
        256, 2, final_steps=final_steps, gate_final_budget=budget_share, gate_kwargs=ALWAYS_PROMOTE
    )
    taken = cap - cap % 4
    assert [(r.final, r.decision, r.reason, r.gate_env_steps) for r in recorder.records] == [
        (False, "promote", "gate", 0),
        (True, "monitor", "final_budget", taken),
    ]
    assert model.total_gate_env_steps == taken and model.num_timesteps == 2 * 256 * 4 + taken
    assert model._candidate is None


def test_once_the_quota_is_met_pair_members_part_ways() -> None:
    # Two pairs a decision, two slots: after the first 200-step window all envs restart with seeds of their own,
    # so the twins (reset with one seed, whose next unseeded resets would repeat each other) no longer start alike
    model, _ = _pendulum_pairs(400, 2)  # the second rollout is the first paired one
    obs = model.rollout_buffer.observations
    np.testing.assert_array_equal(obs[0, 0], obs[0, 1])
    assert not np.array_equal(obs[200, 0], obs[200, 1])


def test_gate_pair_slots_keeps_the_other_envs_on_the_working_actor() -> None:
    # One slot of four envs: envs 2 and 3 never run a scored episode (seeds of their own, the working actor's
    # noise), and a decision on two pairs takes two windows of the one slot
    model, recorder = _pendulum_pairs(400, 3, gate_pair_slots=1)
    assert model._pairs is not None and model._pairs.n_slots == 1
    assert recorder.records and all(r.n_pairs == 2 for r in recorder.records)
    obs = model.rollout_buffer.observations
    np.testing.assert_array_equal(obs[0, 0], obs[0, 1])
    assert not np.array_equal(obs[0, 2], obs[0, 3])
    with pytest.raises(ValueError, match="gate_pair_slots must be an integer >= 1"):
        CORE("MlpLstmPolicy", LANE, gate_pair_slots=0)


def test_with_a_horizon_no_window_cuts_its_episodes_and_its_candidate_is_fresh() -> None:
    # CartPole's episodes end at different steps: each window's matched reset waits until every env of a slot
    # has ended the episode the last reset began, and the candidate a window judges is the working actor of the
    # update before it (a candidate taken earlier gave way while the window waited)
    class Watched(CORE):
        def _matched_reset(self, env, pairs):  # type: ignore[no-untyped-def]
            if not self._scoring_only:
                self.unended_at_reset.append(int((~self.ended_since_reset).sum()))
                if not pairs.started:
                    self.fresh_at_start.append(_same_tensors(self.policy.actor_parameters(), self._candidate.params))
            self.ended_since_reset = np.zeros(env.num_envs, dtype=bool)
            return super()._matched_reset(env, pairs)

        def _on_env_step(self, env, pos, new_obs, rewards, dones, new_states):  # type: ignore[no-untyped-def]
            self.ended_since_reset |= np.asarray(dones, dtype=bool)
            return super()._on_env_step(env, pos, new_obs, rewards, dones, new_states)

    model = Watched(
        "MlpLstmPolicy", make_vec_env(LANE, n_envs=4, seed=0), gate_horizon=8, gate_final_decision=False, **SMALL
    )
    model.unended_at_reset, model.fresh_at_start = [], []
    model.ended_since_reset = np.ones(4, dtype=bool)
    model.learn(3_000)
    assert len(model.unended_at_reset) >= 5 and model.unended_at_reset == [0] * len(model.unended_at_reset)
    assert len(model.fresh_at_start) >= 3 and all(model.fresh_at_start)


def test_windows_cut_at_the_horizon_restart_every_env_there() -> None:
    # Four pendulum envs, two slots, two pairs a decision, horizon 8: the window's episodes (one seed per pair)
    # are cut at step 8, and the envs restart apart at once; the decisions score 8-step pairs
    model, recorder = _pendulum_pairs(64, 4, gate_horizon=8, gate_cut_at_horizon=True, gate_final_decision=False)
    starts = model.rollout_buffer.episode_starts
    for env in range(4):
        assert np.flatnonzero(starts[:, env] > 0.5).tolist() == [0, 8]
    obs = model.rollout_buffer.observations
    np.testing.assert_array_equal(obs[0, 0], obs[0, 1])
    np.testing.assert_array_equal(obs[0, 2], obs[0, 3])
    assert not np.array_equal(obs[8, 0], obs[8, 1]) and not np.array_equal(obs[8, 2], obs[8, 3])
    assert len(recorder.records) >= 2 and all(r.n_pairs == 2 for r in recorder.records)
    assert model._pairs is not None and model.longest_scored_episode == 8


def test_gate_every_spaces_the_candidates_and_their_pairs() -> None:
    # gate_every=3: after a decision the working actor takes three updates alone (rollouts without pairs, no
    # matched reset) before it becomes the next candidate; the candidate's predicted gain sums those updates
    model, recorder = _pendulum_pairs(224, 14, gate_every=3, gate_final_decision=False)
    iterations = [r.iteration for r in recorder.records]
    assert len(iterations) >= 2
    # The update of a deciding iteration is the first of the three: decisions are gate_every iterations apart
    assert all(b - a == 3 for a, b in zip(iterations[:-1], iterations[1:], strict=False))
    assert model.matched_resets == len(iterations) + (model._candidate is not None)


def test_rollback_leaves_the_incumbent_and_its_optimizer_bit_identical() -> None:
    recorder = Recorder()
    model = CORE(
        "MlpLstmPolicy",
        make_vec_env("Pendulum-v1", n_envs=4, seed=0),
        **{**SMALL, "n_steps": 64},
        gate_kwargs=dict(n_seeds=2, threshold_rule="anchored", anchor=-1e9),
    )
    model.learn(256 * 8, callback=recorder)  # pendulum episodes are 200 steps: two pairs every 4 rollouts
    assert model.gate_counts["promote"] >= 1
    assert model._incumbent is not None
    params = [p.clone() for p in model._incumbent.params]
    optimizer = model._incumbent.optimizer
    model.gate_profile = get_gate_profile(model.gate_profile, anchor=1e9)  # every decision now rolls back
    recorder.records.clear()
    model.learn(256 * 8, callback=recorder, reset_num_timesteps=False)
    assert recorder.records and all(r.decision == "rollback" for r in recorder.records)
    for before, after in zip(params, model._incumbent.params, strict=True):
        assert th.equal(before, after)
    assert model._incumbent.optimizer is optimizer
    # learn() ends on the committed policy
    for p, committed in zip(model.policy.actor_parameters(), params, strict=True):
        assert th.equal(p, committed)


@pytest.mark.parametrize("rollback_mode", ["restart", "keep"])
def test_rollback_restarts_or_keeps_the_working_actor(rollback_mode) -> None:
    model = CORE(
        "MlpLstmPolicy",
        make_vec_env("Pendulum-v1", n_envs=4, seed=0),
        **{**SMALL, "n_steps": 64},
        gate_kwargs=dict(n_seeds=2, threshold_rule="anchored", anchor=1e9),  # every decision rolls back
        rollback_mode=rollback_mode,
    )
    seen = []
    original = CORE._judge_pairs

    def spy(self, critic):
        working = [p.detach().clone() for p in self.policy.actor_parameters()]
        incumbent = [p.clone() for p in self._incumbent.params]
        decided = original(self, critic)
        if decided:
            seen.append((working, incumbent, [p.detach().clone() for p in self.policy.actor_parameters()]))
        return decided

    CORE._judge_pairs = spy  # type: ignore[method-assign]
    try:
        model.learn(256 * 8)
    finally:
        CORE._judge_pairs = original  # type: ignore[method-assign]
    assert seen and model.gate_counts["rollback"] == len(seen) and model.gate_counts["promote"] == 0
    for working, incumbent, after in seen:
        expected = incumbent if rollback_mode == "restart" else working
        assert all(th.equal(a, e) for a, e in zip(after, expected, strict=True))
        # The working actor had moved on from theta_k (so the two modes differ)
        assert not all(th.equal(w, i) for w, i in zip(working, incumbent, strict=True))
    # theta_k itself is never touched
    for p, committed in zip(model._incumbent.params, seen[0][1], strict=True):
        assert th.equal(p, committed)


def test_rollback_mode_is_checked() -> None:
    with pytest.raises(ValueError, match="rollback_mode must be one of"):
        CORE("MlpLstmPolicy", LANE, rollback_mode="undo")


def test_promote_commits_exactly_the_judged_candidate() -> None:
    recorder = Recorder()
    model = CORE(
        "MlpLstmPolicy",
        make_vec_env("Pendulum-v1", n_envs=4, seed=0),
        **{**SMALL, "n_steps": 64},
        gate_kwargs=dict(n_seeds=2, threshold_rule="anchored", anchor=-1e9),
    )
    judged = []
    original = CORE._judge_pairs

    def spy(self, critic):
        candidate = [p.clone() for p in self._candidate.params] if self._candidate is not None else None
        decided = original(self, critic)
        if decided:
            judged.append(candidate)
        return decided

    CORE._judge_pairs = spy  # type: ignore[method-assign]
    try:
        model.learn(256 * 8, callback=recorder)
    finally:
        CORE._judge_pairs = original  # type: ignore[method-assign]
    assert [r.decision for r in recorder.records] == ["promote"] * len(judged) and judged
    for cand, committed in zip(judged[-1], model.policy.actor_parameters(), strict=True):
        assert th.equal(cand, committed)


def _stall_reproduction(**kwargs) -> tuple[CORE, Recorder]:
    """The stall of the first design (issue's reproduction): 2 envs, discrete actions, small steps, 12k steps."""
    recorder = Recorder()
    model = CORE(
        "MlpLstmPolicy",
        make_vec_env(LANE, n_envs=2, seed=11),
        n_steps=128,
        batch_size=128,
        n_epochs=3,
        seed=11,
        **kwargs,
    )
    model.learn(12_000, callback=recorder)
    return model, recorder


def test_ties_never_roll_back_and_learning_moves_on() -> None:
    # The stall of the first design: 2 envs, discrete actions, small steps. Ties are "no evidence": never a
    # rollback, never a pivot; the working actor keeps learning, so later candidates differ and get promoted
    model, recorder = _stall_reproduction()
    counts = collections.Counter((r.decision, r.reason) for r in recorder.records)
    tied = [r for r in recorder.records if r.base_score == 0 and r.standard_error == 0]
    assert tied and all(r.decision != "rollback" and r.reason == "no_evidence" for r in tied)
    # Ties promote on a predicted gain, and later candidates come to differ from their incumbents
    assert counts[("promote", "no_evidence")] >= 1
    assert any(r.reason == "gate" for r in recorder.records)
    assert model.pivot_scale >= model.pivot_min_scale


def test_ties_monitor_without_stalling_when_no_evidence_is_monitor() -> None:
    # The same reproduction with ties kept as monitors: the working actor keeps learning whatever the decision
    # (rollback_mode="keep"), so later candidates differ from theta_k and are judged on evidence
    model, recorder = _stall_reproduction(rollback_mode="keep", no_evidence="monitor")
    tied = [r for r in recorder.records if r.reason == "no_evidence"]
    assert tied and all(r.decision == "monitor" for r in tied)
    judged = [r for r in recorder.records if r.reason == "gate"]
    assert judged and any(r.decision == "promote" for r in judged)
    assert model.pivot_scale >= model.pivot_min_scale


def test_no_evidence_is_checked() -> None:
    with pytest.raises(ValueError, match="no_evidence must be one of"):
        CORE("MlpLstmPolicy", LANE, no_evidence="rollback")
    with pytest.raises(ValueError, match="needs gate_mode='paired'"):
        CORE("MlpLstmPolicy", LANE, gate_mode="separate", no_evidence="monitor")


class ToDict(gym.ObservationWrapper):
    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        self.observation_space = spaces.Dict({"obs": env.observation_space})

    def observation(self, obs):
        return {"obs": obs}


class Unregistered(gym.Env):
    observation_space = spaces.Box(-1, 1, (3,), np.float32)
    action_space = spaces.Box(-1, 1, (2, 2), np.float32)

    def reset(self, seed=None, options=None):
        super().reset(seed=seed)
        self.t = 0
        return self.np_random.uniform(-1, 1, 3).astype(np.float32), {}

    def step(self, action):
        self.t += 1
        obs = self.np_random.uniform(-1, 1, 3).astype(np.float32)
        return obs, -float(np.sum(action**2)), False, self.t >= 20, {}


@pytest.mark.parametrize(
    "policy, env_fn",
    [
        ("MultiInputLstmPolicy", lambda: make_vec_env("CartPole-v1", n_envs=2, wrapper_class=ToDict)),
        ("MlpLstmPolicy", lambda: Unregistered()),
        ("MlpLstmPolicy", lambda: VecNormalize(make_vec_env(LANE, n_envs=2, seed=0))),
        ("MlpPolicy", lambda: DummyVecEnv([lambda: gym.make(LANE)] * 3)),
    ],
)
def test_the_gate_judges_in_the_env_being_trained(policy, env_fn) -> None:
    recorder = Recorder()
    model = CORE(policy, env_fn(), n_steps=64, batch_size=64, n_epochs=1, seed=0, gate_kwargs=dict(n_seeds=2))
    model.learn(1280, callback=recorder)
    # The training pairs cost nothing; the final decision's steps, if it ran, are all in its record
    assert recorder.records and all(r.gate_env_steps == 0 for r in recorder.records if not r.final)
    assert model.total_gate_env_steps == sum(r.gate_env_steps for r in recorder.records if r.final) <= 128
    assert all(r.unmatched_pairs == 0 for r in recorder.records)


@pytest.mark.parametrize("train_on_incumbent", [True, False])
def test_train_on_incumbent_keeps_the_incumbents_steps_out_of_the_actor_loss(train_on_incumbent) -> None:
    # Envs 0 and 2 act with the incumbent while their pair episodes run (envs 1 and 3 with the candidate)
    model = CORE(
        "MlpLstmPolicy",
        make_vec_env("Pendulum-v1", n_envs=4, seed=0),
        **{**SMALL, "n_steps": 64},
        gate_kwargs=dict(n_seeds=2, threshold_rule="anchored"),
        train_on_incumbent=train_on_incumbent,
    )
    weights = []
    original = CORE._judge_pairs

    def spy(self, critic):
        weights.append(self.rollout_buffer.actor_weights.copy())
        return original(self, critic)

    CORE._judge_pairs = spy  # type: ignore[method-assign]
    try:
        model.learn(64 * 4 * 4)
    finally:
        CORE._judge_pairs = original  # type: ignore[method-assign]
    stacked = np.stack(weights)  # (rollouts, n_steps, n_envs)
    if train_on_incumbent:
        assert (stacked == 1.0).all()
        return
    assert set(np.unique(stacked)) == {0.0, 1.0}
    # Only incumbent envs are left out; every judged rollout starts with its pairs running
    assert (stacked[:, :, 1::2] == 1.0).all()
    assert (stacked[:, 0, 0::2] == 0.0).all()


def _replayed_states(policy, buf, env: int) -> list[np.ndarray]:
    """The actor states at every chunk start of ``env``, from the first stored one and the rollout's steps."""
    state = tuple(th.as_tensor(s[:, env : env + 1]) for s in buf.pi_states[0])
    replayed = []
    with th.no_grad():
        for pos in range(buf.buffer_size):
            if pos % buf.chunk_len == 0:
                replayed.append(np.stack([s.numpy() for s in state]))
            obs = th.as_tensor(buf.observations[pos, env : env + 1])
            start = th.as_tensor(buf.episode_starts[pos, env : env + 1])
            _, state = policy.actor_step(obs, state, start)
    return replayed


def _assert_buffer_holds_working_states(model: CORE, hook: str, acting_networks, timesteps: int) -> None:
    """Train ``model``; before each call of ``CORE.<hook>`` replay the working actor's LSTM over the rollout and
    find every stored chunk-start state, and check that where another network acted (``acting_networks(model)``:
    one per env, or None), its own states would differ."""
    checked = []
    original = getattr(CORE, hook)

    def spy(self, *args):
        buf = self.rollout_buffer
        for env, acting in enumerate(acting_networks(self)):
            stored = list(buf.pi_states[:, :, :, env : env + 1])
            np.testing.assert_allclose(_replayed_states(self.policy, buf, env), stored, atol=1e-6)
            if acting is not None and not _same(list(acting.actor_parameters()), list(self.policy.actor_parameters())):
                # Another network acted here: its own states would not have been the working actor's
                checked.append(not np.allclose(_replayed_states(acting, buf, env), stored, atol=1e-6))
        return original(self, *args)

    setattr(CORE, hook, spy)
    try:
        model.learn(timesteps)
    finally:
        setattr(CORE, hook, original)
    assert checked and all(checked)


def test_the_buffer_keeps_the_working_actors_own_states_whoever_acts() -> None:
    # The update re-runs the working actor's recurrence from the states stored at chunk starts. Where the incumbent
    # (envs 0 and 2) or a frozen candidate acted, they must still be the working actor's own: replaying its LSTM
    # over the rollout's observations gives every stored state. 200-step episodes in 64-step rollouts: a window
    # spans updates, so the candidate is frozen while the working actor moves on
    model = CORE(
        "MlpLstmPolicy",
        make_vec_env("Pendulum-v1", n_envs=4, seed=0),
        **{**SMALL, "n_steps": 64, "chunk_len": 16},
        gate_kwargs=dict(n_seeds=2, **ALWAYS_PROMOTE),
    )
    # _judge_pairs runs after the rollout, before the update: incumbent on even envs, candidate on odd ones
    _assert_buffer_holds_working_states(
        model, "_judge_pairs", lambda m: [m._acting[env % 2] for env in range(4)], 64 * 4 * 4
    )


def test_separate_gate_every_2_stores_the_working_copys_own_states() -> None:
    # Separate mode with gate_every > 1: the committed policy collects the rollouts while the working copy, one
    # update ahead, is what the update moves; the buffer holds the working copy's states
    model = CORE(
        "MlpLstmPolicy",
        make_vec_env("Pendulum-v1", n_envs=2, seed=0),
        **{**SMALL, "n_steps": 64, "chunk_len": 16},
        gate_mode="separate",
        gate_every=2,
        gate_horizon=20,
        gate_kwargs=dict(n_seeds=2),
    )
    committed = lambda m: [None if m._acting is None else m._acting[0]] * 2  # noqa: E731
    _assert_buffer_holds_working_states(model, "train", committed, 64 * 2 * 6)


def test_a_non_finite_update_after_a_decision_does_not_stop_the_gate() -> None:
    # An update rolled back as non-finite in an iteration that also decided: the next candidate's pairs must still
    # start (the decided candidate was once kept, and no pair ever ran again)
    from sb3_core.common.base import NonFiniteError

    model = CORE(
        "MlpLstmPolicy",
        make_vec_env("Pendulum-v1", n_envs=4, seed=0),
        **{**SMALL, "n_steps": 64},
        gate_kwargs=dict(n_seeds=2, threshold_rule="anchored"),
    )
    decided_at = []
    original_judge, original_step = CORE._judge_pairs, CORE._candidate_step

    def judge(self, critic):
        decided = original_judge(self, critic)
        if decided:
            decided_at.append(self.gate_iteration)
        return decided

    def step(self, before, clip_range, epsilon):
        if decided_at and decided_at[0] == self.gate_iteration:
            raise NonFiniteError("actor loss is not finite")
        return original_step(self, before, clip_range, epsilon)

    CORE._judge_pairs, CORE._candidate_step = judge, step  # type: ignore[method-assign]
    try:
        model.learn(64 * 4 * 16)
    finally:
        CORE._judge_pairs, CORE._candidate_step = original_judge, original_step  # type: ignore[method-assign]
    assert model.nonfinite_events == 1
    assert len(decided_at) >= 3 and decided_at[-1] > decided_at[0] + 2
