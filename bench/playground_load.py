"""Load benchmark of the live playground: N websocket clients on loopback.

For each speed (default 1x and 10x) and client count N (default 1, 10, 30) it starts the
playground server (:class:`app.server.PlaygroundServer`, Table 4 IC 1, auto-restart), connects
N viewer websocket clients to its ``/viser`` relay (the path a browser tab takes) from a
separate process (so decoding their traffic does not steal the server's interpreter), and
reports:

* real time: simulated seconds advanced / (wall seconds x speed) over the window;
* scene updates per second reaching each client (message batches carrying a scene-node
  update; viser sends at most 60 batches/s), median and minimum over the clients;
* drag-to-response delay: client 0 sends the browser's drag-start message on the chaser and
  waits for the scene to draw the drag's spring arrow (the world has grabbed the chaser), and
  for the chaser to have moved 1 mm towards the pointer; medians over ``--drags`` trials.

Goals: real time held at 10x with 30 clients, >= 30 scene updates/s per client,
drag-to-response <= 100 ms.

    .venv/bin/python -m bench.playground_load [--clients 1 10 30] [--speeds 1 10] [--seconds 8]
"""

from __future__ import annotations

import argparse
import asyncio
import multiprocessing as mp
import statistics
import threading
import time

import numpy as np
import zstandard

from app.server import PlaygroundServer
from tests.support.viewer_client import SUBPROTOCOL, camera_message, decode_batch, drag_message

SCENE_MESSAGES = {
    "SetPositionMessage",
    "SetOrientationMessage",
    "SceneNodeUpdateMessage",
    "SetSceneNodeVisibilityMessage",
}
DRAG_OFFSET = np.array([0.15, 0.0])
"""Where the pointer goes relative to the grab point [m]."""


class ChaserTrack:
    """The chaser's drawn position as a client sees it, with a wall-clock velocity estimate."""

    def __init__(self):
        self.position = self.velocity = None
        self.time = 0.0

    def update(self, messages: list[dict], now: float) -> None:
        for m in messages:
            if m["type"] == "SetPositionMessage" and m.get("name") == "/chaser":
                p = np.array(m["position"][:2])
                if self.position is not None and now > self.time:
                    self.velocity = (p - self.position) / (now - self.time)
                self.position, self.time = p, now

    def coasting(self, since: float):
        """A function of time giving where the chaser would be without a push from ``since`` on."""
        p0, t0 = self.position.copy(), self.time
        v = np.zeros(2) if self.velocity is None else self.velocity.copy()
        return lambda now: p0 + v * (now - t0)


async def client(
    url: str, index: int, ready: asyncio.Event, start_at: list, seconds: float, drags: int, results: dict
) -> None:
    import websockets

    decompressor = zstandard.ZstdDecompressor()
    async with websockets.connect(url, subprotocols=[SUBPROTOCOL], max_size=None, compression=None) as ws:
        await ws.send(camera_message())
        chaser = ChaserTrack()

        async def receive() -> tuple[list[dict], float]:
            messages = decode_batch(await ws.recv(), decompressor)
            now = time.monotonic()
            chaser.update(messages, now)
            return messages, now

        async def drain(duration: float) -> None:
            end = time.monotonic() + duration
            while time.monotonic() < end:
                try:
                    await asyncio.wait_for(receive(), timeout=max(end - time.monotonic(), 0.001))
                except TimeoutError:
                    return

        counted, t_first = 0, None
        if index == 0:
            ready.set()
        while True:
            messages, now = await receive()
            if start_at and now >= start_at[0]:
                if t_first is None:
                    t_first = now
                if now - t_first >= seconds:
                    break
                if any(m["type"] in SCENE_MESSAGES for m in messages):
                    counted += 1
        results.setdefault("rates", []).append(counted / seconds)
        if index != 0 or drags == 0:
            await drain(0.5 + drags * 1.5)  # stay connected (and loading the server) during the drags
            return
        arrow_delays, move_delays = [], []
        direction = DRAG_OFFSET / np.linalg.norm(DRAG_OFFSET)
        for trial in range(drags):
            await drain(1.0)  # let the previous drag's messages pass
            sign = 1.0 if trial % 2 == 0 else -1.0
            grab, pointer = chaser.position.copy(), chaser.position + sign * DRAG_OFFSET
            sent = time.monotonic()
            coasting = chaser.coasting(sent)
            await ws.send(drag_message("start", grab, pointer))
            arrow = moved = None
            while (arrow is None or moved is None) and time.monotonic() - sent < 3.0:
                messages, now = await receive()
                if arrow is None and any(m.get("name") == "/drag_force" and m.get("visible", True) for m in messages):
                    arrow = now - sent
                if moved is None and chaser.time == now:
                    ahead = np.dot(chaser.position - coasting(now), sign * direction)
                    if ahead > 1e-3:
                        moved = now - sent
            await ws.send(drag_message("end", chaser.position, pointer))
            arrow_delays.append(arrow if arrow is not None else float("nan"))
            move_delays.append(moved if moved is not None else float("nan"))
        results["arrow_delays"] = arrow_delays
        results["move_delays"] = move_delays


