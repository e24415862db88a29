"""Capture against the strength of each lab imperfection, in the analytic model.

Each imperfection of :class:`sim.randomisation.Randomisation` is applied alone at a fixed factor f
on the laboratory's value (``fixed=True``: every episode at exactly f; f = 1 is the lab, 0 the ideal
model), and all of them at once at the same f. Every cell flies the same seeded Table 3 starts, so
the policies and strengths differ only in what is measured. It prints the capture rate per policy,
imperfection and strength, and the mean |post-capture spin| [deg/s] of the all-at-once row.

The delay is ``round(f x 1)`` guidance steps, so f = 0.5 rounds to none (Python rounds half to
even) and the row's 0.5 column is the ideal model's. A cell an imperfection does not reach is "-":
joint friction stops at f = 3, where the smoothed Coulomb term reaches RK4's stability bound
(:data:`sim.randomisation.MAX_FRICTION_FACTOR`), and plumes at f = 2 (an efficiency of 1); in the
``all`` row they stay at their largest.
The twin's own robustness table at f = 1 is ``bench.lab_realism table``.

    .venv/bin/python -m bench.imperfection_strength [--policies d4pg classical] [--strengths 0.5 1 2 3] [--episodes 500]
"""

from __future__ import annotations

import argparse

import numpy as np

from policies.evaluation.rollout import run_greedy_episodes
from policies.registry import load_policy
from sim.randomisation import FACTORS, Randomisation

SEED = 0
"""Seed of the starts (the same starts in every cell)."""


def accepted(name: str, strength: float) -> bool:
    """Whether ``name`` may be set to ``strength`` (each imperfection has a largest accepted factor)."""
    try:
        Randomisation(fixed=True, **{name: strength})
    except ValueError:
        return False
    return True


def condition(name: str, strength: float, strengths: list[float]) -> Randomisation | None:
    """One imperfection (or ``all`` of them) at ``strength`` times the lab's value, in every episode;
    None when that imperfection does not go so far. In ``all`` such an imperfection stays at the
    largest of ``strengths`` it accepts (plumes at 2: an efficiency of 1)."""
    if name != "all":
        return Randomisation(fixed=True, **{name: strength}) if accepted(name, strength) else None
    factors = {}
    for f in FACTORS:
        factors[f] = max([s for s in [0.0, *strengths] if s <= strength and accepted(f, s)])
    return Randomisation(fixed=True, **factors)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--policies", nargs="+", default=["d4pg", "classical"])
    parser.add_argument("--strengths", type=float, nargs="+", default=[0.5, 1.0, 2.0, 3.0])
    parser.add_argument("--episodes", type=int, default=500)
    parser.add_argument("--tracking-gain", type=float, default=0.0, help="the controller's tracking feedback")
    args = parser.parse_args()
    rows = [*FACTORS, "all"]
    print(f"capture [%] of {args.episodes} episodes (seed {SEED}), each imperfection alone at f x the lab's value")
    header = " | ".join(f"f={s:g}".rjust(6) for s in [0.0, *args.strengths])
    for name in args.policies:
        policy = load_policy(name)

        def fly(randomisation: Randomisation, policy=policy):
            return run_greedy_episodes(
                policy, args.episodes, seed=SEED, randomisation=randomisation, tracking_gain=args.tracking_gain
            )

        ideal = 100 * fly(Randomisation()).captured.mean()
        print(f"\n{name}\n{'imperfection':>22} | {header}")
        for row in rows:
            cells = [f"{ideal:6.1f}"]
            for s in args.strengths:
                randomisation = condition(row, s, args.strengths)
                if randomisation is None:
                    cells.append("     -")
                    continue
                res = fly(randomisation)
                cells.append(f"{100 * res.captured.mean():6.1f}")
                if row == "all":
                    spin = np.degrees(np.abs(res.post_capture_rate[res.captured]))
                    cells[-1] += f" ({spin.mean():.2f} deg/s)" if len(spin) else " (-)"
            print(f"{row:>22} | " + " | ".join(cells), flush=True)


if __name__ == "__main__":
    main()
