# CORE's settings for the 300k CartPole suite: its tuned entry (hyperparams/tuned/, tuned at 100k) with three
# changes found by screens at 300k (docs/results.md, "Shifted CartPole, tuned settings, 300k steps") and confirmed
# on fresh seeds 10-19: the learning rate annealed linearly to zero, gate_replay_limit 1 and gate_every 3. A
# change that helps CORE is fair evidence only if the methods it is judged against get it too: every ablation of
# CORE gets the same three where they apply (the no-gate ones the rate alone; the separate gate the rate and its
# own gate settings, which define that ablation: replay pairs are the paired gate's), and PPO-CVaR its own tuned
# rate annealed. TRPO-U (its step is bounded by its KL), RecurrentPPO and PPO (their entries anneal
# already) keep the suite's entries, so their runs are fast_cartpole_tuned_300k's.
# CORE, no gate and PPO-CVaR at these settings ran as the screens' specs (fast_cartpole_tuned_300k_lin_lr_replay_limit_every_3.yml,
# fast_cartpole_tuned_300k_lin_lr_partners.yml, seeds 0-19); this spec runs the rest, seeds 0-9.
#   python -m sb3_core.evidence sweep benchmarks/sweeps/fast_cartpole_tuned_adopted_300k.yml --out benchmarks/results/fast_cartpole_tuned_adopted_300k --workers 2
suite: fast-cartpole
name: fast-cartpole-tuned-adopted-300k
methods: [core_no_history, core_no_history_no_gate, core_no_robust, core_separate_gate]
seeds: 10
budget: 300000
hyperparams: ../../hyperparams/tuned
overrides:
  core_no_history: {learning_rate: lin_0.0009664263542176251, gate_replay_limit: 1, gate_every: 3}
  core_no_history_no_gate: {learning_rate: lin_0.0009664263542176251}
  core_no_robust: {learning_rate: lin_0.0009664263542176251, gate_replay_limit: 1, gate_every: 3}
  core_separate_gate: {learning_rate: lin_0.0009664263542176251}
