# The gate's MetaWorld comparison on one task, sized for a few hours of this 2-core machine: reach-v3 under the
# moderate shift, CORE with the paired gate, its no-gate ablation and the separate gate, 3 seeds x 200k env steps
# (gate steps included), scored on 10 held-out matched seeds under the nominal, moderate and severe presets.
#   python -m sb3_core.evidence sweep benchmarks/sweeps/metaworld_gate_reach.yml --out benchmarks/results/metaworld_gate_reach --workers 2
suite: metaworld-subset
name: metaworld-gate-reach
tasks: [sb3_core/MetaWorld-reach-v3-Shift-v0]
methods: [core, core_no_gate, core_separate_gate]
seeds: 3
budget: 200000
