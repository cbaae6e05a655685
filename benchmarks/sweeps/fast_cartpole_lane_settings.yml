# Shifted CartPole at the hand-set lane settings, beside fast_cartpole_tuned.yml: CORE, its no-gate ablation,
# PPO-CVaR, TRPO-U and RecurrentPPO, 10 seeds x 100k env steps, the same 20 held-out matched seeds. Every entry is
# RL-Zoo's tuned ppo_lstm entry of CartPoleNoVel (RecurrentPPO's exactly) plus the method's own settings; CORE's
# (the incumbent's side replayed, the gate's rule) were chosen by measurement on this lane
# (benchmarks/learner_factors.py), an effort the other entries did not get.
#   python -m sb3_core.evidence sweep benchmarks/sweeps/fast_cartpole_lane_settings.yml --out benchmarks/results/fast_cartpole_lane_settings --workers 2
suite: fast-cartpole
name: fast-cartpole-lane-settings
methods: [core, core_no_gate, ppo_cvar, trpo_u, recurrent_ppo]
seeds: 10
budget: 100000
