# The floor on faucet-open at 300k (issue 11) with the paired gate's rollback restarting the learner from theta_k
# (rollback_mode: restart). The separate gate, which kept the floor at 300k, reloads theta_k into the working
# actor after every decision that does not promote; CORE's paired gate lets it learn on (rollback_mode: keep), so
# near convergence its committed policy follows the working actor. Is the separate gate's floor that ratchet
# rather than its deterministic episodes? CORE only, everything else as metaworld_300k_floor.yml; its no-gate and
# separate-gate partners are the runs of benchmarks/results/metaworld_300k. The held-out set is 30 matched seeds,
# whose first 10 are metaworld_300k's, so the report can give both.
#   python -m sb3_core.evidence sweep benchmarks/sweeps/metaworld_300k_floor_restart.yml --out benchmarks/results/metaworld_300k_floor_restart --workers 2
suite: metaworld-subset
name: metaworld-300k-floor-restart
methods: [core]
seeds: [3, 0, 2, 1, 4]
tasks: [sb3_core/MetaWorld-faucet-open-v3-Shift-v0]
budget: 300000
eval_seeds: 30
overrides:
  core: {rollback_mode: restart}
