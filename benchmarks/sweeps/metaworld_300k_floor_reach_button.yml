# The rest of the floor comparison of issue 11 at 300k: reach and button-press with CORE, its no-gate ablation and
# the separate gate, so that the three-task subset has five seeds of the three variants before the other methods
# of metaworld_300k.yml run. Faucet-open's came first (metaworld_300k_floor.yml). Every run is a run of
# metaworld_300k.yml (same suite, budget, presets, eval seeds and hyperparameters), so the full spec resumed in
# the same folder skips them; seed 0 of both tasks is there already.
#   python -m sb3_core.evidence sweep benchmarks/sweeps/metaworld_300k_floor_reach_button.yml --out benchmarks/results/metaworld_300k --workers 2
suite: metaworld-subset
name: metaworld-300k
methods: [core_separate_gate, core_no_gate, core]
seeds: [0, 1, 2, 3, 4]
tasks: [sb3_core/MetaWorld-reach-v3-Shift-v0, sb3_core/MetaWorld-button-press-v3-Shift-v0]
budget: 300000
