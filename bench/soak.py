"""Soak test of the whole server: 30 simulated clients for a long run at 10x speed.

One process runs what ``capturelab serve --token T`` runs (:class:`app.server.PlaygroundServer`:
live loop, viser viewer, FastAPI on loopback, classroom mode). A second process (so the
clients' work does not steal the server's interpreter) runs the clients. Each client:

* watches the scene through the landing page's path, the ``/viser`` websocket relay
  (two in three carry the token, the rest are read-only tabs);
* sends a stream of random API calls, valid and invalid (out-of-range, non-finite,
  malformed, unknown fields, unknown episodes, missing or wrong token), with 0.05-0.6 s
  think time; valid ones include reset, spin, policy, pause/step/resume, speed 10,
  perturbations and telemetry downloads;
* now and then drags the chaser (viser's drag messages: start, updates, end);
* every fifth client also follows ``/api/stream``.

It reports requests served and their status codes by class (there must be no 5xx),
transport errors, drags, messages received, the loop's real-time factor (the session's own
measure, sampled each second while running, and simulated seconds advanced over unpaused
wall time x speed) and the server's resident memory at the start and the end.

    nice -n 10 .venv/bin/python -m bench.soak [--minutes 10] [--clients 30] [--speed 10]
"""

from __future__ import annotations

import argparse
import asyncio
import json
import multiprocessing as mp
import random
import statistics
import threading
import time
from collections import Counter

import httpx
import numpy as np
import websockets

from app.server import PlaygroundServer, ServerOptions
from app.session.limits import HISTORY_LIMIT, INITIAL_CONDITIONS
from sim import params as P
from tests.support.viewer_client import SUBPROTOCOL, camera_message, drag_message

TOKEN = "soak-test-token"
WARMUP_S = 5.0
HISTORY = HISTORY_LIMIT
"""Finished episodes the server keeps (``capturelab serve``'s default)."""


def rss_mib() -> float:
    """Resident memory of this process [MiB]."""
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
    return float("nan")


