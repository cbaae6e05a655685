# CORE on the MetaWorld gate sweep's runs (metaworld_gate.yml: 3 tasks x 3 seeds x 200k steps, moderate shift as
# the headline) with the incumbent's side of each pair replayed from its record (gate_pairing: replay) instead of
# split across two envs. With 4 envs, 2 pair slots and 500-step episodes, split pairs have every training step
# acted by theta_k or by a candidate frozen at its window's start, so the working actor never collects data of
# its own; with replayed pairs theta_k never acts, and in a candidate's first rollout the candidate is the working
# actor. Compared against metaworld_gate.yml's no-gate and separate-gate runs of the same seeds.
#   python -m sb3_core.evidence sweep benchmarks/sweeps/metaworld_gate_replay.yml --out benchmarks/results/metaworld_gate_replay --workers 2
suite: metaworld-subset
name: metaworld-gate-replay
methods: [core]
seeds: 3
budget: 200000
overrides:
  core: {gate_pairing: replay, gate_common_noise: true}
