"""Class capacity: the class world plus N private worlds at 1x on one server, every world watched
by a viewer client that receives its scene, on loopback only.

For each N (default 1, 5, 10, 20, 30) it starts a playground server
(:class:`app.server.PlaygroundServer`; ``--policy``, Table 4 IC 1, auto-restart), makes N private
worlds through ``POST /api/worlds``, connects one viewer websocket client per world (its
``/worlds/{id}/viser`` relay, the path a tab takes) and one to the class world's ``/viser``, from a
separate process (so decoding their traffic does not steal the server's interpreter), and reports
over a ``--seconds`` window:

* real-time factor of every world (simulated seconds advanced / wall seconds, from its step
  events): median and worst over the worlds, and the class world's;
* scene updates per second reaching each client (message batches carrying a scene-node update),
  median and worst over the clients;
* key -> commanded acceleration: in ``--keys`` private worlds flying ``manual`` at 1x, after the
  window with every tab still receiving its scene, in a fresh episode, the wall
  time from a ``POST /api/worlds/{id}/manual`` to the guidance step that flies it
  (``LiveSession.commanded``), median and worst (what a key press adds in a browser is the
  page's own fetch, a few ms on loopback);
* CPU per world over the window, split by the server's threads: the worlds' real-time loops
  (physics, guidance, records), their viewers' render threads (scene building and
  serialisation) and the rest (viser's event loops and the web server's relay: websocket sends);
* resident memory per world: after the worlds were made (no client: idle, nothing drawn), and
  with every client connected.

Goals (on the machine it runs on): every world's median real-time factor >= 0.98 and worst >=
0.95, >= 20 scene updates/s per client, key -> command <= 250 ms median. The largest N that
holds them is printed last.

On a shared VM one window can land on a busy spell of the host (a whole case then falls to a
fraction of its scene updates), so ``--repeats R`` measures each N R times, each with a fresh
server, and prints the median of every figure over them; the goals are judged on those medians.

    .venv/bin/python -m bench.class_capacity [--worlds 1 5 10 20 30] [--seconds 6] [--repeats 3] [--server-cpu 0]
"""

from __future__ import annotations

import argparse
import asyncio
import multiprocessing as mp
import os
import statistics
import threading
import time
from pathlib import Path

import httpx
import numpy as np
import zstandard

from app.server import PlaygroundServer, ServerOptions
from app.session.live import LiveSession
from sim import params as P
from tests.support.viewer_client import SUBPROTOCOL, camera_message, decode_batch

SCENE_MESSAGES = {"SetPositionMessage", "SetOrientationMessage", "SceneNodeUpdateMessage"}
GOALS = {"realtime_median": 0.98, "realtime_worst": 0.95, "updates": 20.0, "key_ms": 250.0}
TICKS = os.sysconf("SC_CLK_TCK")


async def watch(url: str, connected: asyncio.Barrier, seconds: float, warmup: float, done, rates: list) -> None:
    """One viewer client: report the camera (so viser counts it), wait for every client to be
    connected, let the backlog pass, count scene batches over the window, then go on receiving
    (a tab stays open while its pilot presses keys) until ``done`` is set."""
    import websockets

    decompressor = zstandard.ZstdDecompressor()
    async with websockets.connect(url, subprotocols=[SUBPROTOCOL], max_size=None, compression=None) as ws:
        await ws.send(camera_message())
        await asyncio.wait_for(ws.recv(), timeout=60)
        await connected.wait()
        counted, t0 = 0, time.monotonic()
        while not done.is_set():
            try:
                batch = await asyncio.wait_for(ws.recv(), timeout=0.5)
            except TimeoutError:
                continue
            messages = decode_batch(batch, decompressor)
            if warmup <= time.monotonic() - t0 < warmup + seconds:
                counted += any(m["type"] in SCENE_MESSAGES for m in messages)
        rates.append(counted / seconds)


