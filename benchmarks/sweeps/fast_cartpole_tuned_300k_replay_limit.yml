# fast_cartpole_tuned_300k.yml's CORE with gate_replay_limit: 1, everything else its tuned entry (constant rate),
# seeds 0-4. The tuned entry replays theta_k's record (8 recorded episodes) to every candidate until one is
# promoted. Late in the 300k runs the record stays for 10-38 decisions while candidates roll back, and the late
# gate audit (benchmarks/results/gate_audit_cartpole_tuned_300k, seed 1) found theta_k's record at 439 where 64
# fresh seeds give theta_k 248-315, and 8 of its 14 late candidates unclear, 1 better, 5 worse: a record that
# survives because it is high holds the gate. With the limit a recorded episode serves one candidate that is not
# promoted; the next meets theta_k in live pairs on new seeds, and those become the record.
#   python -m sb3_core.evidence sweep benchmarks/sweeps/fast_cartpole_tuned_300k_replay_limit.yml --out benchmarks/results/fast_cartpole_tuned_300k_replay_limit --workers 2
suite: fast-cartpole
name: fast-cartpole-tuned-300k-replay-limit
methods: [core]
seeds: [0, 1, 2, 3, 4]
budget: 300000
hyperparams: ../../hyperparams/tuned
overrides:
  core: {gate_replay_limit: 1}
