# CORE and its no-gate ablation on shifted CartPole at the hand-set lane settings of hyperparams/core.yml (RL-Zoo's
# tuned ppo_lstm entry, the incumbent's side replayed), beside fast_cartpole_tuned.yml: 10 seeds x 100k env steps,
# the same 20 held-out matched seeds.
#   python -m sb3_core.evidence sweep benchmarks/sweeps/fast_cartpole_lane_settings.yml --out benchmarks/results/fast_cartpole_lane_settings --workers 2
suite: fast-cartpole
name: fast-cartpole-lane-settings
methods: [core, core_no_gate]
seeds: 10
budget: 100000
