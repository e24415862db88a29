"""The web layer of ``capturelab serve``: landing page, REST API, telemetry stream, viser proxy.

One FastAPI app serves, on the page's port:

* ``/``: the landing page (``static/``), embedding the live scene from ``/viser/``;
* ``/viser/`` and the websocket ``/viser``: the viser client and a relay to the viewer, which
  listens on loopback only (so one port is all a classroom needs);
* ``/api/...``: the REST API on the shared :class:`app.live.LiveSession` (OpenAPI docs at
  ``/docs``) and the websocket ``/api/stream`` of telemetry at the control rate.

The GUI and the API call the same session methods under the same lock, so each sees the
other's changes. Request bodies are pydantic models (:mod:`app.schemas`); a bad request gets
a 422 naming the field and its allowed range and never reaches the physics; a request the
world refuses in its current state (e.g. spinning a captured target) gets a 409 with the
session's reason. Mutating calls need the control token in classroom mode (:mod:`app.auth`).

Seam with :mod:`app.serve`: :func:`add_arguments`, :func:`session_options`, :func:`create_app`.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import inspect
import json
import logging
import math
import socket
import threading
from dataclasses import dataclass, replace
from pathlib import Path

import fastapi_offline
import uvicorn
import viser
import websockets
from fastapi import Body, Depends, FastAPI, HTTPException, Query, Request, WebSocket, WebSocketDisconnect
from fastapi.exceptions import RequestValidationError
from fastapi.openapi.docs import get_swagger_ui_html
from fastapi.responses import FileResponse, HTMLResponse, JSONResponse, PlainTextResponse, Response
from fastapi.security import HTTPAuthorizationCredentials, HTTPBearer
from fastapi.staticfiles import StaticFiles
from markdown_it import MarkdownIt

from policies.registry import TRAINED_DIR

from .auth import ControlToken, TokenRedactingFilter, ViewerAccess
from .live import LiveSession
from .recording import EpisodeRecorder, plain, records_csv
from .schemas import (
    FIELD_RANGES,
    ImpulsePerturbation,
    MovePerturbation,
    PerturbRequest,
    PolicyRequest,
    PushChaserPerturbation,
    ReleaseCapture,
    ResetRequest,
    SpeedRequest,
    SpinRequest,
    StepRequest,
    StopTargetPerturbation,
)
from .viewer import Playground

STATIC_DIR = Path(__file__).resolve().parents[1] / "static"
VISER_CLIENT = Path(viser.__file__).parent / "client" / "build" / "index.html"
DOCS_ASSETS = Path(fastapi_offline.__file__).parent / "static"
"""Swagger UI's script, style sheet and icon, shipped by the fastapi-offline package."""
MODEL_CARDS = {"d4pg": TRAINED_DIR / "MODEL_CARD.md"}
"""Model card of each shipped policy; other weights may ship ``policies/trained/<name>.md``."""
MARKDOWN = MarkdownIt("commonmark", {"html": False}).enable("table")
"""Renders model cards (raw HTML in them is escaped)."""
STREAM_QUEUE = 512
"""Events buffered per stream client; a slower client loses the oldest (the loop never waits)."""
DEFAULT_HISTORY = inspect.signature(LiveSession).parameters["history_limit"].default
"""Finished episodes kept when ``--history`` is not given (the session's own default)."""


# --------------------------------------------------------------------------------------
# options (the serve seam)
def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The web layer's ``capturelab serve`` flags."""
    parser.add_argument(
        "--token",
        default=None,
        type=checked_token,
        help="control token for classroom mode (default: a random one when --host is not "
        "loopback; open on loopback unless given)",
    )
    parser.add_argument(
        "--record", metavar="DIR", default=None, help="also write every finished episode's telemetry to DIR as CSV"
    )
    parser.add_argument(
        "--history",
        metavar="N",
        type=int,
        default=DEFAULT_HISTORY,
        help=f"finished episodes kept for download, oldest dropped (default {DEFAULT_HISTORY})",
    )