def run_clients(urls: list[str], seconds: float, warmup: float, queue, done, cpus: set[int] | None = None) -> None:
    """Child process (on ``cpus`` when given): one client per URL; puts ``"connected"`` once all are,
    then, once ``done`` is set, their update rates over the window."""
    if cpus:
        os.sched_setaffinity(0, cpus)

    async def main():
        rates: list = []
        connected = asyncio.Barrier(len(urls) + 1)
        tasks = [asyncio.create_task(watch(u, connected, seconds, warmup, done, rates)) for u in urls]
        await connected.wait()
        queue.put("connected")
        await asyncio.gather(*tasks)
        queue.put(rates)

    asyncio.run(main())


def thread_cpu() -> dict[str, float]:
    """CPU seconds so far of this process's threads, grouped: loops, renders, other."""
    names = {t.native_id: t.name for t in threading.enumerate()}
    groups = {"loops": 0.0, "renders": 0.0, "other": 0.0}
    for tid in os.listdir("/proc/self/task"):
        try:
            fields = Path(f"/proc/self/task/{tid}/stat").read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        cpu = (int(fields[11]) + int(fields[12])) / TICKS
        name = names.get(int(tid), "")
        group = "loops" if name == "capturelab-live" else "renders" if name == "capturelab-render" else "other"
        groups[group] += cpu
    return groups


