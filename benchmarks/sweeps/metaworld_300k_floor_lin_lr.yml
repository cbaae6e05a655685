# The floor on faucet-open at 300k (issue 11) with a learning rate annealed linearly to zero (lin_3e-4) for all
# three CORE variants: the paired gate, the separate gate and no gate. At a constant 3e-4 every variant lost a
# held-out start on some seed late in training (CORE seed 3 fell from 4723 at 200k to 4285, no gate seed 2 from
# 4704 to 4564, the separate gate's seed 0 to success 0.9), and CORE's seed 3 declined in its training episodes
# after 250k steps. Does a learner that settles at the end remove the late decline, and with it the floor's gap?
# The same suite, budget, seeds and hyperparameters as metaworld_300k_floor.yml except the learning rate. The
# held-out set is 30 matched seeds (the first 10 are metaworld_300k's), so the report can give both.
#   python -m sb3_core.evidence sweep benchmarks/sweeps/metaworld_300k_floor_lin_lr.yml --out benchmarks/results/metaworld_300k_floor_lin_lr --workers 2
suite: metaworld-subset
name: metaworld-300k-floor-lin-lr
methods: [core, core_separate_gate, core_no_gate]
seeds: [3, 0, 2, 1, 4]
tasks: [sb3_core/MetaWorld-faucet-open-v3-Shift-v0]
budget: 300000
eval_seeds: 30
overrides:
  core: {learning_rate: lin_3e-4}
  core_separate_gate: {learning_rate: lin_3e-4}
  core_no_gate: {learning_rate: lin_3e-4}
