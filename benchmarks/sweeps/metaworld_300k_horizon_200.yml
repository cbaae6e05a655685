# The learner's lag under the MetaWorld block (gate_every 3, two pair slots, issue 11): in the rollouts that hold
# a decision's pairs, theta_k and the frozen candidate act every step of the four envs' 500-step episodes, so
# about half of the training data is theirs, and the gated learner trails its no-gate ablation on button-press
# (benchmarks/results/metaworld_300k_every_3/curves_button-press_seeds_3_4.md). A scoring horizon of 200 steps
# (gate_horizon: 200, windows not cut) has the scored policies act the first 200 steps of each pair episode only;
# the working actor runs the remaining 300, and the next matched reset waits for the episodes' ends, so a decision
# takes as many rollouts as before and the paired share of the data falls from about a half to about a fifth.
# The final decision scores 200-step pairs too (1,600 env steps instead of 4,000). The first 200 steps of a kept
# button-press policy's episodes track their whole return: over nine kept models and ten starts, the
# correlation of the policy means is 0.93 (deterministic) and 0.95 (stochastic), 0.84 and 0.90 at 150 steps.
# Seeds outermost, the three tasks each, from seed 0. The partners are the block's runs of
# metaworld_300k_every_3 and metaworld_300k_every_3_faucet, and the no-gate and separate-gate runs of
# metaworld_300k (the same held-out matched seeds).
# Adopted after the five seeds: hyperparams/core.yml's MetaWorld block now sets gate_horizon 200 (docs/results.md,
# "A 200-step scoring horizon: adopted"), so the override below restates the block.
#   python -m sb3_core.evidence sweep benchmarks/sweeps/metaworld_300k_horizon_200.yml --out benchmarks/results/metaworld_300k_horizon_200 --workers 2
suite: metaworld-subset
name: metaworld-300k-horizon-200
methods: [core]
seeds: [0, 1, 2, 3, 4]
tasks: [sb3_core/MetaWorld-button-press-v3-Shift-v0, sb3_core/MetaWorld-faucet-open-v3-Shift-v0, sb3_core/MetaWorld-reach-v3-Shift-v0]
budget: 300000
overrides:
  core: {gate_horizon: 200}
