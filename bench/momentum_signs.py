"""Which way the chaser's angular momentum points when the shipped policy captures.

For each capture of ``--episodes`` greedy episodes of the policy in the batched analytic model
(seeded Table 3 starts, then Table 4 IC 1 to 3), the angular momentum of the chaser (base and
arm) and of the target about the combined centre of mass at the capture step
(:func:`sim.momentum.angular_momentum`), and prints:

* how often the chaser's h has the opposite sign to the target's (they oppose) and how often the
  same sign (they add), and how often the total is smaller than the target's own (the chaser
  cancelled part of it);
* the mean |h_total| / |h_target|, and the joined pair's inertia over the target's own
  (I_total / I_target): why the pair's spin h_total / I_total is small either way;
* per Table 4 start: h_chaser, h_target, h_total, I_total and the spin h_total / I_total.

    .venv/bin/python bench/momentum_signs.py [--policy d4pg] [--episodes 200] [--seed 0]
"""

from __future__ import annotations

import argparse
import math

import numpy as np

from policies.registry import load_policy
from sim import params as P
from sim.env import CaptureEnv
from sim.initial_conditions import InitialConditions
from sim.momentum import angular_momentum
from sim.task import Outcome, state_from_observation


def capture_momenta(policy, episodes: int, seed: int | None, starts: InitialConditions | None = None) -> dict:
    """h_chaser, h_target, h_total [N m s] and I_total [kg m^2] at each capture, arrays over the
    captured episodes, and the number of episodes flown."""
    env = CaptureEnv(episodes, seed=seed, auto_reset=True)
    obs = env.reset(initial_conditions=starts)
    finished = np.zeros(episodes, dtype=bool)
    rows = []
    for _ in range(P.MAX_EPISODE_STEPS):
        obs, _, terminated, truncated, info = env.step(policy(obs))
        new = (terminated | truncated) & ~finished
        captured = new & (info["outcome"] == Outcome.CAPTURED)
        if captured.any():
            final = info.get("final_observation", obs)[captured]
            h = angular_momentum(*state_from_observation(final))
            rows.extend(zip(h["chaser"], h["target"], h["total"], h["inertia_total"], strict=True))
        finished |= new
        if finished.all():
            break
    columns = np.array(rows).reshape(-1, 4).T
    return {"chaser": columns[0], "target": columns[1], "total": columns[2], "inertia": columns[3], "flown": episodes}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--policy", default="d4pg")
    parser.add_argument("--episodes", type=int, default=200)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    policy = load_policy(args.policy)
    m = capture_momenta(policy, args.episodes, args.seed)
    n = len(m["chaser"])
    opposite = int(np.sum(m["chaser"] * m["target"] < 0))
    print(f"{args.policy}: {n} captures of {m['flown']} analytic episodes (Table 3 draws, seed {args.seed})")
    print(f"  chaser's h opposite to the target's (they oppose): {opposite} of {n} ({100 * opposite / n:.1f} %)")
    print(
        f"  same sign (they add):                              {n - opposite} of {n} ({100 * (n - opposite) / n:.1f} %)"
    )
    ratio = np.abs(m["total"]) / np.maximum(np.abs(m["target"]), 1e-12)
    smaller = int(np.sum(ratio < 1))
    print(f"  |h_total| < |h_target| (the chaser left the pair less than the target's own): {smaller} of {n}")
    print(f"  |h_total| / |h_target|: median {np.median(ratio):.2f}, mean {ratio.mean():.2f}")
    inertia_ratio = m["inertia"] / P.TARGET_INERTIA
    print(
        f"  I_total / I_target: {inertia_ratio.min():.1f} to {inertia_ratio.max():.1f} "
        f"(I_target = {P.TARGET_INERTIA:g} kg m^2)"
    )
    print("  Table 4 starts: h_chaser, h_target, h_total [N m s], I_total [kg m^2], spin h/I [deg/s]")
    for name in ("ic1", "ic2", "ic3"):
        ic = capture_momenta(policy, 1, args.seed, InitialConditions.table4(name))
        if not len(ic["chaser"]):
            print(f"    {name}: not captured")
            continue
        c, t, h, inertia = (float(ic[k][0]) for k in ("chaser", "target", "total", "inertia"))
        way = "oppose" if c * t < 0 else "add"
        print(f"    {name}: {c:+.4f} {t:+.4f} {h:+.4f} {inertia:.3f} {math.degrees(h / inertia):+.2f} ({way})")


if __name__ == "__main__":
    main()
