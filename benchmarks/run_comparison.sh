#!/usr/bin/env bash
# The paper's comparison as docs/evidence.md lists it: every sweep in turn, then each suite's report. Each sweep
# resumes where it stopped (finished runs skipped, PPO-CVaR / TRPO-U / CORE runs from their checkpoints), so the
# same command continues a queue that was killed. A sweep with a failed run does not stop the queue (the script
# then exits 1); a sweep stopped by a signal stops it.
#
#   bash benchmarks/run_comparison.sh                      # results under benchmarks/results/
#   WORKERS=2 RESULTS=/data/results bash benchmarks/run_comparison.sh
#
# MetaWorld: CORE and its ablations ran at the adopted block in metaworld_300k_horizon_200 (its own spec); the
# baselines run in metaworld_300k, and the report joins the two. On this project's 2-core machine the whole queue
# takes days (docs/evidence.md gives the hours of each spec).
set -uo pipefail

here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
results="${RESULTS:-$here/results}"
workers="${WORKERS:-2}"
python="${PYTHON:-python}"
status=0

run() {  # a command of the queue: go on after a failure, stop after a signal (exit status above 128)
    "$@"
    local rc=$?
    if [ "$rc" -gt 128 ]; then
        echo "run_comparison: stopped by a signal (status $rc) in: $*" >&2
        exit "$rc"
    fi
    [ "$rc" -eq 0 ] || status=1
}

sweep() {  # SPEC FOLDER
    run "$python" -m sb3_core.evidence sweep "$here/sweeps/$1.yml" --out "$results/$2" --workers "$workers"
}

sweep metaworld_300k_horizon_200 metaworld_300k_horizon_200
sweep metaworld_300k_baselines metaworld_300k
sweep fast_tuned fast_tuned
sweep fast_cartpole_tuned fast_cartpole_tuned
sweep fast_lane_settings fast_lane_settings
sweep fast_cartpole_lane_settings fast_cartpole_lane_settings

# Each report with the gate audit of its settings where one was run (benchmarks/gate_audit.py): MetaWorld's of
# faucet-open (the block before the scoring horizon), the lanes' at their hand-set settings; none at the tuned ones
run "$python" -m sb3_core.evidence report "$results/metaworld_300k:core=core_gate_every_1" \
    --join "$results/metaworld_300k_horizon_200" \
    --methods core core_no_gate core_separate_gate ppo_cvar trpo_u ppo recurrent_ppo \
    --gate-audit "$results/gate_audit_metaworld_faucet" --out "$results/metaworld_300k/report"
run "$python" -m sb3_core.evidence report "$results/fast_tuned"
run "$python" -m sb3_core.evidence report "$results/fast_cartpole_tuned"
run "$python" -m sb3_core.evidence report "$results/fast_lane_settings" \
    --gate-audit "$results/gate_audit_pendulum_moderate_own_noise"
run "$python" -m sb3_core.evidence report "$results/fast_cartpole_lane_settings" --gate-audit "$results/gate_audit_moderate"
exit "$status"
