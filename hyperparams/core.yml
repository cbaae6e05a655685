# RL-Zoo hyperparameters of CORE (sb3_core.CORE), read by `sb3-core-zoo train --algo core` when no --conf-file
# is given. One entry per sb3_core id; entries share a block through YAML anchors (&name), aliases (*name) and
# merges (<<: *name).
# Every key is a CORE constructor parameter or a zoo key (n_timesteps, n_envs, normalize, normalize_kwargs,
# env_wrapper, vec_env_wrapper, frame_stack, callback, monitor_kwargs, env_kwargs); anything else fails fast.
# Gate settings: gate, gate_mode ('paired': pairs of training envs, no extra steps | 'separate': extra gate
# episodes), gate_profile ('default' | 'paper'), gate_kwargs (GateProfile fields, a YAML mapping such as
# {n_seeds: 8, threshold_rule: adaptive, q: 0.9} or a "dict(...)" string like policy_kwargs; n_seeds is the
# number of pairs per decision), gate_horizon, gate_cut_at_horizon, gate_pair_slots, gate_pairing,
# gate_replay_limit, gate_common_noise, gate_final_decision, gate_final_pairs,
# gate_final_deterministic, gate_every, monitor_mode, rollback_mode, no_evidence, train_on_incumbent, blend_coef,
# pivot_*; for the separate gate also gate_seed_refresh, gate_deterministic, gate_counts_budget.
# Override one value on the command line: --hyperparams gate_mode:"'separate'" gate_kwargs:"dict(n_seeds=8)".

# Fast lane: Pendulum-v1 observing (cos, sin) only; 200-step episodes.
sb3_core/PendulumNoVel-v0: &pendulum
  # RL-Zoo's tuned ppo_lstm settings of PendulumNoVel-v1 (rl_zoo3/hyperparams/ppo_lstm.yml)
  n_timesteps: !!float 1e5
  policy: 'MlpLstmPolicy'
  normalize: true
  n_envs: 4
  n_steps: 1024
  batch_size: 128
  gamma: 0.9
  gae_lambda: 0.95
  learning_rate: !!float 1e-3
  n_epochs: 10
  clip_range: 0.2
  ent_coef: 0.0
  # No gSDE on the nominal lane (the zoo's entry has it): without the gate, 5 seeds, -173.3 / -217.1 against
  # -196.0 / -311.6 with gSDE and epsilon 0.2 (benchmarks/learner_factors.py lane_sde_kl_0.2); the trust region
  # never binds here without gSDE
  use_sde: false
  target_kl: 0.05
  chunk_len: 32
  cvar_alpha: 0.4
  cvar_lambda: 0.95
  uncertainty_coef: 0.05
  gate_mode: 'paired'
  gate_profile: 'default'
  # Promote unless the candidate is credibly worse (no monitor band): most candidates here are better than their
  # incumbent, and promoting only at 0 SE and above kept the committed policy behind. Nominal, 10 seeds,
  # -184.3 / -318.3 / -216.4 against -219.2 / -447.7 / -287.3 with z_green 0; moderate shift, 5 seeds,
  # -493.5 / -680.6 / -619.5 against -544.8 / -818.5 / -722.6 (benchmarks/learner_factors.py
  # gate_promote_unless_worse). On CartPole, where many candidates are worse, the same rule cost: z_green stays 0 there
  gate_kwargs: {n_seeds: 4, threshold_rule: anchored, z_yellow: 1.0, z_green: -1.0}
  # The last update judged on pairs of its own after the last rollout (1,600 env steps here): without it the
  # committed policy ends one update behind. Nominal, 10 seeds, -167.9 / -204.6 / -179.8 against -184.3 / -318.3
  # / -216.4; moderate, 5 seeds, -438.5 / -563.1 / -493.4 against -493.5 / -680.6 / -619.5
  # (benchmarks/learner_factors.py gate_final_decision)
  gate_final_decision: true
  # Split pairs (gate_pairing 'split', the default): replayed pairs learned less here, 10 seeds, -203.3 / -380.1 /
  # -257.6 against -169.2 / -198.5 / -183.6 (benchmarks/learner_factors.py gate_replay)
  policy_kwargs: "dict(ortho_init=False, activation_fn=nn.ReLU, lstm_hidden_size=64, net_arch=dict(pi=[64], vf=[64]))"
