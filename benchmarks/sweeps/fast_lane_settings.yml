# The shifted pendulum at the hand-set lane settings, beside fast_tuned.yml's tuned settings: CORE, its no-gate
# ablation, PPO-CVaR, TRPO-U and RecurrentPPO, 10 seeds x 100k env steps, the same 20 held-out matched seeds.
# Every entry is RL-Zoo's tuned ppo_lstm entry of PendulumNoVel (RecurrentPPO's exactly) plus the method's own
# settings. CORE's own settings (gSDE with a trust region of 0.2, each side of a pair its own noise, the gate's
# rule) were chosen by measurement on this lane (benchmarks/learner_factors.py), an effort PPO-CVaR's and TRPO-U's
# entries did not get: this comparison asks what CORE adds to the zoo's learner, not which method tunes best.
#   python -m sb3_core.evidence sweep benchmarks/sweeps/fast_lane_settings.yml --out benchmarks/results/fast_lane_settings --workers 2
suite: fast
name: fast-lane-settings
methods: [core, core_no_gate, ppo_cvar, trpo_u, recurrent_ppo]
seeds: 10
budget: 100000
