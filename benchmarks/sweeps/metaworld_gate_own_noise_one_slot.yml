# faucet-open-v3, the one task where the own-noise gate (CORE's MetaWorld block) ends below the separate gate's
# floor, with one pair slot of two: two of the four envs always act with the working actor. With two slots and
# 500-step episodes theta_k or a frozen candidate acts nearly every step, and the own-noise run that fell short
# (seed 1, 4490) was held back by its learner, not by a decision. Exploratory: one task, chosen because it failed.
#   python -m sb3_core.evidence sweep benchmarks/sweeps/metaworld_gate_own_noise_one_slot.yml --out benchmarks/results/metaworld_gate_own_noise_one_slot --workers 2
suite: metaworld-subset
name: metaworld-gate-own-noise-one-slot
tasks: [sb3_core/MetaWorld-faucet-open-v3-Shift-v0]
methods: [core]
seeds: 3
budget: 200000
overrides:
  core: {gate_pair_slots: 1}
