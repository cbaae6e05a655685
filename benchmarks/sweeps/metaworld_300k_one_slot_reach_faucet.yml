# metaworld_300k_one_slot.yml's variant (the MetaWorld block with one pair slot, gate_pair_slots: 1) on the other
# two tasks of the subset, so that it is judged on all three against the same partners: the no-gate and
# separate-gate runs of benchmarks/results/metaworld_300k, and the block's own runs (gate_every 3, two slots) of
# metaworld_300k_every_3 and metaworld_300k_every_3_faucet.
#   python -m sb3_core.evidence sweep benchmarks/sweeps/metaworld_300k_one_slot_reach_faucet.yml --out benchmarks/results/metaworld_300k_one_slot_reach_faucet --workers 2
suite: metaworld-subset
name: metaworld-300k-one-slot-reach-faucet
methods: [core]
seeds: [0, 1, 2, 3, 4]
tasks: [sb3_core/MetaWorld-faucet-open-v3-Shift-v0, sb3_core/MetaWorld-reach-v3-Shift-v0]
budget: 300000
overrides:
  core: {gate_pair_slots: 1}
