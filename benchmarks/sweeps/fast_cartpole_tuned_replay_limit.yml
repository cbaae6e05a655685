# fast_cartpole_tuned.yml's CORE with gate_replay_limit: 1, everything else its tuned entry, at the suite's 100k
# steps and 10 seeds: the screen of fast_cartpole_tuned_300k_replay_limit.yml at the budget the settings were tuned
# for. There too one record holds the gate late in the run: on 8 of the 10 seeds the record that ends the run was
# first replayed at 41k-76k steps.
#   python -m sb3_core.evidence sweep benchmarks/sweeps/fast_cartpole_tuned_replay_limit.yml --out benchmarks/results/fast_cartpole_tuned_replay_limit --workers 2
suite: fast-cartpole
name: fast-cartpole-tuned-replay-limit
methods: [core]
seeds: 10
budget: 100000
hyperparams: ../../hyperparams/tuned
overrides:
  core: {gate_replay_limit: 1}
