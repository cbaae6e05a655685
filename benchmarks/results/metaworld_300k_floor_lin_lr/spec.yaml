suite: metaworld-subset
methods:
- core
- core_separate_gate
- core_no_gate
seeds:
- 3
- 0
- 2
- 1
- 4
budget: 300000
tasks:
- sb3_core/MetaWorld-faucet-open-v3-Shift-v0
presets:
- nominal
- moderate
- severe
eval_seeds: 30
hyperparams: null
overrides:
  core:
    learning_rate: lin_3e-4
  core_separate_gate:
    learning_rate: lin_3e-4
  core_no_gate:
    learning_rate: lin_3e-4
checkpoint_every: 10
name: metaworld-300k-floor-lin-lr
