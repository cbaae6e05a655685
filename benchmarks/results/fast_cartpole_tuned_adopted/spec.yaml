suite: fast-cartpole
methods:
- core
- core_no_gate
- ppo_cvar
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
  core_no_gate:
    learning_rate: lin_0.0009664263542176251
  ppo_cvar:
    learning_rate: lin_0.00036298328033752727
checkpoint_every: 10
name: fast-cartpole-tuned-adopted
