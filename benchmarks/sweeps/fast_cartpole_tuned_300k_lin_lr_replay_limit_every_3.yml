# The combined screen (fast_cartpole_tuned_300k_lin_lr_replay_limit.yml) with one setting more: gate_every 3, a
# candidate every third update (MetaWorld's adopted block has it). Counted on the combined screen's seed 6
# (benchmarks/gate_staleness.py --task ... --hyperparams hyperparams/tuned), the working actor acted 48.6% of its
# training steps, a frozen candidate 36.0% and theta_k 15.5% (steps the actor does not train on, with
# train_on_incumbent false); its no-gate ablation's learner acts all of them. Between candidates the working actor
# acts in every env. Seeds 0-9, paired by seed with the combined screen; then 10-19, fresh seeds to confirm the
# best of four screens on 0-9 (they did: the 300k suite adopts the three changes, fast_cartpole_tuned_adopted_300k.yml).
#   python -m sb3_core.evidence sweep benchmarks/sweeps/fast_cartpole_tuned_300k_lin_lr_replay_limit_every_3.yml --out benchmarks/results/fast_cartpole_tuned_300k_lin_lr_replay_limit_every_3 --workers 2
suite: fast-cartpole
name: fast-cartpole-tuned-300k-lin-lr-replay-limit-every-3
methods: [core]
seeds: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16, 17, 18, 19]
budget: 300000
hyperparams: ../../hyperparams/tuned
overrides:
  core: {learning_rate: lin_0.0009664263542176251, gate_replay_limit: 1, gate_every: 3}
