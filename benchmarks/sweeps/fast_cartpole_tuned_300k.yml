# fast_cartpole_tuned.yml at three times the budget: every method and ablation at the same tuned entries
# (hyperparams/tuned/, tuned at 100k), 10 seeds x 300k env steps (gate steps included), scored on 20 held-out
# matched seeds under the five presets. At 100k the best methods' training curves still rise; this suite asks
# the paper's question at a budget where they have flattened (docs/results.md says whether they have).
# The settings this budget adopts after it (three changes to CORE's entry, the rate annealed for its partners)
# run as fast_cartpole_tuned_adopted_300k.yml and the screens' specs it names.
#   python -m sb3_core.evidence sweep benchmarks/sweeps/fast_cartpole_tuned_300k.yml --out benchmarks/results/fast_cartpole_tuned_300k --workers 2
#   python -m sb3_core.evidence report benchmarks/results/fast_cartpole_tuned_300k
suite: fast-cartpole
name: fast-cartpole-tuned-300k
seeds: 10
budget: 300000
hyperparams: ../../hyperparams/tuned
