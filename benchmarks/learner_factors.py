"""Which part of CORE's learner costs learning speed? One factor at a time, CORE(gate=False) at RL-Zoo's tuned
ppo_lstm settings (see ``learner_parity.py``), against the same reference runs.

Each factor is a named set of CORE keyword arguments on top of the zoo's settings; the runs are scored as in
``learner_parity.py`` (held-out matched seeds, deterministic) and cached in the same folder, so the RecurrentPPO
reference runs are shared.

    python benchmarks/learner_factors.py --lanes CartPoleNoVel PendulumNoVel --seeds 1 2 --factors chunk_len_8 tamar
"""

from __future__ import annotations

import argparse
import os
from concurrent.futures import ProcessPoolExecutor, as_completed
from typing import Any

from diagnostic_models import SeededEpisodesCORE, TwinEpisodesCORE
from learner_parity import LANES, METHODS, VARIANTS, cached_run, run_one, run_path, summary
from rl_zoo3.utils import linear_schedule

#: Gate thresholds that promote every candidate (the anchor far below any score): the gate decides nothing
ALWAYS_PROMOTE = {"n_seeds": 4, "threshold_rule": "anchored", "anchor": -1e9}

#: factor name -> (base method, CORE kwargs on top of the zoo's settings[, the CORE subclass to train])
FACTORS: dict[str, tuple[str, dict[str, Any]] | tuple[str, dict[str, Any], type]] = {
    "defaults": ("core_no_gate", {}),
    "no_robust": ("core_no_gate_no_robust", {}),
    "chunk_len_8": ("core_no_gate", {"chunk_len": 8}),
    "chunk_len_32": ("core_no_gate", {"chunk_len": 32}),
    "chunk_len_rollout": ("core_no_gate", {"chunk_len": "n_steps"}),
    "tamar": ("core_no_gate", {"cvar_estimator": "tamar"}),
    # What the CVaR tail ranks: whole episodes (the default) or the rollout's critic-bootstrapped segments
    "cvar_episode": ("core_no_gate", {"cvar_trajectory": "episode"}),
    "cvar_segment": ("core_no_gate", {"cvar_trajectory": "segment"}),
    "lane_cvar_segment": ("core_lane_no_gate", {"cvar_trajectory": "segment"}),
    "no_cvar": ("core_no_gate", {"cvar_lambda": 0.0}),
    # The CVaR tail ranking undiscounted episode returns: with gamma 0.9 the discounted return from an episode's
    # first step mostly measures its initial state
    "cvar_undiscounted": ("core_no_gate", {"cvar_gamma": 1.0}),
    "lane_cvar_undiscounted": ("core_lane_no_gate", {"cvar_gamma": 1.0}),
    "cvar_lambda_0.25": ("core_no_gate", {"cvar_lambda": 0.25}),
    "no_uncertainty_penalty": ("core_no_gate", {"uncertainty_coef": 0.0}),
    "no_trust_region": ("core_no_gate", {"target_kl": 10.0}),
    # With gSDE the backtracking binds at nearly every update (1-3 halvings on the pendulum lane)
    "no_cvar_no_trust_region": ("core_no_gate", {"cvar_lambda": 0.0, "target_kl": 10.0}),
    "target_kl_0.02": ("core_no_gate", {"target_kl": 0.02}),
    "target_kl_0.05": ("core_no_gate", {"target_kl": 0.05}),
    "target_kl_0.1": ("core_no_gate", {"target_kl": 0.1}),
    "target_kl_0.2": ("core_no_gate", {"target_kl": 0.2}),
    "kl_0.02_chunk_8": ("core_no_gate", {"target_kl": 0.02, "chunk_len": 8}),
    "kl_0.05_chunk_8": ("core_no_gate", {"target_kl": 0.05, "chunk_len": 8}),
    "kl_0.05_chunk_32": ("core_no_gate", {"target_kl": 0.05, "chunk_len": 32}),
    "kl_0.05_chunk_rollout": ("core_no_gate", {"target_kl": 0.05, "chunk_len": "n_steps"}),
    "kl_0.1_chunk_32": ("core_no_gate", {"target_kl": 0.1, "chunk_len": 32}),
    "kl_10_chunk_32": ("core_no_gate", {"target_kl": 10.0, "chunk_len": 32}),
    "no_sde": ("core_no_gate", {"use_sde": False}),
    # CORE's pendulum lane (no gSDE) without its robust part: is the CVaR / uncertainty objective the cost?
    "lane_no_robust": ("core_lane_no_gate", {"robust": False}),
    # ... without its trust region (epsilon 10: the backtracking never binds), or with whole-rollout sequences
    "lane_no_trust_region": ("core_lane_no_gate", {"target_kl": 10.0}),
    "lane_chunk_rollout": ("core_lane_no_gate", {"chunk_len": "n_steps"}),
    # A smaller learning rate without the gate: the gated runs' working actor learned better where rollbacks had
    # shrunk its step (the pivot), on the shifted pendulum and CartPole
    "lane_lr_0.6": ("core_lane_no_gate", {"learning_rate": 6e-4}),
    "lr_0.6": ("core_no_gate", {"learning_rate": linear_schedule(6e-4)}),
    # The paired gate's truncation of the behaviour-to-proximal importance weights (1 by default)
    "gate_behaviour_weight_2": ("core", {"max_behaviour_weight": 2.0}),
    "gate_behaviour_weight_inf": ("core", {"max_behaviour_weight": 1e9}),
    # CORE's lane with the zoo's gSDE and a wider trust region (gSDE's KL per update is larger: epsilon 0.05 bound
    # at nearly every update), without and with the paired gate
    "lane_sde_kl_0.2": ("core_lane_no_gate", {"use_sde": True, "sde_sample_freq": 4, "target_kl": 0.2}),
    "gate_sde_kl_0.2": ("core", {"use_sde": True, "sde_sample_freq": 4, "target_kl": 0.2}),
    # ... with every candidate promoted (the pairs' data without the gate's decisions), or with the incumbent's side
    # of the pairs kept out of the actor's loss
    "gate_sde_kl_0.2_always_promote": (
        "core",
        {
            "use_sde": True,
            "sde_sample_freq": 4,
            "target_kl": 0.2,
            "gate_kwargs": dict(ALWAYS_PROMOTE),
        },
    ),
    "gate_sde_kl_0.2_skip_incumbent": (
        "core",
        {"use_sde": True, "sde_sample_freq": 4, "target_kl": 0.2, "train_on_incumbent": False},
    ),
    # ... without the rollback's pivot (learning rate and epsilon shrink on rollback, relax on promotion): with gSDE
    # the working actor learned worse the more often candidates were promoted, whether or not the incumbent's steps
    # trained it
    "gate_sde_kl_0.2_skip_incumbent_no_pivot": (
        "core",
        {"use_sde": True, "sde_sample_freq": 4, "target_kl": 0.2, "train_on_incumbent": False, "pivot_factor": 1.0},
    ),
    "lane_sde_no_trust_region": ("core_lane_no_gate", {"use_sde": True, "sde_sample_freq": 4, "target_kl": 10.0}),
    "gate_sde_no_trust_region": ("core", {"use_sde": True, "sde_sample_freq": 4, "target_kl": 10.0}),
    # The paired gate with the zoo's gSDE (the pendulum lane of core.yml has it off)
    "gate_with_sde": ("core", {"use_sde": True, "sde_sample_freq": 4}),
    # The paired gate scoring whole episodes: a window of pairs (and the matched reset that ends it) waits for
    # every pair's episodes to end, so training episodes are not cut at the scoring horizon
    "gate_whole_episodes": ("core", {"gate_horizon": None}),
    # The paired gate without common random numbers: pair members reset with one seed but draw their own
    # action noise (less power per pair, but the two episodes are not near-duplicates as training data)
    "gate_independent_noise": ("core", {"gate_common_noise": False, "cvar_trajectory": "segment"}),
    # The paired gate taking only the pairs a decision needs (every unscored step acted by the working actor, the
    # envs reseeded apart once the quota is met), with the CVaR of the earlier runs, to compare with them
    "gate_quota_segment": ("core", {"cvar_trajectory": "segment"}),
    "gate_quota_segment_whole_episodes": ("core", {"cvar_trajectory": "segment", "gate_horizon": None}),
    # Rollback at -2 paired standard errors (the lanes' profile: -1), the CVaR default
    "gate_rollback_2se": (
        "core",
        {"gate_kwargs": {"n_seeds": 4, "threshold_rule": "anchored", "z_yellow": 2.0, "z_green": 0.0}},
    ),
    # A rollback keeps the working actor learning (the committed policy stays theta_k): the restart discarded every
    # update made while the candidate's pairs ran
    "gate_rollback_keep": ("core", {"rollback_mode": "keep"}),
    # ... and a promotion only 1 paired SE above zero (the lanes' profile: 0 SE): the working actor no longer
    # restarts, so the committed policy should follow it only on evidence
    "gate_keep_promote_1se": (
        "core",
        {
            "rollback_mode": "keep",
            "gate_kwargs": {"n_seeds": 4, "threshold_rule": "anchored", "z_yellow": 1.0, "z_green": 1.0},
        },
    ),
    # ... and a decision without evidence (every pair tied) keeps theta_k instead of promoting on the surrogate
    "gate_keep_promote_1se_ties_monitor": (
        "core",
        {
            "rollback_mode": "keep",
            "no_evidence": "monitor",
            "gate_kwargs": {"n_seeds": 4, "threshold_rule": "anchored", "z_yellow": 1.0, "z_green": 1.0},
        },
    ),
    "gate_keep_ties_monitor": ("core", {"rollback_mode": "keep", "no_evidence": "monitor"}),
    # The lane's gate with each side of a pair drawing its own noise: the pair's two episodes share only their
    # start, so they are less alike as training data (the shifted pendulum's default since its 20 seeds), and the
    # lane's gate with common noise, the ablation of that default
    "gate_keep_independent_noise": ("core", {"gate_common_noise": False}),
    "gate_common_noise": ("core", {"gate_common_noise": True}),
    # The pairs and their data without the decisions: every candidate promoted (anchor far below any score), so
    # what is left of the gate's cost is the pairs' effect on the learner's data
    "gate_always_promote": ("core", {"gate_kwargs": dict(ALWAYS_PROMOTE)}),
    # The paired gate judging every second update: a rollout without pairs after each decision
    "gate_every_2": ("core", {"gate_every": 2}),
    # The lane's paired gate with the incumbent's side of the pairs kept out of the actor's loss
    "gate_skip_incumbent": ("core", {"train_on_incumbent": False}),
    # A non-inferiority gate: promote unless the candidate is credibly worse (observed score below -1 paired SE,
    # which rolls back); no monitor band. With 4 pairs a decision, a candidate a little better than its incumbent
    # often scored below 0 and was kept out (monitor), so the committed policy lagged the working actor
    "gate_promote_unless_worse": (
        "core",
        {"gate_kwargs": {"n_seeds": 4, "threshold_rule": "anchored", "z_yellow": 1.0, "z_green": -1.0}},
    ),
    # ... with the incumbent's side of the pairs kept out of the actor's loss (with gSDE those steps slowed it)
    "gate_promote_unless_worse_skip_incumbent": (
        "core",
        {
            "train_on_incumbent": False,
            "gate_kwargs": {"n_seeds": 4, "threshold_rule": "anchored", "z_yellow": 1.0, "z_green": -1.0},
        },
    ),
    # Fewer pairs at once, the other envs always on the working actor: with a slot per two envs (the default) and
    # episodes longer than a rollout (CartPoleNoVel), every step of a window was the incumbent's or the frozen
    # candidate's, and the working actor learned off-policy only
    "gate_pair_slots_1": ("core", {"gate_pair_slots": 1}),
    "gate_pair_slots_2": ("core", {"gate_pair_slots": 2}),
    # The last update judged on pairs of its own after the last rollout: without it the committed policy ends at
    # least one update behind the working actor (1,600 extra env steps on the pendulum lanes, 1.5% of a run)
    "gate_final_decision": ("core", {"gate_final_decision": True}),
    # ... and the lane's gate without it (the same run up to the last update; the last promoted candidate stays)
    "gate_no_final_decision": ("core", {"gate_final_decision": False}),
    # Rollback only when the candidate is worse by more than 2 paired standard errors (1 in the lanes' profile):
    # with 4 pairs a decision, a candidate as good as its incumbent fell below -1 SE about one time in five
    "gate_rollback_2se_segment": (
        "core",
        {
            "cvar_trajectory": "segment",
            "gate_kwargs": {"n_seeds": 4, "threshold_rule": "anchored", "z_yellow": 2.0, "z_green": 0.0},
        },
    ),
    # The pairs scored on the first H steps of their episodes only, the rest of each episode acted by the working
    # actor: a smaller share of the rollout acted by the incumbent and the candidate (on the pendulum lanes 39% of
    # the steps with whole 200-step episodes; 20% and 10% with H = 100 and 50)
    "gate_horizon_100": ("core", {"gate_horizon": 100}),
    "gate_horizon_50": ("core", {"gate_horizon": 50}),
    # ... and the windows cut at the horizon: every env restarts once a window's pairs reach 50 steps, so the two
    # members of a pair share a start and a shift condition for 50 steps (10% of a pendulum rollout with four pairs
    # a decision) rather than a whole 200-step episode (39%); the rest of the rollout starts apart
    "gate_cut_50": ("core", {"gate_horizon": 50, "gate_cut_at_horizon": True}),
    # The incumbent's side of each pair replayed from its own scored episodes of earlier rollouts: no env acts with
    # theta_k, and no episode start repeats another within a rollout (gate_pairing="replay")
    "gate_replay": ("core", {"gate_pairing": "replay"}),
    # ... with every candidate promoted (so no pivot either): the learner of the replayed pairs' data path alone
    "gate_replay_always_promote": (
        "core",
        {"gate_pairing": "replay", "gate_kwargs": dict(ALWAYS_PROMOTE)},
    ),
    # The lane's gate without the rollback's pivot (learning rate and epsilon x 0.8 per rollback, down to 1/2): on
    # CartPole about half the decisions roll back, so the working actor learns at a shrunk step much of the run
    "gate_no_pivot": ("core", {"pivot_factor": 1.0}),
    # ... and the lane's gate now (on CartPole replayed pairs) with two slots: a frozen candidate acts on at most half
    # the envs, and a decision on four pairs takes two windows (gate_pair_slots_2's runs are of split pairs)
    "gate_replay_pair_slots_2": ("core", {"gate_pair_slots": 2}),
    # Diagnostics (pendulum lanes, no gate): every episode of envs 2i and 2i + 1 starts from one seed, as pair
    # members' do (one initial state, one shift condition, each env its own noise); the control restarts every env
    # with a seed of its own at the same steps (see diagnostic_models.py)
    "diag_twin_episodes": ("core_lane_no_gate", {}, TwinEpisodesCORE),
    "diag_seeded_episodes": ("core_lane_no_gate", {}, SeededEpisodesCORE),
}


