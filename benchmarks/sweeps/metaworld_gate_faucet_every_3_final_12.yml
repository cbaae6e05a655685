# faucet-open-v3, seed 1, the own-noise gate with gate_every 3 (its training episodes kept level with no gate's on
# this seed) and a final decision on 12 pairs rather than 4 (gate_final_pairs: 6 windows of the 2 slots, 12,000 env
# steps, 6% of the budget, within gate_final_budget's 10%). With gate_every 3 the final decision rolled back on four
# pairs of bimodal episodes (success near 4700, miss near 1500) and the run ended on a policy that misses 2 of 10
# held-out seeds. A screen on the failing seed, chosen after the failure.
#   python -m sb3_core.evidence sweep benchmarks/sweeps/metaworld_gate_faucet_every_3_final_12.yml --out benchmarks/results/metaworld_gate_faucet_every_3_final_12 --workers 2
suite: metaworld-subset
name: metaworld-gate-faucet-every-3-final-12
tasks: [sb3_core/MetaWorld-faucet-open-v3-Shift-v0]
methods: [core]
seeds: [1]
budget: 200000
overrides:
  core: {gate_common_noise: false, gate_every: 3, gate_final_pairs: 12}
