# The adopted 300k suite's CORE runs (a screen's, fast_cartpole_tuned_300k_lin_lr_replay_limit_every_3.yml) again,
# with the final decision's steps reserved within the 300k budget. Before, those steps ran after it: a run of a
# paired gate took up to 8,000 env steps more than a gate-free one's (2.5% at 300k on average, 6.7% at 100k).
# CORE runs here at the suite's settings; the gate-free ones and the separate gate (no final decision) keep their
# runs, and so do the gated ablations: no history (its episodes stay short: its final decisions took 384 to 896
# steps, 0.3% at most) and no robust (8,000 steps on 9 runs of 10, 2.7%; not run again for want of time). The
# report joins this folder with theirs.
#   python -m sb3_core.evidence sweep benchmarks/sweeps/fast_cartpole_tuned_adopted_300k_within_budget.yml --out benchmarks/results/fast_cartpole_tuned_adopted_300k_within_budget --workers 2
suite: fast-cartpole
name: fast-cartpole-tuned-adopted-300k-within-budget
methods: [core]
seeds: 10
budget: 300000
hyperparams: ../../hyperparams/tuned
overrides:
  core: {learning_rate: lin_0.0009664263542176251, gate_replay_limit: 1, gate_every: 3}
