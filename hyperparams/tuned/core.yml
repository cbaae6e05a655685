# The best trial of each lane's study (benchmarks/tune.py; journals in benchmarks/results/tuning):
# the entry of hyperparams/core.yml with the trial's parameters.
sb3_core/PendulumNoVel-Shift-v0:
  n_timesteps: 100000.0
  policy: MlpLstmPolicy
  normalize: true
  n_envs: 4
  n_steps: 128
  batch_size: 128
  gamma: 0.9355686091357663
  gae_lambda: 0.936366775764053
  learning_rate: 0.0015673890647376057
  n_epochs: 10
  clip_range: 0.1
  ent_coef: 0.0
  use_sde: true
  target_kl: 0.034073220302475365
  chunk_len: 16
  cvar_alpha: 0.5159497752394617
  cvar_lambda: 0.8720546003069363
  uncertainty_coef: 0.010041616454299351
  gate_mode: paired
  gate_profile: default
  gate_kwargs:
    n_seeds: 2
    threshold_rule: anchored
    z_green: 1.0659510070506806
    z_yellow: 1.780707320264201
  gate_final_decision: true
  policy_kwargs: dict(net_arch=dict(pi=[64], vf=[64]), activation_fn=nn.ReLU, lstm_hidden_size=32,
    n_ensemble=5)
  sde_sample_freq: 4
  gate_common_noise: false
  max_grad_norm: 1.4536362757309824
  gate_every: 2
  gate_seed_refresh: always
  monitor_mode: blend
  rollback_mode: keep
  train_on_incumbent: true
  blend_coef: 0.48415090111044173
sb3_core/CartPoleNoVel-Shift-v0:
  n_timesteps: 100000.0
  policy: MlpLstmPolicy
  normalize: true
  n_envs: 8
  n_steps: 64
  batch_size: 64
  gamma: 0.9987978751205191
  gae_lambda: 0.930346790635502
  learning_rate: 0.0009664263542176251
  n_epochs: 5
  clip_range: 0.3
  ent_coef: 0.0
  target_kl: 0.08849916414758512
  chunk_len: 16
  cvar_alpha: 0.7711441623748597
  cvar_lambda: 1.4200980947088768
  uncertainty_coef: 0.1196809975157107
  gate_mode: paired
  gate_profile: default
  gate_kwargs:
    n_seeds: 8
    threshold_rule: anchored
    z_green: 0.9891259205299818
    z_yellow: 1.6514116529967013
  gate_final_decision: true
  gate_pairing: replay
  policy_kwargs: dict(net_arch=dict(pi=[256, 256], vf=[256, 256]), activation_fn=nn.Tanh,
    lstm_hidden_size=128, n_ensemble=3)
  max_grad_norm: 1.92117185973649
  gate_every: 1
  gate_seed_refresh: promote
  monitor_mode: keep
  rollback_mode: restart
  train_on_incumbent: false
