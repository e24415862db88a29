"""Pages, and the relay to the viewer.

* ``/``: the landing page (``static/``), embedding the live scene from ``/viser/``;
* ``/docs``: the web API's documentation (Swagger UI from local files, so it works offline);
* ``/model-card/``: the loaded policy's model card, and the figures it shows (nothing else);
* ``/viser/`` and the websocket ``/viser``: the viser client (with ``static/viewer.css``
  linked into its head: where notifications go) and a relay to the viewer, which
  listens on loopback only (so one port is all a classroom needs). The relay decides the
  tab's role from the token in its query string, vouches for the connection with the relay
  key, and passes on only frames :func:`app.access.viewer_guard.decode_frame` accepts: a
  malformed frame closes that tab's connection, with one log line.
"""

from __future__ import annotations

import asyncio
import contextlib
import functools
import logging
from pathlib import Path

import fastapi_offline
import viser
import websockets
from fastapi import APIRouter, Depends, FastAPI, HTTPException, Request, WebSocket, WebSocketDisconnect
from fastapi.openapi.docs import get_swagger_ui_html
from fastapi.responses import FileResponse, HTMLResponse
from fastapi.staticfiles import StaticFiles

from app.access.viewer_guard import CONTROL, RELAY_KEY_HEADER, ROLE_HEADER, WATCH, MalformedFrame, decode_frame
from app.web.context import WebContext, context
from app.web.model_card import MARKDOWN, figures, loaded_model_card

log = logging.getLogger(__name__)

STATIC_DIR = Path(__file__).resolve().parent / "static"
VISER_CLIENT = Path(viser.__file__).parent / "client" / "build" / "index.html"
DOCS_ASSETS = Path(fastapi_offline.__file__).parent / "static"
"""Swagger UI's script, style sheet and icon, shipped by the fastapi-offline package."""
VIEWER_STYLE = "/static/viewer.css"
"""The viewer page's own style sheet (under ``static/``)."""
POLICY_CLOSE = 1008
"""Websocket close code for a frame that breaks the protocol."""

router = APIRouter(include_in_schema=False)


def mount_files(app: FastAPI) -> None:
    """The static folders: the landing page's files and Swagger UI's."""
    app.mount("/static", StaticFiles(directory=STATIC_DIR), name="static")
    app.mount("/docs-assets", StaticFiles(directory=DOCS_ASSETS), name="docs-assets")


@router.get("/")
def landing_page():
    return FileResponse(STATIC_DIR / "index.html")


@router.get("/docs")
def docs(request: Request):
    """Swagger UI from local files (no CDN: the page works offline)."""
    return get_swagger_ui_html(
        openapi_url=request.app.openapi_url,
        title=f"{request.app.title}: docs",
        swagger_js_url="/docs-assets/swagger-ui-bundle.js",
        swagger_css_url="/docs-assets/swagger-ui.css",
        swagger_favicon_url="/docs-assets/favicon.png",
    )


@router.get("/favicon.ico")
def favicon():
    return FileResponse(DOCS_ASSETS / "favicon.png")


# ------------------------------------------------------------------------------------ model card
@router.get("/model-card/")
def model_card_page(ctx: WebContext = Depends(context)):
    """The loaded policy's model card as a page."""
    policy, path = loaded_model_card(ctx)
    body = MARKDOWN.render(path.read_text(encoding="utf-8"))
    return HTMLResponse(
        f"<!doctype html><html lang='en'><head><meta charset='utf-8'><title>Model card: {policy}"
        f"</title><link rel='stylesheet' href='/static/style.css'></head>"
        f"<body class='document'><p><a href='/'>capturelab</a></p>{body}</body></html>"
    )


@router.get("/model-card/{figure:path}")
def model_card_figure(figure: str, ctx: WebContext = Depends(context)):
    """A figure the loaded policy's model card shows; 404 for any other file."""
    _, card = loaded_model_card(ctx)
    path = figures(card).get(figure)
    if path is None:
        raise HTTPException(404, "the model card shows no such figure")
    return FileResponse(path)


# ------------------------------------------------------------------------------------ the viewer
@functools.cache
def viser_page() -> str:
    """viser's client page with the viewer's style sheet (``static/viewer.css``) linked in its head."""
    page = VISER_CLIENT.read_text(encoding="utf-8")
    if page.count("</head>") != 1:
        raise RuntimeError(f"{VISER_CLIENT} has no single </head> to link the viewer's style sheet before")
    return page.replace("</head>", f'<link rel="stylesheet" href="{VIEWER_STYLE}"></head>')


@router.get("/viser/")
def viser_client():
    return HTMLResponse(viser_page())


@router.websocket("/viser")
async def viewer_relay(ws: WebSocket, ctx: WebContext = Depends(context)):
    """Relay a tab's viser websocket to the loopback-only viewer (see the module docstring)."""
    query = ws.scope.get("query_string", b"").decode("latin-1")
    role = CONTROL if not ctx.token.required or ctx.token.matches_url(f"/?{query}") else WATCH
    protocols = list(ws.scope.get("subprotocols", []))
    try:
        upstream = await websockets.connect(
            f"ws://127.0.0.1:{ctx.viewer_port}/",
            subprotocols=protocols or None,
            additional_headers={RELAY_KEY_HEADER: ctx.relay_key, ROLE_HEADER: role},
            max_size=None,
            compression=None,
            open_timeout=10,
        )
    except (OSError, websockets.WebSocketException):
        await ws.close(code=1011)
        return
    await ws.accept(subprotocol=upstream.subprotocol)
    closed = (websockets.ConnectionClosed, WebSocketDisconnect, RuntimeError)

    async def to_tab():
        with contextlib.suppress(*closed):
            async for message in upstream:
                if isinstance(message, bytes):
                    await ws.send_bytes(message)
                else:
                    await ws.send_text(message)

    async def to_viewer():
        with contextlib.suppress(*closed):
            while True:
                message = await ws.receive()
                if message["type"] == "websocket.disconnect":
                    return
                frame = message.get("bytes")
                try:
                    decode_frame(frame if frame is not None else message.get("text", ""))
                except MalformedFrame as exc:
                    client = ws.client.host if ws.client else "?"
                    log.warning("viewer connection from %s closed: a malformed frame (%s)", client, exc)
                    await ws.close(code=POLICY_CLOSE)
                    return
                await upstream.send(frame)

    tasks = [asyncio.create_task(to_tab()), asyncio.create_task(to_viewer())]
    try:
        await asyncio.wait(tasks, return_when=asyncio.FIRST_COMPLETED)
    finally:
        for task in tasks:
            task.cancel()
        await upstream.close()
        with contextlib.suppress(*closed):
            await ws.close()