# ------------------------------------------------------------------------------------ clients
def random_call(rng: random.Random, policies: list[str]) -> tuple[str, str, dict]:
    """(method, path, httpx keyword arguments) of one random request, valid or not."""
    valid = rng.random() < 0.7
    fields = dict(
        x_c=rng.uniform(0.2, 3.3),
        y_c=rng.uniform(0.2, 2.2),
        q_c_deg=rng.uniform(-180, 180),
        q1_deg=rng.uniform(-90, 90),
        q2_deg=rng.uniform(-90, 90),
        q3_deg=rng.uniform(-90, 90),
        x_t=rng.uniform(0.3, 3.2),
        y_t=rng.uniform(0.3, 2.1),
        q_t_deg=rng.uniform(-180, 180),
        qd_t_deg_per_s=rng.uniform(-20, 20),
    )
    if valid:
        choices = [
            ("GET", "/api/state", {}),
            ("GET", "/api/state", {}),
            ("GET", "/api/episodes", {}),
            ("GET", "/api/policies", {}),
            ("GET", "/api/info", {}),
            (
                "GET",
                f"/api/episodes/{rng.randint(1, 40)}/telemetry",
                {"params": {"format": rng.choice(["csv", "json"])}},
            ),
            ("POST", "/api/spin", {"json": {"deg_per_s": rng.uniform(-20, 20)}}),
            ("POST", "/api/speed", {"json": {"factor": 10.0}}),
            ("POST", "/api/reset", {"json": {"preset": rng.choice(INITIAL_CONDITIONS)}}),
            ("POST", "/api/reset", {"json": {"preset": "random", "seed": rng.randint(0, 2**32 - 1)}}),
            ("POST", "/api/reset", {"json": {"initial_conditions": fields}}),
            ("POST", "/api/policy", {"json": {"name": rng.choice(policies)}}),
            (
                "POST",
                "/api/perturb",
                {
                    "json": {
                        "kind": "impulse",
                        "body": rng.choice(["chaser", "target"]),
                        "impulse_x": rng.uniform(-0.7, 0.7),
                        "impulse_y": rng.uniform(-0.7, 0.7),
                    }
                },
            ),
            (
                "POST",
                "/api/perturb",
                {
                    "json": {
                        "kind": "move",
                        "body": rng.choice(["chaser", "target"]),
                        "x": rng.uniform(0.2, 3.3),
                        "y": rng.uniform(0.2, 2.2),
                        "angle_deg": rng.uniform(-180, 180),
                    }
                },
            ),
            ("POST", "/api/perturb", {"json": {"kind": rng.choice(["stop_target", "push_chaser", "release_capture"])}}),
            ("PAUSE-STEP-RESUME", "", {}),
        ]
    else:
        choices = [
            ("POST", "/api/spin", {"json": {"deg_per_s": rng.choice([25.0, -300.0, "fast", None])}}),
            ("POST", "/api/spin", {"content": b'{"deg_per_s": NaN}', "headers": {"content-type": "application/json"}}),
            ("POST", "/api/spin", {"content": b"{not json", "headers": {"content-type": "application/json"}}),
            ("POST", "/api/speed", {"json": {"factor": rng.choice([0.0, 11.0, -1.0, 1e308])}}),
            ("POST", "/api/reset", {"json": {"preset": "ic7"}}),
            ("POST", "/api/reset", {"json": {"initial_conditions": dict(fields, q1_deg=120.0)}}),
            ("POST", "/api/reset", {"json": {"preset": "ic1", "seed": 3}}),
            ("POST", "/api/step", {"json": {"steps": rng.choice([0, -5, 10_000])}}),
            ("POST", "/api/policy", {"json": {"name": "/etc/passwd"}}),
            (
                "POST",
                "/api/perturb",
                {"json": {"kind": "impulse", "body": "chaser", "impulse_x": 50.0, "impulse_y": 0.0}},
            ),
            ("POST", "/api/perturb", {"json": {"kind": "move", "body": "moon", "x": 1, "y": 1, "angle_deg": 0}}),
            ("POST", "/api/perturb", {"json": {"kind": "teleport"}}),
            ("POST", "/api/spin", {"json": {"deg_per_s": 5.0}, "headers": {"Authorization": "Bearer wrong"}}),
            ("GET", "/api/episodes/999999/telemetry", {}),
            ("GET", "/api/episodes/abc/telemetry", {}),
            ("GET", "/api/nowhere", {}),
        ]
    return rng.choice(choices)


async def api_client(index: int, base: str, stop_at: float, stats: dict, policies: list[str]) -> None:
    rng = random.Random(index)
    headers = {"Authorization": f"Bearer {TOKEN}"} if index % 3 else {}
    async with httpx.AsyncClient(base_url=base, headers=headers, timeout=30.0) as http:

        async def send(method, path, kwargs):
            try:
                reply = await http.request(method, path, **kwargs)
            except httpx.HTTPError as exc:
                stats["transport"][type(exc).__name__] += 1
                return None
            stats["status"][reply.status_code] += 1
            return reply

        while time.monotonic() < stop_at:
            if rng.random() < 0.08:
                await drag(index, stop_at, rng, stats, http)
            else:
                method, path, kwargs = random_call(rng, policies)
                if method == "PAUSE-STEP-RESUME":  # an instructor's pause, a few single steps, resume
                    await send("POST", "/api/pause", {})
                    await send("POST", "/api/step", {"json": {"steps": rng.randint(1, 5)}})
                    await send("POST", "/api/resume", {})
                else:
                    await send(method, path, kwargs)
            await asyncio.sleep(rng.uniform(0.05, 0.6))


