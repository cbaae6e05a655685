# The combined screen (fast_cartpole_tuned_300k_lin_lr_replay_limit.yml) with one setting more:
# rollback_mode: keep, the package's default, where CORE's tuned CartPole entry has restart. Late in a 300k run
# half the decisions roll back, and each reloads theta_k into the working actor, while the pivot (0.8 per
# rollback, floor 0.5) halves its rate and trust region: the learner is sent back to a policy a lucky record
# holds, and with smaller steps. With keep the working actor learns on and only the committed policy stays
# theta_k; the final decision judges it on fresh live pairs. Seeds 0-9, paired by seed with the combined screen.
#   python -m sb3_core.evidence sweep benchmarks/sweeps/fast_cartpole_tuned_300k_lin_lr_replay_limit_keep.yml --out benchmarks/results/fast_cartpole_tuned_300k_lin_lr_replay_limit_keep --workers 2
suite: fast-cartpole
name: fast-cartpole-tuned-300k-lin-lr-replay-limit-keep
methods: [core]
seeds: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9]
budget: 300000
hyperparams: ../../hyperparams/tuned
overrides:
  core: {learning_rate: lin_0.0009664263542176251, gate_replay_limit: 1, rollback_mode: keep}
