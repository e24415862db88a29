"""What one redraw of a flying world's live scene costs its server: thread CPU per
:meth:`app.viewer.scene.bodies.PlaygroundScene.update` (one message batch, as the render thread
sends it), with the scene's own node updates (:mod:`app.viewer.scene.updates`) and, for
reference, with viser's ``position`` / ``wxyz`` / ``points`` setters in their place.

It also prints what a full trail (:data:`app.viewer.scene.trail.TRAIL_POINTS` points) costs per
redraw while its point moves a trail spacing or more every redraw, so that every redraw adds a
point and every third sends the trail (:data:`app.viewer.scene.trail.TRAIL_RATE`).

The frames are those of the shipped policy flying headless from Table 4 IC 1, one per 0.2 s
guidance step up to the capture (then the same start again), so each moves the chaser's base, its
arm and the target; the scene is on a bare viser
server with no tab connected (the messages are queued as for a tab; sending them is the event
loop's part, not measured here). The two ways alternate ``--repeats`` times over the same
frames, and the medians and the median of the paired ratios are printed (the VM is shared:
thread CPU time moves with it less than wall time, the pairs' ratio least).

    .venv/bin/python -m bench.scene_redraw [--frames 1200] [--repeats 7]
"""

from __future__ import annotations

import argparse
import contextlib
import io
import statistics
import time

import numpy as np
import viser

import app.viewer.scene.bodies as bodies_module
import app.viewer.scene.trail as trail_module
from app.session.live import LiveSession
from app.viewer.scene.bodies import PlaygroundScene
from app.viewer.scene.trail import TRAIL_POINTS, TRAIL_SPACING, Trail, polyline_segments


def viser_set_position(handle, position) -> None:
    handle.position = position


def viser_set_wxyz(handle, wxyz) -> None:
    handle.wxyz = wxyz


def viser_set_points(handle, points) -> None:
    handle.points = points


WAYS = {
    "scene's updates": (bodies_module.set_position, bodies_module.set_wxyz, bodies_module.set_points),
    "viser's setters": (viser_set_position, viser_set_wxyz, viser_set_points),
}


def flown_frames(n: int) -> list:
    """``n`` scene frames of flight before a capture, one per guidance step (a new episode from
    the same start after each capture)."""
    session = LiveSession("d4pg", initial_condition="ic1")
    frames = []
    while len(frames) < n:
        session.step_once()
        frame = session.frame()
        if frame.captured:
            session.reset()
        else:
            frames.append(frame)
    return frames


def use(setters: tuple) -> None:
    """Draw the scene with ``setters`` (position, wxyz, points)."""
    bodies_module.set_position, bodies_module.set_wxyz, bodies_module.set_points = setters
    trail_module.set_points = setters[2]


def redraw_cost(scene: PlaygroundScene, server: viser.ViserServer, frames: list) -> float:
    """Mean thread CPU per redraw over ``frames`` [µs] (the trails restarted first)."""
    scene._episode_id = None
    clock, start = 0.0, time.thread_time()
    for frame in frames:
        clock += 1 / 24
        with server.atomic():
            scene.update(frame, now=clock)
    return (time.thread_time() - start) / len(frames) * 1e6


def trail_cost(server: viser.ViserServer, redraws: int) -> float:
    """Mean thread CPU per :meth:`Trail.add` [µs] of a full trail whose point moves 1.3 trail
    spacings every redraw at 24 redraws a second."""
    handle = server.scene.add_line_segments("/bench_trail", polyline_segments(np.zeros((0, 2)), 0.0), (255, 255, 255))
    trail = Trail(handle, 0.0)
    step = 1.3 * TRAIL_SPACING

    def point(k: int) -> np.ndarray:
        return np.array([0.5 + step * k * 0.6, 0.5 + step * k * 0.8])

    for k in range(TRAIL_POINTS + 10):  # fill it
        trail.add(point(k), k / 24, k / 24)
    first = TRAIL_POINTS + 10
    start = time.thread_time()
    for k in range(first, first + redraws):
        trail.add(point(k), k / 24, k / 24)
    return (time.thread_time() - start) / redraws * 1e6


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--frames", type=int, default=1200)
    parser.add_argument("--repeats", type=int, default=7)
    args = parser.parse_args()
    frames = flown_frames(args.frames)
    with contextlib.redirect_stdout(io.StringIO()):
        server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    try:
        scene = PlaygroundScene(server)
        costs: dict[str, list[float]] = {way: [] for way in WAYS}
        for _ in range(args.repeats):
            for way, setters in WAYS.items():
                use(setters)
                costs[way].append(redraw_cost(scene, server, frames))
        use(WAYS["scene's updates"])
        trails = [trail_cost(server, 600) for _ in range(args.repeats)]
    finally:
        with contextlib.redirect_stdout(io.StringIO()):
            server.stop()
    for way, values in costs.items():
        print(f"{way:>16}: {statistics.median(values):6.0f} µs thread CPU per redraw (median of {args.repeats})")
    ratios = [a / b for a, b in zip(costs["scene's updates"], costs["viser's setters"], strict=True)]
    print(f"ratio, paired: {statistics.median(ratios):.2f} (range {min(ratios):.2f} to {max(ratios):.2f})")
    print(f"a full, moving trail: {statistics.median(trails):.1f} µs thread CPU per redraw (median of {args.repeats})")


if __name__ == "__main__":
    main()
