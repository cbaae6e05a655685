"""Sweep throughput: the same small sweep with 1 and 2 local workers and with the Ray backend, side by side.

Each backend runs the identical sweep into its own temporary folder (rounds interleaved, so that load on a
shared machine hits all of them alike); runs per minute, the speed-up of 2 workers over 1, and the overhead of
Ray over the local pool at the same number of workers (Ray's start-up included, as a user pays it).

    python benchmarks/sweep_throughput.py --seeds 4 --budget 2048 --rounds 1
"""

from __future__ import annotations

import argparse
import io
import tempfile
import time

from sb3_core.evidence.sweep import SweepSpec, run_sweep

CONFIGS = (("local, 1 worker", "local", 1), ("local, 2 workers", "local", 2), ("ray, 2 workers", "ray", 2))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--seeds", type=int, default=4)
    parser.add_argument("--budget", type=int, default=2048)
    parser.add_argument("--methods", nargs="+", default=["core", "ppo"])
    parser.add_argument("--rounds", type=int, default=1)
    args = parser.parse_args()
    spec = SweepSpec.from_dict(
        dict(suite="smoke", methods=args.methods, seeds=args.seeds, budget=args.budget, presets=["nominal"])
    )
    n_runs = len(spec.runs())
    seconds: dict[str, list[float]] = {label: [] for label, _, _ in CONFIGS}
    for _ in range(args.rounds):
        for label, backend, workers in CONFIGS:
            with tempfile.TemporaryDirectory() as out:
                start = time.perf_counter()
                report = run_sweep(spec, out, backend=backend, workers=workers, stream=io.StringIO())
                seconds[label].append(time.perf_counter() - start)
                assert len(report.ok) == n_runs, report.failed
    best = {label: min(values) for label, values in seconds.items()}
    print(
        f"sweep: smoke suite, {n_runs} runs ({args.methods} x {args.seeds} seeds, {args.budget} steps each), "
        f"best of {args.rounds} round(s)"
    )
    print(f"{'backend':>18} {'seconds':>8} {'runs/min':>9} {'vs 1 worker':>12}")
    for label, value in best.items():
        print(f"{label:>18} {value:8.1f} {n_runs / value * 60:9.2f} {best['local, 1 worker'] / value:11.2f}x")
    overhead = best["ray, 2 workers"] / best["local, 2 workers"] - 1
    print(f"Ray over the local pool at 2 workers: {overhead:+.1%} wall time")


if __name__ == "__main__":
    main()
