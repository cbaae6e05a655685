# The MetaWorld run that fitted one 180-minute session on 2 cores (smaller than the suite's ~2 h default of
# 3 tasks x 200k): 2 tasks x 3 seeds x 5 methods at 150k environment steps (gate steps included); RecurrentPPO
# left out (about 280 steps/s here: 9 min per run). Final evaluation on 10 held-out matched seeds under the
# nominal, moderate and severe presets (moderate is the headline).
#   python -m sb3_core.evidence sweep benchmarks/sweeps/metaworld_session.yml --out benchmarks/results/metaworld --workers 2
suite: metaworld-subset
name: metaworld-session
tasks: [sb3_core/MetaWorld-reach-v3-Shift-v0, sb3_core/MetaWorld-faucet-open-v3-Shift-v0]
methods: [core, core_no_gate, ppo_cvar, trpo_u, ppo]
seeds: 3
budget: 150000