# Under the shifts, the zoo's gSDE with a wider trust region than CORE's default 0.05: gSDE's per-state scale moves
# with the actor's features, ten epochs reach a mean KL of 0.1-0.5, and 0.05 cut nearly every update to 1/2-1/8 of
# its step. Under the moderate shift that held CORE near -640 to -730 (RecurrentPPO: -426); with gSDE and 0.2, 5
# seeds, -376.7 mean without the gate (benchmarks/learner_factors.py lane_sde_kl_0.2, no_trust_region)
sb3_core/PendulumNoVel-Shift-v0: &pendulum_shift
  <<: *pendulum
  use_sde: true
  sde_sample_freq: 4
  target_kl: 0.2
  # The two sides of a pair draw their own action noise (the reset seed, so the start and the shift condition,
  # stays shared): with common noise the pair's episodes are near-duplicates in the learner's batch. Chosen on
  # runs that do not reproduce (20 seeds, -425.3 / -715.6 / -566.2 against common noise's -555.3 / -812.6 /
  # -688.7, each arm from another snapshot). Both arms trained again at 70989b3, 20 seeds: own noise -489.0 /
  # -816.2 / -656.4, no gate -532.5 / -876.2 / -708.9 (benchmarks/results/pendulum_gate_rerun); common noise
  # not measured again
  gate_common_noise: false
sb3_core/PendulumNoVel-Shift-Mild-v0: *pendulum_shift
sb3_core/PendulumNoVel-Shift-Severe-v0: *pendulum_shift
sb3_core/PendulumNoVel-Shift-CoShift-v0: *pendulum_shift

# Fast lane: CartPole-v1 observing (x, theta) only; 500-step episodes.
sb3_core/CartPoleNoVel-Shift-v0: &cartpole
  # RL-Zoo's tuned ppo_lstm settings of CartPoleNoVel-v1 (rl_zoo3/hyperparams/ppo_lstm.yml)
  n_timesteps: !!float 1e5
  policy: 'MlpLstmPolicy'
  normalize: true
  n_envs: 8
  n_steps: 32
  batch_size: 256
  gamma: 0.98
  gae_lambda: 0.8
  learning_rate: lin_0.001
  n_epochs: 20
  clip_range: lin_0.2
  ent_coef: 0.0
  target_kl: 0.05
  chunk_len: 32
  cvar_alpha: 0.4
  cvar_lambda: 0.95
  uncertainty_coef: 0.05
  gate_mode: 'paired'
  gate_profile: 'default'
  gate_kwargs: {n_seeds: 4, threshold_rule: anchored, z_yellow: 1.0, z_green: 0.0}
  gate_final_decision: true
  # Pairs score whole episodes (no gate_horizon): a window, and the matched reset that ends it, waits for every
  # pair's episode to end, so training episodes are not cut at a scoring horizon (a 128-step horizon cut them
  # at about 128 steps and learned less under the moderate shift: learner_factors.py, gate_quota_segment*)
  # The incumbent's side replayed from its record (the incumbent never acts): moderate shift, 10 seeds,
  # 322.9 / 210.3 / 250.2 against 315.4 / 161.3 / 225.7 with split pairs; nominal, 5 seeds, 477.9 / 436.3 / 444.8
  # against 473.6 / 369.8 / 434.5 (benchmarks/learner_factors.py gate_replay)
  gate_pairing: 'replay'
  policy_kwargs: "dict(ortho_init=False, activation_fn=nn.ReLU, lstm_hidden_size=64, net_arch=dict(pi=[64], vf=[64]))"
sb3_core/CartPoleNoVel-v0:
  <<: *cartpole
  # Two pair slots of four (four of the eight envs run scored episodes): with every slot a window's candidate,
  # frozen for up to 16 updates while its 500-step episodes run, acted 74% of the learner's steps, and two seeds of
  # five stayed below 500; with two slots all five reach 500, as without the gate (benchmarks/gate_staleness.py,
  # learner_factors.py gate_replay_pair_slots_2, chosen on seeds 1-5). Under the shift two slots failed: 245.4 /
  # 60.6 / 120.9 against 324.7 / 281.4 / 286.2, so the shifted ids keep every slot
  gate_pair_slots: 2
