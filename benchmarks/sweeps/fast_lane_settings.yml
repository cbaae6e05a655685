# CORE and its no-gate ablation on the shifted pendulum at the hand-set lane settings of hyperparams/core.yml
# (RL-Zoo's tuned ppo_lstm entry with gSDE, a trust region of 0.2, each side of a pair its own noise), beside
# fast_tuned.yml's tuned settings: 10 seeds x 100k env steps, the same 20 held-out matched seeds.
#   python -m sb3_core.evidence sweep benchmarks/sweeps/fast_lane_settings.yml --out benchmarks/results/fast_lane_settings --workers 2
suite: fast
name: fast-lane-settings
methods: [core, core_no_gate]
seeds: 10
budget: 100000
