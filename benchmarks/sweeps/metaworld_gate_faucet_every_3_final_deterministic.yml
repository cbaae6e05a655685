# faucet-open-v3, seed 1, gate_every 3 with a 12-pair final decision whose pairs act deterministically
# (gate_final_deterministic), as the held-out evaluation does. The training is that of
# metaworld_gate_faucet_every_3.yml up to the final decision; there, on 12 pairs of the training noise, the final
# decision credibly rolled back the last update. The separate gate, which keeps the floor here, judges
# deterministic episodes. A screen on the failing seed, chosen after the failure.
#   python -m sb3_core.evidence sweep benchmarks/sweeps/metaworld_gate_faucet_every_3_final_deterministic.yml --out benchmarks/results/metaworld_gate_faucet_every_3_final_deterministic --workers 2
suite: metaworld-subset
name: metaworld-gate-faucet-every-3-final-deterministic
tasks: [sb3_core/MetaWorld-faucet-open-v3-Shift-v0]
methods: [core]
seeds: [1]
budget: 200000
overrides:
  core: {gate_common_noise: false, gate_every: 3, gate_final_pairs: 12, gate_final_deterministic: true}
