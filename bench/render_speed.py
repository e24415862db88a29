"""Speed of video export: recording an episode headless, drawing its frames, encoding them, and the
whole ``capturelab render`` command.

Records one episode (default: the shipped policy from Table 4 IC 1 in the pymunk twin, captured at
about 52 s, then 5 s of coasting: about 1,700 frames at 30 fps), then prints

* recording: wall time of the simulation and the frame sampling;
* drawing: frames per second of :class:`app.export.scene2d.SceneRenderer` alone (median of ``--repeats``
  passes over the first ``--frames`` frames);
* encoding: frames per second of the mp4 (x264) and GIF writers on frames drawn beforehand;
* the command: wall and CPU time of ``capturelab render`` for the whole episode to mp4, start-up
  included, and that wall time per 60 s of video (goal: <= 60 s at 1280x720, 30 fps).

CPU time (this process and its children, all threads) is printed beside wall time because the
machine is shared: wall time grows with other jobs, CPU time much less.

    .venv/bin/python -m bench.render_speed [--policy d4pg] [--start ic1] [--sim pymunk] [--size 1280x720]
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import tempfile
import time
from pathlib import Path

import torch

from app.export.frames import FRAME_RATE, RecordedEpisode, record_episode
from app.export.scene2d import SceneRenderer
from app.export.video import parse_size, write_video
from policies.registry import load_policy

ROOT = Path(__file__).resolve().parents[1]


def cpu_seconds() -> float:
    """CPU time of this process and its finished children [s]."""
    t = os.times()
    return t.user + t.system + t.children_user + t.children_system


def timed(fn):
    wall, cpu = time.perf_counter(), cpu_seconds()
    result = fn()
    return result, time.perf_counter() - wall, cpu_seconds() - cpu


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--policy", default="d4pg")
    parser.add_argument("--start", default="ic1")
    parser.add_argument("--sim", default="pymunk")
    parser.add_argument("--size", default="1280x720")
    parser.add_argument("--frames", type=int, default=300, help="frames per drawing / encoding pass")
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    torch.set_num_threads(1)
    width, height = parse_size(args.size)
    policy = load_policy(args.policy, seed=0)

    episode, wall, cpu = timed(lambda: record_episode(policy, args.start, sim=args.sim))
    print(
        f"episode: {args.policy} from {args.start} in {args.sim}, {episode.outcome}, {len(episode.frames)} frames "
        f"({episode.duration:.1f} s simulated); recording {wall:.2f} s wall, {cpu:.2f} s CPU"
    )

    renderer = SceneRenderer(width, height)
    clip = RecordedEpisode(
        episode.frames[: args.frames], episode.frame_period, episode.policy, episode.start, episode.sim
    )
    n = len(clip.frames)
    rates = []
    for _ in range(args.repeats):
        _, wall, _ = timed(lambda: sum(1 for _ in renderer.render(clip)))
        rates.append(n / wall)
    print(f"drawing {width}x{height}: {statistics.median(rates):.0f} frames/s (median of {args.repeats} x {n} frames)")

    pictures = [p.copy() for p in renderer.render(clip)]
    with tempfile.TemporaryDirectory() as folder:
        for suffix in (".mp4", ".gif"):
            path = Path(folder) / f"clip{suffix}"
            rates = []
            for _ in range(args.repeats):
                _, wall, _ = timed(lambda path=path: write_video(iter(pictures), path, FRAME_RATE, renderer.palette()))
                rates.append(n / wall)
            size = path.stat().st_size / n / 1024
            print(f"encoding {suffix}: {statistics.median(rates):.0f} frames/s, {size:.1f} KiB per frame")

        out = Path(folder) / "episode.mp4"
        command = [str(ROOT / ".venv/bin/capturelab"), "render", "--policy", args.policy, "--start", args.start]
        command += ["--sim", args.sim, "--size", args.size, "--out", str(out)]
        done, wall, cpu = timed(lambda: subprocess.run(command, cwd=ROOT, capture_output=True, text=True, check=True))
        seconds = len(episode.frames) / FRAME_RATE
        print(done.stdout.strip())
        print(
            f"capturelab render: {wall:.1f} s wall, {cpu:.1f} s CPU for {seconds:.1f} s of video "
            f"({out.stat().st_size / 1e6:.1f} MB); {wall * 60 / seconds:.1f} s wall per 60 s of video"
        )


if __name__ == "__main__":
    main()
