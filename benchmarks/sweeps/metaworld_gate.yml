# The gate's MetaWorld comparison: CORE with the paired gate, its no-gate ablation and the first design's separate
# gate (extra matched gate episodes, counted in the budget), at equal total env steps: 3 tasks (reach,
# button-press, faucet-open) x 3 seeds x 200k steps (the budget of the one-task run in metaworld_gate_reach.yml),
# scored on 10 held-out matched seeds under the nominal, moderate and severe presets (moderate is the headline).
# 27 runs of about 24 min each with two workers on a 2-core machine (about 5.4 hours): run it in the background;
# it resumes where it stopped, whole seeds first.
# Its CORE runs are of common noise on both sides of a pair, the default when they ran; CORE's MetaWorld block now
# draws each side's own noise (metaworld_gate_own_noise.yml holds those runs).
#   python -m sb3_core.evidence sweep benchmarks/sweeps/metaworld_gate.yml --out benchmarks/results/metaworld_gate --workers 2
suite: metaworld-subset
name: metaworld-gate
methods: [core, core_no_gate, core_separate_gate]
seeds: 3
budget: 200000
overrides:
  core: {gate_common_noise: true}
