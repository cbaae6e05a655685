# The learner's lag on button-press at 300k with the MetaWorld block (gate_every 3, issue 11). Its decisions come
# every 8,192 steps: two rollouts of the working actor alone, then two rollouts in which the two pair slots of the
# four envs hold every step, so half of the training data is acted by theta_k or a frozen candidate. Seed 4's gate
# promoted 27 of 38 candidates and its training episodes still reached only 2182 by 300k, where no gate's reach
# 3706 (benchmarks/results/metaworld_300k_every_3/curves_button-press_seeds_3_4.md). One pair slot
# (gate_pair_slots: 1) keeps two of the four envs on the working actor while pairs run: a decision takes four
# windows instead of two, and the paired share of the data falls from about a half to about a third. Seeds 3-4
# of button-press (the two that failed) ran first, then its seeds 0-1; then the three tasks seed by seed, from
# seed 2, so that the variant is judged on the whole subset. The partners are the no-gate and separate-gate runs
# of benchmarks/results/metaworld_300k, and the two-slot block's runs of metaworld_300k_every_3 and
# metaworld_300k_every_3_faucet (the same held-out matched seeds).
#   python -m sb3_core.evidence sweep benchmarks/sweeps/metaworld_300k_one_slot.yml --out benchmarks/results/metaworld_300k_one_slot --workers 2
suite: metaworld-subset
name: metaworld-300k-one-slot
methods: [core]
seeds: [2, 3, 4, 0, 1]
tasks: [sb3_core/MetaWorld-button-press-v3-Shift-v0, sb3_core/MetaWorld-faucet-open-v3-Shift-v0, sb3_core/MetaWorld-reach-v3-Shift-v0]
budget: 300000
overrides:
  core: {gate_pair_slots: 1}