async def drag(index: int, stop_at: float, rng: random.Random, stats: dict, http: httpx.AsyncClient) -> None:
    """A plain drag on the chaser through this client's viser connection (start, updates, end)."""
    ws = stats["viewers"].get(index)
    if ws is None:
        return
    try:
        chaser = (await http.get("/api/state")).json()["chaser"]
    except (httpx.HTTPError, ValueError, KeyError):
        return
    grab = np.array([chaser["x"], chaser["y"]])
    offset = np.array([rng.uniform(-0.6, 0.6), rng.uniform(-0.6, 0.6)])  # may leave the table: clamped
    try:
        await ws.send(drag_message("start", grab, grab))
        for k in range(1, 6):
            await ws.send(drag_message("update", grab, grab + offset * k / 5))
            await asyncio.sleep(0.05)
        await ws.send(drag_message("end", grab, grab + offset))
        stats["drags"] += 1
    except websockets.WebSocketException:
        if time.monotonic() < stop_at:  # the viewer closing at the end is not an error
            stats["transport"]["drag"] += 1


async def viewer(index: int, base: str, stop_at: float, stats: dict) -> None:
    """A tab watching the scene through the /viser relay (with the token for two in three)."""
    query = f"?token={TOKEN}" if index % 3 else ""
    url = base.replace("http://", "ws://") + "/viser" + query
    try:
        async with websockets.connect(
            url, subprotocols=[SUBPROTOCOL], max_size=None, compression=None, open_timeout=30
        ) as ws:
            await ws.send(camera_message())
            stats["viewers"][index] = ws
            while time.monotonic() < stop_at:
                try:
                    await asyncio.wait_for(ws.recv(), timeout=max(0.01, stop_at - time.monotonic()))
                    stats["viser_messages"] += 1
                except TimeoutError:
                    break
    except (OSError, websockets.WebSocketException) as exc:
        stats["transport"][f"viser {type(exc).__name__}"] += 1
    finally:
        stats["viewers"].pop(index, None)


async def streamer(base: str, stop_at: float, stats: dict) -> None:
    url = base.replace("http://", "ws://") + "/api/stream"
    try:
        async with websockets.connect(url, open_timeout=30) as ws:
            while time.monotonic() < stop_at:
                try:
                    message = await asyncio.wait_for(ws.recv(), timeout=max(0.01, stop_at - time.monotonic()))
                except TimeoutError:
                    break
                stats["stream_messages"] += 1
                if json.loads(message)["type"] == "step":
                    stats["stream_steps"] += 1
    except (OSError, websockets.WebSocketException) as exc:
        stats["transport"][f"stream {type(exc).__name__}"] += 1


def run_clients(base: str, n: int, seconds: float, policies: list[str], queue) -> None:
    """Child process: n clients for ``seconds``; puts the tallies on ``queue``."""

    async def main():
        stats = {
            "status": Counter(),
            "transport": Counter(),
            "drags": 0,
            "viser_messages": 0,
            "stream_messages": 0,
            "stream_steps": 0,
            "viewers": {},
        }
        stop_at = time.monotonic() + seconds
        tasks = [viewer(i, base, stop_at, stats) for i in range(n)]
        tasks += [streamer(base, stop_at, stats) for i in range(0, n, 5)]
        await asyncio.sleep(0)
        tasks += [api_client(i, base, stop_at, stats, policies) for i in range(n)]
        await asyncio.gather(*tasks)
        stats.pop("viewers")
        queue.put(stats)

    asyncio.run(main())


