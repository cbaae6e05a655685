# The baselines of the paper's MetaWorld comparison (issue 14): PPO-CVaR, TRPO-U, PPO and RecurrentPPO, seeds 0-4
# of the three tasks at 300k env steps, the runs of metaworld_300k.yml for those four methods alone. Their code
# and entries do not depend on CORE's gate, so they run in the sweep's own folder while CORE's block is screened
# elsewhere; the full spec resumed in the folder skips them. Reach seed 0 of all four ran with the full spec.
#   python -m sb3_core.evidence sweep benchmarks/sweeps/metaworld_300k_baselines.yml --out benchmarks/results/metaworld_300k --workers 2
suite: metaworld-subset
name: metaworld-300k
methods: [ppo_cvar, trpo_u, ppo, recurrent_ppo]
seeds: 5
budget: 300000
