# The best trial of each lane's study (benchmarks/tune.py; journals in benchmarks/results/tuning):
# the entry of hyperparams/ppo_cvar.yml with the trial's parameters.
sb3_core/PendulumNoVel-Shift-v0:
  n_timesteps: 100000.0
  policy: MlpLstmPolicy
  normalize: true
  n_envs: 4
  n_steps: 128
  batch_size: 128
  gamma: 0.9126113084122023
  gae_lambda: 0.9968918127261642
  learning_rate: 8.775450135064962e-05
  n_epochs: 10
  clip_range: 0.2
  ent_coef: 1.5037342779046582e-07
  use_sde: true
  sde_sample_freq: 4
  chunk_len: 32
  cvar_alpha: 0.12527626216575966
  cvar_lambda: 0.39779818365899833
  policy_kwargs: dict(net_arch=dict(pi=[64, 64], vf=[64, 64]), activation_fn=nn.Tanh,
    lstm_hidden_size=128, n_ensemble=3)
  max_grad_norm: 1.643414464409877
sb3_core/CartPoleNoVel-Shift-v0:
  n_timesteps: 100000.0
  policy: MlpLstmPolicy
  normalize: true
  n_envs: 8
  n_steps: 128
  batch_size: 128
  gamma: 0.9996195453926111
  gae_lambda: 0.9809926416887228
  learning_rate: 0.00036298328033752727
  n_epochs: 3
  clip_range: 0.3
  ent_coef: 1.2401127392444192e-08
  chunk_len: 32
  cvar_alpha: 0.2726439818153495
  cvar_lambda: 1.2335567140033152
  policy_kwargs: dict(net_arch=dict(pi=[64, 64], vf=[64, 64]), activation_fn=nn.Tanh,
    lstm_hidden_size=128, n_ensemble=5)
  max_grad_norm: 1.1919395255103473
