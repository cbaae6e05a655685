suite: fast-cartpole
methods:
- core
- core_no_gate
- core_separate_gate
- core_no_robust
- core_no_history
- core_no_history_no_gate
- ppo_cvar
- trpo_u
- recurrent_ppo
- ppo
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
budget: 300000
tasks:
- sb3_core/CartPoleNoVel-Shift-v0
presets:
- nominal
- mild
- moderate
- severe
- co-shift
eval_seeds: 20
hyperparams: hyperparams/tuned
overrides: {}
checkpoint_every: 10
name: fast-cartpole-tuned-300k
