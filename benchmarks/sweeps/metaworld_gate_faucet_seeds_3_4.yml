# faucet-open-v3, seeds 3 and 4, for CORE (the own-noise gate of CORE's MetaWorld block), its no-gate ablation and
# the separate gate: the task where the 3-seed comparison (metaworld_gate_own_noise.yml against metaworld_gate.yml)
# put CORE's worst seed below the separate gate's. Seed 1 of the gated learner sat near a return of 2000 for about
# 80k steps, with one pair slot as with two, while no gate passed through it. Two more seeds of the three methods
# say whether that is the gated learner's or one seed's. Chosen after the failure, so reported beside the 3 seeds.
#   python -m sb3_core.evidence sweep benchmarks/sweeps/metaworld_gate_faucet_seeds_3_4.yml --out benchmarks/results/metaworld_gate_faucet_seeds_3_4 --workers 2
suite: metaworld-subset
name: metaworld-gate-faucet-seeds-3-4
tasks: [sb3_core/MetaWorld-faucet-open-v3-Shift-v0]
methods: [core, core_no_gate, core_separate_gate]
seeds: [3, 4]
budget: 200000
overrides:
  core: {gate_common_noise: false}
