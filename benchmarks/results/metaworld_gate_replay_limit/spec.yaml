suite: metaworld-subset
methods:
- core
seeds:
- 0
- 1
budget: 200000
tasks:
- sb3_core/MetaWorld-reach-v3-Shift-v0
- sb3_core/MetaWorld-button-press-v3-Shift-v0
- sb3_core/MetaWorld-faucet-open-v3-Shift-v0
presets:
- nominal
- moderate
- severe
eval_seeds: 10
hyperparams: null
overrides:
  core:
    gate_pairing: replay
    gate_replay_limit: 1
    gate_common_noise: true
checkpoint_every: 10
name: metaworld-gate-replay-limit
