# metaworld_gate.yml's CORE runs with split pairs whose two sides draw their own action noise
# (gate_common_noise: false); the reset seeds, so the starts and shift conditions, stay matched. Both replayed
# variants (the candidate replaying theta_k's seeds and noise) learned less on button-press-v3 than split pairs
# and no gate: 579.6 on seed 0 without a limit, 977.2 on seed 1 with gate_replay_limit 1. What they share with
# split pairs is that every pair's two episodes repeat one another's exploration noise.
# This is now the default of CORE's MetaWorld block in hyperparams/core.yml; the override stays so that the folder's
# runs keep meaning what they were.
#   python -m sb3_core.evidence sweep benchmarks/sweeps/metaworld_gate_own_noise.yml --out benchmarks/results/metaworld_gate_own_noise --workers 2
suite: metaworld-subset
name: metaworld-gate-own-noise
methods: [core]
seeds: 3
budget: 200000
overrides:
  core: {gate_common_noise: false}
