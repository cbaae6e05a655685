# metaworld_300k_every_3.yml's screen on faucet-open, where the block's paired gate ends below the separate gate
# at 300k (seed 3: 4285): CORE's block with gate_every 3, 5 seeds at 300k, the failing seeds first. Its no-gate
# and separate-gate partners are the runs of benchmarks/results/metaworld_300k (the same held-out matched seeds).
#   python -m sb3_core.evidence sweep benchmarks/sweeps/metaworld_300k_every_3_faucet.yml --out benchmarks/results/metaworld_300k_every_3_faucet --workers 2
suite: metaworld-subset
name: metaworld-300k-every-3-faucet
methods: [core]
seeds: [3, 1, 0, 2, 4]
tasks: [sb3_core/MetaWorld-faucet-open-v3-Shift-v0]
budget: 300000
overrides:
  core: {gate_every: 3}
