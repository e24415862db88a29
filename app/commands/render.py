"""``capturelab render``: fly one episode headless and write it as an mp4 video, an animated
GIF or an interactive 3-D replay page.

    capturelab render --policy d4pg --start ic2 --out capture.mp4
    capturelab render --policy d4pg --start 7 --sim analytic --speed 4 --out seed7.mp4
    capturelab render --start ic1 --size 640x360 --duration 20 --out slide.gif
    capturelab render --start ic2 --out capture.html

Every argument is checked before anything runs: an unknown policy or start, a speed, size or
duration out of range, or an output name that does not end in .mp4, .gif or .html stops the
command with a message naming the value and exit status 2, and no file is written. Progress
bars go to stderr; the file appears only once it is complete (see :mod:`app.export.files`). A replay
plays in real time with its own speed control, so ``--speed`` and ``--size`` apply to videos.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

from app.export.files import DEFAULT_SIZE as EXPORT_SIZE
from app.export.files import FORMATS, REPLAY_SUFFIX, export_format, frame_period
from app.export.frames import FRAME_RATE, SIMULATORS, TABLE4_STARTS, parse_start
from app.export.video import SPEED_RANGE, check_speed, parse_size
from sim import params as P

DEFAULT_SIZE = "x".join(str(n) for n in EXPORT_SIZE)


def _checked(parse):
    """An argparse ``type`` that reports a ValueError's message (argparse then exits with status 2)."""

    def check(text):
        try:
            return parse(text)
        except ValueError as exc:
            raise argparse.ArgumentTypeError(str(exc)) from None

    check.__name__ = parse.__name__
    return check


def _policy(name: str):
    from policies.registry import load_policy

    return load_policy(name, seed=0)


def _start(text: str) -> str:
    parse_start(text)
    return text


def _size(text: str) -> tuple[int, int]:
    from app.export.scene2d import SceneRenderer

    size = parse_size(text)
    SceneRenderer(*size)  # refuses a frame too small, or too narrow for its panel
    return size


def _duration(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise ValueError(f"duration {text!r} is not a number of seconds") from None
    if not (math.isfinite(value) and value > 0):
        raise ValueError(f"duration {text!r} must be a positive number of seconds")
    return value


def _out(text: str) -> Path:
    export_format(text)
    return Path(text)


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "render",
        help="fly one episode headless and write it as an mp4 video, an animated GIF or a 3-D replay page",
        description="Fly one episode headless and write the 2-D scene with its readouts as a video, "
        "or the 3-D scene as a self-contained replay page that plays offline.",
    )
    p.add_argument(
        "--policy", type=_checked(_policy), default="d4pg", help="d4pg, classical, zero, random, or a .pt weights file"
    )
    p.add_argument(
        "--start",
        type=_checked(_start),
        default=TABLE4_STARTS[0],
        help=f"{' | '.join(TABLE4_STARTS)} (paper Table 4) or a seed of a Table 3 draw (default %(default)s)",
    )
    p.add_argument("--sim", choices=SIMULATORS, default=SIMULATORS[0], help="simulator (default %(default)s)")
    p.add_argument(
        "--speed",
        type=_checked(check_speed),
        default=1.0,
        help=f"simulated seconds per second of video, {SPEED_RANGE[0]:g} to {SPEED_RANGE[1]:g} (default 1: real time)",
    )
    p.add_argument(
        "--size", type=_checked(_size), default=DEFAULT_SIZE, help="WIDTHxHEIGHT in pixels (default %(default)s)"
    )
    p.add_argument(
        "--duration",
        type=_checked(_duration),
        default=None,
        help=f"stop after this many simulated seconds (default: the whole episode, at most {P.MAX_EPISODE_STEPS * P.CONTROL_DT:g} s)",
    )
    p.add_argument("--out", type=_checked(_out), required=True, help=f"output file, {', '.join(FORMATS)}")
    p.set_defaults(func=run)


def run(args) -> int:
    import time

    import torch
    from tqdm import tqdm

    from app.export.files import write_export
    from app.export.frames import record_episode

    torch.set_num_threads(1)  # one small forward pass per 0.2 s: threads only add contention
    policy, (width, height) = args.policy, args.size
    suffix = export_format(args.out)
    started = time.perf_counter()
    with tqdm(total=None, unit=" s", desc="simulating", file=sys.stderr, leave=False) as bar:

        def progress(t: float) -> None:
            bar.update(t - bar.n)

        episode = record_episode(
            policy,
            args.start,
            sim=args.sim,
            frame_period=frame_period(suffix, args.speed),
            duration=args.duration,
            progress=progress,
        )

    def frames(pictures):
        return tqdm(pictures, total=len(episode.frames), unit=" frames", desc="rendering", file=sys.stderr)

    written = write_export(episode, args.out, size=(width, height), speed=args.speed, frames=frames)
    ending = episode.outcome or "cut short"
    if episode.capture_time is not None:
        ending += f" at {episode.capture_time:.1f} s"
    if suffix == REPLAY_SUFFIX:
        what = f"{episode.duration:.1f} s of 3-D replay, {written / 1e6:.2f} MB"
    else:
        what = f"{written} frames, {written / FRAME_RATE:.1f} s at {FRAME_RATE:g} fps, {width}x{height}"
    print(
        f"wrote {args.out}: {what}; {episode.policy} from {episode.start} in {episode.sim}: {ending}; "
        f"{time.perf_counter() - started:.1f} s"
    )
    return 0
