# Issue 14's fast suite on the shifted pendulum: every method and ablation at the settings tuned with one budget
# (benchmarks/tune.py: RL-Zoo -optimize, 20 trials x 100k steps for CORE, PPO-CVaR and TRPO-U; PPO and
# RecurrentPPO at RL-Zoo's tuned entries, copied into hyperparams/tuned/), 10 seeds x 100k env steps (gate steps
# included), scored on 20 held-out matched seeds under the five presets (moderate is the headline). CORE's
# ablations take CORE's tuned entry with their switch. fast_lane_settings.yml runs CORE, its no-gate ablation,
# PPO-CVaR, TRPO-U and RecurrentPPO at the hand-set lane settings of hyperparams/ beside it.
#   python -m sb3_core.evidence sweep benchmarks/sweeps/fast_tuned.yml --out benchmarks/results/fast_tuned --workers 2
#   python -m sb3_core.evidence report benchmarks/results/fast_tuned
suite: fast
name: fast-tuned
seeds: 10
budget: 100000
hyperparams: ../../hyperparams/tuned
