"""Size and speed of the interactive 3-D replay: recording an episode headless, building the page
from viser's recording, and opening it offline in Chromium.

Records one episode (default: the shipped policy from Table 4 IC 1 in the pymunk twin, captured at
about 52 s, then coasting: the longest of the three Table 4 cases), then prints

* recording: wall time of the simulation and frame sampling (30 frames per simulated second);
* building: wall time of :func:`app.export.replay3d.replay_html` (median of ``--repeats``);
* the page's size [MB] (goal: <= 5 MB for a 60 s episode) and how much of it is the player;
* opening: wall time from ``goto(file://...)`` with the network cut off until the chaser is in the
  scene (median of ``--repeats`` fresh tabs; goal: <= 3 s).

    .venv/bin/python -m bench.replay_export [--policy d4pg] [--start ic1] [--sim pymunk] [--repeats 3]
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

import torch

from app.export.frames import FRAME_RATE, record_episode
from app.export.replay3d import replay_html
from policies.registry import load_policy
from tests.support.browser import CHROMIUM, CHROMIUM_ARGS

READY = "() => window.__viserMutable?.nodeRefFromName?.['/chaser'] !== undefined"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--policy", default="d4pg")
    parser.add_argument("--start", default="ic1")
    parser.add_argument("--sim", default="pymunk")
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    torch.set_num_threads(1)

    started = time.perf_counter()
    episode = record_episode(load_policy(args.policy, seed=0), args.start, sim=args.sim, frame_period=1 / FRAME_RATE)
    recording = time.perf_counter() - started
    builds, html = [], ""
    for _ in range(args.repeats):
        started = time.perf_counter()
        html = replay_html(episode)
        builds.append(time.perf_counter() - started)
    size = len(html.encode())
    player = (Path(__import__("viser").__file__).parent / "client" / "build" / "index.html").stat().st_size

    from playwright.sync_api import sync_playwright

    opens = []
    with tempfile.TemporaryDirectory() as folder, sync_playwright() as p:
        path = Path(folder) / "replay.html"
        path.write_text(html, encoding="utf-8")
        browser = p.chromium.launch(executable_path=CHROMIUM, headless=True, args=CHROMIUM_ARGS)
        for _ in range(args.repeats):
            context = browser.new_context(viewport={"width": 1280, "height": 720}, offline=True)
            context.route("http*://**", lambda route: route.abort())
            page = context.new_page()
            started = time.perf_counter()
            page.goto(path.as_uri())
            page.wait_for_function(READY, timeout=30_000)
            opens.append(time.perf_counter() - started)
            context.close()
        browser.close()

    ending = episode.outcome or "cut short"
    print(
        f"episode: {episode.policy} from {episode.start} in {episode.sim}, {ending}, {episode.duration:.1f} s simulated, {len(episode.frames)} frames"
    )
    print(f"recording: {recording:.2f} s wall")
    print(f"building the page: median {statistics.median(builds):.2f} s (of {args.repeats})")
    print(
        f"page: {size / 1e6:.2f} MB ({(size - player) / 1e6:.2f} MB of recording, {player / 1e6:.2f} MB of player); per 60 s: {size / 1e6 * 60 / episode.duration:.2f} MB"
    )
    print(
        f"opening offline in Chromium until the scene is there: median {statistics.median(opens):.2f} s (of {args.repeats})"
    )


if __name__ == "__main__":
    main()
