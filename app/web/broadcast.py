"""Events of the session, fanned out to the telemetry stream's clients."""

from __future__ import annotations

import asyncio
import contextlib
import json

from app.session.telemetry import Event, json_safe

STREAM_QUEUE = 512
"""Events buffered per stream client; a slower client loses the oldest (the loop never waits)."""


class Broadcaster:
    """Fans the session's events out to websocket clients, from any thread, without blocking it."""

    def __init__(self):
        self.loop: asyncio.AbstractEventLoop | None = None
        self.queues: set[asyncio.Queue] = set()

    def publish(self, event: Event) -> None:
        """Session listener: serialise once, hand over to the event loop."""
        loop = self.loop
        if loop is None or not self.queues:
            return
        text = json.dumps(json_safe(event), allow_nan=False)
        with contextlib.suppress(RuntimeError):  # the loop closed while the server stops
            loop.call_soon_threadsafe(self._deliver, text)

    def _deliver(self, text: str) -> None:
        for q in self.queues:
            if q.full():
                q.get_nowait()
            q.put_nowait(text)
