# The separate-gate and no-gate partners of CORE's seeds 3-4 on reach and button-press at 300k: the runs of
# metaworld_300k.yml for those two methods alone, so that they run in the same folder while CORE's own seeds 3-4
# (the MetaWorld block with gate_every 3) run in metaworld_300k_every_3. The full spec resumed in the folder
# skips them.
#   python -m sb3_core.evidence sweep benchmarks/sweeps/metaworld_300k_partners.yml --out benchmarks/results/metaworld_300k --workers 2
suite: metaworld-subset
name: metaworld-300k
methods: [core_separate_gate, core_no_gate]
seeds: [3, 4]
tasks: [sb3_core/MetaWorld-reach-v3-Shift-v0, sb3_core/MetaWorld-button-press-v3-Shift-v0]
budget: 300000
