"""The telemetry stream: ``/api/stream``, a websocket of the session's events as JSON."""

from __future__ import annotations

import asyncio
import json

from fastapi import APIRouter, Depends, WebSocket, WebSocketDisconnect

from app.session.telemetry import json_safe
from app.web.broadcast import STREAM_QUEUE
from app.web.context import WebContext, context

router = APIRouter(tags=["stream"])


@router.websocket("/api/stream")
async def stream(ws: WebSocket, ctx: WebContext = Depends(context)):
    """A snapshot, then every session event as JSON (:data:`app.session.telemetry.Event`): ``step`` (one
    record per 0.2 s control step), ``episode_end``, ``reset``, ``settings``, ``perturbation``; and the
    viewer's events (:data:`app.session.telemetry.ViewerEvent`): ``replay`` (the instant a replay
    shows, and its end) and ``lesson`` (the lesson or its step changed)."""
    await ws.accept()
    q: asyncio.Queue = asyncio.Queue(STREAM_QUEUE)
    ctx.broadcaster.queues.add(q)
    try:
        snapshot = await asyncio.to_thread(ctx.session.snapshot)
        await ws.send_text(json.dumps({"type": "snapshot", "state": json_safe(snapshot)}))
        receiver = asyncio.create_task(ws.receive())  # notices a closed socket
        while True:
            getter = asyncio.create_task(q.get())
            done, _ = await asyncio.wait({getter, receiver}, return_when=asyncio.FIRST_COMPLETED)
            if receiver in done:
                getter.cancel()
                if receiver.result()["type"] == "websocket.disconnect":
                    return
                receiver = asyncio.create_task(ws.receive())
                continue
            await ws.send_text(getter.result())
    except (WebSocketDisconnect, RuntimeError):
        return
    finally:
        ctx.broadcaster.queues.discard(q)
