"""Learned against classical guidance: d4pg, classical and zero on the same seeded starts in both simulators.

Draws ``--analytic`` Table 3 starts (seeded); every policy flies all of them in the analytic
model, and the first ``--twin`` of them that the pymunk twin accepts (it refuses starts whose
bodies physically overlap) in the twin. A policy with a post-capture phase (classical) goes on
after the pin in the twin until the combined body is at rest (for at most
``sim.params.DETUMBLE_DURATION``); the analytic model ends at capture, so it has no time to
rest. Prints a Markdown table (the one in the README) and the classical baseline's goals.

Columns: capture rate; spin at capture (the combined body's h / I, mean |.| and mean +/- std over
captures) [deg/s]; time to rest after capture (median and 90th percentile over the captures that
came to rest, and the share of captures at rest within the limit); fuel = thruster impulse
integral of (|F| + |tau_c| / r) dt [N s] (``sim.controller.thruster_impulse``), mean over captures,
for the approach and for the detumble.

    .venv/bin/python bench/guidance_comparison.py            # 1000 analytic, 200 twin episodes
    .venv/bin/python bench/guidance_comparison.py --analytic 100 --twin 10
"""

from __future__ import annotations

import argparse
import math
import sys
import time

import numpy as np

from policies.evaluate import pymunk_episodes
from policies.registry import load_policy
from policies.rollout import EpisodeResults, run_greedy_episodes
from sim import params as P
from sim.initial_conditions import InitialConditions, sample
from sim.twin import TwinWorld

POLICIES = ("d4pg", "classical", "zero")
GOAL_CAPTURE = 0.9
"""The classical baseline's goals in the twin: this capture rate ..."""
GOAL_REST = 0.9
"""... and this share of captures at rest within the detumble limit."""


def twin_starts(starts: InitialConditions, count: int) -> tuple[InitialConditions, int]:
    """The first ``count`` starts the twin accepts, and how many were refused before them."""
    world, kept, refused = TwinWorld(), [], 0
    for i in range(len(starts)):
        try:
            world.reset(starts.subset(i))
        except ValueError:
            refused += 1
            continue
        kept.append(i)
        if len(kept) == count:
            break
    return starts.subset(np.array(kept)), refused


def row(policy: str, sim: str, res: EpisodeResults, wall: float) -> dict:
    captured = res.captured
    spin = np.degrees(res.post_capture_rate[captured])
    out = {
        "policy": policy,
        "sim": sim,
        "episodes": len(captured),
        "capture_rate": float(captured.mean()),
        "spin_abs": float(np.abs(spin).mean()) if len(spin) else math.nan,
        "spin_mean": float(spin.mean()) if len(spin) else math.nan,
        "spin_std": float(spin.std()) if len(spin) else math.nan,
        "approach_fuel": float(res.approach_fuel[captured].mean()) if captured.any() else math.nan,
        "wall_s": wall,
    }
    if res.rest_time is not None and captured.any():
        rest = res.rest_time[captured]
        done = rest[np.isfinite(rest)]
        out["rest_rate"] = float(np.isfinite(rest).mean())
        out["rest_median"] = float(np.median(done)) if len(done) else math.nan
        out["rest_p90"] = float(np.percentile(done, 90)) if len(done) else math.nan
        out["detumble_fuel"] = float(res.detumble_fuel[captured].mean())
    return out


def table(rows: list[dict]) -> str:
    lines = [
        "| policy | simulator | episodes | capture | spin at capture, mean abs (mean ± std) [°/s] "
        "| time to rest after capture: median (p90), at rest ≤ 20 s | fuel approach [N s] | fuel detumble [N s] |",
        "|---|---|---:|---:|---|---|---:|---:|",
    ]
    for r in rows:
        rest = "—"
        if "rest_rate" in r:
            rest = f"{r['rest_median']:.1f} s ({r['rest_p90']:.1f} s), {r['rest_rate']:.1%}"
        detumble = f"{r['detumble_fuel']:.2f}" if "detumble_fuel" in r else "—"
        spin = (
            "—" if math.isnan(r["spin_abs"]) else f"{r['spin_abs']:.2f} ({r['spin_mean']:+.2f} ± {r['spin_std']:.2f})"
        )
        fuel = "—" if math.isnan(r["approach_fuel"]) else f"{r['approach_fuel']:.2f}"
        lines.append(
            f"| {r['policy']} | {r['sim']} | {r['episodes']} | {r['capture_rate']:.1%} | {spin} | {rest} | {fuel} | {detumble} |"
        )
    return "\n".join(lines)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--analytic", type=int, default=1000, help="analytic-model episodes")
    parser.add_argument("--twin", type=int, default=200, help="pymunk-twin episodes")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()

    starts = sample(np.random.default_rng(args.seed), args.analytic, P.get_variant(P.DEFAULT_VARIANT))
    twin, refused = twin_starts(starts, args.twin)
    print(
        f"{args.analytic} seeded Table 3 starts (seed {args.seed}); the twin flies the first {len(twin)} it accepts "
        f"({refused} refused for overlapping bodies)",
        file=sys.stderr,
    )
    rows = []
    for name in POLICIES:
        policy = load_policy(name, seed=args.seed)
        t0 = time.perf_counter()
        res = run_greedy_episodes(policy, args.analytic, initial_conditions=starts)
        rows.append(row(name, "analytic", res, time.perf_counter() - t0))
        t0 = time.perf_counter()
        res = pymunk_episodes(policy, len(twin), args.seed, initial_conditions=twin)
        rows.append(row(name, "pymunk twin", res, time.perf_counter() - t0))
        print(f"{name}: done ({rows[-2]['wall_s']:.0f} s analytic, {rows[-1]['wall_s']:.0f} s twin)", file=sys.stderr)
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
