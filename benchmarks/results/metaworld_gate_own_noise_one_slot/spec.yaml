suite: metaworld-subset
methods:
- core
seeds:
- 0
- 1
- 2
budget: 200000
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
    gate_pair_slots: 1
checkpoint_every: 10
name: metaworld-gate-own-noise-one-slot
