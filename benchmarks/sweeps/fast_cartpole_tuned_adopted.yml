# fast_cartpole_tuned_adopted_300k.yml's settings at the 100k budget the entries were tuned at: CORE with the
# three changes adopted at 300k (the rate annealed linearly to zero, gate_replay_limit 1, gate_every 3), its
# no-gate ablation and PPO-CVaR with their rates annealed, 10 seeds x 100k steps. At 100k gate_replay_limit 1
# alone lowered every figure (fast_cartpole_tuned_replay_limit.yml); does the adopted set cost at this budget?
# The other methods' runs are fast_cartpole_tuned's. CORE's runs ran again once the final decision's steps were
# reserved within the budget (before, they ran after it: 6.7% more env steps than the others' runs).
#   python -m sb3_core.evidence sweep benchmarks/sweeps/fast_cartpole_tuned_adopted.yml --out benchmarks/results/fast_cartpole_tuned_adopted --workers 2
suite: fast-cartpole
name: fast-cartpole-tuned-adopted
methods: [core, core_no_gate, ppo_cvar]
seeds: 10
budget: 100000
hyperparams: ../../hyperparams/tuned
overrides:
  core: {learning_rate: lin_0.0009664263542176251, gate_replay_limit: 1, gate_every: 3}
  core_no_gate: {learning_rate: lin_0.0009664263542176251}
  ppo_cvar: {learning_rate: lin_0.00036298328033752727}
