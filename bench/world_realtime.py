"""Wall time per simulated second of the pymunk twin over a full guided episode with capture.

The chaser starts 0.2 m short of the docked pose of a target spinning at 1 deg/s; the PD docking
guidance (tests/support/guidance.py) flies it through the feed-forward controller at 5 Hz until the rigid
capture, after which the combined body coasts to the end of the 60 s run. Each repeat builds a
fresh world. Prints medians over the repeats: the whole run, the guided phase and the
post-capture phase, in ms per simulated second and as a real-time factor (goal: >= 100x on
one core at the default settings). The figures are this process's CPU time
(``time.process_time``: time on one core, robust to other jobs sharing the machine); the
wall-clock figure of the whole run is printed beside it.

    .venv/bin/python -m bench.world_realtime [--repeats 5] [--substep 0.001] [--iterations 30]
"""

from __future__ import annotations

import argparse
import math
import statistics
import time

import numpy as np

from sim import params as P
from sim.twin import TwinConfig, TwinWorld
from tests.support.guidance import PDGuidance, approach_start

SPIN = math.radians(1.0)
"""Target spin of the benchmark episode [rad/s]."""
APPROACH_BACK_OFF = 0.2
"""Start this far short of the docked pose [m]."""


def one_episode(config: TwinConfig) -> dict[str, float]:
    world = TwinWorld(config=config)
    obs = world.reset(approach_start(SPIN, APPROACH_BACK_OFF))
    guidance = PDGuidance.dock()
    wall_start, start = time.perf_counter(), time.process_time()
    for _ in range(P.MAX_EPISODE_STEPS):
        obs, _, terminated, truncated, info = world.step(guidance(obs))
        if terminated or truncated:
            break
    guided_cpu, guided_sim = time.process_time() - start, world.time
    if info["status"] != "captured":
        raise RuntimeError(f"the benchmark episode ended {info['status']!r}, not captured")
    while world.time < P.MAX_EPISODE_STEPS * P.CONTROL_DT - 1e-9:
        world.step(np.zeros(6))
    total_cpu, total_wall = time.process_time() - start, time.perf_counter() - wall_start
    return {
        "total": total_cpu / world.time,
        "guided": guided_cpu / guided_sim,
        "post_capture": (total_cpu - guided_cpu) / (world.time - guided_sim),
        "wall": total_wall / world.time,
        "capture_time": guided_sim,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--substep", type=float, default=TwinConfig.substep)
    parser.add_argument("--iterations", type=int, default=TwinConfig.iterations)
    args = parser.parse_args()
    config = TwinConfig(substep=args.substep, iterations=args.iterations)
    runs = [one_episode(config) for _ in range(args.repeats)]
    print(
        f"pymunk twin, substep {config.substep * 1e3:g} ms, {config.iterations} iterations "
        f"({config.capture_iterations} once captured), {args.repeats} repeats; capture at "
        f"{runs[0]['capture_time']:.1f} s of a 60 s run"
    )
    for phase in ("total", "guided", "post_capture", "wall"):
        seconds = statistics.median(r[phase] for r in runs)
        label = "whole run, wall clock" if phase == "wall" else f"{phase}, CPU"
        print(f"  {label:22s} {seconds * 1e3:7.2f} ms per simulated s   {1 / seconds:7.0f}x real time")


if __name__ == "__main__":
    main()
