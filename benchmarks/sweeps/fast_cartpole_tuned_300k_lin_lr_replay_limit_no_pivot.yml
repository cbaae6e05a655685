# The combined screen (fast_cartpole_tuned_300k_lin_lr_replay_limit.yml) with one setting more: pivot_factor 1,
# no pivot. Each rollback multiplies CORE's learning rate and trust region by 0.8 (floor 0.5, relaxed by 1.25 on
# a promotion), and late in a 300k run the pivot scale sits at its floor: the gated learner then steps half as
# far as its no-gate ablation, whose annealed rate already settles it. With rollback_mode keep instead of restart
# (the _keep screen) its training episodes stayed as far below no gate's. Seeds 0-9, paired by seed with the
# combined screen.
#   python -m sb3_core.evidence sweep benchmarks/sweeps/fast_cartpole_tuned_300k_lin_lr_replay_limit_no_pivot.yml --out benchmarks/results/fast_cartpole_tuned_300k_lin_lr_replay_limit_no_pivot --workers 2
suite: fast-cartpole
name: fast-cartpole-tuned-300k-lin-lr-replay-limit-no-pivot
methods: [core]
seeds: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9]
budget: 300000
hyperparams: ../../hyperparams/tuned
overrides:
  core: {learning_rate: lin_0.0009664263542176251, gate_replay_limit: 1, pivot_factor: 1.0}
