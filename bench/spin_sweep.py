"""Capture against the target's spin: the same seeded Table 3 poses flown at fixed spins (half the
episodes each way), per policy, in the analytic model. For a time-out it gives the median return
(0: the end-effector never came within the mid-way radius, :data:`sim.params.MIDWAY_RADIUS`).

    .venv/bin/python -m bench.spin_sweep [--policies runs/v3_s1/best_actor.pt d4pg] [--spins 0.5 3 6] [--episodes 300]
"""

from __future__ import annotations

import argparse
import dataclasses
import math

import numpy as np

from policies.evaluation.rollout import run_greedy_episodes
from policies.registry import load_policy
from sim import params as P
from sim.initial_conditions import sample
from sim.task import Outcome


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--policies", nargs="+", default=["d4pg"])
    parser.add_argument("--spins", type=float, nargs="+", default=[0.5, 3.0, 6.0], help="target spins [deg/s]")
    parser.add_argument("--episodes", type=int, default=300)
    parser.add_argument("--seed", type=int, default=11, help="seed of the poses drawn")
    args = parser.parse_args()
    poses = sample(np.random.default_rng(args.seed), args.episodes, P.get_variant(P.DEFAULT_VARIANT))
    signs = np.where(np.arange(args.episodes) % 2 == 0, 1.0, -1.0)
    policies = {name: load_policy(name) for name in args.policies}
    print(f"{'spin deg/s':>10} | {'policy':>28} | capture | collided | time-outs | time-outs' median return")
    for spin in args.spins:
        starts = dataclasses.replace(poses, target_spin=signs * math.radians(spin))
        for name, policy in policies.items():
            res = run_greedy_episodes(policy, args.episodes, seed=0, initial_conditions=starts)
            timeouts = res.outcome == Outcome.TIMEOUT
            median = f"{np.median(res.ret[timeouts]):.1f}" if timeouts.any() else "-"
            print(
                f"{spin:>10g} | {name:>28} | {100 * res.captured.mean():>6.1f}% | "
                f"{int(np.sum(res.outcome == Outcome.COLLIDED)):>8} | {int(timeouts.sum()):>9} | {median}"
            )


if __name__ == "__main__":
    main()
