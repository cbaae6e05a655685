# faucet-open-v3, seed 1 (the seed where every gated variant so far ended below 4500), the own-noise gate with
# gate_every: 3: the next candidate is the working actor 3 updates after the last decision, and the rollouts in
# between hold no pairs. Seed 1's learner traces put half of the gated learner's lag on the data that theta_k and
# frozen candidates act (4 envs, 2 pair slots, 500-step episodes: nearly every step of a gated rollout); with
# gate_every 3 the working actor acts every env of the rollouts between a decision and the next candidate.
# A screen on the failing seed, chosen after the failure.
#   python -m sb3_core.evidence sweep benchmarks/sweeps/metaworld_gate_faucet_every_3.yml --out benchmarks/results/metaworld_gate_faucet_every_3 --workers 2
suite: metaworld-subset
name: metaworld-gate-faucet-every-3
tasks: [sb3_core/MetaWorld-faucet-open-v3-Shift-v0]
methods: [core]
seeds: [1]
budget: 200000
overrides:
  core: {gate_common_noise: false, gate_every: 3}
