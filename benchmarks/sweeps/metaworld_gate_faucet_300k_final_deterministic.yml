# faucet-open-v3, seed 1, CORE's MetaWorld block at 300k env steps with the final decision's pairs acting
# deterministically (gate_final_deterministic), as the held-out evaluation does. The training is that of
# metaworld_gate_faucet_300k.yml up to the final decision. There, on 4 pairs of the training noise, the final
# decision rolled back the last update (-17, SE 3), and the committed policy scored 4641 against the separate
# gate's 4720 at 300k: does a final decision that judges what the evaluation scores end on the better of the two?
# A screen on the failing seed, chosen after the failure.
#   python -m sb3_core.evidence sweep benchmarks/sweeps/metaworld_gate_faucet_300k_final_deterministic.yml --out benchmarks/results/metaworld_gate_faucet_300k_final_deterministic --workers 1
suite: metaworld-subset
name: metaworld-gate-faucet-300k-final-deterministic
tasks: [sb3_core/MetaWorld-faucet-open-v3-Shift-v0]
methods: [core]
seeds: [1]
budget: 300000
overrides:
  core: {gate_final_deterministic: true}