def factor_entry(name: str) -> tuple[str, dict[str, Any], type | None]:
    """(base method, CORE kwargs, the CORE subclass to train or None) of the factor ``name``."""
    entry = FACTORS[name]
    return entry[0], entry[1], entry[2] if len(entry) > 2 else None


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--lanes", nargs="+", default=list(LANES), choices=list(LANES))
    parser.add_argument("--variants", nargs="+", default=["nominal"], choices=list(VARIANTS))
    parser.add_argument("--factors", nargs="+", default=list(FACTORS), choices=list(FACTORS))
    parser.add_argument("--seeds", nargs="+", type=int, default=[1, 2])
    parser.add_argument("--eval-seeds", type=int, default=20)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--budget", type=int, default=None, help="env steps per run (default: the zoo's)")
    parser.add_argument("--out", default="benchmarks/results/learner_parity")
    parser.add_argument("--write", default=None, help="also write the summary table to this markdown file")
    parser.add_argument(
        "--baseline",
        default=None,
        choices=list(METHODS),
        help="a learner_parity.py method whose stored runs join the table, with each factor's CVaR_40 gap to it",
    )
    args = parser.parse_args()
    os.makedirs(os.path.join(args.out, "runs"), exist_ok=True)
    eval_seeds = list(range(10_000, 10_000 + args.eval_seeds))
    records, jobs = [], []
    for lane in args.lanes:
        for variant in args.variants:
            for seed in args.seeds:
                if args.baseline:  # trained by learner_parity.py; a missing run is left out, not trained here
                    path = run_path(args.out, lane, variant, args.baseline, seed)
                    record = cached_run(path, lane, variant, args.baseline)
                    if record is not None:
                        records.append(record)
                for name in ["recurrent_ppo", *(f"factor_{f}" for f in args.factors)]:
                    path = run_path(args.out, lane, variant, name, seed)
                    method, overrides, algo = (
                        ("recurrent_ppo", {}, None) if name == "recurrent_ppo" else factor_entry(name[len("factor_") :])
                    )
                    record = cached_run(path, lane, variant, method, overrides)
                    if record is not None:
                        records.append(record)
                    elif name != "recurrent_ppo":
                        job = (lane, variant, method, seed, eval_seeds, args.out, args.budget, overrides, name, algo)
                        jobs.append(job)
    print(f"{len(records)} runs found, {len(jobs)} to run", flush=True)
    with ProcessPoolExecutor(max_workers=args.workers) as pool:
        futures = [pool.submit(run_one, *job) for job in jobs]
        for future in as_completed(futures):
            record = future.result()
            records.append(record)
            print(f"{record['lane']} {record['method']} seed {record['seed']}: {record['mean_return']:.1f}", flush=True)
    names = ["recurrent_ppo", *([args.baseline] if args.baseline else []), *(f"factor_{f}" for f in args.factors)]
    table = summary(records, names, args.baseline)
    print(table)
    if args.write:
        with open(args.write, "w") as fh:
            fh.write(table.rstrip("\n") + "\n")


if __name__ == "__main__":
    main()
