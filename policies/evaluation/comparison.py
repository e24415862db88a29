"""Learned against classical guidance on the same seeded starts in both simulators.

:func:`compare` draws seeded Table 3 starts; every policy flies all of them in the analytic model,
and the first ``twin`` of them that the pymunk twin accepts (it refuses starts whose bodies
physically overlap) in the twin. A policy with a post-capture phase (classical) goes on after the
pin in the twin until the combined body is at rest (for at most ``sim.params.DETUMBLE_DURATION``);
the analytic model ends at capture, so it has no time to rest.

Columns: capture rate; spin at capture (the combined body's h / I, mean |.| and mean +/- std over
captures) [deg/s]; time to rest after capture (median and 90th percentile over the captures that
came to rest, and the share of captures at rest within the limit); fuel = thruster impulse
integral of (|F| + |tau_c| / r) dt [N s] (``sim.controller.thruster_impulse``), mean over captures,
for the approach and for the detumble. ``bench/guidance_comparison.py`` prints it; ``policies.shipping.ship``
stores it in the model card.
"""

from __future__ import annotations

import time

import numpy as np

from policies.evaluation.evaluate import pymunk_episodes
from policies.evaluation.rollout import EpisodeResults, run_greedy_episodes
from policies.registry import load_policy
from sim import params as P
from sim.initial_conditions import InitialConditions, sample
from sim.twin import TwinWorld

POLICIES = ("d4pg", "classical", "zero")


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
    """One table row: the episodes ``res`` of ``policy`` in ``sim`` (None where nothing was captured)."""
    captured = res.captured
    spin = np.degrees(res.post_capture_rate[captured])
    out = {
        "policy": policy,
        "sim": sim,
        "episodes": len(captured),
        "capture_rate": float(captured.mean()),
        "spin_abs": float(np.abs(spin).mean()) if len(spin) else None,
        "spin_mean": float(spin.mean()) if len(spin) else None,
        "spin_std": float(spin.std()) if len(spin) else None,
        "approach_fuel": float(res.approach_fuel[captured].mean()) if captured.any() else None,
        "wall_s": wall,
    }
    if res.rest_time is not None and captured.any():
        rest = res.rest_time[captured]
        done = rest[np.isfinite(rest)]
        out["rest_rate"] = float(np.isfinite(rest).mean())
        out["rest_median"] = float(np.median(done)) if len(done) else None
        out["rest_p90"] = float(np.percentile(done, 90)) if len(done) else None
        out["detumble_fuel"] = float(res.detumble_fuel[captured].mean())
    return out


def table(rows: list[dict]) -> str:
    """The rows as the Markdown table of the README and the model card."""
    lines = [
        "| policy | simulator | episodes | capture | spin at capture, mean abs (mean ± std) [°/s] "
        "| time to rest after capture: median (p90), at rest ≤ 20 s | fuel approach [N s] | fuel detumble [N s] |",
        "|---|---|---:|---:|---|---|---:|---:|",
    ]
    for r in rows:
        rest = "—"
        if "rest_rate" in r and r["rest_median"] is not None:
            rest = f"{r['rest_median']:.1f} s ({r['rest_p90']:.1f} s), {r['rest_rate']:.1%}"
        detumble = f"{r['detumble_fuel']:.2f}" if "detumble_fuel" in r else "—"
        spin = "—" if r["spin_abs"] is None else f"{r['spin_abs']:.2f} ({r['spin_mean']:+.2f} ± {r['spin_std']:.2f})"
        fuel = "—" if r["approach_fuel"] is None else f"{r['approach_fuel']:.2f}"
        lines.append(
            f"| {r['policy']} | {r['sim']} | {r['episodes']} | {r['capture_rate']:.1%} | {spin} | {rest} | {fuel} | {detumble} |"
        )
    return "\n".join(lines)


def compare(
    names=POLICIES, analytic: int = 1000, twin: int = 200, seed: int = 0, log=None, tracking_gain: float = 0.0
) -> dict:
    """The comparison: ``{"seed", "analytic", "twin", "twin_refused", "rows"}`` (and ``"tracking_gain"``
    when it is not 0) with two rows per policy in ``names`` (analytic, then twin), every policy flown by
    the controller with tracking feedback ``tracking_gain`` (0: the original controller)."""
    starts = sample(np.random.default_rng(seed), analytic, P.get_variant(P.DEFAULT_VARIANT))
    twin_set, refused = twin_starts(starts, twin)
    rows = []
    for name in names:
        policy = load_policy(name, seed=seed)
        t0 = time.perf_counter()
        res = run_greedy_episodes(policy, analytic, initial_conditions=starts, tracking_gain=tracking_gain)
        rows.append(row(name, "analytic", res, time.perf_counter() - t0))
        t0 = time.perf_counter()
        res = pymunk_episodes(policy, len(twin_set), seed, initial_conditions=twin_set, tracking_gain=tracking_gain)
        rows.append(row(name, "pymunk twin", res, time.perf_counter() - t0))
        if log:
            log(f"comparison {name}: done ({rows[-2]['wall_s']:.0f} s analytic, {rows[-1]['wall_s']:.0f} s twin)")
    gain = {"tracking_gain": tracking_gain} if tracking_gain else {}
    return {"seed": seed, "analytic": analytic, "twin": len(twin_set), "twin_refused": refused, **gain, "rows": rows}
