# CI-sized: every method for 2048 steps on the shifted pendulum lane, 2 seeds, 4 held-out seeds x 2 presets.
suite: smoke
methods: [core, core_no_gate, ppo_cvar, trpo_u, recurrent_ppo, ppo]
