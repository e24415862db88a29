"""The lab's imperfections measured in the pymunk twin (sim.realism, docs/realism.md).

Four parts, each printing its figures:

* ``table``: the robustness table. For each policy and each condition (``ideal``, every lab
  imperfection alone, ``spot-lab``), greedy twin episodes from the same seeded Table 3 starts
  (``capturelab evaluate --sim pymunk --realism NAME``): capture rate, mean |post-capture spin|
  [deg/s] and mean fuel (the thruster impulse, :func:`sim.controller.thruster_impulse`) [N s]. Cells are kept in
  ``--results`` (JSON) and not run again, so a run can be split, resumed or extended with more
  policies (any name ``load_policy`` knows).
* ``experiments``: the paper's Table 4 ICs (5 trials each) and the two perturbation runs in the
  twin, ideal and under ``spot-lab``, beside the lab's measured post-capture rates (Fig. 6).
* ``allocation``: the thruster allocation's accuracy (impulse error over one modulation period, in
  impulse bits) and cost (per allocation and per 0.2 s guidance step), on random wrenches within the
  controller's limits and on the wrenches the controller asks for while the policy flies.
* ``realtime``: CPU time of the twin's physics per simulated second (the policy's own time left
  out), ideal against ``spot-lab``, with the shipped policy flying seeded starts.

    .venv/bin/python -m bench.lab_realism table [--policies d4pg,zero] [--episodes 100] [--spot-lab-episodes 300] [--jobs 2]
    .venv/bin/python -m bench.lab_realism experiments [--policy d4pg]
    .venv/bin/python -m bench.lab_realism allocation [--samples 4000]
    .venv/bin/python -m bench.lab_realism realtime [--episodes 4]
"""

from __future__ import annotations

import argparse
import json
import math
import multiprocessing
import statistics
import time
from pathlib import Path

import numpy as np

from sim import params as P
from sim.realism import LAB_IMPERFECTIONS, REALISM
from sim.twin import TwinWorld
from sim.twin.lab.thrusters import Allocator

CONDITIONS = ("ideal", *LAB_IMPERFECTIONS, "spot-lab")
"""Rows of the robustness table."""
SEED = 0
"""Seed of the starts (the same starts under every condition)."""


def _quiet_torch() -> None:
    import torch

    torch.set_num_threads(1)  # one episode per process: batch-1 inference is fastest on one thread


def run_cell(job: tuple[str, str, int]) -> dict:
    """One table cell: ``episodes`` greedy twin episodes of a policy under a condition."""
    from policies.evaluation.evaluate import pymunk_episodes, summarise
    from policies.registry import load_policy

    policy_name, condition, episodes = job
    _quiet_torch()
    start = time.process_time()
    res = pymunk_episodes(load_policy(policy_name, seed=SEED), episodes, SEED, realism=condition)
    summary = summarise(res)
    return {
        "policy": policy_name,
        "realism": condition,
        "episodes": episodes,
        "capture_rate": summary["capture_rate"],
        "post_capture_spin_deg_s": summary["post_capture_rate_deg_s"]["mean_abs"],
        "fuel_N_s": summary["approach_fuel_n_s"]["all"]["mean"],
        "outcomes": summary["outcomes"],
        "cpu_s": round(time.process_time() - start, 1),
    }


def table(args) -> None:
    results_path = Path(args.results)
    cells = json.loads(results_path.read_text()) if results_path.exists() else {}
    policies = args.policies.split(",")
    jobs = []
    for policy in policies:
        for condition in args.conditions.split(","):
            episodes = args.spot_lab_episodes if condition == "spot-lab" else args.episodes
            key = f"{policy}/{condition}"
            if key not in cells or cells[key]["episodes"] != episodes:
                jobs.append((policy, condition, episodes))
    print(f"{len(jobs)} cells to run on {args.jobs} processes ({len(cells)} kept in {results_path})", flush=True)
    with multiprocessing.get_context("spawn").Pool(args.jobs) as pool:
        for cell in pool.imap_unordered(run_cell, jobs):
            cells[f"{cell['policy']}/{cell['realism']}"] = cell
            results_path.parent.mkdir(parents=True, exist_ok=True)
            results_path.write_text(json.dumps(cells, indent=1))
            print(
                f"  {cell['policy']} {cell['realism']}: capture {cell['capture_rate']:.1%} ({cell['cpu_s']} s)",
                flush=True,
            )
    print_table(cells, policies, args.conditions.split(","))