def rss_mb() -> float:
    return int(Path("/proc/self/statm").read_text().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20


class SimClock:
    """Simulated seconds a session advanced, from its step events (episodes restart by themselves)."""

    def __init__(self, session: LiveSession):
        self.seconds = 0.0
        session.subscribe(self._on_event)

    def _on_event(self, event: dict) -> None:
        if event["type"] == "step":
            self.seconds += P.CONTROL_DT


def key_latencies(client: httpx.Client, server: PlaygroundServer, worlds: list[str], trials: int) -> list[float]:
    """Wall time from a manual command's POST to the guidance step flying it, in each of ``worlds``."""
    out = []
    for k, world in enumerate(worlds):
        base = f"/api/worlds/{world}"
        client.post(f"{base}/policy", json={"name": "manual"})
        client.post(f"{base}/speed", json={"factor": 1.0})
        # A fresh episode: a world that had captured would restart within the trials, and a new
        # episode starts with no key held (the command of the trial then never flies).
        client.post(f"{base}/reset", json={"preset": "ic1"})
        client.post(f"{base}/resume")
        session = server.worlds.get(world).session
        for trial in range(trials):
            command = [0.0] * 6
            command[trial % 2] = (-1) ** (trial // 2) * float(P.ACTION_BOUNDS[trial % 2])
            time.sleep(0.05 + 0.37 * ((trial * 7 + k) % 10) / 10)  # a random phase of the guidance step
            sent = time.monotonic()
            client.post(f"{base}/manual", json={"acceleration": command})
            while not np.allclose(session.commanded, command) and time.monotonic() - sent < 2.0:
                time.sleep(0.002)
            out.append(time.monotonic() - sent)
    return out


def measure(n: int, seconds: float, keys: int, policy: str, client_cpus: set[int] | None = None) -> dict:
    rss0 = rss_mb()
    options = ServerOptions(max_worlds=n, worlds_per_client=n)
    server = PlaygroundServer(options, policy=policy, initial_condition="ic1", auto_restart=True, restart_delay_s=0.0)
    server.start()
    try:
        with httpx.Client(base_url=server.url, timeout=60) as client:
            ids = [client.post("/api/worlds").json()["id"] for _ in range(n)]
            time.sleep(1.0)
            rss_idle = rss_mb()
            clocks = [SimClock(server.session)] + [SimClock(server.worlds.get(i).session) for i in ids]
            ws = server.url.replace("http://", "ws://")
            urls = [f"{ws}/viser"] + [f"{ws}/worlds/{i}/viser" for i in ids]
            ctx = mp.get_context("spawn")
            queue, done = ctx.Queue(), ctx.Event()
            warmup = 1.0 + 0.05 * n
            child = ctx.Process(target=run_clients, args=(urls, seconds, warmup, queue, done, client_cpus))
            child.start()
            assert queue.get(timeout=120) == "connected"
            time.sleep(warmup)  # the scene backlog
            sim0, cpu0, wall0 = [c.seconds for c in clocks], thread_cpu(), time.monotonic()
            time.sleep(seconds)
            sim1, cpu1, wall1 = [c.seconds for c in clocks], thread_cpu(), time.monotonic()
            rss_watched = rss_mb()
            latencies = key_latencies(client, server, ids[: min(keys, n)], 6)  # every tab still open
            done.set()
            rates = queue.get(timeout=120)
            child.join(30)
    finally:
        server.stop()
    wall = wall1 - wall0
    factors = [(b - a) / wall for a, b in zip(sim0, sim1, strict=True)]
    worlds = n + 1
    return {
        "n": n,
        "class_rtf": factors[0],
        "rtf_median": statistics.median(factors),
        "rtf_worst": min(factors),
        "updates_median": statistics.median(rates),
        "updates_worst": min(rates),
        "key_ms_median": 1000 * statistics.median(latencies),
        "key_ms_worst": 1000 * max(latencies),
        **{f"cpu_{g}": (cpu1[g] - cpu0[g]) / wall / worlds for g in cpu0},
        "mb_idle": (rss_idle - rss0) / n,
        "mb_watched": (rss_watched - rss0) / n,
    }


def holds(r: dict) -> bool:
    return (
        r["rtf_median"] >= GOALS["realtime_median"]
        and r["rtf_worst"] >= GOALS["realtime_worst"]
        and r["updates_worst"] >= GOALS["updates"]
        and r["key_ms_median"] <= GOALS["key_ms"]
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--worlds", type=int, nargs="+", default=[1, 5, 10, 20, 30])
    parser.add_argument("--seconds", type=float, default=6.0, help="measurement window per case [s]")
    parser.add_argument("--repeats", type=int, default=1, help="measurements of each N, medians printed")
    parser.add_argument("--keys", type=int, default=3, help="private worlds whose key latency is measured")
    parser.add_argument("--policy", default="d4pg", help="policy every world flies (d4pg: the shipped one)")
    parser.add_argument(
        "--server-cpu",
        type=int,
        default=None,
        help="pin the server to this CPU and the clients to the others (one interpreter's threads on two "
        "cores hand its lock back and forth between them)",
    )
    args = parser.parse_args()
    client_cpus = None
    if args.server_cpu is not None:
        client_cpus = os.sched_getaffinity(0) - {args.server_cpu}
        os.sched_setaffinity(0, {args.server_cpu})
    print(
        f"{'N':>3} | {'RTF median':>10} {'worst':>6} {'class':>6} | {'updates/s median':>16} {'worst':>6} | "
        f"{'key ms median':>13} {'worst':>6} | {'CPU/world: loop':>15} {'render':>6} {'other':>6} | "
        f"{'MB/world idle':>13} {'watched':>7} | goals"
    )
    best = 0
    if args.repeats < 1:
        parser.error(f"--repeats must be at least 1, got {args.repeats}")
    for n in args.worlds:
        runs = [measure(n, args.seconds, args.keys, args.policy, client_cpus) for _ in range(args.repeats)]
        r = {key: statistics.median(run[key] for run in runs) for key in runs[0]}
        ok = holds(r)
        best = n if ok else best
        print(
            f"{n:>3} | {r['rtf_median']:>10.3f} {r['rtf_worst']:>6.3f} {r['class_rtf']:>6.3f} | "
            f"{r['updates_median']:>16.1f} {r['updates_worst']:>6.1f} | "
            f"{r['key_ms_median']:>13.0f} {r['key_ms_worst']:>6.0f} | "
            f"{100 * r['cpu_loops']:>14.1f}% {100 * r['cpu_renders']:>5.1f}% {100 * r['cpu_other']:>5.1f}% | "
            f"{r['mb_idle']:>13.1f} {r['mb_watched']:>7.1f} | {'held' if ok else 'missed'}",
            flush=True,
        )
    print(f"largest N holding every goal: {best}")


if __name__ == "__main__":
    main()
