"""The playground server: the live session, the viser viewer and the web app, built and run
together, one way, with the same options whether ``capturelab serve``, a test or a
benchmark runs it.

Port layout: uvicorn serves ``host:port`` (the landing page, the web API, the telemetry
stream and the relay to the viewer); the viser server listens on a free loopback port and
admits only the relay's connections. One URL is all a browser needs.

Start and stop order: :meth:`PlaygroundServer.start` starts the loop, the viewer, then the
web server; :meth:`PlaygroundServer.stop` stops the loop first (so the world is still), then
writes what the recorder holds, then stops the web server and the viewer. The parts and the
security model are described in ``docs/architecture.md``.
"""

from __future__ import annotations

import errno
import secrets
import socket
import threading
import time
from dataclasses import dataclass

import uvicorn

from app.access.token import ControlToken
from app.export.recording import EpisodeRecorder
from app.lessons.classwide import ClassLesson
from app.session.ladder import SharedLeaderboard
from app.session.limits import MAX_BODY_BYTES
from app.session.live import LiveSession
from app.session.worlds import MAX_WORLDS, WORLD_IDLE_S, WORLDS_PER_CLIENT, World, WorldRegistry
from app.viewer.panel.school import REFRESH_S as SCHOOL_REFRESH_S
from app.viewer.playground import Playground
from app.web import create_app
from app.web.broadcast import Broadcaster
from app.web.context import WebContext
from app.web.security import WILDCARD_HOSTS, ServedNames
from app.web.worlds import WorldsWeb, WorldView

DEFAULT_HOST = "127.0.0.1"
DEFAULT_PORT = 8000
RELAY_KEY_BYTES = 24
"""Random bytes of the key by which the relay proves itself to the viewer."""
GRACEFUL_SHUTDOWN_S = 3.0
"""Time open connections get to finish when the web server stops [s]."""
START_TIMEOUT_S = 20.0
WORLD_RENDER_RATE = 24.0
"""Scene redraws per second of a private world's viewer while a tab shows it [Hz] (none while none does)."""
WORLD_PANEL_RATE = 2.5
"""Panel refreshes per second of a private world's viewer [Hz]: one refresh (readouts, controls,
plots, school) costs its server about as much as a redraw of the scene, and a student reading
their own numbers needs them less often than the projector's audience needs the scene to move."""


@dataclass(frozen=True)
class ServerOptions:
    """How the server is reached.

    ``host``, ``port``: where the page is served (``port=0``: a free port). ``token``: the
    control token (default: none on loopback, a random one elsewhere; :mod:`app.access.token`).
    ``allow_origins``: other origins whose pages may steer (``scheme://host[:port]``);
    ``allow_hosts``: other names the server is reached by; ``record_dir``: write every
    finished episode there as CSV. ``max_worlds``, ``worlds_per_client``, ``world_idle``: the
    private worlds' caps and idle time [s] (:class:`app.session.worlds.WorldRegistry`)."""

    host: str = DEFAULT_HOST
    port: int = 0
    token: str | None = None
    allow_origins: tuple[str, ...] = ()
    allow_hosts: tuple[str, ...] = ()
    record_dir: str | None = None
    max_worlds: int = MAX_WORLDS
    worlds_per_client: int = WORLDS_PER_CLIENT
    world_idle: float = WORLD_IDLE_S


class PortInUse(OSError):
    """The port is held by another program."""

    def __init__(self, host: str, port: int):
        super().__init__(errno.EADDRINUSE, f"port {port} on {host} is in use")
        self.host, self.port = host, port


def bind(host: str, port: int) -> socket.socket:
    """A TCP socket bound to ``host:port`` (0: a free port); :class:`PortInUse` when it is taken,
    ValueError for a host that does not resolve."""
    try:
        family, kind, proto, _, address = socket.getaddrinfo(
            host or None, port, type=socket.SOCK_STREAM, flags=socket.AI_PASSIVE
        )[0]
    except socket.gaierror as exc:
        raise ValueError(f"--host {host}: not an address of this machine ({exc.strerror})") from None
    sock = socket.socket(family, kind, proto)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    if family == socket.AF_INET6 and host.strip("[]") in WILDCARD_HOSTS:
        sock.setsockopt(socket.IPPROTO_IPV6, socket.IPV6_V6ONLY, 0)
    try:
        sock.bind(address)
    except OSError as exc:
        sock.close()
        if exc.errno == errno.EADDRINUSE:
            raise PortInUse(host, port) from None
        raise
    return sock