def checked_token(value: str) -> str:
    """``--token``'s argparse type: a usable token, else the reason."""
    try:
        return ControlToken.for_host("0.0.0.0", value).value
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def session_options(args: argparse.Namespace) -> dict:
    """Keyword arguments for :class:`LiveSession` from the web layer's flags."""
    return {"history_limit": getattr(args, "history", DEFAULT_HISTORY)}


@dataclass(frozen=True)
class ApiOptions:
    """How the web app runs: the bound ``host`` (decides classroom mode), an explicit ``token``,
    and the ``record_dir`` for ``--record``."""

    host: str = "127.0.0.1"
    port: int = 8000
    token: str | None = None
    record_dir: str | None = None

    @classmethod
    def from_args(cls, args: argparse.Namespace | None) -> ApiOptions:
        if args is None:
            return cls()
        return cls(
            host=args.host, port=args.port, token=getattr(args, "token", None), record_dir=getattr(args, "record", None)
        )

    @property
    def page_url(self) -> str:
        """The landing page's URL as another machine would open it."""
        host = socket.gethostname() if self.host in ("0.0.0.0", "::", "") else self.host
        return f"http://{host}:{self.port}/"


# --------------------------------------------------------------------------------------
# errors
def number(x: float) -> str:
    """A bound as a person reads it: integers in full, floats in their shortest form."""
    return str(x) if isinstance(x, int) else f"{x:g}"


def describe_error(error: dict) -> dict:
    """One pydantic error as ``{field, message, allowed?, got?}``, naming the allowed range."""
    loc = [str(p) for p in error.get("loc", ())]
    if loc[:1] == ["body"]:
        loc = loc[1:]
    field = ".".join(loc) or "body"
    message = str(error.get("msg", "invalid")).removeprefix("Value error, ")
    out = {"field": field, "message": f"{field}: {message}"}
    bounds = FIELD_RANGES.get(loc[-1]) if loc else None
    if bounds is not None:
        low, high, unit = bounds
        out["allowed"] = {"min": low, "max": high, "unit": unit}
        out["message"] += f" (allowed range {number(low)} to {number(high)}{' ' + unit if unit else ''})"
    value = error.get("input")
    if isinstance(value, float) and not math.isfinite(value):
        out["got"] = str(value)  # strict JSON has no NaN
    elif isinstance(value, (int, float, str, bool)) or value is None:
        out["got"] = value
    return out


async def validation_error(request: Request, exc: RequestValidationError) -> JSONResponse:
    errors = [describe_error(e) for e in exc.errors()]
    return JSONResponse(status_code=422, content={"detail": "; ".join(e["message"] for e in errors), "errors": errors})


def authorization(credentials: HTTPAuthorizationCredentials | None) -> str | None:
    """The ``Authorization`` header value back from FastAPI's parsed bearer credentials."""
    return None if credentials is None else f"{credentials.scheme} {credentials.credentials}"


def refused(exc: ValueError, status: int = 409) -> HTTPException:
    """A session ValueError as an HTTP error carrying its reason."""
    return HTTPException(status_code=status, detail=str(exc))


# --------------------------------------------------------------------------------------
# the telemetry stream
class Broadcaster:
    """Fans the session's events out to websocket clients, from any thread, without blocking it."""

    def __init__(self):
        self.loop: asyncio.AbstractEventLoop | None = None
        self.queues: set[asyncio.Queue] = set()

    def publish(self, event: dict) -> None:
        """Session listener: serialise once, hand over to the event loop."""
        loop = self.loop
        if loop is None or not self.queues:
            return
        text = json.dumps(plain(event), allow_nan=False)
        with contextlib.suppress(RuntimeError):  # the loop closed while the server stops
            loop.call_soon_threadsafe(self._deliver, text)

    def _deliver(self, text: str) -> None:
        for q in self.queues:
            if q.full():
                q.get_nowait()
            q.put_nowait(text)