def print_table(cells: dict, policies: list[str], conditions: list[str]) -> None:
    """Markdown: one row per condition, capture rate / |post-capture spin| / fuel per policy."""
    head = "| condition | " + " | ".join(f"{p}: capture, \\|spin\\| °/s, fuel N·s" for p in policies) + " |"
    print(head)
    print("|---|" + "---|" * len(policies))
    for condition in conditions:
        row = [f"`{condition}`"]
        for policy in policies:
            c = cells.get(f"{policy}/{condition}")
            if c is None:
                row.append("")
                continue
            spin = "–" if c["post_capture_spin_deg_s"] is None else f"{c['post_capture_spin_deg_s']:.2f}"
            row.append(f"{c['capture_rate']:.0%} ({c['episodes']}), {spin}, {c['fuel_N_s']:.2f}")
        print("| " + " | ".join(row) + " |")


def experiments(args) -> None:
    from policies.evaluation.experiments import run_experiments
    from policies.registry import load_policy

    _quiet_torch()
    policy = load_policy(args.policy, seed=SEED)
    print(f"Table 4 in the twin, policy {args.policy}; lab (Fig. 6) mean post-capture rates in brackets")
    print("| run | ideal | spot-lab |")
    print("|---|---|---|")
    runs = {name: run_experiments(policy, "pymunk", realism=name) for name in ("ideal", "spot-lab")}
    for ic in P.TABLE4_INITIAL_CONDITIONS:
        cells = []
        for name in ("ideal", "spot-lab"):
            trials = [r for r in runs[name] if r["name"].startswith(ic)]
            captured = [r for r in trials if r["captured"]]
            rate = statistics.mean(r["post_capture_rate_deg_s"] for r in captured) if captured else None
            when = statistics.mean(r["capture_time_s"] for r in captured) if captured else None
            cells.append(
                f"{len(captured)}/{len(trials)} captured" + (f", at {when:.1f} s, {rate:+.2f} °/s" if captured else "")
            )
        print(f"| {ic} ({P.TABLE4_POST_CAPTURE_RATE_DEG_S[ic]:+.1f} °/s) | {cells[0]} | {cells[1]} |")
    for perturbation in ("push", "stop_and_turn"):
        cells = []
        for name in ("ideal", "spot-lab"):
            (r,) = [r for r in runs[name] if r["name"] == perturbation]
            cells.append(
                f"{r['outcome']}"
                + (f" at {r['capture_time_s']} s, {r['post_capture_rate_deg_s']:+.2f} °/s" if r["captured"] else "")
            )
        print(f"| {perturbation} (IC 2) | {cells[0]} | {cells[1]} |")


def controller_requests(episodes: int) -> np.ndarray:
    """The body-frame wrenches the thrusters are asked for, one per modulation period, while the shipped
    policy flies the twin under ``thrusters`` from seeded starts (N, 3)."""
    from policies.registry import load_policy

    _quiet_torch()
    policy = load_policy("d4pg", seed=SEED)
    world = TwinWorld(realism="thrusters", seed=SEED)
    wrenches = []
    for _ in range(episodes):
        obs = world.reset()
        for _ in range(P.MAX_EPISODE_STEPS):
            world.act(policy(obs[None])[0])
            for _ in range(round(P.CONTROL_DT / P.THRUSTER_MODULATION_PERIOD)):
                wrenches.append(world.lab_readout()["desired_wrench"])
                transition = world.advance(P.THRUSTER_MODULATION_PERIOD)
            obs, _, terminated, truncated, _ = transition
            if terminated or truncated:
                break
    return np.array(wrenches)


