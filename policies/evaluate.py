"""``capturelab evaluate``: greedy episodes of a policy on seeded Table 3 draws.

The analytic model runs all episodes as one batch; the pymunk twin runs them one after
another (a ``TwinWorld`` seeded with ``--seed`` draws its starts in sequence). With
``--json`` the summary is one JSON object alone on stdout and progress goes to stderr.
"""

from __future__ import annotations

import itertools
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

from sim import params as P
from sim.realism import get_realism
from sim.task import Outcome

from .experiments import EPISODES, run_experiments
from .registry import load_policy
from .rollout import EpisodeResults, run_greedy_episodes

SPIN_BIN_DEG_S = 2.0
"""Width of the target-spin bins of the capture-rate breakdown [deg/s]."""


def pymunk_episodes(policy, num_episodes: int, seed: int, log=None) -> EpisodeResults:
    """``num_episodes`` greedy episodes in the pymunk twin, one after another."""
    episode = EPISODES["pymunk"]()
    res = EpisodeResults(*(np.zeros(num_episodes) for _ in range(5)))
    res.outcome = np.zeros(num_episodes, dtype=np.int8)
    episode.world.rng = np.random.default_rng(seed)
    start = time.perf_counter()
    for i in range(num_episodes):
        obs = episode.reset()
        res.target_spin[i] = episode.rates()[2]
        for _ in range(P.MAX_EPISODE_STEPS):
            obs, _, done, info = episode.step(policy(obs[None])[0])
            if done:
                break
        res.ret[i], res.outcome[i] = info["episode_return"], info["outcome"]
        res.post_capture_rate[i], res.length[i] = info["post_capture_rate"], info["episode_length"]
        if log and ((i + 1) % 10 == 0 or i + 1 == num_episodes):
            log(
                f"pymunk episode {i + 1}/{num_episodes}: capture {res.captured[: i + 1].mean():.1%} "
                f"({time.perf_counter() - start:.0f} s)"
            )
    return res


def summarise(res: EpisodeResults, spin_half_range: float = P.RESET_HALF_RANGE["qd_t"]) -> dict:
    """The evaluation summary (JSON-ready) of a set of episodes; the spin bins cover
    +/-``spin_half_range`` [rad/s]."""
    captured = res.captured
    post = np.degrees(res.post_capture_rate[captured])
    spin = np.degrees(res.target_spin)
    half = math.degrees(spin_half_range)
    edges = np.arange(-half, half + 1e-9, SPIN_BIN_DEG_S)
    bins = []
    for lo, hi in itertools.pairwise(edges):
        inside = (spin >= lo) & ((spin < hi) | (hi == edges[-1]) & (spin <= hi))
        bins.append(
            {
                "spin_deg_s": [round(float(lo), 3), round(float(hi), 3)],
                "episodes": int(inside.sum()),
                "capture_rate": float(captured[inside].mean()) if inside.any() else None,
            }
        )

    def rate(a, f):
        return round(float(f(a)), 4) if len(a) else None

    return {
        "episodes": len(res.ret),
        "capture_rate": float(captured.mean()),
        "mean_return": float(res.ret.mean()),
        "return_std": float(res.ret.std()),
        "mean_return_captured": float(res.ret[captured].mean()) if captured.any() else None,
        "post_capture_rate_deg_s": {
            "mean": rate(post, np.mean),
            "std": rate(post, np.std),
            "mean_abs": rate(np.abs(post), np.mean),
            "captures": int(captured.sum()),
        },
        "mean_capture_time_s": float(res.length[captured].mean() * P.CONTROL_DT) if captured.any() else None,
        "capture_rate_by_spin_bin": bins,
        "outcomes": {o.label: int((res.outcome == o).sum()) for o in Outcome if o != Outcome.RUNNING},
    }


def evaluate(policy_name: str, episodes: int, seed: int, sim: str, log=None, realism: str = "nominal") -> dict:
    """Summary dict of ``episodes`` greedy episodes of ``policy_name`` in ``sim`` under the
    evaluation condition ``realism`` (:data:`sim.realism.REALISM`; analytic model only)."""
    condition = get_realism(realism)
    if sim == "pymunk" and condition.name != "nominal":
        raise ValueError(f"realism {condition.name!r} applies to the analytic model; use --sim analytic")
    policy = load_policy(policy_name, seed=seed)
    start = time.perf_counter()
    if sim == "analytic":
        res = run_greedy_episodes(policy, episodes, seed=seed, realism=condition)
    elif sim == "pymunk":
        res = pymunk_episodes(policy, episodes, seed, log)
    else:
        raise ValueError(f"unknown sim {sim!r}; expected 'analytic' or 'pymunk'")
    out = {
        "policy": policy_name,
        "sim": sim,
        "seed": seed,
        "realism": condition.name,
        **summarise(res, condition.target_spin_half_range),
        "wall_time_s": round(time.perf_counter() - start, 2),
    }
    return out


def _table(summary: dict) -> str:
    lines = [
        f"policy {summary['policy']}  sim {summary['sim']}  realism {summary['realism']}  "
        f"episodes {summary['episodes']}  seed {summary['seed']}",
        f"capture rate      {summary['capture_rate']:.1%}",
        f"mean return       {summary['mean_return']:.1f}  (std {summary['return_std']:.1f})",
        f"post-capture rate {summary['post_capture_rate_deg_s']['mean']} +/- {summary['post_capture_rate_deg_s']['std']} deg/s",
        "outcomes          " + ", ".join(f"{k} {v}" for k, v in summary["outcomes"].items()),
        "capture by spin   "
        + "  ".join(
            f"[{b['spin_deg_s'][0]:+.0f},{b['spin_deg_s'][1]:+.0f}) "
            + ("-" if b["capture_rate"] is None else f"{b['capture_rate']:.0%}")
            for b in summary["capture_rate_by_spin_bin"]
        ),
    ]
    for e in summary.get("experiments", []):
        lines.append(
            f"  {e['name']:<16} {e['outcome']:<9} t={e['capture_time_s']} s  "
            f"post-capture {e['post_capture_rate_deg_s']} deg/s  return {e['return']}"
        )
    return "\n".join(lines)


def main(args) -> int:
    def log(msg):
        return print(msg, file=sys.stderr, flush=True)

    try:
        summary = evaluate(args.policy, args.episodes, args.seed, args.sim, log, args.realism)
        if args.experiments:
            figures = Path(args.figures) if args.figures else Path("out") / "experiments"
            summary["experiments"] = run_experiments(load_policy(args.policy, seed=args.seed), args.sim, figures, log)
    except ValueError as exc:
        print(f"capturelab evaluate: error: {exc}", file=sys.stderr)
        return 2
    print(json.dumps(summary, indent=2) if args.json else _table(summary))
    return 0
