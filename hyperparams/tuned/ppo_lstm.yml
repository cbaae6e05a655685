# RL-Zoo hyperparameters of the zoo's ppo_lstm (sb3_contrib.RecurrentPPO) on the sb3_core ids, which the zoo's own
# ppo_lstm.yml does not cover. `sb3-core-zoo train --algo ppo_lstm --env sb3_core/...` reads this file when no
# --conf-file is given; with the zoo's own script pass `-conf hyperparams/ppo_lstm.yml`.
# Network sizes match core.yml (fast lanes: LSTM 64, heads 64; MetaWorld: 2 x 128 recurrent, heads 2 x 256).

# Fast lane: Pendulum-v1 observing (cos, sin) only; 200-step episodes.
sb3_core/PendulumNoVel-v0: &pendulum
  # RL-Zoo's tuned ppo_lstm settings of PendulumNoVel-v1 (rl_zoo3/hyperparams/ppo_lstm.yml)
  n_timesteps: !!float 1e5
  policy: 'MlpLstmPolicy'
  normalize: true
  n_envs: 4
  n_steps: 1024
  batch_size: 128
  gamma: 0.9
  gae_lambda: 0.95
  learning_rate: !!float 1e-3
  n_epochs: 10
  clip_range: 0.2
  ent_coef: 0.0
  use_sde: true
  sde_sample_freq: 4
  policy_kwargs: "dict(ortho_init=False, activation_fn=nn.ReLU, lstm_hidden_size=64, enable_critic_lstm=True,
    net_arch=dict(pi=[64], vf=[64]))"
sb3_core/PendulumNoVel-Shift-v0: *pendulum
sb3_core/PendulumNoVel-Shift-Mild-v0: *pendulum
sb3_core/PendulumNoVel-Shift-Severe-v0: *pendulum
sb3_core/PendulumNoVel-Shift-CoShift-v0: *pendulum

# Fast lane: CartPole-v1 observing (x, theta) only; 500-step episodes.
sb3_core/CartPoleNoVel-v0: &cartpole
  # RL-Zoo's tuned ppo_lstm settings of CartPoleNoVel-v1 (rl_zoo3/hyperparams/ppo_lstm.yml)
  n_timesteps: !!float 1e5
  policy: 'MlpLstmPolicy'
  normalize: true
  n_envs: 8
  n_steps: 32
  batch_size: 256
  gamma: 0.98
  gae_lambda: 0.8
  learning_rate: lin_0.001
  n_epochs: 20
  clip_range: lin_0.2
  ent_coef: 0.0
  policy_kwargs: "dict(ortho_init=False, activation_fn=nn.ReLU, lstm_hidden_size=64, enable_critic_lstm=True,
    net_arch=dict(pi=[64], vf=[64]))"
sb3_core/CartPoleNoVel-Shift-v0: *cartpole
sb3_core/CartPoleNoVel-Shift-Mild-v0: *cartpole
sb3_core/CartPoleNoVel-Shift-Severe-v0: *cartpole
sb3_core/CartPoleNoVel-Shift-CoShift-v0: *cartpole

# MetaWorld v3 tasks (500-step episodes), nominal and shifted; the same block for the ten tasks.
sb3_core/MetaWorld-reach-v3-Nominal-v0: &metaworld
  n_timesteps: !!float 1e6
  policy: 'MlpLstmPolicy'
  n_envs: 4
  n_steps: 512
  batch_size: 256
  gamma: 0.99
  gae_lambda: 0.95
  learning_rate: !!float 3e-4
  normalize: true
  n_epochs: 10
  clip_range: 0.2
  ent_coef: 0.0
  policy_kwargs: "dict(lstm_hidden_size=128, n_lstm_layers=2, net_arch=dict(pi=[256, 256], vf=[256, 256]), enable_critic_lstm=True)"
