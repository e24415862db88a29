"""``capturelab serve``: the live playground in one process.

Port layout
-----------
* Without a web API module (``app.api`` absent): viser serves the playground page and its
  websocket on ``--host:--port`` (default ``127.0.0.1:8000``).
* With ``app.api`` present: FastAPI/uvicorn serves ``--host:--port`` (landing page, REST API,
  and whatever proxy to viser it chooses), and viser listens on loopback only, on
  ``--port + 1`` (or the next free port; read ``Playground.port``).

The seam for the web layer (``app/api.py``, optional):

* ``add_arguments(parser)``: extra ``serve`` flags (called when the parser is built);
* ``session_options(args) -> dict``: extra :class:`LiveSession` keyword arguments from them;
* ``create_app(session, playground, args) -> fastapi.FastAPI``: the web app for the running
  :class:`app.live.LiveSession` and :class:`app.viewer.Playground` (whose ``can_control``
  it may replace, and whose ``port`` it may proxy).

One URL is printed; Ctrl-C (SIGINT) or SIGTERM stops the loop, then the servers.
"""

from __future__ import annotations

import argparse
import importlib
import signal
import sys
import threading
from types import ModuleType

from .live import DEFAULT_POLICY, INITIAL_CONDITIONS, LiveSession
from .viewer import Playground

DEFAULT_HOST = "127.0.0.1"
DEFAULT_PORT = 8000


def web_api() -> ModuleType | None:
    """The optional web layer ``app.api``, or None while it does not exist."""
    try:
        return importlib.import_module("app.api")
    except ModuleNotFoundError as exc:
        if exc.name != "app.api":
            raise
        return None


class PlaygroundServer:
    """A started session and viser viewer (no web API): what ``serve`` runs, for tests and benchmarks.

    ``port=0`` lets the OS choose; ``url`` is the page to open. Session options pass through
    to :class:`LiveSession`.
    """

    def __init__(self, *, host: str = DEFAULT_HOST, port: int = 0, **session_options):
        self.session = LiveSession(**session_options)
        try:
            self.playground = Playground(self.session, host=host, port=port)
        except BaseException:
            self.session.stop()
            raise
        self.host = host
        self.session.start()
        self.playground.start()

    @property
    def url(self) -> str:
        return f"http://{self.host}:{self.playground.port}/"

    def stop(self) -> None:
        """Stop the loop first, then the viewer (viser warns about messages queued to closed sockets otherwise)."""
        self.session.stop()
        self.playground.stop()

    def __enter__(self) -> PlaygroundServer:
        return self

    def __exit__(self, *exc) -> None:
        self.stop()


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``serve`` subcommand to the capturelab command line."""
    parser = subparsers.add_parser(
        "serve",
        help="run the live playground in the browser",
        description="Run the live capture playground; prints the URL to open.",
    )
    parser.add_argument(
        "--host", default=DEFAULT_HOST, help=f"interface to bind (default {DEFAULT_HOST}, this machine only)"
    )
    parser.add_argument("--port", type=int, default=DEFAULT_PORT, help=f"port of the page (default {DEFAULT_PORT})")
    parser.add_argument(
        "--policy", default=DEFAULT_POLICY, help="policy name (d4pg, zero, random) or weights path (default d4pg)"
    )
    parser.add_argument(
        "--initial-condition",
        default="ic1",
        choices=INITIAL_CONDITIONS,
        help="start of the first episode (default ic1)",
    )
    parser.add_argument("--speed", type=float, default=1.0, help="simulation speed, 0.25 to 10 (default 1)")
    api = web_api()
    if api is not None and hasattr(api, "add_arguments"):
        api.add_arguments(parser)
    parser.set_defaults(func=serve)


def _display_host(host: str) -> str:
    return "localhost" if host in ("0.0.0.0", "::", "") else host


def serve(args: argparse.Namespace) -> int:
    """Run until Ctrl-C; returns the exit status."""
    import torch

    torch.set_num_threads(1)  # one small actor forward pass per 0.2 s: threads only add contention
    if not 0 <= args.port <= 65535:
        print(f"capturelab serve: --port {args.port} is not a port number", file=sys.stderr)
        return 2
    api = web_api()
    options = api.session_options(args) if api is not None and hasattr(api, "session_options") else {}
    try:
        session = LiveSession(args.policy, initial_condition=args.initial_condition, speed=args.speed, **options)
    except ValueError as exc:
        print(f"capturelab serve: {exc}", file=sys.stderr)
        return 2
    viewer_host, viewer_port = (args.host, args.port) if api is None else ("127.0.0.1", args.port + 1)
    playground = Playground(session, host=viewer_host, port=viewer_port)
    session.start()
    playground.start()
    port = playground.port if api is None else args.port
    print(f"capturelab playground: http://{_display_host(args.host)}:{port}/", flush=True)
    notice = session.snapshot()["policy_notice"]
    if notice:
        print(notice, file=sys.stderr, flush=True)
    try:
        if api is None:
            _wait_for_signal()
        else:
            import uvicorn

            app = api.create_app(session, playground, args)
            uvicorn.Server(uvicorn.Config(app, host=args.host, port=args.port, log_level="warning")).run()
    finally:
        session.stop()
        playground.stop()
    return 0


def _wait_for_signal() -> None:
    """Block until SIGINT (Ctrl-C) or SIGTERM."""
    stop = threading.Event()
    previous = {sig: signal.signal(sig, lambda *_: stop.set()) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        while not stop.wait(0.5):
            pass
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
