# fast_cartpole_tuned_300k.yml's CORE with its tuned learning rate annealed linearly to zero
# (lin_9.664263542176251e-4 instead of the constant 9.664263542176251e-4), everything else the same: suite,
# budget, seeds 0-4, the tuned entry, the held-out matched seeds. At a constant rate CORE's gate rolls back about
# half of the last third's decisions, because its late candidates (one update from the incumbent) score below the
# incumbent; RecurrentPPO's rate decays to zero and TRPO-U's steps are bounded by a KL of 0.005. Does a learner
# that settles at the end let the late candidates pass, and lift CORE towards them? A screen of one setting for one
# method, so its figures sit beside the suite's, not in its verdict (that would be tuning CORE more than the rest).
#   python -m sb3_core.evidence sweep benchmarks/sweeps/fast_cartpole_tuned_300k_lin_lr.yml --out benchmarks/results/fast_cartpole_tuned_300k_lin_lr --workers 2
suite: fast-cartpole
name: fast-cartpole-tuned-300k-lin-lr
methods: [core]
seeds: [0, 1, 2, 3, 4]
budget: 300000
hyperparams: ../../hyperparams/tuned
overrides:
  core: {learning_rate: lin_0.0009664263542176251}
