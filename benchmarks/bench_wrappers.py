"""Step rate of the seeded MetaWorld env, raw and under each shift preset.

All configurations are measured side by side in one run: every round steps each configuration for
``--steps`` steps with the same random actions (resetting on truncation), in turn, so that slow drifts of
the machine affect them alike. The ratio to raw is the median over rounds of the per-round ratio.

Note that the presets with physics randomisation also change the simulated dynamics (masses, friction,
damping), which can change MuJoCo's cost per step: the ratio is the cost of the shifted env, not only the
wrapper overhead (``nominal`` measures the pure pass-through overhead).

Usage::

    python benchmarks/bench_wrappers.py --steps 5000
"""

from __future__ import annotations

import argparse
import platform
import statistics
import time

import gymnasium as gym
import numpy as np

from sb3_core.envs import PRESET_NAMES
from sb3_core.envs.seeding import make_metaworld_env


def run_steps(env: gym.Env, actions: np.ndarray, seed: int) -> float:
    """Step ``env`` through ``actions`` (resetting at episode ends) and return the steps per second."""
    env.reset(seed=seed)
    start = time.perf_counter()
    for action in actions:
        _, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            env.reset()
    return len(actions) / (time.perf_counter() - start)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--task", default="reach-v3", help="MetaWorld task")
    parser.add_argument("--steps", type=int, default=5000, help="steps per configuration and round")
    parser.add_argument("--rounds", type=int, default=3, help="interleaved rounds")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()

    configs: dict[str, gym.Env] = {"raw": make_metaworld_env(args.task, preset=None)}
    configs.update({preset: make_metaworld_env(args.task, preset=preset) for preset in PRESET_NAMES})
    actions = np.random.default_rng(args.seed).uniform(-1.0, 1.0, size=(args.steps, 4)).astype(np.float32)

    for env in configs.values():  # warm-up
        run_steps(env, actions[:200], args.seed)

    rates: dict[str, list[float]] = {name: [] for name in configs}
    for round_index in range(args.rounds):
        for name, env in configs.items():
            rates[name].append(run_steps(env, actions, args.seed + round_index))

    print(f"MetaWorld {args.task}: {args.rounds} rounds x {args.steps} steps per configuration, random actions")
    print(f"python {platform.python_version()}, {platform.machine()}, {platform.processor() or 'unknown cpu'}")
    header = f"{'config':<10} {'median steps/s':>15} {'min':>9} {'max':>9} {'ratio to raw':>13} {'us/step':>8}"
    print(header)
    print("-" * len(header))
    raw = rates["raw"]
    for name, values in rates.items():
        ratio = statistics.median(v / r for v, r in zip(values, raw, strict=True))
        median = statistics.median(values)
        print(f"{name:<10} {median:>15.0f} {min(values):>9.0f} {max(values):>9.0f} {ratio:>13.3f} {1e6 / median:>8.1f}")


if __name__ == "__main__":
    main()
