"""Private worlds over the web: ``POST /api/worlds`` makes one (no token needed, within the caps
of :class:`app.session.worlds.WorldRegistry`), ``DELETE /api/worlds/{id}`` frees it,
``GET /api/worlds`` lists them (the instructor: the token in classroom mode), and every route of
a world-scoped router exists again under ``/api/worlds/{id}/...`` (:func:`world_routes`: the same
endpoint, body, limits and errors, on the world :func:`app.web.context.context` resolves), as
does the viewer at ``/worlds/{id}/viser/``.

The id is the key to a world: whoever holds it steers that world (its context has an open
token), never the class world (that still needs the token in classroom mode). An id that names
no world gets the 404 of any unknown path.
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field

from fastapi import APIRouter, Depends, HTTPException, Path, Request
from fastapi.routing import APIRoute, APIWebSocketRoute

from app.access.token import ControlToken
from app.access.viewer_guard import ViewerGuard
from app.lessons.runner import LessonRunner
from app.session.worlds import World, WorldRefused, WorldRegistry
from app.web.broadcast import Broadcaster
from app.web.context import WebContext, context, require_control

log = logging.getLogger(__name__)

API_PREFIX = "/api"
WORLD_API = "/api/worlds/{world_id}"
WORLD_VIEWER = "/worlds/{world_id}"
SERVER_WIDE = {"info", "check_access", "model_card", "class_ladder"}
"""Endpoints of the world-scoped routers that describe the server, not a world (not repeated per world)."""
OPEN = ControlToken(None)


@dataclass(frozen=True)
class WorldView:
    """What the web app needs of a world's viewer: its loopback port, the relay's key, its guard,
    its lessons, how to stop it, and the list its viewer events go to (the telemetry stream's
    replay and lesson events, :data:`app.session.telemetry.ViewerEvent`)."""

    port: int
    relay_key: str
    guard: ViewerGuard
    lessons: LessonRunner | None
    stop: Callable[[], None]
    listeners: list[Callable[[dict], None]] = field(default_factory=list)


class WorldsWeb:
    """The private worlds as the routes see them: one :class:`WebContext` per world, made when
    the registry makes the world (its viewer from ``make_view``, its own event broadcaster) and
    dropped when it is freed."""

    def __init__(
        self, registry: WorldRegistry, make_view: Callable[[World], WorldView], class_context: Callable[[], WebContext]
    ):
        self.registry = registry
        self._make_view = make_view
        self._class = class_context
        self._contexts: dict[str, tuple[WebContext, WorldView, Callable[[], None]]] = {}
        registry.on_create(self._created)
        registry.on_free(self._freed)

    def _created(self, world: World) -> None:
        view = self._make_view(world)
        broadcaster = Broadcaster()
        broadcaster.loop = self._class().broadcaster.loop
        ctx = WebContext(world.session, OPEN, view.guard, view.port, view.relay_key, broadcaster, False, view.lessons)
        view.listeners.append(broadcaster.publish)
        self._contexts[world.id] = (ctx, view, world.session.subscribe(broadcaster.publish))
        world.watchers.append(lambda: len(broadcaster.queues))  # a tab following its telemetry keeps it

    def _freed(self, world: World) -> None:
        entry = self._contexts.pop(world.id, None)
        if entry is not None:
            _, view, unsubscribe = entry
            unsubscribe()
            view.stop()

    def context(self, world_id: str) -> WebContext | None:
        """The context of world ``world_id``, or None for an id that names no world."""
        try:
            self.registry.get(world_id)
        except KeyError:
            return None
        entry = self._contexts.get(world_id)
        return None if entry is None else entry[0]


def world_id_parameter(
    world_id: str = Path(description="The id POST /api/worlds returned.", min_length=1, max_length=100),
) -> str:
    """Documents the path parameter (the world itself is found by :func:`app.web.context.context`)."""
    return world_id


def world_routes(routers: Iterable[APIRouter]) -> APIRouter:
    """Every ``/api/...`` route of ``routers`` again under ``/api/worlds/{world_id}/...`` (same
    endpoint and dependencies), but the server-wide ones (:data:`SERVER_WIDE`)."""
    out = APIRouter(dependencies=[Depends(world_id_parameter), Depends(context)])
    for router in routers:
        for route in router.routes:
            if not route.path.startswith(API_PREFIX + "/") or route.name in SERVER_WIDE:
                continue
            path = WORLD_API + route.path[len(API_PREFIX) :]
            if isinstance(route, APIWebSocketRoute):
                out.add_api_websocket_route(
                    path, route.endpoint, name=f"world_{route.name}", dependencies=route.dependencies
                )
            elif isinstance(route, APIRoute):
                out.add_api_route(
                    path,
                    route.endpoint,
                    methods=sorted(route.methods),
                    response_model=route.response_model,
                    status_code=route.status_code,
                    tags=[*route.tags, "worlds"],
                    dependencies=route.dependencies,
                    summary=route.summary,
                    description=route.description,
                    responses=route.responses,
                    response_class=route.response_class,
                    name=f"world_{route.name}",
                )
    return out


def viewer_routes(pages: APIRouter, paths: Iterable[str]) -> APIRouter:
    """The viewer's page and relay (``paths`` of ``pages``) again under ``/worlds/{world_id}``."""
    out = APIRouter(include_in_schema=False, dependencies=[Depends(context)])
    wanted = set(paths)
    for route in pages.routes:
        if route.path not in wanted:
            continue
        if isinstance(route, APIWebSocketRoute):
            out.add_api_websocket_route(WORLD_VIEWER + route.path, route.endpoint, dependencies=route.dependencies)
        else:
            out.add_api_route(WORLD_VIEWER + route.path, route.endpoint, methods=sorted(route.methods))
    return out


# ------------------------------------------------------------------------------------ the routes
router = APIRouter(tags=["worlds"])


def worlds_of(ctx: WebContext = Depends(context)) -> WorldsWeb:
    if ctx.worlds is None:
        raise HTTPException(404, "Not Found")
    return ctx.worlds


@router.post("/api/worlds", status_code=201)
def create_world(request: Request, worlds: WorldsWeb = Depends(worlds_of)):
    """A private world for this tab (no token needed in classroom mode): a full live session of
    its own. Returns its ``id``, the key to every ``/api/worlds/{id}/...`` route and to its viewer
    ``/worlds/{id}/viser/``. 503 when the class is full (``--max-worlds``), 429 when this client
    holds its share already."""
    try:
        world = worlds.registry.create(request.client.host if request.client else "?")
    except WorldRefused as exc:
        raise HTTPException(exc.status, str(exc)) from None
    return {"id": world.id, "number": world.number, "viewer": f"/worlds/{world.id}/viser/"}


@router.get("/api/worlds", dependencies=[Depends(require_control)])
def list_worlds(worlds: WorldsWeb = Depends(worlds_of)):
    """Every private world (the instructor's view: the token in classroom mode): pilot, status,
    time, outcome, return, policy, lab condition, tabs watching; and the caps."""
    registry = worlds.registry
    return {
        "max_worlds": registry.max_worlds,
        "per_client": registry.per_client,
        "idle_s": registry.idle_s,
        "worlds": [w.row() for w in registry.worlds()],
    }


@router.delete(WORLD_API, status_code=204)
def delete_world(request: Request, world_id: str = Depends(world_id_parameter)):
    """Free a private world (its finished episodes go to the class results); its id holder or the instructor."""
    worlds: WorldsWeb | None = request.app.state.context.worlds
    try:
        worlds.registry.free(world_id)
    except (AttributeError, KeyError):
        raise HTTPException(404, "Not Found") from None
