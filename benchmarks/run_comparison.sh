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

audit() {  # FOLDER ARGS...: benchmarks/gate_audit.py on sweep tasks, trained as the sweep trains CORE
    local out="$1"
    shift
    run "$python" "$here/gate_audit.py" --workers "$workers" --out "$results/$out" "$@"
}

sweep metaworld_300k_horizon_200 metaworld_300k_horizon_200
sweep metaworld_300k_baselines metaworld_300k
# The adopted MetaWorld block (hyperparams/core.yml), late decisions: faucet-open as the earlier block's audit,
# and reach, where CORE's mean trails
audit gate_audit_metaworld_adopted --tasks sb3_core/MetaWorld-faucet-open-v3-Shift-v0 \
    sb3_core/MetaWorld-reach-v3-Shift-v0 --seeds 3 1 --budget 300000 --from-step 150000 --max-decisions 10 \
    --audit-seeds 32 --deterministic-reference
# The CartPole suites first: their runs take minutes, the pendulum's (RecurrentPPO's above all) up to half an hour
sweep fast_cartpole_tuned fast_cartpole_tuned
audit gate_audit_cartpole_tuned --tasks sb3_core/CartPoleNoVel-Shift-v0 --seeds 1 2 3 --budget 100000 \
    --hyperparams "$here/../hyperparams/tuned"
sweep fast_cartpole_lane_settings fast_cartpole_lane_settings
sweep fast_tuned fast_tuned
audit gate_audit_pendulum_tuned --tasks sb3_core/PendulumNoVel-Shift-v0 --seeds 1 2 3 --budget 100000 \
    --hyperparams "$here/../hyperparams/tuned"
sweep fast_lane_settings fast_lane_settings
# CartPole's tuned suite at three times the budget, where its 100k suite's best curves still rise (late_rise.md)
sweep fast_cartpole_tuned_300k fast_cartpole_tuned_300k
# Its late decisions, where the gate rolls back half of them: seed 1, CORE's worst, every decision after 200k
audit gate_audit_cartpole_tuned_300k --tasks sb3_core/CartPoleNoVel-Shift-v0 --seeds 1 --budget 300000 \
    --from-step 200000 --max-decisions 16 --hyperparams "$here/../hyperparams/tuned"
# The settings that suite adopts (the rate annealed, gate_replay_limit 1, gate_every 3; docs/results.md): CORE and
# its two partners in the screens' folders (seeds 0-19), the other ablations in their own, and the set at 100k
sweep fast_cartpole_tuned_300k_lin_lr_replay_limit_every_3 fast_cartpole_tuned_300k_lin_lr_replay_limit_every_3
sweep fast_cartpole_tuned_300k_lin_lr_partners fast_cartpole_tuned_300k_lin_lr_partners
sweep fast_cartpole_tuned_adopted_300k fast_cartpole_tuned_adopted_300k
# Its CORE runs again, with the final decision's steps within the budget (the CORE code since then)
sweep fast_cartpole_tuned_adopted_300k_within_budget fast_cartpole_tuned_adopted_300k_within_budget
sweep fast_cartpole_tuned_adopted fast_cartpole_tuned_adopted
# The pendulum's tuned suite at three times the budget, where its 100k curves all still rise: the longest, last
sweep fast_pendulum_tuned_300k fast_pendulum_tuned_300k

# Each report with the gate audit of its settings (benchmarks/gate_audit.py): those run above, and the lanes' at
# their hand-set settings (committed)
run "$python" -m sb3_core.evidence report "$results/metaworld_300k:core=core_gate_every_1" \
    --join "$results/metaworld_300k_horizon_200" \
    --methods core core_no_gate core_separate_gate ppo_cvar trpo_u ppo recurrent_ppo \
    --gate-audit "$results/gate_audit_metaworld_adopted" --out "$results/metaworld_300k/report"
run "$python" -m sb3_core.evidence report "$results/fast_tuned" --gate-audit "$results/gate_audit_pendulum_tuned"
run "$python" -m sb3_core.evidence report "$results/fast_cartpole_tuned" \
    --gate-audit "$results/gate_audit_cartpole_tuned"
run "$python" -m sb3_core.evidence report "$results/fast_lane_settings" \
    --gate-audit "$results/gate_audit_pendulum_moderate_own_noise"
run "$python" -m sb3_core.evidence report "$results/fast_cartpole_lane_settings" --gate-audit "$results/gate_audit_moderate"
run "$python" -m sb3_core.evidence report "$results/fast_cartpole_tuned_300k" \
    --gate-audit "$results/gate_audit_cartpole_tuned_300k"
# The adopted settings' suite: their folders, and the suite's runs of the methods that kept their entries (the
# others renamed out of the way). CORE's runs are the within-budget folder's
constant="core=core_constant_rate,core_no_gate=core_no_gate_constant_rate,core_no_history=core_no_history_constant_rate"
constant="$constant,core_no_history_no_gate=core_no_history_no_gate_constant_rate,core_no_robust=core_no_robust_constant_rate"
constant="$constant,core_separate_gate=core_separate_gate_constant_rate,ppo_cvar=ppo_cvar_constant_rate"
run "$python" -m sb3_core.evidence report "$results/fast_cartpole_tuned_adopted_300k" \
    --join "$results/fast_cartpole_tuned_adopted_300k_within_budget" "$results/fast_cartpole_tuned_300k_lin_lr_partners" \
    "$results/fast_cartpole_tuned_300k:$constant" \
    --methods core core_no_gate core_no_history core_no_history_no_gate core_no_robust core_separate_gate ppo_cvar \
    trpo_u recurrent_ppo ppo --seeds 0 1 2 3 4 5 6 7 8 9
run "$python" -m sb3_core.evidence report "$results/fast_pendulum_tuned_300k"
exit "$status"
