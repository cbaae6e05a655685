# The best trial of each lane's study (benchmarks/tune.py; journals in benchmarks/results/tuning):
# the entry of hyperparams/trpo_u.yml with the trial's parameters.
sb3_core/PendulumNoVel-Shift-v0:
  n_timesteps: 100000.0
  policy: MlpLstmPolicy
  normalize: true
  n_envs: 4
  n_steps: 256
  batch_size: 128
  gamma: 0.9227295295853515
  gae_lambda: 0.9985988935945502
  learning_rate: 4.4357915397838404e-05
  n_critic_updates: 14
  cg_max_steps: 28
  target_kl: 0.00493465547209382
  use_sde: true
  sde_sample_freq: 4
  chunk_len: 32
  uncertainty_coef: 0.02861485717209391
  cvar_alpha: 0.9272075200220188
  cvar_lambda: 0.46530106587152115
  policy_kwargs: dict(net_arch=dict(pi=[256, 256], vf=[256, 256]), activation_fn=nn.Tanh,
    lstm_hidden_size=32, n_ensemble=5)
  max_grad_norm: 1.3809378241141768
sb3_core/CartPoleNoVel-Shift-v0:
  n_timesteps: 100000.0
  policy: MlpLstmPolicy
  normalize: true
  n_envs: 8
  n_steps: 256
  batch_size: 32
  gamma: 0.9947158425876161
  gae_lambda: 0.9797510904834279
  learning_rate: 0.00033954641926887947
  n_critic_updates: 16
  cg_max_steps: 28
  target_kl: 0.0054340513757048575
  chunk_len: 32
  uncertainty_coef: 0.015010195862693821
  cvar_alpha: 0.8973271872648885
  cvar_lambda: 0.8061939890460857
  policy_kwargs: dict(net_arch=dict(pi=[256, 256], vf=[256, 256]), activation_fn=nn.ReLU,
    lstm_hidden_size=64, n_ensemble=8)
  max_grad_norm: 1.408575559002871
