trials: 20
timesteps: 100000
evaluations: 4
eval_episodes: 10
seed: 0
