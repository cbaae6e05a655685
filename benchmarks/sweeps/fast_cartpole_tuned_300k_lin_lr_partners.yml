# The annealed rate of fast_cartpole_tuned_300k_lin_lr.yml for the methods CORE is judged against that also keep
# a constant actor learning rate: its no-gate ablation and PPO-CVaR, each at its own tuned rate annealed linearly
# to zero, everything else as in fast_cartpole_tuned_300k.yml (seeds 0-4 first, then 5-9, then 10-19 beside the
# gate_every 3 screen's fresh seeds). A setting that helps
# CORE is only fair evidence if the same change is given to them. TRPO-U's actor step is bounded by its KL, not by
# a rate, and RecurrentPPO's and PPO's tuned entries anneal already.
#   python -m sb3_core.evidence sweep benchmarks/sweeps/fast_cartpole_tuned_300k_lin_lr_partners.yml --out benchmarks/results/fast_cartpole_tuned_300k_lin_lr_partners --workers 2
suite: fast-cartpole
name: fast-cartpole-tuned-300k-lin-lr-partners
methods: [core_no_gate, ppo_cvar]
seeds: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16, 17, 18, 19]
budget: 300000
hyperparams: ../../hyperparams/tuned
overrides:
  core_no_gate: {learning_rate: lin_0.0009664263542176251}
  ppo_cvar: {learning_rate: lin_0.00036298328033752727}
