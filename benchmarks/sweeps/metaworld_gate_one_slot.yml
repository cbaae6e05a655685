# metaworld_gate.yml's CORE runs with one pair slot (gate_pair_slots: 1) instead of two: envs 0-1 run the split
# pairs, envs 2-3 always act with the working actor, so half of every rollout is on-policy data of the policy the
# update moves. With two slots of four envs and 500-step episodes, every training step was acted by theta_k or by a
# candidate frozen at its window's start (benchmarks/gate_staleness.py --task). A decision then takes four
# windows instead of two. Compared against metaworld_gate.yml's no-gate and separate-gate runs.
#   python -m sb3_core.evidence sweep benchmarks/sweeps/metaworld_gate_one_slot.yml --out benchmarks/results/metaworld_gate_one_slot --workers 2
suite: metaworld-subset
name: metaworld-gate-one-slot
methods: [core]
seeds: 3
budget: 200000
overrides:
  core: {gate_pair_slots: 1, gate_common_noise: true}
