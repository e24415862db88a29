"""``capturelab evaluate``: greedy episodes of a policy on seeded Table 3 draws.

The analytic model runs all episodes as one batch; the pymunk twin runs them one after
another (a ``TwinWorld`` seeded with ``--seed`` draws its starts in sequence). ``--realism``
names an evaluation condition of :mod:`sim.realism`; the lab physics ones (thrusters, plume,
slope, drag, friction, centre-of-mass offsets, ``spot-lab``) need ``--sim pymunk``. With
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

from policies.evaluation.experiments import EPISODES, run_experiments
from policies.evaluation.rollout import EpisodeResults, run_greedy_episodes
from policies.registry import load_policy
from sim import params as P
from sim.geometry import cone_bearing
from sim.initial_conditions import InitialConditions
from sim.realism import Realism, get_realism
from sim.task import Outcome
from sim.twin.measures import detumble_verdict, fuel_spent

SPIN_BIN_DEG_S = 2.0
"""Width of the target-spin bins of the capture-rate breakdown [deg/s]."""
NEAR_MISS_DISTANCE = 2 * P.DOCKING_RADIUS
"""A time-out is a near miss where its end-effector came this close to the docking port [m]."""
BEARING_BIN_DEG = 45.0
"""Width of the start-bearing bins of the capture-rate breakdown [deg] (:func:`sim.geometry.cone_bearing`)."""


def pymunk_episodes(
    policy,
    num_episodes: int,
    seed: int,
    log=None,
    initial_conditions: InitialConditions | None = None,
    realism: str | Realism = "ideal",
    tracking_gain: float = 0.0,
) -> EpisodeResults:
    """``num_episodes`` greedy episodes in the pymunk twin under ``realism``, one after another, from
    seeded Table 3 draws (or from the given starts, one episode each). A policy with a post-capture phase
    (``policy.post_capture``) goes on after a capture until the combined body is at rest, for at
    most :data:`sim.params.DETUMBLE_DURATION`; the results then hold the time to rest and the
    detumble's fuel. ``tracking_gain``: the controller's tracking feedback
    (:class:`sim.controller.TrackingController`; 0 = the original controller)."""
    if initial_conditions is not None:
        num_episodes = len(initial_conditions)
    episode = EPISODES["pymunk"](realism=realism, tracking_gain=tracking_gain)
    world = episode.world
    res = EpisodeResults(*(np.zeros(num_episodes) for _ in range(5)))
    res.outcome = np.zeros(num_episodes, dtype=np.int8)
    res.approach_fuel = np.zeros(num_episodes)
    res.start_bearing = np.zeros(num_episodes)
    res.closest_approach = np.full(num_episodes, np.inf)
    detumbles = policy.post_capture is not None
    if detumbles:
        res.rest_time = np.full(num_episodes, np.nan)
        res.detumble_fuel = np.full(num_episodes, np.nan)
    start = time.perf_counter()
    for i in range(num_episodes):
        ic = None if initial_conditions is None else initial_conditions.subset(i)
        obs = episode.reset(ic, seed=seed if i == 0 else None)
        q, _, target_pose, target_vel = world.generalised_state()
        res.target_spin[i] = target_vel[2]
        res.start_bearing[i] = cone_bearing(q[None, :2], target_pose[None])[0]
        for _ in range(P.MAX_EPISODE_STEPS):
            obs, _, done, info = episode.step(policy(obs[None])[0])
            res.closest_approach[i] = min(res.closest_approach[i], info["docking_distance"])
            if done:
                break
        res.ret[i], res.outcome[i] = info["episode_return"], info["outcome"]
        res.post_capture_rate[i], res.length[i] = info["post_capture_rate"], info["episode_length"]
        res.approach_fuel[i] = fuel_spent(world)
        if detumbles and world.captured:
            res.rest_time[i], res.detumble_fuel[i] = detumble(world, policy, obs)
        if log and ((i + 1) % 10 == 0 or i + 1 == num_episodes):
            log(
                f"pymunk episode {i + 1}/{num_episodes}: capture {res.captured[: i + 1].mean():.1%} "
                f"({time.perf_counter() - start:.0f} s)"
            )
    return res


def detumble(world, policy, obs) -> tuple[float, float]:
    """Fly ``policy.post_capture`` on a captured twin ``world`` from observation ``obs`` (16,)
    until the combined body is at rest (:data:`sim.params.REST_ANGULAR_RATE`,
    :data:`sim.params.REST_LINEAR_SPEED`), for at most :data:`sim.params.DETUMBLE_DURATION`.
    Returns the time to rest [s] (NaN if not at rest in time) and the fuel it spent [N s]."""
    before = fuel_spent(world)
    steps = 0
    while (rest_time := detumble_verdict(world, steps)) is None:
        obs = world.step_post_capture(policy.post_capture(obs[None])[0])[0]
        steps += 1
    return rest_time, fuel_spent(world) - before


def summarise(res: EpisodeResults, spin_half_range: float = P.RESET_HALF_RANGE["qd_t"]) -> dict:
    """The evaluation summary (JSON-ready) of a set of episodes; the spin bins cover
    +/-``spin_half_range`` [rad/s]."""
    captured = res.captured
    post = np.degrees(res.post_capture_rate[captured])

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
        "capture_rate_by_spin_bin": _capture_by_bin(
            captured, np.degrees(res.target_spin), "spin_deg_s", math.degrees(spin_half_range), SPIN_BIN_DEG_S
        ),
        "capture_rate_by_start_bearing": _capture_by_bin(
            captured, np.degrees(res.start_bearing), "bearing_deg", 180.0, BEARING_BIN_DEG
        ),
        "outcomes": {o.label: int((res.outcome == o).sum()) for o in Outcome if o != Outcome.RUNNING},
        "timeouts": _timeouts(res),
        **fuel_and_rest(res),
    }


def _timeouts(res: EpisodeResults) -> dict:
    """How close the timed-out episodes came (collisions end at the target, so they are left out):
    their count, how many came within :data:`NEAR_MISS_DISTANCE` of the docking port, and their
    median closest approach [m]."""
    closest = res.closest_approach[res.outcome == Outcome.TIMEOUT]
    return {
        "episodes": len(closest),
        "near_miss_distance_m": NEAR_MISS_DISTANCE,
        "near_misses": int((closest < NEAR_MISS_DISTANCE).sum()),
        "median_closest_approach_m": round(float(np.median(closest)), 4) if len(closest) else None,
    }


def _capture_by_bin(captured: np.ndarray, value: np.ndarray, key: str, half: float, width: float) -> list[dict]:
    """Capture rate in bins of ``width`` over [-half, half] of ``value`` (E,); the last bin is closed."""
    edges = np.arange(-half, half + 1e-9, width)
    bins = []
    for lo, hi in itertools.pairwise(edges):
        inside = (value >= lo) & ((value < hi) | (hi == edges[-1]) & (value <= hi))
        bins.append(
            {
                key: [round(float(lo), 3), round(float(hi), 3)],
                "episodes": int(inside.sum()),
                "capture_rate": float(captured[inside].mean()) if inside.any() else None,
            }
        )
    return bins


def fuel_and_rest(res: EpisodeResults) -> dict:
    """Summary keys of the fuel and, where a detumble phase was flown, of the time to rest."""
    out = {}

    def stats(a):
        return {"mean": round(float(np.mean(a)), 4), "median": round(float(np.median(a)), 4)} if len(a) else None

    if res.approach_fuel is not None:
        out["approach_fuel_n_s"] = {"all": stats(res.approach_fuel), "captured": stats(res.approach_fuel[res.captured])}
    if res.rest_time is not None:
        captured = res.captured
        rest = res.rest_time[captured]
        done = rest[np.isfinite(rest)]
        out["detumble"] = {
            "captures": int(captured.sum()),
            "at_rest_within_s": P.DETUMBLE_DURATION,
            "rest_rate": float(np.isfinite(rest).mean()) if len(rest) else None,
            "time_to_rest_s": None
            if not len(done)
            else {**stats(done), "p90": round(float(np.percentile(done, 90)), 3)},
            "fuel_n_s": stats(res.detumble_fuel[captured]),
        }
    return out


def evaluate(
    policy_name: str,
    episodes: int,
    seed: int,
    sim: str,
    log=None,
    realism: str | Realism = "ideal",
    tracking_gain: float = 0.0,
) -> dict:
    """Summary dict of ``episodes`` greedy episodes of ``policy_name`` in ``sim`` under the
    evaluation condition ``realism`` (:data:`sim.realism.REALISM`; lab physics needs the twin),
    flown by the controller with tracking feedback ``tracking_gain`` (0: the original one)."""
    condition = get_realism(realism)
    if sim not in EPISODES:
        raise ValueError(f"unknown sim {sim!r}; expected one of {sorted(EPISODES)}")
    if sim == "analytic" and condition.twin_physics:
        raise ValueError(
            f"realism {condition.name!r} has lab physics only the twin has ({', '.join(condition.twin_physics)}); "
            "use --sim pymunk"
        )
    policy = load_policy(policy_name, seed=seed)
    start = time.perf_counter()
    if sim == "analytic":
        res = run_greedy_episodes(policy, episodes, seed=seed, realism=condition, tracking_gain=tracking_gain)
    else:
        res = pymunk_episodes(policy, episodes, seed, log, realism=condition, tracking_gain=tracking_gain)
    out = {
        "policy": policy_name,
        "sim": sim,
        "seed": seed,
        "realism": condition.name,
        **({"tracking_gain": tracking_gain} if tracking_gain else {}),
        **summarise(res, condition.target_spin_half_range),
        "wall_time_s": round(time.perf_counter() - start, 2),
    }
    return out


def _bin_line(bins: list[dict], key: str) -> str:
    return "  ".join(
        f"[{b[key][0]:+.0f},{b[key][1]:+.0f}) " + ("-" if b["capture_rate"] is None else f"{b['capture_rate']:.0%}")
        for b in bins
    )


def _table(summary: dict) -> str:
    lines = [
        f"policy {summary['policy']}  sim {summary['sim']}  realism {summary['realism']}  "
        f"episodes {summary['episodes']}  seed {summary['seed']}",
        f"capture rate      {summary['capture_rate']:.1%}",
        f"mean return       {summary['mean_return']:.1f}  (std {summary['return_std']:.1f})",
        f"post-capture rate {summary['post_capture_rate_deg_s']['mean']} +/- {summary['post_capture_rate_deg_s']['std']} deg/s",
        "outcomes          " + ", ".join(f"{k} {v}" for k, v in summary["outcomes"].items()),
        "capture by spin   " + _bin_line(summary["capture_rate_by_spin_bin"], "spin_deg_s"),
        "capture by start  "
        + _bin_line(summary["capture_rate_by_start_bearing"], "bearing_deg")
        + "  (deg from the docking cone's axis, seen from the port)",
    ]
    timeouts = summary["timeouts"]
    if timeouts["episodes"]:
        lines.append(
            f"time-outs         {timeouts['near_misses']} of {timeouts['episodes']} came within "
            f"{100 * timeouts['near_miss_distance_m']:.0f} cm of the docking port (median closest approach "
            f"{100 * timeouts['median_closest_approach_m']:.1f} cm)"
        )
    if "approach_fuel_n_s" in summary and summary["approach_fuel_n_s"]["captured"]:
        lines.append(
            f"approach fuel     {summary['approach_fuel_n_s']['captured']['mean']:.3f} N s (mean over captures)"
        )
    detumble = summary.get("detumble")
    if detumble and detumble["captures"]:
        rest = detumble["time_to_rest_s"]
        lines.append(
            f"detumble          at rest within {detumble['at_rest_within_s']:.0f} s: {detumble['rest_rate']:.1%} of captures"
            + (f", median {rest['median']:.1f} s (p90 {rest['p90']:.1f} s)" if rest else "")
            + f", fuel {detumble['fuel_n_s']['mean']:.3f} N s (mean)"
        )
    for e in summary.get("experiments", []):
        lines.append(
            f"  {e['name']:<16} {e['outcome']:<9} t={e['capture_time_s']} s  "
            f"post-capture {e['post_capture_rate_deg_s']} deg/s  return {e['return']}"
        )
    return "\n".join(lines)


def with_plume_avoidance(condition: Realism, weight: float) -> Realism:
    """``condition`` flown with the twin allocation's plume avoidance ``weight`` (docs/realism.md,
    "Plume avoidance"), named after both; ``condition`` itself for 0."""
    if not weight:
        return condition
    return condition.with_changes(name=f"{condition.name}, plume avoidance {weight:g}", plume_avoidance=weight)


def with_spin_range(condition: Realism, deg_s: float | None) -> Realism:
    """``condition`` with its target spin drawn over +/-``deg_s`` [deg/s], named after both;
    ``condition`` itself for None."""
    if deg_s is None:
        return condition
    return condition.with_changes(
        name=f"{condition.name}, spin +/-{deg_s:g} deg/s", target_spin_half_range=math.radians(deg_s)
    )


def main(args) -> int:
    def log(msg):
        return print(msg, file=sys.stderr, flush=True)

    try:
        gain = getattr(args, "tracking_gain", 0.0)
        condition = with_plume_avoidance(get_realism(args.realism), getattr(args, "plume_avoidance", 0.0))
        condition = with_spin_range(condition, getattr(args, "spin_range", None))
        summary = evaluate(args.policy, args.episodes, args.seed, args.sim, log, condition, tracking_gain=gain)
        summary["plume_avoidance"] = condition.plume_avoidance
        if args.experiments:
            figures = Path(args.figures) if args.figures else Path("out") / "experiments"
            summary["experiments"] = run_experiments(
                load_policy(args.policy, seed=args.seed),
                args.sim,
                figures,
                log,
                realism=condition,
                tracking_gain=gain,
            )
    except ValueError as exc:
        print(f"capturelab evaluate: error: {exc}", file=sys.stderr)
        return 2
    print(json.dumps(summary, indent=2) if args.json else _table(summary))
    return 0
