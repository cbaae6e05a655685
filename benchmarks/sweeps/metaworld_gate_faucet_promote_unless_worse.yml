# faucet-open-v3 with the own-noise gate and the rule of the pendulum lanes, promote unless credibly worse
# (z_green: -1.0, so no monitor band: a candidate within one standard error below theta_k is promoted). Seed 1's
# learner traces (benchmarks/learner_trace.py) put part of the gated learner's slowness in its decisions: with
# every candidate promoted it reached 2952 by 118k steps, against 2041 with the block's rule and 3458 without the
# gate. Exploratory: one task, chosen because it failed the floor.
#   python -m sb3_core.evidence sweep benchmarks/sweeps/metaworld_gate_faucet_promote_unless_worse.yml --out benchmarks/results/metaworld_gate_faucet_promote_unless_worse --workers 2
suite: metaworld-subset
name: metaworld-gate-faucet-promote-unless-worse
tasks: [sb3_core/MetaWorld-faucet-open-v3-Shift-v0]
methods: [core]
seeds: 3
budget: 200000
overrides:
  core: {gate_common_noise: false, gate_kwargs: {n_seeds: 4, threshold_rule: anchored, z_yellow: 1.0, z_green: -1.0}}