# ------------------------------------------------------------------------------------- server
def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--minutes", type=float, default=10.0, help="soak duration (default 10)")
    parser.add_argument("--clients", type=int, default=30, help="simulated clients (default 30)")
    parser.add_argument("--speed", type=float, default=10.0, help="simulation speed (default 10)")
    parser.add_argument("--policy", default="d4pg", help="policy flown first (d4pg falls back to zero if absent)")
    args = parser.parse_args()
    seconds = args.minutes * 60.0

    import torch

    torch.set_num_threads(1)  # as capturelab serve does
    server = PlaygroundServer(
        ServerOptions(token=TOKEN),
        policy=args.policy,
        initial_condition="random",
        speed=args.speed,
        auto_restart=True,
        restart_delay_s=0.5,
        history_limit=HISTORY,
    ).start()
    session = server.session
    first_policy = session.snapshot()["policy"]
    steps = [0]
    lock = threading.Lock()

    def count_steps(event):
        if event["type"] == "step":
            with lock:
                steps[0] += 1

    session.subscribe(count_steps)
    samples = {"rt": [], "rss": [], "kept": [], "paused": 0, "running": 0}
    stop = threading.Event()

    def sampler():
        while not stop.wait(1.0):
            snap = session.snapshot()
            if snap["paused"] or snap["phase"] == "finished":
                samples["paused"] += 1
            else:
                samples["running"] += 1
                samples["rt"].append(snap["realtime_factor"])
            samples["rss"].append(rss_mib())
            samples["kept"].append(len(session.episodes()))

    time.sleep(WARMUP_S)
    rss_start = rss_mib()
    ctx = mp.get_context("spawn")
    queue = ctx.Queue()
    child = ctx.Process(target=run_clients, args=(server.url, args.clients, seconds, session.policy_names(), queue))
    t0 = time.monotonic()
    with lock:
        steps0 = steps[0]
    thread = threading.Thread(target=sampler, daemon=True)
    thread.start()
    child.start()
    try:
        stats = queue.get(timeout=seconds + 300)
        child.join(60)
    finally:
        if child.is_alive():
            child.kill()
    wall = time.monotonic() - t0
    stop.set()
    thread.join()
    with lock:
        simulated = (steps[0] - steps0) * P.CONTROL_DT
    rss_end = rss_mib()
    alive = session.running
    episodes = len(session.episodes())
    dropped = server.guard.dropped_messages
    server.stop()

    status = stats["status"]
    served = sum(status.values())
    by_class = Counter(f"{code // 100}xx" for code in status.elements())
    running_fraction = samples["running"] / max(1, samples["running"] + samples["paused"])
    print(f"soak: {args.clients} clients, {wall / 60:.1f} min at {args.speed:g}x, first policy {first_policy}")
    print(f"requests served      {served} ({served / wall:.1f}/s)")
    print(f"by class             {dict(sorted(by_class.items()))}")
    print(f"by status            {dict(sorted(status.items()))}")
    print(f"5xx                  {by_class.get('5xx', 0)}")
    print(f"transport errors     {dict(stats['transport']) or 0}")
    print(f"drags                {stats['drags']} (read-only tabs' messages dropped: {dropped})")
    print(
        f"viser messages       {stats['viser_messages']} ({stats['viser_messages'] / wall / args.clients:.1f}"
        f"/s per client)"
    )
    print(f"stream messages      {stats['stream_messages']} ({stats['stream_steps']} control steps)")
    rt = samples["rt"]
    if rt:
        print(
            f"real-time factor     median {statistics.median(rt):.3f}, 5th percentile "
            f"{float(np.percentile(rt, 5)):.3f}, min {min(rt):.3f} (session's measure, {len(rt)} samples "
            f"while running)"
        )
    print(
        f"simulated            {simulated:.0f} s in {wall:.0f} s wall; the world was running (not paused, not "
        f"between episodes) in {running_fraction:.0%} of the 1 s samples"
    )
    rss, kept = samples["rss"], samples["kept"]
    minutes = range(0, len(rss), 60)
    print(
        f"server RSS           start {rss_start:.0f} MiB, end {rss_end:.0f} MiB, "
        f"max {max(rss, default=rss_end):.0f} MiB"
    )
    print("RSS by minute        " + ", ".join(f"{rss[i]:.0f}" for i in minutes) + " MiB")
    print("episodes kept        " + ", ".join(str(kept[i]) for i in minutes) + f" (history limit {HISTORY})")
    print(f"loop alive at end    {alive}; finished episodes kept {episodes}")


if __name__ == "__main__":
    main()
