suite: fast
methods:
- core
- core_no_gate
- ppo_cvar
- trpo_u
- recurrent_ppo
seeds:
- 0
- 1
- 2
- 3
- 4
- 5
- 6
- 7
- 8
- 9
budget: 100000
tasks:
- sb3_core/PendulumNoVel-Shift-v0
presets:
- nominal
- mild
- moderate
- severe
- co-shift
eval_seeds: 20
hyperparams: null
overrides: {}
checkpoint_every: 10
name: fast-lane-settings
