# The part of metaworld_300k.yml that decides the gate's floor (issue 11), run first into the same folder:
# faucet-open, where the gated block's worst seed fell below the separate gate's at 200k steps, with CORE, its
# no-gate ablation and the separate gate at 300k env steps. Seed 1 (the 200k worst) first. Every run is a run of
# metaworld_300k.yml (same suite, budget, presets, eval seeds and hyperparameters), so the full spec resumed in the
# same folder skips them.
#   python -m sb3_core.evidence sweep benchmarks/sweeps/metaworld_300k_floor.yml --out benchmarks/results/metaworld_300k --workers 1
suite: metaworld-subset
name: metaworld-300k
methods: [core, core_separate_gate, core_no_gate]
seeds: [1, 0, 2, 3, 4]
tasks: [sb3_core/MetaWorld-faucet-open-v3-Shift-v0]
budget: 300000
