# faucet-open-v3, seed 3, CORE's MetaWorld block at 300k env steps with a final decision on 10 deterministic pairs
# (gate_final_deterministic, gate_final_pairs: 10; about 10,000 env steps, 3.3% of the budget). In
# metaworld_300k.yml this seed ended at 4285 (success 0.8) against 4723 at 200k: its last promotions, the final
# one included, came on pairs where the incumbent's stochastic episodes missed (2643 against 4708 on 4 pairs), and
# the policy it ended on misses 2 of 10 held-out starts deterministically. The training is that run's up to the
# final decision: does a final decision that judges what the evaluation scores, on more pairs, keep that miss out?
# A screen on the failing seed, chosen after the failure.
#   python -m sb3_core.evidence sweep benchmarks/sweeps/metaworld_gate_faucet_300k_seed3_final_deterministic_10.yml --out benchmarks/results/metaworld_gate_faucet_300k_seed3_final_deterministic_10 --workers 1
suite: metaworld-subset
name: metaworld-gate-faucet-300k-seed3-final-deterministic-10
tasks: [sb3_core/MetaWorld-faucet-open-v3-Shift-v0]
methods: [core]
seeds: [3]
budget: 300000
overrides:
  core: {gate_final_deterministic: true, gate_final_pairs: 10}