sb3_core/CartPoleNoVel-Shift-Mild-v0: *cartpole
sb3_core/CartPoleNoVel-Shift-Severe-v0: *cartpole
sb3_core/CartPoleNoVel-Shift-CoShift-v0: *cartpole

# MetaWorld v3 tasks (500-step episodes), nominal and shifted; the same block for the ten tasks.
sb3_core/MetaWorld-reach-v3-Nominal-v0: &metaworld
  # MlpGruPolicy: the paper's 2 x 128 GRU with 2 x 256 heads; 2 pair slots, so a decision every two windows
  n_timesteps: !!float 1e6
  policy: 'MlpGruPolicy'
  n_envs: 4
  n_steps: 512
  batch_size: 256
  gamma: 0.99
  gae_lambda: 0.95
  learning_rate: !!float 3e-4
  normalize: true
  n_epochs: 10
  clip_range: 0.2
  target_kl: 0.05
  chunk_len: 32
  cvar_alpha: 0.4
  cvar_lambda: 0.95
  uncertainty_coef: 0.05
  gate_mode: 'paired'
  gate_profile: 'default'
  gate_kwargs: {n_seeds: 4, threshold_rule: anchored, z_yellow: 1.0, z_green: 0.0}
  gate_final_decision: true
  # Each side of a pair draws its own action noise (the matched reset seed stays): with 4 envs, 2 slots and
  # 500-step episodes nearly every step is a pair's, and with common noise each rollout held two near-duplicate
  # episodes per start. Moderate shift, 200k steps, 3 seeds, worst seed: reach 3646 (common noise 3085),
  # button-press 3768 (2334, 2 seeds), faucet-open 4490 (2206, 2 seeds); the separate gate's 3328, 3710, 4646
  # (benchmarks/sweeps/metaworld_gate_own_noise.yml against metaworld_gate.yml)
  gate_common_noise: false
  pivot_factor: 0.8
  pivot_min_scale: 0.5
  monitor_mode: 'keep'
  # The next candidate is the working actor 3 updates after the last decision: two rollouts of every three hold no
  # pairs, so the working actor acts most training steps (with gate_every 1, 61% of faucet-open's first 16k steps
  # were theta_k's or a frozen candidate's). Moderate shift, 300k steps, mean / worst seed / CVaR_40 of gate_every
  # 3 against 1: faucet-open (5 seeds) 4666 / 4534 / 4600 against 4588 / 4285 / 4463, button-press (seeds 0-2)
  # 4035 / 3548 / 3892 against 3897 / 3614 / 3663, reach (seeds 0-2) 3590 / 3491 / 3540 against 3626 / 3498 / 3586
  # (benchmarks/sweeps/metaworld_300k_every_3*.yml against the core runs of metaworld_300k)
  gate_every: 3
  # theta_k and the frozen candidate act the first 200 steps of a pair's 500-step episodes (windows not cut), the
  # working actor the rest: its share of button-press's first 49k steps rises from 51% to 81%. The first 200 steps'
  # return tracks the whole episode's (r = 0.93 over nine kept policies, benchmarks/scoring_horizon.py). Moderate
  # shift, 300k steps, 5 seeds, mean / worst seed / CVaR_40 against whole episodes: button-press 4143 / 3951 / 3977
  # against 3713 / 3006 / 3230, faucet-open 4709 / 4655 / 4685 against 4666 / 4534 / 4600, reach 3617 / 3388 / 3478
  # against 3550 / 3402 / 3447 (benchmarks/sweeps/metaworld_300k_horizon_200.yml)
  gate_horizon: 200
