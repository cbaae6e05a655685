# Both screens of the 300k CartPole suite at once: CORE's tuned rate annealed linearly to zero and
# gate_replay_limit: 1, everything else the suite's; seeds 0-4 first, then 5-9 to confirm them. With the annealed rate alone no gate ends above CORE
# (453 / 416 / 424 against 432 / 409 / 414), and CORE's final decision kept a theta_k promoted in the first half of
# the run on two seeds of five: the record that holds the gate late at a constant rate may hold it here too, while
# the learner's late steps are small. Does a record re-measured after each failed candidate let CORE follow its
# settling learner?
# Seeds 10-19 (added after the adopted suite): gate_every 3 was chosen as the best of four screens on seeds 0-9, and
# its lift over this spec's candidate every update is measured only there (+4 / +58 / +20). The rule, set before
# these runs: the lift is confirmed if on seeds 10-19 gate_every 3's runs are above these in the worst seed and
# CVaR_40; otherwise why fewer candidates help has nothing to explain.
#   python -m sb3_core.evidence sweep benchmarks/sweeps/fast_cartpole_tuned_300k_lin_lr_replay_limit.yml --out benchmarks/results/fast_cartpole_tuned_300k_lin_lr_replay_limit --workers 2
suite: fast-cartpole
name: fast-cartpole-tuned-300k-lin-lr-replay-limit
methods: [core]
seeds: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16, 17, 18, 19]
budget: 300000
hyperparams: ../../hyperparams/tuned
overrides:
  core: {learning_rate: lin_0.0009664263542176251, gate_replay_limit: 1}
