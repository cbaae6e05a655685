suite: metaworld-subset
methods:
- core
seeds:
- 0
- 1
- 2
- 3
- 4
budget: 300000
tasks:
- sb3_core/MetaWorld-button-press-v3-Shift-v0
- sb3_core/MetaWorld-faucet-open-v3-Shift-v0
- sb3_core/MetaWorld-reach-v3-Shift-v0
presets:
- nominal
- moderate
- severe
eval_seeds: 10
hyperparams: null
overrides:
  core:
    gate_horizon: 200
checkpoint_every: 10
name: metaworld-300k-horizon-200
