# The learner's lag on MetaWorld at 300k (issue 11). On button-press CORE's gated learner trails its no-gate
# ablation from the first 25k steps (training episodes at 100k: 757-885 against 1224-1872, seeds 0-2 of
# metaworld_300k) and ends 300 below it in mean. With 4 envs, 2 pair slots and 500-step episodes nearly every
# training step is acted by theta_k or a frozen candidate; faucet-open seed 1's traces at 200k put half the lag
# on that data, and gate_every 3 (the next candidate is the working actor 3 updates after the last decision, the
# rollouts in between acted by the working actor alone) removed it in training there. This screen runs CORE's
# block with gate_every 3 on reach and button-press at 300k; its no-gate and separate-gate partners are the runs
# of benchmarks/results/metaworld_300k (the same held-out matched seeds). Seeds 0-2 were the screen; seeds 3-4
# extend it to the five seeds of the floor comparison.
#   python -m sb3_core.evidence sweep benchmarks/sweeps/metaworld_300k_every_3.yml --out benchmarks/results/metaworld_300k_every_3 --workers 2
suite: metaworld-subset
name: metaworld-300k-every-3
methods: [core]
seeds: [0, 1, 2, 3, 4]
tasks: [sb3_core/MetaWorld-button-press-v3-Shift-v0, sb3_core/MetaWorld-reach-v3-Shift-v0]
budget: 300000
overrides:
  core: {gate_every: 3}