def allocation(args) -> None:
    a = Allocator()
    rng = np.random.default_rng(SEED)
    f = rng.uniform(-1, 1, (args.samples, 3)) * P.EFFORT_LIMITS[:3]
    angle = rng.uniform(-math.pi, math.pi, args.samples)
    c, s = np.cos(angle), np.sin(angle)
    box = np.stack([c * f[:, 0] + s * f[:, 1], -s * f[:, 0] + c * f[:, 1], f[:, 2]], axis=1)
    flight = controller_requests(args.episodes)
    periods = round(P.CONTROL_DT / a.period)
    print(
        f"allocation: {P.THRUSTERS_PER_PLATFORM} thrusters of {a.thrust} N, impulse bit {a.minimum_impulse_bit * 1e3} mN s, "
        f"period {a.period} s ({periods} per guidance step)"
    )
    for label, wrenches in (
        ("controller's limits, random attitudes", box),
        (f"in flight ({args.episodes} episodes)", flight),
    ):
        errors, reachable, costs = [], 0, []
        for w in wrenches:
            t0 = time.perf_counter()
            t = a.on_times(w)
            costs.append(time.perf_counter() - t0)
            assert (t >= 0).all()
            if np.abs(a.wrench(a.duties(w) * a.period) - w).max() < 1e-5:
                reachable += 1
                errors.append(a.normalised_error(t, w).max())
        costs_us = np.array(costs) * 1e6
        print(
            f"  {label}: {len(wrenches)} wrenches, {reachable / len(wrenches):.1%} within reach; "
            f"largest impulse error within reach {max(errors):.2f} bits (median {statistics.median(errors):.2f}); "
            f"cost median {np.median(costs_us):.0f} us, p90 {np.percentile(costs_us, 90):.0f} us per allocation, "
            f"median {periods * np.median(costs_us):.0f} us per guidance step"
        )


def realtime(args) -> None:
    from policies.registry import load_policy

    _quiet_torch()
    policy = load_policy("d4pg", seed=SEED)
    print(
        f"twin physics CPU time per simulated second, d4pg flying {args.episodes} seeded starts each (median over starts)"
    )
    figures = {}
    for name in ("ideal", "spot-lab"):
        world = TwinWorld(realism=name, seed=SEED)
        per_second = []
        for _ in range(args.episodes):
            obs, cpu = world.reset(), 0.0
            for _ in range(P.MAX_EPISODE_STEPS):
                action = policy(obs[None])[0]
                start = time.process_time()
                obs, _, terminated, truncated, _ = world.step(action)
                cpu += time.process_time() - start
                if terminated or truncated:
                    break
            per_second.append(cpu / world.time)
        figures[name] = statistics.median(per_second)
        print(f"  {name:9s} {figures[name] * 1e3:6.2f} ms per simulated s  {1 / figures[name]:5.0f}x real time")
    print(f"  spot-lab / ideal: {figures['spot-lab'] / figures['ideal']:.2f}x the cost")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="part", required=True)
    t = sub.add_parser("table")
    t.add_argument("--policies", default="d4pg,zero")
    t.add_argument("--conditions", default=",".join(CONDITIONS))
    t.add_argument("--episodes", type=int, default=100)
    t.add_argument("--spot-lab-episodes", type=int, default=300)
    t.add_argument("--jobs", type=int, default=2)
    t.add_argument("--results", default="out/lab_realism.json")
    t.set_defaults(func=table)
    e = sub.add_parser("experiments")
    e.add_argument("--policy", default="d4pg")
    e.set_defaults(func=experiments)
    a = sub.add_parser("allocation")
    a.add_argument("--samples", type=int, default=4000)
    a.add_argument("--episodes", type=int, default=5)
    a.set_defaults(func=allocation)
    r = sub.add_parser("realtime")
    r.add_argument("--episodes", type=int, default=4)
    r.set_defaults(func=realtime)
    args = parser.parse_args()
    for name in getattr(args, "conditions", "ideal").split(","):
        if name not in REALISM:
            parser.error(f"unknown condition {name!r}; expected some of {sorted(REALISM)}")
    args.func(args)


if __name__ == "__main__":
    main()