sb3_core/MetaWorld-reach-v3-Shift-v0: *metaworld
sb3_core/MetaWorld-reach-v3-Shift-Mild-v0: *metaworld
sb3_core/MetaWorld-reach-v3-Shift-Severe-v0: *metaworld
sb3_core/MetaWorld-reach-v3-Shift-CoShift-v0: *metaworld
sb3_core/MetaWorld-push-v3-Nominal-v0: *metaworld
sb3_core/MetaWorld-push-v3-Shift-v0: *metaworld
sb3_core/MetaWorld-push-v3-Shift-Mild-v0: *metaworld
sb3_core/MetaWorld-push-v3-Shift-Severe-v0: *metaworld
sb3_core/MetaWorld-push-v3-Shift-CoShift-v0: *metaworld
sb3_core/MetaWorld-button-press-v3-Nominal-v0: *metaworld
sb3_core/MetaWorld-button-press-v3-Shift-v0: *metaworld
sb3_core/MetaWorld-button-press-v3-Shift-Mild-v0: *metaworld
sb3_core/MetaWorld-button-press-v3-Shift-Severe-v0: *metaworld
sb3_core/MetaWorld-button-press-v3-Shift-CoShift-v0: *metaworld
sb3_core/MetaWorld-button-press-topdown-v3-Nominal-v0: *metaworld
sb3_core/MetaWorld-button-press-topdown-v3-Shift-v0: *metaworld
sb3_core/MetaWorld-button-press-topdown-v3-Shift-Mild-v0: *metaworld
sb3_core/MetaWorld-button-press-topdown-v3-Shift-Severe-v0: *metaworld
sb3_core/MetaWorld-button-press-topdown-v3-Shift-CoShift-v0: *metaworld
sb3_core/MetaWorld-faucet-open-v3-Nominal-v0: *metaworld
sb3_core/MetaWorld-faucet-open-v3-Shift-v0: *metaworld
sb3_core/MetaWorld-faucet-open-v3-Shift-Mild-v0: *metaworld
sb3_core/MetaWorld-faucet-open-v3-Shift-Severe-v0: *metaworld
sb3_core/MetaWorld-faucet-open-v3-Shift-CoShift-v0: *metaworld
sb3_core/MetaWorld-hammer-v3-Nominal-v0: *metaworld
sb3_core/MetaWorld-hammer-v3-Shift-v0: *metaworld
sb3_core/MetaWorld-hammer-v3-Shift-Mild-v0: *metaworld
sb3_core/MetaWorld-hammer-v3-Shift-Severe-v0: *metaworld
sb3_core/MetaWorld-hammer-v3-Shift-CoShift-v0: *metaworld
sb3_core/MetaWorld-pick-place-v3-Nominal-v0: *metaworld
sb3_core/MetaWorld-pick-place-v3-Shift-v0: *metaworld
sb3_core/MetaWorld-pick-place-v3-Shift-Mild-v0: *metaworld
sb3_core/MetaWorld-pick-place-v3-Shift-Severe-v0: *metaworld
sb3_core/MetaWorld-pick-place-v3-Shift-CoShift-v0: *metaworld
sb3_core/MetaWorld-soccer-v3-Nominal-v0: *metaworld
sb3_core/MetaWorld-soccer-v3-Shift-v0: *metaworld
sb3_core/MetaWorld-soccer-v3-Shift-Mild-v0: *metaworld
sb3_core/MetaWorld-soccer-v3-Shift-Severe-v0: *metaworld
sb3_core/MetaWorld-soccer-v3-Shift-CoShift-v0: *metaworld
sb3_core/MetaWorld-peg-insert-side-v3-Nominal-v0: *metaworld
sb3_core/MetaWorld-peg-insert-side-v3-Shift-v0: *metaworld
sb3_core/MetaWorld-peg-insert-side-v3-Shift-Mild-v0: *metaworld
sb3_core/MetaWorld-peg-insert-side-v3-Shift-Severe-v0: *metaworld
sb3_core/MetaWorld-peg-insert-side-v3-Shift-CoShift-v0: *metaworld
sb3_core/MetaWorld-push-wall-v3-Nominal-v0: *metaworld
sb3_core/MetaWorld-push-wall-v3-Shift-v0: *metaworld
sb3_core/MetaWorld-push-wall-v3-Shift-Mild-v0: *metaworld
sb3_core/MetaWorld-push-wall-v3-Shift-Severe-v0: *metaworld
sb3_core/MetaWorld-push-wall-v3-Shift-CoShift-v0: *metaworld
