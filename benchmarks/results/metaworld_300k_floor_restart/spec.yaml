suite: metaworld-subset
methods:
- core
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
    rollback_mode: restart
checkpoint_every: 10
name: metaworld-300k-floor-restart
