# fast_tuned.yml (the shifted pendulum) at three times the budget: every method and ablation at the same tuned
# entries (hyperparams/tuned/, tuned at 100k), 10 seeds x 300k env steps (gate steps included), scored on 20
# held-out matched seeds under the five presets. At 100k every method's training curve still rises
# (benchmarks/results/fast_tuned/late_rise.md); this suite asks the paper's question where they have flattened,
# if 300k is enough (its late_rise.md says). About 2.4 h of one core per seed for all ten methods, so it runs
# over several sessions: the verdict's methods first (CORE, no gate, PPO-CVaR), then the rest, each resumed from
# its checkpoints:
#   python -m sb3_core.evidence sweep benchmarks/sweeps/fast_pendulum_tuned_300k.yml --out benchmarks/results/fast_pendulum_tuned_300k --workers 2 --methods core core_no_gate ppo_cvar
#   python -m sb3_core.evidence sweep benchmarks/sweeps/fast_pendulum_tuned_300k.yml --out benchmarks/results/fast_pendulum_tuned_300k --workers 2
suite: fast
name: fast-pendulum-tuned-300k
seeds: 10
budget: 300000
hyperparams: ../../hyperparams/tuned
