"""Capture against the strength of each lab imperfection, in the analytic model
(:mod:`policies.evaluation.strength`: each imperfection alone at f x the lab's value in every
episode, and all of them at once; the same seeded Table 3 starts in every cell). It prints the
capture rate per policy, imperfection and strength, and the mean |post-capture spin| [deg/s] of the
all-at-once row. The twin's own robustness table at f = 1 is ``bench.lab_realism table``.

    .venv/bin/python -m bench.imperfection_strength [--policies d4pg classical] [--strengths 0.5 1 2 3] [--episodes 500]
"""

from __future__ import annotations

import argparse

from policies.evaluation.strength import STRENGTHS, strength_table
from policies.registry import load_policy

SEED = 0
"""Seed of the starts (the same starts in every cell)."""


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--policies", nargs="+", default=["d4pg", "classical"])
    parser.add_argument("--strengths", type=float, nargs="+", default=list(STRENGTHS))
    parser.add_argument("--episodes", type=int, default=500)
    parser.add_argument("--tracking-gain", type=float, default=0.0, help="the controller's tracking feedback")
    args = parser.parse_args()
    print(f"capture [%] of {args.episodes} episodes (seed {SEED}), each imperfection alone at f x the lab's value")
    header = " | ".join(f"f={s:g}".rjust(6) for s in [0.0, *args.strengths])
    for name in args.policies:
        table = strength_table(load_policy(name), args.episodes, SEED, args.strengths, args.tracking_gain)
        print(f"\n{name}\n{'imperfection':>22} | {header}")
        for row, cells in table["capture"].items():
            shown = ["     -" if c is None else f"{100 * c:6.1f}" for c in cells]
            if row == "all":
                shown = [
                    c + ("" if s is None else f" ({s:.2f} deg/s)")
                    for c, s in zip(shown, table["all_post_capture_abs_deg_s"], strict=True)
                ]
            print(f"{row:>22} | " + " | ".join(shown), flush=True)


if __name__ == "__main__":
    main()
