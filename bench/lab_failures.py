"""What the twin's failed episodes have in common: greedy episodes of a policy in the pymunk twin
under a condition, each sorted by its outcome and by whether an arm link touched the target before
the capture (the contact log of :meth:`sim.twin.TwinWorld.telemetry`). The twin's target is a free
body, so a touch pushes it. For each group: episodes, the closest docking distance (median) and the
target's speed at the end (median) [cm/s].

    .venv/bin/python -m bench.lab_failures [--policy d4pg] [--realism spot-lab] [--episodes 300]
        [--tracking-gain 0.5] [--plume-avoidance 1.5]
"""

from __future__ import annotations

import argparse
import collections
import math

import numpy as np

from policies.evaluation.evaluate import with_plume_avoidance
from policies.evaluation.experiments import EPISODES
from policies.registry import load_policy
from sim import params as P
from sim.realism import get_realism
from sim.task import Outcome
from sim.twin.measures import arm_touches


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--policy", default="d4pg")
    parser.add_argument("--realism", default="spot-lab")
    parser.add_argument("--episodes", type=int, default=300)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--tracking-gain", type=float, default=0.5)
    parser.add_argument("--plume-avoidance", type=float, default=1.5)
    args = parser.parse_args()
    policy = load_policy(args.policy)
    condition = with_plume_avoidance(get_realism(args.realism), args.plume_avoidance)
    episode = EPISODES["pymunk"](realism=condition, tracking_gain=args.tracking_gain)
    groups: dict[tuple[str, bool], list[tuple[float, float]]] = collections.defaultdict(list)
    for i in range(args.episodes):
        obs = episode.reset(None, seed=args.seed if i == 0 else None)
        closest = np.inf
        for _ in range(P.MAX_EPISODE_STEPS):
            obs, _, done, info = episode.step(policy(obs[None])[0])
            telemetry = episode.world.telemetry()
            closest = min(closest, telemetry["docking_distance"])
            if done:
                break
        speed = float(np.hypot(*episode.world.generalised_state()[3][:2]))
        outcome = Outcome(int(info["outcome"])).label
        capture = telemetry["capture"]
        touched = arm_touches(telemetry["contacts"], capture["time"] if capture else math.inf) > 0
        groups[(outcome, touched)].append((closest, speed))
    print(
        f"{args.policy} in the twin, {condition.name}, tracking gain {args.tracking_gain:g}, "
        f"{args.episodes} episodes from seed {args.seed}"
    )
    print(
        f"{'outcome':>10} | {'arm touched the target':>22} | episodes | closest docking distance [cm] | target speed at the end [cm/s]"
    )
    for (outcome, touched), rows in sorted(groups.items()):
        closest, speed = np.median(np.array(rows), axis=0)
        print(
            f"{outcome:>10} | {'yes' if touched else 'no':>22} | {len(rows):>8} | {100 * closest:>29.1f} | {100 * speed:.2f}"
        )


if __name__ == "__main__":
    main()
