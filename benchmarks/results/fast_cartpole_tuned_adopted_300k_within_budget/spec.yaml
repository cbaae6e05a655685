suite: fast-cartpole
methods:
- core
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
overrides:
  core:
    learning_rate: lin_0.0009664263542176251
    gate_replay_limit: 1
    gate_every: 3
checkpoint_every: 10
name: fast-cartpole-tuned-adopted-300k-within-budget