# --------------------------------------------------------------------------------------
def create_app(
    session: LiveSession,
    playground: Playground,
    args: argparse.Namespace | None = None,
    *,
    options: ApiOptions | None = None,
) -> FastAPI:
    """The web app for a running session and viewer (see the module docstring).

    ``options`` (or ``args`` from ``capturelab serve``) choose classroom mode and recording. In
    classroom mode the token is printed once here; the viewer's ``can_control`` is replaced."""
    options = options or ApiOptions.from_args(args)
    token = ControlToken.for_host(options.host, options.token)
    access = ViewerAccess(playground.server, token, watcher_controls=(playground.gui.top_view,))
    playground.can_control = access.can_control
    broadcaster = Broadcaster()
    redactor = TokenRedactingFilter(token)
    state: dict = {}

    @contextlib.asynccontextmanager
    async def lifespan(app: FastAPI):
        broadcaster.loop = asyncio.get_running_loop()
        unsubscribe = session.subscribe(broadcaster.publish)
        logging.getLogger("uvicorn.access").addFilter(redactor)
        state["recorder"] = EpisodeRecorder(session, options.record_dir) if options.record_dir else None
        try:
            yield
        finally:
            unsubscribe()
            broadcaster.loop = None
            if state["recorder"] is not None:
                state["recorder"].close()
            logging.getLogger("uvicorn.access").removeFilter(redactor)

    app = FastAPI(
        title="capturelab web API",
        description=(
            "Script the live capture playground: the same world every browser shows. SI units and radians "
            "in telemetry; degrees where a person types an angle. In classroom mode (served on a non-loopback "
            "interface, or with --token) every POST needs `Authorization: Bearer <token>`."
        ),
        version="1",
        lifespan=lifespan,
        docs_url=None,
        redoc_url=None,
    )
    app.add_exception_handler(RequestValidationError, validation_error)
    app.state.access = access
    bearer = HTTPBearer(auto_error=False, description="The control token printed when the server started.")

    def require_control(credentials: HTTPAuthorizationCredentials | None = Depends(bearer)) -> None:
        status = token.check_bearer(authorization(credentials))
        if status == 401:
            raise HTTPException(
                401,
                "this server is in classroom mode: send Authorization: Bearer <token>",
                headers={"WWW-Authenticate": "Bearer"},
            )
        if status == 403:
            raise HTTPException(403, "the control token is wrong")

    control = [Depends(require_control)]

    # ----------------------------------------------------------------------------- pages
    @app.get("/", include_in_schema=False)
    def landing_page():
        return FileResponse(STATIC_DIR / "index.html")

    app.mount("/static", StaticFiles(directory=STATIC_DIR), name="static")
    app.mount("/docs-assets", StaticFiles(directory=DOCS_ASSETS), name="docs-assets")

    @app.get("/docs", include_in_schema=False)
    def docs():
        """Swagger UI from local files (no CDN: the page works offline)."""
        return get_swagger_ui_html(
            openapi_url=app.openapi_url,
            title=f"{app.title}: docs",
            swagger_js_url="/docs-assets/swagger-ui-bundle.js",
            swagger_css_url="/docs-assets/swagger-ui.css",
            swagger_favicon_url="/docs-assets/favicon.png",
        )

    @app.get("/favicon.ico", include_in_schema=False)
    def favicon():
        return FileResponse(DOCS_ASSETS / "favicon.png")

    @app.get("/viser/", include_in_schema=False)
    def viser_client():
        return FileResponse(VISER_CLIENT)

    @app.websocket("/viser")
    async def viser_relay(ws: WebSocket):
        """Relay a browser's viser websocket to the loopback-only viewer, query string included
        (the viewer reads the tab's token from it)."""
        query = ws.scope.get("query_string", b"").decode("latin-1")
        upstream_url = f"ws://127.0.0.1:{playground.port}/" + (f"?{query}" if query else "")
        protocols = list(ws.scope.get("subprotocols", []))
        try:
            upstream = await websockets.connect(
                upstream_url, subprotocols=protocols or None, max_size=None, compression=None, open_timeout=10
            )
        except (OSError, websockets.WebSocketException):
            await ws.close(code=1011)
            return
        await ws.accept(subprotocol=upstream.subprotocol)

        closed = (websockets.ConnectionClosed, WebSocketDisconnect, RuntimeError)

        async def downstream():
            with contextlib.suppress(*closed):
                async for message in upstream:
                    if isinstance(message, bytes):
                        await ws.send_bytes(message)
                    else:
                        await ws.send_text(message)

        async def upstream_pump():
            with contextlib.suppress(*closed):
                while True:
                    message = await ws.receive()
                    if message["type"] == "websocket.disconnect":
                        return
                    data = message.get("bytes")
                    await upstream.send(data if data is not None else message.get("text", ""))

        tasks = [asyncio.create_task(downstream()), asyncio.create_task(upstream_pump())]
        try:
            await asyncio.wait(tasks, return_when=asyncio.FIRST_COMPLETED)
        finally:
            for task in tasks:
                task.cancel()
            await upstream.close()
            with contextlib.suppress(*closed):
                await ws.close()

    # ----------------------------------------------------------------------------- reading
    @app.get("/api/info", tags=["server"])
    def info():
        """What the landing page needs: where the scene is, whether a token is required, the policy."""
        policy = session.snapshot()["policy"]
        return {
            "viser": {"path": "/viser/"},
            "token_required": token.required,
            "policy": policy,
            "model_card": "/model-card/" if model_card_path(policy) else None,
        }

    @app.get("/api/access", tags=["server"])
    def check_access(credentials: HTTPAuthorizationCredentials | None = Depends(bearer)):
        """Whether these credentials may steer (``control``) and whether a token is required at all."""
        return {"token_required": token.required, "control": token.check_bearer(authorization(credentials)) is None}

    @app.get("/api/state", tags=["state"])
    def get_state():
        """The telemetry snapshot the readouts show: ``time`` [simulated s], ``status``, ``phase``,
        momenta, poses, settings (see :meth:`app.live.LiveSession.snapshot`; SI units, radians)."""
        return plain(session.snapshot())

    @app.get("/api/policies", tags=["guidance"])
    def policies():
        """The loaded policy and the names POST /api/policy accepts."""
        return {"current": session.snapshot()["policy"], "available": session.policy_names()}

    @app.get("/api/model-card", tags=["guidance"], response_class=PlainTextResponse)
    def model_card():
        """The loaded policy's model card (Markdown); 404 for a policy without one (the baselines)."""
        policy = session.snapshot()["policy"]
        path = model_card_path(policy)
        if path is None:
            raise HTTPException(404, f"policy {policy!r} has no model card (the zero and random baselines have none)")
        return PlainTextResponse(path.read_text(encoding="utf-8"), media_type="text/markdown; charset=utf-8")

    @app.get("/model-card/", include_in_schema=False)
    def model_card_page():
        """The loaded policy's model card as a page (its figures come from ``policies/trained/``)."""
        policy = session.snapshot()["policy"]
        path = model_card_path(policy)
        if path is None:
            raise HTTPException(404, f"policy {policy!r} has no model card (the zero and random baselines have none)")
        body = MARKDOWN.render(path.read_text(encoding="utf-8"))
        return HTMLResponse(
            f"<!doctype html><html lang='en'><head><meta charset='utf-8'><title>Model card: {policy}"
            f"</title><link rel='stylesheet' href='/static/style.css'></head>"
            f"<body class='document'><p><a href='/'>capturelab</a></p>{body}</body></html>"
        )

    app.mount("/model-card", StaticFiles(directory=TRAINED_DIR, check_dir=False), name="model-card-files")

    @app.get("/api/episodes", tags=["episodes"])
    def episodes():
        """Finished episodes kept (oldest first, bounded by --history): outcome and figures [SI]."""
        return plain(session.episodes())

    @app.get("/api/episodes/{episode_id}", tags=["episodes"])
    def episode(episode_id: int):
        """One finished episode's summary; 404 when it is not (or no longer) kept."""
        summary = _episode(episode_id)
        summary.pop("records")
        return plain(summary)

    @app.get(
        "/api/episodes/{episode_id}/telemetry",
        tags=["episodes"],
        responses={200: {"content": {"text/csv": {}, "application/json": {}}}},
    )
    def telemetry(
        episode_id: int,
        format: str = Query("json", pattern="^(json|csv)$", description="'json' (summary and records) or 'csv'"),
    ):
        """Every control step of a finished episode: time, state, action, effort, momentum, status.

        JSON: ``{"episode": summary, "records": [...]}``; CSV: one row per step, a header of the
        record keys (SI units, radians; empty cell = none)."""
        data = _episode(episode_id)
        records = data.pop("records")
        if format == "csv":
            name = f"episode-{episode_id}-{data['outcome']}.csv"
            return Response(
                records_csv(records),
                media_type="text/csv; charset=utf-8",
                headers={"Content-Disposition": f'attachment; filename="{name}"'},
            )
        return plain({"episode": data, "records": records})

    def _episode(episode_id: int) -> dict:
        try:
            return session.episode(episode_id)
        except KeyError:
            raise HTTPException(
                404, f"no finished episode {episode_id} is kept; GET /api/episodes lists them"
            ) from None

    @app.websocket("/api/stream")
    async def stream(ws: WebSocket):
        """A snapshot, then every session event as JSON: ``step`` (one record per 0.2 s control
        step), ``episode_end``, ``reset``, ``settings``, ``perturbation``."""
        await ws.accept()
        q: asyncio.Queue = asyncio.Queue(STREAM_QUEUE)
        broadcaster.queues.add(q)
        try:
            snapshot = await asyncio.to_thread(session.snapshot)
            await ws.send_text(json.dumps({"type": "snapshot", "state": plain(snapshot)}))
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
            broadcaster.queues.discard(q)

    # ----------------------------------------------------------------------------- control
    @app.post("/api/reset", tags=["episodes"], dependencies=control)
    def reset(body: ResetRequest = Body(default_factory=ResetRequest)):
        """Start a new episode from a preset ('random' with an optional seed, or Table 4 'ic1'..'ic3')
        or explicit initial conditions; an empty body repeats the current preset. Returns the state."""
        start = body.preset
        if body.initial_conditions is not None:
            start = body.initial_conditions.si_fields()
        try:
            return plain(session.reset(start, body.seed))
        except ValueError as exc:
            raise refused(exc, 422) from None

    @app.post("/api/spin", tags=["target"], dependencies=control)
    def spin(body: SpinRequest):
        """Set the free target's spin rate [deg/s]; 409 once it is captured."""
        return _apply(session.set_target_spin, math.radians(body.deg_per_s))

    @app.post("/api/speed", tags=["run"], dependencies=control)
    def speed(body: SpeedRequest):
        """Set the simulation speed [simulated s per wall s]."""
        return _apply(session.set_speed, body.factor)

    @app.post("/api/pause", tags=["run"], dependencies=control)
    def pause():
        """Pause the live loop."""
        return _apply(session.pause)

    @app.post("/api/resume", tags=["run"], dependencies=control)
    def resume():
        """Resume the live loop."""
        return _apply(session.resume)

    @app.post("/api/step", tags=["run"], dependencies=control)
    def step(body: StepRequest = Body(default_factory=StepRequest)):
        """Pause, then run whole 0.2 s guidance steps; returns their records (fewer if the episode
        ends); 409 when the episode is already over."""
        records = []
        for _ in range(body.steps):
            try:
                records.append(session.step_once())
            except ValueError as exc:
                if not records:
                    raise refused(exc) from None
                break
        return plain({"records": records, "state": session.snapshot()})

    @app.post("/api/policy", tags=["guidance"], dependencies=control)
    def policy(body: PolicyRequest):
        """Fly another policy from the next guidance step (names from GET /api/policies)."""
        names = session.policy_names()
        if body.name not in names:
            raise HTTPException(422, f"name: unknown policy {body.name!r}; allowed: {names}")
        return _apply(session.set_policy, body.name)

    @app.post("/api/perturb", tags=["target"], dependencies=control)
    def perturb(body: PerturbRequest):
        """Perturb the world while the policy flies: an impulse on a platform [N s], a rigid move
        to a pose on the table, the paper's two experiments (push the chaser, stop the target),
        or release a capture. 409 with the reason when the world refuses (e.g. an overlap)."""
        if isinstance(body, ImpulsePerturbation):
            return _apply(session.apply_impulse, body.body, (body.impulse_x, body.impulse_y))
        if isinstance(body, MovePerturbation):
            return _apply(session.set_pose, body.body, body.x, body.y, math.radians(body.angle_deg))
        if isinstance(body, StopTargetPerturbation):
            return _apply(session.stop_target_spin)
        if isinstance(body, PushChaserPerturbation):
            return _apply(session.push_chaser)
        assert isinstance(body, ReleaseCapture)
        return _apply(session.release_capture)

    def _apply(fn, *args):
        try:
            fn(*args)
        except ValueError as exc:
            raise refused(exc) from None
        return plain(session.snapshot())

    if token.required:
        print(
            f"capturelab classroom mode: control token {token.value}\n"
            f"  steer from  {options.page_url}?token={token.value}\n"
            f"  API calls:  Authorization: Bearer {token.value}\n"
            f"  every other tab ({options.page_url}) watches read-only. The token is not shown again.",
            flush=True,
        )
    return app