class PlaygroundServer:
    """The live session, the viewer and the web app on ``options.host:options.port``.

    Construction validates everything (the session options, the token, the port, the
    recording folder: ``ValueError`` or :class:`PortInUse`) and binds the port; :meth:`start`
    serves. Use as a context manager to start and stop. ``present``: open every tab in
    presentation mode (:mod:`app.viewer.presentation`); ``first_tab_starts``: the first episode waits
    at t = 0 until the first tab connects (``capturelab serve``). ``session_options`` pass to
    :class:`app.session.live.LiveSession`.
    """

    def __init__(
        self,
        options: ServerOptions = ServerOptions(),
        *,
        present: bool = False,
        first_tab_starts: bool = False,
        **session_options,
    ):
        self.options = options
        self.token = ControlToken.for_host(options.host, options.token)
        served = ServedNames(options.host, options.allow_hosts)
        self.session = LiveSession(**session_options)
        self.worlds = WorldRegistry(
            self.session,
            session_options,
            max_worlds=options.max_worlds,
            per_client=options.worlds_per_client,
            idle_s=options.world_idle,
        )
        """The private worlds beside the class world (:mod:`app.session.worlds`)."""
        self._class_ladder = SharedLeaderboard(self.worlds, max_age_s=SCHOOL_REFRESH_S)
        """The class leaderboard per rung every School tab shows (every private world's best, freed worlds included)."""
        self.lessons = ClassLesson(self.session, self.worlds)
        """The class world's lesson, which leads every private world's (:mod:`app.lessons.classwide`)."""
        self.viewer: Playground | None = None
        self.recorder: EpisodeRecorder | None = None
        self._sock: socket.socket | None = None
        self._stopped = False
        try:
            self._sock = bind(options.host, options.port)
            self.port: int = self._sock.getsockname()[1]
            relay_key = secrets.token_urlsafe(RELAY_KEY_BYTES)
            self.viewer = Playground(
                self.session,
                relay_key=relay_key,
                announce_roles=self.token.required,
                present=present,
                first_tab_starts=first_tab_starts,
                lessons=self.lessons,
                class_ladder=self._class_ladder,
            )
            self.viewer.follow = self.worlds.spotlit  # the class board's spotlight
            if options.record_dir is not None:
                self.recorder = EpisodeRecorder(self.session, options.record_dir)
            context = WebContext(
                self.session,
                self.token,
                self.viewer.guard,
                self.viewer.port,
                relay_key,
                Broadcaster(),
                present,
                self.viewer.lessons,
                WorldsWeb(self.worlds, self._world_view, lambda: context),
            )
            self.viewer.gui.listeners.append(context.broadcaster.publish)  # replays and lessons reach the stream
            self.app = create_app(context, served=served, allowed_origins=options.allow_origins)
            self._web = uvicorn.Server(
                uvicorn.Config(
                    self.app,
                    log_level="warning",
                    ws_max_size=MAX_BODY_BYTES,
                    timeout_graceful_shutdown=GRACEFUL_SHUTDOWN_S,
                )
            )
            self._web_thread = threading.Thread(
                target=self._web.run, kwargs={"sockets": [self._sock]}, name="capturelab-web", daemon=True
            )
        except BaseException:
            self._release()
            raise

    # ----------------------------------------------------------------------------------
    @property
    def guard(self):
        """The viewer's :class:`app.access.viewer_guard.ViewerGuard` (who may steer, what was dropped)."""
        return self.viewer.guard

    @property
    def url(self) -> str:
        """Base URL of the page as this machine reaches it (no trailing slash)."""
        host = self.options.host.strip("[]")
        host = "127.0.0.1" if host in WILDCARD_HOSTS else host
        return f"http://{f'[{host}]' if ':' in host else host}:{self.port}"

    @property
    def viewer_url(self) -> str:
        """The bare viewer page (the scene and its panel, without the landing page)."""
        return f"{self.url}/viser/"

    @property
    def alive(self) -> bool:
        """The loop and the web server are running."""
        return self.session.running and self._web_thread.is_alive()

    def _world_view(self, world: World) -> WorldView:
        """A private world's viewer: its own viser server, drawn only while a tab shows it; the
        tabs it serves are the world's attached tabs."""
        relay_key = secrets.token_urlsafe(RELAY_KEY_BYTES)
        viewer = Playground(
            world.session,
            relay_key=relay_key,
            render_rate=WORLD_RENDER_RATE,
            panel_rate=WORLD_PANEL_RATE,
            draw_unwatched=False,
            lessons=self.lessons.runner_of(world),
            class_ladder=self._class_ladder,
        )

        async def attached(_client) -> None:  # on viser's event loop: a sync callback waits for its thread pool
            self.worlds.attach(world)

        async def detached(_client) -> None:
            self.worlds.detach(world)

        viewer.server.on_client_connect(attached)
        viewer.server.on_client_disconnect(detached)
        viewer.start()
        return WorldView(viewer.port, relay_key, viewer.guard, viewer.lessons, viewer.stop, viewer.gui.listeners)

    # ----------------------------------------------------------------------------------
    def start(self) -> PlaygroundServer:
        """Start the loop, the viewer and the web server; returns once the page is served."""
        self.session.start()
        self.worlds.start()
        self.viewer.start()
        self._web_thread.start()
        deadline = time.monotonic() + START_TIMEOUT_S
        while not self._web.started and self._web_thread.is_alive() and time.monotonic() < deadline:
            time.sleep(0.02)
        if not self._web.started:
            self.stop()
            raise RuntimeError(f"the web server did not start on {self.url}")
        return self

    def stop(self) -> None:
        """Stop the loop, write what the recorder holds, then stop the web server and the viewer."""
        if self._stopped:
            return
        self._stopped = True
        self.session.stop()
        self.worlds.stop()
        if self.recorder is not None:
            self.recorder.close()
        if self._web_thread.is_alive():
            self._web.should_exit = True
            self._web_thread.join(GRACEFUL_SHUTDOWN_S + 5.0)
        self._release()

    def _release(self) -> None:
        self.session.stop()
        self.worlds.stop()
        if self.recorder is not None:
            self.recorder.close()
        if self.viewer is not None:
            self.viewer.stop()
        if self._sock is not None:
            self._sock.close()

    def __enter__(self) -> PlaygroundServer:
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()