sb3_core/MetaWorld-reach-v3-Shift-v0: *metaworld
sb3_core/MetaWorld-reach-v3-Shift-Mild-v0: *metaworld
sb3_core/MetaWorld-reach-v3-Shift-Severe-v0: *metaworld
sb3_core/MetaWorld-reach-v3-Shift-CoShift-v0: *metaworld
sb3_core/MetaWorld-push-v3-Nominal-v0: *metaworld
sb3_core/MetaWorld-push-v3-Shift-v0: *metaworld
sb3_core/MetaWorld-push-v3-Shift-Mild-v0: *metaworld
sb3_core/MetaWorld-push-v3-Shift-Severe-v0: *metaworld
sb3_core/MetaWorld-push-v3-Shift-CoShift-v0: *metaworld
sb3_core/MetaWorld-button-press-v3-Nominal-v0: *metaworld
sb3_core/MetaWorld-button-press-v3-Shift-v0: *metaworld
sb3_core/MetaWorld-button-press-v3-Shift-Mild-v0: *metaworld
sb3_core/MetaWorld-button-press-v3-Shift-Severe-v0: *metaworld
sb3_core/MetaWorld-button-press-v3-Shift-CoShift-v0: *metaworld
sb3_core/MetaWorld-button-press-topdown-v3-Nominal-v0: *metaworld
sb3_core/MetaWorld-button-press-topdown-v3-Shift-v0: *metaworld
sb3_core/MetaWorld-button-press-topdown-v3-Shift-Mild-v0: *metaworld
sb3_core/MetaWorld-button-press-topdown-v3-Shift-Severe-v0: *metaworld
sb3_core/MetaWorld-button-press-topdown-v3-Shift-CoShift-v0: *metaworld
sb3_core/MetaWorld-faucet-open-v3-Nominal-v0: *metaworld
sb3_core/MetaWorld-faucet-open-v3-Shift-v0: *metaworld
sb3_core/MetaWorld-faucet-open-v3-Shift-Mild-v0: *metaworld
sb3_core/MetaWorld-faucet-open-v3-Shift-Severe-v0: *metaworld
sb3_core/MetaWorld-faucet-open-v3-Shift-CoShift-v0: *metaworld
sb3_core/MetaWorld-hammer-v3-Nominal-v0: *metaworld
sb3_core/MetaWorld-hammer-v3-Shift-v0: *metaworld
sb3_core/MetaWorld-hammer-v3-Shift-Mild-v0: *metaworld
sb3_core/MetaWorld-hammer-v3-Shift-Severe-v0: *metaworld
sb3_core/MetaWorld-hammer-v3-Shift-CoShift-v0: *metaworld
sb3_core/MetaWorld-pick-place-v3-Nominal-v0: *metaworld
sb3_core/MetaWorld-pick-place-v3-Shift-v0: *metaworld
sb3_core/MetaWorld-pick-place-v3-Shift-Mild-v0: *metaworld
sb3_core/MetaWorld-pick-place-v3-Shift-Severe-v0: *metaworld
sb3_core/MetaWorld-pick-place-v3-Shift-CoShift-v0: *metaworld
sb3_core/MetaWorld-soccer-v3-Nominal-v0: *metaworld
sb3_core/MetaWorld-soccer-v3-Shift-v0: *metaworld
sb3_core/MetaWorld-soccer-v3-Shift-Mild-v0: *metaworld
sb3_core/MetaWorld-soccer-v3-Shift-Severe-v0: *metaworld
sb3_core/MetaWorld-soccer-v3-Shift-CoShift-v0: *metaworld
sb3_core/MetaWorld-peg-insert-side-v3-Nominal-v0: *metaworld
sb3_core/MetaWorld-peg-insert-side-v3-Shift-v0: *metaworld
sb3_core/MetaWorld-peg-insert-side-v3-Shift-Mild-v0: *metaworld
sb3_core/MetaWorld-peg-insert-side-v3-Shift-Severe-v0: *metaworld
sb3_core/MetaWorld-peg-insert-side-v3-Shift-CoShift-v0: *metaworld
sb3_core/MetaWorld-push-wall-v3-Nominal-v0: *metaworld
sb3_core/MetaWorld-push-wall-v3-Shift-v0: *metaworld
sb3_core/MetaWorld-push-wall-v3-Shift-Mild-v0: *metaworld
sb3_core/MetaWorld-push-wall-v3-Shift-Severe-v0: *metaworld
sb3_core/MetaWorld-push-wall-v3-Shift-CoShift-v0: *metaworld
