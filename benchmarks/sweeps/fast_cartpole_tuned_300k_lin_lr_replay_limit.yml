# Both screens of the 300k CartPole suite at once: CORE's tuned rate annealed linearly to zero and
# gate_replay_limit: 1, everything else the suite's; seeds 0-4 first, then 5-9 to confirm them. With the annealed rate alone no gate ends above CORE
# (453 / 416 / 424 against 432 / 409 / 414), and CORE's final decision kept a theta_k promoted in the first half of
# the run on two seeds of five: the record that holds the gate late at a constant rate may hold it here too, while
# the learner's late steps are small. Does a record re-measured after each failed candidate let CORE follow its
# settling learner?
#   python -m sb3_core.evidence sweep benchmarks/sweeps/fast_cartpole_tuned_300k_lin_lr_replay_limit.yml --out benchmarks/results/fast_cartpole_tuned_300k_lin_lr_replay_limit --workers 2
suite: fast-cartpole
name: fast-cartpole-tuned-300k-lin-lr-replay-limit
methods: [core]
seeds: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9]
budget: 300000
hyperparams: ../../hyperparams/tuned
overrides:
  core: {learning_rate: lin_0.0009664263542176251, gate_replay_limit: 1}
