# The MetaWorld subset for one machine: 3 tasks (reach, button-press, faucet-open) x 3 seeds x 5 methods at 200k
# environment steps (gate steps included), final evaluation on 10 held-out matched seeds under the nominal,
# moderate and severe presets (moderate is the headline). RecurrentPPO is left out: about 280 steps/s here,
# 12 min per run, which would double the sweep.
#   python -m sb3_core.evidence sweep benchmarks/sweeps/metaworld_subset.yml --out benchmarks/results/metaworld --workers 2
suite: metaworld-subset
name: metaworld-subset
methods: [core, core_no_gate, ppo_cvar, trpo_u, ppo]
seeds: 3
budget: 200000
