suite: metaworld-subset
methods:
- core
seeds:
- 3
budget: 300000
tasks:
- sb3_core/MetaWorld-faucet-open-v3-Shift-v0
presets:
- nominal
- moderate
- severe
eval_seeds: 10
hyperparams: null
overrides:
  core:
    gate_final_deterministic: true
    gate_final_pairs: 10
checkpoint_every: 10
name: metaworld-gate-faucet-300k-seed3-final-deterministic-10
