"""What a paused world costs while a tab watches it: the whole server's CPU share over three
4 s windows, a playground flying the shipped policy paused at once, one viewer client
connected in the same process (it receives and drops the scene's messages). The viewer draws a
frame only when it would send something new (``PlaygroundScene.unchanged``), so a paused or
finished world's scene costs nothing to keep.

    .venv/bin/python -m bench.idle_world
"""

from __future__ import annotations

import contextlib
import resource
import time

import httpx

from app.server import PlaygroundServer
from tests.support.viewer_client import viewer

WINDOW_S = 4.0


def cpu_seconds() -> float:
    usage = resource.getrusage(resource.RUSAGE_SELF)
    return usage.ru_utime + usage.ru_stime


def main() -> None:
    with PlaygroundServer(policy="d4pg", initial_condition="ic1", auto_restart=False) as server, viewer(server) as ws:
        httpx.post(f"{server.url}/api/pause", timeout=30).raise_for_status()
        time.sleep(1.0)
        shares = []
        for _ in range(3):
            cpu, wall = cpu_seconds(), time.monotonic()
            while time.monotonic() < wall + WINDOW_S:
                with contextlib.suppress(TimeoutError):
                    ws.recv(timeout=0.2)
            shares.append(100 * (cpu_seconds() - cpu) / (time.monotonic() - wall))
    print("paused world with one tab, whole server [% of a core]:", " ".join(f"{x:.1f}" for x in shares))
    print(f"median {sorted(shares)[1]:.1f} %")


if __name__ == "__main__":
    main()
