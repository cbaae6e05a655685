suite: metaworld-subset
methods:
- core
- core_no_gate
- core_separate_gate
seeds:
- 3
- 4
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
    gate_common_noise: false
checkpoint_every: 10
name: metaworld-gate-faucet-seeds-3-4
