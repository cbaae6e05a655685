# metaworld_gate_replay.yml's runs with a limit on the incumbent's record (gate_replay_limit: 1): a recorded episode
# of theta_k serves one decision that does not promote, then leaves the record, and the next candidate meets theta_k
# in live pairs on new seeds. With replayed pairs alone, button-press-v3 seed 0 judged 15 candidates in a row
# (60k env steps) on the same four recorded episodes, so half of every window's training episodes repeated those
# four starts with the same action noise. Compared against metaworld_gate.yml's no-gate and separate-gate runs.
#   python -m sb3_core.evidence sweep benchmarks/sweeps/metaworld_gate_replay_limit.yml --out benchmarks/results/metaworld_gate_replay_limit --workers 2
suite: metaworld-subset
name: metaworld-gate-replay-limit
methods: [core]
seeds: 3
budget: 200000
overrides:
  core: {gate_pairing: replay, gate_replay_limit: 1, gate_common_noise: true}
