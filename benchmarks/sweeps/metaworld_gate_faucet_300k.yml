# faucet-open-v3, seed 1, CORE's MetaWorld block (own-noise paired gate) at 300k env steps, the budget of the
# paper's comparison (issue 14's MetaWorld sweep). At 200k every gated variant tried left this seed unconverged
# (its committed policy, and the update after it, miss some held-out starts) while the ungated learners pass 4700.
# Whether 300k steps close that decides what the MetaWorld sweep at 300k compares.
#   python -m sb3_core.evidence sweep benchmarks/sweeps/metaworld_gate_faucet_300k.yml --out benchmarks/results/metaworld_gate_faucet_300k --workers 2
suite: metaworld-subset
name: metaworld-gate-faucet-300k
tasks: [sb3_core/MetaWorld-faucet-open-v3-Shift-v0]
methods: [core]
seeds: [1]
budget: 300000