def run_clients(url: str, n: int, seconds: float, drags: int, warmup: float, queue) -> None:
    """Child process: N clients; puts {rates, arrow_delays, move_delays} on ``queue``."""

    async def main():
        results: dict = {}
        ready = asyncio.Event()
        start_at: list = []
        tasks = [asyncio.create_task(client(url, i, ready, start_at, seconds, drags, results)) for i in range(n)]
        await ready.wait()
        await asyncio.sleep(warmup)  # let every client receive the scene backlog
        start_at.append(time.monotonic())
        queue.put(("window_start", time.time()))
        await asyncio.gather(*tasks)
        queue.put(("results", results))

    asyncio.run(main())


def measure(speed: float, n: int, seconds: float, drags: int, policy: str) -> dict:
    server = PlaygroundServer(
        policy=policy, initial_condition="ic1", speed=speed, auto_restart=True, restart_delay_s=0.0
    ).start()
    viewer_url = server.url.replace("http://", "ws://") + "/viser"
    sim_time = [0.0]
    lock = threading.Lock()

    def on_event(event):
        if event["type"] == "step":
            with lock:
                sim_time[0] += 0.2

    server.session.subscribe(on_event)
    ctx = mp.get_context("spawn")
    queue = ctx.Queue()
    child = ctx.Process(target=run_clients, args=(viewer_url, n, seconds, drags, 2.0 + 0.05 * n, queue))
    child.start()
    try:
        kind, _ = queue.get(timeout=120)
        assert kind == "window_start"
        wall0 = time.monotonic()
        with lock:
            sim0 = sim_time[0]
        time.sleep(seconds)
        with lock:
            sim1 = sim_time[0]
        wall1 = time.monotonic()
        kind, results = queue.get(timeout=120 + drags * 5)
        child.join(30)
    finally:
        if child.is_alive():
            child.kill()
        server.stop()
    rates = results["rates"]
    return {
        "speed": speed,
        "clients": n,
        "realtime": (sim1 - sim0) / ((wall1 - wall0) * speed),
        "updates_median": statistics.median(rates),
        "updates_min": min(rates),
        "arrow_ms": 1000 * float(np.nanmedian(results.get("arrow_delays", [np.nan]))),
        "move_ms": 1000 * float(np.nanmedian(results.get("move_delays", [np.nan]))),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--clients", type=int, nargs="+", default=[1, 10, 30])
    parser.add_argument("--speeds", type=float, nargs="+", default=[1.0, 10.0])
    parser.add_argument("--seconds", type=float, default=8.0, help="measurement window per case [s]")
    parser.add_argument("--drags", type=int, default=6, help="drag trials per case")
    parser.add_argument("--policy", default="d4pg", help="policy flown (d4pg falls back to zero if not shipped)")
    args = parser.parse_args()
    print(
        f"{'speed':>5} {'clients':>7} {'real time':>9} {'updates/s/client (median, min)':>31} "
        f"{'drag->arrow ms':>14} {'drag->1 mm ms':>13}"
    )
    for speed in args.speeds:
        for n in args.clients:
            r = measure(speed, n, args.seconds, args.drags, args.policy)
            print(
                f"{r['speed']:>5g} {r['clients']:>7d} {r['realtime']:>9.3f} "
                f"{r['updates_median']:>22.1f}, {r['updates_min']:>6.1f} "
                f"{r['arrow_ms']:>14.0f} {r['move_ms']:>13.0f}",
                flush=True,
            )


if __name__ == "__main__":
    main()
