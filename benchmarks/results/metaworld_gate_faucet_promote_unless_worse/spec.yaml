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
    gate_common_noise: false
    gate_kwargs:
      n_seeds: 4
      threshold_rule: anchored
      z_yellow: 1.0
      z_green: -1.0
checkpoint_every: 10
name: metaworld-gate-faucet-promote-unless-worse