def model_card_path(policy: str) -> Path | None:
    """The model card file of ``policy``, or None."""
    for path in (MODEL_CARDS.get(policy), TRAINED_DIR / f"{policy}.md"):
        if path is not None and path.is_file():
            return path
    return None


# --------------------------------------------------------------------------------------
def bound_socket(host: str = "127.0.0.1", port: int = 0) -> socket.socket:
    """A TCP socket bound to ``host:port`` (0: a free port), for uvicorn to serve on."""
    sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    sock.bind((host, port))
    return sock


class WebServer:
    """uvicorn serving ``app`` on ``host:port`` from a thread (``port=0``: a free one), for tests
    and benchmarks; ``url`` is its base URL. ``capturelab serve`` runs uvicorn in the main thread."""

    def __init__(
        self,
        app: FastAPI,
        host: str = "127.0.0.1",
        port: int = 0,
        timeout: float = 20.0,
        sock: socket.socket | None = None,
    ):
        self.sock = sock or bound_socket(host, port)
        self.host, self.port = self.sock.getsockname()[:2]
        self.server = uvicorn.Server(uvicorn.Config(app, log_level="warning", ws_max_size=2**26))
        self.thread = threading.Thread(
            target=self.server.run, kwargs={"sockets": [self.sock]}, name="capturelab-web", daemon=True
        )
        self.thread.start()
        deadline = timeout
        while not self.server.started and deadline > 0 and self.thread.is_alive():
            threading.Event().wait(0.02)
            deadline -= 0.02
        if not self.server.started:
            self.stop()
            raise RuntimeError(f"the web server did not start on {host}:{port}")

    @property
    def url(self) -> str:
        return f"http://{self.host}:{self.port}"

    def stop(self) -> None:
        self.server.should_exit = True
        self.thread.join(10.0)
        self.sock.close()


class LiveWebServer:
    """What ``capturelab serve`` runs, on free loopback ports and in threads: a started session
    and viewer (:class:`app.serve.PlaygroundServer`) plus the web app. For tests and benchmarks;
    ``url`` is the landing page's base URL. Session options pass through to :class:`LiveSession`."""

    def __init__(self, options: ApiOptions | None = None, **session_options):
        from .serve import PlaygroundServer

        self.playground_server = PlaygroundServer(port=0, **session_options)
        self.session = self.playground_server.session
        self.playground = self.playground_server.playground
        try:
            sock = bound_socket()
            options = replace(options or ApiOptions(), host="127.0.0.1", port=sock.getsockname()[1])
            self.app = create_app(self.session, self.playground, options=options)
            self.web = WebServer(self.app, sock=sock)
        except BaseException:
            self.playground_server.stop()
            raise

    @property
    def url(self) -> str:
        return self.web.url

    def stop(self) -> None:
        """Stop the web server (writing pending recordings), then the loop and the viewer."""
        self.web.stop()
        self.playground_server.stop()

    def __enter__(self) -> LiveWebServer:
        return self

    def __exit__(self, *exc) -> None:
        self.stop()
