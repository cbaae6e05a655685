# The paper's comparison on the MetaWorld subset (issue 14): reach, button-press and faucet-open under the moderate
# shift, 5 seeds x 300k env steps (gate steps included) of CORE (its MetaWorld block: the own-noise paired gate),
# its no-gate ablation, the separate gate (the first design, kept for the ablation), PPO-CVaR, TRPO-U, PPO and
# RecurrentPPO, scored on 10 held-out matched seeds under the nominal, moderate and severe presets. Nothing was
# tuned for MetaWorld: CORE, PPO-CVaR and TRPO-U run their hand-set entries of hyperparams/, PPO and RecurrentPPO
# hyperparams/ppo.yml and ppo_lstm.yml. Seeds outermost, so an interrupted sweep has whole seeds; the same command
# resumes it (about 30 hours of one core here).
# CORE's runs in that folder are an earlier block (gate_every 1, whole-episode pairs): resuming this spec there stops
# on their config. CORE's runs at the adopted block (gate_every 3, gate_horizon 200) are those of
# metaworld_300k_horizon_200.yml, and the baselines run alone with metaworld_300k_baselines.yml; the report joins
# them:
#   python -m sb3_core.evidence sweep benchmarks/sweeps/metaworld_300k_baselines.yml --out benchmarks/results/metaworld_300k --workers 2
#   python -m sb3_core.evidence report benchmarks/results/metaworld_300k:core=core_gate_every_1 --join benchmarks/results/metaworld_300k_horizon_200 --methods core core_no_gate core_separate_gate ppo_cvar trpo_u ppo recurrent_ppo --gate-audit benchmarks/results/gate_audit_metaworld_faucet --out benchmarks/results/metaworld_300k/report
suite: metaworld-subset
name: metaworld-300k
methods: [core, core_no_gate, core_separate_gate, ppo_cvar, trpo_u, ppo, recurrent_ppo]
seeds: 5
budget: 300000
