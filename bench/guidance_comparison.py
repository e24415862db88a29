"""Learned against classical guidance: d4pg, classical and zero on the same seeded starts in both
simulators (:mod:`policies.evaluation.comparison`, whose docstring defines the columns). Prints the
Markdown table of the README and the classical baseline's goals.

    .venv/bin/python -m bench.guidance_comparison            # 1000 analytic, 200 twin episodes
    .venv/bin/python -m bench.guidance_comparison --analytic 100 --twin 10
"""

from __future__ import annotations

import argparse
import sys

from policies.evaluation.comparison import compare, table
from sim import params as P

GOAL_CAPTURE = 0.9
"""The classical baseline's goals in the twin: this capture rate ..."""
GOAL_REST = 0.9
"""... and this share of captures at rest within the detumble limit."""


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--analytic", type=int, default=1000, help="analytic-model episodes")
    parser.add_argument("--twin", type=int, default=200, help="pymunk-twin episodes")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()

    def log(msg):
        print(msg, file=sys.stderr, flush=True)

    result = compare(analytic=args.analytic, twin=args.twin, seed=args.seed, log=log)
    log(
        f"{args.analytic} seeded Table 3 starts (seed {args.seed}); the twin flew the first {result['twin']} it accepts "
        f"({result['twin_refused']} refused for overlapping bodies)"
    )
    rows = result["rows"]
    print(table(rows))
    classical = next(r for r in rows if r["policy"] == "classical" and r["sim"] == "pymunk twin")
    at_rest = classical["capture_rate"] * classical.get("rest_rate", 0.0)
    print(
        f"\nclassical in the twin: capture {classical['capture_rate']:.1%} (goal >= {GOAL_CAPTURE:.0%}); "
        f"at rest within {P.DETUMBLE_DURATION:.0f} s after capture in {classical.get('rest_rate', 0.0):.1%} of captures "
        f"({at_rest:.1%} of episodes; goal >= {GOAL_REST:.0%})"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
