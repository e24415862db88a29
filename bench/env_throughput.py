"""Env-steps per second of the batched analytic CaptureEnv for N = 1, 256, 4096.

Usage: .venv/bin/python -m bench.env_throughput [--repeats 5]
Prints the median over repeats (random actions within the bounds, auto-reset on) and the
ratio of the batched throughput to a single-environment step. Goals: >= 100,000
env-steps/s at N = 4096, <= 1 ms per single-environment step.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from sim import params as P
from sim.env import CaptureEnv


def steps_per_second(n: int, seconds: float) -> float:
    env = CaptureEnv(n, seed=0, auto_reset=True)
    env.reset()
    rng = np.random.default_rng(0)
    actions = [rng.uniform(-1, 1, (n, 6)) * P.ACTION_BOUNDS for _ in range(16)]
    env.step(actions[0])  # warm-up
    steps, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        env.step(actions[steps % 16])
        steps += 1
    return n * steps / (time.perf_counter() - start)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--seconds", type=float, default=1.5, help="duration of one timing [s]")
    args = parser.parse_args()
    results = {}
    for n in (1, 256, 4096):
        runs = [steps_per_second(n, args.seconds) for _ in range(args.repeats)]
        results[n] = statistics.median(runs)
        print(
            f"N={n:5d}: {results[n]:10.0f} env-steps/s (median of {args.repeats}; "
            f"min {min(runs):.0f}, max {max(runs):.0f})" + (f"; {1e3 / results[n]:.3f} ms per step" if n == 1 else "")
        )
    for n in (256, 4096):
        print(f"ratio N={n} / N=1: {results[n] / results[1]:.0f}x")


if __name__ == "__main__":
    main()
