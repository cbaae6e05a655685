# Issue 14's fast suite on shifted CartPole: every method and ablation at the settings tuned with one budget
# (benchmarks/tune.py, 20 trials x 100k steps; PPO and RecurrentPPO at RL-Zoo's tuned entries), 10 seeds x 100k
# env steps (gate steps included), scored on 20 held-out matched seeds under the five presets. The lane's tuned
# entries are in hyperparams/tuned/ (its three studies complete, written by python benchmarks/tune.py write --to
# hyperparams/tuned; benchmarks/results/tuning/summary.md). fast_cartpole_lane_settings.yml
# runs CORE, its no-gate ablation, PPO-CVaR, TRPO-U and RecurrentPPO at the hand-set lane settings beside it.
#   python -m sb3_core.evidence sweep benchmarks/sweeps/fast_cartpole_tuned.yml --out benchmarks/results/fast_cartpole_tuned --workers 2
suite: fast-cartpole
name: fast-cartpole-tuned
seeds: 10
budget: 100000
hyperparams: ../../hyperparams/tuned
